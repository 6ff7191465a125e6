//! Reconstruction between the aperture samples (`--reconstruct spread`) against the ideal
//! continuous aperture: ghosting from few frames, the in-focus plane kept, a drawn bokeh
//! filled.

use std::time::Instant;

use glam::DMat3;
use painted_aperture::aperture::{Aperture, Shape, Sweep, SWEEP};
use painted_aperture::demo;
use painted_aperture::raster::{resize, Filter, Rgb};
use painted_aperture::register::scaling;
use painted_aperture::render::preview::PreviewSet;
use painted_aperture::render::{render, Reconstruct, RenderSettings};
use painted_aperture::synthetic::Scene;

use super::render::{ghosting, ideal_of, interior, psnr, region, settings, sunflower};
use super::util::{chess, write_scene};

/// Camera offsets fill a disc of this radius (world units): 20 detail pixels of parallax on
/// the box (depth 5), 10 on the background and 20 the other way on the front panel.
const R: f64 = 0.25;

/// Inside the box, away from the front panel by more than its parallax (`plane_region`'s
/// margin, the largest parallax, leaves no room at this size).
const FOCUS: [usize; 4] = [240, 100, 60, 60];

/// Frame counts, and the frames of the ideal they are scored against.
const COUNTS: [usize; 4] = [8, 16, 32, 64];
const IDEAL: usize = 96;

#[test]
fn few_frames_reconstructed_score_as_many_averaged() {
    let mut scene = Scene::new(5, (400, 300), 2, &[]);
    let k = 1; // the box in focus
    let radius = scene.focal * R / scene.planes[k].depth;
    let aperture = Aperture { radius: Some(radius), shape: Shape::Disc };
    scene.offsets = sunflower(IDEAL, R);
    let t = Instant::now();
    let frames: Vec<Rgb> = (0..scene.offsets.len()).map(|i| scene.frame(i)).collect();
    let ideal = ideal_of(&scene, &frames, &aperture, k);
    eprintln!("ideal: {} frames, {:.1} s", frames.len(), t.elapsed().as_secs_f64());
    drop(frames);
    let labels = scene.detail_labels();
    let (w, h) = scene.detail_size;
    // Out of focus: the other planes, away from the box's edges (where the reference view
    // and the aperture see different surfaces).
    let box_inner = interior(&labels, w, k, 2);
    let out: Vec<bool> = (0..labels.len()).map(|i| labels[i] as usize != k).collect();
    let inside = |i: usize| box_inner[i];
    // Ghosting on the background's interior, whose blur radius is 10 detail pixels.
    let background = interior(&labels, w, 2, 24);
    // Where the error is (printed, BENCHMARKS.md): off the picture's border (40 px, where only
    // some frames see), the background's interior and what lies within the front panel's
    // blur radius (20 px) of it.
    let off_border = |i: usize| (40..w - 40).contains(&(i % w)) && (40..h - 40).contains(&(i / w));
    let panel_or_not: Vec<u8> = labels.iter().map(|&l| (l != 0) as u8).collect();
    let clear_of_panel = interior(&panel_or_not, w, 1, 20);
    let mask = |f: &dyn Fn(usize) -> bool| (0..labels.len()).map(f).collect::<Vec<bool>>();
    let zones = [
        ("background interior", mask(&|i| background[i] && off_border(i))),
        ("near the panel", mask(&|i| out[i] && labels[i] != 0 && !clear_of_panel[i] && off_border(i))),
        ("border", mask(&|i| out[i] && !off_border(i))),
    ];
    let mut table = Vec::new();
    for n in COUNTS {
        scene.offsets = sunflower(n, R);
        let (session, _dir) = write_scene(&scene);
        let focus = region(FOCUS);
        let detail = session.load_detail().unwrap();
        for reconstruct in [Reconstruct::None, Reconstruct::Spread] {
            let t = Instant::now();
            let r = render(&session, &RenderSettings { aperture: aperture.clone(), reconstruct, ..settings(focus) }, &mut |_, _, _| {}).unwrap();
            let blend = r.enlarged_blend();
            let (out_db, blend_db, in_db) = (psnr(&r.images[0], &ideal, |i| out[i]), psnr(&blend, &ideal, |i| out[i]), psnr(&r.images[0], &detail, inside));
            let ghosts = ghosting(&blend, Some(&ideal), &background, 10.0);
            eprintln!("{n} frames, {}: out of focus {blend_db:.2} dB vs the ideal (composite {out_db:.2}), ghosting {ghosts:.4}, in focus {in_db:.2} dB vs the detail, {:.2} s", reconstruct.name(), t.elapsed().as_secs_f64());
            let by_zone: Vec<String> = zones.iter().map(|(name, zone)| format!("{name} {:.2} dB", psnr(&blend, &ideal, |i| zone[i]))).collect();
            eprintln!("    out of focus by zone: {}", by_zone.join(", "));
            table.push((n, reconstruct, blend_db, in_db, ghosts));
        }
    }
    // Measured, the same on the host and under qemu-arm: blend alone 44.7 / 48.2 dB (8
    // frames, plain / spread), 48.8 / 51.4 (16), 52.3 / 53.0 (32), 53.6 / 53.7 (64). Issue 12
    // asks spread 8 >= plain 32 and spread 16 >= plain 64: not yet (the gap is at depth
    // edges; interiors are within a dB).
    let find = |n: usize, r: Reconstruct| *table.iter().find(|t| t.0 == n && t.1 == r).expect("every count ran both ways");
    let gain = |n: usize| find(n, Reconstruct::Spread).2 - find(n, Reconstruct::None).2;
    assert!(gain(8) >= 2.5 && gain(16) >= 1.5 && gain(64) >= -0.3, "{table:?}");
    assert!(table.iter().all(|t| t.3 >= 42.0), "{table:?}");
    // Ghosting (the energy of the difference above the background's blur cut-off), measured
    // on both targets: 0.562 / 0.253 (8 frames), 0.423 / 0.229 (16), 0.249 / 0.221 (32),
    // 0.232 / 0.219 (64); 8 reconstructed frames ghost about as little as 32 averaged, 16 as 64.
    let ghosts = |n: usize, r: Reconstruct| find(n, r).4;
    assert!(ghosts(8, Reconstruct::Spread) <= 0.6 * ghosts(8, Reconstruct::None), "{table:?}");
    assert!(ghosts(16, Reconstruct::Spread) <= 1.02 * ghosts(64, Reconstruct::None), "{table:?}");
    assert!(ghosts(8, Reconstruct::Spread) <= 1.1 * ghosts(32, Reconstruct::None), "{table:?}");
}

