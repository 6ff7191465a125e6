//! Writer/loader round trips and every way the loader refuses a session.

use std::fs;
use std::path::Path;

use serde_json::{Map, Value};

use super::*;
use crate::fsio::tests::mkfifo;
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
fn writer_refuses_mixed_sizes_busy_folders_and_existing_sessions() {
    let dir = tempfile::tempdir().unwrap();
    let create = |mode| SessionWriter::create(dir.path(), mode, Map::new(), &frame(0), None);
    let mut w = create(Mode::Stream).unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    let e = w.add_frame(&Rgb::new(4, 4), FrameEntry::default()).unwrap_err();
    assert!(matches!(e, SessionError::Size { found_w: 4, want_w: 8, .. }), "{e}");
    assert_eq!(w.len(), 1);
    // While a writer holds the folder, a second one is refused at once.
    let e = create(Mode::Import).unwrap_err();
    assert!(matches!(e, SessionError::Busy { .. }), "{e}");
    // Nor is it opened to render as if it had stopped.
    let e = Session::open(dir.path(), true).unwrap_err();
    assert!(matches!(e, SessionError::Busy { .. }), "{e}");
    drop(w);
    assert!(Session::open(dir.path(), true).is_ok());
    // A capture that stopped is kept, by every writer.
    let before = snapshot(dir.path());
    for mode in [Mode::Import, Mode::Spots] {
        let e = create(mode).unwrap_err();
        assert!(matches!(e, SessionError::KeptCapture { frames: 1, .. }) && e.to_string().contains("kept"), "{e}");
    }
    assert_eq!(snapshot(dir.path()), before);
    let done = tempfile::tempdir().unwrap();
    write(done.path());
    let e = SessionWriter::create(done.path(), Mode::Import, Map::new(), &frame(0), None).unwrap_err();
    assert!(matches!(e, SessionError::Exists { .. }), "{e}");
}

#[test]
fn a_capture_is_kept_from_its_first_frame_on() {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s");
    let create = || SessionWriter::create_stored(&s, Mode::Stream, Map::new(), &frame(0), None, Storage::Raw);
    // Ended before its first frame: nothing is left, its touch log included.
    let mut w = create().unwrap();
    fs::write(w.beside(TOUCH_LOG), b"0 down 1 1\n").unwrap();
    assert!(matches!(w.complete().unwrap_err(), SessionError::NoFrames { complete: false, .. }));
    drop(w);
    assert!(!s.exists());
    // Killed before its first frame (what it made, copied before the writer cleans up):
    // the next capture clears it.
    let killed = |frame_file: bool| {
        let mut w = create().unwrap();
        fs::write(w.beside(TOUCH_LOG), b"").unwrap();
        let copy = dir.path().join("copy");
        copy_tree(&s, &copy);
        drop(w);
        fs::rename(&copy, &s).unwrap();
        if frame_file {
            // Written, not yet listed when the power went.
            fs::write(s.join("frames/0001.ppm"), crate::raster::io::encode_ppm(&frame(1))).unwrap();
        }
    };
    killed(false);
    assert!(s.join(TOUCH_LOG).exists());
    let mut w = create().unwrap();
    assert!(!s.join(TOUCH_LOG).exists(), "cleared");
    fs::write(w.beside(TOUCH_LOG), b"0 down 1 1\n").unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    drop(w);
    // From its first frame on, it stays: a kept take.
    let one = Session::open(&s, true).unwrap();
    assert_eq!((one.len(), one.is_complete()), (1, false));
    assert!(s.join(TOUCH_LOG).exists());
    assert!(matches!(create().unwrap_err(), SessionError::KeptCapture { frames: 1, .. }));
    // A frame file on disk that the index does not list yet is a take too.
    fs::remove_dir_all(&s).unwrap();
    killed(true);
    assert!(matches!(create().unwrap_err(), SessionError::KeptCapture { frames: 0, .. }));
    assert!(s.join("frames/0001.ppm").exists());
}

