//! Frame sources: the camera through libcamera, or a recorded session replayed. A source gives
//! the detail still first, then viewfinder frames, each in the camera's own pixel format (the
//! UI draws it straight from that; the session stores it through [`crate::raster::format`]).
//! The cargo feature `libcamera` chooses the real backend; this is the one place that cfg is
//! read.

#[cfg(feature = "libcamera")]
#[path = "libcamera.rs"]
mod backend;
#[cfg(not(feature = "libcamera"))]
#[path = "no_libcamera.rs"]
mod backend;

pub use backend::list_cameras;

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
    /// This binary was built without the `libcamera` feature.
    #[error("this build has no libcamera support (rebuild with the default feature `libcamera`)")]
    NotBuilt,
}

/// A camera as libcamera names it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CameraInfo {
    /// libcamera's stable camera id (for example `platform/vimc.0 Sensor B`).
    pub id: String,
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
    pub format: crate::raster::PixelFormat,
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// The planes (one for packed formats, two for NV12).
    pub planes: Vec<OwnedPlane>,
    /// Milliseconds since the capture started, on the source's clock (a replay: as recorded).
    pub t_ms: u64,
    /// The source's frame counter (gaps mean dropped frames).
    pub sequence: u64,
}

impl Frame {
    /// The planes as [`crate::raster::Plane`]s, for the converters.
    pub fn planes(&self) -> Vec<crate::raster::Plane<'_>> {
        self.planes.iter().map(|p| crate::raster::Plane { data: &p.data, stride: p.stride }).collect()
    }
}

/// A camera: the detail still, then the viewfinder stream.
pub trait FrameSource {
    /// Takes the detail still at the camera's largest size (before the viewfinder starts).
    fn still(&mut self) -> Result<Frame, CaptureError>;
    /// Starts the viewfinder stream and returns its frame size (the camera may adjust the
    /// size asked for: vimc gives 636x480 for 640x480).
    fn start_viewfinder(&mut self) -> Result<(usize, usize), CaptureError>;
    /// The next viewfinder frame, waiting for it; `None` when the source has ended (a replay
    /// ran out of frames). An error stops the capture; what was taken is kept.
    fn next_frame(&mut self) -> Result<Option<Frame>, CaptureError>;
    /// Facts for `session.json`'s `device` (camera id, formats, sizes).
    fn describe(&self) -> serde_json::Map<String, serde_json::Value>;
}
