//! Touch input in screen pixels. The capture loop reads events through [`Touch`]; every event
//! it uses is logged to `SESSION/touch.log` (`<t_ms> <down|move|up> <x> <y>`, one a line),
//! which `--touch replay:FILE` reads back, so a replayed capture is deterministic.
//!
//! [`open`] makes the source the command line names ([`TouchSpec`]):
//! - an evdev touchscreen ([`EvdevTouch`] over [`DeviceEvents`]), found automatically or
//!   named: the kernel's events go through one decoder (multi-touch protocol B or
//!   single-touch, one finger followed) and one [`Mapping`] (absinfo ranges onto the screen,
//!   then the panel's [`Rotation`]). The in-memory twin ([`ScriptedEvents`]) feeds the same
//!   decoder with `evdev::InputEvent`s built in a test, so only the event source differs;
//! - a replayed log ([`ReplayTouch`]);
//! - none ([`NoTouch`]), for STREAM without a touchscreen.
//!
//! Every event is stamped on the capture clock, milliseconds since the `Instant` the caller
//! passes as the capture's start. A live device's events carry the kernel's own time (the
//! monotonic clock, so the time the finger moved, not the time it was read) capped at the
//! `now_ms` the caller polls with: `poll(now_ms)` never returns an event later than `now_ms`,
//! which is what a replay of the log returns for the same `now_ms`.

mod decode;
mod device;
mod log;
mod map;
mod source;

pub use decode::{Contact, DeviceAxes, Protocol, Snapshot, MAX_SLOTS};
pub use device::{DeviceEvents, INPUT_DIR};
pub use log::{parse_log, read_log, LogFault, ReplayTouch, TouchLog, MAX_LOG_BYTES};
pub use map::{AbsRange, Mapping, Rotation, MAX_SCREEN_SIDE};
pub use source::{EvdevTouch, EventSource, ScriptedEvents};

use std::fmt;
use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::{Duration, Instant};

/// What a touch event says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TouchKind {
    /// A finger landed.
    Down,
    /// The finger moved while down.
    Move,
    /// The finger lifted.
    Up,
}

impl TouchKind {
    /// The word `touch.log` uses: `down`, `move` or `up`.
    pub fn as_str(self) -> &'static str {
        match self {
            TouchKind::Down => "down",
            TouchKind::Move => "move",
            TouchKind::Up => "up",
        }
    }
}

impl fmt::Display for TouchKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// One touch event, in screen pixels after rotation, on the capture's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TouchEvent {
    /// Milliseconds since the capture started.
    pub t_ms: u64,
    /// Down, move or up.
    pub kind: TouchKind,
    /// Screen column (0 = left).
    pub x: i32,
    /// Screen row (0 = top).
    pub y: i32,
}

/// A source of touch events: a real touchscreen, a replayed log, or none.
pub trait Touch {
    /// Every event up to `now_ms` on the capture clock, without blocking. A live device
    /// returns what it has pending (stamped with the kernel's time, capped at `now_ms`); a
    /// replayed log returns the logged events with `t_ms <= now_ms`.
    fn poll(&mut self, now_ms: u64) -> Result<Vec<TouchEvent>, TouchError>;
    /// The next event, waiting at most `timeout_ms` for a live device. A replayed log returns
    /// its next event at once, whatever its time (its `t_ms` advances the clock); `None` when
    /// the wait timed out or the log ended.
    fn wait(&mut self, timeout_ms: u64) -> Result<Option<TouchEvent>, TouchError>;
    /// What the events come from, for the user (`/dev/input/event2 "QEMU Virtio Tablet"
    /// (single-touch, ...)`, `replay of S/touch.log (12 events)`, `none`).
    fn describe(&self) -> String;
}

/// Where touch events come from, as `--touch` names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TouchSpec {
    /// `auto`: the first `/dev/input/event*` with touch axes, direct touchscreens first.
    Auto,
    /// A device node, for example `/dev/input/event2`.
    Device(PathBuf),
    /// `none`: no events ever.
    None,
    /// `replay:FILE`: the events of a `touch.log`.
    Replay(PathBuf),
}

impl FromStr for TouchSpec {
    type Err = TouchError;

    /// Parses `auto`, `none`, `replay:FILE` or a device path (anything else not empty).
    fn from_str(s: &str) -> Result<Self, TouchError> {
        match s {
            "auto" => Ok(TouchSpec::Auto),
            "none" => Ok(TouchSpec::None),
            "" | "replay:" => Err(TouchError::BadSpec { text: s.to_owned() }),
            _ => Ok(match s.strip_prefix("replay:") {
                Some(file) => TouchSpec::Replay(PathBuf::from(file)),
                None => TouchSpec::Device(PathBuf::from(s)),
            }),
        }
    }
}

