//! The vector-friendly row converters: the arithmetic of [`super::scalar`], laid out so LLVM
//! vectorizes it (NEON `vld3`/`vld4` de-interleaving loads, widening multiplies, `vst3`
//! stores on the device). No `unsafe`; lengths are checked once per row, then loops run over
//! exact-size chunks.
//!
//! LLVM turns a loop into NEON's interleaving loads and stores (`vld2/3/4`, `vst2/3/4`) only
//! when each element moves whole between a packed and a planar layout, every member used;
//! byte shuffles within a pixel (R and B swapped, YUYV's Y0 U Y1 V to pairs) become lane
//! moves. So rows go through blocks of [`BLOCK`] pixels in planar form on the stack:
//! de-interleave, compute per plane, interleave.
//!
//! YUV to RGB is the oracle's Q8 arithmetic regrouped to fit i16 lanes exactly (see
//! `yuv_pair`: eight pixels a NEON operation instead of four in i32): luma pairs with
//! their chroma pair in, planar R, G, B out, then packed. Grey needs no colour: the luma
//! scaling fits u16 lanes exactly (see `y_gray_u16`), as does `crate::raster::luma`.

use super::Rows;

/// Whether four-byte pixels go through planes ([`deinterleave`]). On 32-bit ARM that is
/// `vld4`, and it takes XRGB8888 to RGB from 5.2 to 1.9 instructions a pixel; x86 has no
/// interleaving loads, and there the planes are byte shuffles, slower than the plain loop
/// (0.57 against 0.36 ms a 640x480 frame to RGB on the host).
const PLANAR4: bool = cfg!(target_arch = "arm");

/// Pixels a YUV block holds: small enough for the stack, a multiple of every vector width.
pub const BLOCK: usize = 256;

/// The vector-friendly row converters (see `Rows`).
pub struct Lanes;

/// Full-range grey of a limited-range luma sample, given as `y - 16` saturated at 0 (in
/// whichever lanes the caller has it), in u16 lanes: the same value as
/// [`super::y_to_gray`]. For `y >= 16`, `(298 (y - 16) + 128) >> 8` is
/// `(149 (y - 16) + 64) >> 7` (both sides halved), at most 149 x 239 + 64 = 35675; below 16
/// both are 0 (the oracle's negative sum saturates, and 64 >> 7 is 0).
#[inline(always)]
fn y_gray_u16(y_minus_16: u16) -> u8 {
    ((149 * y_minus_16 + 64) >> 7).min(255) as u8
}

/// [`crate::raster::luma`] in u16 lanes: 77 r + 150 g + 29 b + 128 is at most 65408.
#[inline(always)]
fn luma_u16(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u16 + 150 * g as u16 + 29 * b as u16 + 128) >> 8) as u8
}

/// The channels of a block of packed pixels, de-interleaved into planes (`vld3`, `vld4`: all
/// `BPP` planes are written, XRGB's X too, so the loads have no gap and vectorize). Planes
/// as a slice of `BPP`, spelt out per count: a loop over the channels would not vectorize.
#[inline(always)]
fn deinterleave<const BPP: usize>(src: &[[u8; BPP]], planes: &mut [[u8; BLOCK]]) {
    let n = src.len();
    match planes {
        [p0, p1, p2] => {
            let (p0, p1, p2) = (&mut p0[..n], &mut p1[..n], &mut p2[..n]);
            for j in 0..n {
                let s = src[j].as_slice();
                (p0[j], p1[j], p2[j]) = (s[0], s[1], s[2]);
            }
        }
        [p0, p1, p2, p3] => {
            let (p0, p1, p2, p3) = (&mut p0[..n], &mut p1[..n], &mut p2[..n], &mut p3[..n]);
            for j in 0..n {
                let s = src[j].as_slice();
                (p0[j], p1[j], p2[j], p3[j]) = (s[0], s[1], s[2], s[3]);
            }
        }
        _ => unreachable!("packed pixels have 3 or 4 bytes"),
    }
}

/// Saturates an i16 to a byte (`vqmovun.s16` on the device).
#[inline(always)]
fn sat(v: i16) -> u8 {
    v.clamp(0, 255) as u8
}

