//! The viewfinder against its oracle: every format, 1:1 and scaled fits, rectangles partly
//! off the canvas, strides wider than a row; the YUV kernel against the session's formula
//! for every chroma pair at the extremes of luma, and at random.

use proptest::prelude::*;

use super::*;
use crate::raster::format::yuv_to_rgb;
use crate::ui::Rect;

const FORMATS: [PixelFormat; 6] = [PixelFormat::Yuyv, PixelFormat::Nv12, PixelFormat::Rgb888, PixelFormat::Bgr888, PixelFormat::Xrgb8888, PixelFormat::Rgb565];

/// A frame's planes, rows padded by `pad` bytes, filled from `bytes` (cycled).
fn frame(format: PixelFormat, w: usize, h: usize, pad: usize, bytes: &[u8]) -> Vec<(Vec<u8>, usize)> {
    let fill = |len: usize, from: usize| (0..len).map(|i| bytes[(i + from) % bytes.len()]).collect::<Vec<u8>>();
    let stride = w * format.bytes_per_pixel() + pad;
    let mut planes = vec![(fill(stride * h, 0), stride)];
    if format == PixelFormat::Nv12 {
        planes.push((fill((w + pad) * h / 2, 7), w + pad));
    }
    planes
}

fn both(format: PixelFormat, w: usize, h: usize, pad: usize, bytes: &[u8], canvas: (usize, usize), into: Rect) {
    let owned = frame(format, w, h, pad, bytes);
    let planes: Vec<Plane<'_>> = owned.iter().map(|(d, s)| Plane { data: d, stride: *s }).collect();
    let fit = Fit::new(w, h, into);
    let bg = Color::rgb(9, 8, 7);
    let (mut want, mut got) = (Canvas::new(canvas.0, canvas.1), Canvas::new(canvas.0, canvas.1));
    got.as_mut_slice().fill(1); // a pixel the kernel forgets shows
    scalar::draw(&mut want, &fit, format, &planes, bg).unwrap();
    let mut vf = Viewfinder::new(fit);
    vf.draw(&mut got, format, &planes, bg).unwrap();
    assert!(want == got, "{format:?} {w}x{h} pad {pad} into {into:?} on {canvas:?}");
    // A second frame through the same viewfinder (kept tables and rows) agrees too.
    vf.draw(&mut got, format, &planes, bg).unwrap();
    assert!(want == got, "{format:?} second frame");
}

/// Runs the YUV pair kernels (NV12 and YUYV layouts) on pixel pairs `(y0, y1, u, v)` and
/// requires the session's formula for each pixel.
fn yuv_agree(pairs: &[(u8, u8, u8, u8)]) {
    let n = pairs.len() * 2;
    let luma: Vec<u8> = pairs.iter().flat_map(|p| [p.0, p.1]).collect();
    let uv: Vec<u8> = pairs.iter().flat_map(|p| [p.2, p.3]).collect();
    let yuyv: Vec<u8> = pairs.iter().flat_map(|p| [p.0, p.2, p.1, p.3]).collect();
    let (mut b, mut g, mut r) = (vec![0u8; n], vec![0u8; n], vec![0u8; n]);
    let mut out = vec![0u8; n * 4];
    for yuyv_layout in [false, true] {
        if yuyv_layout {
            lanes::yuyv_to_planar(&yuyv, &mut b, &mut g, &mut r);
        } else {
            lanes::nv12_to_planar(&luma, &uv, &mut b, &mut g, &mut r);
        }
        lanes::planar_to_bgrx(&b, &g, &r, &mut out);
        for (i, px) in out.chunks_exact(4).enumerate() {
            let (y, u, v) = (luma[i], uv[i & !1], uv[i | 1]);
            let [rr, gg, bb] = yuv_to_rgb(y, u, v);
            assert_eq!(px, [bb, gg, rr, 255], "y {y} u {u} v {v} (YUYV layout: {yuyv_layout})");
        }
    }
}

