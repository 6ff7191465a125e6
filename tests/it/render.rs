//! Rendering against ground truth: the synthetic scene's ideal aperture and in-focus mask,
//! refocusing the chess light field, aperture size and ghosting.

use std::sync::OnceLock;

use glam::{DMat3, DVec3};
use painted_aperture::aperture::{Aperture, Shape};
use painted_aperture::compose::{Matte, MatteKind};
use painted_aperture::raster::{Gray, Rgb};
use painted_aperture::register::{ModelChoice, Preset, Region, Settings};
use painted_aperture::render::{render, RenderSettings, Rendered};
use painted_aperture::session::Session;
use painted_aperture::synthetic::Scene;

use super::util::{chess, write_scene};

struct Synthetic {
    scene: Scene,
    session: Session,
    _dir: tempfile::TempDir,
}

/// The standard synthetic scene (three planes, 36 frames on three rings) as a session.
fn synthetic() -> &'static Synthetic {
    static S: OnceLock<Synthetic> = OnceLock::new();
    S.get_or_init(|| {
        let scene = Scene::standard(3);
        let (session, dir) = write_scene(&scene);
        Synthetic { scene, session, _dir: dir }
    })
}

fn settings(focus: Region) -> RenderSettings {
    RenderSettings { focus, planes: Vec::new(), aperture: Aperture::default(), matte: Matte::default(), register: Settings::preset(Preset::Balanced, ModelChoice::Auto, 1), focus_stack: None }
}

fn region([x, y, w, h]: [usize; 4]) -> Region {
    Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 }
}

/// PSNR (dB, 8-bit RGB) of `a` against `b` over the pixels where `mask` holds.
fn psnr(a: &Rgb, b: &Rgb, mask: impl Fn(usize) -> bool) -> f64 {
    let (mut se, mut n) = (0.0, 0usize);
    for (i, (p, q)) in a.as_slice().chunks_exact(3).zip(b.as_slice().chunks_exact(3)).enumerate() {
        if mask(i) {
            se += p.iter().zip(q).map(|(&u, &v)| (u as f64 - v as f64).powi(2)).sum::<f64>();
            n += 3;
        }
    }
    10.0 * (255.0f64.powi(2) / (se / n as f64).max(1e-12)).log10()
}

fn iou(matte: &Gray, truth: impl Fn(usize) -> bool) -> f64 {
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
    let scene = &s.scene;
    let positions: Vec<Option<[f64; 2]>> = (0..scene.offsets.len()).map(|i| Some(scene.aperture_position(i, k))).collect();
    let w = Aperture::default().weights(&positions).unwrap().share;
    let frames: Vec<Rgb> = (0..scene.offsets.len()).map(|i| s.session.load_frame(i).unwrap()).collect();
    let maps: Vec<DMat3> = (0..frames.len()).map(|i| DMat3::from_cols_array(&scene.frame_to_detail(i, k)).transpose().inverse()).collect();
    let (dw, dh) = scene.detail_size;
    let (fw, fh) = scene.frame_size();
    Rgb::from_fn(dw, dh, |x, y| {
        let (mut acc, mut total) = ([0.0; 3], 0.0);
        for ((f, m), &wi) in frames.iter().zip(&maps).zip(&w) {
            let p = *m * DVec3::new(x as f64, y as f64, 1.0);
            if p.x < 0.0 || p.y < 0.0 || p.x > (fw - 1) as f64 || p.y > (fh - 1) as f64 {
                continue;
            }
            let (x0, y0) = ((p.x as usize).min(fw - 2), (p.y as usize).min(fh - 2));
            let (ax, ay) = (p.x - x0 as f64, p.y - y0 as f64);
            for c in 0..3 {
                let at = |u: usize, v: usize| f.pixel(u, v)[c] as f64;
                let v = (at(x0, y0) * (1.0 - ax) + at(x0 + 1, y0) * ax) * (1.0 - ay) + (at(x0, y0 + 1) * (1.0 - ax) + at(x0 + 1, y0 + 1) * ax) * ay;
                acc[c] += wi * v;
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
    let blend_in_db = psnr(&out.blend, &detail, inside);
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
    let g = img.to_gray();
    let (mut sum, mut n) = (0.0, 0);
    for y in r.y as usize + 1..(r.y + r.h) as usize - 1 {
        for x in r.x as usize + 1..(r.x + r.w) as usize - 1 {
            let at = |u: usize, v: usize| g.pixel(u, v)[0] as f64;
            sum += ((at(x + 1, y) - at(x - 1, y)) / 2.0).powi(2) + ((at(x, y + 1) - at(x, y - 1)) / 2.0).powi(2);
            n += 1;
        }
    }
    sum / n as f64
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
