//! Built without the `libcamera` feature: no live camera, replay still works.

use super::{CameraInfo, CaptureError};

/// Always [`CaptureError::NotBuilt`].
pub fn list_cameras() -> Result<Vec<CameraInfo>, CaptureError> {
    Err(CaptureError::NotBuilt)
}
