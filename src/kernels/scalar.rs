//! The oracle: each output computed alone, straight from the definition, safe and plain.
//! Slow on purpose; only tests and the benchmark's baseline call it.

use super::{bilinear_point, pyr_down_size, Taps, H_SHIFT, POS_BITS, PYR_BIAS, PYR_SHIFT, PYR_TAPS, V_SHIFT};

/// One pyramid level down: the [`PYR_TAPS`] filter in x and y centred at `2x + 0.5`,
/// borders replicated, rounded half up. `src` is `width * height * channels` bytes, `dst` the
/// [`pyr_down_size`] image.
///
/// # Panics
/// When a buffer's length does not match its size.
pub fn pyr_down(src: &[u8], width: usize, height: usize, channels: usize, dst: &mut [u8]) {
    let (ow, oh) = pyr_down_size(width, height);
    assert_eq!(src.len(), width * height * channels, "source length");
    assert_eq!(dst.len(), ow * oh * channels, "destination length");
    let clamp = |v: usize, len: usize| v.saturating_sub(1).min(len - 1); // index v - 1, clamped
    for y in 0..oh {
        for x in 0..ow {
            for c in 0..channels {
                let mut acc = 0u32;
                for (j, &wy) in PYR_TAPS.iter().enumerate() {
                    let sy = clamp(2 * y + j, height);
                    let mut row = 0u32;
                    for (i, &wx) in PYR_TAPS.iter().enumerate() {
                        let sx = clamp(2 * x + i, width);
                        row += wx as u32 * src[(sy * width + sx) * channels + c] as u32;
                    }
                    acc += wy as u32 * row;
                }
                dst[(y * ow + x) * channels + c] = ((acc + PYR_BIAS) >> PYR_SHIFT) as u8;
            }
        }
    }
}

/// Separable resampling by tap tables: for each output, the horizontal sum over `xt`'s taps
/// rounded to Q8, then the vertical sum of those over `yt`'s taps rounded to an integer.
/// `src` is `xt.src_len() x yt.src_len()` pixels, `dst` `xt.len() x yt.len()`.
///
/// # Panics
/// When a buffer's length does not match the tables.
pub fn resample(src: &[u8], xt: &Taps, yt: &Taps, channels: usize, dst: &mut [u8]) {
    let (sw, ow) = (xt.src_len(), xt.len());
    assert_eq!(src.len(), sw * yt.src_len() * channels, "source length");
    assert_eq!(dst.len(), ow * yt.len() * channels, "destination length");
    for y in 0..yt.len() {
        let (sy, wys) = yt.get(y);
        for x in 0..ow {
            let (sx, wxs) = xt.get(x);
            for c in 0..channels {
                let mut acc = 1u32 << (V_SHIFT - 1);
                for (j, &wy) in wys.iter().enumerate() {
                    let mut row = 1u32 << (H_SHIFT - 1);
                    for (i, &wx) in wxs.iter().enumerate() {
                        row += wx as u32 * src[((sy + j) * sw + sx + i) * channels + c] as u32;
                    }
                    acc += wy as u32 * (row >> H_SHIFT);
                }
                dst[(y * ow + x) * channels + c] = (acc >> V_SHIFT) as u8;
            }
        }
    }
}

/// Harris corner response of every pixel: the 5x5 structure tensor of central differences
/// (borders replicated, also for the window), `det - tr^2 >> HARRIS_K_SHIFT`, in i64, then
/// `>> HARRIS_OUT_SHIFT` (floor) into `out`.
///
/// # Panics
/// When a buffer's length does not match `width * height`.
pub fn harris(src: &[u8], width: usize, height: usize, out: &mut [i32]) {
    use super::{HARRIS_K_SHIFT, HARRIS_OUT_SHIFT, HARRIS_RADIUS};
    assert_eq!(src.len(), width * height, "source length");
    assert_eq!(out.len(), width * height, "output length");
    let cx = |x: isize| x.clamp(0, width as isize - 1) as usize;
    let cy = |y: isize| y.clamp(0, height as isize - 1) as usize;
    let px = |x: usize, y: usize| src[y * width + x] as i32;
    let r = HARRIS_RADIUS as isize;
    for y in 0..height as isize {
        for x in 0..width as isize {
            let (mut sxx, mut syy, mut sxy) = (0i32, 0i32, 0i32);
            for v in y - r..=y + r {
                for u in x - r..=x + r {
                    let (u, v) = (cx(u) as isize, cy(v) as isize);
                    let ix = px(cx(u + 1), v as usize) - px(cx(u - 1), v as usize);
                    let iy = px(u as usize, cy(v + 1)) - px(u as usize, cy(v - 1));
                    sxx += ix * ix;
                    syy += iy * iy;
                    sxy += ix * iy;
                }
            }
            let (a, b, c) = (sxx as i64, syy as i64, sxy as i64);
            let resp = a * b - c * c - (((a + b) * (a + b)) >> HARRIS_K_SHIFT);
            out[y as usize * width + x as usize] = (resp >> HARRIS_OUT_SHIFT) as i32;
        }
    }
}

/// 5x5 box sums: `out[y * width + x]` is the sum of the 25 pixels centred at (x, y), and 0
/// where the box would leave the image (within 2 pixels of the border).
///
/// # Panics
/// When a buffer's length does not match `width * height`.
pub fn box5(src: &[u8], width: usize, height: usize, out: &mut [u16]) {
    let r = super::BOX5_RADIUS;
    assert_eq!(src.len(), width * height, "source length");
    assert_eq!(out.len(), width * height, "output length");
    for y in 0..height {
        for x in 0..width {
            let inside = x >= r && y >= r && x + r < width && y + r < height;
            out[y * width + x] = if inside {
                (y - r..=y + r).flat_map(|v| (x - r..=x + r).map(move |u| (u, v))).map(|(u, v)| src[v * width + u] as u16).sum()
            } else {
                0
            };
        }
    }
}

/// Bilinear samples of a `cols x rows` grid shifted by a common offset: `out[r * cols + c]`
/// is [`bilinear_point`] at the Q8 position `(x + c * 256, y + r * 256)`.
///
/// # Panics
/// When a position leaves the image (see [`bilinear_point`]) or `out` is not
/// `cols * rows` long.
pub fn bilinear_shift(src: &[u8], width: usize, height: usize, (x, y): (i32, i32), cols: usize, out: &mut [i16]) {
    assert_eq!(src.len(), width * height, "source length");
    assert_eq!(out.len() % cols.max(1), 0, "output length");
    for (r, row) in out.chunks_exact_mut(cols.max(1)).enumerate() {
        for (c, o) in row.iter_mut().enumerate() {
            *o = bilinear_point(src, width, height, x + ((c as i32) << POS_BITS), y + ((r as i32) << POS_BITS));
        }
    }
}

/// Sums of products: `out[0]` is the sum of `a`, `out[1 + j]` the sum of `a[i] * planes[j][i]`,
/// all in i64 (exact).
///
/// # Panics
/// When a plane's length differs from `a`'s, or `out` is not `1 + planes.len()` long.
pub fn dots(a: &[i16], planes: &[&[i16]], out: &mut [i64]) {
    assert_eq!(out.len(), 1 + planes.len(), "output length");
    out[0] = a.iter().map(|&v| v as i64).sum();
    for (o, p) in out[1..].iter_mut().zip(planes) {
        assert_eq!(p.len(), a.len(), "plane length");
        *o = a.iter().zip(p.iter()).map(|(&v, &w)| v as i64 * w as i64).sum();
    }
}
