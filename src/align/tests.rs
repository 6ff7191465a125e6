//! Direct alignment on the synthetic scene, whose maps are exact.

use glam::{DMat3, DVec2};

use super::*;
use crate::geometry::{corner_error, Transform};
use crate::raster::{resize, Filter};
use crate::synthetic::Scene;

struct Setup {
    template: Pyramid<1>,
    scene: Scene,
    to_ref: DMat3,
}

/// The reference is the detail scaled to frame size (as registration does).
fn setup() -> Setup {
    let scene = Scene::new(5, (640, 480), 2, &[(0.03, 4), (0.06, 4)]);
    let (fw, fh) = scene.frame_size();
    let reference = resize(&scene.detail(), fw, fh, Filter::Area).to_gray();
    // detail -> reference pixels: x_r = (x_d + 0.5) / 2 - 0.5
    let to_ref = DMat3::from_cols_array(&[0.5, 0.0, 0.0, 0.0, 0.5, 0.0, -0.25, -0.25, 1.0]);
    Setup { template: Pyramid::new(reference, 4), scene, to_ref }
}

/// Region of plane `k` in reference pixels, `[x0, y0, x1, y1]`, and as `[x, y, w, h]`.
fn region(s: &Setup, k: usize) -> ([f64; 4], [f64; 4]) {
    let [x, y, w, h] = s.scene.plane_region(k, 100, 80).expect("plane visible");
    let (x0, y0) = ((x as f64 + 0.5) / 2.0 - 0.5, (y as f64 + 0.5) / 2.0 - 0.5);
    let (x1, y1) = (x0 + w as f64 / 2.0, y0 + h as f64 / 2.0);
    ([x0, y0, x1, y1], [x0, y0, x1 - x0, y1 - y0])
}

fn truth(s: &Setup, i: usize, k: usize) -> Transform {
    let m = s.to_ref * DMat3::from_cols_array(&s.scene.frame_to_detail(i, k)).transpose();
    Transform { class: ModelClass::Homography, m }
}

#[test]
fn each_plane_from_a_coarse_search_to_sub_pixel() {
    let s = setup();
    for k in 0..3 {
        let (r, rect) = region(&s, k);
        for i in [0, 3, 5, 7] {
            let frame = Pyramid::new(s.scene.frame(i).to_gray(), 4);
            let (start, _, _) = search_translation(&s.template, &frame, r, DMat3::IDENTITY, 2, 4);
            for class in [ModelClass::Translation, ModelClass::Homography] {
                let a = align(&s.template, &frame, r, class, start, 2, &DirectAlign::default()).unwrap();
                let est = Transform { class, m: a.warp.inverse() };
                let err = corner_error(&est, &truth(&s, i, k), rect);
                // Reference (frame-size) pixels. The homography's 8 parameters fit some of the
                // low-texture plane's quantisation noise, hence its looser bound.
                let limit = if class == ModelClass::Translation { 0.08 } else { 0.25 };
                assert!(err < limit, "plane {k} frame {i} {class:?}: corner error {err} px (residual {})", a.residual);
            }
        }
    }
}

#[test]
fn exposure_changes_do_not_move_the_answer() {
    let s = setup();
    let (r, rect) = region(&s, 2);
    let frame = s.scene.frame(6).to_gray();
    let darker = Gray::from_fn(frame.width(), frame.height(), |x, y| [(frame.pixel(x, y)[0] as f64 * 0.6 + 30.0) as u8]);
    let a = align(&s.template, &Pyramid::new(darker, 4), r, ModelClass::Similarity, DMat3::IDENTITY, 3, &DirectAlign::default()).unwrap();
    let err = corner_error(&Transform { class: ModelClass::Similarity, m: a.warp.inverse() }, &truth(&s, 6, 2), rect);
    assert!(err < 0.05, "corner error {err}");
}

#[test]
fn flat_and_outside_regions_are_errors() {
    let s = setup();
    let flat = Pyramid::new(Gray::from_fn(320, 240, |_, _| [128]), 3);
    let r = [100.0, 80.0, 150.0, 120.0];
    assert_eq!(align(&flat, &flat, r, ModelClass::Translation, DMat3::IDENTITY, 2, &DirectAlign::default()), Err(AlignError::Flat));
    let frame = Pyramid::new(s.scene.frame(0).to_gray(), 3);
    let far = DMat3::from_translation(DVec2::new(5000.0, 0.0));
    assert!(matches!(align(&s.template, &frame, r, ModelClass::Translation, far, 0, &DirectAlign::default()), Err(AlignError::TooFewPixels { .. })));
    // A region of vertical stripes fixes x only: singular for translation.
    let stripes = Pyramid::new(Gray::from_fn(320, 240, |x, _| [((x as f64 * 0.7).sin() * 80.0 + 128.0) as u8]), 1);
    assert_eq!(align(&stripes, &stripes, r, ModelClass::Translation, DMat3::IDENTITY, 0, &DirectAlign::default()), Err(AlignError::Singular(ModelClass::Translation)));
}
