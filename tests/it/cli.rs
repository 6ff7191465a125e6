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

/// Exit status 2 (a usage error) and exactly one line, `error: ...`, that contains every `needle`.
fn assert_usage(o: &Output, needles: &[&str]) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "exit status; stderr: {err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with("error: ") && needles.iter().all(|n| err.contains(n)), "{needles:?} not all in {err}");
}

#[test]
fn every_subcommand_has_help() {
    for sub in [&["--help"][..], &["demo", "--help"], &["import", "--help"], &["register", "--help"], &["render", "--help"], &["bench", "--help"], &["check", "--help"], &["cameras", "--help"]] {
        let o = aperture(sub);
        assert!(o.status.success() && String::from_utf8_lossy(&o.stdout).contains("Usage"), "{sub:?}");
    }
    // What clap refuses is said in one line too, the usage left to --help.
    assert_usage(&aperture(&["import"]), &["required arguments were not provided: --out <OUT> <DIR>", "(--help says more)"]);
    assert_usage(&aperture(&["rendr"]), &["unrecognized subcommand 'rendr'; tip: a similar subcommand exists: 'render'"]);
    assert_eq!(aperture(&["import", "x", "--out", "y", "--frame-width", "-1"]).status.code(), Some(2));
    for w in ["0", "1", "31"] {
        assert_usage(&aperture(&["import", "x", "--out", "y", "--frame-width", w]), &[&format!("--frame-width {w}: at least 32")]);
    }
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
    assert_usage(&aperture(&["demo", "--out", dir.path().join("x.gif").to_str().unwrap()]), &["--out ", "x.gif: unknown image type"]);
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
    // `--detail d.png` run from a folder holding another d.png: the folder's is meant
    // when only it is there, and a name that could mean either is refused, not guessed.
    let cwd = tempfile::tempdir().unwrap();
    let in_cwd = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_aperture")).args(args).current_dir(cwd.path()).output().unwrap();
    let t = out.path().join("t");
    let o = in_cwd(&["import", src.path().to_str().unwrap(), "--out", t.to_str().unwrap(), "--detail", "d.png"]);
    assert!(o.status.success(), "{}", stderr(&o));
    rio::save(&Rgb::from_fn(64, 48, |_, y| [0, y as u8, 9]), &cwd.path().join("d.png")).unwrap();
    assert_error(&in_cwd(&["import", src.path().to_str().unwrap(), "--out", out.path().join("u").to_str().unwrap(), "--detail", "d.png"]), &["d.png: --detail: names both this file and", "give the path of the one you mean"]);
    assert!(!out.path().join("u").exists());
    // The help lists what import reads.
    let help = String::from_utf8_lossy(&aperture(&["import", "--help"]).stdout).into_owned();
    assert!(help.contains(painted_aperture::raster::io::READABLE), "{help}");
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
    aperture(&["demo", "--session", s.to_str().unwrap(), "--focus", "970,440,90,160", "--out", dir.path().join("o.png").to_str().unwrap()])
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
    assert_error(&demo_on_broken(|s| edit_json(s, |v| v["frames"][3]["file"] = "../../etc/passwd".into())), &["frame 4", "not a plain path inside the session folder"]);
    assert_error(&demo_on_broken(|s| fs::write(s.join("frames/0001.png"), b"\x89PNG truncated").unwrap()), &["frame 1", "0001.png"]);
    let o = aperture(&["demo", "--session", "/nonexistent-session", "--focus", "1,1,40,40"]);
    assert_error(&o, &["/nonexistent-session/session.json"]);
    // Nothing was written for a bad session.
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("o.png");
    let o = aperture(&["demo", "--session", "/nonexistent-session", "--focus", "1,1,40,40", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && !out.exists());
}

/// Frames in the index file right now (0 while it does not exist yet).
fn listed_frames(s: &Path) -> usize {
    let Ok(text) = fs::read_to_string(s.join("session.json")) else { return 0 };
    serde_json::from_str::<serde_json::Value>(&text).map_or(0, |v| v["frames"].as_array().map_or(0, Vec::len))
}

fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill has no memory preconditions; the pid is our own unreaped child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, sig) }, 0, "kill");
}

/// Large noisy images (slow to decode, scale and encode: a wide window for the signals).
fn noisy_folder(n: usize, w: usize, h: usize) -> tempfile::TempDir {
    let src = tempfile::tempdir().unwrap();
    for i in 0..n {
        let img = Rgb::from_fn(w, h, |x, y| {
            let v = (x as u32).wrapping_mul(2_654_435_761) ^ (y as u32).wrapping_mul(40_503) ^ (i as u32 * 977);
            [v as u8, (v >> 8) as u8, (v >> 16) as u8]
        });
        rio::save(&img, &src.path().join(format!("{i:02}.png"))).unwrap();
    }
    src
}

