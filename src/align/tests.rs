//! Direct alignment on the synthetic scene, whose maps are exact.

use glam::{DMat3, DVec2};
use rand::{Rng, SeedableRng};

use super::*;
use crate::geometry::{corner_error, Transform};
use crate::raster::{resize, Filter, Gray};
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
                let a = align(&Target::new(s.template.clone(), r), &frame, class, start, 2, &DirectAlign::default()).unwrap();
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
    let a = align(&Target::new(s.template.clone(), r), &Pyramid::new(darker, 4), ModelClass::Similarity, DMat3::IDENTITY, 3, &DirectAlign::default()).unwrap();
    let err = corner_error(&Transform { class: ModelClass::Similarity, m: a.warp.inverse() }, &truth(&s, 6, 2), rect);
    assert!(err < 0.05, "corner error {err}");
}

#[test]
fn flat_and_outside_regions_are_errors() {
    let s = setup();
    let flat = Pyramid::new(Gray::from_fn(320, 240, |_, _| [128]), 3);
    let r = [100.0, 80.0, 150.0, 120.0];
    assert_eq!(align(&Target::new(flat.clone(), r), &flat, ModelClass::Translation, DMat3::IDENTITY, 2, &DirectAlign::default()), Err(AlignError::Flat));
    let frame = Pyramid::new(s.scene.frame(0).to_gray(), 3);
    let far = DMat3::from_translation(DVec2::new(5000.0, 0.0));
    assert!(matches!(align(&Target::new(s.template.clone(), r), &frame, ModelClass::Translation, far, 0, &DirectAlign::default()), Err(AlignError::TooFewPixels { .. })));
    // A region of vertical stripes fixes x only: singular for translation.
    let stripes = Pyramid::new(Gray::from_fn(320, 240, |x, _| [((x as f64 * 0.7).sin() * 80.0 + 128.0) as u8]), 1);
    assert_eq!(align(&Target::new(stripes.clone(), r), &stripes, ModelClass::Translation, DMat3::IDENTITY, 0, &DirectAlign::default()), Err(AlignError::Singular(ModelClass::Translation)));
}

