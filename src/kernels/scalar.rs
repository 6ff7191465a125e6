//! The oracle: each output computed alone, straight from the definition, safe and plain.
//! Slow on purpose; tests and the benchmark's baseline call it, and [`super::lanes`] for the
//! cases with no vector form (a general warp is a gather).

use super::{bilinear_point, pyr_down_size, warp_q8, warp_square, warp_weights, Descriptor, Span, Taps, WarpRow, BRIEF_BITS, BRIEF_WORDS, H_SHIFT, POS_BITS, PYR_BIAS, PYR_SHIFT, PYR_TAPS, V_SHIFT, WARP_FRAC_BITS};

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
/// rounded to Q8, then the vertical sum of those over `yt`'s taps rounded to an integer and
/// clamped to 0..=255. Rounding adds half and floors (ties up, also for negative sums).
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
                let mut acc = 1i32 << (V_SHIFT - 1);
                for (j, &wy) in wys.iter().enumerate() {
                    let mut row = 1i32 << (H_SHIFT - 1);
                    for (i, &wx) in wxs.iter().enumerate() {
                        row += wx as i32 * src[((sy + j) * sw + sx + i) * channels + c] as i32;
                    }
                    acc += wy as i32 * (row >> H_SHIFT);
                }
                dst[(y * ow + x) * channels + c] = (acc >> V_SHIFT).clamp(0, 255) as u8;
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

/// Warps `n = cover.len() - 1` outputs of one row span from the RGB source (`sw x sh`) and
/// accumulates them into `row` with weight `w`: for output `i` at Q16 position `p`, rounded to
/// Q8, with the 2x2 neighbourhood inside the source, sample `s_c` = the Q8 bilinear sum, then
/// `acc[c][i] += s_c * w`, `sq[i] += warp_square(s_green) * w`, and the coverage
/// difference row gets `cover[i] += w`, `cover[i + 1] -= w` (its prefix sum is the weight
/// that covered each pixel). Outputs whose neighbourhood leaves the source are skipped.
///
/// # Panics
/// When `src` is not `sw * sh * 3` bytes or the accumulator rows are not `n` long.
pub fn warp_accumulate(src: &[u8], sw: usize, sh: usize, span: Span, w: u16, row: WarpRow) {
    let WarpRow { mut acc, sq, cover, .. } = row;
    let n = cover.len() - 1;
    assert_eq!(src.len(), sw * sh * 3, "source length");
    assert!(acc.iter().all(|a| a.len() == n) && sq.len() == n, "accumulator lengths");
    for i in 0..n {
        let x = warp_q8(span.x as i64 + i as i64 * span.dx as i64);
        let y = warp_q8(span.y as i64 + i as i64 * span.dy as i64);
        let (ix, iy) = (x >> WARP_FRAC_BITS, y >> WARP_FRAC_BITS);
        if ix < 0 || iy < 0 || ix + 1 >= sw as i64 || iy + 1 >= sh as i64 {
            continue;
        }
        let k = warp_weights(x, y);
        let at = |dx: usize, dy: usize, c: usize| src[((iy as usize + dy) * sw + ix as usize + dx) * 3 + c] as u32;
        for (c, a) in acc.iter_mut().enumerate() {
            let s = at(0, 0, c) * k[0] as u32 + at(1, 0, c) * k[1] as u32 + at(0, 1, c) * k[2] as u32 + at(1, 1, c) * k[3] as u32;
            a[i] += s * w as u32;
            if c == 1 {
                sq[i] += warp_square(s as u16) * w as u32;
            }
        }
        cover[i] += w as i32;
        cover[i + 1] -= w as i32;
    }
}

/// Composite of one row: `out = (detail * m + blend * (256 - m) + 128) >> 8` per channel,
/// written over `detail`, with the matte's 0..=255 stretched to `m` in 0..=256 by
/// `m + (m >> 7)` (255 is all detail, 0 all blend).
///
/// # Panics
/// When `detail` and `blend` are not three bytes per matte entry.
pub fn composite(detail: &mut [u8], blend: &[u8], matte: &[u8]) {
    assert!(detail.len() == 3 * matte.len() && blend.len() == detail.len(), "composite row lengths");
    for (i, &m) in matte.iter().enumerate() {
        let m = m as u32 + (m as u32 >> 7);
        for c in 0..3 {
            let (d, b) = (detail[3 * i + c] as u32, blend[3 * i + c] as u32);
            detail[3 * i + c] = ((d * m + b * (256 - m) + 128) >> 8) as u8;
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

/// The sum of `a[i] * b[i]` over the shorter of the two, exact.
pub fn dot_u8(a: &[u8], b: &[u8]) -> u64 {
    a.iter().zip(b).map(|(&x, &y)| x as u64 * y as u64).sum()
}

/// `out[d]` the sum of `a[i] * b[i + d]` over `a`, for every `d` of `out` (bytes held in
/// u16).
///
/// # Panics
/// When `a` is longer than [`super::DOT_U8_ROUNDS`] (a sum over u32), `b` shorter than
/// `a.len() + out.len() - 1`, or a value over 255.
pub fn correlate(a: &[u16], b: &[u16], out: &mut [u32]) {
    assert!(a.len() <= super::DOT_U8_ROUNDS, "correlate: a over the u32 budget");
    assert!(out.is_empty() || b.len() + 1 >= a.len() + out.len(), "correlate: b too short");
    assert!(a.iter().chain(b).all(|&v| v <= 255), "correlate: a value over a byte");
    for (d, o) in out.iter_mut().enumerate() {
        *o = u32::try_from(a.iter().zip(&b[d..]).map(|(&x, &y)| x as u64 * y as u64).sum::<u64>()).expect("within the budget");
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
