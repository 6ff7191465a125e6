//! The camera spec parser, the replay source (still, sizes, order, times, pacing, injected
//! faults, sessions that do not load) and, on a machine with no camera, libcamera's answer.

use std::path::Path;
use std::time::Instant;

use serde_json::Map;

use super::*;
use crate::session::{FrameEntry, Mode, SessionWriter};

#[test]
fn specs_parse_and_print() {
    let ok = [("libcamera", CameraSpec::Libcamera { index: 0 }), ("libcamera:0", CameraSpec::Libcamera { index: 0 }), ("libcamera:12", CameraSpec::Libcamera { index: 12 }), ("replay:some/session", CameraSpec::Replay { session: "some/session".into() }), ("replay:a:b", CameraSpec::Replay { session: "a:b".into() })];
    for (s, want) in ok {
        let spec: CameraSpec = s.parse().unwrap();
        assert_eq!(spec, want, "{s}");
        assert_eq!(spec.to_string().parse::<CameraSpec>().unwrap(), want, "{s} round trip");
    }
    for (s, why) in [("", "unknown camera"), ("usb", "unknown camera"), ("libcamera:", "camera number"), ("libcamera:x", "camera number"), ("libcamera:+1", "camera number"), ("libcamera:-1", "camera number"), ("libcamera:99999999999999999999999", "camera number"), ("replay:", "session folder"), ("Libcamera", "unknown camera")] {
        let e = s.parse::<CameraSpec>().unwrap_err();
        let msg = e.to_string();
        assert!(matches!(e, CaptureError::Spec { .. }) && msg.contains(why) && msg.contains(&format!("{s:?}")) && msg.contains("libcamera:N"), "{s:?}: {msg}");
    }
}

/// A session: a 12x8 detail, `n` frames of 6x4 each its own colour, with the given times.
fn session(dir: &Path, times: &[Option<u64>]) -> Rgb {
    let detail = Rgb::from_fn(12, 8, |x, y| [x as u8 * 20, y as u8 * 30, 7]);
    let mut w = SessionWriter::create(dir, Mode::Stream, Map::new(), &detail, None).unwrap();
    for (i, t) in times.iter().enumerate() {
        w.add_frame(&colour(i), FrameEntry { t_ms: *t, ..Default::default() }).unwrap();
    }
    w.finish().unwrap();
    detail
}

fn colour(i: usize) -> Rgb {
    Rgb::from_fn(6, 4, |x, y| [10 * i as u8, x as u8, y as u8])
}

#[test]
fn replay_gives_still_then_frames_in_order_with_recorded_times() {
    let dir = tempfile::tempdir().unwrap();
    let times = [Some(0), Some(40), Some(80), Some(200), Some(210)];
    let detail = session(dir.path(), &times);
    let mut src = open(&CameraSpec::Replay { session: dir.path().to_owned() }, Pace::Fast).unwrap();
    let still = src.still().unwrap();
    assert_eq!((still.format, still.width, still.height, still.t_ms), (PixelFormat::Bgr888, 12, 8, 0));
    // A real camera layout: one plane, memory R, G, B, stride three bytes a pixel.
    assert_eq!((still.planes.len(), still.planes[0].stride), (1, 36));
    assert_eq!(still.planes[0].data, detail.as_slice());
    assert_eq!(still.to_rgb().unwrap(), detail);
    assert_eq!(src.start_viewfinder().unwrap(), (6, 4));
    for (i, t) in times.iter().enumerate() {
        let f = src.next_frame().unwrap().expect("a frame");
        assert_eq!((f.sequence, Some(f.t_ms), f.width, f.height), (i as u64, *t, 6, 4));
        assert_eq!(f.to_rgb().unwrap(), colour(i), "frame {i}");
        assert_eq!(f.to_gray().unwrap(), colour(i).to_gray());
    }
    assert!(src.next_frame().unwrap().is_none());
    assert!(src.next_frame().unwrap().is_none(), "an ended replay stays ended");
    let d = src.describe();
    assert_eq!((d["camera"].as_str(), d["pace"].as_str()), (Some("replay"), Some("fast")));
}

#[test]
fn frames_without_times_come_at_30_fps() {
    let dir = tempfile::tempdir().unwrap();
    session(dir.path(), &[None; 4]);
    let mut src = ReplaySource::open(dir.path(), Pace::Fast).unwrap();
    src.start_viewfinder().unwrap();
    let t: Vec<u64> = std::iter::from_fn(|| src.next_frame().unwrap()).map(|f| f.t_ms).collect();
    assert_eq!(t, [0, 33, 67, 100]);
}

