//! Pixel formats of camera and framebuffer memory, to and from [`Rgb`] / [`Gray`].
//!
//! Names follow libcamera, which uses DRM fourcc semantics: the name lists components from
//! the most significant end of a little-endian word, so memory order is reversed.
//! `Bgr888` is stored R, G, B in memory and `Rgb888` is B, G, R; `Xrgb8888` is B, G, R, X;
//! `Rgb565` is a little-endian u16 `rrrrrggg gggbbbbb`. (Getting this backwards swaps red and
//! blue silently; the tests pin each layout byte by byte.)
//!
//! YUV is BT.601 limited range (Y 16..235, chroma 16..240), what sensors and V4L2 drivers
//! deliver by default. The integer formulas are the usual Q8 ones (as in libyuv): products
//! fit in i32, `>>` is an arithmetic shift (rounds toward minus infinity after the +128
//! bias, so halves round up) and results saturate to 0..=255.
//!
//! The per-pixel formulas (`yuv_to_rgb`, `y_to_gray`, `rgb565_to_rgb`,
//! `super::luma`) are the one definition: [`scalar`], the oracle, applies them pixel by
//! pixel; [`lanes`], which [`to_rgb`] and [`to_gray`] use, is the same arithmetic laid out for
//! the vectorizer (row by row, bit-identical, checked by the tests on every target and by
//! `qemu/neon-check` in the device build). Each converts one row; the frame functions here
//! check the buffers and walk the rows at their stride.

pub mod lanes;
pub mod scalar;

use super::{byte_len, Gray, RasterError, Rgb};

/// A pixel layout in memory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum PixelFormat {
    /// Packed 4:2:2, bytes Y0 U Y1 V per pixel pair. One plane; even width.
    Yuyv,
    /// Planar 4:2:0: a Y plane, then a plane of interleaved U V at half resolution.
    /// Two planes (they may share one buffer); even width and height.
    Nv12,
    /// 24-bit, memory order R, G, B (DRM `BGR888`).
    Bgr888,
    /// 24-bit, memory order B, G, R (DRM `RGB888`).
    Rgb888,
    /// 16-bit little endian, red in the top 5 bits (DRM `RGB565`).
    Rgb565,
    /// 32-bit, memory order B, G, R, X (DRM `XRGB8888`, the usual fbdev layout).
    Xrgb8888,
}

impl PixelFormat {
    /// Bytes per pixel of the first plane (for YUV formats: per luma sample).
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Yuyv | PixelFormat::Rgb565 => 2,
            PixelFormat::Nv12 => 1,
            PixelFormat::Bgr888 | PixelFormat::Rgb888 => 3,
            PixelFormat::Xrgb8888 => 4,
        }
    }
}

/// One plane of a frame buffer: its bytes and the distance between row starts.
#[derive(Debug, Clone, Copy)]
pub struct Plane<'a> {
    /// The plane's bytes, from the first row.
    pub data: &'a [u8],
    /// Bytes from one row start to the next (at least the row's own length).
    pub stride: usize,
}

/// Checks that `plane` holds `rows` rows of `row_bytes` and returns row `y`'s bytes.
fn rows<'a>(
    plane: &Plane<'a>,
    row_bytes: usize,
    rows: usize,
    what: &'static str,
) -> Result<impl Iterator<Item = &'a [u8]> + 'a, RasterError> {
    let stride = plane.stride;
    let needed = if rows == 0 {
        0
    } else {
        stride
            .checked_mul(rows - 1)
            .and_then(|n| n.checked_add(row_bytes))
            .ok_or(RasterError::TooLarge { width: row_bytes, height: rows, channels: 1 })?
    };
    if stride < row_bytes || plane.data.len() < needed {
        return Err(RasterError::BufferSize { what, needed: needed.max(row_bytes), len: plane.data.len() });
    }
    let data = plane.data;
    Ok((0..rows).map(move |y| &data[y * stride..y * stride + row_bytes]))
}

fn one_plane<'a, 'p>(format: PixelFormat, planes: &'p [Plane<'a>], w: usize, h: usize) -> Result<&'p Plane<'a>, RasterError> {
    match planes {
        [p] => Ok(p),
        _ => Err(RasterError::Layout { format, reason: "expects exactly one plane", width: w, height: h }),
    }
}

/// Saturates to a byte.
#[inline(always)]
fn clamp_u8(v: i32) -> u8 {
    v.clamp(0, 255) as u8
}

/// BT.601 limited-range YUV to RGB, Q8 (coefficients 298, 409, 100, 208, 516): the one
/// definition every YUV path uses (the row converters here, the viewfinder's fused
/// convert-and-scale in `ui`).
#[inline(always)]
pub(crate) fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (y as i32 - 16) + 128;
    let d = u as i32 - 128;
    let e = v as i32 - 128;
    [clamp_u8((c + 409 * e) >> 8), clamp_u8((c - 100 * d - 208 * e) >> 8), clamp_u8((c + 516 * d) >> 8)]
}

