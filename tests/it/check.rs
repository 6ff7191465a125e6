//! `check` and `check --repair` through the library, on both targets: a good session checks
//! clean and is left as it was; sessions damaged at random points (a seeded RNG) are
//! reported one line a problem, each naming its file, and repaired to exactly the frames
//! that are whole, every frame file left as it was, the old index kept byte for byte.

use std::fs;
use std::os::unix::fs::FileTypeExt;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::register::{ModelChoice, Preset, Region, Settings};
use painted_aperture::render::{render, RenderSettings};
use painted_aperture::session::{self, FrameEntry, Mode, Problem, Repaired, Report, Session, SessionError, SessionWriter, Storage};
use painted_aperture::synthetic::Scene;
use rand::{Rng, SeedableRng};
use serde_json::{Map, Value};

use super::session::{mkfifo, snapshot};

/// A small textured capture: 240x160 detail, six 120x80 frames.
fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::new(11, (240, 160), 2, &[(0.03, 6)]))
}

/// The scene's detail and frames, drawn once (drawing is most of a capture's time under
/// qemu-arm, and the damage test makes 20).
fn drawn() -> &'static (Rgb, Vec<Rgb>) {
    static D: OnceLock<(Rgb, Vec<Rgb>)> = OnceLock::new();
    D.get_or_init(|| {
        let s = scene();
        (s.detail(), (0..s.offsets.len()).map(|i| s.frame(i)).collect())
    })
}

/// What a capture records of frame `i`.
fn entry(i: usize) -> FrameEntry {
    FrameEntry { t_ms: Some(33 * i as u64 + 5), spot: Some(i as u32), touch: Some([10.5 + i as f64, 20.25]), sharpness: Some(0.5 + i as f64 / 64.0), ..Default::default() }
}

fn device() -> Map<String, Value> {
    Map::from_iter([("camera".to_owned(), Value::from("replay")), ("screen".to_owned(), Value::from("800x480"))])
}

/// The scene as a capture would leave it in `dir`: PNG or raw frames, finished or stopped.
/// Returns the frame files.
fn capture_into(dir: &Path, storage: Storage, finished: bool) -> Vec<String> {
    let (detail, frames) = drawn();
    let mut w = SessionWriter::create_stored(dir, Mode::Stream, device(), detail, None, storage).unwrap();
    for (i, frame) in frames.iter().enumerate() {
        w.add_frame(frame, entry(i)).unwrap();
    }
    let files = (1..=frames.len()).map(|i| format!("frames/{i:04}.{}", if storage == Storage::Png { "png" } else { "ppm" })).collect();
    if finished {
        w.finish().unwrap();
    }
    files
}

/// [`session::check`] and [`session::repair`], tried again while the folder is busy: a
/// child process that another test spawns (fork, then exec) holds copies of this process's
/// open files until its exec, so the lock of a writer just dropped can outlive the writer by
/// that moment. (The tests that hold a writer call the originals.)
fn unbusy<T>(mut f: impl FnMut() -> Result<T, SessionError>) -> Result<T, SessionError> {
    for _ in 0..200 {
        match f() {
            Err(SessionError::Busy { .. }) => std::thread::sleep(std::time::Duration::from_millis(5)),
            r => return r,
        }
    }
    f()
}

fn check(dir: &Path) -> Result<Report, SessionError> {
    unbusy(|| session::check(dir))
}

fn repair(dir: &Path) -> Result<Repaired, SessionError> {
    unbusy(|| session::repair(dir))
}

/// [`capture_into`] a new temporary folder.
fn captured(storage: Storage, finished: bool) -> (tempfile::TempDir, Vec<String>) {
    let tmp = tempfile::tempdir().unwrap();
    let files = capture_into(tmp.path(), storage, finished);
    (tmp, files)
}

fn files_of(s: &Session) -> Vec<String> {
    s.frames().iter().map(|f| f.file.clone()).collect()
}

/// Every file under `dir` by its name relative to `dir`.
fn contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    snapshot(dir).into_iter().map(|(p, b)| (p.strip_prefix(dir).unwrap().to_string_lossy().into_owned(), b)).collect()
}