/// The step of the f64 implementation this module had before it was fixed point, at `wl`
/// (level 0): f64 bilinear samples, f64 steepest-descent images, the normalised error image
/// formed per pixel. The update (centred coordinates) and the residual.
fn f64_step(t: &Gray, img: &Gray, region: [f64; 4], class: ModelClass, wl: DMat3) -> ([f64; 8], f64) {
    let k = class.params();
    let (x0, y0) = (region[0].ceil().max(1.0) as usize, region[1].ceil().max(1.0) as usize);
    let (x1, y1) = ((region[2].floor() as usize).min(t.width() - 2), (region[3].floor() as usize).min(t.height() - 2));
    let c = DVec2::new((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0);
    let s = (DVec2::new((x1 - x0) as f64, (y1 - y0) as f64).length() / 2.0).max(1.0);
    let px = |g: &Gray, x: usize, y: usize| g.pixel(x, y)[0] as f64;
    let sample = |x: f64, y: f64| {
        let inside = x >= 0.0 && y >= 0.0 && x <= (img.width() - 1) as f64 && y <= (img.height() - 1) as f64;
        inside.then(|| {
            let (xi, yi) = ((x as usize).min(img.width() - 2), (y as usize).min(img.height() - 2));
            let (fx, fy) = (x - xi as f64, y - yi as f64);
            let top = px(img, xi, yi) * (1.0 - fx) + px(img, xi + 1, yi) * fx;
            let bottom = px(img, xi, yi + 1) * (1.0 - fx) + px(img, xi + 1, yi + 1) * fx;
            top * (1.0 - fy) + bottom * fy
        })
    };
    let (mut jx, mut jy) = ([0.0; 8], [0.0; 8]);
    let mut pts = Vec::new(); // (template, steepest descent, sample)
    for y in y0..=y1 {
        for x in x0..=x1 {
            let q = wl * glam::DVec3::new(x as f64, y as f64, 1.0);
            let Some(v) = sample(q.x / q.z, q.y / q.z) else { continue };
            let (gx, gy) = ((px(t, x + 1, y) - px(t, x - 1, y)) * 0.5 * s, (px(t, x, y + 1) - px(t, x, y - 1)) * 0.5 * s);
            jacobian(class, (x as f64 - c.x) / s, (y as f64 - c.y) / s, &mut jx, &mut jy);
            pts.push((px(t, x, y), std::array::from_fn::<f64, 8, _>(|i| gx * jx[i] + gy * jy[i]), v));
        }
    }
    let n = pts.len() as f64;
    let mean_std = |f: fn(&(f64, [f64; 8], f64)) -> f64| {
        let m = pts.iter().map(f).sum::<f64>() / n;
        (m, (pts.iter().map(|p| (f(p) - m).powi(2)).sum::<f64>() / n).sqrt())
    };
    let ((mt, st), (mi, si)) = (mean_std(|p| p.0), mean_std(|p| p.2));
    let (mut h, mut b, mut sse) = ([[0.0; 8]; 8], [0.0; 8], 0.0);
    for (tv, sd, v) in &pts {
        let e = (v - mi) * st / si - (tv - mt);
        sse += e * e;
        for r in 0..k {
            b[r] += sd[r] * e;
            for q in 0..k {
                h[r][q] += sd[r] * sd[q];
            }
        }
    }
    (solve_spd(&h, &b, k).unwrap(), (sse / n).sqrt() / st)
}

/// The fixed-point Gauss-Newton step against the f64 one at the same warps, from the
/// solution's neighbourhood out to a few pixels, as the largest difference of the motions of
/// the region's corners. Bound: the samples differ from f64 interpolation by the Q8 position
/// rounding (at most 1/512 px each way) and the Q4 rounding (1/32 level), which, through the
/// Gauss-Newton solve, moves a step by a few thousandths of a pixel; 0.01 px leaves a margin
/// and is still a tenth of the accuracy the registration tests ask for. Residuals (in template
/// standard deviations) agree to 0.005.
#[test]
fn fixed_point_steps_are_within_their_bound_of_f64() {
    let s = setup();
    let (r, _) = region(&s, 1);
    let frame = s.scene.frame(3).to_gray();
    let t = s.template.level(0);
    let rot = DMat3::from_angle(0.01);
    for class in [ModelClass::Translation, ModelClass::Similarity, ModelClass::Homography] {
        // A shift, a turn (the affine gather) and a slight perspective (the projective one).
        let tilt = DMat3::from_cols_array(&[1.0, 0.0, 2e-5, 0.0, 1.0, -1e-5, 0.0, 0.0, 1.0]);
        for (w, wl) in [DMat3::IDENTITY, DMat3::from_translation(DVec2::new(0.3, -0.7)), DMat3::from_translation(DVec2::new(-2.6, 1.2)) * rot, rot * tilt].into_iter().enumerate() {
            let tpl = level::Template::new(t, 0, r, class).unwrap();
            let mut v = vec![0; tpl.len()];
            let got = tpl.step(&frame, &wl, 1, &mut v, &mut Vec::new()).unwrap();
            let (want, residual) = f64_step(t, &frame, r, class, wl);
            let norm = tpl.norm();
            let apply = |dp: &[f64]| norm.inverse() * increment(class, &dp[..class.params()]) * norm;
            let (a, b) = (apply(&got.dp), apply(&want));
            let diff = tpl.corners().iter().map(|&p| ((a * p).truncate() / (a * p).z - (b * p).truncate() / (b * p).z).length()).fold(0.0, f64::max);
            eprintln!("{class:?} at warp {w}: steps differ by {diff:.5} px, residual {:.5} vs {residual:.5}", got.residual);
            assert!(diff <= 0.01, "{class:?}: steps differ by {diff} px");
            assert!((got.residual - residual).abs() <= 0.005, "{class:?}: residual {} vs {residual}", got.residual);
        }
    }
}

/// The scores [`search::Grid::scores`] must equal: every template pixel summed in f64 for every
/// shift (sums of integers, so exact), the pixels outside the frame left out.
fn scores_by_definition(g: &search::Grid, radius: i32) -> Vec<f64> {
    let ((x0, x1), (y0, y1)) = (g.x, g.y);
    let tv: Vec<(i64, i64, f64)> = (y0..=y1).flat_map(|y| (x0..=x1).map(move |x| (x as i64, y as i64, g.t.row(y)[x] as f64))).collect();
    let (w, h) = (g.img.width() as i64, g.img.height() as i64);
    let mut scores = Vec::new();
    for dy in -radius as i64..=radius as i64 {
        for dx in -radius as i64..=radius as i64 {
            let (ox, oy) = (g.start.0 + dx, g.start.1 + dy);
            let mut sums = [0.0; 5];
            let mut n = 0.0;
            for &(x, y, v) in &tv {
                let (u, w2) = (x + ox, y + oy);
                if u < 0 || w2 < 0 || u >= w || w2 >= h {
                    continue;
                }
                let iv = g.img.row(w2 as usize)[u as usize] as f64;
                n += 1.0;
                for (s, add) in sums.iter_mut().zip([v, iv, v * v, iv * iv, v * iv]) {
                    *s += add;
                }
            }
            scores.push(if tv.is_empty() { 0.0 } else if n < tv.len() as f64 * 0.5 { f64::NEG_INFINITY } else { search::ncc(n, sums) });
        }
    }
    scores
}

#[test]
fn search_scores_equal_their_definition() {
    let s = setup();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let mut partial = 0;
    for i in [0, 4, 7] {
        let frame = Pyramid::new(s.scene.frame(i).to_gray(), 3);
        for _ in 0..12 {
            // Regions anywhere, partly outside the image too, and starts far enough off that
            // some shifts leave the frame.
            let (x0, y0) = (rng.random_range(-40.0..300.0), rng.random_range(-40.0..220.0));
            let r = [x0, y0, x0 + rng.random_range(0.0..90.0), y0 + rng.random_range(0.0..70.0)];
            let init = DMat3::from_translation(DVec2::new(rng.random_range(-30.0..30.0), rng.random_range(-30.0..30.0)));
            let (level, radius) = (rng.random_range(0..4), rng.random_range(0..7));
            let g = search::Grid::new(&s.template, &frame, r, init, level);
            let (got, want) = (g.scores(radius), scores_by_definition(&g, radius));
            let bits = |v: &[f64]| v.iter().map(|s| s.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&got), bits(&want), "frame {i} region {r:?} level {level} radius {radius}");
            partial += got.iter().filter(|s| s.is_infinite()).count();
        }
    }
    assert!(partial > 0, "no shift left the frame: the border cases went untested");
}

