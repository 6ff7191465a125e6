//! The real camera through libcamera, on the emulated device (feature `device-test`):
//!
//! - `qemu/device-run --tests device_camera::vimc` (vimc loaded): the still at the largest size
//!   the still stream offers, viewfinder frames at the size the camera adjusted 640x480 to,
//!   not blank once converted, in order; a second process gets "busy"; dropping the source
//!   releases the camera.
//! - `qemu/device-run --no-vimc --tests device_camera::no_camera`: "no camera found", quickly.
//!
//! The tests of one run share the camera, so each holds `CAMERA` while it uses it.

use std::io::{BufRead, BufReader, Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::Instant;

use libcamera::stream::StreamRole;
use painted_aperture::capture::{open, with_manager, CameraSpec, ErrorKind, Frame, FrameSource, Pace};

static CAMERA: Mutex<()> = Mutex::new(());

fn camera() -> MutexGuard<'static, ()> {
    CAMERA.lock().unwrap_or_else(|p| p.into_inner())
}

fn first() -> CameraSpec {
    "libcamera".parse().unwrap()
}

fn source() -> Box<dyn FrameSource> {
    open(&first(), Pace::Recorded).unwrap_or_else(|e| panic!("a camera (is vimc loaded?): {e}"))
}

/// The largest size any format of the first camera's still stream offers, and what
/// libcamera makes of it when asked for it (vimc offers up to 4096x2160 and adjusts the
/// width to its scaler's steps), asked of libcamera directly.
fn largest_still() -> ((usize, usize), (usize, usize)) {
    with_manager(|m| {
        let cams = m.cameras();
        let cam = cams.get(0).expect("a camera");
        let mut cfg = cam.generate_configuration(&[StreamRole::StillCapture]).expect("a still configuration");
        let offered = {
            let sc = cfg.get(0).expect("one stream");
            let formats = sc.formats();
            let pixel_formats = formats.pixel_formats();
            let sizes = pixel_formats.into_iter().flat_map(|f| formats.sizes(f).into_iter().chain([formats.range(f).max]));
            sizes.max_by_key(|s| s.width as u64 * s.height as u64).expect("sizes")
        };
        cfg.get_mut(0).unwrap().set_size(offered);
        assert!(!cfg.validate().is_invalid(), "the largest size offered is refused");
        let got = cfg.get(0).unwrap().get_size();
        ((offered.width as usize, offered.height as usize), (got.width as usize, got.height as usize))
    })
    .expect("libcamera starts")
}

/// Grey spread of a converted frame: a test pattern has bars from black to white.
fn spread(f: &Frame) -> u8 {
    let g = f.to_gray().expect("the frame converts");
    let (lo, hi) = g.as_slice().iter().fold((255, 0), |(lo, hi), &v| (lo.min(v), hi.max(v)));
    hi - lo
}

#[test]
fn vimc_still_at_the_largest_size_then_viewfinder_frames() {
    let _c = camera();
    let ((ow, oh), (lw, lh)) = largest_still();
    assert!(lw * lh * 100 >= ow * oh * 99, "{lw}x{lh} is not near the largest offered, {ow}x{oh}");
    let mut src = source();
    let still = src.still().unwrap();
    assert_eq!((still.width, still.height), (lw, lh), "the still at the largest size the camera gives");
    assert_eq!(still.t_ms, 0);
    assert!(spread(&still) > 100, "the still is not blank");
    let rgb = still.to_rgb().unwrap();
    assert_eq!((rgb.width(), rgb.height()), (lw, lh));

    let (w, h) = src.start_viewfinder().unwrap();
    eprintln!("still {lw}x{lh} {:?}, viewfinder {w}x{h}", still.format);
    // vimc's scaler cannot do 640 wide and gives 636: near 640x480, not necessarily it.
    assert!(w.abs_diff(640) <= 16 && h.abs_diff(480) <= 16, "640x480 or the nearest: {w}x{h}");
    let mut last: Option<(u64, u64)> = None;
    for _ in 0..8 {
        let f = src.next_frame().unwrap().expect("the camera keeps delivering");
        assert_eq!((f.width, f.height), (w, h));
        assert!(f.planes[0].stride >= w * f.format.bytes_per_pixel(), "stride {} for {w} pixels", f.planes[0].stride);
        assert!(spread(&f) > 100, "frame {} is not blank", f.sequence);
        let rgb = f.to_rgb().unwrap();
        assert_eq!((rgb.width(), rgb.height()), (w, h));
        if let Some((seq, t)) = last {
            assert!(f.sequence > seq && f.t_ms >= t, "frames in order: {seq}/{t} then {}/{}", f.sequence, f.t_ms);
        }
        last = Some((f.sequence, f.t_ms));
    }
    let d = src.describe();
    assert_eq!(d["viewfinder"]["width"].as_u64(), Some(w as u64));
    assert_eq!(d["still"]["width"].as_u64(), Some(lw as u64));
}

