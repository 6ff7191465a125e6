//! The viewfinder's vector-friendly row kernels: camera rows to canvas pixels (B, G, R,
//! 255), YUV through planar rows, in loops LLVM vectorizes (NEON `vld2`/`vld3`/`vld4`, i16
//! multiply-accumulates, `vst4`). Each is held to [`super::scalar`] (the frame converted by
//! [`crate::raster::format::to_rgb`]) bit for bit. No `unsafe`.

use crate::raster::format::rgb565_to_rgb;

/// One pixel pair's BT.601 limited-range conversion in i16 lanes: the Q8 formula of
/// [`crate::raster::format`] (`(298 (y - 16) + 409 e + 128) >> 8` and so on), rewritten to
/// fit i16 exactly. Each sum is split as `256 a + b` with
/// `floor((256 a + b) / 256) = a + floor(b / 256)`:
/// - red   `c + 409 e = 256 (y' + e)  + (42 y' + 153 e + 128)`,
/// - green `c - 100 d - 208 e = 256 (y' - e) + (42 y' - 100 d + 48 e + 128)`,
/// - blue  `c + 516 d = 256 (y' + 2 d) + (42 y' + 4 d + 128)`,
///
/// with `y' = y - 16`, `d = u - 128`, `e = v - 128`, `c = 298 y' + 128`. Bit budget: the
/// brackets lie within -20128..29597, -19388..29062 and -1056..10674, and the sums within
/// -277..534: all i16, no overflow. `>>` is arithmetic (floor), as in the i32 formula;
/// results saturate to 0..=255. The chroma terms are computed once for both pixels.
/// Returns `[b0, b1], [g0, g1], [r0, r1]`.
#[inline(always)]
fn yuv_pair(y0: u8, y1: u8, u: u8, v: u8) -> [[u8; 2]; 3] {
    let (d, e) = (u as i16 - 128, v as i16 - 128);
    let (tr, tg, tb) = (153 * e + 128, -100 * d + 48 * e + 128, 4 * d + 128);
    let one = |y: u8| {
        let l = y as i16 - 16;
        let base = 42 * l;
        let r = l + e + ((base + tr) >> 8);
        let g = l - e + ((base + tg) >> 8);
        let b = l + 2 * d + ((base + tb) >> 8);
        [b.clamp(0, 255) as u8, g.clamp(0, 255) as u8, r.clamp(0, 255) as u8]
    };
    let ([b0, g0, r0], [b1, g1, r1]) = (one(y0), one(y1));
    [[b0, b1], [g0, g1], [r0, r1]]
}

/// A YUYV row (Y0 U Y1 V per pixel pair) to planar blue, green and red bytes, a pair at a
/// time (NEON: `vld4.8` of the quads, `vst2.8` of each channel's pairs). `b.len()` pixels,
/// even. Bytes are read by index, not as arrays: LLVM deinterleaves indexed byte loads
/// (`vld4`) but moves array loads lane by lane.
///
/// # Panics
/// When `src`, `g` or `r` holds fewer pixels than `b`.
#[inline(never)]
pub fn yuyv_to_planar(src: &[u8], b: &mut [u8], g: &mut [u8], r: &mut [u8]) {
    let n = b.len() / 2;
    let (src, b, g, r) = (&src[..4 * n], &mut b[..2 * n], &mut g[..2 * n], &mut r[..2 * n]);
    for i in 0..n {
        let [bb, gg, rr] = yuv_pair(src[4 * i], src[4 * i + 2], src[4 * i + 1], src[4 * i + 3]);
        (b[2 * i], b[2 * i + 1]) = (bb[0], bb[1]);
        (g[2 * i], g[2 * i + 1]) = (gg[0], gg[1]);
        (r[2 * i], r[2 * i + 1]) = (rr[0], rr[1]);
    }
}

/// An NV12 row (its Y row and the UV row it shares with its neighbour) to planar blue,
/// green and red bytes, a pair at a time. `b.len()` pixels, even.
///
/// # Panics
/// When `luma` or `uv`, `g`, `r` hold fewer pixels than `b`.
#[inline(never)]
pub fn nv12_to_planar(luma: &[u8], uv: &[u8], b: &mut [u8], g: &mut [u8], r: &mut [u8]) {
    let n = b.len() / 2;
    let (luma, uv, b, g, r) = (&luma[..2 * n], &uv[..2 * n], &mut b[..2 * n], &mut g[..2 * n], &mut r[..2 * n]);
    for i in 0..n {
        let [bb, gg, rr] = yuv_pair(luma[2 * i], luma[2 * i + 1], uv[2 * i], uv[2 * i + 1]);
        (b[2 * i], b[2 * i + 1]) = (bb[0], bb[1]);
        (g[2 * i], g[2 * i + 1]) = (gg[0], gg[1]);
        (r[2 * i], r[2 * i + 1]) = (rr[0], rr[1]);
    }
}