impl TryFrom<&OsStr> for TouchSpec {
    type Error = TouchError;

    /// As [`FromStr`], keeping a path's bytes as given (a Linux file name need not be UTF-8).
    fn try_from(s: &OsStr) -> Result<Self, TouchError> {
        match s.to_str() {
            Some(s) => s.parse(),
            None => Ok(match s.as_bytes().strip_prefix(b"replay:") {
                Some(file) => TouchSpec::Replay(OsStr::from_bytes(file).into()),
                None => TouchSpec::Device(s.into()),
            }),
        }
    }
}

/// The touch source `spec` names, mapping onto a `screen` of (width, height) pixels with the
/// panel mounted at `rotate`, stamping on the clock that started at `start`. A replayed log
/// is already in screen pixels: `rotate` does not apply to it, and its points must lie on
/// `screen`.
///
/// # Errors
/// No touchscreen found (naming what was looked at), permission denied on the node, a device
/// that is not a touchscreen or reports an empty axis range, a log that cannot be read or has
/// a bad line (naming file and line).
pub fn open(
    spec: &TouchSpec,
    screen: (usize, usize),
    rotate: Rotation,
    start: Instant,
) -> Result<Box<dyn Touch + Send>, TouchError> {
    Ok(match spec {
        TouchSpec::Auto => Box::new(EvdevTouch::open_auto(screen, rotate, start)?),
        TouchSpec::Device(path) => Box::new(EvdevTouch::open(path, screen, rotate, start)?),
        TouchSpec::None => Box::new(NoTouch),
        TouchSpec::Replay(path) => Box::new(ReplayTouch::open(path, screen)?),
    })
}

/// No touchscreen: no events ever. `wait` sleeps its whole timeout, as a live device nobody
/// touches would.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoTouch;

impl Touch for NoTouch {
    fn poll(&mut self, _now_ms: u64) -> Result<Vec<TouchEvent>, TouchError> {
        Ok(Vec::new())
    }

    fn wait(&mut self, timeout_ms: u64) -> Result<Option<TouchEvent>, TouchError> {
        std::thread::sleep(Duration::from_millis(timeout_ms));
        Ok(None)
    }

    fn describe(&self) -> String {
        "none".to_owned()
    }
}

