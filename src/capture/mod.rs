//! Frame sources: the camera through libcamera, or a recorded session replayed. A source gives
//! the detail still first, then viewfinder frames, each in the camera's own pixel format (the
//! UI draws it straight from that; the session and registration convert it through
//! [`crate::raster::format`], or [`Frame::to_rgb`] / [`Frame::to_gray`]).
//!
//! [`open`] is the one constructor: it takes a [`CameraSpec`] (`libcamera`, `libcamera:N`,
//! `replay:SESSION`) and fails before anything is created on disk when there is no camera or
//! it is busy, so a caller makes its session folder only once a source is open.
//!
//! Faults end a source cleanly: a request that completes with an error or is cancelled
//! mid-stream, or a camera that stops delivering (libcamera 0.0.3 has no hotplug signal, so
//! going away is seen as no frame within [`STALL_TIMEOUT`]), give one error
//! ([`ErrorKind::Fault`]); the frames delivered before it are the caller's to keep, and later
//! calls return `Ok(None)`. The replay source injects both faults on demand for tests, with
//! the same errors. The cargo feature `libcamera` chooses the real backend; this is the one
//! place that cfg is read.

#[cfg(feature = "libcamera")]
#[path = "libcamera.rs"]
mod backend;
#[cfg(not(feature = "libcamera"))]
#[path = "no_libcamera.rs"]
mod backend;
mod replay;

pub mod run;
pub mod sharpness;
pub mod spots;
pub mod stream;

pub use backend::list_cameras;
#[cfg(feature = "libcamera")]
pub use backend::{with_manager, LibcameraSource, MANAGER_WAIT};
pub use replay::ReplaySource;

use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

use crate::raster::{format, Gray, PixelFormat, RasterError, Rgb};
use crate::session::SessionError;

/// How long a running camera may deliver nothing before it counts as gone (a frame takes
/// 33 ms at 30 fps; vimc under full emulation gives a 1920x1080 still in about 300 ms).
pub const STALL_TIMEOUT: Duration = Duration::from_secs(3);

/// Errors of the capture subsystem.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CaptureError {
    /// libcamera's camera manager did not start.
    #[error("libcamera: camera manager failed to start: {source}")]
    Manager {
        /// What libcamera reported.
        #[source]
        source: std::io::Error,
    },
    /// Another camera manager of this process stayed alive (libcamera allows one at a time).
    #[error("libcamera: another camera of this process is still open (one camera manager at a time)")]
    ManagerInUse,
    /// This binary was built without the `libcamera` feature.
    #[error("this build has no libcamera support (rebuild with the default feature `libcamera`)")]
    NotBuilt,
    /// libcamera sees no camera at all.
    #[error("no camera found")]
    NoCamera,
    /// `libcamera:N` names a camera past the end of the list.
    #[error("libcamera:{index}: no such camera (libcamera sees {count}, numbered from 0)")]
    NoSuchCamera {
        /// The index asked for.
        index: usize,
        /// How many cameras there are.
        count: usize,
    },
    /// Another process holds the camera.
    #[error("camera {id}: busy (another process is using it)")]
    Busy {
        /// libcamera's camera id.
        id: String,
    },
    /// A libcamera call failed.
    #[error("camera {id}: {op} failed: {source}")]
    Camera {
        /// libcamera's camera id.
        id: String,
        /// What was being done (`acquire`, `configure still`, `start viewfinder` ...).
        op: &'static str,
        /// The OS error libcamera returned.
        #[source]
        source: std::io::Error,
    },
    /// The camera refused or has no configuration for a stream.
    #[error("camera {id}: {stream} stream: {reason}")]
    Configuration {
        /// libcamera's camera id.
        id: String,
        /// `still` or `viewfinder`.
        stream: &'static str,
        /// What is wrong.
        reason: &'static str,
    },
    /// A stream offers no pixel format this build converts.
    #[error("camera {id}: {stream} stream: no pixel format this build converts (it offers {})", offered.join(", "))]
    Unsupported {
        /// libcamera's camera id.
        id: String,
        /// `still` or `viewfinder`.
        stream: &'static str,
        /// The formats offered, as libcamera names them.
        offered: Vec<String>,
    },
    /// A frame's buffer is smaller than its size and stride say.
    #[error("camera {id}: frame plane {plane} holds {len} bytes, {needed} needed")]
    Buffer {
        /// libcamera's camera id.
        id: String,
        /// Plane index.
        plane: usize,
        /// Bytes mapped.
        len: usize,
        /// Bytes the frame needs.
        needed: usize,
    },
    /// A capture request completed with an error or was cancelled: the capture stops.
    #[error("camera {id}: the request for frame {sequence} {status}: capture stopped")]
    RequestFailed {
        /// libcamera's camera id (`replay` for a replay).
        id: String,
        /// The frame's sequence number (a replay: the frame index).
        sequence: u64,
        /// `failed` or `was cancelled`.
        status: &'static str,
    },
    /// The camera delivered nothing for [`STALL_TIMEOUT`]: it went away or hung.
    #[error("camera {id}: the camera stopped delivering frames (none for {} ms): capture stopped", waited.as_millis())]
    Stopped {
        /// libcamera's camera id (`replay` for a replay).
        id: String,
        /// How long nothing came.
        waited: Duration,
    },
    /// The camera thread ended without answering (a panic in the libcamera bindings).
    #[error("camera {id}: the camera thread ended unexpectedly")]
    Thread {
        /// libcamera's camera id, or the spec when it ended before opening.
        id: String,
    },
    /// The camera thread could not be started.
    #[error("libcamera: cannot start the camera thread: {source}")]
    Spawn {
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The session to replay does not load, or one of its images no longer decodes.
    #[error("replay: {source}")]
    Replay {
        /// What the session loader said (it names the file).
        #[source]
        source: SessionError,
    },
    /// A camera spec that is none of `libcamera`, `libcamera:N`, `replay:SESSION`.
    #[error("camera {spec:?}: {reason} (use libcamera, libcamera:N or replay:SESSION)")]
    Spec {
        /// The spec as given.
        spec: String,
        /// What is wrong.
        reason: &'static str,
    },
    /// A [`FrameSource`] method was called out of order (a bug in the caller).
    #[error("capture: {call} needs {needs} first")]
    Order {
        /// The method called.
        call: &'static str,
        /// What must come before.
        needs: &'static str,
    },
}

