//! What a careless or unlucky user meets (issue 14), in-process on both targets: outputs that
//! would overwrite the capture, checks that must come before the work, capped counts, and
//! registration failures told in the user's words. Tiny sessions keep the ARM run short.

use std::fs;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use painted_aperture::aperture::ApertureError;
use painted_aperture::fsio::{FsError, PathUse};
use painted_aperture::raster::Rgb;
use painted_aperture::register::{self, FailureKind, ModelChoice, Preset, Region, RegisterError, Settings};
use painted_aperture::render::{render_to_files, Outputs, RenderError, RenderSettings};
use painted_aperture::session::{FrameEntry, Mode, Session, SessionWriter};
use painted_aperture::synthetic::Scene;

use super::session::snapshot;

/// A small textured capture: 240x160 detail, six 120x80 frames.
fn scene() -> &'static Scene {
    static S: OnceLock<Scene> = OnceLock::new();
    S.get_or_init(|| Scene::new(7, (240, 160), 2, &[(0.03, 6)]))
}

/// `detail` and `frames` as a session in a new temporary folder.
pub fn session_of(detail: &Rgb, frames: &[Rgb]) -> (Session, tempfile::TempDir) {
    let dir = tempfile::tempdir().unwrap();
    let mut w = SessionWriter::create(dir.path(), Mode::Spots, Default::default(), detail, None).unwrap();
    for f in frames {
        w.add_frame(f, FrameEntry::default()).unwrap();
    }
    (w.finish().unwrap(), dir)
}

/// The scene's detail and frames, drawn once (under qemu-arm drawing costs more than the rest).
fn drawn() -> &'static (Rgb, Vec<Rgb>) {
    static D: OnceLock<(Rgb, Vec<Rgb>)> = OnceLock::new();
    D.get_or_init(|| {
        let s = scene();
        (s.detail(), (0..s.offsets.len()).map(|i| s.frame(i)).collect())
    })
}

/// The scene as a new session.
pub fn textured() -> (Session, tempfile::TempDir) {
    let (detail, frames) = drawn();
    session_of(detail, frames)
}

pub fn focus() -> Region {
    let [x, y, w, h] = scene().plane_region(1, 48, 32).expect("the box is visible");
    Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 }
}

fn settings(focus: Region) -> RenderSettings {
    RenderSettings::new(focus, Settings::preset(Preset::Fast, ModelChoice::Auto, 1))
}

/// Runs `render_to_files`, counting progress calls: 0 means it stopped before any work.
fn run(s: &Session, settings: &RenderSettings, inputs: &[PathUse], outputs: &Outputs) -> (Result<Vec<PathBuf>, RenderError>, usize) {
    let mut calls = 0;
    let mut written = Vec::new();
    let r = render_to_files(s, settings, inputs, outputs, &mut |_, _, _| calls += 1, &mut |p| written.push(p.to_owned()));
    (r.map(|_| written), calls)
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    v.sort();
    v
}

#[test]
fn outputs_never_overwrite_the_capture_the_mask_or_each_other() {
    let (s, dir) = textured();
    let out = tempfile::tempdir().unwrap();
    let o = |name: &str| out.path().join(name);
    let mask = o("mask.png");
    painted_aperture::raster::io::save(&Rgb::from_fn(8, 8, |_, _| [255; 3]), &mask).unwrap();
    let before = (snapshot(dir.path()), snapshot(out.path()));
    let image = |p: PathBuf| Outputs { image: p, ..Outputs::default() };
    let cases: Vec<(Outputs, Option<usize>, &str)> = vec![
        (image(dir.path().join("detail.png")), None, "the session's detail image"),
        (image(dir.path().join("frames/0001.png")), None, "frame 1 of the session"),
        (image(dir.path().join("frames/../frames/0003.png")), None, "frame 3 of the session"),
        (Outputs { report: Some(dir.path().join("session.json")), ..image(o("a.png")) }, None, "the session's index"),
        (Outputs { blend: Some(o("a.png")), ..image(o("a.png")) }, None, "--out"),
        (Outputs { blend: Some(o("a.png")), matte: Some(o("a.png")), ..image(o("b.png")) }, None, "--blend-out"),
        (Outputs { blend: Some(o("d-01.png")), ..image(o("d.png")) }, Some(2), "--out"),
        (image(mask.clone()), None, "the --bokeh mask"),
    ];
    for (outputs, stack, other) in cases {
        let settings = RenderSettings { focus_stack: stack, ..settings(focus()) };
        let (r, calls) = run(&s, &settings, &[PathUse::read("the --bokeh mask", &mask)], &outputs);
        let e = r.unwrap_err();
        assert!(matches!(e, RenderError::Paths(FsError::Alias { .. })) && e.to_string().contains(other), "{outputs:?}: {e}");
        assert_eq!(calls, 0, "refused before any work");
        assert_eq!((snapshot(dir.path()), snapshot(out.path())), before, "{outputs:?}: nothing changed");
    }
}

