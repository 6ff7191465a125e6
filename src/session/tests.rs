//! Writer/loader round trips and every way the loader refuses a session.

use std::fs;
use std::path::Path;

use serde_json::{Map, Value};

use super::*;
use crate::raster::Rgb;

fn frame(k: u8) -> Rgb {
    Rgb::from_fn(8, 6, |x, y| [k, x as u8 * 10, y as u8 * 20])
}

/// A complete session of 3 frames with a 16x12 detail.
fn write(dir: &Path) -> Session {
    let detail = Rgb::from_fn(16, 12, |x, y| [x as u8, y as u8, 9]);
    let mut w = SessionWriter::create(dir, Mode::Spots, Map::new(), &detail, None).unwrap();
    for k in 0..3 {
        let entry = FrameEntry { t_ms: Some(40 * k as u64), spot: Some(k), touch: Some([1.5, 2.0]), ..Default::default() };
        w.add_frame(&frame(k as u8), entry).unwrap();
    }
    w.finish().unwrap()
}

#[test]
fn round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let s = write(dir.path());
    assert!(s.is_complete());
    assert_eq!((s.len(), s.frame_size(), s.detail_size()), (3, (8, 6), (16, 12)));
    assert_eq!(s.frames()[2].file, "frames/0003.png");
    assert_eq!(s.frames()[2].spot, Some(2));
    let again = Session::load(&dir.path().join(INDEX)).unwrap();
    assert_eq!(again.meta(), s.meta());
    assert_eq!(again.load_frame(1).unwrap(), frame(1));
    assert_eq!(again.load_detail().unwrap().pixel(3, 4), [3, 4, 9]);
    // No temporary files are left behind.
    let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn unfinished_writer_leaves_incomplete_session() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &frame(0), None).unwrap();
    assert!(matches!(Session::load(dir.path()), Err(SessionError::NoFrames { complete: false, .. })));
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    w.add_frame(&frame(2), FrameEntry::default()).unwrap();
    drop(w);
    let s = Session::load(dir.path()).unwrap();
    assert_eq!((s.len(), s.is_complete()), (2, false));
}

#[test]
fn writer_refuses_mixed_sizes_and_existing_sessions() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &frame(0), None).unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    let e = w.add_frame(&Rgb::new(4, 4), FrameEntry::default()).unwrap_err();
    assert!(matches!(e, SessionError::Size { found_w: 4, want_w: 8, .. }), "{e}");
    assert_eq!(w.len(), 1);
    let e = SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &frame(0), None).unwrap_err();
    assert!(matches!(e, SessionError::Exists { .. }), "{e}");
}

/// Edits session.json of a fresh valid session and returns the loader's error message.
fn broken(edit: impl FnOnce(&Path, &mut Value)) -> (SessionError, String) {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let index = dir.path().join(INDEX);
    let mut v: Value = serde_json::from_str(&fs::read_to_string(&index).unwrap()).unwrap();
    edit(dir.path(), &mut v);
    if !v.is_null() {
        fs::write(&index, serde_json::to_string(&v).unwrap()).unwrap();
    }
    let e = Session::load(dir.path()).unwrap_err();
    let msg = e.to_string();
    assert!(!msg.contains('\n') && msg.contains("session.json"), "one line naming the index: {msg}");
    (e, msg)
}

#[test]
fn bad_sessions_say_what_and_where() {
    let (e, m) = broken(|d, v| {
        *v = Value::Null;
        fs::write(d.join(INDEX), "{\"format\": \"painted-aperture-session\",\n \"version\": 1,, }").unwrap();
    });
    assert!(matches!(e, SessionError::Json { .. }) && m.contains("line 2"), "{m}");
    let (e, _) = broken(|_, v| v["format"] = "something-else".into());
    assert!(matches!(e, SessionError::NotASession { .. }));
    let (e, m) = broken(|_, v| v["version"] = 7.into());
    assert!(matches!(e, SessionError::Version { .. }) && m.contains("version 7"), "{m}");
    let (e, m) = broken(|_, v| v["frames"] = Value::Array(vec![]));
    assert!(matches!(e, SessionError::NoFrames { complete: true, .. }), "{m}");
    let (e, m) = broken(|_, v| v["frames"][1]["file"] = "../outside.png".into());
    assert!(matches!(e, SessionError::PathEscapes { .. }) && m.contains("frame 2"), "{m}");
    let (e, _) = broken(|_, v| v["detail"]["file"] = "/etc/passwd".into());
    assert!(matches!(e, SessionError::PathEscapes { .. }));
    let (e, m) = broken(|d, _| fs::remove_file(d.join("frames/0003.png")).unwrap());
    assert!(matches!(e, SessionError::Missing { .. }) && m.contains("frame 3") && m.contains("0003.png"), "{m}");
    let (e, m) = broken(|d, _| crate::raster::io::save(&Rgb::new(5, 5), &d.join("frames/0002.png")).unwrap());
    assert!(matches!(e, SessionError::Size { found_w: 5, want_w: 8, .. }) && m.contains("frame 2"), "{m}");
    let (e, m) = broken(|_, v| v["detail"]["width"] = 99.into());
    assert!(matches!(e, SessionError::Size { want_w: 99, .. }) && m.contains("detail"), "{m}");
    let (e, m) = broken(|_, v| v["frames"][0]["file"] = 5.into());
    assert!(matches!(e, SessionError::Json { .. }), "{m}");
    let (e, m) = broken(|d, _| fs::write(d.join("frames/0001.png"), b"garbage").unwrap());
    assert!(matches!(e, SessionError::BadImage { .. }) && m.contains("frame 1") && m.contains("0001.png"), "{m}");
}

#[test]
fn symlinks_out_of_the_folder_are_refused() {
    let outside = tempfile::tempdir().unwrap();
    crate::raster::io::save(&frame(0), &outside.path().join("x.png")).unwrap();
    let (e, m) = broken(|d, _| {
        fs::remove_file(d.join("frames/0001.png")).unwrap();
        std::os::unix::fs::symlink(outside.path().join("x.png"), d.join("frames/0001.png")).unwrap();
    });
    assert!(matches!(e, SessionError::PathEscapes { .. }), "{m}");
}
