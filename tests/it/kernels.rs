//! The vector-friendly kernels are bit-identical to the scalar oracle on real frames (the
//! chess light field), for the grey and RGB pyramids and for the resizes the pipeline uses.
//! On the device target this runs the NEON code under qemu-arm.

use painted_aperture::kernels::{lanes, pyr_down_size, scalar};
use painted_aperture::raster::resize::taps;
use painted_aperture::raster::{Filter, Raster};

use super::util::chess;

fn pyramid_agrees<const C: usize>(img: &Raster<C>, levels: usize, what: &str) {
    let (mut w, mut h, mut cur) = (img.width(), img.height(), img.as_slice().to_vec());
    for level in 1..=levels {
        let (ow, oh) = pyr_down_size(w, h);
        let (mut a, mut b) = (vec![0; ow * oh * C], vec![0; ow * oh * C]);
        scalar::pyr_down(&cur, w, h, C, &mut a);
        lanes::pyr_down(&cur, w, h, C, &mut b);
        assert!(a == b, "{what}: pyramid level {level} differs");
        (w, h, cur) = (ow, oh, b);
    }
}

fn resize_agrees<const C: usize>(img: &Raster<C>, ow: usize, oh: usize, filter: Filter, what: &str) {
    let (xt, yt) = (taps(filter, img.width(), ow), taps(filter, img.height(), oh));
    let (mut a, mut b) = (vec![0; ow * oh * C], vec![0; ow * oh * C]);
    scalar::resample(img.as_slice(), &xt, &yt, C, &mut a);
    lanes::resample(img.as_slice(), &xt, &yt, C, &mut b);
    assert!(a == b, "{what}: {filter:?} to {ow}x{oh} differs");
}

#[test]
fn chess_frames_pyramid_and_resize() {
    let s = chess();
    for i in 0..s.len() {
        let rgb = s.load_frame(i).unwrap();
        let gray = rgb.to_gray();
        let what = format!("frame {}", i + 1);
        pyramid_agrees(&gray, 4, &what);
        pyramid_agrees(&rgb, 2, &what);
        resize_agrees(&gray, 175, 100, Filter::Area, &what);
        resize_agrees(&gray, 233, 141, Filter::Bilinear, &what);
        resize_agrees(&rgb, 101, 57, Filter::Area, &what);
    }
}

#[test]
fn chess_detail_down_and_frame_up() {
    let s = chess();
    let detail = s.load_detail().unwrap();
    // What import does (detail-sized views to frames) and what the demo does (a frame up to
    // the detail size).
    resize_agrees(&detail, 350, 200, Filter::Area, "detail");
    pyramid_agrees(&detail.to_gray(), 3, "detail");
    resize_agrees(&s.load_frame(0).unwrap(), 1400, 800, Filter::Bilinear, "frame 1");
}
