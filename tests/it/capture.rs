//! Capture end to end on recorded frames: a replayed session as the camera, a touch log as
//! the touchscreen, the PNG screen. SPOTS takes one frame per spot, each at its spot, and
//! leaves a blurred frame's spot open; STREAM drops exactly the blurred frames; the screens
//! at chosen steps match golden images.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use painted_aperture::capture::run::{capture, CaptureMode, Captured, Devices, RunError};
use painted_aperture::capture::spots::Layout;
use painted_aperture::capture::{Pace, ReplaySource};
use painted_aperture::platform::screen::PngScreen;
use painted_aperture::platform::touch::{ReplayTouch, Touch};
use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::register::Region;
use painted_aperture::render::Reconstruct;
use painted_aperture::session::{FrameEntry, Mode, Session, SessionWriter};
use painted_aperture::synthetic::Scene;

use super::util::data;

/// The test screen (`png:DIR:400x240`): small, so its PNGs are cheap to write and to keep as goldens.
pub const SCREEN: (usize, usize) = (400, 240);
/// Frame spacing of the recording, ms (30 fps).
const FRAME_MS: u64 = 33;

/// Horizontal motion blur: the mean of 9 pixels along each row (clamped at the edges).
fn motion_blur(img: &Rgb) -> Rgb {
    Rgb::from_fn(img.width(), img.height(), |x, y| {
        let mut s = [0u32; 3];
        for k in 0..9 {
            let p = img.pixel((x + k).saturating_sub(4).min(img.width() - 1), y);
            (0..3).for_each(|c| s[c] += p[c] as u32);
        }
        s.map(|v| (v / 9) as u8)
    })
}

/// A recording: the scene's detail, then frame `i` at `i * FRAME_MS` with the camera at
/// `offsets[i]`, the frames in `blurred` smeared.
fn record(dir: &Path, offsets: Vec<[f64; 2]>, blurred: &[usize]) -> Scene {
    record_with(dir, offsets, blurred, |_| {})
}

/// [`record`], the detail changed by `edit` first.
fn record_with(dir: &Path, offsets: Vec<[f64; 2]>, blurred: &[usize], edit: impl FnOnce(&mut Rgb)) -> Scene {
    let mut scene = Scene::new(21, (640, 480), 2, &[]);
    scene.offsets = offsets;
    let mut detail = scene.detail();
    edit(&mut detail);
    let mut w = SessionWriter::create(dir, Mode::Stream, Default::default(), &detail, None).unwrap();
    for i in 0..scene.offsets.len() {
        let f = scene.frame(i);
        let f = if blurred.contains(&i) { motion_blur(&f) } else { f };
        w.add_frame(&f, FrameEntry { t_ms: Some(i as u64 * FRAME_MS), ..Default::default() }).unwrap();
    }
    w.finish().unwrap();
    scene
}

/// Camera offset (world units) of a touch displacement on the screen: the finger stays put in
/// space, so the touch point moves against the camera; the outer ring is 0.04 units out.
fn offset(dx: f32, dy: f32) -> [f64; 2] {
    let r = 0.3 * SCREEN.0.min(SCREEN.1) as f64;
    [-dx as f64 / r * 0.04, -dy as f64 / r * 0.04]
}

fn run(recording: &Path, log: Option<&Path>, mode: CaptureMode, out: &Path, screens: &Path) -> Captured {
    let devices = Devices {
        camera: Box::new(ReplaySource::open(recording, Pace::Fast).unwrap()),
        touch: log.map(|log| Box::new(ReplayTouch::open(log, SCREEN).unwrap()) as Box<dyn Touch>),
        screen: Box::new(PngScreen::new(screens, SCREEN.0, SCREEN.1).unwrap()),
        touch_start: Instant::now(),
        touch_replayed: true,
    };
    capture(devices, mode, out, Reconstruct::None).unwrap()
}

