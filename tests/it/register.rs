//! Registration accuracy against ground truth: the synthetic scene (exact maps), the chess
//! light field (gantry positions), Middlebury (disparity) and Oxford graf (homographies).

use std::sync::OnceLock;

use glam::DMat3;
use painted_aperture::geometry::{corner_error, ModelClass, Transform};
use painted_aperture::register::{register, ModelChoice, Preset, Region, Report, Settings};
use painted_aperture::session::{import, FrameEntry, ImportOptions, Mode, Session, SessionWriter};
use painted_aperture::synthetic::{Scene, Surface};

use super::util::{chess, data, shared, Synthetic};

/// The standard synthetic scene written as a session once per test process.
fn synthetic() -> &'static Synthetic {
    static S: OnceLock<Synthetic> = OnceLock::new();
    S.get_or_init(|| Synthetic::new(Scene::standard(2)))
}

fn errors(report: &Report, truth: impl Fn(usize) -> DMat3, rect: [f64; 4]) -> Vec<f64> {
    report
        .frames
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let m = f.matrix.unwrap_or_else(|| panic!("frame {i} failed: {:?}", f.error));
            let est = Transform::from_row_major(ModelClass::Homography, m);
            corner_error(&est, &Transform { class: ModelClass::Homography, m: truth(i) }, rect)
        })
        .collect()
}

fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

#[test]
fn synthetic_planes_to_a_tenth_of_a_pixel() {
    let s = synthetic();
    for k in 0..s.scene.planes.len() {
        let [x, y, w, h] = s.scene.plane_region(k, 120, 90).expect("plane visible alone");
        let focus = Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
        let report = register(&s.session, focus, &Settings::preset(Preset::Balanced, ModelChoice::Auto, 1), |_, _| {}).unwrap();
        let truth = |i| DMat3::from_cols_array(&s.scene.frame_to_detail(i, k)).transpose();
        let e = errors(&report, truth, focus.rect());
        let worst = e.iter().copied().fold(0.0, f64::max);
        let count = |m: ModelClass| report.frames.iter().filter(|f| f.model == Some(m)).count();
        eprintln!("plane {k}: median {:.3} px, worst {worst:.3} px; translation {}/{}", median(&e), count(ModelClass::Translation), e.len());
        assert!(median(&e) <= 0.1 && worst <= 0.3, "plane {k}: median {} worst {worst}", median(&e));
    }
}

/// A low-texture plane slanted in X and Y, seen from camera offsets on `rings`: the exact map
/// is affine, a shift is off by up to a pixel across the region.
fn slant(rings: &[(f64, usize)]) -> (Synthetic, Region) {
    let scene = Scene::surface(5, (480, 360), 2, rings, Surface { depth: 4.0, slope: [0.5, 0.3], bend: 0.0 });
    (Synthetic::new(scene), Region { x: 150, y: 110, w: 180, h: 140 })
}

/// Over a grid of the slant's focus region, per frame, where its map puts each point's true
/// correspondence less the point (detail pixels).
fn slant_offsets(s: &Synthetic, report: &Report) -> Vec<Vec<glam::DVec2>> {
    let pts: Vec<(f64, f64)> = (0..10).flat_map(|j| (0..10).map(move |i| (151.5 + 18.0 * i as f64, 111.5 + 14.0 * j as f64))).collect();
    report.frames.iter().enumerate().map(|(i, f)| {
        let m = Transform::from_row_major(ModelClass::Homography, f.matrix.unwrap_or_else(|| panic!("frame {i}: {:?}", f.error)));
        pts.iter().map(|&(x, y)| m.apply(glam::DVec2::from_array(s.scene.frame_point(i, x, y))).unwrap() - glam::DVec2::new(x, y)).collect()
    }).collect()
}

/// Each frame's mean distance between where its map and where the truth put the points.
fn slant_errors(s: &Synthetic, report: &Report) -> Vec<f64> {
    slant_offsets(s, report).iter().map(|o| o.iter().map(|d| d.length()).sum::<f64>() / o.len() as f64).collect()
}