#[test]
fn a_template_over_the_u32_budget_of_its_row_sums_scores_its_definition() {
    // Rows of 1100 bright pixels: 59 of them fill the u32 sums of products (by the bound),
    // the template has 100, whose products overflow u32 (about 5.7e9).
    let mut rng = rand::rngs::StdRng::seed_from_u64(9);
    let image = Gray::from_fn(1200, 120, |_, _| [rng.random_range(200..=255)]);
    let p = Pyramid::new(image, 1);
    let g = search::Grid::new(&p, &p, [40.0, 10.0, 1139.0, 109.0], DMat3::IDENTITY, 0);
    let (got, want) = (g.scores(2), scores_by_definition(&g, 2));
    assert_eq!(got.iter().map(|s| s.to_bits()).collect::<Vec<_>>(), want.iter().map(|s| s.to_bits()).collect::<Vec<_>>());
    assert_eq!(got[12], 1.0, "the template against itself");
}

#[test]
fn a_broad_peak_is_unique_and_a_repeat_is_not() {
    // A smooth blob: one broad, strong peak. Stripes with a period of 8 pixels: peaks 8 apart.
    let blob = Gray::from_fn(160, 120, |x, y| [(255.0 * (-((x as f64 - 80.0).powi(2) + (y as f64 - 60.0).powi(2)) / 800.0).exp()) as u8]);
    let stripes = Gray::from_fn(160, 120, |x, y| [if (x / 4) % 2 == 0 { 200 } else { 40 + (y / 30) as u8 * 20 }]);
    for (image, unique) in [(blob, true), (stripes, false)] {
        let p = Pyramid::new(image, 1);
        let (m, best, runner_up) = search_translation(&p, &p, [50.0, 30.0, 110.0, 90.0], DMat3::IDENTITY, 0, 10);
        // Stripes fit as well one period off (the first such shift wins).
        assert!((best - 1.0).abs() < 1e-9 && (!unique || m.abs_diff_eq(DMat3::IDENTITY, 1e-12)), "found {m:?} at {best}");
        assert_eq!(best - runner_up >= 0.05, unique, "best {best}, runner-up {runner_up}");
    }
}

#[test]
fn sums_convert_to_f64_exactly_as_a_cast_does() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(5);
    let edges = [0, 1, u32::MAX as u64, 1 << 32, (1 << 32) + 1, (1 << 48) + 12345, (1 << 53) - 1];
    for v in edges.into_iter().chain((0..10_000).map(|_| rng.random_range(0..1u64 << 53))) {
        assert_eq!(search::exact_f64(v).to_bits(), (v as f64).to_bits(), "{v}");
    }
}
