//! The `aperture` binary as a user runs it: help, demo, import, bad sessions, a kill.

use std::fs;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::session::Session;

use super::util::data;

fn aperture(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_aperture")).args(args).output().expect("run aperture")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Exit status 1 and exactly one line, `error: ...`, that contains every `needle`.
fn assert_error(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(1), "exit status; stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: ") && !err.contains("panicked"), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in {err}");
    }
}

#[test]
fn every_subcommand_has_help() {
    for sub in [&["--help"][..], &["demo", "--help"], &["import", "--help"], &["register", "--help"], &["render", "--help"], &["bench", "--help"], &["cameras", "--help"]] {
        let o = aperture(sub);
        assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("Usage"), "{sub:?}");
    }
    let o = aperture(&["import"]);
    assert_eq!(o.status.code(), Some(2), "usage error: {}", stderr(&o));
    assert_eq!(aperture(&["import", "x", "--out", "y", "--frame-width", "0"]).status.code(), Some(2));
}

#[test]
fn demo_prints_the_png_it_wrote() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("chess.png");
    let o = aperture(&["demo", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), out.to_str().unwrap());
    let img = rio::load_rgb(&out).unwrap();
    assert_eq!((img.width(), img.height()), (1400, 800));
    // The average of real frames is neither flat nor the detail itself.
    let detail = rio::load_rgb(&data("chess/detail.png")).unwrap();
    let diff: u64 = img.as_slice().iter().zip(detail.as_slice()).map(|(a, b)| a.abs_diff(*b) as u64).sum();
    let mean_diff = diff as f64 / img.as_slice().len() as f64;
    assert!((1.0..40.0).contains(&mean_diff), "mean difference to the detail {mean_diff}");
    assert_error(&aperture(&["demo", "--out", dir.path().join("x.gif").to_str().unwrap()]), &["x.gif"]);
}

#[test]
fn import_from_the_command_line() {
    let src = tempfile::tempdir().unwrap();
    for (i, name) in ["f2.png", "f1.png", "d.png"].iter().enumerate() {
        rio::save(&Rgb::from_fn(64, 48, |x, _| [x as u8, i as u8, 0]), &src.path().join(name)).unwrap();
    }
    let out = tempfile::tempdir().unwrap();
    let s = out.path().join("s");
    let o = aperture(&["import", src.path().to_str().unwrap(), "--out", s.to_str().unwrap(), "--detail", "d.png", "--frame-width", "32"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 frames of 32x24"));
    let loaded = Session::load(&s).unwrap();
    assert_eq!(loaded.frames()[0].source.as_deref(), Some("f1.png"));
    assert_error(&aperture(&["import", "/nonexistent-dir", "--out", s.to_str().unwrap()]), &["/nonexistent-dir"]);
}

/// Copies the bundled chess session, applies `edit`, and runs `demo` on it.
fn demo_on_broken(edit: impl FnOnce(&Path)) -> Output {
    let dir = tempfile::tempdir().unwrap();
    let s = dir.path().join("s");
    fs::create_dir_all(s.join("frames")).unwrap();
    let chess = data("chess");
    fs::copy(chess.join("session.json"), s.join("session.json")).unwrap();
    fs::copy(chess.join("detail.png"), s.join("detail.png")).unwrap();
    for e in fs::read_dir(chess.join("frames")).unwrap() {
        let p = e.unwrap().path();
        fs::copy(&p, s.join("frames").join(p.file_name().unwrap())).unwrap();
    }
    edit(&s);
    aperture(&["demo", "--session", s.to_str().unwrap(), "--out", dir.path().join("o.png").to_str().unwrap()])
}

fn edit_json(s: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = s.join("session.json");
    let mut v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&p).unwrap()).unwrap();
    f(&mut v);
    fs::write(p, v.to_string()).unwrap();
}

