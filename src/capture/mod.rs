//! Frame sources. For now: which cameras libcamera sees. The cargo feature `libcamera`
//! chooses the real backend; this is the one place that cfg is read.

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
