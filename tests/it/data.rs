//! The committed data sets are what their PROVENANCE says, and the synthetic scene's truth is
//! internally consistent.

use std::fs;

use painted_aperture::raster::io as rio;
use painted_aperture::synthetic::Scene;

use super::util::{chess, data};

#[test]
fn chess_session_is_the_centre_view_and_24_others() {
    let s = chess();
    assert!(s.is_complete());
    assert_eq!((s.detail_size(), s.len(), s.frame_size()), ((1400, 800), 24, (350, 200)));
    assert_eq!(s.meta().detail.source.as_deref(), Some("out_08_08_-818.578247_-3313.998047_.png"));
    // Every other grid view once, in name (row-major) order.
    let rows_cols: Vec<(u32, u32)> = s
        .frames()
        .iter()
        .map(|f| {
            let src = f.source.as_deref().expect("import records the source");
            (src[4..6].parse().unwrap(), src[7..9].parse().unwrap())
        })
        .collect();
    let want: Vec<(u32, u32)> = (0..5).flat_map(|r| (0..5).map(move |c| (4 * r, 4 * c))).filter(|&rc| rc != (8, 8)).collect();
    assert_eq!(rows_cols, want);
}

/// A 3x3 matrix from a whitespace-separated text file.
fn homography(name: &str) -> [f64; 9] {
    let text = fs::read_to_string(data(&format!("oxford_graf/{name}"))).unwrap();
    let v: Vec<f64> = text.split_whitespace().map(|t| t.parse().unwrap()).collect();
    v.try_into().expect("nine numbers")
}

#[test]
fn graf_images_and_homographies() {
    for i in 1..=3 {
        assert_eq!(rio::dimensions(&data(&format!("oxford_graf/img{i}.png"))).unwrap(), (800, 640));
    }
    for h in ["H1to2p", "H1to3p"] {
        let m = homography(h);
        assert!(m.iter().all(|v| v.is_finite()) && (m[8] - 1.0).abs() < 1e-9, "{h}: {m:?}");
    }
}

#[test]
fn middlebury_pairs_have_disparity() {
    for (scene, views, scale) in [("Art", ["view1", "view5", "disp1", "disp5"], 3.0), ("Teddy", ["im2", "im6", "disp2", "disp6"], 4.0)] {
        let size = rio::dimensions(&data(&format!("middlebury/{scene}/{}.png", views[0]))).unwrap();
        for v in views {
            assert_eq!(rio::dimensions(&data(&format!("middlebury/{scene}/{v}.png"))).unwrap(), size, "{scene}/{v}");
        }
        // Disparities are plausible for a pair 4 view-steps apart: tens of pixels.
        let d = rio::load_gray(&data(&format!("middlebury/{scene}/{}.png", views[2]))).unwrap();
        let known: Vec<f64> = d.as_slice().iter().filter(|&&v| v > 0).map(|&v| v as f64 / scale).collect();
        let mean = known.iter().sum::<f64>() / known.len() as f64;
        assert!(known.len() > d.as_slice().len() / 2 && (10.0..80.0).contains(&mean), "{scene}: mean disparity {mean}");
    }
    let total: u64 = walk(&data("")).iter().map(|p| fs::metadata(p).unwrap().len()).sum();
    assert!(total <= 20 << 20, "tests/data holds {total} bytes, more than 20 MB");
}

fn walk(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(walk(&p));
        } else {
            out.push(p);
        }
    }
    out
}

#[test]
fn synthetic_scene_truth() {
    let scene = Scene::standard(1);
    assert_eq!((scene.offsets.len(), scene.frame_size()), (36, (400, 300)));
    let labels = scene.detail_labels();
    // All three planes are in view, each over a sizeable area.
    for k in 0..3u8 {
        let n = labels.iter().filter(|&&l| l == k).count();
        assert!(n > labels.len() / 20, "plane {k} covers {n} pixels");
    }
    // Frames farther out on the rings move each plane farther; nearer planes move more.
    for i in [0, 8, 20] {
        let shift = |k| scene.aperture_position(i, k).iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(shift(0) > shift(1) && shift(1) > shift(2), "frame {i}");
        let m = scene.frame_to_detail(i, 1);
        assert_eq!((m[0], m[4], m[8]), (2.0, 2.0, 1.0));
    }
}
