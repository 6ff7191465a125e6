//! The oracle: each output computed alone, straight from the definition, safe and plain.
//! Slow on purpose; only tests and the benchmark's baseline call it.

use super::{pyr_down_size, Descriptor, Taps, BRIEF_BITS, BRIEF_WORDS, H_SHIFT, PYR_BIAS, PYR_SHIFT, PYR_TAPS, V_SHIFT};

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

/// BRIEF bit tests: bit `i` of the result (word `i / 64`, bit `i % 64`) is set when the box
/// sum at `centre + pairs[i][0]` is less than the one at `centre + pairs[i][1]` (offsets
/// into `sums`, row-major).
///
/// # Panics
/// When an offset leaves `sums`.
pub fn brief_bits(sums: &[u16], centre: usize, pairs: &[[isize; 2]; BRIEF_BITS]) -> Descriptor {
    let at = |o: isize| sums[usize::try_from(centre as isize + o).expect("offset before the image")];
    let mut d = [0u64; BRIEF_WORDS];
    for (i, &[a, b]) in pairs.iter().enumerate() {
        if at(a) < at(b) {
            d[i / 64] |= 1 << (i % 64);
        }
    }
    d
}

/// Hamming distances of `query` to each descriptor of `set` into `out`, counted bit by bit.
///
/// # Panics
/// When `out` and `set` differ in length.
pub fn hamming_many(query: &Descriptor, set: &[Descriptor], out: &mut [u32]) {
    assert_eq!(set.len(), out.len(), "output length");
    let bit = |d: &Descriptor, i: usize| (d[i / 64] >> (i % 64)) & 1;
    for (d, o) in set.iter().zip(out) {
        *o = (0..BRIEF_BITS).filter(|&i| bit(query, i) != bit(d, i)).count() as u32;
    }
}