/// [`super::yuv_to_rgb`] of a pixel pair sharing U and V, in i16 lanes, bit for bit.
///
/// The oracle's sums need 18 bits. With `a = y - 16`, `d = u - 128`, `e = v - 128`, each
/// channel `(298 a + k + 128) >> 8` splits into whole multiples of 256 and a small rest:
/// `298 a = 256 a + 42 a`, `409 e = 512 e - 103 e`, `-208 e = -256 e + 48 e`,
/// `516 d = 512 d + 4 d`, so (floor division by 256 is the arithmetic shift, and an integer
/// added outside a floor comes out of it)
///
/// - R = a + 2 e + ((42 a - 103 e + 128) >> 8), the rest within -13625 ..= 23350,
/// - G = a - e + ((42 a - 100 d + 48 e + 128) >> 8), within -19388 ..= 29062,
/// - B = a + 2 d + ((42 a + 4 d + 128) >> 8), within -1056 ..= 10674,
///
/// each term and total inside i16 (the totals within -600 ..= 600 before saturating).
#[inline(always)]
fn yuv_pair(y: [u8; 2], [u, v]: [u8; 2]) -> ([u8; 2], [u8; 2], [u8; 2]) {
    let (d, e) = (u as i16 - 128, v as i16 - 128);
    // The constant parts of a and 42 a (-16 and -672) go into the pair's terms.
    let (r_whole, r_rest) = (2 * e - 16, -544 - 103 * e);
    let (g_whole, g_rest) = (-e - 16, -544 - 100 * d + 48 * e);
    let (b_whole, b_rest) = (2 * d - 16, -544 + 4 * d);
    let px = |y: u8| {
        let (y, t) = (y as i16, 42 * y as i16);
        (sat(y + r_whole + ((t + r_rest) >> 8)), sat(y + g_whole + ((t + g_rest) >> 8)), sat(y + b_whole + ((t + b_rest) >> 8)))
    };
    let (p, q) = (px(y[0]), px(y[1]));
    ([p.0, q.0], [p.1, q.1], [p.2, q.2])
}

/// RGB of a block from luma pairs and their chroma pairs: planar R, G, B first (two-byte
/// interleaved stores), then packed (`vst3`). LLVM interleaves at most four ways, so the
/// six bytes a pair gives cannot be stored at once.
#[inline(always)]
fn yuv_block(ys: &[[u8; 2]], cs: &[[u8; 2]], dst: &mut [[u8; 3]], planes: &mut [[[u8; 2]; BLOCK / 2]; 3]) {
    let n = ys.len();
    let [r, g, b] = planes;
    let (r2, g2, b2, cs) = (&mut r[..n], &mut g[..n], &mut b[..n], &cs[..n]);
    for j in 0..n {
        (r2[j], g2[j], b2[j]) = yuv_pair(ys[j], cs[j]);
    }
    interleave(r.as_flattened(), g.as_flattened(), b.as_flattened(), &mut dst[..2 * n]);
}

/// `dst[i] = [a[i], b[i], c[i]]` (`vst3`).
#[inline(always)]
fn interleave(a: &[u8], b: &[u8], c: &[u8], dst: &mut [[u8; 3]]) {
    let n = dst.len();
    let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
    for i in 0..n {
        dst[i] = [a[i], b[i], c[i]];
    }
}

/// A YUYV row to RGB; bit-identical to [`super::scalar::yuyv_rgb`].
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn yuyv_rgb(src: &[u8], dst: &mut [u8]) {
    assert!(src.len().is_multiple_of(4) && dst.len() * 2 == src.len() * 3, "yuyv_rgb row lengths");
    let (mut ys, mut cs) = ([[0u8; 2]; BLOCK / 2], [[0u8; 2]; BLOCK / 2]);
    let mut planes = [[[0u8; 2]; BLOCK / 2]; 3];
    for (s, d) in src.as_chunks::<4>().0.chunks(BLOCK / 2).zip(dst.as_chunks_mut::<3>().0.chunks_mut(BLOCK)) {
        // Y0 U Y1 V into luma pairs and chroma pairs, as words (`vld4`, `vshll`, `vorr`).
        let n = s.len();
        let (ys2, cs2) = (&mut ys[..n], &mut cs[..n]);
        for j in 0..n {
            let [y0, u, y1, v] = s[j];
            let (w0, w1) = (u16::from_le_bytes([y0, u]), u16::from_le_bytes([y1, v]));
            ys2[j] = ((w0 & 0xff) | (w1 << 8)).to_le_bytes();
            cs2[j] = ((w0 >> 8) | (w1 & 0xff00)).to_le_bytes();
        }
        yuv_block(&ys[..n], &cs[..n], d, &mut planes);
    }
}