fn lines(problems: &[Problem]) -> Vec<String> {
    problems.iter().map(Problem::to_string).collect()
}

/// Renders `s` on the scene's box: the repaired session is a usable one.
fn renders(s: &Session) {
    let [x, y, w, h] = scene().plane_region(1, 48, 32).expect("the box is visible");
    let focus = Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
    let settings = RenderSettings::new(focus, Settings::preset(Preset::Fast, ModelChoice::Auto, 1));
    let out = render(s, &settings, &mut |_, _, _| {}).unwrap();
    assert_eq!((out.images[0].width(), out.images[0].height()), s.detail_size());
}

#[test]
fn a_good_session_checks_clean_and_is_not_touched() {
    for storage in [Storage::Png, Storage::Raw] {
        let dir = tempfile::tempdir().unwrap();
        capture_into(dir.path(), storage, true);
        let before = contents(dir.path());
        let r = check(dir.path()).unwrap();
        assert!(r.is_ok(), "{:?}", lines(r.problems()));
        assert_eq!((r.whole_frames(), r.frame_size(), r.detail_size()), (6, Some((120, 80)), Some((240, 160))));
        // At the index's path too, and a repair of a good session changes nothing either.
        assert!(check(&dir.path().join("session.json")).unwrap().is_ok());
        let rep = repair(dir.path()).unwrap();
        assert!(!rep.changed && rep.kept_as.is_none() && rep.left_out.is_empty());
        assert_eq!(contents(dir.path()), before);
    }
}

#[test]
fn not_a_session_and_a_missing_folder_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    fs::write(dir.path().join("photo.png"), b"not ours").unwrap();
    let e = check(dir.path()).unwrap_err();
    assert!(matches!(e, SessionError::NotASessionFolder { .. }) && e.to_string().contains("not a session folder"), "{e}");
    let e = check(&dir.path().join("nothing")).unwrap_err();
    assert!(e.to_string().contains("nothing") && !e.to_string().contains('\n'), "{e}");
    assert!(repair(&dir.path().join("nothing")).is_err());
    // Another program's session.json is not a session either.
    fs::write(dir.path().join("session.json"), br#"{"format": "someone-else"}"#).unwrap();
    let e = check(dir.path()).unwrap_err();
    assert!(matches!(e, SessionError::NotASession { .. }), "{e}");
    assert_eq!(contents(dir.path()).len(), 2);
}

/// One way to damage a session; what `check` must say and which frames a repair keeps.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Damage {
    CutFrame,
    CutIndex,
    MissingFrame,
    ExtraFrame,
    GarbageIndex,
}

/// Damages the session in `dir` (frames `files`) as `damage` says, choosing where with
/// `rng`. Returns the frames a repair must keep, in order, and the substrings of the
/// problem lines that must be there (each names a file).
fn damage(dir: &Path, files: &[String], damage: Damage, rng: &mut impl Rng) -> (Vec<String>, Vec<String>) {
    let index = dir.join("session.json");
    let mut keep = files.to_vec();
    let mut want = Vec::new();
    match damage {
        Damage::CutFrame => {
            let k = rng.random_range(0..files.len());
            let p = dir.join(&files[k]);
            let bytes = fs::read(&p).unwrap();
            fs::write(&p, &bytes[..rng.random_range(0..bytes.len())]).unwrap();
            want.push(format!("{} (frame {})", p.display(), k + 1));
            keep.remove(k);
        }
        Damage::CutIndex => {
            let bytes = fs::read(&index).unwrap();
            fs::write(&index, &bytes[..rng.random_range(1..bytes.len() - 1)]).unwrap();
            want.push(format!("{}: invalid session file", index.display()));
        }
        Damage::MissingFrame => {
            let k = rng.random_range(0..files.len());
            fs::remove_file(dir.join(&files[k])).unwrap();
            want.push(format!("{} (frame {}): missing", dir.join(&files[k]).display(), k + 1));
            keep.remove(k);
        }
        Damage::ExtraFrame => {
            // Another frame's bytes under the next number: whole, and nobody lists it.
            let ext = files[0].rsplit('.').next().unwrap();
            let extra = format!("frames/{:04}.{ext}", files.len() + 1 + rng.random_range(0..3));
            fs::copy(dir.join(&files[rng.random_range(0..files.len())]), dir.join(&extra)).unwrap();
            want.push(format!("{}: is a frame file session.json does not list", dir.join(&extra).display()));
            keep.push(extra);
        }
        Damage::GarbageIndex => {
            let n = rng.random_range(1..600);
            fs::write(&index, (0..n).map(|_| rng.random::<u8>()).collect::<Vec<u8>>()).unwrap();
            want.push(format!("{}: ", index.display()));
        }
    }
    (keep, want)
}

