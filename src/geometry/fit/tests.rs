use glam::{DMat3, DVec2};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::geometry::{ModelClass, Transform};

/// A random transform of `class` that keeps a 4096x4096 image roughly in place.
fn random_transform(class: ModelClass, rng: &mut ChaCha8Rng) -> DMat3 {
    let mut u = |a: f64| rng.random_range(-a..a);
    let t = DVec2::new(u(50.0), u(50.0));
    match class {
        ModelClass::Translation => DMat3::from_translation(t),
        ModelClass::Similarity => DMat3::from_scale_angle_translation(DVec2::splat(1.0 + u(0.1)), u(0.2), t),
        ModelClass::Affine => DMat3::from_cols_array(&[1.0 + u(0.1), u(0.1), 0.0, u(0.1), 1.0 + u(0.1), 0.0, t.x, t.y, 1.0]),
        ModelClass::Homography => DMat3::from_cols_array(&[1.0 + u(0.1), u(0.1), u(2e-5), u(0.1), 1.0 + u(0.1), u(2e-5), t.x, t.y, 1.0]),
    }
}

fn points(n: usize, size: f64, rng: &mut ChaCha8Rng) -> Vec<DVec2> {
    (0..n).map(|_| DVec2::new(rng.random_range(0.0..size), rng.random_range(0.0..size))).collect()
}

fn map_all(m: &DMat3, pts: &[DVec2]) -> Vec<DVec2> {
    pts.iter().map(|p| apply(m, *p).unwrap()).collect()
}

/// Largest distance between where `a` and `b` send the corners of a `size` square.
fn max_corner_gap(a: &DMat3, b: &DMat3, size: f64) -> f64 {
    [DVec2::ZERO, DVec2::new(size, 0.0), DVec2::new(0.0, size), DVec2::splat(size)]
        .iter()
        .map(|c| apply(a, *c).unwrap().distance(apply(b, *c).unwrap()))
        .fold(0.0, f64::max)
}

#[test]
fn exact_data_is_recovered_at_4096_pixels() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for class in ModelClass::ALL {
        for n in [class.min_samples(), class.min_samples() + 1, 50] {
            for _ in 0..20 {
                let truth = random_transform(class, &mut rng);
                let src = points(n, 4096.0, &mut rng);
                let dst = map_all(&truth, &src);
                if is_degenerate_sample(class, &src, &dst, 1.0) {
                    continue;
                }
                let m = fit(class, &src, &dst).unwrap_or_else(|| panic!("{class:?} n={n}"));
                let gap = max_corner_gap(&m, &truth, 4096.0);
                assert!(gap < 1e-6, "{class:?} n={n}: corner gap {gap}");
            }
        }
    }
}

#[test]
fn noisy_least_squares_beats_each_point() {
    // 200 points with sigma 1 px noise: the fit's corner error is far under 1 px.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    for class in ModelClass::ALL {
        let truth = random_transform(class, &mut rng);
        let src = points(200, 640.0, &mut rng);
        let dst: Vec<DVec2> = map_all(&truth, &src).into_iter().map(|p| p + DVec2::new(rng.random_range(-1.7..1.7), rng.random_range(-1.7..1.7))).collect();
        let m = fit(class, &src, &dst).unwrap();
        let gap = max_corner_gap(&m, &truth, 640.0);
        assert!(gap < 0.6, "{class:?}: corner gap {gap}");
    }
}

#[test]
fn homography_with_h33_zero() {
    // h33 = 0: the origin maps to infinity; away from it the map is fine, and a DLT that
    // forced h33 = 1 could not represent it. (Orientation kept: det > 0 with w > 0.)
    let truth = DMat3::from_cols_array(&[1.0, 0.0, 0.002, 0.1, 1.0, 0.001, -5.0, -3.0, 0.0]);
    let src: Vec<DVec2> = [(100.0, 50.0), (400.0, 80.0), (120.0, 390.0), (450.0, 420.0), (250.0, 250.0)].map(|(x, y)| DVec2::new(x, y)).to_vec();
    let dst = map_all(&truth, &src);
    let m = fit(ModelClass::Homography, &src, &dst).unwrap();
    for (s, d) in src.iter().zip(&dst) {
        assert!(apply(&m, *s).unwrap().distance(*d) < 1e-9);
    }
    let r = Transform { class: ModelClass::Homography, m }.to_row_major();
    assert!(r[8].abs() < 1e-9, "h33 stays 0: {r:?}");
}

#[test]
fn degenerate_samples_are_refused() {
    let p = |x: f64, y: f64| DVec2::new(x, y);
    let same = [p(5.0, 5.0), p(5.0, 5.0)];
    assert!(fit(ModelClass::Similarity, &same, &same).is_none(), "coincident");
    let line = [p(0.0, 0.0), p(10.0, 10.0), p(20.0, 20.0)];
    assert!(fit(ModelClass::Affine, &line, &line).is_none(), "collinear");
    let three_on_a_line = [p(0.0, 0.0), p(10.0, 0.0), p(20.0, 0.0), p(5.0, 9.0)];
    assert!(fit(ModelClass::Homography, &three_on_a_line, &three_on_a_line).is_none(), "3 of 4 collinear");
    assert!(is_degenerate_sample(ModelClass::Homography, &three_on_a_line, &three_on_a_line, 0.5));
    assert!(is_degenerate_sample(ModelClass::Similarity, &same, &same, 0.5));
    let tri = [p(0.0, 0.0), p(10.0, 0.0), p(0.0, 10.0)];
    let mirrored = [p(0.0, 0.0), p(-10.0, 0.0), p(0.0, 10.0)];
    assert!(fit(ModelClass::Affine, &tri, &mirrored).is_none(), "reflection");
    assert!(fit(ModelClass::Similarity, &tri[..2], &mirrored[..2]).is_some(), "a rotation, not a mirror");
    assert!(fit(ModelClass::Translation, &[], &[]).is_none(), "no points");
    assert!(fit(ModelClass::Affine, &tri, &tri[..2]).is_none(), "length mismatch");
    let nan = [p(f64::NAN, 0.0), p(10.0, 0.0), p(0.0, 10.0)];
    assert!(fit(ModelClass::Affine, &nan, &tri).is_none(), "NaN");
    let inf = [p(f64::INFINITY, 0.0), p(10.0, 0.0), p(0.0, 10.0), p(7.0, 7.0)];
    assert!(fit(ModelClass::Homography, &tri.iter().copied().chain([p(7.0, 7.0)]).collect::<Vec<_>>(), &inf).is_none(), "infinity");
}

#[test]
fn residuals_are_transfer_errors() {
    let m = DMat3::from_translation(DVec2::new(1.0, 0.0));
    let r: Vec<f64> = residuals(&m, &[DVec2::ZERO, DVec2::ONE], &[DVec2::new(1.0, 0.0), DVec2::new(2.0, 4.0)]).collect();
    assert_eq!(r, [0.0, 3.0]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Any coordinates, NaN and infinities included: no panic, and an answer is finite.
    #[test]
    fn never_panics(raw in proptest::collection::vec((prop_oneof![any::<f64>(), -5000.0..5000.0f64], prop_oneof![any::<f64>(), -5000.0..5000.0f64]), 0..12), k in 0usize..4) {
        let pts: Vec<DVec2> = raw.iter().map(|&(x, y)| DVec2::new(x, y)).collect();
        let (src, dst) = pts.split_at(pts.len() / 2);
        let n = src.len().min(dst.len());
        if let Some(m) = fit(ModelClass::ALL[k], &src[..n], &dst[..n]) {
            prop_assert!(m.is_finite());
        }
    }
}
