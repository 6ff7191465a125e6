//! RANSAC and model selection on synthetic correspondences with known truth.

use glam::{DMat3, DVec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::*;
use crate::geometry::{corner_error, ModelClass, Transform};

const ALL: [ModelClass; 4] = ModelClass::ALL;

/// `n` correspondences under `truth` in a `size` square, noise `sigma` px per axis
/// (uniform, same variance), the first `good` exact-ish, the rest random outliers, shuffled
/// so that ranking is not a give-away unless `ranked`.
fn data(truth: &DMat3, n: usize, outliers: f64, sigma: f64, size: f64, rng: &mut ChaCha8Rng) -> (Vec<DVec2>, Vec<DVec2>) {
    let half = sigma * 3f64.sqrt();
    let mut src = Vec::new();
    let mut dst = Vec::new();
    for _ in 0..n {
        let p = DVec2::new(rng.random_range(0.0..size), rng.random_range(0.0..size));
        let q = if rng.random::<f64>() < outliers {
            DVec2::new(rng.random_range(0.0..size), rng.random_range(0.0..size))
        } else {
            Transform { class: ModelClass::Homography, m: *truth }.apply(p).unwrap() + DVec2::new(rng.random_range(-half..=half), rng.random_range(-half..=half))
        };
        src.push(p);
        dst.push(q);
    }
    (src, dst)
}

fn region() -> [f64; 4] {
    [100.0, 100.0, 440.0, 280.0]
}

#[test]
fn each_class_is_recovered_through_outliers() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let truths = [
        (ModelClass::Translation, DMat3::from_translation(DVec2::new(12.3, -3.02))),
        (ModelClass::Similarity, DMat3::from_scale_angle_translation(DVec2::splat(1.02), 0.03, DVec2::new(5.0, 2.0))),
        (ModelClass::Affine, DMat3::from_cols_array(&[1.03, 0.02, 0.0, -0.04, 0.98, 0.0, 3.0, 1.0, 1.0])),
        (ModelClass::Homography, DMat3::from_cols_array(&[1.0, 0.02, 2e-4, -0.03, 1.01, 1e-4, 4.0, -2.0, 1.0])),
    ];
    for (class, m) in truths {
        let (src, dst) = data(&m, 300, 0.4, 0.5, 640.0, &mut rng);
        let e = ransac(class, &src, &dst, &Ransac::default().threshold(2.0), &mut rng).unwrap();
        let err = corner_error(&e.transform, &Transform { class, m }, region());
        assert!(err < 0.3, "{class:?}: corner error {err}");
        assert!(e.inliers.len() > 150 && e.rms < 1.0, "{class:?}: {} inliers, rms {}", e.inliers.len(), e.rms);
    }
}

#[test]
fn selection_keeps_the_simplest_supported_class() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let cases = [
        (ModelClass::Translation, DMat3::from_translation(DVec2::new(-7.5, 2.25))),
        (ModelClass::Similarity, DMat3::from_scale_angle_translation(DVec2::splat(1.0), 0.05, DVec2::new(2.0, 2.0))),
        (ModelClass::Homography, DMat3::from_cols_array(&[1.0, 0.0, 4e-4, 0.0, 1.0, 2e-4, 0.0, 0.0, 1.0])),
    ];
    for (want, m) in cases {
        for seed in 0..3 {
            let mut r = ChaCha8Rng::seed_from_u64(seed);
            let (src, dst) = data(&m, 200, 0.2, 0.3, 640.0, &mut rng);
            let s = select(&ALL, &src, &dst, &Ransac::default().threshold(1.5), None, 0.1, &mut r).unwrap();
            assert_eq!(s.chosen.transform.class, want, "scores {:?}", s.scores);
            assert_eq!(s.scores.len(), 4);
        }
    }
}

#[test]
fn the_homography_is_fitted_only_where_the_affine_map_leads() {
    // With the noise level known: a shift or a turn leaves the homography out; a tilt (an
    // affine part first, perspective beside it) brings it in, and it wins.
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let affine = DMat3::from_cols_array(&[1.03, 0.02, 0.0, -0.01, 0.97, 0.0, 3.0, -2.0, 1.0]);
    let tilt = DMat3::from_cols_array(&[1.0, 0.0, 4e-4, 0.0, 1.0, 2e-4, 0.0, 0.0, 1.0]);
    let cases = [
        (DMat3::from_translation(DVec2::new(-7.5, 2.25)), ModelClass::Translation, 3),
        (DMat3::from_scale_angle_translation(DVec2::splat(1.0), 0.05, DVec2::new(2.0, 2.0)), ModelClass::Similarity, 3),
        (affine, ModelClass::Affine, 4),
        (tilt, ModelClass::Homography, 4),
    ];
    for (m, want, tried) in cases {
        let (src, dst) = data(&m, 200, 0.2, 0.3, 640.0, &mut rng);
        let s = select(&ALL, &src, &dst, &Ransac::default().threshold(1.5), Some(0.3), 0.1, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
        assert_eq!((s.chosen.transform.class, s.scores.len()), (want, tried), "scores {:?}", s.scores);
    }
    // Without the affine map to lead, the homography is fitted.
    let (src, dst) = data(&DMat3::from_translation(DVec2::new(1.0, 2.0)), 100, 0.1, 0.3, 640.0, &mut rng);
    let s = select(&[ModelClass::Translation, ModelClass::Homography], &src, &dst, &Ransac::default().threshold(1.5), Some(0.3), 0.1, &mut ChaCha8Rng::seed_from_u64(1)).unwrap();
    assert_eq!(s.scores.len(), 2);
}

#[test]
fn same_seed_same_answer() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    let m = DMat3::from_cols_array(&[1.0, 0.02, 1e-4, -0.03, 1.01, 1e-4, 4.0, -2.0, 1.0]);
    let (src, dst) = data(&m, 120, 0.5, 0.5, 640.0, &mut rng);
    let run = |seed| ransac(ModelClass::Homography, &src, &dst, &Ransac::default(), &mut ChaCha8Rng::seed_from_u64(seed)).unwrap();
    assert_eq!(run(5), run(5));
}

