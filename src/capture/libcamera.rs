//! The libcamera backend (crate `libcamera` 0.3.0: the newest that builds against Debian 12's
//! libcamera 0.0.3; its `CameraList` has no iterator, hence `0..len()` and `get`).

use libcamera::camera_manager::CameraManager;

use super::{CameraInfo, CaptureError};

/// Starts libcamera's camera manager and lists its cameras (none on a build machine).
pub fn list_cameras() -> Result<Vec<CameraInfo>, CaptureError> {
    let manager = CameraManager::new().map_err(|source| CaptureError::Manager { source })?;
    let cameras = manager.cameras();
    Ok((0..cameras.len()).filter_map(|i| cameras.get(i)).map(|c| CameraInfo { id: c.id().to_owned() }).collect())
}