#[test]
fn damaged_sessions_are_reported_and_repaired_to_the_frames_that_are_whole() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let kinds = [Damage::CutFrame, Damage::CutIndex, Damage::MissingFrame, Damage::ExtraFrame, Damage::GarbageIndex];
    for trial in 0..20 {
        let kind = kinds[trial % kinds.len()];
        let storage = if rng.random_bool(0.5) { Storage::Png } else { Storage::Raw };
        let finished = rng.random_bool(0.7);
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        let files = capture_into(dir, storage, finished);
        // Now and then a .bad from an earlier repair, which must stay as it is.
        let earlier_bad = rng.random_bool(0.3);
        if earlier_bad {
            fs::write(dir.join("session.json.bad"), b"an earlier repair's").unwrap();
        }
        let (keep, want) = damage(dir, &files, kind, &mut rng);
        let what = format!("trial {trial}: {kind:?}, {storage:?}, finished {finished}");
        let before = contents(dir);
        let old_index = fs::read(dir.join("session.json")).unwrap();

        let r = check(dir).unwrap();
        let said = lines(r.problems());
        assert!(!r.is_ok(), "{what}");
        assert_eq!(contents(dir), before, "{what}: check changes nothing");
        for w in &want {
            assert!(said.iter().any(|l| l.starts_with(w.as_str())), "{what}: no line {w:?} in {said:#?}");
        }
        for l in &said {
            assert!(!l.contains('\n') && l.starts_with(dir.to_str().unwrap()), "{what}: one line naming a file: {l:?}");
        }
        // Said when the index says so: not of garbage, and of a cut index only if the cut
        // comes after `"complete": false`.
        let incomplete = said.iter().any(|l| l.contains("marked incomplete"));
        match kind {
            Damage::GarbageIndex => assert!(!incomplete, "{what}: {said:#?}"),
            Damage::CutIndex => assert!(!incomplete || !finished, "{what}: {said:#?}"),
            _ => assert_eq!(incomplete, !finished, "{what}: {said:#?}"),
        }
        assert_eq!(r.whole_frames(), keep.len(), "{what}");
        assert_eq!(r.would_repair(), Some(true), "{what}");

        let rep = repair(dir).unwrap_or_else(|e| panic!("{what}: repair: {e}"));
        assert!(rep.changed, "{what}");
        assert_eq!(files_of(&rep.session), keep, "{what}: the frames that are whole, in order");
        let bad = dir.join(if earlier_bad { "session.json.bad.1" } else { "session.json.bad" });
        assert_eq!(rep.kept_as.as_deref(), Some(bad.as_path()), "{what}");
        assert_eq!(fs::read(&bad).unwrap(), old_index, "{what}: the old index byte for byte");
        // Every file but the index is as it was; the only new one is the .bad.
        let after = contents(dir);
        let unchanged = |files: &[(String, Vec<u8>)]| files.iter().filter(|(n, _)| n != "session.json" && !n.starts_with("session.json.bad")).cloned().collect::<Vec<_>>();
        assert_eq!(unchanged(&after), unchanged(&before), "{what}: no frame file is rewritten or removed");
        if earlier_bad {
            assert_eq!(fs::read(dir.join("session.json.bad")).unwrap(), b"an earlier repair's", "{what}");
        }

        // What the old index said of each kept frame, as far as it is readable.
        let s = Session::load(dir).unwrap();
        assert!(s.is_complete(), "{what}");
        assert_eq!(files_of(&s), keep, "{what}");
        for f in s.frames() {
            let listed = files.iter().position(|x| *x == f.file);
            let full = listed.map_or_else(FrameEntry::default, entry);
            let same = FrameEntry { file: f.file.clone(), ..full };
            match kind {
                Damage::GarbageIndex => assert_eq!(*f, FrameEntry { file: f.file.clone(), ..Default::default() }, "{what}"),
                // A cut keeps the fields whole before it.
                Damage::CutIndex => {
                    assert!(f.t_ms.is_none() || f.t_ms == same.t_ms, "{what}: {f:?}");
                    assert!(f.spot.is_none() || f.spot == same.spot, "{what}: {f:?}");
                    assert!(f.touch.is_none() || f.touch == same.touch, "{what}: {f:?}");
                    assert!(f.sharpness.is_none() || f.sharpness == same.sharpness, "{what}: {f:?}");
                }
                _ => assert_eq!(*f, same, "{what}"),
            }
        }
        match kind {
            Damage::GarbageIndex => assert!(s.meta().mode == Mode::Import && s.meta().device.is_empty() && rep.mode_unknown, "{what}"),
            Damage::CutIndex => assert!(s.meta().mode == Mode::Stream || rep.mode_unknown, "{what}"),
            _ => assert!(s.meta().mode == Mode::Stream && s.meta().device == device(), "{what}"),
        }
        for i in 0..s.len() {
            assert_eq!(s.load_frame(i).unwrap().width(), 120, "{what}");
        }
        renders(&s);
        // Checked again: clean, but for a cut frame file, which stays on disk unlisted.
        let again = lines(check(dir).unwrap().problems());
        if kind == Damage::CutFrame {
            assert_eq!(again.len(), 1, "{what}: {again:#?}");
            assert!(again[0].contains("does not list, and does not decode whole"), "{what}: {again:#?}");
            let rep = repair(dir).unwrap_or_else(|e| panic!("{what}: repair: {e}"));
            assert!(!rep.changed && rep.left_out.len() == 1, "{what}: a second repair changes nothing");
        } else {
            assert!(again.is_empty(), "{what}: {again:#?}");
        }
    }
}