/// What kind of trouble a [`CaptureError`] is, for callers that react differently.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorKind {
    /// No camera, or not the one asked for.
    NoCamera,
    /// The camera (or libcamera) is held by someone else.
    Busy,
    /// The stream broke mid-capture (request failed, camera gone): keep what was taken.
    Fault,
    /// Anything else: the source could not be set up as asked.
    Setup,
}

impl CaptureError {
    /// The kind of error.
    pub fn kind(&self) -> ErrorKind {
        match self {
            CaptureError::NoCamera | CaptureError::NoSuchCamera { .. } => ErrorKind::NoCamera,
            CaptureError::Busy { .. } | CaptureError::ManagerInUse => ErrorKind::Busy,
            CaptureError::RequestFailed { .. } | CaptureError::Stopped { .. } | CaptureError::Thread { .. } | CaptureError::Buffer { .. } => ErrorKind::Fault,
            _ => ErrorKind::Setup,
        }
    }
}

/// A camera as libcamera names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraInfo {
    /// libcamera's stable camera id (for example `platform/vimc.0 Sensor B`).
    pub id: String,
}

/// Which camera `--camera` names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CameraSpec {
    /// `libcamera` (the first camera, index 0) or `libcamera:N`.
    Libcamera {
        /// Position in libcamera's camera list.
        index: usize,
    },
    /// `replay:SESSION`: a recorded session played back.
    Replay {
        /// The session folder.
        session: PathBuf,
    },
}

impl FromStr for CameraSpec {
    type Err = CaptureError;

    fn from_str(s: &str) -> Result<Self, CaptureError> {
        let bad = |reason| CaptureError::Spec { spec: s.to_owned(), reason };
        if s == "libcamera" {
            return Ok(CameraSpec::Libcamera { index: 0 });
        }
        if let Some(n) = s.strip_prefix("libcamera:") {
            let digits = !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit());
            let index = n.parse().ok().filter(|_| digits).ok_or_else(|| bad("the camera number must be 0, 1, 2 ..."))?;
            return Ok(CameraSpec::Libcamera { index });
        }
        if let Some(path) = s.strip_prefix("replay:") {
            if path.is_empty() {
                return Err(bad("replay needs a session folder"));
            }
            return Ok(CameraSpec::Replay { session: PathBuf::from(path) });
        }
        Err(bad("unknown camera"))
    }
}

