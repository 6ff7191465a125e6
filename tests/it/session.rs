//! Sessions through the library on both targets: a synthetic capture written and read back,
//! the importer, and an interrupted writer.

use std::fs;

use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::session::{import, FrameEntry, ImportOptions, Mode, Session, SessionError, SessionWriter};
use painted_aperture::synthetic::Scene;
use serde_json::Map;

#[test]
fn synthetic_capture_round_trip() {
    let scene = Scene::new(3, (160, 120), 2, &[(0.03, 4), (0.06, 6)]);
    let dir = tempfile::tempdir().unwrap();
    let detail = scene.detail();
    let mut w = SessionWriter::create(dir.path(), Mode::Spots, Map::new(), &detail, None).unwrap();
    let frames: Vec<Rgb> = (0..scene.offsets.len()).map(|i| scene.frame(i)).collect();
    for (i, f) in frames.iter().enumerate() {
        w.add_frame(f, FrameEntry { spot: Some(i as u32), t_ms: Some(33 * i as u64), ..Default::default() }).unwrap();
    }
    let s = w.finish().unwrap();
    let s = Session::load(s.dir()).unwrap();
    assert_eq!((s.len(), s.frame_size(), s.is_complete()), (10, (80, 60), true));
    assert_eq!(s.load_detail().unwrap(), detail);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(&s.load_frame(i).unwrap(), f, "frame {i}");
        assert_eq!(s.frames()[i].spot, Some(i as u32));
    }
}

#[test]
fn writer_stopped_after_k_frames_loads_k_incomplete() {
    for k in [1, 4] {
        let dir = tempfile::tempdir().unwrap();
        let mut w = SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &Rgb::new(8, 8), None).unwrap();
        for i in 0..k {
            w.add_frame(&Rgb::from_fn(4, 4, |_, _| [i as u8; 3]), FrameEntry::default()).unwrap();
        }
        drop(w); // no finish(): what a crash leaves, short of the kill (tested on the host)
        let s = Session::load(dir.path()).unwrap();
        assert_eq!((s.len(), s.is_complete()), (k, false));
    }
}

#[test]
fn import_scales_frames_and_records_sources() {
    let src = tempfile::tempdir().unwrap();
    let big = Rgb::from_fn(900, 300, |x, y| [(x / 4) as u8, (y / 2) as u8, 50]);
    rio::save(&big, &src.path().join("b_detail.png")).unwrap();
    for name in ["c1.png", "a0.jpg", "c2.png"] {
        rio::save(&big, &src.path().join(name)).unwrap();
    }
    fs::write(src.path().join("notes.txt"), "not an image").unwrap();
    let out = tempfile::tempdir().unwrap();
    let dest = out.path().join("s");
    let opts = ImportOptions { detail: Some("b_detail.png".into()), frame_width: 300 };
    let mut seen = Vec::new();
    let s = import(src.path(), &dest, &opts, |i, n| seen.push((i, n))).unwrap();
    assert_eq!(seen, [(1, 3), (2, 3), (3, 3)]);
    assert_eq!((s.detail_size(), s.frame_size()), ((900, 300), (300, 100)));
    let sources: Vec<_> = s.frames().iter().map(|f| f.source.clone().unwrap()).collect();
    assert_eq!(sources, ["a0.jpg", "c1.png", "c2.png"]);
    assert_eq!(s.meta().detail.source.as_deref(), Some("b_detail.png"));
    // Never enlarged: a wider --frame-width keeps the frames' own size.
    let opts = ImportOptions { frame_width: 5000, ..ImportOptions::default() };
    let s = import(src.path(), &out.path().join("t"), &opts, |_, _| {}).unwrap();
    assert_eq!((s.frame_size(), s.len()), ((900, 300), 3));
    // The same target twice is refused.
    let e = import(src.path(), &dest, &ImportOptions::default(), |_, _| {}).unwrap_err();
    assert!(matches!(e, SessionError::Exists { .. }), "{e}");
}

#[test]
fn import_refuses_mixed_sizes_and_empty_folders() {
    let src = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("no .png or .jpg"), "{e}");
    rio::save(&Rgb::new(20, 10), &src.path().join("1.png")).unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("besides the detail"), "{e}");
    rio::save(&Rgb::new(20, 10), &src.path().join("2.png")).unwrap();
    rio::save(&Rgb::new(21, 10), &src.path().join("3.png")).unwrap();
    let e = import(src.path(), &out.path().join("s"), &ImportOptions::default(), |_, _| {}).unwrap_err();
    assert!(e.to_string().contains("3.png") && e.to_string().contains("21x10"), "{e}");
}