#[test]
fn bad_sessions_exit_1_with_one_line() {
    assert_error(&demo_on_broken(|s| fs::remove_file(s.join("frames/0007.png")).unwrap()), &["frame 7", "0007.png", "missing"]);
    assert_error(&demo_on_broken(|s| rio::save(&Rgb::new(10, 10), &s.join("frames/0002.png")).unwrap()), &["frame 2", "10x10", "350x200"]);
    assert_error(&demo_on_broken(|s| fs::write(s.join("session.json"), "{\"format\": ").unwrap()), &["session.json", "line 1"]);
    assert_error(&demo_on_broken(|s| edit_json(s, |v| v["version"] = 2.into())), &["version 2"]);
    assert_error(&demo_on_broken(|s| edit_json(s, |v| v["frames"] = serde_json::json!([]))), &["no frames"]);
    assert_error(&demo_on_broken(|s| edit_json(s, |v| v["frames"][3]["file"] = "../../etc/passwd".into())), &["frame 4", "leaves the session folder"]);
    assert_error(&demo_on_broken(|s| fs::write(s.join("frames/0001.png"), b"\x89PNG truncated").unwrap()), &["frame 1", "0001.png"]);
    let o = aperture(&["demo", "--session", "/nonexistent-session"]);
    assert_error(&o, &["/nonexistent-session/session.json"]);
    // Nothing was written for a bad session.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.png");
    let o = aperture(&["demo", "--session", "/nonexistent-session", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && !out.exists());
}

/// Frames in the index file right now (0 while it does not exist yet).
fn listed_frames(s: &Path) -> usize {
    let Ok(text) = fs::read_to_string(s.join("session.json")) else { return 0 };
    serde_json::from_str::<serde_json::Value>(&text).map_or(0, |v| v["frames"].as_array().map_or(0, Vec::len))
}

#[test]
fn import_killed_after_k_frames_leaves_k_incomplete() {
    // The (k + 1)-th frame file is a FIFO nobody writes: import blocks opening it, right after
    // finishing frame k, and is killed there with SIGKILL.
    for k in [1usize, 3] {
        let src = tempfile::tempdir().unwrap();
        let img = Rgb::from_fn(40, 30, |x, y| [x as u8, y as u8, 7]);
        for i in 0..=k {
            rio::save(&img, &src.path().join(format!("{i:02}.png"))).unwrap();
        }
        let fifo = src.path().join(format!("{:02}.png", k + 1));
        let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        // SAFETY: `c` is a valid NUL-terminated path that outlives the call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
        let out = tempfile::tempdir().unwrap();
        let s = out.path().join("s");
        let mut child = Command::new(env!("CARGO_BIN_EXE_aperture"))
            .args(["import", src.path().to_str().unwrap(), "--out", s.to_str().unwrap()])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while listed_frames(&s) < k {
            assert!(start.elapsed() < Duration::from_secs(60), "import wrote {} of {k} frames", listed_frames(&s));
            assert!(child.try_wait().unwrap().is_none(), "import ended early");
            std::thread::sleep(Duration::from_millis(20));
        }
        child.kill().unwrap(); // SIGKILL on Unix
        child.wait().unwrap();
        let loaded = Session::load(&s).unwrap();
        assert_eq!((loaded.len(), loaded.is_complete()), (k, false), "k = {k}");
        assert_eq!(loaded.load_frame(k - 1).unwrap(), img);
        assert_eq!(fs::read_dir(s.join("frames")).unwrap().count(), k, "only finished frames on disk");
    }
}

#[test]
fn register_writes_the_report_and_refuses_bad_regions() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("r.json");
    let chess = data("chess");
    let (chess, json_s) = (chess.to_str().unwrap(), json.to_str().unwrap());
    let o = aperture(&["register", chess, "--focus", "970,440,90,160", "--preset", "fast", "--seed", "3", "--json", json_s]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("24 of 24 frames registered"));
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!((v["version"].as_u64(), v["detail"]["width"].as_u64(), v["frames"].as_array().map(Vec::len)), (Some(1), Some(1400), Some(24)));
    for f in v["frames"].as_array().unwrap() {
        assert_eq!(f["status"], "ok");
        assert_eq!(f["matrix"].as_array().map(Vec::len), Some(9));
        assert!(f["model"].is_string() && f["time_ms"].is_number() && f["file"].as_str().unwrap().starts_with("frames/"));
    }
    // A region outside the detail: exit 1, one line, no report.
    let other = dir.path().join("x.json");
    assert_error(&aperture(&["register", chess, "--focus", "1350,0,100,100", "--json", other.to_str().unwrap()]), &["focus region", "outside", "1400x800"]);
    assert!(!other.exists());
    // Malformed and zero-area regions, unknown models: usage errors (exit 2).
    for bad in [&["--focus", "1,2,3"][..], &["--focus", "0,0,0,10"], &["--focus", "1,1,5,5", "--model", "cubic"]] {
        let mut args = vec!["register", chess, "--json", other.to_str().unwrap()];
        args.extend_from_slice(bad);
        let o = aperture(&args);
        assert_eq!(o.status.code(), Some(2), "{bad:?}: {}", stderr(&o));
    }
}