#[test]
fn failures_are_errors_not_guesses() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let cfg = Ransac::default();
    // Zero matches, and fewer than the acceptance test needs.
    assert!(matches!(ransac(ModelClass::Translation, &[], &[], &cfg, &mut rng), Err(EstimateError::TooFew { have: 0, .. })));
    let few = vec![DVec2::ONE; 5];
    assert!(matches!(ransac(ModelClass::Affine, &few, &few, &cfg, &mut rng), Err(EstimateError::TooFew { have: 5, need: 8, .. })));
    // All outliers: random pairs have no consensus of 8 within 1 px.
    let (src, dst) = data(&DMat3::IDENTITY, 100, 1.0, 0.0, 4096.0, &mut rng);
    for class in ALL {
        let r = ransac(class, &src, &dst, &cfg, &mut rng);
        assert!(matches!(r, Err(EstimateError::NoConsensus { .. })), "{class:?}: {r:?}");
    }
    // All points identical: every sample is degenerate.
    let same = vec![DVec2::new(3.0, 3.0); 50];
    assert!(matches!(ransac(ModelClass::Similarity, &same, &same, &cfg, &mut rng), Err(EstimateError::NoConsensus { best: 0, .. })));
    // Collinear points cannot fix an affine map.
    let line: Vec<DVec2> = (0..50).map(|i| DVec2::new(i as f64, 2.0 * i as f64)).collect();
    assert!(ransac(ModelClass::Affine, &line, &line, &cfg, &mut rng).is_err());
    assert!(ransac(ModelClass::Translation, &line, &line, &cfg, &mut rng).is_ok(), "a translation is fine on a line");
}

#[test]
fn non_finite_inputs_are_skipped() {
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let m = DMat3::from_translation(DVec2::new(1.5, -2.5));
    let (mut src, mut dst) = data(&m, 60, 0.0, 0.1, 640.0, &mut rng);
    src[3] = DVec2::new(f64::NAN, 1.0);
    dst[7] = DVec2::new(1.0, f64::INFINITY);
    src[9] = DVec2::splat(f64::NEG_INFINITY);
    let e = ransac(ModelClass::Translation, &src, &dst, &Ransac::default(), &mut rng).unwrap();
    assert!(e.transform.m.is_finite() && !e.inliers.iter().any(|i| [3, 7, 9].contains(i)));
    let s = select(&ALL, &src, &dst, &Ransac::default(), None, 0.1, &mut rng).unwrap();
    assert!(s.scores.iter().all(|(_, g)| g.is_some_and(f64::is_finite)));
}

#[test]
fn exactly_minimal_acceptance() {
    // min_inliers at the floor (m + 1): m + 1 exact points are accepted, m are not.
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let m = DMat3::from_cols_array(&[1.0, 0.02, 1e-4, -0.03, 1.01, 1e-4, 4.0, -2.0, 1.0]);
    let cfg = Ransac::default().min_inliers(0);
    let (src, dst) = data(&m, 5, 0.0, 0.0, 640.0, &mut rng);
    assert!(ransac(ModelClass::Homography, &src, &dst, &cfg, &mut rng).is_ok());
    assert!(matches!(ransac(ModelClass::Homography, &src[..4], &dst[..4], &cfg, &mut rng), Err(EstimateError::TooFew { need: 5, .. })));
}

#[test]
fn gric_charges_parameters() {
    let zeros = || std::iter::repeat_n(0.0, 100);
    assert!(gric(ModelClass::Translation, zeros(), 1.0) < gric(ModelClass::Homography, zeros(), 1.0));
    // Outliers cost at most lambda3 (r - d) = 4 each.
    let g = gric(ModelClass::Translation, std::iter::repeat_n(1e9, 10), 1.0);
    assert!((g - (40.0 + 4f64.ln() * 2.0 * 10.0 + 40f64.ln() * 2.0)).abs() < 1e-9);
}

mod proptests {
    use glam::DVec2;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::estimate::{select, Ransac};
    use crate::geometry::ModelClass;

    fn coord() -> impl Strategy<Value = f64> {
        prop_oneof![8 => -100.0..4196.0f64, 1 => Just(f64::NAN), 1 => Just(f64::INFINITY), 1 => Just(1e300)]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

        /// Arbitrary correspondences (coordinates up to 4096 and beyond, NaN, infinities,
        /// duplicates): model selection never panics, and an answer is finite with its
        /// inliers within the threshold.
        #[test]
        fn selection_never_panics(pts in proptest::collection::vec((coord(), coord(), coord(), coord()), 0..40), seed in any::<u64>()) {
            let src: Vec<DVec2> = pts.iter().map(|p| DVec2::new(p.0, p.1)).collect();
            let dst: Vec<DVec2> = pts.iter().map(|p| DVec2::new(p.2, p.3)).collect();
            let cfg = Ransac::default().max_iterations(50);
            if let Ok(s) = select(&ModelClass::ALL, &src, &dst, &cfg, None, 0.1, &mut ChaCha8Rng::seed_from_u64(seed)) {
                prop_assert!(s.chosen.transform.m.is_finite() && s.chosen.rms.is_finite() && s.chosen.rms <= cfg.inlier_threshold());
            }
        }
    }
}