#[test]
fn vimc_dropping_the_source_releases_the_camera() {
    let _c = camera();
    for _ in 0..2 {
        let mut src = source();
        src.start_viewfinder().unwrap();
        assert!(src.next_frame().unwrap().is_some());
        // Dropped while streaming: stopped and released, so the next open acquires it.
    }
}

/// Env var that makes `hold_camera` hold the camera (it is run only as a child of the busy test).
const HOLD: &str = "APERTURE_TEST_HOLD_CAMERA";
/// What the child prints once it holds the camera.
const HOLDING: &str = "@@holding the camera";

#[test]
fn vimc_a_second_process_gets_busy() {
    let _c = camera();
    let mut child = Command::new(std::env::current_exe().unwrap())
        .args(["--exact", "it::device_camera::hold_camera", "--ignored", "--nocapture", "--test-threads=1"])
        .env(HOLD, "1")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .expect("the test binary runs itself");
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    // libtest prints "test ... " before the test's own output, on the same line.
    while !line.contains(HOLDING) {
        line.clear();
        assert!(out.read_line(&mut line).unwrap() > 0, "the child ended before holding the camera");
    }
    let e = open(&first(), Pace::Recorded).err().expect("the camera is held by the child");
    assert_eq!(e.kind(), ErrorKind::Busy, "{e}");
    assert!(e.to_string().contains("busy"), "{e}");
    drop(child.stdin.take()); // the child lets go
    let mut rest = String::new();
    out.read_to_string(&mut rest).unwrap();
    assert!(child.wait().unwrap().success(), "child: {rest}");
    drop(source()); // and the camera is free again
}

#[test]
#[ignore = "the child process of vimc_a_second_process_gets_busy"]
fn hold_camera() {
    if std::env::var_os(HOLD).is_none() {
        return;
    }
    let src = source();
    println!("{HOLDING}");
    std::io::stdout().flush().unwrap();
    let _ = std::io::stdin().read_to_end(&mut Vec::new());
    drop(src);
}

/// The camera going away mid-stream: vimc unbound from its driver (root in the device). One
/// error of kind `Fault`, then the stream has ended; the camera is bound again afterwards,
/// and registered for libcamera as the device's init does (what udev would record).
#[test]
fn vimc_unbound_mid_stream_ends_the_stream() {
    let _c = camera();
    let driver = Path::new("/sys/bus/platform/drivers/vimc");
    let mut src = source();
    src.start_viewfinder().unwrap();
    assert!(src.next_frame().unwrap().is_some());
    std::fs::write(driver.join("unbind"), "vimc.0").expect("unbind vimc");
    let start = Instant::now();
    // Frames already captured may still come; then the error.
    let e = loop {
        match src.next_frame() {
            Ok(Some(_)) => assert!(start.elapsed().as_secs() < 30, "frames keep coming from an unbound camera"),
            Ok(None) => panic!("the stream ended without an error"),
            Err(e) => break e,
        }
    };
    eprintln!("camera gone after {:?}: {e}", start.elapsed());
    assert_eq!(e.kind(), ErrorKind::Fault, "{e}");
    assert!(src.next_frame().unwrap().is_none(), "the stream has ended");
    drop(src);
    std::fs::write(driver.join("bind"), "vimc.0").expect("bind vimc again");
    let media = Path::new("/sys/bus/media/devices");
    while std::fs::read_dir(media).map_or(true, |mut d| d.next().is_none()) {
        assert!(start.elapsed().as_secs() < 60, "vimc's media device did not come back");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let usec = std::fs::read_to_string("/proc/uptime").unwrap().split('.').next().unwrap().parse::<u64>().unwrap() * 1_000_000;
    for class in ["/sys/bus/media/devices", "/sys/class/video4linux"] {
        for d in std::fs::read_dir(class).unwrap() {
            let dev = std::fs::read_to_string(d.unwrap().path().join("dev")).unwrap();
            std::fs::write(format!("/run/udev/data/c{}", dev.trim()), format!("I:{usec}\n")).unwrap();
        }
    }
    drop(source()); // the camera is back
}

#[test]
fn no_camera_found_without_a_camera() {
    let _c = camera();
    let start = Instant::now();
    let e = open(&first(), Pace::Recorded).err().expect("no camera (vimc unloaded: qemu/device-test runs this in its no-camera step)");
    assert_eq!(e.to_string(), "no camera found");
    assert!(start.elapsed().as_secs() < 10, "took {:?}", start.elapsed());
}