fn copy_tree(from: &Path, to: &Path) {
    fs::create_dir(to).unwrap();
    for e in fs::read_dir(from).unwrap() {
        let p = e.unwrap().path();
        let dest = to.join(p.file_name().unwrap());
        if p.is_dir() {
            copy_tree(&p, &dest);
        } else {
            fs::copy(&p, &dest).unwrap();
        }
    }
}

/// Every file under `dir` with its bytes, sorted.
fn snapshot(dir: &Path) -> Vec<(std::path::PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p.clone());
                out.push((p, Vec::new()));
            } else {
                out.push((p.clone(), fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn a_users_folder_is_never_written_into() {
    for name in ["detail.png", "frames", "notes.txt"] {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(name);
        if name == "frames" {
            fs::create_dir(&p).unwrap();
            fs::write(p.join("0001.png"), b"the user's own").unwrap();
        } else {
            fs::write(&p, b"the user's own").unwrap();
        }
        let before = snapshot(dir.path());
        let e = SessionWriter::create(dir.path(), Mode::Import, Map::new(), &frame(0), None).unwrap_err();
        assert!(matches!(e, SessionError::NotOurs { .. }) && e.to_string().contains(name), "{e}");
        assert_eq!(snapshot(dir.path()), before, "{name}");
    }
    // An empty folder is used; our own temporary debris in it is cleared first.
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join(".session.json.0123456789abcdef.tmp"), b"{").unwrap();
    SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &frame(0), None).unwrap();
    let names: Vec<_> = fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
}

#[test]
fn an_import_removes_what_it_made_unless_finished_and_a_stopped_one_is_redone() {
    let parent = tempfile::tempdir().unwrap();
    let dir = parent.path().join("s");
    let mut w = SessionWriter::create(&dir, Mode::Import, Map::new(), &frame(0), None).unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    drop(w);
    assert!(!dir.exists(), "a failed import leaves nothing");
    // A user's empty folder stays, empty.
    fs::create_dir(&dir).unwrap();
    drop(SessionWriter::create(&dir, Mode::Import, Map::new(), &frame(0), None).unwrap());
    assert_eq!(fs::read_dir(&dir).unwrap().count(), 0);
    // What a killed import leaves (no destructor ran, the kernel dropped the lock): a
    // loadable, incomplete session, with a temporary file; the next import clears it.
    let mut w = SessionWriter::create(&dir, Mode::Import, Map::new(), &frame(0), None).unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    w.add_frame(&frame(2), FrameEntry::default()).unwrap();
    w.finish().unwrap();
    let index = dir.join(INDEX);
    let mut v: Value = serde_json::from_slice(&fs::read(&index).unwrap()).unwrap();
    v["complete"] = false.into();
    fs::write(&index, v.to_string()).unwrap();
    fs::write(dir.join("frames/.0003.png.0123456789abcdef.tmp"), b"half").unwrap();
    let s = Session::load(&dir).unwrap();
    assert_eq!((s.len(), s.is_complete()), (2, false));
    // A capture is refused there (the stopped import still renders, and repairs), and so is
    // an import when a file of the user's is beside it: both keep everything.
    let before = snapshot(&dir);
    let e = SessionWriter::create(&dir, Mode::Stream, Map::new(), &frame(5), None).unwrap_err();
    assert!(matches!(e, SessionError::KeptImport { frames: 2, .. }) && e.to_string().contains("import again"), "{e}");
    fs::write(dir.join("notes.txt"), b"mine").unwrap();
    let e = SessionWriter::create(&dir, Mode::Import, Map::new(), &frame(5), None).unwrap_err();
    assert!(matches!(e, SessionError::Beside { .. }) && e.to_string().contains("holds a session that stopped and other files (notes.txt)"), "{e}");
    fs::remove_file(dir.join("notes.txt")).unwrap();
    fs::write(dir.join("frames/notes.txt"), b"mine").unwrap();
    let e = SessionWriter::create(&dir, Mode::Import, Map::new(), &frame(5), None).unwrap_err();
    assert!(e.to_string().contains("other files (frames/notes.txt)"), "{e}");
    fs::remove_file(dir.join("frames/notes.txt")).unwrap();
    assert_eq!(snapshot(&dir), before);
    let mut w = SessionWriter::create(&dir, Mode::Import, Map::new(), &frame(5), None).unwrap();
    w.add_frame(&frame(6), FrameEntry::default()).unwrap();
    let s = w.finish().unwrap();
    assert_eq!((s.len(), s.is_complete()), (1, true));
    assert_eq!(s.load_frame(0).unwrap(), frame(6));
    assert_eq!(fs::read_dir(dir.join("frames")).unwrap().count(), 1);
    // A capture's writer keeps what it wrote.
    let cap = parent.path().join("c");
    let mut w = SessionWriter::create(&cap, Mode::Spots, Map::new(), &frame(0), None).unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    drop(w);
    assert_eq!(Session::load(&cap).unwrap().len(), 1);
}

#[test]
fn incomplete_sessions_are_refused_unless_allowed_and_then_said() {
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Stream, Map::new(), &frame(0), None).unwrap();
    w.add_frame(&frame(1), FrameEntry::default()).unwrap();
    drop(w);
    let e = Session::open(dir.path(), false).unwrap_err();
    assert!(matches!(e, SessionError::Incomplete { frames: 1, .. }) && e.to_string().contains("--allow-incomplete"), "{e}");
    let s = Session::open(dir.path(), true).unwrap();
    let warning = s.incomplete_warning().unwrap();
    assert!(warning.contains("incomplete") && !warning.contains('\n'), "{warning}");
    let done = tempfile::tempdir().unwrap();
    assert_eq!(write(done.path()).incomplete_warning(), None);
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
fn index_mistakes_are_named_by_field() {
    let (e, m) = broken(|_, v| v["version"] = "1".into());
    assert!(matches!(e, SessionError::Field { .. }) && m.contains("\"version\" is the string \"1\", not a number"), "{m}");
    let (_, m) = broken(|_, v| v.as_object_mut().unwrap().remove("version").map(drop).unwrap());
    assert!(m.contains("\"version\" is missing"), "{m}");
    let (_, m) = broken(|_, v| v.as_object_mut().unwrap().remove("complete").map(drop).unwrap());
    assert!(m.contains("\"complete\" is missing") && !m.contains("format"), "{m}");
    let (_, m) = broken(|_, v| v["frames"][1].as_object_mut().unwrap().remove("file").map(drop).unwrap());
    assert!(m.contains("frame 2") && m.contains("no \"file\"") && !m.contains("format"), "{m}");
    let (_, m) = broken(|_, v| v["detail"].as_object_mut().unwrap().remove("file").map(drop).unwrap());
    assert!(m.contains("detail.file") && m.contains("missing"), "{m}");
    // A byte-order mark (some editors write one) is not an error.
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let index = dir.path().join(INDEX);
    let text = fs::read(&index).unwrap();
    fs::write(&index, [b"\xEF\xBB\xBF".as_slice(), &text].concat()).unwrap();
    assert_eq!(Session::load(dir.path()).unwrap().len(), 3);
}

#[test]
fn frame_files_that_are_not_images_say_what_they_are() {
    let (e, m) = broken(|d, _| {
        fs::remove_file(d.join("frames/0002.png")).unwrap();
        fs::create_dir(d.join("frames/0002.png")).unwrap();
    });
    assert!(matches!(e, SessionError::NotAFile { kind: "a folder", .. }) && m.contains("frame 2"), "{m}");
    let (_, m) = broken(|d, _| {
        fs::remove_file(d.join("frames/0003.png")).unwrap();
        mkfifo(&d.join("frames/0003.png"));
    });
    assert!(m.contains("frame 3") && m.contains("named pipe") && !m.contains("missing"), "{m}");
}

#[test]
fn an_index_that_never_ends_or_is_huge_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    mkfifo(&dir.path().join(INDEX));
    let e = Session::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("named pipe") && e.contains("session.json"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    std::os::unix::fs::symlink("/dev/zero", dir.path().join(INDEX)).unwrap();
    let e = Session::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("character device"), "{e}");
    let dir = tempfile::tempdir().unwrap();
    let f = fs::File::create(dir.path().join(INDEX)).unwrap();
    f.set_len(MAX_INDEX + 1).unwrap();
    let e = Session::load(dir.path()).unwrap_err().to_string();
    assert!(e.contains("more than") && e.contains("session index"), "{e}");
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

#[test]
fn raw_sessions_load_and_compact_to_png() {
    let dir = tempfile::tempdir().unwrap();
    let detail = Rgb::from_fn(16, 12, |x, y| [x as u8, y as u8, 9]);
    let mut w = SessionWriter::create_stored(dir.path(), Mode::Stream, Map::new(), &detail, None, Storage::Raw).unwrap();
    for k in 0..3 {
        w.add_frame(&frame(k), FrameEntry { t_ms: Some(k as u64 * 33), ..Default::default() }).unwrap();
    }
    let raw = w.finish().unwrap();
    assert_eq!((raw.meta().detail.file.as_str(), raw.frames()[2].file.as_str()), ("detail.ppm", "frames/0003.ppm"));
    assert_eq!(raw.load_frame(1).unwrap(), frame(1));
    let s = compact(&raw).unwrap();
    assert!(s.is_complete());
    assert_eq!((s.meta().detail.file.as_str(), s.frames()[2].file.as_str()), ("detail.png", "frames/0003.png"));
    assert_eq!(s.load_detail().unwrap(), detail);
    assert_eq!(s.load_frame(2).unwrap(), frame(2));
    assert_eq!(s.frames()[2].t_ms, Some(66));
    let mut names: Vec<_> = fs::read_dir(dir.path().join("frames")).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    assert_eq!(names, ["0001.png", "0002.png", "0003.png"]);
    // Compacting again changes nothing.
    assert_eq!(compact(&s).unwrap().meta(), s.meta());
}

#[test]
fn a_frame_listed_twice_is_refused_however_its_path_is_written() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    let index = dir.path().join(INDEX);
    for alias in ["frames/0001.png", "frames//0001.png", "frames/./0001.png"] {
        let mut v: Value = serde_json::from_slice(&fs::read(&index).unwrap()).unwrap();
        let mut again = v["frames"][0].clone();
        again["file"] = alias.into();
        v["frames"].as_array_mut().unwrap().push(again);
        fs::write(&index, v.to_string()).unwrap();
        let e = Session::load(dir.path()).unwrap_err();
        assert!(matches!(e, SessionError::ListedAgain { first: 1, .. }) && e.to_string().contains("frame 4: \"") && e.to_string().contains("check --repair"), "{e}");
        v["frames"].as_array_mut().unwrap().pop();
        fs::write(&index, v.to_string()).unwrap();
        assert_eq!(Session::load(dir.path()).unwrap().len(), 3);
    }
}

#[test]
fn frames_under_a_file_are_missing_and_an_unmakeable_folder_is_said() {
    let dir = tempfile::tempdir().unwrap();
    write(dir.path());
    fs::remove_dir_all(dir.path().join("frames")).unwrap();
    fs::write(dir.path().join("frames"), b"x").unwrap();
    let e = Session::load(dir.path()).unwrap_err();
    assert!(matches!(e, SessionError::Missing { .. }) && e.to_string().ends_with("frame 1: file \"frames/0001.png\" is missing"), "{e}");
    // A folder under a file cannot be made: said so, with its path.
    let e = SessionWriter::create(&dir.path().join("frames/s"), Mode::Import, Map::new(), &frame(0), None).unwrap_err();
    assert!(matches!(e, SessionError::MakeFolder { .. }) && e.to_string().contains("frames/s: cannot make the session folder"), "{e}");
}