#[test]
fn everything_checkable_is_checked_before_the_work() {
    let (s, _dir) = textured();
    let out = tempfile::tempdir().unwrap();
    let o = |name: &str| out.path().join(name);
    let image = |p: PathBuf| Outputs { image: p, ..Outputs::default() };
    let long = format!("{}.png", "n".repeat(249)); // fits, but its stack names do not
    let cases: Vec<(RenderSettings, Outputs, &str)> = vec![
        (settings(focus()), image(o("missing/o.png")), "is not an existing folder"),
        (settings(focus()), Outputs { report: Some(o("missing/r.json")), ..image(o("o.png")) }, "missing"),
        (RenderSettings { focus_stack: Some(2), ..settings(focus()) }, image(o(&long)), "the file name is 256 bytes"),
        (settings(focus()), image(o("o.gif")), "--out "),
        (settings(focus()), Outputs { blend: Some(o("b.webp")), ..image(o("o.png")) }, "--blend-out "),
        (RenderSettings { focus_stack: Some(2), ..settings(focus()) }, image(o(".png")), "/.png: unknown image type (use .png, .jpg or .jpeg)"),
        (RenderSettings { focus_stack: Some(1), ..settings(focus()) }, image(o("o.png")), "--focus-stack 1: a focus stack has 2 to 64 images"),
        (RenderSettings { focus_stack: Some(65), ..settings(focus()) }, image(o("o.png")), "2 to 64"),
        (RenderSettings { focus_stack: Some(usize::MAX), ..settings(focus()) }, image(o("o.png")), "2 to 64"),
        (RenderSettings { planes: vec![focus(); 9], ..settings(focus()) }, image(o("o.png")), "9 --plane regions: at most 8"),
        (RenderSettings { aperture: painted_aperture::aperture::Aperture { radius: Some(0.0), ..Default::default() }, ..settings(focus()) }, image(o("o.png")), "--aperture 0: the radius must be"),
        (RenderSettings { aperture: painted_aperture::aperture::Aperture { radius: Some(f64::NAN), ..Default::default() }, ..settings(focus()) }, image(o("o.png")), "--aperture NaN"),
        (settings(Region { x: 200, y: 150, w: 60, h: 20 }), image(o("o.png")), "focus region 200,150,60,20 is outside the 240x160 detail image, past its right edge (x + w = 260 > 240) and its bottom edge (y + h = 170 > 160): the nearest region of that size that fits is 180,140,60,20"),
        // (The part inside, 40x10, is too small to register: not suggested.)
        (settings(Region { x: 200, y: 100, w: 60, h: 40 }), image(o("o.png")), "the largest region there that fits is 200,100,40,40"),
        (settings(Region { x: 300, y: 10, w: 60, h: 20 }), image(o("o.png")), "the nearest region of that size that fits is 180,10,60,20"),
        // Outside and too small: what is suggested registers.
        (settings(Region { x: 300, y: 10, w: 4, h: 4 }), image(o("o.png")), "the nearest region that fits and is large enough to register is 224,10,16,16"),
        (settings(Region { x: 236, y: 10, w: 8, h: 4 }), image(o("o.png")), "the nearest region that fits and is large enough to register is 224,10,16,16"),
        (RenderSettings { planes: vec![Region { x: 0, y: 150, w: 20, h: 20 }], ..settings(focus()) }, image(o("o.png")), "--plane region 0,150,20,20 is outside"),
        (settings(Region { x: 10, y: 10, w: 2, h: 2 }), image(o("o.png")), "focus region 10,10,2,2 is too small to register: at least 16x16 detail pixels"),
    ];
    for (settings, outputs, needle) in cases {
        let (r, calls) = run(&s, &settings, &[], &outputs);
        let e = r.unwrap_err().to_string();
        assert!(e.contains(needle) && !e.contains('\n'), "{needle:?} not in {e}");
        assert_eq!(calls, 0, "{e}: refused before any work");
        assert!(names(out.path()).is_empty(), "{e}: nothing written");
    }
}