/// Planar blue, green and red bytes to canvas pixels (NEON `vst4.8`).
///
/// # Panics
/// When `b`, `g` or `r` holds fewer pixels than `out`.
#[inline(never)]
pub fn planar_to_bgrx(b: &[u8], g: &[u8], r: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let n = out.len();
    let (b, g, r) = (&b[..n], &g[..n], &r[..n]);
    for i in 0..n {
        out[i] = [b[i], g[i], r[i], 255];
    }
}

/// A 24-bit pixel (its bytes in the low three of a word) as a canvas pixel word: as it is
/// for memory order B, G, R, with `SWAP` its first and third bytes exchanged (R, G, B);
/// X = 255.
#[inline(always)]
fn bgrx_word<const SWAP: bool>(p: u32) -> u32 {
    let p = if SWAP { p & 0x00ff00 | (p & 0xff) << 16 | p >> 16 & 0xff } else { p & 0xff_ffff };
    p | 0xff00_0000
}

/// A 24-bit row to canvas pixels: memory order B, G, R (DRM `RGB888`) as it is, or with
/// `SWAP` R, G, B (DRM `BGR888`).
///
/// Four pixels a step as three words, split into four pixel words by shifts (NEON
/// `vld3.32`, `vst4.32`): LLVM moves the bytes of three-byte pixels lane by lane instead of
/// deinterleaving them (`vld3.8`).
///
/// # Panics
/// When `src` holds fewer pixels than `out`.
#[inline(never)]
pub fn rgb24_to_bgrx<const SWAP: bool>(src: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let n = out.len();
    let (quads, tail) = out.as_chunks_mut::<4>();
    let src = &src[..3 * n];
    let (words, rest) = src.as_chunks::<12>();
    let word = |s: &[u8; 12], k: usize| u32::from_le_bytes([s[4 * k], s[4 * k + 1], s[4 * k + 2], s[4 * k + 3]]);
    for (o, s) in quads.iter_mut().zip(words) {
        let (w0, w1, w2) = (word(s, 0), word(s, 1), word(s, 2));
        let px = [w0, w0 >> 24 | w1 << 8, w1 >> 16 | w2 << 16, w2 >> 8];
        for k in 0..4 {
            o[k] = bgrx_word::<SWAP>(px[k]).to_le_bytes();
        }
    }
    for (o, s) in tail.iter_mut().zip(rest.as_chunks::<3>().0) {
        *o = bgrx_word::<SWAP>(u32::from_le_bytes([s[0], s[1], s[2], 0])).to_le_bytes();
    }
}

/// An XRGB8888 row (memory B, G, R, X) to canvas pixels: the X byte set to 255.
///
/// # Panics
/// When `src` holds fewer pixels than `out`.
#[inline(never)]
pub fn xrgb_to_bgrx(src: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let src = &src.as_chunks::<4>().0[..out.len()];
    for i in 0..out.len() {
        // As words: one OR a pixel (byte-wise, LLVM moved lanes one by one).
        out[i] = (u32::from_le_bytes(src[i]) | 0xff00_0000).to_le_bytes();
    }
}

/// An RGB565 row to canvas pixels, bits replicated as [`crate::raster::format`] does.
///
/// # Panics
/// When `src` holds fewer pixels than `out`.
#[inline(never)]
pub fn rgb565_to_bgrx(src: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let n = out.len();
    let src = &src[..2 * n];
    for i in 0..n {
        let [r, g, b] = rgb565_to_rgb(src[2 * i], src[2 * i + 1]);
        out[i] = [b, g, r, 255];
    }
}

/// Canvas pixels `out[i] = row[xs[i]]`: a converted row resampled by a column table
/// (nearest neighbour). A gather, which NEON cannot vectorize: a load and a store a pixel.
///
/// # Panics
/// When a column of `xs` is outside `row`, or `xs` is shorter than `out`.
#[inline(never)]
pub fn gather_columns(row: &[u8], xs: &[u32], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let (row, xs) = (row.as_chunks::<4>().0, &xs[..out.len()]);
    for (o, &x) in out.iter_mut().zip(xs) {
        *o = row[x as usize];
    }
}
