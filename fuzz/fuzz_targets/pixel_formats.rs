//! The camera pixel-format converters on arbitrary buffers, sizes and strides: an error or an
//! image, never a panic, and the vector path equal to the scalar oracle, byte for byte.
#![no_main]

use libfuzzer_sys::fuzz_target;
use painted_aperture::raster::format::{scalar, to_gray, to_rgb, PixelFormat, Plane};

const FORMATS: [PixelFormat; 6] = [PixelFormat::Yuyv, PixelFormat::Nv12, PixelFormat::Bgr888, PixelFormat::Rgb888, PixelFormat::Rgb565, PixelFormat::Xrgb8888];

fuzz_target!(|input: &[u8]| {
    let [f, w, h, s0, s1, split, data @ ..] = input else { return };
    let format = FORMATS[*f as usize % FORMATS.len()];
    let (width, height) = (*w as usize % 64, *h as usize % 48);
    let row = width * format.bytes_per_pixel();
    let (a, b) = data.split_at((*split as usize * data.len()) / 255);
    let planes = [Plane { data: a, stride: row + *s0 as usize % 8 }, Plane { data: b, stride: width + *s1 as usize % 8 }];
    let n = if format == PixelFormat::Nv12 { 2 } else { 1 };
    let (fast, oracle) = (to_rgb(format, width, height, &planes[..n]), scalar::to_rgb(format, width, height, &planes[..n]));
    assert_eq!(fast.as_ref().ok(), oracle.as_ref().ok(), "{format:?} {width}x{height} to RGB");
    assert_eq!(fast.is_err(), oracle.is_err());
    let (fast, oracle) = (to_gray(format, width, height, &planes[..n]), scalar::to_gray(format, width, height, &planes[..n]));
    assert_eq!(fast.as_ref().ok(), oracle.as_ref().ok(), "{format:?} {width}x{height} to grey");
});