#[test]
fn import_killed_after_k_frames_leaves_k_incomplete_and_the_retry_redoes_it() {
    // Import is stopped (SIGSTOP) as soon as its index lists k frames, the count read, and
    // killed outright (SIGKILL: no destructor, no handler runs). A FIFO can no longer park
    // it (FIFOs are skipped unopened), so large frames keep it busy instead.
    let src = noisy_folder(6, 1600, 1200);
    for k in [1usize, 3] {
        let out = tempfile::tempdir().unwrap();
        let s = out.path().join("s");
        let mut child = Command::new(env!("CARGO_BIN_EXE_aperture")).args(["import", src.path().to_str().unwrap(), "--out", s.to_str().unwrap()]).stderr(Stdio::null()).spawn().unwrap();
        let start = Instant::now();
        while listed_frames(&s) < k {
            assert!(start.elapsed() < Duration::from_secs(120), "import wrote {} of {k} frames", listed_frames(&s));
            assert!(child.try_wait().unwrap().is_none(), "import ended early");
            std::thread::sleep(Duration::from_millis(2));
        }
        signal(&child, libc::SIGSTOP);
        let m = listed_frames(&s);
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
        let loaded = Session::load(&s).unwrap();
        assert!(m >= k && m < 5, "stopped at {m}");
        assert_eq!((loaded.len(), loaded.is_complete()), (m, false), "k = {k}");
        for i in 0..m {
            loaded.load_frame(i).unwrap();
        }
        let pngs = fs::read_dir(s.join("frames")).unwrap().filter(|e| !e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count();
        assert_eq!(pngs, m, "only finished frames under their names");
        // The retry clears the stopped import and makes the whole session, leaving no debris.
        let o = aperture(&["import", src.path().to_str().unwrap(), "--out", s.to_str().unwrap()]);
        assert!(o.status.success(), "{}", stderr(&o));
        let again = Session::load(&s).unwrap();
        assert_eq!((again.len(), again.is_complete()), (5, true));
        let hidden = |d: &Path| fs::read_dir(d).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count();
        assert_eq!(hidden(&s) + hidden(&s.join("frames")), 0, "no temporary files left");
    }
}

/// Every regular file under `dir`: relative name and bytes.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    super::session::snapshot(dir).into_iter().map(|(p, b)| (p.strip_prefix(dir).unwrap().to_string_lossy().into_owned(), b)).collect()
}