/// Limited-range luma Y' 16..235 to full-range grey 0..255, in Q8 (298/256 = 255/219, as the
/// RGB path scales it), saturating: the grey of a YUV pixel with no colour work.
#[inline(always)]
pub(crate) fn y_to_gray(y: u8) -> u8 {
    clamp_u8((298 * (y as i32 - 16) + 128) >> 8)
}

/// One little-endian RGB565 pixel to RGB, each channel's top bits replicated into the bottom
/// ones, so 31 -> 255 and 0 -> 0.
#[inline(always)]
pub(crate) fn rgb565_to_rgb(lo: u8, hi: u8) -> [u8; 3] {
    let v = u16::from_le_bytes([lo, hi]);
    let (r, g, b) = ((v >> 11) as u8, ((v >> 5) & 63) as u8, (v & 31) as u8);
    [r << 3 | r >> 2, g << 2 | g >> 4, b << 3 | b >> 2]
}

/// One implementation of the row converters: [`scalar::Scalar`] (the oracle) or
/// [`lanes::Lanes`]. A packed RGB layout is `BPP` bytes a pixel with red at byte `R`, green
/// at byte 1 and blue at byte `B`.
pub(crate) trait Rows {
    /// A YUYV row (`2 w` bytes) to RGB (`3 w`).
    fn yuyv_rgb(src: &[u8], dst: &mut [u8]);
    /// An NV12 luma row (`w`) and its chroma row (`w`: U, V pairs) to RGB (`3 w`).
    fn nv12_rgb(y: &[u8], uv: &[u8], dst: &mut [u8]);
    /// A packed RGB row (`BPP w`) to RGB (`3 w`).
    fn packed_rgb<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]);
    /// A YUYV row (`2 w`) to grey (`w`).
    fn yuyv_gray(src: &[u8], dst: &mut [u8]);
    /// A luma row (`w`) to grey (`w`).
    fn y_gray(src: &[u8], dst: &mut [u8]);
    /// A packed RGB row (`BPP w`) to grey (`w`), [`super::luma`].
    fn packed_gray<const BPP: usize, const R: usize, const B: usize>(src: &[u8], dst: &mut [u8]);
}