/// An NV12 luma row and its chroma row to RGB; bit-identical to [`super::scalar::nv12_rgb`].
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn nv12_rgb(y: &[u8], uv: &[u8], dst: &mut [u8]) {
    assert!(y.len().is_multiple_of(2) && uv.len() == y.len() && dst.len() == 3 * y.len(), "nv12_rgb row lengths");
    let mut planes = [[[0u8; 2]; BLOCK / 2]; 3];
    let blocks = y.as_chunks::<2>().0.chunks(BLOCK / 2).zip(uv.as_chunks::<2>().0.chunks(BLOCK / 2));
    for ((ys, cs), d) in blocks.zip(dst.as_chunks_mut::<3>().0.chunks_mut(BLOCK)) {
        yuv_block(ys, cs, d, &mut planes);
    }
}

/// A packed RGB row to RGB; bit-identical to [`super::scalar::packed_rgb`]: blocks
/// de-interleaved into planes (`vld3`/`vld4`), interleaved in the new order (`vst3`).
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn packed_rgb<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]) {
    let (s, d) = (src.as_chunks::<BPP>(), dst.as_chunks_mut::<3>());
    assert!(s.1.is_empty() && d.1.is_empty() && s.0.len() == d.0.len(), "packed_rgb row lengths");
    if BPP == 4 && !PLANAR4 {
        for (s, d) in s.0.iter().zip(d.0) {
            *d = [s[R], s[1], s[B]];
        }
        return;
    }
    let mut planes = [[0u8; BLOCK]; BPP];
    for (s, d) in s.0.chunks(BLOCK).zip(d.0.chunks_mut(BLOCK)) {
        deinterleave(s, &mut planes);
        interleave(&planes[R], &planes[1], &planes[B], d);
    }
}

/// A YUYV row to grey; bit-identical to [`super::scalar::yuyv_gray`]. The row read as words,
/// luma in the low byte (`vld1.16`, one `vst1.8`).
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn yuyv_gray(src: &[u8], dst: &mut [u8]) {
    assert!(src.len() == 2 * dst.len() && dst.len().is_multiple_of(2), "yuyv_gray row lengths");
    for (s, d) in src.as_chunks::<2>().0.iter().zip(dst.iter_mut()) {
        *d = y_gray_u16((u16::from_le_bytes(*s) & 0xff).saturating_sub(16));
    }
}

/// A luma row to grey; bit-identical to [`super::scalar::y_gray`].
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn y_gray(src: &[u8], dst: &mut [u8]) {
    assert_eq!(src.len(), dst.len(), "y_gray row lengths");
    for (s, d) in src.iter().zip(dst.iter_mut()) {
        *d = y_gray_u16(s.saturating_sub(16) as u16);
    }
}

/// A packed RGB row to grey; bit-identical to [`super::scalar::packed_gray`] (three bytes
/// a pixel straight through `vld3`; four through planes on ARM, see `PLANAR4`).
///
/// # Panics
/// As the oracle.
#[inline(never)]
pub fn packed_gray<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]) {
    assert_eq!(src.len(), BPP * dst.len(), "packed_gray row lengths");
    let src = src.as_chunks::<BPP>().0;
    if BPP == 3 || !PLANAR4 {
        for (s, d) in src.iter().zip(dst.iter_mut()) {
            *d = luma_u16(s[R], s[1], s[B]);
        }
        return;
    }
    let mut planes = [[0u8; BLOCK]; BPP];
    for (s, d) in src.chunks(BLOCK).zip(dst.chunks_mut(BLOCK)) {
        deinterleave(s, &mut planes);
        let (r, g, b) = (&planes[R][..d.len()], &planes[1][..d.len()], &planes[B][..d.len()]);
        for i in 0..d.len() {
            d[i] = luma_u16(r[i], g[i], b[i]);
        }
    }
}

impl Rows for Lanes {
    fn yuyv_rgb(src: &[u8], dst: &mut [u8]) {
        yuyv_rgb(src, dst)
    }
    fn nv12_rgb(y: &[u8], uv: &[u8], dst: &mut [u8]) {
        nv12_rgb(y, uv, dst)
    }
    fn packed_rgb<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]) {
        packed_rgb::<BPP, R, B>(src, dst)
    }
    fn yuyv_gray(src: &[u8], dst: &mut [u8]) {
        yuyv_gray(src, dst)
    }
    fn y_gray(src: &[u8], dst: &mut [u8]) {
        y_gray(src, dst)
    }
    fn packed_gray<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]) {
        packed_gray::<BPP, R, B>(src, dst)
    }
}
