//! `aperture capture` and `aperture preview` as a user runs them: no camera, a replayed
//! capture rendered afterwards, the preview alone, bad options.

use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use painted_aperture::raster::io as rio;
use painted_aperture::session::Session;

use super::capture::{ring_recording, spots_fixture, Tmpfs};

fn aperture(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_aperture")).args(args).output().expect("run aperture")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn without_a_camera_capture_says_so_at_once_and_makes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let (out, screens) = (tmp.path().join("s"), tmp.path().join("screens"));
    let started = Instant::now();
    let o = aperture(&["capture", "--camera", "libcamera", "--mode", "stream", "--touch", "none", "--out", s(&out), "--screen", &format!("png:{}", s(&screens))]);
    assert!(started.elapsed() < Duration::from_secs(10), "took {:?}", started.elapsed());
    assert_eq!((o.status.code(), stderr(&o).as_str()), (Some(1), "error: no camera found\n"));
    assert!(!out.exists() && !screens.exists(), "nothing made");
}

#[test]
fn a_replayed_capture_renders_and_previews() {
    let tmp = tempfile::tempdir().unwrap();
    let f = spots_fixture(tmp.path());
    let (out, screens) = (tmp.path().join("s"), tmp.path().join("screens"));
    let o = aperture(&["capture", "--camera", &format!("replay:{}", s(&f.recording)), "--pace", "fast", "--mode", "spots", "--rings", "1", "--touch", &format!("replay:{}", s(&f.log)), "--screen", &format!("png:{}:400x240", s(&screens)), "--out", s(&out), "--reconstruct", "spread"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(said.starts_with(&format!("{}: detail 640x480, 7 frames of 320x240, focus ", s(&out))), "{said}");
    let focus = said.trim().rsplit(' ').next().unwrap().to_owned();
    let session = Session::load(&out).unwrap();
    assert!(session.is_complete() && session.len() == f.layout.len());
    let rendered = tmp.path().join("r.png");
    let o = aperture(&["render", s(&out), "--focus", &focus, "--out", s(&rendered), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let shown = tmp.path().join("shown");
    let o = aperture(&["preview", s(&out), "--focus", &focus, "--screen", &format!("png:{}:200x120", s(&shown))]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(shown.join("0001.png").exists() && !shown.join("0002.png").exists());
    // The preview reconstructing between the frames, on a screen that shows the frames at
    // their size: another picture than the plain one.
    let (plain, spread) = (tmp.path().join("plain"), tmp.path().join("spread"));
    for (dir, how) in [(&plain, "none"), (&spread, "spread")] {
        let o = aperture(&["preview", s(&out), "--focus", &focus, "--screen", &format!("png:{}", s(dir)), "--reconstruct", how]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (a, b) = (rio::load_rgb(&plain.join("0001.png")).unwrap(), rio::load_rgb(&spread.join("0001.png")).unwrap());
    assert_eq!((a.width(), a.height()), (b.width(), b.height()));
    assert_ne!(a.as_slice(), b.as_slice(), "spread shows the same picture as plain");
    // The same capture into the same folder is refused: a take is never replaced, and its
    // new screen folder is not left behind empty.
    let screens2 = tmp.path().join("screens2");
    let o = aperture(&["capture", "--camera", &format!("replay:{}", s(&f.recording)), "--pace", "fast", "--mode", "stream", "--touch", "none", "--screen", &format!("png:{}", s(&screens2)), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(Session::load(&out).unwrap().meta(), session.meta());
    assert!(!screens2.exists());
}

#[test]
fn paths_in_device_options_may_be_any_bytes() {
    use std::ffi::{OsStr, OsString};
    use std::os::unix::ffi::OsStrExt;
    // A Linux file name need not be UTF-8 (a Latin-1 "café" here): `replay:`, `png:` and
    // touch logs take it as SESSION and --out do.
    let tmp = tempfile::tempdir().unwrap();
    let base = tmp.path().join(OsStr::from_bytes(b"caf\xe9"));
    std::fs::create_dir(&base).unwrap();
    let f = spots_fixture(&base);
    let (out, screens) = (base.join("s"), base.join("screens"));
    let prefixed = |prefix: &str, p: &Path, suffix: &str| -> OsString {
        let mut s = OsString::from(prefix);
        s.push(p);
        s.push(suffix);
        s
    };
    let o = Command::new(env!("CARGO_BIN_EXE_aperture"))
        .args(["capture", "--pace", "fast", "--mode", "spots", "--rings", "1"])
        .arg("--camera").arg(prefixed("replay:", &f.recording, ""))
        .arg("--touch").arg(prefixed("replay:", &f.log, ""))
        .arg("--screen").arg(prefixed("png:", &screens, ":400x240"))
        .arg("--out").arg(&out)
        .output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(Session::load(&out).unwrap().is_complete() && screens.join("0001.png").exists());
    let focus = String::from_utf8_lossy(&o.stdout).trim().rsplit(' ').next().unwrap().to_owned();
    let shown = base.join("shown");
    let o = Command::new(env!("CARGO_BIN_EXE_aperture")).arg("preview").arg(&out).args(["--focus", &focus, "--screen"]).arg(prefixed("png:", &shown, "")).output().unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(shown.join("0001.png").exists());
    // A size after such a folder is still checked.
    let o = Command::new(env!("CARGO_BIN_EXE_aperture")).arg("preview").arg(&out).args(["--focus", &focus, "--screen"]).arg(prefixed("png:", &shown, ":640,480")).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--screen") && stderr(&o).contains("the size must be WxH"), "{}", stderr(&o));
}

#[test]
fn a_screen_folder_that_cannot_be_written_is_refused_before_the_take() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    ring_recording(&rec, 4);
    let (ro, out) = (tmp.path().join("ro"), tmp.path().join("s"));
    std::fs::create_dir(&ro).unwrap();
    std::fs::write(tmp.path().join("file"), b"x").unwrap();
    let _mounted = Tmpfs::mount_read_only(&ro);
    let mut screens = vec![(tmp.path().join("file/shots"), "is not an existing folder")];
    if _mounted.is_some() {
        screens.push((ro.join("shots"), "Read-only file system"));
    } else {
        eprintln!("the read-only case skipped: mounting a tmpfs needs root");
    }
    for (screen, why) in screens {
        let o = aperture(&["capture", "--camera", &format!("replay:{}", s(&rec)), "--pace", "fast", "--mode", "stream", "--touch", "none", "--screen", &format!("png:{}", s(&screen)), "--out", s(&out)]);
        assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
        assert!(stderr(&o).starts_with("error: --screen png: ") && stderr(&o).contains(why), "{}", stderr(&o));
        assert!(!out.exists(), "no take begun, so none to block the retry");
    }
}

#[test]
fn bad_capture_options_are_refused_before_anything_is_made() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("rec");
    ring_recording(&rec, 4);
    let out = tmp.path().join("s");
    let camera = format!("replay:{}", s(&rec));
    let screen = format!("png:{}", s(&tmp.path().join("screens")));
    for (args, code, needle) in [
        (vec!["--mode", "spots", "--rings", "0"], 2, "rings"),
        (vec!["--mode", "stream", "--frames", "0"], 2, "frames"),
        (vec!["--mode", "sideways"], 2, "mode"),
        (vec!["--mode", "spots", "--rotate", "45"], 2, "rotate"),
        (vec!["--mode", "spots"], 1, "--mode spots needs a touchscreen"),
        (vec!["--mode", "stream", "--camera", "replay:/nonexistent"], 1, "/nonexistent"),
        (vec!["--mode", "stream", "--camera", "webcam"], 2, "webcam"),
        (vec!["--mode", "stream", "--pace", "slow"], 2, "pace"),
        (vec!["--mode", "stream", "--reconstruct", "blur"], 2, "reconstruct"),
    ] {
        let mut all = vec!["capture", "--touch", "none", "--screen", &screen, "--out", s(&out)];
        if !args.contains(&"--camera") {
            all.extend_from_slice(&["--camera", &camera]);
        }
        all.extend_from_slice(&args);
        let o = aperture(&all);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{args:?}: {err}");
        assert!(err.contains(needle) && !err.contains("panicked"), "{args:?}: {err}");
        if code == 1 {
            assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        }
        assert!(!out.exists(), "{args:?} made the session folder");
    }
    let help = String::from_utf8_lossy(&aperture(&["capture", "--help"]).stdout).into_owned();
    for word in ["spots", "stream", "--rings", "--frames", "--touch", "--rotate", "--screen", "replay:SESSION", "DONE"] {
        assert!(help.contains(word), "capture --help lacks {word}");
    }
}

/// Hidden files (temporary names) and the other files under `dir`, recursively.
fn names(dir: &Path) -> (Vec<String>, Vec<String>) {
    let mut all = Vec::new();
    let mut stack = vec![dir.to_owned()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                all.push(p.strip_prefix(dir).unwrap().to_string_lossy().into_owned());
            }
        }
    }
    all.into_iter().partition(|n| n.rsplit('/').next().unwrap().starts_with('.'))
}

/// A STREAM capture replayed at its recorded pace (16 frames 33 ms apart, then the preview
/// and the frames made PNGs), and how long a whole one takes.
struct Recorded {
    tmp: tempfile::TempDir,
    rec: std::path::PathBuf,
    took: Duration,
}

impl Recorded {
    fn new() -> Recorded {
        let tmp = tempfile::tempdir().unwrap();
        let rec = tmp.path().join("rec");
        ring_recording(&rec, 16);
        let mut r = Recorded { tmp, rec, took: Duration::ZERO };
        let t0 = Instant::now();
        assert!(r.start(&r.tmp.path().join("whole"), &r.tmp.path().join("whole-screens")).wait().unwrap().success());
        r.took = t0.elapsed();
        r
    }

    fn start(&self, out: &Path, screens: &Path) -> std::process::Child {
        Command::new(env!("CARGO_BIN_EXE_aperture"))
            .args(["capture", "--camera", &format!("replay:{}", s(&self.rec)), "--mode", "stream", "--frames", "16", "--touch", "none"])
            .args(["--screen", &format!("png:{}:200x120", s(screens)), "--out", s(out)])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    }

    /// Trial `trial`'s session and screen folders, and its capture, let run for a seeded
    /// share (up to 1.1) of a whole one's time.
    fn under_way(&self, trial: usize, rng: &mut impl rand::Rng) -> (std::path::PathBuf, std::path::PathBuf, std::process::Child) {
        let (out, screens) = (self.tmp.path().join(format!("s{trial}")), self.tmp.path().join(format!("screens{trial}")));
        let child = self.start(&out, &screens);
        std::thread::sleep(self.took.mul_f64(rng.random_range(0.0..1.1)));
        (out, screens, child)
    }
}

#[test]
fn twenty_kills_at_random_moments_keep_every_finished_frame() {
    use rand::SeedableRng;
    // Captures killed outright (SIGKILL: no handler, no destructor runs) at seeded moments
    // over their length.
    let capture = Recorded::new();
    let (tmp, rec) = (&capture.tmp, &capture.rec);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
    let (mut before, mut during, mut after) = (0, 0, 0);
    for trial in 0..20 {
        let (out, screens, mut child) = capture.under_way(trial, &mut rng);
        child.kill().unwrap();
        child.wait().unwrap();
        if !out.join("session.json").exists() {
            // Killed before the session was made: a capture into the same folder goes ahead.
            before += 1;
            let o = aperture(&["capture", "--camera", &format!("replay:{}", s(rec)), "--pace", "fast", "--mode", "stream", "--touch", "none", "--screen", &format!("png:{}", s(&screens)), "--out", s(&out)]);
            assert!(o.status.success(), "trial {trial}: {}", stderr(&o));
            continue;
        }
        let session = match Session::open(&out, true) {
            Ok(s) => s,
            Err(e) => {
                // Killed between the index and the first frame: said as such.
                assert!(e.to_string().contains("stopped before its first frame"), "trial {trial}: {e}");
                before += 1;
                continue;
            }
        };
        for i in 0..session.len() {
            session.load_frame(i).unwrap_or_else(|e| panic!("trial {trial}: frame {i}: {e}"));
        }
        session.load_detail().unwrap_or_else(|e| panic!("trial {trial}: the detail: {e}"));
        // Nothing but the index, the touch log, the detail and whole frames under their own
        // names; at most the one frame being indexed is on disk but not yet listed (and, once
        // the frames are being made PNGs, one frame's other form).
        let (_, visible) = names(&out);
        let listed: Vec<&str> = session.frames().iter().map(|f| f.file.as_str()).collect();
        let extra: Vec<&String> = visible.iter().filter(|n| !listed.contains(&n.as_str()) && !["session.json", "touch.log", "detail.ppm", "detail.png"].contains(&n.as_str())).collect();
        assert!(extra.len() <= 1, "trial {trial}: files the index does not list: {extra:?}");
        if session.is_complete() {
            after += 1;
        } else {
            during += 1;
            // A stopped take is never replaced: the next capture into it is refused, in one line.
            let o = aperture(&["capture", "--camera", &format!("replay:{}", s(rec)), "--pace", "fast", "--mode", "stream", "--touch", "none", "--screen", &format!("png:{}", s(&screens)), "--out", s(&out)]);
            assert_eq!(o.status.code(), Some(1), "trial {trial}");
            assert_eq!(stderr(&o).trim().lines().count(), 1, "trial {trial}: {}", stderr(&o));
        }
        // Nothing a kill leaves trips a new capture.
        let fresh = tmp.path().join(format!("fresh{trial}"));
        let o = aperture(&["capture", "--camera", &format!("replay:{}", s(rec)), "--pace", "fast", "--mode", "stream", "--touch", "none", "--screen", &format!("png:{}", s(&screens)), "--out", s(&fresh)]);
        assert!(o.status.success(), "trial {trial}: {}", stderr(&o));
    }
    eprintln!("killed: {before} before the session, {during} during the capture, {after} after it was complete");
    assert!(during >= 5, "the kills must land mid-capture: {before} before, {during} during, {after} after");
}

#[test]
fn interrupts_list_every_frame_written_and_an_empty_take_leaves_nothing() {
    use painted_aperture::session::{check, Problem};
    use rand::SeedableRng;
    // SIGINT or SIGTERM at seeded moments over a capture: the signal waits for the frame or
    // the PNG being put in place and listed, so what is left is nothing (before the first
    // frame), or a session whose only fault is being incomplete, or a whole one.
    let capture = Recorded::new();
    let (tmp, rec) = (&capture.tmp, &capture.rec);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
    let (mut nothing, mut during, mut after) = (0, 0, 0);
    for trial in 0..20 {
        let (out, _, mut child) = capture.under_way(trial, &mut rng);
        let sig = if trial % 2 == 0 { libc::SIGINT } else { libc::SIGTERM };
        // SAFETY: kill has no memory preconditions; the pid is our own unreaped child.
        assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0);
        child.wait().unwrap();
        if !out.exists() {
            nothing += 1;
            continue;
        }
        let report = check(&out).unwrap();
        match report.problems() {
            [] => after += 1,
            [Problem::Incomplete { .. }] => during += 1,
            other => panic!("trial {trial}: {}", other.iter().map(ToString::to_string).collect::<Vec<_>>().join("; ")),
        }
    }
    eprintln!("interrupted: {nothing} before the first frame, {during} during the capture, {after} after it was complete");
    assert!(during >= 5 && nothing + after >= 1, "the signals must land over the whole capture");

    // DONE before the first frame: one line, and the folder is not left behind to block a retry.
    let log = tmp.path().join("done.log");
    std::fs::write(&log, "0 down 700 30\n0 up 702 32\n").unwrap();
    let out = tmp.path().join("empty");
    let take = |touch: &str| aperture(&["capture", "--camera", &format!("replay:{}", s(rec)), "--pace", "fast", "--mode", "stream", "--touch", touch, "--screen", &format!("png:{}", s(&tmp.path().join("empty-screens"))), "--out", s(&out)]);
    let o = take(&format!("replay:{}", s(&log)));
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("no frame was taken, so nothing is kept") && stderr(&o).lines().count() == 1, "{}", stderr(&o));
    assert!(!out.exists(), "the empty take was left");
    assert!(take("none").status.success());
}
