//! Built without the `libcamera` feature: no live camera, replay still works.

use super::{CameraInfo, CaptureError, FrameSource};

/// Always [`CaptureError::NotBuilt`].
pub fn list_cameras() -> Result<Vec<CameraInfo>, CaptureError> {
    Err(CaptureError::NotBuilt)
}

/// Always [`CaptureError::NotBuilt`].
pub fn open(_index: usize) -> Result<Box<dyn FrameSource>, CaptureError> {
    Err(CaptureError::NotBuilt)
}
