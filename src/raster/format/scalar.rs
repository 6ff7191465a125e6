//! The oracle: each output pixel computed alone from the per-pixel formulas of
//! [`super`], in plain safe loops. [`super::lanes`] must equal it bit for bit.

use super::{convert_gray, convert_rgb, rgb565_to_rgb, y_to_gray, yuv_to_rgb, Plane, PixelFormat, Rows};
use crate::raster::{luma, Gray, RasterError, Rgb};

/// The oracle row converters (see `Rows`).
pub struct Scalar;

/// [`super::to_rgb`] through the oracle row converters.
pub fn to_rgb(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Rgb, RasterError> {
    convert_rgb::<Scalar>(format, width, height, planes)
}

/// [`super::to_gray`] through the oracle row converters.
pub fn to_gray(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Gray, RasterError> {
    convert_gray::<Scalar>(format, width, height, planes)
}

/// A YUYV row to RGB: bytes Y0 U Y1 V give two pixels sharing U and V.
///
/// # Panics
/// When `dst` is not `3 w` bytes for `src` of `2 w` bytes (`w` even).
pub fn yuyv_rgb(src: &[u8], dst: &mut [u8]) {
    assert!(src.len().is_multiple_of(4) && dst.len() * 2 == src.len() * 3, "yuyv_rgb row lengths");
    for (q, d) in src.chunks_exact(4).zip(dst.chunks_exact_mut(6)) {
        d[..3].copy_from_slice(&yuv_to_rgb(q[0], q[1], q[3]));
        d[3..].copy_from_slice(&yuv_to_rgb(q[2], q[1], q[3]));
    }
}

/// An NV12 luma row and its chroma row (U, V for each pixel pair) to RGB.
///
/// # Panics
/// When the rows are not `w`, `w` and `3 w` bytes (`w` even).
pub fn nv12_rgb(y: &[u8], uv: &[u8], dst: &mut [u8]) {
    assert!(y.len().is_multiple_of(2) && uv.len() == y.len() && dst.len() == 3 * y.len(), "nv12_rgb row lengths");
    for (x, d) in dst.chunks_exact_mut(3).enumerate() {
        let c = x & !1;
        d.copy_from_slice(&yuv_to_rgb(y[x], uv[c], uv[c + 1]));
    }
}

/// A packed RGB row (`BPP` bytes a pixel, red at byte `R`, green at 1, blue at `B`) to RGB.
///
/// # Panics
/// When `dst` does not hold 3 bytes for each `BPP` of `src`.
pub fn packed_rgb<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]) {
    assert!(src.len().is_multiple_of(BPP) && dst.len() / 3 == src.len() / BPP && dst.len().is_multiple_of(3), "packed_rgb row lengths");
    for (s, d) in src.chunks_exact(BPP).zip(dst.chunks_exact_mut(3)) {
        d.copy_from_slice(&[s[R], s[1], s[B]]);
    }
}

/// An RGB565 row (little-endian u16 pixels) to RGB.
///
/// # Panics
/// When `dst` does not hold 3 bytes for each 2 of `src`.
pub fn rgb565_rgb(src: &[u8], dst: &mut [u8]) {
    assert!(src.len().is_multiple_of(2) && dst.len() == src.len() / 2 * 3, "rgb565_rgb row lengths");
    for (s, d) in src.chunks_exact(2).zip(dst.chunks_exact_mut(3)) {
        d.copy_from_slice(&rgb565_to_rgb(s[0], s[1]));
    }
}

/// A YUYV row to grey: every other byte is a luma sample.
///
/// # Panics
/// When `src` is not `2 w` bytes for `dst` of `w` (`w` even).
pub fn yuyv_gray(src: &[u8], dst: &mut [u8]) {
    assert!(src.len() == 2 * dst.len() && dst.len().is_multiple_of(2), "yuyv_gray row lengths");
    for (d, s) in dst.iter_mut().zip(src.iter().step_by(2)) {
        *d = y_to_gray(*s);
    }
}

/// A luma row to full-range grey.
///
/// # Panics
/// When the rows differ in length.
pub fn y_gray(src: &[u8], dst: &mut [u8]) {
    assert_eq!(src.len(), dst.len(), "y_gray row lengths");
    for (d, s) in dst.iter_mut().zip(src) {
        *d = y_to_gray(*s);
    }
}

/// A packed RGB row (as [`packed_rgb`]) to grey.
///
/// # Panics
/// When `src` is not `BPP` bytes for each of `dst`.
pub fn packed_gray<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]) {
    assert_eq!(src.len(), BPP * dst.len(), "packed_gray row lengths");
    for (s, d) in src.chunks_exact(BPP).zip(dst.iter_mut()) {
        *d = luma(s[R], s[1], s[B]);
    }
}

impl Rows for Scalar {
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