#[test]
fn a_focus_stack_appears_whole() {
    let (s, _dir) = textured();
    let out = tempfile::tempdir().unwrap();
    let outputs = Outputs { image: out.path().join("s.png"), report: Some(out.path().join("r.json")), ..Outputs::default() };
    let settings = RenderSettings { focus_stack: Some(3), ..settings(focus()) };
    let mut seen = Vec::new();
    let mut made = 0;
    render_to_files(&s, &settings, &[], &outputs, &mut |stage, _, _| {
        // While the images are made, none is in place yet (each waits in a temporary file).
        made += 1;
        assert!(names(out.path()).iter().all(|n| n.starts_with('.')), "{stage}: {:?}", names(out.path()));
    }, &mut |p| {
        // Announced once every output is in place.
        seen.push(p.file_name().unwrap().to_string_lossy().into_owned());
        assert_eq!(names(out.path()), ["r.json", "s-01.png", "s-02.png", "s-03.png"]);
    })
    .unwrap();
    assert!(made > 0);
    assert_eq!(seen, ["s-01.png", "s-02.png", "s-03.png"]);
}

/// The render's error on `s` and the report it wrote.
fn failed_render(s: &Session, focus: Region) -> (RenderError, serde_json::Value) {
    let out = tempfile::tempdir().unwrap();
    let outputs = Outputs { image: out.path().join("o.png"), report: Some(out.path().join("r.json")), ..Outputs::default() };
    let (r, _) = run(s, &settings(focus), &[], &outputs);
    let e = r.unwrap_err();
    assert!(!out.path().join("o.png").exists(), "{e}");
    let report = serde_json::from_slice(&fs::read(out.path().join("r.json")).expect("the report is written on failure")).unwrap();
    (e, report)
}

#[test]
fn a_report_is_written_whichever_output_fails() {
    // The blend and matte are written after the image: a full disk there failed the render
    // with no report, though --report promises one whenever the render fails.
    let (s, _dir) = textured();
    let out = tempfile::tempdir().unwrap();
    let full = out.path().join("full");
    fs::create_dir(&full).unwrap();
    let Some(_mounted) = super::capture::Tmpfs::mount(&full, 16 << 10) else {
        eprintln!("skipped: mounting a small tmpfs needs root");
        return;
    };
    // Filled to the last byte (writes of a page, then of a byte, until refused).
    {
        use std::io::Write;
        let mut filler = fs::File::create(full.join(".filler")).unwrap();
        for chunk in [4096, 1] {
            while filler.write_all(&vec![0; chunk]).is_ok() {}
        }
    }
    let report = out.path().join("r.json");
    for (blend, matte) in [(Some(full.join("b.png")), None), (None, Some(full.join("m.png")))] {
        let _ = fs::remove_file(&report);
        let outputs = Outputs { image: out.path().join("o.png"), blend, matte, report: Some(report.clone()) };
        let e = run(&s, &settings(focus()), &[], &outputs).0.unwrap_err().to_string();
        assert!(e.contains("full/") && e.contains("the disk is full"), "{e}");
        let v: serde_json::Value = serde_json::from_slice(&fs::read(&report).expect("the report is written")).unwrap();
        assert!(v["status"] == "failed" && v["error"].as_str().unwrap().contains("the disk is full"), "{v}");
        assert!(v["frames"].as_array().is_some_and(|f| !f.is_empty()), "the frames' registration is in it: {v}");
        assert!(!out.path().join("o.png").exists() && names(&full) == [".filler"], "no output appears alone");
    }
}