/// `actual` against the golden `tests/data/truth/capture/NAME` (`REGENERATE=1` rewrites it):
/// mean absolute difference under 1 grey level, and at most 0.5% of the values off by more
/// than 24 (the preview goes through floating-point registration, which may round otherwise
/// on another target).
fn golden(actual: &Path, name: &str) {
    let path = data("truth/capture").join(name);
    if std::env::var_os("REGENERATE").is_some() {
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        fs::copy(actual, &path).unwrap();
    }
    let (a, b) = (rio::load_rgb(actual).unwrap(), rio::load_rgb(&path).unwrap());
    assert_eq!((a.width(), a.height()), (b.width(), b.height()), "{name}");
    let d: Vec<u8> = a.as_slice().iter().zip(b.as_slice()).map(|(x, y)| x.abs_diff(*y)).collect();
    let mean = d.iter().map(|&v| v as f64).sum::<f64>() / d.len() as f64;
    let far = d.iter().filter(|&&v| v > 24).count() as f64 / d.len() as f64;
    assert!(mean < 1.0 && far <= 0.005, "{name}: mean difference {mean:.3}, {:.2}% far off (screen {})", far * 100.0, actual.display());
}

/// A SPOTS recording for one ring of spots and its touch log: the finger lands on the centre
/// spot before frame 1, then visits every spot, one frame each; frame 4 (spot 3) is blurred,
/// so the finger stays there for frame 5 too; then a tap on the box (the scene's plane 1).
pub struct SpotsFixture {
    /// The recorded session.
    pub recording: PathBuf,
    /// The touch log.
    pub log: PathBuf,
    /// Its text.
    pub log_text: String,
    /// The spots.
    pub layout: Layout,
    /// Where the tap lands, detail pixels.
    pub tapped: (usize, usize),
}

pub fn spots_fixture(dir: &Path) -> SpotsFixture {
    let layout = Layout::new(SCREEN, 1);
    let (cx, cy) = layout.centre();
    let mut path: Vec<usize> = (0..layout.len()).collect();
    path.insert(4, 3);
    let mut offsets = vec![[0.0, 0.0]];
    let mut log = format!("{} down {} {}\n", FRAME_MS / 2, cx.round(), cy.round());
    for (k, &spot) in path.iter().enumerate() {
        let p = layout.spot(spot);
        offsets.push(offset(p.x - cx, p.y - cy));
        if k > 0 {
            log += &format!("{} move {} {}\n", k as u64 * FRAME_MS + FRAME_MS / 2, p.x.round(), p.y.round());
        }
    }
    let end = offsets.len() as u64 * FRAME_MS;
    log += &format!("{end} up {} {}\n", cx.round(), cy.round());
    // The detail, 640x480, is shown fitted into 400x240: scale 1/2, from x = 40.
    let recording = dir.join("rec");
    let scene = record(&recording, offsets, &[4]);
    let [bx, by, bw, bh] = scene.plane_region(1, 96, 96).expect("the box has room");
    let tapped = (bx + bw / 2, by + bh / 2);
    let (tx, ty) = (40 + tapped.0 / 2, tapped.1 / 2);
    log += &format!("{} down {tx} {ty}\n{} up {tx} {ty}\n", end + 500, end + 600);
    let log_path = dir.join("touch.log");
    fs::write(&log_path, &log).unwrap();
    SpotsFixture { recording, log: log_path, log_text: log, layout, tapped }
}

#[test]
fn spots_from_a_replayed_session_and_touch_log() {
    let tmp = tempfile::tempdir().unwrap();
    let (screens, out) = (tmp.path().join("screens"), tmp.path().join("s"));
    let SpotsFixture { recording, log: log_path, log_text: log, layout, tapped } = spots_fixture(tmp.path());
    let c = run(&recording, Some(&log_path), CaptureMode::Spots { rings: 1 }, &out, &screens);
    let s = &c.session;
    assert!(s.is_complete());
    assert_eq!(s.len(), layout.len(), "one frame per spot");
    let mut seen = vec![false; layout.len()];
    for (i, f) in s.frames().iter().enumerate() {
        let spot = f.spot.expect("spot recorded") as usize;
        assert!(!seen[spot], "spot {spot} taken twice");
        seen[spot] = true;
        let [x, y] = f.touch.expect("touch recorded");
        let p = layout.spot(spot);
        assert!((x as f32 - p.x).hypot(y as f32 - p.y) <= layout.spot_radius(), "frame {i} at {x},{y}, outside spot {spot}");
        assert!(f.sharpness.is_some_and(|v| v > 0.0) && f.file.ends_with(".png"), "{f:?}");
        // Frame k of the recording is at k * 33 ms; the blurred one (4) was skipped.
        let source = (f.t_ms.unwrap() / FRAME_MS) as usize;
        assert_eq!(source, if i < 3 { i + 1 } else { i + 2 }, "frame {i} came from recording frame {source}");
    }
    assert_eq!(fs::read_to_string(out.join("touch.log")).unwrap(), log, "every touch used, logged as replayed");
    let want = Region { x: tapped.0 as u32 - 80, y: tapped.1 as u32 - 80, w: 160, h: 160 };
    assert!(c.focus.x.abs_diff(want.x) <= 2 && c.focus.y.abs_diff(want.y) <= 2 && c.focus.w == 160, "focus {:?}, tapped around {want:?}", c.focus);
    // One screen a frame (the recording has 1 + 8 frames), the pick, the preview.
    let shown: Vec<PathBuf> = (1..=11).map(|k| screens.join(format!("{k:04}.png"))).collect();
    assert!(shown.iter().all(|p| p.exists()) && !screens.join("0012.png").exists());
    golden(&shown[5], "spots-frame5.png");
    golden(&shown[10], "spots-preview.png");
}

