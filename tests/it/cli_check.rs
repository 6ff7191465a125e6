//! `aperture check [--repair]` as a user runs it: the lines, the exit status, and what is on
//! disk after, on the bundled chess session and on copies of it damaged at random points.

use std::collections::hash_map::DefaultHasher;
use std::fs;
use std::hash::{Hash, Hasher};
use std::path::Path;
use std::process::{Command, Output};

use painted_aperture::session::{Session, SessionWriter, Storage};
use rand::{Rng, SeedableRng};

use super::util::data;

fn aperture(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_aperture")).args(args).output().expect("run aperture")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A hash of every file under `dir` with its name: equal means nothing changed.
fn hashes(dir: &Path) -> Vec<(String, u64)> {
    super::session::snapshot(dir)
        .into_iter()
        .map(|(p, bytes)| {
            let mut h = DefaultHasher::new();
            bytes.hash(&mut h);
            (p.strip_prefix(dir).unwrap().to_string_lossy().into_owned(), h.finish())
        })
        .collect()
}

/// A copy of the bundled chess session (24 frames of 350x200, detail 1400x800) in `dir/s`.
fn chess_copy(dir: &Path) -> std::path::PathBuf {
    let s = dir.join("s");
    fs::create_dir_all(s.join("frames")).unwrap();
    let chess = data("chess");
    for f in ["session.json", "detail.png"] {
        fs::copy(chess.join(f), s.join(f)).unwrap();
    }
    for e in fs::read_dir(chess.join("frames")).unwrap() {
        let p = e.unwrap().path();
        fs::copy(&p, s.join("frames").join(p.file_name().unwrap())).unwrap();
    }
    s
}

/// Exit status 1, nothing on standard output, one line `error: ...` holding every needle.
fn assert_error(o: &Output, needles: &[&str]) {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(o.stdout.is_empty(), "{}", text(&o.stdout));
    assert!(err.lines().count() == 1 && err.starts_with("error: ") && !err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
}

#[test]
fn check_says_ok_of_a_good_session_and_changes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let s = chess_copy(tmp.path());
    let before = hashes(&s);
    let o = aperture(&["check", s.to_str().unwrap()]);
    assert!(o.status.success() && o.stderr.is_empty(), "{}", text(&o.stderr));
    assert_eq!(text(&o.stdout), format!("{}: ok, 24 frames of 350x200, detail 1400x800\n", s.display()));
    let o = aperture(&["check", "--repair", s.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(text(&o.stdout).contains("session.json unchanged, 24 frames"), "{}", text(&o.stdout));
    assert_eq!(hashes(&s), before);
}

#[test]
fn a_closed_standard_output_stops_check_with_sigpipes_status_not_a_panic() {
    // `aperture check S | head -0`: the reader is gone before the first line.
    let tmp = tempfile::tempdir().unwrap();
    let s = chess_copy(tmp.path());
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_aperture")).args(["check", s.to_str().unwrap()]).stdout(writer).output().unwrap();
    assert_eq!(o.status.code(), Some(141), "{}", text(&o.stderr));
    assert!(o.stderr.is_empty(), "{}", text(&o.stderr));
}

#[test]
fn a_closed_standard_error_is_no_panic_and_the_status_stays_the_commands() {
    // `aperture check MISSING 2>&1 | head -0`: the error line has nowhere to go.
    let tmp = tempfile::tempdir().unwrap();
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let o = Command::new(env!("CARGO_BIN_EXE_aperture")).args(["check", tmp.path().join("none").to_str().unwrap()]).stderr(writer).output().unwrap();
    assert_eq!(o.status.code(), Some(1));
}

#[test]
fn check_on_what_is_not_a_session_is_a_one_line_error() {
    let tmp = tempfile::tempdir().unwrap();
    fs::write(tmp.path().join("notes.txt"), "mine").unwrap();
    let before = hashes(tmp.path());
    assert_error(&aperture(&["check", tmp.path().to_str().unwrap()]), &["not a session folder"]);
    assert_error(&aperture(&["check", "--repair", tmp.path().to_str().unwrap()]), &["not a session folder"]);
    assert_eq!(hashes(tmp.path()), before);
    assert_error(&aperture(&["check", "/nonexistent-session"]), &["/nonexistent-session"]);
    assert_error(&aperture(&["check", "--repair", "/nonexistent-session"]), &["/nonexistent-session"]);
    let o = aperture(&["check", "--help"]);
    let help = text(&o.stdout);
    assert!(o.status.success() && help.contains("--repair") && help.contains("session.json.bad") && help.contains("decode whole"), "{help}");
    assert_eq!(aperture(&["check"]).status.code(), Some(2));
}

#[test]
fn check_and_repair_on_copies_cut_at_random_points() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    for trial in 0..4 {
        let tmp = tempfile::tempdir().unwrap();
        let s = chess_copy(tmp.path());
        let arg = s.to_str().unwrap();
        // A frame cut short, another missing, and (every second trial) the index cut too.
        let cut = rng.random_range(1..=24);
        let gone = loop {
            let k = rng.random_range(1..=24);
            if k != cut {
                break k;
            }
        };
        let cut_file = s.join(format!("frames/{cut:04}.png"));
        let bytes = fs::read(&cut_file).unwrap();
        fs::write(&cut_file, &bytes[..rng.random_range(0..bytes.len())]).unwrap();
        fs::remove_file(s.join(format!("frames/{gone:04}.png"))).unwrap();
        let index = s.join("session.json");
        if trial % 2 == 1 {
            let text = fs::read(&index).unwrap();
            fs::write(&index, &text[..rng.random_range(1..text.len() - 1)]).unwrap();
        }
        let old_index = fs::read(&index).unwrap();
        let before = hashes(&s);
        let o = aperture(&["check", arg]);
        let out = text(&o.stdout);
        assert_eq!(o.status.code(), Some(1), "trial {trial}: {out}");
        assert_eq!(hashes(&s), before, "trial {trial}: check changes nothing");
        let lines: Vec<&str> = out.lines().collect();
        assert!(lines.iter().all(|l| l.starts_with(arg)), "trial {trial}: every line names a file: {out}");
        assert!(lines.iter().any(|l| l.contains(&format!("{cut:04}.png")) && l.contains("does not decode whole")), "trial {trial}: {out}");
        let err = text(&o.stderr);
        assert!(err.lines().count() == 1 && err.starts_with("error: ") && err.contains(&format!("{} problems", lines.len())) && err.contains("--repair"), "trial {trial}: {err}");

        let o = aperture(&["check", "--repair", arg]);
        let out = text(&o.stdout);
        assert!(o.status.success(), "trial {trial}: {}", text(&o.stderr));
        assert!(out.lines().any(|l| l.starts_with("left out: ") && l.contains(&format!("{cut:04}.png"))), "trial {trial}: {out}");
        assert!(out.lines().last().unwrap().contains("repaired") && out.contains("22 frames of 350x200"), "trial {trial}: {out}");
        assert_eq!(fs::read(s.join("session.json.bad")).unwrap(), old_index, "trial {trial}");
        let loaded = Session::load(&s).unwrap();
        let want: Vec<String> = (1..=24).filter(|&k| k != cut && k != gone).map(|k| format!("frames/{k:04}.png")).collect();
        assert_eq!(loaded.frames().iter().map(|f| f.file.clone()).collect::<Vec<_>>(), want, "trial {trial}");
        assert!(loaded.is_complete());
        // Every frame file as it was: the repair only wrote session.json and its .bad.
        let after = hashes(&s);
        let frames = |h: &[(String, u64)]| h.iter().filter(|(n, _)| !n.starts_with("session.json")).cloned().collect::<Vec<_>>();
        assert_eq!(frames(&after), frames(&before), "trial {trial}");
        // Now it registers; a second check names only the cut file, left on disk.
        let json = tmp.path().join("r.json");
        let o = aperture(&["register", arg, "--focus", "970,440,90,160", "--preset", "fast", "--json", json.to_str().unwrap()]);
        assert!(o.status.success(), "trial {trial}: {}", text(&o.stderr));
        let o = aperture(&["check", arg]);
        let out = text(&o.stdout);
        assert!(o.status.code() == Some(1) && out.lines().count() == 1 && out.contains(&format!("{cut:04}.png")), "trial {trial}: {out}");
        assert!(text(&o.stderr).contains("--repair leaves them alone"), "trial {trial}: {}", text(&o.stderr));
    }
}

#[test]
fn repair_without_a_whole_detail_changes_nothing_and_a_running_capture_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let s = chess_copy(tmp.path());
    let detail = s.join("detail.png");
    let bytes = fs::read(&detail).unwrap();
    fs::write(&detail, &bytes[..bytes.len() - 100]).unwrap();
    fs::remove_file(s.join("frames/0003.png")).unwrap();
    let before = hashes(&s);
    assert_error(&aperture(&["check", "--repair", s.to_str().unwrap()]), &["detail.png", "does not decode whole", "nothing was changed"]);
    assert_eq!(hashes(&s), before);
    // A capture still writing: the other process holds the folder's lock.
    let live = tmp.path().join("live");
    let scene = super::util::data("chess");
    let still = painted_aperture::raster::io::load_rgb(&scene.join("frames/0001.png")).unwrap();
    let mut w = SessionWriter::create_stored(&live, painted_aperture::session::Mode::Stream, Default::default(), &still, None, Storage::Raw).unwrap();
    w.add_frame(&still, Default::default()).unwrap();
    let before = hashes(&live);
    assert_error(&aperture(&["check", "--repair", live.to_str().unwrap()]), &["another aperture is writing"]);
    assert_error(&aperture(&["check", live.to_str().unwrap()]), &["another aperture is writing"]);
    assert_eq!(hashes(&live), before);
    drop(w); // the capture stopped: now it is a session to salvage
    let o = aperture(&["check", live.to_str().unwrap()]);
    assert!(o.status.code() == Some(1) && text(&o.stdout).contains("marked incomplete"), "{}", text(&o.stdout));
    let o = aperture(&["check", "--repair", live.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o.stderr));
    assert!(aperture(&["check", live.to_str().unwrap()]).status.success());
}