/// Errors of touch input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TouchError {
    /// `--touch auto` found no device with touch axes.
    #[error("no touchscreen found: {}", not_found_detail(dir, *scanned, denied))]
    NotFound {
        /// The folder searched (`/dev/input`).
        dir: PathBuf,
        /// Event devices opened and looked at.
        scanned: usize,
        /// Nodes that could not be opened for lack of permission.
        denied: Vec<PathBuf>,
    },
    /// The device node exists but may not be opened.
    #[error("touchscreen {path}: permission denied (run as a member of the `input` group, or as root)")]
    PermissionDenied {
        /// The node.
        path: PathBuf,
    },
    /// The device node could not be opened or queried.
    #[error("touchscreen {path}: {source}")]
    Open {
        /// The node.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Another program grabbed the device for itself: no event would reach the capture.
    #[error("touchscreen {path} is held by another program (it grabbed the device)")]
    Busy {
        /// The node.
        path: PathBuf,
    },
    /// The named node is not an evdev device (the evdev ioctls fail on it).
    #[error("{path} is not an evdev input device (touchscreens are /dev/input/eventN)")]
    NotInput {
        /// The node.
        path: PathBuf,
    },
    /// The named device has no touch axes.
    #[error(
        "{path} ({name}) is not a touchscreen: it has neither multi-touch slots (ABS_MT_SLOT, \
         ABS_MT_POSITION_X/Y, ABS_MT_TRACKING_ID) nor ABS_X/ABS_Y with BTN_TOUCH or BTN_LEFT"
    )]
    NotTouch {
        /// The node.
        path: PathBuf,
        /// The device's name.
        name: String,
    },
    /// A position axis whose absinfo range is empty: nothing to scale.
    #[error("touchscreen {device}: the {axis} axis has an empty range {min}..{max}")]
    EmptyRange {
        /// The device.
        device: String,
        /// `x` or `y`.
        axis: &'static str,
        /// absinfo minimum.
        min: i32,
        /// absinfo maximum.
        max: i32,
    },
    /// A screen size touch cannot map onto.
    #[error("screen size {width}x{height} cannot take touch input (each side 1 to {MAX_SCREEN_SIDE})")]
    BadScreen {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// The device went away (unplugged, driver unloaded): reads fail with ENODEV.
    #[error("touchscreen {path} disappeared")]
    Gone {
        /// The node.
        path: PathBuf,
    },
    /// Reading the device failed.
    #[error("touchscreen {path}: read failed: {source}")]
    Read {
        /// The node.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The touch log could not be written.
    #[error("touch log {path}: {source}")]
    LogWrite {
        /// The log.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The touch log could not be read.
    #[error("touch log {path}: {source}")]
    LogRead {
        /// The log.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A touch log to replay is not a regular file (a folder, a FIFO, a device).
    #[error("touch log {path}: not a regular file")]
    LogNotFile {
        /// The path.
        path: PathBuf,
    },
    /// A touch log larger than a capture writes.
    #[error("touch log {path}: larger than the {max} bytes a touch log may have")]
    LogTooBig {
        /// The log.
        path: PathBuf,
        /// The limit ([`MAX_LOG_BYTES`]).
        max: u64,
    },
    /// A line of a touch log is not `<t_ms> <down|move|up> <x> <y>`.
    #[error("touch log {path} line {line}: {fault}")]
    BadLog {
        /// The log.
        path: PathBuf,
        /// Line number, from 1.
        line: usize,
        /// What is wrong with it.
        fault: LogFault,
    },
    /// A `--touch` value that names nothing.
    #[error("--touch must be auto, a device path, none or replay:FILE, not `{text}`")]
    BadSpec {
        /// The value given.
        text: String,
    },
    /// A `--rotate` value other than 0, 90, 180, 270.
    #[error("--rotate must be 0, 90, 180 or 270 (degrees clockwise), not `{text}`")]
    BadRotation {
        /// The value given.
        text: String,
    },
}

fn not_found_detail(dir: &std::path::Path, scanned: usize, denied: &[PathBuf]) -> String {
    let mut s = if scanned == 0 && denied.is_empty() {
        format!("{} has no event devices", dir.display())
    } else {
        format!(
            "none of the {scanned} event devices readable in {} has touch axes (ABS_MT_SLOT with \
             ABS_MT_POSITION_X/Y, or ABS_X/ABS_Y with BTN_TOUCH or BTN_LEFT)",
            dir.display()
        )
    };
    if !denied.is_empty() {
        let names: Vec<String> = denied.iter().map(|p| p.display().to_string()).collect();
        s += &format!(
            "; permission denied on {} (join the `input` group, or run as root)",
            names.join(", ")
        );
    }
    // SPOTS needs the finger; only STREAM captures without one.
    s + "; name a device with --touch DEVICE, or capture without one with --mode stream --touch none"
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse() {
        assert_eq!("auto".parse::<TouchSpec>().unwrap(), TouchSpec::Auto);
        assert_eq!("none".parse::<TouchSpec>().unwrap(), TouchSpec::None);
        assert_eq!(
            "/dev/input/event3".parse::<TouchSpec>().unwrap(),
            TouchSpec::Device("/dev/input/event3".into())
        );
        assert_eq!(
            "replay:S/touch.log".parse::<TouchSpec>().unwrap(),
            TouchSpec::Replay("S/touch.log".into())
        );
        for bad in ["", "replay:"] {
            let e = bad.parse::<TouchSpec>().unwrap_err();
            assert_eq!(
                e.to_string(),
                format!("--touch must be auto, a device path, none or replay:FILE, not `{bad}`")
            );
        }
    }

    #[test]
    fn none_never_has_events() {
        let mut t = open(&TouchSpec::None, (800, 480), Rotation::R0, Instant::now()).unwrap();
        assert_eq!(t.poll(u64::MAX).unwrap(), []);
        let before = Instant::now();
        assert_eq!(t.wait(20).unwrap(), None);
        assert!(before.elapsed() >= Duration::from_millis(20));
        assert_eq!(t.describe(), "none");
    }

    #[test]
    fn not_found_says_what_was_looked_at() {
        let e = TouchError::NotFound { dir: "/dev/input".into(), scanned: 0, denied: vec![] };
        assert_eq!(
            e.to_string(),
            "no touchscreen found: /dev/input has no event devices; name a device with --touch \
             DEVICE, or capture without one with --mode stream --touch none"
        );
        let e = TouchError::NotFound {
            dir: "/dev/input".into(),
            scanned: 3,
            denied: vec!["/dev/input/event4".into(), "/dev/input/event7".into()],
        };
        let s = e.to_string();
        assert!(s.contains("none of the 3 event devices readable in /dev/input has touch axes"), "{s}");
        assert!(s.contains("permission denied on /dev/input/event4, /dev/input/event7"), "{s}");
    }
}