#[test]
fn registration_failures_say_why_and_what_to_do() {
    // A plain wall: nothing to register on.
    let (flat, _d) = session_of(&Rgb::from_fn(200, 100, |_, _| [90; 3]), &vec![Rgb::from_fn(100, 50, |_, _| [90; 3]); 3]);
    let (e, report) = failed_render(&flat, Region { x: 50, y: 20, w: 60, h: 40 });
    let m = e.to_string();
    assert!(matches!(e, RenderError::Register(RegisterError::NoneRegistered { kind: FailureKind::LittleTexture, count: 3, frames: 3, .. })), "{m}");
    assert!(m.contains("the region has too little texture") && m.contains("choose a more detailed area") && !m.contains("aperture"), "{m}");
    assert_eq!((report["status"].as_str(), report["frames"].as_array().map(Vec::len)), (Some("failed"), Some(3)));
    assert_eq!(report["frames"][0]["reason"], "little_texture");
    assert!(report["error"].as_str().unwrap().contains("too little texture"));
    // A detail from another scene, and a detail turned upside down.
    let (d, frames) = drawn();
    let other = Scene::new(99, (240, 160), 2, &[(0.03, 6)]).detail();
    let turned = Rgb::from_fn(240, 160, |x, y| d.pixel(239 - x, 159 - y));
    for detail in [other, turned] {
        let (s, _d) = session_of(&detail, frames);
        let (e, _) = failed_render(&s, focus());
        let m = e.to_string();
        assert!(matches!(e, RenderError::Register(RegisterError::NoneRegistered { kind: FailureKind::NoMatch | FailureKind::Repeats, .. })), "{m}");
        assert!(m.starts_with("no frame registered on the focus region") && (m.contains("belongs to these frames") || m.contains("distinctive")), "{m}");
    }
    // A --plane on a plain band, the focus on the box: refused, and said of the plane (it
    // was rendered as the detail itself, all of the picture in focus).
    let band = |img: &Rgb, from: usize| Rgb::from_fn(img.width(), img.height(), |x, y| if y >= from { [90; 3] } else { img.pixel(x, y) });
    let (s, _d) = session_of(&band(d, 140), &frames.iter().map(|f| band(f, 70)).collect::<Vec<_>>());
    assert!(focus().y + focus().h <= 140);
    let out = tempfile::tempdir().unwrap();
    let outputs = Outputs { image: out.path().join("o.png"), ..Outputs::default() };
    let plane = Region { x: 100, y: 142, w: 40, h: 16 };
    let e = run(&s, &RenderSettings { planes: vec![plane], ..settings(focus()) }, &[], &outputs).0.unwrap_err();
    assert!(e.to_string().starts_with("no frame registered on the --plane region 100,142,40,16: the region has too little texture"), "{e}");
    assert!(!out.path().join("o.png").exists());
    // `register` says the same through check_registered.
    let r = register::register(&flat, Region { x: 50, y: 20, w: 60, h: 40 }, &Settings::preset(Preset::Fast, ModelChoice::Auto, 1), |_, _| {}).unwrap();
    let e = register::check_registered(&r.frames, "focus region", r.focus).unwrap_err();
    assert!(e.to_string().contains("too little texture"), "{e}");
}

#[test]
fn an_aperture_too_small_for_any_frame_says_how_near_the_nearest_is() {
    let (s, _dir) = textured();
    let out = tempfile::tempdir().unwrap();
    let settings = RenderSettings { aperture: painted_aperture::aperture::Aperture { radius: Some(1e-300), ..Default::default() }, ..settings(focus()) };
    let (r, _) = run(&s, &settings, &[], &Outputs { image: out.path().join("o.png"), ..Outputs::default() });
    let e = r.unwrap_err();
    let m = e.to_string();
    assert!(matches!(e, RenderError::Aperture(ApertureError::Empty { registered: 6, .. })), "{m}");
    assert!(m.contains("radius 1.00e-300 px") && m.contains("use a larger --aperture") && m.len() < 160, "{m}");
}

#[test]
fn a_mask_that_is_a_fifo_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("mask.png");
    super::session::mkfifo(&fifo);
    let e = painted_aperture::aperture::Shape::parse(fifo.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.contains("bokeh mask") && e.contains("named pipe"), "{e}");
}