#[test]
fn stream_drops_exactly_the_blurred_frames() {
    let tmp = tempfile::tempdir().unwrap();
    let (recording, screens, out) = (tmp.path().join("rec"), tmp.path().join("screens"), tmp.path().join("s"));
    // The camera circles: 16 frames on a ring, four of them smeared.
    let offsets: Vec<[f64; 2]> = (0..16).map(|k| {
        let a = std::f64::consts::TAU * k as f64 / 16.0;
        [0.03 * a.cos(), 0.03 * a.sin()]
    }).collect();
    let blurred = [3, 7, 8, 13];
    record(&recording, offsets, &blurred);
    let c = run(&recording, None, CaptureMode::Stream { frames: 1000 }, &out, &screens);
    let kept: Vec<usize> = c.session.frames().iter().map(|f| (f.t_ms.unwrap() / FRAME_MS) as usize).collect();
    let want: Vec<usize> = (0..16).filter(|i| !blurred.contains(i)).collect();
    assert_eq!(kept, want);
    assert!(c.session.is_complete() && c.session.frames().iter().all(|f| f.spot.is_none() && f.sharpness.is_some()));
}

#[test]
fn a_region_that_does_not_register_is_said_on_the_pick_screen_and_picked_again() {
    let tmp = tempfile::tempdir().unwrap();
    let (recording, screens, out) = (tmp.path().join("rec"), tmp.path().join("screens"), tmp.path().join("s"));
    // The detail's left quarter is a plain wall; the frames are the scene as it is.
    let offsets = (0..8).map(|k| {
        let a = std::f64::consts::TAU * k as f64 / 8.0;
        [0.03 * a.cos(), 0.03 * a.sin()]
    });
    let scene = record_with(&recording, offsets.collect(), &[], |d| {
        for y in 0..d.height() {
            d.row_mut(y)[..3 * 160].fill(120);
        }
    });
    // A tap on the wall, then one on the box (detail 640x480 fitted into 400x240 from x = 40).
    let [bx, by, bw, bh] = scene.plane_region(1, 96, 96).expect("the box has room");
    let (wall, boxed) = ((40 + 40, 120), (40 + (bx + bw / 2) / 2, (by + bh / 2) / 2));
    let log = tmp.path().join("touch.log");
    fs::write(&log, format!("1000 down {} {}
1100 up {} {}
1500 down {} {}
1600 up {} {}
", wall.0, wall.1, wall.0, wall.1, boxed.0, boxed.1, boxed.0, boxed.1)).unwrap();
    let c = run(&recording, Some(&log), CaptureMode::Stream { frames: 8 }, &out, &screens);
    assert!(c.session.is_complete() && c.session.len() == 8);
    let centre = (c.focus.x + c.focus.w / 2, c.focus.y + c.focus.h / 2);
    assert!(centre.0.abs_diff((bx + bw / 2) as u32) <= 2 && centre.1.abs_diff((by + bh / 2) as u32) <= 2, "focus {:?}", c.focus);
    // The screens: 8 viewfinders, the pick, the pick again with the reason, the preview.
    let shown: Vec<Rgb> = (1..=11).map(|i| rio::load_rgb(&screens.join(format!("{i:04}.png"))).unwrap()).collect();
    assert!(!screens.join("0012.png").exists(), "one screen too many");
    let (pick, again) = (&shown[8], &shown[9]);
    // The same detail, another caption (the top 20 rows hold it at this screen size).
    let rows = |img: &Rgb, r: std::ops::Range<usize>| r.flat_map(|y| img.row(y).to_vec()).collect::<Vec<u8>>();
    assert_eq!(rows(pick, 20..SCREEN.1), rows(again, 20..SCREEN.1), "the detail stays as it was");
    assert_ne!(rows(pick, 0..20), rows(again, 0..20), "the pick screen says why the region did not register");
    assert_ne!(shown[10], *again, "then the preview");
}

/// A recording of `n` sharp frames on a ring.
pub fn ring_recording(dir: &Path, n: usize) {
    let offsets = (0..n).map(|k| {
        let a = std::f64::consts::TAU * k as f64 / n as f64;
        [0.03 * a.cos(), 0.03 * a.sin()]
    });
    record(dir, offsets.collect(), &[]);
}

/// What a stopped capture left: its error line and the session, loaded as incomplete.
fn stopped(e: RunError, out: &Path) -> (String, Session) {
    let msg = e.to_string();
    assert!(matches!(e, RunError::Stopped { .. }) && !msg.contains('\n'), "{msg}");
    let s = Session::open(out, true).unwrap();
    assert!(!s.is_complete(), "a stopped capture is marked incomplete");
    (msg, s)
}

#[test]
fn camera_faults_stop_the_capture_and_keep_what_was_taken() {
    let tmp = tempfile::tempdir().unwrap();
    let recording = tmp.path().join("rec");
    ring_recording(&recording, 8);
    for (k, vanish) in [(3, false), (5, true)] {
        let out = tmp.path().join(format!("s{k}"));
        let camera = ReplaySource::open(&recording, Pace::Fast).unwrap();
        let camera = if vanish { camera.disappear_at(k) } else { camera.fail_request_at(k) };
        let devices = Devices {
            camera: Box::new(camera),
            touch: None,
            screen: Box::new(PngScreen::new(&tmp.path().join(format!("screens{k}")), SCREEN.0, SCREEN.1).unwrap()),
            touch_start: Instant::now(),
            touch_replayed: true,
        };
        let (msg, s) = stopped(capture(devices, CaptureMode::Stream { frames: 64 }, &out, Reconstruct::None).unwrap_err(), &out);
        assert!(msg.contains("capture stopped") && msg.contains(&format!("the {k} frames taken are kept")), "{msg}");
        assert_eq!(s.len(), k, "every frame before the fault");
        for i in 0..k {
            assert_eq!(s.load_frame(i).unwrap().width(), 320);
        }
    }
}

#[test]
fn a_touchscreen_that_disappears_stops_the_capture_and_keeps_the_frames() {
    use painted_aperture::platform::touch::{AbsRange, DeviceAxes, EvdevTouch, Protocol, Rotation, ScriptedEvents, Snapshot};
    let tmp = tempfile::tempdir().unwrap();
    let (recording, out) = (tmp.path().join("rec"), tmp.path().join("s"));
    ring_recording(&recording, 8);
    // A single-touch panel whose raw range is the screen's: a finger lands on the centre spot
    // before frame 1, and the device is gone after the batch of frame 3's time.
    let (cx, cy) = Layout::new(SCREEN, 1).centre();
    let ev = |t, c, v| evdev::InputEvent::new(t, c, v);
    let (key, abs, syn) = (evdev::EventType::KEY.0, evdev::EventType::ABSOLUTE.0, evdev::EventType::SYNCHRONIZATION.0);
    let down = [ev(key, evdev::KeyCode::BTN_TOUCH.0, 1), ev(abs, evdev::AbsoluteAxisCode::ABS_X.0, cx as i32), ev(abs, evdev::AbsoluteAxisCode::ABS_Y.0, cy as i32), ev(syn, 0, 0)];
    let script = ScriptedEvents::new(Snapshot::empty(1)).batch(10, &down).batch(90, &[ev(syn, 0, 0)]).then_gone("/dev/input/event7");
    let axes = DeviceAxes { protocol: Protocol::SingleTouch { button: evdev::KeyCode::BTN_TOUCH }, x: AbsRange { min: 0, max: SCREEN.0 as i32 - 1 }, y: AbsRange { min: 0, max: SCREEN.1 as i32 - 1 } };
    let touch = EvdevTouch::new(script, axes, SCREEN, Rotation::R0).unwrap();
    let devices = Devices {
        camera: Box::new(ReplaySource::open(&recording, Pace::Fast).unwrap()),
        touch: Some(Box::new(touch)),
        screen: Box::new(PngScreen::new(&tmp.path().join("screens"), SCREEN.0, SCREEN.1).unwrap()),
        touch_start: Instant::now(),
        touch_replayed: true,
    };
    let (msg, s) = stopped(capture(devices, CaptureMode::Spots { rings: 1 }, &out, Reconstruct::None).unwrap_err(), &out);
    assert!(msg.contains("/dev/input/event7") && msg.contains("disappeared"), "{msg}");
    assert_eq!(s.len(), 1, "the centre spot's frame, taken before the panel went");
    assert_eq!(s.frames()[0].spot, Some(0));
}

/// A small tmpfs mounted on a folder for the life of the value (root only: `None` elsewhere).
pub struct Tmpfs(PathBuf);

impl Tmpfs {
    pub fn mount(dir: &Path, bytes: usize) -> Option<Tmpfs> {
        Tmpfs::mount_with(dir, bytes, 0)
    }

    /// An empty tmpfs no file can be written to.
    pub fn mount_read_only(dir: &Path) -> Option<Tmpfs> {
        Tmpfs::mount_with(dir, 4096, libc::MS_RDONLY)
    }

    fn mount_with(dir: &Path, bytes: usize, flags: libc::c_ulong) -> Option<Tmpfs> {
        use std::ffi::CString;
        let (target, opts) = (CString::new(dir.to_str()?).ok()?, CString::new(format!("size={bytes}")).ok()?);
        // SAFETY: every pointer is a NUL-terminated string that outlives the call.
        let rc = unsafe { libc::mount(c"tmpfs".as_ptr(), target.as_ptr(), c"tmpfs".as_ptr(), flags, opts.as_ptr().cast()) };
        (rc == 0).then(|| Tmpfs(dir.to_owned()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let target = std::ffi::CString::new(self.0.to_str().unwrap()).unwrap();
        // SAFETY: as in `mount`.
        unsafe { libc::umount2(target.as_ptr(), libc::MNT_DETACH) };
    }
}

#[test]
fn a_full_disk_stops_the_capture_and_keeps_the_frames_taken() {
    let tmp = tempfile::tempdir().unwrap();
    let recording = tmp.path().join("rec");
    ring_recording(&recording, 16);
    // Room for the raw detail (640x480, 0.9 MB) and a few raw frames (320x240, 0.23 MB each).
    let disk = tmp.path().join("disk");
    fs::create_dir(&disk).unwrap();
    let Some(_mounted) = Tmpfs::mount(&disk, 2 << 20) else {
        eprintln!("skipped: mounting a small tmpfs needs root");
        return;
    };
    let out = disk.join("s");
    let devices = Devices {
        camera: Box::new(ReplaySource::open(&recording, Pace::Fast).unwrap()),
        touch: None,
        screen: Box::new(PngScreen::new(&tmp.path().join("screens"), SCREEN.0, SCREEN.1).unwrap()),
        touch_start: Instant::now(),
        touch_replayed: true,
    };
    let e = capture(devices, CaptureMode::Stream { frames: 16 }, &out, Reconstruct::None).unwrap_err();
    let (msg, s) = stopped(e, &out);
    assert!(msg.contains("disk is full") && msg.contains(&format!("the {} frames taken are kept", s.len())), "{msg} ({} frames load)", s.len());
    assert!((1..16).contains(&s.len()), "{} frames kept", s.len());
    for i in 0..s.len() {
        s.load_frame(i).unwrap();
    }
    let hidden = fs::read_dir(out.join("frames")).unwrap().filter(|e| e.as_ref().unwrap().file_name().to_string_lossy().starts_with('.')).count();
    assert_eq!(hidden, 0, "no partial temporary file is left to fill the disk");
}