#[test]
fn several_problems_at_once_each_get_a_line() {
    let (tmp, files) = captured(Storage::Png, false);
    let dir = tmp.path();
    fs::remove_file(dir.join(&files[1])).unwrap();
    rio::save(&Rgb::new(60, 40), &dir.join(&files[3])).unwrap();
    let bytes = fs::read(dir.join(&files[4])).unwrap();
    fs::write(dir.join(&files[4]), &bytes[..bytes.len() - 1]).unwrap(); // only the IEND chunk is cut
    fs::write(dir.join("frames/0009.png"), b"\x89PNG\r\n\x1a\n").unwrap();
    fs::create_dir(dir.join("frames/0010.png")).unwrap();
    let said = lines(check(dir).unwrap().problems());
    let f = |i: usize| dir.join(&files[i]).display().to_string();
    let want = [
        format!("{} (frame 2): missing", f(1)),
        format!("{} (frame 4): is 60x40, the other frames are 120x80", f(3)),
        format!("{} (frame 5): does not decode whole: the file ends before its IEND chunk (cut short)", f(4)),
        format!("{}: is a frame file session.json does not list, and does not decode whole", dir.join("frames/0009.png").display()),
        format!("{}: is a frame file session.json does not list, and is a folder, not an image file", dir.join("frames/0010.png").display()),
        format!("{}: marked incomplete: its capture or import stopped after 6 frames", dir.join("session.json").display()),
    ];
    assert_eq!(said.len(), want.len(), "{said:#?}");
    for (l, w) in said.iter().zip(&want) {
        assert!(l.starts_with(w.as_str()), "{l:?} does not start with {w:?}");
    }
    let rep = repair(dir).unwrap();
    assert_eq!(files_of(&rep.session), [files[0].clone(), files[2].clone(), files[5].clone()]);
    assert_eq!(rep.left_out.len(), 5);
    renders(&rep.session);
}