#[test]
fn yuv_kernel_matches_the_session_formula() {
    // Every chroma pair, with luma at and around the extremes of the range (the bit budget's
    // worst cases) and in between.
    let lumas = [0u8, 1, 15, 16, 17, 100, 128, 200, 234, 235, 236, 254, 255];
    for (k, &y0) in lumas.iter().enumerate() {
        let y1 = lumas[(k + 5) % lumas.len()];
        let pairs: Vec<(u8, u8, u8, u8)> = (0..=255u8).flat_map(|u| (0..=255u8).map(move |v| (y0, y1, u, v))).collect();
        yuv_agree(&pairs);
    }
}

#[test]
fn every_format_one_to_one_and_scaled() {
    let bytes: Vec<u8> = (0..997u32).map(|i| (i.wrapping_mul(2654435761) >> 11) as u8).collect();
    for format in FORMATS {
        // The device case in small: a 4:3 frame on a wider screen, 1:1, letterboxed.
        both(format, 8, 6, 0, &bytes, (12, 6), Rect::new(0, 0, 12, 6));
        // Enlarged (rows repeat), shrunk (columns skipped), odd rectangle sizes, padded strides.
        both(format, 6, 4, 3, &bytes, (17, 11), Rect::new(0, 0, 17, 11));
        both(format, 20, 14, 5, &bytes, (9, 7), Rect::new(0, 0, 9, 7));
        // Rows longer than a vector step and not a multiple of it (the overlapping last step).
        both(format, 70, 4, 3, &bytes, (80, 4), Rect::new(0, 0, 80, 4));
        // Partly off the canvas on each side, and wholly off.
        both(format, 8, 6, 1, &bytes, (10, 8), Rect::new(-3, -2, 12, 9));
        both(format, 8, 6, 0, &bytes, (10, 8), Rect::new(4, 3, 12, 9));
        both(format, 8, 6, 0, &bytes, (10, 8), Rect::new(40, 3, 12, 9));
    }
}

#[test]
fn bad_frames_are_errors_and_leave_the_canvas() {
    let fit = Fit::screen(4, 2, 8, 4);
    let mut vf = Viewfinder::new(fit);
    let mut c = Canvas::new(8, 4);
    c.as_mut_slice().fill(3);
    let short = [0u8; 10];
    assert!(vf.draw(&mut c, PixelFormat::Yuyv, &[Plane { data: &short, stride: 8 }], Color::BLACK).is_err());
    assert!(vf.draw(&mut c, PixelFormat::Nv12, &[Plane { data: &[0; 8], stride: 4 }], Color::BLACK).is_err());
    assert!(vf.draw(&mut c, PixelFormat::Xrgb8888, &[Plane { data: &[0; 32], stride: 8 }], Color::BLACK).is_err());
    assert!(c.as_slice().iter().all(|&b| b == 3));
    let odd = Viewfinder::new(Fit::screen(3, 2, 8, 4)).draw(&mut c, PixelFormat::Yuyv, &[Plane { data: &[0; 12], stride: 6 }], Color::BLACK);
    assert!(odd.is_err());
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn yuv_kernel_at_random(pairs in proptest::collection::vec(any::<(u8, u8, u8, u8)>(), 1..100)) {
        yuv_agree(&pairs);
    }

    #[test]
    fn viewfinder_matches_oracle(f in 0usize..6, hw in 1usize..20, hh in 1usize..12, pad in 0usize..5, cw in 1usize..40, ch in 1usize..30, rx in -8i32..8, ry in -8i32..8, bytes in proptest::collection::vec(any::<u8>(), 1..300)) {
        let (w, h) = (hw * 2, hh * 2);
        both(FORMATS[f], w, h, pad, &bytes, (cw, ch), Rect::new(rx, ry, cw as u32, ch as u32));
    }
}