#[test]
fn render_writes_image_blend_matte_report_and_a_focus_stack() {
    let dir = tempfile::tempdir().unwrap();
    let p = |name: &str| dir.path().join(name).to_str().unwrap().to_owned();
    let chess = data("chess");
    let chess = chess.to_str().unwrap();
    let o = aperture(&["render", chess, "--focus", "970,440,90,160", "--out", &p("out.jpg"), "--report", &p("r.json"), "--blend-out", &p("blend.png"), "--matte-out", &p("matte.png"), "--bokeh", "hexagon", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), p("out.jpg"));
    for f in ["out.jpg", "blend.png", "matte.png"] {
        assert_eq!(rio::dimensions(Path::new(&p(f))).unwrap(), (1400, 800), "{f}");
    }
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(p("r.json")).unwrap()).unwrap();
    assert_eq!((v["frames"].as_array().map(Vec::len), v["aperture"]["frames"].as_array().map(Vec::len)), (Some(24), Some(24)));
    assert_eq!((v["aperture"]["shape"].as_str(), v["matte"]["kind"].as_str()), (Some("hexagon"), Some("stack")));
    assert!(v["timings_ms"]["total"].as_f64().unwrap() > 0.0 && v["left_out"].as_array().unwrap().is_empty());
    let o = aperture(&["render", chess, "--focus", "970,440,90,160", "--out", &p("s.png"), "--focus-stack", "3", "--matte", "seed", "--preset", "fast", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed: Vec<String> = String::from_utf8_lossy(&o.stdout).lines().map(str::to_owned).collect();
    assert_eq!(printed, [p("s-01.png"), p("s-02.png"), p("s-03.png")]);
    assert!(printed.iter().all(|f| Path::new(f).exists()) && !Path::new(&p("s.png")).exists());
}

#[test]
fn render_refuses_bad_input_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let chess = data("chess");
    let chess = chess.to_str().unwrap();
    let garbage = dir.path().join("mask.png");
    fs::write(&garbage, b"not a png").unwrap();
    // A session where nothing can be registered: flat frames.
    let flat = dir.path().join("flat");
    let mut w = painted_aperture::session::SessionWriter::create(&flat, painted_aperture::session::Mode::Import, Default::default(), &Rgb::from_fn(200, 100, |_, _| [90; 3]), None).unwrap();
    for _ in 0..3 {
        w.add_frame(&Rgb::from_fn(100, 50, |_, _| [90; 3]), Default::default()).unwrap();
    }
    w.finish().unwrap();
    let render = |session: &str, extra: &[&str]| {
        let mut args = vec!["render", session, "--out", out.to_str().unwrap(), "--quiet"];
        args.extend_from_slice(extra);
        aperture(&args)
    };
    assert_error(&render(chess, &["--focus", "1350,0,100,100"]), &["focus region", "outside", "1400x800"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--plane", "0,790,10,20"]), &["focus region 0,790,10,20", "outside"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--bokeh", "heart"]), &["bokeh \"heart\"", "disc, hexagon, star"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--bokeh", garbage.to_str().unwrap()]), &["bokeh mask", "mask.png"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--aperture", "0.01"]), &["no registered frame inside the aperture", "24 registered"]);
    assert_error(&render(flat.to_str().unwrap(), &["--focus", "50,20,60,40"]), &["no registered frame", "0 registered"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--focus-stack", "1"]), &["focus stack of 1"]);
    assert_eq!(render(chess, &["--focus", "970,440,0,160"]).status.code(), Some(2));
    assert!(!out.exists(), "an image was written");
}