#[test]
fn accurate_fits_a_slant_the_features_miss_and_keeps_a_shift_where_there_is_none() {
    // The features' GRIC cannot see the slant at their noise level; the photometric residual
    // can.
    let (s, focus) = slant(&[(0.06, 6)]);
    let run = |p| register(&s.session, focus, &Settings::preset(p, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    let (balanced, accurate) = (run(Preset::Balanced), run(Preset::Accurate));
    let (eb, ea) = (median(&slant_errors(&s, &balanced)), median(&slant_errors(&s, &accurate)));
    let models = |r: &Report| r.frames.iter().map(|f| f.model.unwrap()).collect::<std::collections::BTreeSet<_>>();
    eprintln!("slant: balanced {eb:.3} px {:?}, accurate {ea:.3} px {:?}", models(&balanced), models(&accurate));
    assert!(ea <= 0.05 && eb >= 3.0 * ea, "balanced {eb}, accurate {ea}");
    assert!(models(&accurate).iter().all(|&m| m == ModelClass::Affine || m == ModelClass::Homography));
    assert!(accurate.frames.iter().all(|f| f.photometric.len() >= 3), "scored classes in the report");
    // On a fronto-parallel plane the residual asks for no more than a shift.
    let fronto = synthetic();
    let [x, y, w, h] = fronto.scene.plane_region(1, 120, 90).unwrap();
    let report = register(&fronto.session, Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 }, &Settings::preset(Preset::Accurate, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    assert!(report.frames.iter().all(|f| f.model == Some(ModelClass::Translation)), "{:?}", report.frames.iter().map(|f| f.model).collect::<Vec<_>>());
}

#[test]
fn accurate_solves_the_frames_maps_together() {
    // `accurate`'s joint registration (every frame also aligned on its nearest neighbours,
    // the maps solved together) against the same preset without it, on the slant's exact
    // maps, 12 frames on two rings: the frame-to-frame noise of the maps is what it takes out.
    let (s, focus) = slant(&[(0.03, 6), (0.06, 6)]);
    let accurate = Settings::preset(Preset::Accurate, ModelChoice::Auto, 1);
    let run = |settings: &Settings| register(&s.session, focus, settings, |_, _| {}).unwrap();
    let (alone, joint) = (run(&Settings { joint: false, ..accurate }), run(&accurate));
    // The error, and its part that differs between frames (each point's offset less its mean
    // over the frames: what blurs the focal plane).
    let measure = |r: &Report| {
        let o = slant_offsets(&s, r);
        let (n, m) = (o.len() as f64, o[0].len());
        let mean: Vec<glam::DVec2> = (0..m).map(|k| o.iter().map(|f| f[k]).sum::<glam::DVec2>() / n).collect();
        let varying = (o.iter().flat_map(|f| f.iter().zip(&mean).map(|(d, c)| (*d - *c).length_squared())).sum::<f64>() / (n * m as f64)).sqrt();
        (slant_errors(&s, r).iter().sum::<f64>() / n, varying)
    };
    let ((ea, va), (ej, vj)) = (measure(&alone), measure(&joint));
    eprintln!("slant, accurate: error {ea:.4} px alone, {ej:.4} px solved together; between frames {va:.4} -> {vj:.4} px RMS");
    // Measured: 0.0390 -> 0.0319 px, between frames 0.0327 -> 0.0222 px.
    assert!(ej <= 0.9 * ea && vj <= 0.8 * va, "alone {ea} / {va}, together {ej} / {vj}");
    assert_eq!(joint.frames.iter().map(|f| f.model).collect::<Vec<_>>(), alone.frames.iter().map(|f| f.model).collect::<Vec<_>>(), "the same classes");
    assert!(joint.frames.iter().all(|f| f.neighbours > 0) && alone.frames.iter().all(|f| f.neighbours == 0));
    // A homography solved together is written as every report's (h33 = 1): the render mixes
    // maps linearly between planes, which holds for one scale only.
    let homographies = run(&Settings { model: ModelChoice::Fixed(ModelClass::Homography), ..accurate });
    for f in &homographies.frames {
        let m = f.matrix.expect("registered");
        assert!(f.neighbours > 0 && m.iter().all(|v| v.is_finite()) && (m[8] - 1.0).abs() < 1e-12, "{m:?}");
    }
}

#[test]
fn fast_takes_a_second_look_at_frames_that_moved_past_its_gate() {
    // The handheld video of ../shared/data: the book moves past `fast`'s 8% gate in 9 of the
    // 62 frames (17, 18, 40-42, 54-57), which its 15% second try registers (or, a few pixels
    // past it, the predicted shift's search, which looks a step of its level beyond). Against
    // `balanced` (whose gate is 15%), fast's maps move the region's corners 0.9 px at the
    // median, 2.3 px at worst: a handheld phone video's spread, not a wrong match (which
    // would be tens of pixels).
    let dir = tempfile::tempdir().unwrap();
    let s = import(&shared("handheld_iphone5_desk_video/frames_every8"), &dir.path().join("s"), &ImportOptions::default(), |_| {}).unwrap();
    let focus = Region { x: 150, y: 100, w: 90, h: 150 };
    let run = |p| register(&s, focus, &Settings::preset(p, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    let (fast, balanced) = (run(Preset::Fast), run(Preset::Balanced));
    let truth = |i: usize| Transform::from_row_major(ModelClass::Homography, balanced.frames[i].matrix.expect("balanced registers every frame")).m;
    let e = errors(&fast, truth, focus.rect());
    let worst = e.iter().copied().fold(0.0, f64::max);
    eprintln!("handheld book, fast against balanced: median {:.3} px, worst {worst:.3} px", median(&e));
    assert!(worst <= 3.0, "fast against balanced: {e:?}");
}

#[test]
fn fast_matches_features_near_the_shift_a_coarse_search_predicts() {
    // Middlebury Art's region moves 48 px between the views, past `fast`'s 8% gate (37 px):
    // matched over the gate, its few matches are chance ones and the frame falls to direct
    // alignment alone (its search, a step past the gate, finds the shift); matched near the
    // shift the coarse search finds (over the same gate and a step of its level, 16 times
    // coarser), the features fit it.
    let p = |n: &str| data(&format!("middlebury/Art/{n}.png"));
    let (session, _dir) = pair(&p("view1"), &p("view5"));
    let focus = Region { x: 112, y: 64, w: 96, h: 96 };
    let fast = Settings::preset(Preset::Fast, ModelChoice::Auto, 1);
    let run = |s: &Settings| register(&session, focus, s, |_, _| {}).unwrap().frames.remove(0);
    let (near, whole) = (run(&fast), run(&Settings { predict: false, ..fast }));
    let shift = |f: &painted_aperture::register::FrameReport| f.matrix.map(|m| glam::DVec2::new(m[2], m[5])).unwrap_or_else(|| panic!("{:?}", f.error));
    eprintln!("Art: near the prediction {:?} {} matches {:?}; over the gate {:?} {} matches {:?}", near.method, near.matches, shift(&near), whole.method, whole.matches, shift(&whole));
    assert_eq!(near.method, Some(painted_aperture::register::Method::FeaturesDirect));
    assert_eq!(whole.method, Some(painted_aperture::register::Method::Direct));
    assert!((shift(&near) - shift(&whole)).length() <= 0.5 && shift(&near).x > 40.0, "{:?} against {:?}", shift(&near), shift(&whole));
}

/// A one-frame session: `detail` and `frame` as they are.
fn pair(detail: &std::path::Path, frame: &std::path::Path) -> (Session, tempfile::TempDir) {
    use painted_aperture::raster::io::load_rgb;
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Import, Default::default(), &load_rgb(detail).unwrap(), None).unwrap();
    w.add_frame(&load_rgb(frame).unwrap(), FrameEntry::default()).unwrap();
    (w.finish().unwrap(), dir)
}

/// The `size x size` window of known disparity with the smallest standard deviation (a flat
/// surface facing the camera), on a 10-pixel grid: its corner and its median disparity.
fn flattest_window(disp: &painted_aperture::raster::Gray, scale: f64, size: usize) -> ([usize; 2], f64) {
    let (w, h) = (disp.width(), disp.height());
    let mut best = (f64::INFINITY, [0, 0], 0.0);
    for y in (20..h - size - 20).step_by(10) {
        for x in (80..w - size - 20).step_by(10) {
            let mut v: Vec<f64> = (y..y + size).flat_map(|yy| (x..x + size).map(move |xx| (xx, yy))).map(|(xx, yy)| disp.pixel(xx, yy)[0] as f64 / scale).collect();
            if v.contains(&0.0) {
                continue;
            }
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let std = (v.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            v.sort_by(f64::total_cmp);
            if std < best.0 {
                best = (std, [x, y], v[v.len() / 2]);
            }
        }
    }
    (best.1, best.2)
}

#[test]
fn middlebury_translation_is_the_disparity() {
    use painted_aperture::raster::io::load_gray;
    for (scene, left, right, disp, scale) in [("Art", "view1", "view5", "disp1", 3.0), ("Teddy", "im2", "im6", "disp2", 4.0)] {
        let p = |n: &str| data(&format!("middlebury/{scene}/{n}.png"));
        let (session, _dir) = pair(&p(left), &p(right));
        let d = load_gray(&p(disp)).unwrap();
        let ([x, y], want) = flattest_window(&d, scale, 60);
        let focus = Region { x: x as u32, y: y as u32, w: 60, h: 60 };
        let report = register(&session, focus, &Settings::preset(Preset::Accurate, ModelChoice::Fixed(ModelClass::Translation), 1), |_, _| {}).unwrap();
        let f = &report.frames[0];
        let m = f.matrix.unwrap_or_else(|| panic!("{scene}: {:?}", f.error));
        // The right view's pixel x shows the left view's x + d: the map adds the disparity.
        eprintln!("{scene}: region {x},{y}: shift {:.3}, {:.3}; disparity {want:.3} ({:?})", m[2], m[5], f.method);
        assert!((m[2] - want).abs() <= 0.25 && m[5].abs() <= 0.25, "{scene}: shift {:?} vs disparity {want}", (m[2], m[5]));
    }
}

fn homography_file(name: &str) -> DMat3 {
    let text = std::fs::read_to_string(data(&format!("oxford_graf/{name}"))).unwrap();
    let v: Vec<f64> = text.split_whitespace().map(|t| t.parse().unwrap()).collect();
    DMat3::from_cols_array(&v.try_into().unwrap()).transpose()
}

/// H1toN maps img1's pixels into imgN's; the report maps the frame (imgN) to the detail
/// (img1), so its inverse is compared with H1toN on img1's corners. The focus region is the
/// image less a 32-pixel border (the border pixels' gradients are clamped).
#[test]
fn graf_homographies_within_a_pixel() {
    for (img, h) in [("img2", "H1to2p"), ("img3", "H1to3p")] {
        let (session, _dir) = pair(&data("oxford_graf/img1.png"), &data(&format!("oxford_graf/{img}.png")));
        let focus = Region { x: 32, y: 32, w: 736, h: 576 };
        let report = register(&session, focus, &Settings::preset(Preset::Accurate, ModelChoice::Fixed(ModelClass::Homography), 1), |_, _| {}).unwrap();
        let f = &report.frames[0];
        let m = f.matrix.unwrap_or_else(|| panic!("graf {img}: {:?}", f.error));
        let est = Transform::from_row_major(ModelClass::Homography, m).inverse().unwrap();
        let e = corner_error(&est, &Transform { class: ModelClass::Homography, m: homography_file(h) }, [0.0, 0.0, 799.0, 639.0]);
        eprintln!("graf {img}: corner error {e:.3} px, {} matches, {} inliers, {:?}", f.matches, f.inliers, f.method);
        assert!(e <= 1.0, "graf {img}: mean corner error {e} px");
    }
}

/// Graf's first view turned 40 degrees about its centre: the plain descriptors match
/// nothing consistent there, so `accurate` takes its steered last look, and registers the turn
/// to within a pixel; without that look the frame is refused, not misplaced.
#[test]
fn a_turned_frame_gets_a_steered_look() {
    use painted_aperture::raster::{io::load_rgb, Rgb};
    let img = load_rgb(&data("oxford_graf/img1.png")).unwrap();
    let (w, h) = (img.width(), img.height());
    let centre = glam::DVec2::new((w - 1) as f64 / 2.0, (h - 1) as f64 / 2.0);
    // Frame pixels to detail pixels.
    let turn = DMat3::from_translation(centre) * DMat3::from_angle(40f64.to_radians()) * DMat3::from_translation(-centre);
    let frame = Rgb::from_fn(w, h, |x, y| {
        let p = turn.transform_point2(glam::DVec2::new(x as f64, y as f64));
        if p.x < 0.0 || p.y < 0.0 || p.x >= (w - 1) as f64 || p.y >= (h - 1) as f64 {
            return [128; 3];
        }
        let (x0, y0) = (p.x as usize, p.y as usize);
        let (ax, ay) = (p.x - x0 as f64, p.y - y0 as f64);
        let at = |u, v, c| img.pixel(u, v)[c] as f64;
        [0, 1, 2].map(|c| ((at(x0, y0, c) * (1.0 - ax) + at(x0 + 1, y0, c) * ax) * (1.0 - ay) + (at(x0, y0 + 1, c) * (1.0 - ax) + at(x0 + 1, y0 + 1, c) * ax) * ay).round() as u8)
    });
    let (session, _dir) = session_of(&img, &[frame]);
    let focus = Region { x: 250, y: 170, w: 300, h: 300 };
    let accurate = Settings::preset(Preset::Accurate, ModelChoice::Auto, 1);
    let f = &register(&session, focus, &accurate, |_, _| {}).unwrap().frames[0];
    let m = f.matrix.unwrap_or_else(|| panic!("the turned frame: {:?}", f.error));
    let e = corner_error(&Transform::from_row_major(ModelClass::Homography, m), &Transform { class: ModelClass::Homography, m: turn }, focus.rect());
    eprintln!("turned 40 degrees: corner error {e:.3} px, {:?}, {} matches, {} inliers", f.model, f.matches, f.inliers);
    assert!(e <= 1.0, "turned 40 degrees: {e} px off");
    let plain = &register(&session, focus, &Settings { oriented: false, ..accurate }, |_, _| {}).unwrap().frames[0];
    assert!(plain.matrix.is_none(), "the plain look placed it: {:?}", plain.matrix);
}

/// The sparse presets cannot register graf's 20-40 degree turns (their descriptors are not
/// steered): a frame is refused or right, never a fit on a few inliers that is wrong across
/// the region (before the residual test, `fast` gave both frames 23-28 px off).
#[test]
fn graf_is_refused_or_right_never_wrong() {
    for preset in [Preset::Fast, Preset::Balanced] {
        for (img, h) in [("img2", "H1to2p"), ("img3", "H1to3p")] {
            let (session, _dir) = pair(&data("oxford_graf/img1.png"), &data(&format!("oxford_graf/{img}.png")));
            let focus = Region { x: 32, y: 32, w: 736, h: 576 };
            let f = &register(&session, focus, &Settings::preset(preset, ModelChoice::Auto, 1), |_, _| {}).unwrap().frames[0];
            match f.matrix {
                Some(m) => {
                    let est = Transform::from_row_major(ModelClass::Homography, m).inverse().unwrap();
                    let e = corner_error(&est, &Transform { class: ModelClass::Homography, m: homography_file(h) }, [0.0, 0.0, 799.0, 639.0]);
                    assert!(e <= 1.0, "{preset:?} graf {img}: registered {e:.2} px off");
                }
                None => assert!(f.error.as_deref().is_some_and(|e| e.contains("residual")), "{preset:?} graf {img}: {:?}", f.error),
            }
        }
    }
}

/// Translation of each chess frame regressed on the gantry position (a, b in the file name):
/// on one surface the shift is linear in the camera position.
#[test]
fn chess_translations_are_linear_in_the_gantry_position() {
    let s = chess();
    for focus in [Region { x: 970, y: 440, w: 90, h: 160 }, Region { x: 700, y: 220, w: 100, h: 200 }] {
        let report = register(&s, focus, &Settings::preset(Preset::Accurate, ModelChoice::Fixed(ModelClass::Translation), 1), |_, _| {}).unwrap();
        let mut rows = Vec::new();
        for (entry, f) in s.frames().iter().zip(&report.frames) {
            let src = entry.source.as_deref().unwrap();
            let parts: Vec<&str> = src.split('_').collect();
            let (a, b): (f64, f64) = (parts[3].parse().unwrap(), parts[4].parse().unwrap());
            let m = f.matrix.unwrap_or_else(|| panic!("{src}: {:?}", f.error));
            rows.push(([1.0, a, b], [m[2], m[5]]));
        }
        let resid = linear_residuals(&rows);
        let rms = (resid.iter().map(|r| r * r).sum::<f64>() / resid.len() as f64).sqrt();
        let worst = resid.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        eprintln!("chess {focus:?}: residual rms {rms:.3} px, worst {worst:.3} px");
        assert!(rms <= 0.2, "residual rms {rms}");
    }
}

/// `--model auto` fits one class to the whole capture (the least summed GRIC): a close call
/// decided frame by frame made the focal plane wobble between views (one frame affine, the
/// rest translations, on these pieces before).
#[test]
fn auto_fits_one_class_to_the_capture() {
    let s = chess();
    let focus = Region { x: 560, y: 300, w: 280, h: 200 };
    let report = register(&s, focus, &Settings::preset(Preset::Accurate, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    let models: std::collections::BTreeSet<_> = report.frames.iter().map(|f| f.model).collect();
    assert_eq!(models.len(), 1, "{models:?}");
    // Where each frame sees the region's centre: linear in the gantry position for one
    // surface, whichever class maps it.
    let centre = glam::DVec2::new(560.0 + 140.0, 300.0 + 100.0);
    let scale = s.detail_size().0 as f64 / s.frame_size().0 as f64; // frame pixels to detail pixels
    let mut rows = Vec::new();
    for (entry, f) in s.frames().iter().zip(&report.frames) {
        let parts: Vec<&str> = entry.source.as_deref().unwrap().split('_').collect();
        let m = Transform::from_row_major(ModelClass::Homography, f.matrix.unwrap());
        let seen = m.inverse().unwrap().apply(centre).unwrap() * scale;
        rows.push(([1.0, parts[3].parse().unwrap(), parts[4].parse().unwrap()], seen.to_array()));
    }
    let resid = linear_residuals(&rows);
    let rms = (resid.iter().map(|r| r * r).sum::<f64>() / resid.len() as f64).sqrt();
    eprintln!("chess pieces, auto ({models:?}): shifts linear in the gantry position within {rms:.3} px RMS");
    assert!(rms <= 0.2, "residual rms {rms}");
}

/// Least-squares residuals of y ~ x (3 regressors, 2 outputs), by the normal equations.
fn linear_residuals(rows: &[([f64; 3], [f64; 2])]) -> Vec<f64> {
    let mut ata = DMat3::ZERO;
    let mut aty = [glam::DVec3::ZERO; 2];
    for (x, y) in rows {
        let v = glam::DVec3::from_array(*x);
        ata += DMat3::from_cols(v * x[0], v * x[1], v * x[2]);
        for k in 0..2 {
            aty[k] += v * y[k];
        }
    }
    let inv = ata.inverse();
    let coef = [inv * aty[0], inv * aty[1]];
    rows.iter().flat_map(|(x, y)| (0..2).map(move |k| y[k] - coef[k].dot(glam::DVec3::from_array(*x)))).collect()
}

/// Removes the wall-clock fields, which differ run to run and machine to machine.
fn without_times(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Object(m) => {
            m.remove("time_ms");
            m.remove("total_ms");
            m.values_mut().for_each(without_times);
        }
        serde_json::Value::Array(a) => a.iter_mut().for_each(without_times),
        _ => {}
    }
}

/// Equal, numbers within `tol` relative (floats may differ in the last bits between x86_64
/// and ARM libm, in the one `ln` of RANSAC's stopping rule; everything else is exact IEEE).
fn assert_json_close(a: &serde_json::Value, b: &serde_json::Value, tol: f64, at: &str) {
    use serde_json::Value::*;
    match (a, b) {
        (Number(x), Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= tol * x.abs().max(y.abs()).max(1.0), "{at}: {x} vs {y}");
        }
        (Object(x), Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{at}: keys");
            x.iter().for_each(|(k, v)| assert_json_close(v, &y[k], tol, &format!("{at}.{k}")));
        }
        (Array(x), Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}: length");
            x.iter().zip(y).enumerate().for_each(|(i, (p, q))| assert_json_close(p, q, tol, &format!("{at}[{i}]")));
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

/// One seed, one answer: the chess registration report equals the golden file on every
/// target (the same file is checked on the host and under qemu-arm). `REGENERATE=1` rewrites it.
#[test]
fn same_seed_same_report_on_every_target() {
    let s = chess();
    let focus = Region { x: 970, y: 440, w: 90, h: 160 };
    let report = register(&s, focus, &Settings::preset(Preset::Balanced, ModelChoice::Auto, 7), |_, _| {}).unwrap();
    let mut got = serde_json::to_value(&report).unwrap();
    without_times(&mut got);
    let golden = data("truth/register_chess_seed7.json");
    if std::env::var_os("REGENERATE").is_some() {
        std::fs::write(&golden, serde_json::to_string_pretty(&got).unwrap() + "\n").unwrap();
    }
    let want: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&golden).unwrap()).unwrap();
    assert_json_close(&got, &want, 1e-9, "report");
}

/// A session of `frames` with `detail`, in a temporary folder.
fn session_of(detail: &painted_aperture::raster::Rgb, frames: &[painted_aperture::raster::Rgb]) -> (Session, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Stream, Default::default(), detail, None).unwrap();
    for f in frames {
        w.add_frame(f, FrameEntry::default()).unwrap();
    }
    (w.finish().unwrap(), dir)
}

/// Adds noise of standard deviation `sigma` grey levels (the mean of 12 uniforms, a close
/// Gaussian with integer-free, libm-free arithmetic), clamped to 0..=255.
fn noisy(img: &painted_aperture::raster::Rgb, sigma: f64, seed: u64) -> painted_aperture::raster::Rgb {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let data = img.as_slice().iter().map(|&v| (v as f64 + sigma * ((0..12).map(|_| rng.random::<f64>()).sum::<f64>() - 6.0)).round().clamp(0.0, 255.0) as u8).collect();
    painted_aperture::raster::Rgb::from_vec(img.width(), img.height(), data).unwrap()
}

#[test]
fn noise_small_regions_and_featureless_frames() {
    let s = synthetic();
    let every = |k: usize| (0..s.scene.offsets.len()).step_by(k).collect::<Vec<_>>();
    // Sigma 10 grey levels on every frame (the detail stays clean, as a still would be).
    // The session's frames and detail are the scene's, read back rather than drawn again (drawing
    // is most of this test's time under qemu-arm).
    let detail = s.session.load_detail().unwrap();
    let frames: Vec<_> = every(3).iter().map(|&i| noisy(&s.session.load_frame(i).unwrap(), 10.0, i as u64)).collect();
    let (session, _d) = session_of(&detail, &frames);
    let [x, y, w, h] = s.scene.plane_region(1, 160, 120).unwrap();
    let focus = Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
    let report = register(&session, focus, &Settings::preset(Preset::Balanced, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    let idx = every(3);
    let e = errors(&report, |j| DMat3::from_cols_array(&s.scene.frame_to_detail(idx[j], 1)).transpose(), focus.rect());
    let worst = e.iter().copied().fold(0.0, f64::max);
    eprintln!("noise sigma 10: median {:.3} px, worst {worst:.3} px", median(&e));
    assert!(median(&e) <= 0.1 && worst <= 0.4, "noise: median {} worst {worst}", median(&e));

    // A 48x36 focus region (detail pixels: 24x18 in the frames).
    let [x, y, _, _] = s.scene.plane_region(2, 48, 36).unwrap();
    let focus = Region { x: x as u32, y: y as u32, w: 48, h: 36 };
    let report = register(&s.session, focus, &Settings::preset(Preset::Accurate, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    let e = errors(&report, |i| DMat3::from_cols_array(&s.scene.frame_to_detail(i, 2)).transpose(), focus.rect());
    let worst = e.iter().copied().fold(0.0, f64::max);
    eprintln!("48x36 region: median {:.3} px, worst {worst:.3} px", median(&e));
    assert!(median(&e) <= 0.15 && worst <= 0.5, "48x36: median {} worst {worst}", median(&e));

    // Flat and saturated frames: every frame fails with a reason, none gets a matrix.
    for v in [0u8, 255] {
        let flat = painted_aperture::raster::Rgb::from_fn(400, 300, |_, _| [v; 3]);
        let (session, _d) = session_of(&detail, &[flat.clone(), flat]);
        let report = register(&session, Region { x: 300, y: 200, w: 100, h: 80 }, &Settings::preset(Preset::Fast, ModelChoice::Auto, 1), |_, _| {}).unwrap();
        for f in &report.frames {
            assert!(f.status == "failed" && f.matrix.is_none() && f.error.as_deref().is_some_and(|e| !e.is_empty()), "{f:?}");
        }
    }
}

#[test]
fn focus_region_outside_the_detail_is_an_error() {
    let s = chess();
    let e = register(&s, Region { x: 1300, y: 700, w: 200, h: 50 }, &Settings::preset(Preset::Fast, ModelChoice::Auto, 1), |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("outside the 1400x800 detail"), "{e}");
    assert!("10,10,0,5".parse::<Region>().unwrap_err().contains("zero area"));
    assert!("10,10,5".parse::<Region>().is_err() && "a,1,2,3".parse::<Region>().is_err() && "-1,0,4,4".parse::<Region>().is_err());
    let e = "99999999999,0,4,4".parse::<Region>().unwrap_err();
    assert!(e.contains("X 99999999999 is larger than any image"), "{e}");
}

/// An image of one of several kinds (noise, smooth blobs, stripes, flat, a step), from `seed`.
fn kind_image(kind: u8, w: usize, h: usize, seed: u64) -> painted_aperture::raster::Rgb {
    let hash = |x: usize, y: usize| {
        let v = (x as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F) ^ seed.wrapping_mul(0x1656_67B1_9E37_79F9);
        (v ^ (v >> 29)).wrapping_mul(0xBF58_476D_1CE4_E5B9) >> 56
    };
    painted_aperture::raster::Rgb::from_fn(w, h, |x, y| {
        let v = match kind % 5 {
            0 => hash(x, y) as u8,
            1 => (128.0 + 100.0 * ((x as f64 * 0.21 + seed as f64).sin() * (y as f64 * 0.17).cos())) as u8,
            2 => if (x / 3) % 2 == 0 { 40 } else { 210 },
            3 => 128,
            _ => if x * 2 < w { 30 } else { 220 },
        };
        [v, v / 2 + 60, 255 - v]
    })
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 24, ..Default::default() })]

    /// Registration on arbitrary images and regions: an error or a report, never a panic; no
    /// non-finite matrix; a frame `ok` has its model and matrix, and a feature fit's RMS is
    /// within its own inlier threshold.
    #[test]
    fn registration_never_returns_a_non_finite_or_an_unfounded_answer(
        (kind, seed, w, h) in (0u8..5, 0u64..1000, 48usize..128, 40usize..96),
        shifts in proptest::collection::vec((-4i32..=4, -4i32..=4, 0u8..5), 1..4),
        (rx, ry, rw, rh) in (0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64, 0.0..1.0f64),
        (preset, model) in (0usize..3, 0usize..5),
    ) {
        let detail = kind_image(kind, w, h, seed);
        // Frames: the detail shifted (edges clamped), some of another kind altogether.
        let frames: Vec<_> = shifts.iter().map(|&(dx, dy, k)| {
            let other = kind_image(k, w, h, seed + 1);
            let src = if k < 3 { &detail } else { &other };
            painted_aperture::raster::Rgb::from_fn(w, h, |x, y| src.pixel((x as i32 + dx).clamp(0, w as i32 - 1) as usize, (y as i32 + dy).clamp(0, h as i32 - 1) as usize))
        }).collect();
        let (session, _d) = session_of(&detail, &frames);
        // At least a third of each side (smaller ones are refused before any work: tested
        // apart), anywhere.
        let (gw, gh) = ((w as f64 * (0.34 + 0.66 * rw)) as u32, (h as f64 * (0.34 + 0.66 * rh)) as u32);
        let region = Region { x: (rx * (w as u32 - gw) as f64) as u32, y: (ry * (h as u32 - gh) as f64) as u32, w: gw, h: gh };
        let preset = [Preset::Fast, Preset::Balanced, Preset::Accurate][preset];
        let model = [ModelChoice::Auto, ModelChoice::Fixed(ModelClass::Translation), ModelChoice::Fixed(ModelClass::Similarity), ModelChoice::Fixed(ModelClass::Affine), ModelChoice::Fixed(ModelClass::Homography)][model];
        let settings = Settings::preset(preset, model, seed);
        if let Ok(report) = register(&session, region, &settings, |_, _| {}) {
            for f in &report.frames {
                if let Some(m) = f.matrix {
                    proptest::prop_assert!(m.iter().all(|v| v.is_finite()), "{f:?}");
                }
                if f.status == "ok" {
                    proptest::prop_assert!(f.matrix.is_some() && f.model.is_some(), "{f:?}");
                    if let Some(rms) = f.rms_px {
                        proptest::prop_assert!(rms.is_finite() && rms <= settings.ransac.inlier_threshold() + 1e-9, "{f:?}");
                    }
                } else {
                    proptest::prop_assert!(f.error.is_some() && f.reason.is_some(), "{f:?}");
                }
            }
        }
    }
}