#[test]
fn the_preview_reconstructs_at_its_cheaper_fineness() {
    // The device preview of 8 frames, plain and spread ([`Fineness::PREVIEW`]): the
    // background's copies smoothed as in the render (its own energy above the blur's cut-off,
    // no reference at the preview's aperture), the box as sharp as the detail.
    let mut scene = Scene::new(5, (400, 300), 2, &[]);
    scene.offsets = sunflower(8, R);
    let detail = scene.detail();
    let preview = |reconstruct| {
        let mut set = PreviewSet::new(&detail, scene.frame_size(), (800, 480), reconstruct);
        for i in 0..scene.offsets.len() {
            set.add(&scene.frame(i), format!("frames/{:04}.ppm", i + 1));
        }
        let t = Instant::now();
        let r = set.render(region(FOCUS)).unwrap();
        (r, t.elapsed().as_secs_f64())
    };
    let ((plain, t_plain), (spread, t_spread)) = (preview(Reconstruct::None), preview(Reconstruct::Spread));
    assert_eq!((spread.images[0].width(), spread.images[0].height()), scene.detail_size, "the detail is not shrunk on an 800x480 screen");
    let background = interior(&scene.detail_labels(), scene.detail_size.0, 2, 24);
    let (before, after) = (ghosting(&plain.enlarged_blend(), None, &background, 10.0), ghosting(&spread.enlarged_blend(), None, &background, 10.0));
    let inside = interior(&scene.detail_labels(), scene.detail_size.0, 1, 2);
    let sharp = psnr(&spread.images[0], &detail, |i| inside[i]);
    eprintln!("preview, 8 frames: ghosting plain {before:.3}, spread {after:.3} ({:.2}x less); box {sharp:.1} dB against the detail; {t_plain:.2} s / {t_spread:.2} s", before / after);
    // Measured: 1.072 plain, 0.600 spread (1.79x less),
    // the box at 68.0 dB.
    assert!(before >= 1.5 * after, "ghosting {before} -> {after}");
    assert!(sharp >= 42.0, "box {sharp} dB");
}

