//! The viewfinder's vector-friendly row kernels: unpacking a camera row into planar bytes
//! and converting to canvas pixels (B, G, R, 255), in fixed-size chunks that LLVM vectorizes
//! (NEON `vld2`/`vld3`/`vld4`, i16 multiply-accumulates, `vqmovun`, `vst4`). Each is held
//! to [`super::scalar`] (the frame converted by [`crate::raster::format::to_rgb`]) bit for
//! bit. No `unsafe`.

use crate::raster::format::rgb565_to_rgb;

/// Splits a YUYV row (Y0 U Y1 V per pixel pair) into a byte per pixel of Y, U and V (each
/// pair's chroma repeated for both its pixels). `y.len()` pixels, even.
///
/// # Panics
/// When `src` or `u`, `v` hold fewer pixels than `y`.
#[inline(never)]
pub fn yuyv_split(src: &[u8], y: &mut [u8], u: &mut [u8], v: &mut [u8]) {
    let y = y.as_chunks_mut::<2>().0;
    let n = y.len();
    let (q, u, v) = (&src.as_chunks::<4>().0[..n], &mut u.as_chunks_mut::<2>().0[..n], &mut v.as_chunks_mut::<2>().0[..n]);
    for i in 0..n {
        let [y0, cb, y1, cr] = q[i];
        y[i] = [y0, y1];
        u[i] = [cb, cb];
        v[i] = [cr, cr];
    }
}

/// Splits an NV12 chroma row (U V per pixel pair) into a byte per pixel of U and V.
///
/// # Panics
/// When `uv` holds fewer pairs than `u`, or `v` fewer bytes.
#[inline(never)]
pub fn nv12_split(uv: &[u8], u: &mut [u8], v: &mut [u8]) {
    let u = u.as_chunks_mut::<2>().0;
    let n = u.len();
    let (uv, v) = (&uv.as_chunks::<2>().0[..n], &mut v.as_chunks_mut::<2>().0[..n]);
    for i in 0..n {
        let [cb, cr] = uv[i];
        u[i] = [cb, cb];
        v[i] = [cr, cr];
    }
}

/// BT.601 limited-range Y, U, V bytes to canvas pixels: the Q8 formula of
/// [`crate::raster::format`] (`(298 (y - 16) + 409 e + 128) >> 8` and so on), rewritten to
/// fit i16 lanes exactly. Each product is split as `256 a + b` with
/// `floor((256 a + b) / 256) = a + floor(b / 256)`:
/// - red   `c + 409 e = 256 (y' + e)  + (42 y' + 153 e + 128)`,
/// - green `c - 100 d - 208 e = 256 (y' - e) + (42 y' - 100 d + 48 e + 128)`,
/// - blue  `c + 516 d = 256 (y' + 2 d) + (42 y' + 4 d + 128)`,
///
/// with `y' = y - 16`, `d = u - 128`, `e = v - 128`, `c = 298 y' + 128`. Bit budget: the
/// brackets lie within -20128..29597, -19388..29062 and -1056..10674, and the sums within
/// -277..534: all i16, no overflow. `>>` is arithmetic (floor), as in the i32 formula;
/// results saturate to 0..=255.
///
/// # Panics
/// When `y`, `u` or `v` holds fewer pixels than `out`.
#[inline(never)]
pub fn yuv_to_bgrx(y: &[u8], u: &[u8], v: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let n = out.len();
    let (y, u, v) = (&y[..n], &u[..n], &v[..n]);
    for i in 0..n {
        let (l, d, e) = (y[i] as i16 - 16, u[i] as i16 - 128, v[i] as i16 - 128);
        let base = 42 * l + 128;
        let r = l + e + ((base + 153 * e) >> 8);
        let g = l - e + ((base - 100 * d + 48 * e) >> 8);
        let b = l + 2 * d + ((base + 4 * d) >> 8);
        out[i] = [b.clamp(0, 255) as u8, g.clamp(0, 255) as u8, r.clamp(0, 255) as u8, 255];
    }
}

/// A 24-bit row to canvas pixels: memory order B, G, R (DRM `RGB888`) as it is, or with
/// `SWAP` R, G, B (DRM `BGR888`).
///
/// # Panics
/// When `src` holds fewer pixels than `out`.
#[inline(never)]
pub fn rgb24_to_bgrx<const SWAP: bool>(src: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let src = &src.as_chunks::<3>().0[..out.len()];
    for (o, &[a, b, c]) in out.iter_mut().zip(src) {
        *o = if SWAP { [c, b, a, 255] } else { [a, b, c, 255] };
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
    for (o, &[b, g, r, _]) in out.iter_mut().zip(src) {
        *o = [b, g, r, 255];
    }
}

/// An RGB565 row to canvas pixels, bits replicated as [`crate::raster::format`] does.
///
/// # Panics
/// When `src` holds fewer pixels than `out`.
#[inline(never)]
pub fn rgb565_to_bgrx(src: &[u8], out: &mut [u8]) {
    let out = out.as_chunks_mut::<4>().0;
    let src = &src.as_chunks::<2>().0[..out.len()];
    for (o, s) in out.iter_mut().zip(src) {
        let [r, g, b] = rgb565_to_rgb(u16::from_le_bytes(*s));
        *o = [b, g, r, 255];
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