#[test]
fn recorded_pace_is_never_early() {
    let dir = tempfile::tempdir().unwrap();
    let times = [Some(5), Some(30), Some(31), Some(90)];
    session(dir.path(), &times);
    let mut src = ReplaySource::open(dir.path(), Pace::Recorded).unwrap();
    // The replay's clock starts inside `still`, so after `before`.
    let before = Instant::now();
    src.still().unwrap();
    src.start_viewfinder().unwrap();
    let mut last = 0;
    while let Some(f) = src.next_frame().unwrap() {
        assert!(f.t_ms >= last, "frames in order");
        last = f.t_ms;
        let elapsed = before.elapsed().as_millis() as u64;
        assert!(elapsed >= f.t_ms, "frame {} delivered at {elapsed} ms, before its {} ms", f.sequence, f.t_ms);
    }
    assert_eq!(last, 90);
}

#[test]
fn injected_faults_end_the_stream_after_the_frames_before_them() {
    let dir = tempfile::tempdir().unwrap();
    session(dir.path(), &[None; 5]);
    let fresh = || ReplaySource::open(dir.path(), Pace::Fast).unwrap();
    for k in [0, 2] {
        for mut src in [fresh().fail_request_at(k), fresh().disappear_at(k)] {
            src.still().unwrap();
            src.start_viewfinder().unwrap();
            for i in 0..k {
                assert_eq!(src.next_frame().unwrap().unwrap().sequence, i as u64);
            }
            let e = src.next_frame().unwrap_err();
            assert_eq!(e.kind(), ErrorKind::Fault, "{e}");
            let msg = e.to_string();
            match e {
                CaptureError::RequestFailed { sequence, status, .. } => assert_eq!((sequence, status), (k as u64, "failed")),
                CaptureError::Stopped { waited, .. } => assert_eq!(waited, STALL_TIMEOUT),
                other => panic!("unexpected {other:?}"),
            }
            assert!(msg.contains("capture stopped"), "{msg}");
            assert!(src.next_frame().unwrap().is_none(), "after a fault the source has ended");
        }
    }
}

#[test]
fn sessions_that_do_not_load_fail_at_open() {
    let dir = tempfile::tempdir().unwrap();
    let e = open(&CameraSpec::Replay { session: dir.path().join("missing") }, Pace::Fast).err().expect("no session there");
    assert!(matches!(e, CaptureError::Replay { .. }) && e.to_string().contains("session.json"), "{e}");
    // A session whose frame file went missing.
    session(dir.path(), &[None; 2]);
    std::fs::remove_file(dir.path().join("frames/0002.png")).unwrap();
    let e = ReplaySource::open(dir.path(), Pace::Fast).unwrap_err();
    assert!(e.to_string().contains("0002.png"), "{e}");
}

#[test]
fn calls_out_of_order_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    session(dir.path(), &[None]);
    let mut src = ReplaySource::open(dir.path(), Pace::Fast).unwrap();
    assert!(matches!(src.next_frame(), Err(CaptureError::Order { call: "next_frame", .. })));
    src.start_viewfinder().unwrap();
    assert!(matches!(src.still(), Err(CaptureError::Order { call: "still", .. })));
}

/// On a machine with no camera (build machines, qemu-arm): the one-line error, quickly, and
/// before anything is created (open has no path to create anything in).
#[cfg(all(feature = "libcamera", not(feature = "device-test")))]
#[test]
fn no_camera_is_found_quickly() {
    let start = Instant::now();
    let e = open(&"libcamera".parse().unwrap(), Pace::Recorded).err().expect("no camera on a build machine");
    assert_eq!((e.to_string().as_str(), e.kind()), ("no camera found", ErrorKind::NoCamera));
    assert!(start.elapsed().as_secs() < 10, "took {:?}", start.elapsed());
    let e = open(&"libcamera:3".parse().unwrap(), Pace::Recorded).err().expect("no camera");
    assert_eq!(e.kind(), ErrorKind::NoCamera);
}

#[cfg(not(feature = "libcamera"))]
#[test]
fn without_libcamera_open_says_so() {
    let e = open(&"libcamera".parse().unwrap(), Pace::Recorded).err().expect("no libcamera in this build");
    assert!(matches!(e, CaptureError::NotBuilt) && e.to_string().contains("libcamera"), "{e}");
}

#[test]
fn errors_and_specs_suit_clap_and_threads() {
    // clap's value parser takes FromStr errors that are Send + Sync; a capture loop may run a
    // source on its own thread.
    fn send_sync<T: Send + Sync + 'static>() {}
    fn send<T: Send>() {}
    send_sync::<CaptureError>();
    send_sync::<CameraSpec>();
    send::<Box<dyn FrameSource>>();
}