impl TryFrom<&OsStr> for CameraSpec {
    type Error = CaptureError;

    /// As [`FromStr`], keeping a replayed session's path as given (a Linux file name need
    /// not be UTF-8).
    fn try_from(s: &OsStr) -> Result<Self, CaptureError> {
        match s.as_bytes().strip_prefix(b"replay:") {
            Some(path) if !path.is_empty() => Ok(CameraSpec::Replay { session: OsStr::from_bytes(path).into() }),
            _ => s.to_string_lossy().parse(),
        }
    }
}

impl std::fmt::Display for CameraSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CameraSpec::Libcamera { index } => write!(f, "libcamera:{index}"),
            CameraSpec::Replay { session } => write!(f, "replay:{}", session.display()),
        }
    }
}

/// How a replay delivers its frames (a live camera runs at its own pace).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pace {
    /// Each frame no earlier than its recorded `t_ms` after the still (30 fps where the
    /// session has no times), as the camera delivered them.
    #[default]
    Recorded,
    /// As fast as the frames decode. Timestamps are the recorded ones either way, so a
    /// replayed capture is deterministic.
    Fast,
}

/// Opens the camera `spec` names. Fails before anything is created on disk when there is no
/// camera ([`CaptureError::NoCamera`]: "no camera found"), it is busy, or the session to
/// replay does not load. `pace` applies to replays.
pub fn open(spec: &CameraSpec, pace: Pace) -> Result<Box<dyn FrameSource>, CaptureError> {
    match spec {
        CameraSpec::Libcamera { index } => backend::open(*index),
        CameraSpec::Replay { session } => Ok(Box::new(ReplaySource::open(session, pace)?)),
    }
}

/// One plane of a frame, owned (copied out of the camera's buffer, which goes back to it).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OwnedPlane {
    /// The plane's bytes, from the first row.
    pub data: Vec<u8>,
    /// Bytes from one row start to the next.
    pub stride: usize,
}

/// A picture from a source, in the camera's pixel format.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frame {
    /// How the planes are laid out.
    pub format: PixelFormat,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// The planes (one for packed formats, two for NV12).
    pub planes: Vec<OwnedPlane>,
    /// Milliseconds since the detail still, on the source's clock (a replay: as recorded).
    pub t_ms: u64,
    /// The source's frame counter (gaps mean dropped frames; a replay: the frame index).
    pub sequence: u64,
}

impl Frame {
    /// The planes as [`crate::raster::Plane`]s, for the converters.
    pub fn planes(&self) -> Vec<crate::raster::Plane<'_>> {
        self.planes.iter().map(|p| crate::raster::Plane { data: &p.data, stride: p.stride }).collect()
    }

    /// The frame in RGB ([`format::to_rgb`]).
    pub fn to_rgb(&self) -> Result<Rgb, RasterError> {
        format::to_rgb(self.format, self.width, self.height, &self.planes())
    }

    /// The frame in grey ([`format::to_gray`]: luma alone for YUV formats).
    pub fn to_gray(&self) -> Result<Gray, RasterError> {
        format::to_gray(self.format, self.width, self.height, &self.planes())
    }
}

/// A camera: the detail still, then the viewfinder stream. `Send`, so a capture loop may run
/// it on a thread of its own; dropping it stops the camera and releases it.
pub trait FrameSource: Send {
    /// Takes the detail still at the camera's largest size (before the viewfinder starts).
    fn still(&mut self) -> Result<Frame, CaptureError>;
    /// Starts the viewfinder stream and returns its frame size (the camera may adjust the
    /// size asked for: vimc gives 636x480 for 640x480).
    fn start_viewfinder(&mut self) -> Result<(usize, usize), CaptureError>;
    /// The next viewfinder frame, waiting for it; `None` when the source has ended (a replay
    /// ran out of frames, or an error was returned before). An error stops the capture; what
    /// was taken is kept.
    fn next_frame(&mut self) -> Result<Option<Frame>, CaptureError>;
    /// Facts for `session.json`'s `device` (camera id, formats, sizes).
    fn describe(&self) -> serde_json::Map<String, serde_json::Value>;
}

#[cfg(test)]
mod tests;