#[test]
fn a_lost_index_is_said_in_two_lines_not_one_a_frame() {
    let (tmp, files) = captured(Storage::Png, true);
    let dir = tmp.path();
    fs::write(dir.join("session.json"), b"{bad").unwrap();
    let bytes = fs::read(dir.join(&files[2])).unwrap();
    fs::write(dir.join(&files[2]), &bytes[..bytes.len() / 2]).unwrap();
    let said = check(dir).unwrap().lines();
    let frames = dir.join("frames").display().to_string();
    assert_eq!(said.len(), 3, "{said:#?}");
    assert!(said[0].starts_with(&format!("{}: invalid session file", dir.join("session.json").display())), "{said:#?}");
    assert!(said.contains(&format!("{frames}: 5 whole frame files session.json does not list, from 0001.png to 0006.png")), "{said:#?}");
    assert!(said.iter().any(|l| l.starts_with(&format!("{}: is a frame file session.json does not list, and does not decode whole", dir.join(&files[2]).display()))), "{said:#?}");
    // Three or fewer keep a line each.
    fs::remove_file(dir.join(&files[0])).unwrap();
    fs::remove_file(dir.join(&files[1])).unwrap();
    assert_eq!(check(dir).unwrap().lines(), lines(check(dir).unwrap().problems()));
    // Past frame 9999 the numbers grow a digit: they still come in the order taken, and so
    // does the repair's index.
    let whole = fs::read(dir.join(&files[3])).unwrap();
    for f in fs::read_dir(dir.join("frames")).unwrap() {
        fs::remove_file(f.unwrap().path()).unwrap();
    }
    for k in 9998..10002 {
        fs::write(dir.join(format!("frames/{k}.png")), &whole).unwrap();
    }
    assert!(check(dir).unwrap().lines().contains(&format!("{frames}: 4 whole frame files session.json does not list, from 9998.png to 10001.png")));
    let order: Vec<String> = repair(dir).unwrap().session.frames().iter().map(|f| f.file.clone()).collect();
    assert_eq!(order, ["frames/9998.png", "frames/9999.png", "frames/10000.png", "frames/10001.png"]);
}

#[test]
fn a_broken_detail_or_no_whole_frame_fails_the_repair_and_changes_nothing() {
    let (tmp, files) = captured(Storage::Png, false);
    let dir = tmp.path();
    let detail = dir.join("detail.png");
    let bytes = fs::read(&detail).unwrap();
    fs::write(&detail, &bytes[..bytes.len() / 2]).unwrap();
    let before = contents(dir);
    let said = lines(check(dir).unwrap().problems());
    assert!(said[0].starts_with(&format!("{} (detail): does not decode whole", detail.display())), "{said:#?}");
    assert_eq!(check(dir).unwrap().would_repair(), None);
    let e = repair(dir).unwrap_err();
    assert!(matches!(e, SessionError::NoDetail { .. }) && e.to_string().contains("detail.png") && e.to_string().contains("nothing was changed"), "{e}");
    assert_eq!(contents(dir), before);
    fs::remove_file(&detail).unwrap();
    let e = repair(dir).unwrap_err();
    assert!(e.to_string().contains("detail.png (detail): missing"), "{e}");
    // A whole detail and no whole frame: nothing to salvage.
    fs::write(&detail, &bytes).unwrap();
    for f in &files {
        fs::write(dir.join(f), b"").unwrap();
    }
    let before = contents(dir);
    let e = repair(dir).unwrap_err();
    assert!(matches!(e, SessionError::NothingToSalvage { .. }), "{e}");
    assert_eq!(contents(dir), before);
}

