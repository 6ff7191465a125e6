//! Converts one 640x480 camera frame (pseudo-random bytes, packed rows) `REPEAT` times, for
//! ARM instruction counts under qemu-arm (`qemu/bench-convert` runs it twice and takes the
//! difference, so set-up cancels out).
//!
//! `convert FORMAT rgb|gray REPEAT [oracle]`, FORMAT one of yuyv nv12 bgr888 rgb888 xrgb8888.

use painted_aperture::raster::format::{scalar, to_gray, to_rgb};
use painted_aperture::raster::{PixelFormat, Plane};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: convert yuyv|nv12|bgr888|rgb888|xrgb8888 rgb|gray REPEAT [oracle]";
    let (Some(f), Some(to), Some(n)) = (args.first(), args.get(1), args.get(2).and_then(|n| n.parse::<usize>().ok())) else {
        eprintln!("{usage}");
        std::process::exit(2);
    };
    let format = match f.as_str() {
        "yuyv" => PixelFormat::Yuyv,
        "nv12" => PixelFormat::Nv12,
        "bgr888" => PixelFormat::Bgr888,
        "rgb888" => PixelFormat::Rgb888,
        "xrgb8888" => PixelFormat::Xrgb8888,
        _ => {
            eprintln!("{usage}");
            std::process::exit(2);
        }
    };
    let oracle = args.get(3).is_some_and(|a| a == "oracle");
    let (w, h) = (640, 480);
    let bytes = |len: usize| -> Vec<u8> { (0..len).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect() };
    let data: Vec<(Vec<u8>, usize)> = match format {
        PixelFormat::Nv12 => vec![(bytes(w * h), w), (bytes(w * h / 2), w)],
        f => vec![(bytes(w * h * f.bytes_per_pixel()), w * f.bytes_per_pixel())],
    };
    let planes: Vec<Plane<'_>> = data.iter().map(|(d, s)| Plane { data: d, stride: *s }).collect();
    let mut check = 0u32;
    for _ in 0..n {
        let out = match (to.as_str(), oracle) {
            ("rgb", false) => to_rgb(format, w, h, &planes).map(|i| i.into_vec()),
            ("rgb", true) => scalar::to_rgb(format, w, h, &planes).map(|i| i.into_vec()),
            ("gray", false) => to_gray(format, w, h, &planes).map(|i| i.into_vec()),
            ("gray", true) => scalar::to_gray(format, w, h, &planes).map(|i| i.into_vec()),
            _ => {
                eprintln!("{usage}");
                std::process::exit(2);
            }
        };
        let out = out.expect("a valid frame");
        // A few bytes, not a sum over the frame, which would be counted as conversion.
        check = check.wrapping_add(out[out.len() / 2] as u32 + out[out.len() - 1] as u32 + out.len() as u32);
    }
    // Printed so the conversions cannot be optimised away.
    println!("{check}");
}
