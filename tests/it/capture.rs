//! Capture end to end on recorded frames: a replayed session as the camera, a touch log as
//! the touchscreen, the PNG screen. SPOTS takes one frame per spot, each at its spot, and
//! leaves a blurred frame's spot open; STREAM drops exactly the blurred frames; the screens
//! at chosen steps match golden images.

use std::fs;
use std::path::{Path, PathBuf};
use std::time::Instant;

use painted_aperture::capture::run::{capture, CaptureMode, Captured, Devices};
use painted_aperture::capture::spots::Layout;
use painted_aperture::capture::{Pace, ReplaySource};
use painted_aperture::platform::screen::PngScreen;
use painted_aperture::platform::touch::{ReplayTouch, Touch};
use painted_aperture::raster::{io as rio, Rgb};
use painted_aperture::register::Region;
use painted_aperture::session::{FrameEntry, Mode, SessionWriter};
use painted_aperture::synthetic::Scene;

use super::util::data;

/// The test screen: small, so its PNGs are cheap to write and to keep as goldens.
const SCREEN: (usize, usize) = (400, 240);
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
    let mut scene = Scene::new(21, (640, 480), 2, &[]);
    scene.offsets = offsets;
    let mut w = SessionWriter::create(dir, Mode::Stream, Default::default(), &scene.detail(), None).unwrap();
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
    capture(devices, mode, out).unwrap()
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

#[test]
fn spots_from_a_replayed_session_and_touch_log() {
    let tmp = tempfile::tempdir().unwrap();
    let (recording, screens, out) = (tmp.path().join("rec"), tmp.path().join("screens"), tmp.path().join("s"));
    let layout = Layout::new(SCREEN, 1);
    let (cx, cy) = layout.centre();
    // The finger lands on the centre spot before frame 1, then visits every spot, one frame
    // each; frame 4 (spot 3) is blurred, so the finger stays there for frame 5 too.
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
    // The pick: a tap on the box (the scene's plane 1), shown 1:1 at the screen's left edge
    // after the letterbox: the detail is 640x480 fitted into 400x240 (scale 1/2, x from 40).
    let scene = record(&recording, offsets, &[4]);
    let [bx, by, bw, bh] = scene.plane_region(1, 96, 96).expect("the box has room");
    let (tx, ty) = (40 + (bx + bw / 2) / 2, (by + bh / 2) / 2);
    log += &format!("{} down {tx} {ty}\n{} up {tx} {ty}\n", end + 500, end + 600);
    let log_path = tmp.path().join("touch.log");
    fs::write(&log_path, &log).unwrap();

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
    let want = Region { x: (bx + bw / 2) as u32 - 80, y: (by + bh / 2) as u32 - 80, w: 160, h: 160 };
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