#[test]
fn a_frame_that_cannot_be_read_stops_the_repair_and_changes_nothing() {
    // Not damage (permission, a link that loops): leaving it out would drop a whole frame.
    let (tmp, files) = captured(Storage::Png, true);
    let dir = tmp.path();
    let cut = dir.join(&files[1]);
    let bytes = fs::read(&cut).unwrap();
    fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap(); // something for a repair to do
    let unreadable = dir.join(&files[2]);
    let kept = fs::read(&unreadable).unwrap();
    fs::remove_file(&unreadable).unwrap();
    let before = contents(dir);
    // A link to itself: no one, root included, can read it.
    std::os::unix::fs::symlink(unreadable.file_name().unwrap(), &unreadable).unwrap();
    let said = lines(check(dir).unwrap().problems());
    assert!(said.iter().any(|l| l.starts_with(&unreadable.display().to_string()) && l.contains("cannot be read")), "{said:#?}");
    assert_eq!(check(dir).unwrap().would_repair(), None);
    let e = repair(dir).unwrap_err();
    assert!(matches!(e, SessionError::RepairUnreadable { .. }) && e.to_string().contains(&files[2]) && e.to_string().contains("make it readable") && e.to_string().contains("nothing was changed"), "{e}");
    fs::remove_file(&unreadable).unwrap();
    assert_eq!(contents(dir), before);
    // Readable again: the repair leaves out only the cut frame.
    fs::write(&unreadable, &kept).unwrap();
    let r = repair(dir).unwrap();
    assert_eq!(files_of(&r.session), files.iter().filter(|f| **f != files[1]).cloned().collect::<Vec<_>>());
}

#[test]
fn a_repair_never_races_a_running_capture() {
    let tmp = tempfile::tempdir().unwrap();
    let (detail, frames) = drawn();
    let mut w = SessionWriter::create_stored(tmp.path(), Mode::Stream, device(), detail, None, Storage::Raw).unwrap();
    w.add_frame(&frames[0], entry(0)).unwrap();
    let before = contents(tmp.path());
    assert!(matches!(session::repair(tmp.path()), Err(SessionError::Busy { .. })));
    assert!(matches!(session::check(tmp.path()), Err(SessionError::Busy { .. })));
    assert_eq!(contents(tmp.path()), before);
    // Complete, but still the capture's (it compacts next): still refused.
    w.complete().unwrap();
    assert!(matches!(session::repair(tmp.path()), Err(SessionError::Busy { .. })));
    drop(w);
    assert!(check(tmp.path()).unwrap().is_ok());
}

#[test]
fn fifos_and_devices_never_hang_a_check_and_an_index_that_cannot_be_kept_is_not_replaced() {
    let (tmp, files) = captured(Storage::Png, true);
    let dir = tmp.path();
    fs::remove_file(dir.join(&files[2])).unwrap();
    mkfifo(&dir.join(&files[2]));
    mkfifo(&dir.join("frames/0007.png"));
    std::os::unix::fs::symlink("/dev/zero", dir.join("frames/0008.png")).unwrap();
    let said = lines(check(dir).unwrap().problems());
    assert_eq!(said.len(), 3, "{said:#?}");
    assert!(said[0].contains("0003.png (frame 3): is a named pipe (FIFO)"), "{said:#?}");
    assert_eq!(files_of(&repair(dir).unwrap().session).len(), 5);
    // An index that is a FIFO cannot be kept byte for byte: the repair refuses.
    let index = dir.join("session.json");
    fs::remove_file(&index).unwrap();
    mkfifo(&index);
    let said = lines(check(dir).unwrap().problems());
    assert!(said[0].contains("session.json: is a named pipe"), "{said:#?}");
    let e = repair(dir).unwrap_err();
    assert!(e.to_string().contains("named pipe"), "{e}");
    assert!(fs::symlink_metadata(&index).unwrap().file_type().is_fifo(), "the FIFO is left as it is");
}