#[test]
fn the_depth_sweep_finds_each_planes_parallax() {
    // 16 frames with their true maps: the sweep's scale against the truth (the focal plane's
    // depth over the depth each reference pixel sees), on each plane's interior. The front
    // panel is nearly flat: where nothing varies the sweep keeps the plane nearest the focal
    // plane (measured, not asserted).
    let mut scene = Scene::new(5, (400, 300), 2, &[]);
    scene.offsets = sunflower(16, R);
    let k = 1;
    let (fw, fh) = scene.frame_size();
    let to_ref = scaling(scene.detail_size, (fw, fh));
    let to_detail = scaling((fw, fh), scene.detail_size);
    let reference = resize(&scene.detail(), fw, fh, Filter::Area);
    let mut sweep = Sweep::new(&reference, (0, 0, fw, fh));
    for i in 0..scene.offsets.len() {
        let m = DMat3::from_cols_array(&scene.frame_to_detail(i, k)).transpose();
        sweep.add(&scene.frame(i), &SWEEP.map(|a| (to_ref * (to_detail + (m - to_detail) * a)).inverse()), 1000);
    }
    let found = sweep.finish();
    let mut centre = scene.clone();
    centre.offsets = vec![[0.0, 0.0]];
    let labels = centre.frame_labels(0);
    for plane in 0..3 {
        let inner = interior(&labels, fw, plane, 6);
        let truth = (scene.planes[k].depth / scene.planes[plane].depth) as f32;
        let mut err: Vec<f32> = (0..labels.len()).filter(|&i| inner[i]).map(|i| (found.scale[i] - truth).abs()).collect();
        err.sort_by(f32::total_cmp);
        let (median, p90) = (err[err.len() / 2], err[err.len() * 9 / 10]);
        eprintln!("plane {plane} (scale {truth}): sweep error median {median:.3}, 90th percentile {p90:.3}");
        assert!(plane == 0 || (median <= 0.05 && p90 <= 0.35), "plane {plane}: {median} {p90}");
    }
}

#[test]
fn the_chess_demos_back_row_loses_its_copies() {
    // The demo: 24 views focused on the front pawn. A plain blend shows the back row as a grid
    // of copies; its blur radius is the difference of the two rows' aperture extents. No
    // reference there: the ghosting measure is the render's own energy above the blur's cut-off.
    let s = chess();
    let (front, back) = (demo::FOCUS, region([330, 90, 80, 160]));
    let run = |focus, reconstruct| render(&s, &RenderSettings { reconstruct, ..settings(focus) }, &mut |_, _, _| {}).unwrap();
    let plain = run(front, Reconstruct::None);
    let blur = (plain.report.aperture.extent - run(back, Reconstruct::None).report.aperture.extent).abs();
    let spread = run(front, Reconstruct::Spread);
    let w = plain.images[0].width();
    let row: Vec<bool> = (0..w * plain.images[0].height()).map(|i| (330..410).contains(&(i % w)) && (90..250).contains(&(i / w))).collect();
    let (before, after) = (ghosting(&plain.images[0], None, &row, blur), ghosting(&spread.images[0], None, &row, blur));
    eprintln!("chess demo, back row (blur radius {blur:.1} px): ghosting plain {before:.3}, spread {after:.3} ({:.2}x less)", before / after);
    assert!(before >= 3.0 * after, "ghosting {before} -> {after}");
}
