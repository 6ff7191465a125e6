//! libcamera through the real library: the camera manager starts and lists cameras. On a
//! build machine (and under qemu-arm) that list is empty, which is the expected answer.

#[cfg(feature = "libcamera")]
#[test]
fn camera_manager_opens_and_lists() {
    let cameras = painted_aperture::capture::list_cameras().expect("libcamera CameraManager starts");
    for c in &cameras {
        assert!(!c.id.is_empty(), "camera ids are never empty");
    }
    eprintln!("libcamera sees {} camera(s)", cameras.len());
}

#[cfg(not(feature = "libcamera"))]
#[test]
fn without_libcamera_the_error_says_so() {
    let e = painted_aperture::capture::list_cameras().unwrap_err();
    assert!(e.to_string().contains("libcamera"), "{e}");
}