#[test]
fn a_conversion_cut_short_leaves_the_same_frame_twice_which_is_listed_once() {
    // compact: the PNG is written, the index rewritten, then the PPM removed. Cut between
    // the last two, frame 2 is on disk as both; once the PNG is damaged, the PPM stands in.
    let (tmp, files) = captured(Storage::Raw, true);
    let dir = tmp.path();
    let s = Session::load(dir).unwrap();
    let png = PathBuf::from("frames/0002.png");
    rio::save(&s.load_frame(1).unwrap(), &dir.join(&png)).unwrap();
    let mut meta: Value = serde_json::from_slice(&fs::read(dir.join("session.json")).unwrap()).unwrap();
    meta["frames"][1]["file"] = "frames/0002.png".into();
    fs::write(dir.join("session.json"), serde_json::to_vec_pretty(&meta).unwrap()).unwrap();
    let r = check(dir).unwrap();
    let said = lines(r.problems());
    assert_eq!(said.len(), 1, "{said:#?}");
    assert!(said[0].contains("0002.ppm: is a frame file session.json does not list (frames/0002.png is listed: the same frame)"), "{said:#?}");
    assert_eq!((r.whole_frames(), r.would_repair()), (6, Some(false)));
    let rep = repair(dir).unwrap();
    assert!(!rep.changed && !dir.join("session.json.bad").exists());
    // The listed PNG cut short: the PPM of the same frame takes its place, with its metadata.
    let bytes = fs::read(dir.join(&png)).unwrap();
    fs::write(dir.join(&png), &bytes[..bytes.len() / 3]).unwrap();
    let rep = repair(dir).unwrap();
    let mut want = files.clone();
    want[1] = "frames/0002.ppm".into();
    assert_eq!(files_of(&rep.session), want);
    assert_eq!(rep.session.frames()[1], FrameEntry { file: "frames/0002.ppm".into(), ..entry(1) });
}

#[test]
fn frames_of_another_size_are_the_odd_ones_out_whichever_comes_first() {
    let (tmp, files) = captured(Storage::Png, true);
    let dir = tmp.path();
    rio::save(&Rgb::new(64, 48), &dir.join(&files[0])).unwrap();
    let r = check(dir).unwrap();
    let said = lines(r.problems());
    assert_eq!(said.len(), 1, "{said:#?}");
    assert!(said[0].contains("0001.png (frame 1): is 64x48, the other frames are 120x80"), "{said:#?}");
    assert_eq!(files_of(&repair(dir).unwrap().session), files[1..]);
}

#[test]
fn a_detail_of_another_size_than_the_index_says_is_recorded_as_it_is_and_one_of_another_shape_refused() {
    let (tmp, _) = captured(Storage::Png, true);
    let dir = tmp.path();
    // A crop: the frames' geometry would be wrong on it, so the repair keeps the index.
    rio::save(&Rgb::from_fn(200, 150, |x, y| [x as u8, y as u8, 0]), &dir.join("detail.png")).unwrap();
    let said = lines(check(dir).unwrap().problems());
    assert_eq!(said, [format!("{} (detail): is 200x150, session.json says 240x160", dir.join("detail.png").display())]);
    assert_eq!(check(dir).unwrap().would_repair(), None);
    let before = contents(dir);
    let e = repair(dir).unwrap_err();
    assert!(matches!(e, SessionError::DetailReshaped { .. }) && e.to_string().ends_with("is 200x150, session.json says 240x160: a repair keeps the detail the frames were taken with, and this one is not of its shape: put it back, then repair (nothing was changed)"), "{e}");
    assert_eq!(contents(dir), before);
    // The same picture at half the size: the geometry holds, the size is recorded.
    rio::save(&Rgb::from_fn(120, 80, |x, y| [x as u8, y as u8, 0]), &dir.join("detail.png")).unwrap();
    assert_eq!(repair(dir).unwrap().session.detail_size(), (120, 80));
    assert!(check(dir).unwrap().is_ok());
}

#[test]
fn two_listed_files_with_one_frame_number_are_two_frames() {
    let (tmp, _) = captured(Storage::Raw, true);
    let dir = tmp.path();
    let s = Session::load(dir).unwrap();
    rio::save(&s.load_frame(1).unwrap(), &dir.join("frames/0002.png")).unwrap();
    let mut meta: Value = serde_json::from_slice(&fs::read(dir.join("session.json")).unwrap()).unwrap();
    meta["frames"].as_array_mut().unwrap().push(serde_json::json!({"file": "frames/0002.png"}));
    fs::write(dir.join("session.json"), serde_json::to_vec_pretty(&meta).unwrap()).unwrap();
    let r = check(dir).unwrap();
    assert!(r.is_ok(), "{:#?}", lines(r.problems()));
    assert_eq!(r.whole_frames(), 7);
}
