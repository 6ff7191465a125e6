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

fn clamp_u8(v: i32) -> u8 {
    v.clamp(0, 255) as u8
}

/// BT.601 limited-range YUV to RGB, Q8 (coefficients 298, 409, 100, 208, 516).
pub(crate) fn yuv_to_rgb(y: u8, u: u8, v: u8) -> [u8; 3] {
    let c = 298 * (y as i32 - 16) + 128;
    let d = u as i32 - 128;
    let e = v as i32 - 128;
    [clamp_u8((c + 409 * e) >> 8), clamp_u8((c - 100 * d - 208 * e) >> 8), clamp_u8((c + 516 * d) >> 8)]
}

/// Converts a buffer in `format` to RGB.
///
/// Errors when the plane count, the dimensions (YUV needs even ones) or a buffer's size do
/// not fit the format.
pub fn to_rgb(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Rgb, RasterError> {
    byte_len(width, height, 3)?;
    let row_px = byte_len(width, format.bytes_per_pixel(), 1)?;
    let mut out = Rgb::new(width, height);
    let w3 = width * 3;
    match format {
        PixelFormat::Yuyv => {
            if !width.is_multiple_of(2) {
                return Err(RasterError::Layout { format, reason: "width must be even", width, height });
            }
            let p = one_plane(format, planes, width, height)?;
            for (y, src) in rows(p, row_px, height, "YUYV plane")?.enumerate() {
                let dst = &mut out.as_mut_slice()[y * w3..(y + 1) * w3];
                for (q, d) in src.chunks_exact(4).zip(dst.chunks_exact_mut(6)) {
                    d[..3].copy_from_slice(&yuv_to_rgb(q[0], q[1], q[3]));
                    d[3..].copy_from_slice(&yuv_to_rgb(q[2], q[1], q[3]));
                }
            }
        }
        PixelFormat::Nv12 => {
            let (luma, chroma) = nv12_planes(planes, width, height)?;
            let uv_rows: Vec<&[u8]> = rows(chroma, width, height / 2, "NV12 UV plane")?.collect();
            for (y, src) in rows(luma, width, height, "NV12 Y plane")?.enumerate() {
                let uv = uv_rows[y / 2];
                let dst = &mut out.as_mut_slice()[y * w3..(y + 1) * w3];
                for (x, d) in dst.chunks_exact_mut(3).enumerate() {
                    let c = x & !1;
                    d.copy_from_slice(&yuv_to_rgb(src[x], uv[c], uv[c + 1]));
                }
            }
        }
        PixelFormat::Bgr888 | PixelFormat::Rgb888 | PixelFormat::Rgb565 | PixelFormat::Xrgb8888 => {
            let p = one_plane(format, planes, width, height)?;
            let bpp = format.bytes_per_pixel();
            for (y, src) in rows(p, row_px, height, "RGB plane")?.enumerate() {
                let dst = &mut out.as_mut_slice()[y * w3..(y + 1) * w3];
                for (s, d) in src.chunks_exact(bpp).zip(dst.chunks_exact_mut(3)) {
                    d.copy_from_slice(&match format {
                        PixelFormat::Bgr888 => [s[0], s[1], s[2]],
                        PixelFormat::Rgb565 => rgb565_to_rgb(u16::from_le_bytes([s[0], s[1]])),
                        _ => [s[2], s[1], s[0]], // Rgb888 and Xrgb8888: B, G, R in memory.
                    });
                }
            }
        }
    }
    Ok(out)
}

/// One RGB565 value as RGB, each channel's top bits replicated into the bottom ones, so
/// 31 -> 255 and 0 -> 0.
pub(crate) fn rgb565_to_rgb(v: u16) -> [u8; 3] {
    let (r, g, b) = ((v >> 11) as u8, ((v >> 5) & 63) as u8, (v & 31) as u8);
    [r << 3 | r >> 2, g << 2 | g >> 4, b << 3 | b >> 2]
}

/// Checks that `planes` hold a `width x height` picture in `format` (plane count, even
/// dimensions where chroma is subsampled, every row inside its plane), the checks
/// [`to_rgb`] makes, for code that reads the planes row by row itself.
pub(crate) fn check_planes(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<(), RasterError> {
    // rows() checks the sizes as it is called; its iterator is not needed here.
    let row_px = byte_len(width, format.bytes_per_pixel(), 1)?;
    match format {
        PixelFormat::Yuyv => {
            if !width.is_multiple_of(2) {
                return Err(RasterError::Layout { format, reason: "width must be even", width, height });
            }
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

/// Converts a buffer in `format` to grey. For YUV formats this is the Y plane expanded from
/// limited to full range (no colour work: the fast path for registration); for RGB formats
/// it is [`Rgb::to_gray`].
pub fn to_gray(format: PixelFormat, width: usize, height: usize, planes: &[Plane<'_>]) -> Result<Gray, RasterError> {
    // Y' 16..235 -> 0..255 in Q8 (298/256 = 255/219), as the RGB path scales it.
    let expand = |y: u8| clamp_u8((298 * (y as i32 - 16) + 128) >> 8);
    byte_len(width, height, 2)?;
    let mut out = Gray::new(width, height);
    match format {
        PixelFormat::Yuyv => {
            if !width.is_multiple_of(2) {
                return Err(RasterError::Layout { format, reason: "width must be even", width, height });
            }
            let p = one_plane(format, planes, width, height)?;
            for (y, src) in rows(p, width * 2, height, "YUYV plane")?.enumerate() {
                for (d, s) in out.row_mut(y).iter_mut().zip(src.iter().step_by(2)) {
                    *d = expand(*s);
                }
            }
        }
        PixelFormat::Nv12 => {
            let (luma, _) = nv12_planes(planes, width, height)?;
            for (y, src) in rows(luma, width, height, "NV12 Y plane")?.enumerate() {
                for (d, s) in out.row_mut(y).iter_mut().zip(src) {
                    *d = expand(*s);
                }
            }
        }
        _ => return Ok(to_rgb(format, width, height, planes)?.to_gray()),
    }
    Ok(out)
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
mod tests {
    use super::*;

    fn one(data: &[u8], stride: usize) -> [Plane<'_>; 1] {
        [Plane { data, stride }]
    }

    #[test]
    fn rgb_layouts_byte_by_byte() {
        // One red-ish pixel (R=200, G=100, B=50) in each layout.
        let cases: [(PixelFormat, &[u8]); 3] = [
            (PixelFormat::Bgr888, &[200, 100, 50]),
            (PixelFormat::Rgb888, &[50, 100, 200]),
            (PixelFormat::Xrgb8888, &[50, 100, 200, 0]),
        ];
        for (f, bytes) in cases {
            let img = to_rgb(f, 1, 1, &one(bytes, bytes.len())).unwrap();
            assert_eq!(img.pixel(0, 0), [200, 100, 50], "{f:?}");
        }
        // Pure red in RGB565 is 0xF800, stored little endian.
        let img = to_rgb(PixelFormat::Rgb565, 1, 1, &one(&[0x00, 0xf8], 2)).unwrap();
        assert_eq!(img.pixel(0, 0), [255, 0, 0]);
    }

    #[test]
    fn encode_then_decode_round_trips() {
        let img = Rgb::from_fn(5, 3, |x, y| [(x * 50) as u8, (y * 100) as u8, 77]);
        for f in [PixelFormat::Bgr888, PixelFormat::Rgb888, PixelFormat::Xrgb8888] {
            let bytes = from_rgb(f, &img).unwrap();
            assert_eq!(to_rgb(f, 5, 3, &one(&bytes, 5 * f.bytes_per_pixel())).unwrap(), img, "{f:?}");
        }
        // RGB565 keeps the top 5/6/5 bits: each channel within 8 (red, blue) or 4 (green).
        let bytes = from_rgb(PixelFormat::Rgb565, &img).unwrap();
        let back = to_rgb(PixelFormat::Rgb565, 5, 3, &one(&bytes, 10)).unwrap();
        for (a, b) in img.as_slice().iter().zip(back.as_slice()) {
            assert!((*a as i32 - *b as i32).abs() <= 8);
        }
    }

    #[test]
    fn yuv_reference_colours() {
        // BT.601 limited range: Y=16 black, Y=235 white, (81, 90, 240) is red.
        assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
        assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
        let [r, g, b] = yuv_to_rgb(81, 90, 240);
        assert!(r >= 253 && g <= 2 && b <= 2, "{r} {g} {b}");
    }

    #[test]
    fn yuyv_and_nv12_agree_with_strides() {
        // 4x2 image; rows padded to a stride of 12 bytes (YUYV) and 6 (NV12).
        let ys = [16u8, 60, 120, 235, 40, 80, 160, 200];
        let (u, v) = (90u8, 240u8);
        let mut yuyv = vec![0u8; 12 * 2];
        for r in 0..2 {
            for p in 0..2 {
                let o = r * 12 + p * 4;
                yuyv[o..o + 4].copy_from_slice(&[ys[r * 4 + p * 2], u, ys[r * 4 + p * 2 + 1], v]);
            }
        }
        let mut luma = vec![0u8; 6 * 2];
        luma[..4].copy_from_slice(&ys[..4]);
        luma[6..10].copy_from_slice(&ys[4..]);
        let chroma = [u, v, u, v, 9, 9];
        let a = to_rgb(PixelFormat::Yuyv, 4, 2, &one(&yuyv, 12)).unwrap();
        let nv12 = [Plane { data: &luma, stride: 6 }, Plane { data: &chroma, stride: 6 }];
        let b = to_rgb(PixelFormat::Nv12, 4, 2, &nv12).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.pixel(3, 0), yuv_to_rgb(235, u, v));
        let g = to_gray(PixelFormat::Nv12, 4, 2, &nv12).unwrap();
        assert_eq!(g, to_gray(PixelFormat::Yuyv, 4, 2, &one(&yuyv, 12)).unwrap());
        assert_eq!((g.pixel(0, 0), g.pixel(3, 0)), ([0], [255]));
    }

    #[test]
    fn bad_buffers_are_errors() {
        let short = [0u8; 5];
        assert!(matches!(to_rgb(PixelFormat::Bgr888, 2, 1, &one(&short, 6)), Err(RasterError::BufferSize { .. })));
        assert!(matches!(to_rgb(PixelFormat::Bgr888, 2, 1, &one(&short, 2)), Err(RasterError::BufferSize { .. })));
        assert!(matches!(to_rgb(PixelFormat::Yuyv, 3, 1, &one(&[0; 8], 8)), Err(RasterError::Layout { .. })));
        assert!(matches!(to_rgb(PixelFormat::Nv12, 2, 2, &one(&[0; 8], 2)), Err(RasterError::Layout { .. })));
        assert!(matches!(to_rgb(PixelFormat::Bgr888, usize::MAX, 2, &one(&short, 6)), Err(RasterError::TooLarge { .. })));
        assert!(from_rgb(PixelFormat::Nv12, &Rgb::new(2, 2)).is_err());
    }
}