/// Converts a buffer in `format` to RGB, with the vector-friendly row converters
/// ([`lanes`]); [`scalar::to_rgb`] is the oracle it equals bit for bit.
///
/// Errors when the plane count, the dimensions (YUV needs even ones) or a buffer's size do
/// not fit the format.
pub fn to_rgb(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Rgb, RasterError> {
    convert_rgb::<lanes::Lanes>(format, width, height, planes)
}

/// Converts a buffer in `format` to grey, with the vector-friendly row converters
/// ([`lanes`]); [`scalar::to_gray`] is the oracle. For YUV formats this is the Y plane
/// expanded from limited to full range (no colour work: the fast path for registration);
/// for RGB formats it is `super::luma` of each pixel, as [`Rgb::to_gray`].
pub fn to_gray(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Gray, RasterError> {
    convert_gray::<lanes::Lanes>(format, width, height, planes)
}

fn convert_rgb<K: Rows>(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Rgb, RasterError> {
    byte_len(width, height, 3)?;
    let row_px = byte_len(width, format.bytes_per_pixel(), 1)?;
    let mut out = Rgb::new(width, height);
    let w3 = width * 3;
    let dst_rows = out.as_mut_slice().chunks_exact_mut(w3.max(1));
    match format {
        PixelFormat::Yuyv => {
            even_width(format, width, height)?;
            let p = one_plane(format, planes, width, height)?;
            rows(p, row_px, height, "YUYV plane")?.zip(dst_rows).for_each(|(s, d)| K::yuyv_rgb(s, d));
        }
        PixelFormat::Nv12 => {
            let (luma, chroma) = nv12_planes(planes, width, height)?;
            let uv_rows: Vec<&[u8]> = rows(chroma, width, height / 2, "NV12 UV plane")?.collect();
            for (y, (s, d)) in rows(luma, width, height, "NV12 Y plane")?.zip(dst_rows).enumerate() {
                K::nv12_rgb(s, uv_rows[y / 2], d);
            }
        }
        PixelFormat::Bgr888 | PixelFormat::Rgb888 | PixelFormat::Rgb565 | PixelFormat::Xrgb8888 => {
            let p = one_plane(format, planes, width, height)?;
            let src_rows = rows(p, row_px, height, "RGB plane")?.zip(dst_rows);
            match format {
                // Memory order R, G, B already: a copy.
                PixelFormat::Bgr888 => src_rows.for_each(|(s, d)| d.copy_from_slice(s)),
                PixelFormat::Rgb888 => src_rows.for_each(|(s, d)| K::packed_rgb::<3, 2, 0>(s, d)),
                PixelFormat::Xrgb8888 => src_rows.for_each(|(s, d)| K::packed_rgb::<4, 2, 0>(s, d)),
                // A screen format, which cameras do not deliver: the oracle serves both.
                _ => src_rows.for_each(|(s, d)| scalar::rgb565_rgb(s, d)),
            }
        }
    }
    Ok(out)
}

fn convert_gray<K: Rows>(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Gray, RasterError> {
    byte_len(width, height, 1)?;
    let row_px = byte_len(width, format.bytes_per_pixel(), 1)?;
    let mut out = Gray::new(width, height);
    let dst_rows = out.as_mut_slice().chunks_exact_mut(width.max(1));
    match format {
        PixelFormat::Yuyv => {
            even_width(format, width, height)?;
            let p = one_plane(format, planes, width, height)?;
            rows(p, row_px, height, "YUYV plane")?.zip(dst_rows).for_each(|(s, d)| K::yuyv_gray(s, d));
        }
        PixelFormat::Nv12 => {
            let (luma, _) = nv12_planes(planes, width, height)?;
            rows(luma, width, height, "NV12 Y plane")?.zip(dst_rows).for_each(|(s, d)| K::y_gray(s, d));
        }
        PixelFormat::Bgr888 | PixelFormat::Rgb888 | PixelFormat::Xrgb8888 => {
            let p = one_plane(format, planes, width, height)?;
            let src_rows = rows(p, row_px, height, "RGB plane")?.zip(dst_rows);
            match format {
                PixelFormat::Bgr888 => src_rows.for_each(|(s, d)| K::packed_gray::<3, 0, 2>(s, d)),
                PixelFormat::Rgb888 => src_rows.for_each(|(s, d)| K::packed_gray::<3, 2, 0>(s, d)),
                _ => src_rows.for_each(|(s, d)| K::packed_gray::<4, 2, 0>(s, d)),
            }
        }
        PixelFormat::Rgb565 => return Ok(convert_rgb::<K>(format, width, height, planes)?.to_gray()),
    }
    Ok(out)
}

/// Checks that `planes` hold a `width x height` picture in `format` (plane count, even
/// dimensions where chroma is subsampled, every row inside its plane): the checks the
/// converters make, for code that reads the planes row by row itself (the viewfinder).
pub(crate) fn check_planes(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<(), RasterError> {
    // `rows` checks every row's extent when called; the rows themselves are not needed here.
    let row_px = byte_len(width, format.bytes_per_pixel(), 1)?;
    match format {
        PixelFormat::Yuyv => {
            even_width(format, width, height)?;
            let _ = rows(one_plane(format, planes, width, height)?, row_px, height, "YUYV plane")?;
        }
        PixelFormat::Nv12 => {
            let (luma, chroma) = nv12_planes(planes, width, height)?;
            let _ = rows(luma, width, height, "NV12 Y plane")?;
            let _ = rows(chroma, width, height / 2, "NV12 UV plane")?;
        }
        PixelFormat::Bgr888 | PixelFormat::Rgb888 | PixelFormat::Rgb565 | PixelFormat::Xrgb8888 => {
            let _ = rows(one_plane(format, planes, width, height)?, row_px, height, "RGB plane")?;
        }
    }
    Ok(())
}

fn even_width(format: PixelFormat, width: usize, height: usize) -> Result<(), RasterError> {
    if width.is_multiple_of(2) {
        Ok(())
    } else {
        Err(RasterError::Layout { format, reason: "width must be even", width, height })
    }
}

fn nv12_planes<'p, 'a>(planes: &'p [Plane<'a>], width: usize, height: usize) -> Result<(&'p Plane<'a>, &'p Plane<'a>), RasterError> {
    let format = PixelFormat::Nv12;
    if !width.is_multiple_of(2) || !height.is_multiple_of(2) {
        return Err(RasterError::Layout { format, reason: "width and height must be even", width, height });
    }
    match planes {
        [y, uv] => Ok((y, uv)),
        _ => Err(RasterError::Layout { format, reason: "expects two planes (Y, UV)", width, height }),
    }
}

/// Encodes RGB into `format`, packed rows (stride = width x bytes per pixel), for a screen or
/// a recorded buffer. RGB565 truncates each channel to its top bits (no dithering).
///
/// YUV formats are not produced (nothing on the device needs them): they give a `Layout` error.
pub fn from_rgb(format: PixelFormat, img: &Rgb) -> Result<Vec<u8>, RasterError> {
    let bpp = format.bytes_per_pixel();
    let mut out = Vec::with_capacity(byte_len(img.width(), img.height(), bpp)?);
    for p in img.as_slice().chunks_exact(3) {
        let (r, g, b) = (p[0], p[1], p[2]);
        match format {
            PixelFormat::Bgr888 => out.extend_from_slice(&[r, g, b]),
            PixelFormat::Rgb888 => out.extend_from_slice(&[b, g, r]),
            PixelFormat::Xrgb8888 => out.extend_from_slice(&[b, g, r, 0xff]),
            PixelFormat::Rgb565 => {
                let v = (r as u16 >> 3) << 11 | (g as u16 >> 2) << 5 | b as u16 >> 3;
                out.extend_from_slice(&v.to_le_bytes());
            }
            PixelFormat::Yuyv | PixelFormat::Nv12 => {
                return Err(RasterError::Layout { format, reason: "encoding to YUV is not supported", width: img.width(), height: img.height() });
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
