//! Rendering against ground truth: the synthetic scene's ideal aperture and in-focus mask,
//! refocusing the chess light field, aperture size and ghosting.

use std::sync::OnceLock;

use glam::{DMat3, DVec3};
use painted_aperture::aperture::{Aperture, Shape};
use painted_aperture::compose::{Matte, MatteKind};
use painted_aperture::raster::{Gray, Rgb};
use painted_aperture::register::{ModelChoice, Preset, Region, Settings};
use painted_aperture::render::{render, RenderSettings};
use painted_aperture::synthetic::Scene;

use painted_aperture::session::{import, ImportOptions};

use super::util::{chess, shared, write_scene, Synthetic};

/// The standard synthetic scene (three planes, 36 frames on three rings) as a session.
fn synthetic() -> &'static Synthetic {
    static S: OnceLock<Synthetic> = OnceLock::new();
    S.get_or_init(|| Synthetic::new(Scene::standard(3)))
}

pub(super) fn settings(focus: Region) -> RenderSettings {
    RenderSettings::new(focus, Settings::preset(Preset::Balanced, ModelChoice::Auto, 1))
}

pub(super) fn region([x, y, w, h]: [usize; 4]) -> Region {
    Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 }
}

/// PSNR (dB, 8-bit RGB) of `a` against `b` over the pixels where `mask` holds.
pub(super) fn psnr(a: &Rgb, b: &Rgb, mask: impl Fn(usize) -> bool) -> f64 {
    let (mut se, mut n) = (0.0, 0usize);
    for (i, (p, q)) in a.as_slice().chunks_exact(3).zip(b.as_slice().chunks_exact(3)).enumerate() {
        if mask(i) {
            se += p.iter().zip(q).map(|(&u, &v)| (u as f64 - v as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (255.0f64.powi(2) / (se / n as f64).max(1e-12)).log10()
}

pub(super) fn iou(matte: &Gray, truth: impl Fn(usize) -> bool) -> f64 {
    let (mut both, mut either) = (0, 0);
    for (i, &m) in matte.as_slice().iter().enumerate() {
        let (a, b) = (m >= 128, truth(i));
        both += (a && b) as usize;
        either += (a || b) as usize;
    }
    both as f64 / either as f64
}

/// The ideal synthetic aperture at the detail resolution: every frame moved by its true map
/// for plane `k` (f64 bilinear sampling, straight to detail pixels), weighted by the aperture
/// of the true positions, each pixel the mean of the frames that see it.
fn ideal(s: &Synthetic, k: usize) -> Rgb {
    let frames: Vec<Rgb> = (0..s.scene.offsets.len()).map(|i| s.session.load_frame(i).unwrap()).collect();
    ideal_of(&s.scene, &frames, &Aperture::default(), k)
}

/// [`ideal`] of `frames`, the frames of `scene`, through `aperture`.
pub(super) fn ideal_of(scene: &Scene, frames: &[Rgb], aperture: &Aperture, k: usize) -> Rgb {
    let positions: Vec<Option<[f64; 2]>> = (0..scene.offsets.len()).map(|i| Some(scene.aperture_position(i, k))).collect();
    let w = aperture.weights(&positions).unwrap().share;
    let maps: Vec<DMat3> = (0..frames.len()).map(|i| DMat3::from_cols_array(&scene.frame_to_detail(i, k)).transpose().inverse()).collect();
    let (dw, dh) = scene.detail_size;
    let (fw, fh) = scene.frame_size();
    Rgb::from_fn(dw, dh, |x, y| {
        let (mut acc, mut total) = ([0.0; 3], 0.0);
        for ((f, m), &wi) in frames.iter().zip(&maps).zip(&w) {
            if wi == 0.0 {
                continue;
            }
            let p = *m * DVec3::new(x as f64, y as f64, 1.0);
            if p.x < 0.0 || p.y < 0.0 || p.x > (fw - 1) as f64 || p.y > (fh - 1) as f64 {
                continue;
            }
            let (x0, y0) = ((p.x as usize).min(fw - 2), (p.y as usize).min(fh - 2));
            let (ax, ay) = (p.x - x0 as f64, p.y - y0 as f64);
            for (c, a) in acc.iter_mut().enumerate() {
                let at = |u: usize, v: usize| f.pixel(u, v)[c] as f64;
                let v = (at(x0, y0) * (1.0 - ax) + at(x0 + 1, y0) * ax) * (1.0 - ay) + (at(x0, y0 + 1) * (1.0 - ax) + at(x0 + 1, y0 + 1) * ax) * ay;
                *a += wi * v;
            }
            total += wi;
        }
        acc.map(|v| (v / total).round() as u8)
    })
}

#[test]
fn synthetic_composite_matches_the_ideal_aperture_and_the_detail() {
    let s = synthetic();
    let k = 1; // the textured box
    let focus = region(s.scene.plane_region(k, 120, 90).unwrap());
    let out = render(&s.session, &settings(focus), &mut |_, _, _| {}).unwrap();
    assert!(out.report.left_out.is_empty(), "{:?}", out.report.left_out);
    let labels = s.scene.detail_labels();
    let detail = s.session.load_detail().unwrap();
    let ideal = ideal(s, k);
    let (inside, outside) = (|i: usize| labels[i] as usize == k, |i: usize| labels[i] as usize != k);
    let out_db = psnr(&out.images[0], &ideal, outside);
    let in_db = psnr(&out.images[0], &detail, inside);
    let blend_in_db = psnr(&out.enlarged_blend(), &detail, inside);
    let stack_iou = iou(&out.matte, inside);
    let seed = render(&s.session, &RenderSettings { matte: Matte { kind: MatteKind::Seed, ..Matte::default() }, ..settings(focus) }, &mut |_, _, _| {}).unwrap();
    let seed_iou = iou(&seed.matte, inside);
    let seed_in = psnr(&seed.images[0], &detail, inside);
    let seed_out = psnr(&seed.images[0], &ideal, outside);
    eprintln!("synthetic: out of focus {out_db:.2} dB vs ideal, in focus {in_db:.2} dB vs detail (blend alone {blend_in_db:.2} dB), stack IoU {stack_iou:.3}; seed matte: IoU {seed_iou:.3}, {seed_in:.2} / {seed_out:.2} dB");
    assert!(out_db >= 45.0, "out of focus {out_db:.2} dB");
    assert!(in_db >= 42.0, "in focus {in_db:.2} dB");
    assert!(stack_iou >= 0.9, "stack IoU {stack_iou:.3}");
}

/// Mean squared gradient (central differences of grey) inside `r`.
fn sharpness(img: &Rgb, r: Region) -> f64 {
    let w = img.width();
    let inside = |i: usize| (r.x as usize..(r.x + r.w) as usize).contains(&(i % w)) && (r.y as usize..(r.y + r.h) as usize).contains(&(i / w));
    masked_sharpness(img, &(0..w * img.height()).map(inside).collect::<Vec<_>>())
}

#[test]
fn chess_refocuses_on_the_front_and_the_back_rows() {
    let s = chess();
    let detail = s.load_detail().unwrap();
    let (front, back) = (Region { x: 970, y: 440, w: 90, h: 160 }, Region { x: 330, y: 90, w: 80, h: 160 });
    for (focus, other) in [(front, back), (back, front)] {
        let out = render(&s, &settings(focus), &mut |_, _, _| {}).unwrap();
        let img = &out.images[0];
        let kept = sharpness(img, focus) / sharpness(&detail, focus);
        let blurred = sharpness(&detail, other) / sharpness(img, other);
        eprintln!("chess focus {focus:?}: its sharpness {kept:.3} of the detail's, the other region {blurred:.2}x blurrier");
        assert!((kept - 1.0).abs() <= 0.1, "focus region sharpness ratio {kept:.3}");
        assert!(blurred >= 2.0, "other region only {blurred:.2}x blurrier");
    }
}

#[test]
fn handheld_focus_regions_are_as_sharp_as_the_detail() {
    // The hand-held desk video (62 frames): the grass planters' thin blades in front of a far
    // window, and the book's cover. Each, as the focus region, keeps the detail's sharpness;
    // the tissue box behind the book stays blurred either way.
    let dir = tempfile::tempdir().unwrap();
    let s = import(&shared("handheld_iphone5_desk_video/frames_every8"), &dir.path().join("s"), &ImportOptions::default(), |_| {}).unwrap();
    let detail = s.load_detail().unwrap();
    let (grass, book, tissues) = (Region { x: 100, y: 20, w: 250, h: 70 }, Region { x: 150, y: 100, w: 90, h: 150 }, Region { x: 280, y: 145, w: 115, h: 70 });
    for (focus, least) in [(grass, 0.95), (book, 0.99)] {
        let out = render(&s, &settings(focus), &mut |_, _, _| {}).unwrap();
        let kept = sharpness(&out.images[0], focus) / sharpness(&detail, focus);
        let behind = sharpness(&out.images[0], tissues) / sharpness(&detail, tissues);
        eprintln!("handheld focus {focus:?}: its sharpness {kept:.3} of the detail's, the tissue box {behind:.3}");
        assert!(kept >= least, "focus region sharpness ratio {kept:.3}");
        assert!(behind <= 0.4, "the tissue box kept {behind:.3} of its sharpness");
    }
}

/// Pixels of plane `k` at least `margin` pixels from any other plane (no frame sees an
/// occluder's edge there): a summed-area count of other labels over each window.
pub(super) fn interior(labels: &[u8], w: usize, k: usize, margin: usize) -> Vec<bool> {
    let h = labels.len() / w;
    let mut sat = vec![0u32; (w + 1) * (h + 1)];
    for y in 0..h {
        for x in 0..w {
            sat[(y + 1) * (w + 1) + x + 1] = (labels[y * w + x] as usize != k) as u32 + sat[y * (w + 1) + x + 1] + sat[(y + 1) * (w + 1) + x] - sat[y * (w + 1) + x];
        }
    }
    (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let (x0, y0, x1, y1) = (x.saturating_sub(margin), y.saturating_sub(margin), (x + margin + 1).min(w), (y + margin + 1).min(h));
            sat[y1 * (w + 1) + x1] + sat[y0 * (w + 1) + x0] - sat[y0 * (w + 1) + x1] - sat[y1 * (w + 1) + x0] == 0
        })
        .collect()
}

/// Ghosting: the mean energy, where `mask` holds, of the grey of `a` minus `b` (or of `a` alone,
/// where there is no reference) in the band above a defocus blur of radius `blur` pixels: the
/// difference minus its Gaussian blur of sigma `blur / 4` (three box passes), whose half-power
/// frequency (0.53 / blur) is about a disc blur's first zero (0.61 / blur). A smooth blur of
/// that radius has almost nothing there; shifted copies of the background are all there.
pub(super) fn ghosting(a: &Rgb, b: Option<&Rgb>, mask: &[bool], blur: f64) -> f64 {
    let (w, h) = (a.width(), a.height());
    let grey = |img: &Rgb| img.to_gray().as_slice().iter().map(|&v| v as f64).collect::<Vec<_>>();
    let mut d = grey(a);
    if let Some(b) = b {
        d.iter_mut().zip(grey(b)).for_each(|(x, y)| *x -= y);
    }
    // Three passes of a box of radius r: variance r (r + 1).
    let sigma = blur / 4.0;
    let r = ((sigma * sigma + 0.25).sqrt() - 0.5).round().max(1.0) as usize;
    let pass = |v: &[f64], stride: usize, len: usize, lines: usize, step: usize| {
        let mut out = vec![0.0; v.len()];
        for l in 0..lines {
            for i in 0..len {
                let (lo, hi) = (i.saturating_sub(r), (i + r).min(len - 1));
                out[l * step + i * stride] = (lo..=hi).map(|k| v[l * step + k * stride]).sum::<f64>() / (hi - lo + 1) as f64;
            }
        }
        out
    };
    let mut low = d.clone();
    for _ in 0..3 {
        low = pass(&pass(&low, 1, w, h, w), w, h, w, 1);
    }
    let (mut sum, mut n) = (0.0, 0);
    for i in (0..w * h).filter(|&i| mask[i]) {
        sum += (d[i] - low[i]).powi(2);
        n += 1;
    }
    sum / n as f64
}

/// Mean squared gradient of grey where `mask` holds.
pub(super) fn masked_sharpness(img: &Rgb, mask: &[bool]) -> f64 {
    let g = img.to_gray();
    let w = g.width();
    let (mut sum, mut n) = (0.0, 0);
    for y in 1..g.height() - 1 {
        for x in 1..w - 1 {
            if mask[y * w + x] {
                let at = |u: usize, v: usize| g.pixel(u, v)[0] as f64;
                sum += ((at(x + 1, y) - at(x - 1, y)) / 2.0).powi(2) + ((at(x, y + 1) - at(x, y - 1)) / 2.0).powi(2);
                n += 1;
            }
        }
    }
    sum / n as f64
}

#[test]
fn a_smaller_aperture_gives_a_sharper_background() {
    // Focal-plane positions of the standard scene: rings at 3.2, 6.4 and 9.6 detail pixels.
    let s = synthetic();
    let focus = region(s.scene.plane_region(1, 120, 90).unwrap());
    let background = interior(&s.scene.detail_labels(), s.scene.detail_size.0, 2, 24);
    let mut last = 0.0;
    for radius in [None, Some(7.0), Some(4.0)] {
        let st = RenderSettings { aperture: Aperture { radius, shape: Shape::Disc }, ..settings(focus) };
        let out = render(&s.session, &st, &mut |_, _, _| {}).unwrap();
        let sharp = masked_sharpness(&out.images[0], &background);
        eprintln!("aperture radius {radius:?}: {} frames, background sharpness {sharp:.2}", out.report.aperture.used);
        assert!(sharp > last * 1.01, "radius {radius:?}: {sharp} after {last}");
        last = sharp;
    }
}

/// `n` aperture positions filling a disc of radius `r` evenly (Vogel's sunflower spiral).
pub(super) fn sunflower(n: usize, r: f64) -> Vec<[f64; 2]> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n).map(|k| {
        let (rho, a) = (r * ((k as f64 + 0.5) / n as f64).sqrt(), golden * k as f64);
        [rho * a.cos(), rho * a.sin()]
    }).collect()
}

#[test]
fn ghosting_falls_as_frames_go_from_8_to_64() {
    // The same aperture, filled by ever more frames: discrete copies of the background give
    // way to a smooth blur. The residual structure of N frames is measured against the blend
    // of 2N on the background's interior; it falls, and so does the report's 1/sqrt(effective
    // frames).
    let mut scene = Scene::new(5, (400, 300), 2, &[]);
    let background = interior(&scene.detail_labels(), 400, 2, 24);
    let mut blends = Vec::new();
    for n in [8, 16, 32, 64] {
        scene.offsets = sunflower(n, 0.06);
        let (session, _dir) = write_scene(&scene);
        let focus = region(scene.plane_region(1, 60, 45).unwrap());
        let out = render(&session, &settings(focus), &mut |_, _, _| {}).unwrap();
        assert!(out.report.left_out.is_empty(), "{n} frames: {:?}", out.report.left_out);
        let e = out.report.aperture.effective_frames;
        assert!(e > 0.8 * n as f64 && e <= n as f64 + 1e-9, "{n} frames: effective {e}");
        blends.push(out.enlarged_blend());
    }
    let residual: Vec<f64> = blends.windows(2).map(|b| psnr(&b[0], &b[1], |i| background[i])).map(|db| 255.0 * 10f64.powf(-db / 20.0)).collect();
    eprintln!("ghosting (RMS grey levels against twice the frames): 8: {:.3}, 16: {:.3}, 32: {:.3}", residual[0], residual[1], residual[2]);
    assert!(residual.windows(2).all(|p| p[1] < p[0]), "{residual:?}");
}

#[test]
fn two_planes_in_focus_at_once_and_a_focus_stack() {
    let s = synthetic();
    let (box_region, back_region) = (region(s.scene.plane_region(1, 120, 90).unwrap()), region(s.scene.plane_region(2, 120, 90).unwrap()));
    let detail = s.session.load_detail().unwrap();
    let labels = s.scene.detail_labels();
    let one = render(&s.session, &settings(box_region), &mut |_, _, _| {}).unwrap();
    let two = render(&s.session, &RenderSettings { planes: vec![back_region], ..settings(box_region) }, &mut |_, _, _| {}).unwrap();
    assert_eq!(two.report.planes.len(), 1);
    let labels = &labels;
    // Planes' interiors: away from occluding edges, where the other plane's frames ghost.
    let w = s.scene.detail_size.0;
    let (inner_box, inner_back) = (interior(labels, w, 1, 24), interior(labels, w, 2, 24));
    let on = |mask: &[bool]| { let m = mask.to_vec(); move |i: usize| m[i] };
    let (box1, back1, box2, back2) = (psnr(&one.images[0], &detail, on(&inner_box)), psnr(&one.images[0], &detail, on(&inner_back)), psnr(&two.images[0], &detail, on(&inner_box)), psnr(&two.images[0], &detail, on(&inner_back)));
    eprintln!("one plane: box {box1:.1} dB, background {back1:.1} dB; two planes: box {box2:.1} dB, background {back2:.1} dB");
    assert!(box2 >= 42.0 && back2 >= 42.0 && back2 > back1 + 10.0, "box {box2:.1}, background {back2:.1} (one plane: {back1:.1})");
    // A focus stack over the scene's depths (the sweep's): the box (the focal plane, parallax
    // scale 1) is sharpest in the image at 1, the background (scale 1/2) in the one nearest
    // 1/2.
    let stack = render(&s.session, &RenderSettings { focus_stack: Some(5), ..settings(box_region) }, &mut |_, _, _| {}).unwrap();
    assert_eq!(stack.images.len(), 5);
    let scales = stack.report.focus_stack.clone().unwrap();
    assert!(scales.windows(2).all(|p| p[0] < p[1]) && scales.contains(&1.0), "{scales:?}");
    let db = |mask: &[bool]| -> Vec<f64> { (0..5).map(|a| psnr(&stack.images[a], &detail, |i| mask[i])).collect() };
    let (box_db, back_db) = (db(&inner_box), db(&inner_back));
    eprintln!("focus stack at {scales:.2?}, box: {box_db:.1?} dB; background: {back_db:.1?} dB");
    let best = |v: &[f64]| (0..v.len()).max_by(|&a, &b| v[a].total_cmp(&v[b])).unwrap();
    let (b, g) = (best(&box_db), best(&back_db));
    assert!(scales[b] == 1.0 && (scales[g] - 0.5).abs() <= 0.15, "{scales:?}: box sharpest at {b}, background at {g}");
    assert!(box_db[b] >= 42.0 && back_db[g] >= 42.0, "{box_db:?} {back_db:?}");
}

#[test]
fn bokeh_shapes_weight_the_frames() {
    let s = synthetic();
    let focus = region(s.scene.plane_region(1, 120, 90).unwrap());
    let dir = tempfile::tempdir().unwrap();
    // A mask open on its left half only: only frames on the left get weight.
    let mask = dir.path().join("half.png");
    painted_aperture::raster::io::save(&Gray::from_fn(32, 32, |x, _| [if x < 16 { 255 } else { 0 }]), &mask).unwrap();
    for name in ["hexagon", "star", mask.to_str().unwrap()] {
        let st = RenderSettings { aperture: Aperture { radius: None, shape: Shape::parse(name).unwrap() }, ..settings(focus) };
        let r = render(&s.session, &st, &mut |_, _, _| {}).unwrap().report;
        let sum: f64 = r.aperture.frames.iter().map(|f| f.weight).sum();
        assert!((sum - 1.0).abs() < 1e-9, "{name}: {sum}");
        if name.ends_with(".png") {
            assert!(r.aperture.frames.iter().all(|f| f.weight == 0.0 || f.position.unwrap()[0] < 1.0), "{:?}", r.aperture.frames);
            assert!(r.aperture.centre[0] < -2.0, "{:?}", r.aperture.centre);
        }
        eprintln!("{name}: {} frames used, centre {:?}", r.aperture.used, r.aperture.centre);
    }
}