#[test]
fn twenty_interrupts_at_random_moments_leave_no_debris_and_no_torn_output() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(14);
    // Render: every output, a focus stack of two; the reference run gives the bytes and the time.
    let (session, sdir) = super::safety::textured();
    let focus = super::safety::focus().to_string();
    let inputs = files(sdir.path());
    let run_render = |out: &Path| {
        let p = |n: &str| out.join(n).to_str().unwrap().to_owned();
        let args = ["render", session.dir().to_str().unwrap(), "--focus", &focus, "--out", &p("o.png"), "--focus-stack", "2", "--blend-out", &p("b.png"), "--matte-out", &p("m.png"), "--report", &p("r.json"), "--quiet"];
        Command::new(env!("CARGO_BIN_EXE_aperture")).args(args).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap()
    };
    let reference = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    assert!(run_render(reference.path()).wait().unwrap().success());
    let took = t0.elapsed();
    let want = files(reference.path());
    assert_eq!(want.iter().map(|f| f.0.as_str()).collect::<Vec<_>>(), ["b.png", "m.png", "o-01.png", "o-02.png", "r.json"]);
    // Import: a folder of frames; the reference session's files.
    let src = noisy_folder(6, 400, 300);
    let sources = files(src.path());
    let import_to = |s: &Path| Command::new(env!("CARGO_BIN_EXE_aperture")).args(["import", src.path().to_str().unwrap(), "--out", s.to_str().unwrap()]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let reference_import = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    assert!(import_to(&reference_import.path().join("s")).wait().unwrap().success());
    let import_took = t0.elapsed();
    let want_import = files(&reference_import.path().join("s"));

    use std::os::unix::process::ExitStatusExt;
    let (mut interrupted, mut finished, mut imports_interrupted) = (0, 0, 0);
    // Twenty SIGINTs, then three SIGTERMs (the same cleanup, exit status 143), each at a
    // moment up to twice the reference run's time: other tests share the machine, and a run
    // that takes longer than its reference must still finish now and then.
    for trial in 0..23 {
        let sig = if trial < 20 { libc::SIGINT } else { libc::SIGTERM };
        // Render, over an earlier render's outputs.
        let out = tempfile::tempdir().unwrap();
        for (name, _) in &want {
            // An earlier report is a JSON document (a report replaces no other file).
            let earlier = if name.ends_with(".json") { format!("{{\"earlier\": \"{name}\"}}") } else { format!("earlier {name}") };
            fs::write(out.path().join(name), earlier).unwrap();
        }
        let earlier = files(out.path());
        let mut child = run_render(out.path());
        std::thread::sleep(took.mul_f64(rng.random_range(0.0..2.0)));
        signal(&child, sig);
        let status = child.wait().unwrap();
        match (status.code(), status.signal()) {
            (Some(c), _) if c == 128 + sig => interrupted += 1,
            // Before the cleanup thread starts, nothing has been made yet.
            (_, Some(s)) if s == sig => interrupted += 1,
            (Some(0), _) => finished += 1,
            other => panic!("trial {trial}: render ended with {other:?}"),
        }
        // The earlier outputs, every one, or the new ones, every one: never a mix.
        let got = files(out.path());
        let kept_earlier = got == earlier;
        for (name, bytes) in got.into_iter().filter(|_| !kept_earlier) {
            let whole = want.iter().find(|w| w.0 == name).unwrap_or_else(|| panic!("trial {trial}: debris {name}"));
            if name == "r.json" {
                let v: serde_json::Value = serde_json::from_slice(&bytes).unwrap_or_else(|e| panic!("trial {trial}: torn report: {e}"));
                assert_eq!(v["status"], "ok");
            } else {
                assert!(bytes == whole.1, "trial {trial}: {name} is torn or differs");
            }
        }
        assert_eq!(files(sdir.path()), inputs, "trial {trial}: the session is unchanged");
        // Import.
        let out = tempfile::tempdir().unwrap();
        let s = out.path().join("s");
        let mut child = import_to(&s);
        std::thread::sleep(import_took.mul_f64(rng.random_range(0.0..2.0)));
        signal(&child, sig);
        let status = child.wait().unwrap();
        assert!(status.success() || status.code() == Some(128 + sig) || status.signal() == Some(sig), "trial {trial}: import ended with {status:?}");
        imports_interrupted += !status.success() as usize;
        // Whole, or nothing at all (a signal just after the last write finds it whole).
        if status.success() || s.exists() {
            assert_eq!(files(&s), want_import, "trial {trial}: the import is whole ({status:?})");
        }
        assert_eq!(files(src.path()), sources, "trial {trial}: the sources are unchanged");
    }
    eprintln!("render: {interrupted} interrupted, {finished} finished; import: {imports_interrupted} interrupted");
    // The moments are spread over each run's length, so both ends happen (seeded: stable).
    assert!(interrupted >= 3 && finished >= 1 && imports_interrupted >= 3, "the signals must land mid-run");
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
    // The `stack` matte sweeps the focus region's depths.
    assert!(v["reconstruct"] == "none" && v["timings_ms"]["depth"].as_f64().unwrap() > 0.0, "{v}");
    // A focus stack, reconstructed: the depth sweep runs once for all its images.
    let o = aperture(&["render", chess, "--focus", "970,440,90,160", "--out", &p("s.png"), "--focus-stack", "3", "--matte", "seed", "--preset", "fast", "--reconstruct", "spread", "--report", &p("s.json"), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed: Vec<String> = String::from_utf8_lossy(&o.stdout).lines().map(str::to_owned).collect();
    assert_eq!(printed, [p("s-01.png"), p("s-02.png"), p("s-03.png")]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(p("s.json")).unwrap()).unwrap();
    assert!(v["reconstruct"] == "spread" && v["timings_ms"]["depth"].as_f64().unwrap() > 0.0, "{v}");
    assert!(printed.iter().all(|f| Path::new(f).exists()) && !Path::new(&p("s.png")).exists());
}

#[test]
fn bench_on_a_users_session_prints_time_and_residual_per_preset() {
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("b.json");
    let chess = data("chess");
    let chess = chess.to_str().unwrap();
    let o = aperture(&["bench", chess, "--focus", "970,440,90,160", "--preset", "fast", "--preset", "balanced", "--repeat", "1", "--json", json.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("residual") && out.lines().any(|l| l.starts_with("fast")) && out.lines().any(|l| l.starts_with("balanced")), "{out}");
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        // Every chess view registers on the pawn. The region holds the board behind it too,
        // which parallax moves: 11-16 grey levels RMS (`bench::residual` is unit-tested on exact maps).
        assert_eq!(r["registered"], r["frames"], "{r}");
        let (med, worst) = (r["median_residual"].as_f64().unwrap(), r["worst_residual"].as_f64().unwrap());
        assert!(med > 0.0 && med <= worst && worst < 25.0, "{r}");
        assert!(r["ms_per_frame"].as_f64().unwrap() > 0.0, "{r}");
    }
    // Its own errors as a user meets them: a region off the detail, a report over the session's files.
    assert_error(&aperture(&["bench", chess, "--focus", "1390,790,90,160"]), &["focus region"]);
    let detail = format!("{chess}/detail.png");
    assert_error(&aperture(&["bench", chess, "--focus", "970,440,90,160", "--json", &detail]), &["--json"]);
    assert_eq!(aperture(&["bench", chess]).status.code(), Some(2), "SESSION needs --focus");
    assert_eq!(aperture(&["bench", chess, "--focus", "970,440,90,160", "--synthetic"]).status.code(), Some(2), "SESSION or --synthetic");
    // A plain wall in a capture that stopped: measured (with the warning), no number made
    // up for the residual, and the exit says nothing registered.
    let flat = dir.path().join("flat");
    let mut w = painted_aperture::session::SessionWriter::create(&flat, painted_aperture::session::Mode::Spots, Default::default(), &Rgb::from_fn(200, 100, |_, _| [90; 3]), None).unwrap();
    for _ in 0..2 {
        w.add_frame(&Rgb::from_fn(100, 50, |_, _| [90; 3]), Default::default()).unwrap();
    }
    drop(w);
    let o = aperture(&["bench", flat.to_str().unwrap(), "--focus", "50,20,60,40", "--preset", "fast", "--repeat", "1"]);
    let err = stderr(&o);
    assert!(err.starts_with("warning: ") && err.lines().nth(1).is_some_and(|l| l.contains("no frame registered on the focus region 50,20,60,40 with any preset")) && o.status.code() == Some(1), "{err}");
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.lines().any(|l| l.starts_with("fast") && l.contains("0/2") && l.trim_end().ends_with('-')) && !out.contains("NaN"), "{out}");
}

#[test]
fn the_quick_sweep_prints_a_front_and_draws_it() {
    let dir = tempfile::tempdir().unwrap();
    let (json, svg) = (dir.path().join("sweep.json"), dir.path().join("front.svg"));
    let o = Command::new(env!("CARGO_BIN_EXE_aperture"))
        .args(["bench", "--quick", "--no-opencv", "--repeat", "1", "--data", data("").to_str().unwrap(), "--shared", dir.path().join("none").to_str().unwrap()])
        .args(["--json".as_ref(), json.as_os_str(), "--plot".as_ref(), svg.as_os_str()])
        .env("XDG_CACHE_HOME", dir.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let (out, err) = (String::from_utf8_lossy(&o.stdout), stderr(&o));
    assert!(err.lines().any(|l| l.starts_with("skipped cotton")), "the shared sets are named as missing: {err}");
    let front: Vec<&str> = out.lines().skip_while(|l| !l.starts_with("across the sets")).filter(|l| l.contains(" * ")).collect();
    assert!(!front.is_empty(), "a Pareto front: {out}");
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    let sets: std::collections::BTreeSet<&str> = v["rows"].as_array().unwrap().iter().map(|r| r["set"].as_str().unwrap()).collect();
    assert_eq!(sets.into_iter().collect::<Vec<_>>(), ["chess-pawn", "graf", "middlebury-art", "middlebury-teddy", "synthetic", "synthetic-curve", "synthetic-slant"]);
    assert_eq!(v["summary"].as_array().unwrap().len(), 22);
    let error = |set: &str, config: &str| {
        let r = v["rows"].as_array().unwrap().iter().find(|r| r["set"] == set && r["config"] == config).unwrap();
        assert_eq!(r["registered"], r["frames"], "{r}");
        r["error_px"].as_f64().unwrap()
    };
    // The presets register the synthetic capture within a tenth of a pixel; on the slanted
    // surface (an exact affine map, floor 0) `accurate` fits the slant, within 0.05 px, where
    // the features alone choose a shift (0.25 px off); on the curved one all are within 0.05
    // px of the affine floor.
    for p in ["fast", "balanced", "accurate"] {
        assert!(error("synthetic", p) < 0.1, "{p}");
    }
    let floor = |set: &str| v["sets"].as_array().unwrap().iter().find(|s| s["name"] == set).unwrap()["floor_px"].as_f64().unwrap();
    assert!(floor("synthetic-slant") < 1e-6 && floor("synthetic-curve") > 0.02);
    assert!(error("synthetic-slant", "accurate") < 0.05 && error("synthetic-slant", "fast") > 0.15, "{} {}", error("synthetic-slant", "accurate"), error("synthetic-slant", "fast"));
    assert!(error("synthetic-curve", "accurate") < floor("synthetic-curve") + 0.05);
    assert!(fs::read_to_string(&svg).unwrap().starts_with("<svg"));
    // --sets names the sets; one that names none is refused before any work.
    let o = Command::new(env!("CARGO_BIN_EXE_aperture")).args(["bench", "--quick", "--no-opencv", "--sets", "nothing"]).env("XDG_CACHE_HOME", dir.path()).output().unwrap();
    assert_error(&o, &["--sets nothing", "synthetic-slant"]);

    // ARM instructions: a sweep's rows take them from a sweep counted under qemu/count
    // --marks (here its JSON made by hand), and the table shows them.
    let slant = |extra: &[&std::ffi::OsStr]| Command::new(env!("CARGO_BIN_EXE_aperture")).args(["bench", "--quick", "--no-opencv", "--repeat", "1", "--sets", "synthetic-slant"]).args(extra).env("XDG_CACHE_HOME", dir.path()).output().unwrap();
    let counted = dir.path().join("counted.json");
    let mut c = v.clone();
    for (i, r) in c["rows"].as_array_mut().unwrap().iter_mut().enumerate() {
        r["insns_per_frame"] = serde_json::json!(1e6 * (1 + i) as f64);
    }
    fs::write(&counted, c.to_string()).unwrap();
    let o = slant(&["--insns".as_ref(), counted.as_os_str()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    let fast = c["rows"].as_array().unwrap().iter().find(|r| r["set"] == "synthetic-slant" && r["config"] == "fast").unwrap()["insns_per_frame"].as_f64().unwrap();
    let summary: Vec<&str> = out.lines().skip_while(|l| !l.starts_with("across the sets")).collect();
    assert!(summary[1].contains("M insns") && summary[2].split_whitespace().any(|w| w == format!("{:.2}", fast / 1e6)), "{out}");
    // A JSON without counts (the host's own) is refused, and so is a count that cannot be.
    assert_error(&slant(&["--insns".as_ref(), json.as_os_str()]), &["--insns", "no ARM counts"]);
    let o = Command::new(env!("CARGO_BIN_EXE_aperture"))
        .args(["bench", "--quick", "--no-opencv", "--sets", "synthetic-slant"])
        .env("XDG_CACHE_HOME", dir.path())
        .env("APERTURE_INSN_MARKS", dir.path().join("marks"))
        .output()
        .unwrap();
    assert_error(&o, &["APERTURE_INSN_MARKS", "qemu/count --marks"]);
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
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--plane", "0,790,10,20"]), &["--plane region 0,790,10,20", "outside", "bottom edge"]);
    assert_usage(&render(chess, &["--focus", "970,440,90,160", "--bokeh", "heart"]), &["bokeh \"heart\"", "disc, hexagon, star"]);
    assert_usage(&render(chess, &["--focus", "970,440,90,160", "--aperture", "0"]), &["--aperture 0: the radius must be a number of pixels above 0"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--bokeh", garbage.to_str().unwrap()]), &["bokeh mask", "mask.png"]);
    assert_error(&render(chess, &["--focus", "970,440,90,160", "--aperture", "0.01"]), &["no registered frame inside the aperture", "24 registered"]);
    assert_error(&render(flat.to_str().unwrap(), &["--focus", "50,20,60,40"]), &["no frame registered", "too little texture", "choose a more detailed area"]);
    assert_usage(&render(chess, &["--focus", "970,440,90,160", "--focus-stack", "1"]), &["--focus-stack 1: a focus stack has 2 to 64 images"]);
    assert_usage(&render(chess, &["--focus", "970,440,90,160", "--focus-stack", "18446744073709551615"]), &["2 to 64"]);
    assert_usage(&render(chess, &["--focus", "970,440,90,160", "--focus-stack", "3", "--plane", "0,0,50,50"]), &["--plane with --focus-stack", "one or the other"]);
    assert_eq!(render(chess, &["--focus", "970,440,0,160"]).status.code(), Some(2));
    assert_usage(&aperture(&["bench", chess, "--focus", "970,440,90,160", "--repeat", "0"]), &["--repeat", "0 is not in 1.."]);
    assert!(!out.exists(), "an image was written");
}

#[test]
fn no_command_overwrites_the_capture() {
    let (session, sdir) = super::safety::textured();
    let focus = super::safety::focus().to_string();
    let s = session.dir().to_str().unwrap().to_owned();
    for kept in ["touch.log", "session.json.bad", "session.json.bad.1"] {
        fs::write(session.dir().join(kept), b"kept").unwrap();
    }
    let before = files(sdir.path());
    let out = tempfile::tempdir().unwrap();
    let o = |n: &str| out.path().join(n).to_str().unwrap().to_owned();
    let j = |n: &str| format!("{s}/{n}");
    let cases: Vec<Vec<String>> = vec![
        vec!["render".into(), s.clone(), "--out".into(), j("detail.png")],
        vec!["render".into(), s.clone(), "--out".into(), j("frames/0001.png")],
        vec!["render".into(), s.clone(), "--out".into(), o("a.png"), "--report".into(), j("session.json")],
        vec!["render".into(), s.clone(), "--out".into(), o("a.png"), "--blend-out".into(), o("a.png"), "--matte-out".into(), o("a.png")],
        vec!["render".into(), s.clone(), "--out".into(), o("d.png"), "--focus-stack".into(), "2".into(), "--blend-out".into(), o("d-01.png")],
        vec!["render".into(), s.clone(), "--out".into(), j("detail.png"), "--bokeh".into(), j("detail.png")],
        vec!["register".into(), s.clone(), "--json".into(), j("session.json")],
        vec!["register".into(), s.clone(), "--json".into(), j("session.json.bad.1")],
        vec!["render".into(), s.clone(), "--out".into(), o("a.png"), "--report".into(), j("touch.log")],
        vec!["demo".into(), "--session".into(), s.clone(), "--out".into(), j("detail.png")],
    ];
    for mut args in cases {
        args.extend(["--focus".into(), focus.clone()]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_error(&aperture(&args), &["is the same file as"]);
        assert_eq!(files(sdir.path()), before, "{args:?}: the session is unchanged");
        assert!(fs::read_dir(out.path()).unwrap().next().is_none(), "{args:?}: nothing written");
    }
    // New files where a repair would take them for a frame or the detail image.
    let cases: Vec<Vec<String>> = vec![
        vec!["render".into(), s.clone(), "--out".into(), j("frames/0099.png")],
        vec!["render".into(), s.clone(), "--out".into(), o("a.png"), "--blend-out".into(), j("frames/0007.png")],
        vec!["register".into(), s.clone(), "--json".into(), j("frames/report.json")],
        vec!["register".into(), s.clone(), "--json".into(), j("detail.ppm")],
        vec!["preview".into(), s.clone(), "--screen".into(), format!("png:{}", j("frames"))],
        vec!["preview".into(), s.clone(), "--screen".into(), format!("png:{}", j("frames/screens"))],
        vec!["capture".into(), "--camera".into(), format!("replay:{s}"), "--mode".into(), "stream".into(), "--touch".into(), "none".into(), "--out".into(), o("c"), "--screen".into(), format!("png:{}", j("frames"))],
    ];
    for mut args in cases {
        if args[0] != "capture" {
            args.extend(["--focus".into(), focus.clone()]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = aperture(&args);
        let place = match () {
            _ if args.iter().any(|a| a.ends_with("detail.ppm")) => "detail image, which a repair takes for it: choose another name",
            _ => "frames folder, whose files a repair takes for frames: choose another name",
        };
        assert_error(&o, &[place]);
        assert_eq!(files(sdir.path()), before, "{args:?}: the session is unchanged");
        assert!(fs::read_dir(out.path()).unwrap().next().is_none(), "{args:?}: nothing written");
    }
}

#[test]
fn devices_fifos_and_stdout_are_written_straight() {
    let (session, _sdir) = super::safety::textured();
    let focus = super::safety::focus().to_string();
    let s = session.dir().to_str().unwrap();
    let o = aperture(&["register", s, "--focus", &focus, "--json", "-"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("stdout is the report alone");
    assert_eq!(v["frames"].as_array().map(Vec::len), Some(6));
    assert!(stderr(&o).contains("6 of 6 frames registered"));
    let o = aperture(&["register", s, "--focus", &focus, "--json", "/dev/null"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(std::os::unix::fs::FileTypeExt::is_char_device(&fs::metadata("/dev/null").unwrap().file_type()));
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("report");
    super::session::mkfifo(&fifo);
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || fs::read(fifo).unwrap())
    };
    let o = aperture(&["render", s, "--focus", &focus, "--out", dir.path().join("o.png").to_str().unwrap(), "--report", fifo.to_str().unwrap(), "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&reader.join().unwrap()).unwrap();
    assert_eq!(v["status"], "ok");
    assert!(std::os::unix::fs::FileTypeExt::is_fifo(&fs::metadata(&fifo).unwrap().file_type()));
    // A FIFO nobody reads blocks its writer; Ctrl-C still ends the render, its image in place.
    let out = dir.path().join("blocked.png");
    let mut child = Command::new(env!("CARGO_BIN_EXE_aperture")).args(["render", s, "--focus", &focus, "--out", out.to_str().unwrap(), "--report", fifo.to_str().unwrap(), "--quiet"]).stdout(Stdio::null()).stderr(Stdio::null()).spawn().unwrap();
    let t0 = Instant::now();
    while !out.exists() && t0.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(out.exists(), "the image is in place before the report is written");
    std::thread::sleep(Duration::from_millis(200));
    signal(&child, libc::SIGINT);
    let t0 = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if t0.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            panic!("SIGINT did not end a render blocked on a FIFO");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130));
    assert!(rio::load_rgb(&out).is_ok());
}

#[test]
fn incomplete_sessions_are_refused_unless_allowed_and_failures_still_report() {
    let dir = tempfile::tempdir().unwrap();
    let scene = painted_aperture::synthetic::Scene::new(7, (240, 160), 2, &[(0.03, 6)]);
    let s = dir.path().join("s");
    let mut w = painted_aperture::session::SessionWriter::create(&s, painted_aperture::session::Mode::Stream, Default::default(), &scene.detail(), None).unwrap();
    for i in 0..3 {
        w.add_frame(&scene.frame(i), Default::default()).unwrap();
    }
    drop(w); // a capture that stopped: incomplete, kept
    let focus = super::safety::focus().to_string();
    let out = dir.path().join("o.png");
    let args = ["render", s.to_str().unwrap(), "--focus", &focus, "--out", out.to_str().unwrap(), "--quiet"];
    assert_error(&aperture(&args), &["incomplete", "--allow-incomplete"]);
    let o = aperture(&[&args[..], &["--allow-incomplete"]].concat());
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).lines().next().unwrap().starts_with("warning: ") && stderr(&o).contains("incomplete"), "{}", stderr(&o));
    // register: exit 1 when no frame registers, with the report written and the reason said.
    let flat = dir.path().join("flat");
    let mut w = painted_aperture::session::SessionWriter::create(&flat, painted_aperture::session::Mode::Spots, Default::default(), &Rgb::from_fn(200, 100, |_, _| [90; 3]), None).unwrap();
    for _ in 0..2 {
        w.add_frame(&Rgb::from_fn(100, 50, |_, _| [90; 3]), Default::default()).unwrap();
    }
    w.finish().unwrap();
    let json = dir.path().join("r.json");
    let o = aperture(&["register", flat.to_str().unwrap(), "--focus", "50,20,60,40", "--json", json.to_str().unwrap()]);
    assert_error(&o, &["no frame registered", "too little texture", "choose a more detailed area"]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(v["frames"][1]["reason"], "little_texture");
    // render --report: written though the render fails.
    let report = dir.path().join("render.json");
    let o = aperture(&["render", flat.to_str().unwrap(), "--focus", "50,20,60,40", "--out", out.to_str().unwrap(), "--report", report.to_str().unwrap(), "--quiet"]);
    assert_error(&o, &["too little texture"]);
    let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!((v["status"].as_str(), v["frames"].as_array().map(Vec::len)), (Some("failed"), Some(2)));
    // Refused before the work (a region outside the picture, a missing bokeh mask): reported
    // too, but never over a session file.
    for (extra, says) in [(&["--focus", "190,20,60,40"][..], "outside"), (&["--focus", "50,20,60,40", "--bokeh", "nosuch.png"], "nosuch.png")] {
        fs::remove_file(&report).unwrap();
        let o = aperture(&[&["render", flat.to_str().unwrap(), "--out", out.to_str().unwrap(), "--report", report.to_str().unwrap()], extra].concat());
        assert_error(&o, &[says]);
        let v: serde_json::Value = serde_json::from_str(&fs::read_to_string(&report).unwrap()).unwrap();
        assert!(v["status"] == "failed" && v["error"].as_str().unwrap().contains(says), "{v}");
    }
    let index = flat.join("session.json");
    let before = fs::read(&index).unwrap();
    assert_error(&aperture(&["render", flat.to_str().unwrap(), "--focus", "190,20,60,40", "--out", out.to_str().unwrap(), "--report", index.to_str().unwrap()]), &["outside"]);
    assert_eq!(fs::read(&index).unwrap(), before);
}

#[test]
fn a_preview_too_small_to_register_says_so_in_the_users_region() {
    let chess = data("chess");
    let tmp = tempfile::tempdir().unwrap();
    let screen = |size: &str| format!("png:{}:{size}", tmp.path().join(size).display());
    // The pawn, which renders: at 160x120 the preview's frames are 80x46.
    let o = aperture(&["preview", chess.to_str().unwrap(), "--focus", "970,440,90,160", "--screen", &screen("160x120")]);
    assert_error(&o, &["preview: no frame registered on the focus region 970,440,90,160 at the preview's size (frames of 80x46 for the 160x120 screen)", "choose another area or a larger screen"]);
    assert!(!stderr(&o).contains("--preset"), "preview has no --preset");
    let o = aperture(&["preview", chess.to_str().unwrap(), "--focus", "970,440,90,160", "--screen", &screen("1x8192")]);
    assert_error(&o, &["preview: the 1x8192 screen is too small to preview the focus region 970,440,90,160"]);
    // Where the preview keeps the frames whole, neither a larger screen nor a render helps:
    // only another area is advised.
    let o = aperture(&["preview", chess.to_str().unwrap(), "--focus", "1300,0,100,100", "--screen", &screen("800x480")]);
    assert_error(&o, &["preview: no frame registered on the focus region 1300,0,100,100: the region has too little texture: choose another area"]);
    assert!(!stderr(&o).contains("screen") && !stderr(&o).contains("aperture render"), "{}", stderr(&o));
    // A picture shown whole keeps its frames at half its size on any screen: the render is
    // the way, not the largest screen there is.
    let tiny = tmp.path().join("tiny");
    let noise = |k: usize| Rgb::from_fn(8, 8, |x, y| [((x * 37 + y * 91 + k * 13) % 251) as u8; 3]);
    let mut w = painted_aperture::session::SessionWriter::create(&tiny, painted_aperture::session::Mode::Import, Default::default(), &noise(0), None).unwrap();
    for k in 1..4 {
        w.add_frame(&noise(k), Default::default()).unwrap();
    }
    w.finish().unwrap();
    let o = aperture(&["preview", tiny.to_str().unwrap(), "--focus", "0,0,8,8", "--screen", &screen("8192x8192")]);
    assert_error(&o, &["preview: the focus region 0,0,8,8 cannot register at the preview's size (frames of 4x4): `aperture render` registers the full frames"]);
}

#[test]
fn import_says_what_it_skipped_and_demo_needs_a_focus_for_another_session() {
    let src = tempfile::tempdir().unwrap();
    for i in 0..3 {
        rio::save(&Rgb::from_fn(30, 20, |x, y| [(x * 8) as u8, (y * 12) as u8, i]), &src.path().join(format!("{i}.png"))).unwrap();
    }
    fs::write(src.path().join("notes.txt"), "").unwrap();
    super::session::mkfifo(&src.path().join("pipe.png"));
    let out = tempfile::tempdir().unwrap();
    let s = out.path().join("s");
    let o = aperture(&["import", src.path().to_str().unwrap(), "--out", s.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(err.lines().any(|l| l.starts_with("skipped ") && l.contains("notes.txt: not an image type")), "{err}");
    assert!(err.lines().any(|l| l.contains("pipe.png: a named pipe (FIFO)")), "{err}");
    // Into the photo folder itself: refused, nothing written there.
    let before = files(src.path());
    assert_error(&aperture(&["import", src.path().to_str().unwrap(), "--out", src.path().to_str().unwrap()]), &["--out", "the folder to import"]);
    assert_eq!(files(src.path()), before);
    let o = aperture(&["demo", "--session", s.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--focus"), "{}", stderr(&o));
}

#[test]
fn cameras_prints_plain_text() {
    let o = aperture(&["cameras"]);
    let all = [o.stdout.as_slice(), o.stderr.as_slice()].concat();
    assert!(!all.contains(&0x1b), "no terminal colour codes: {}", String::from_utf8_lossy(&all));
}
