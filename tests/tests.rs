//! Integration tests on the recorded sessions in tests/data and on synthetic scenes. The same
//! binary runs on the host and, through the configured qemu-arm runner, on the device target.

mod it {
    pub mod camera;
    pub mod data;
    // The real camera (vimc in the emulated device): run there by qemu/device-run --tests.
    #[cfg(all(feature = "device-test", feature = "libcamera"))]
    pub mod device_camera;
    pub mod kernels;
    pub mod register;
    pub mod render;
    pub mod session;
    pub mod util;
    // These spawn the `aperture` binary. Under qemu-arm user emulation a test process cannot
    // exec another ARM binary (no binfmt_misc on build machines), so they run on the host;
    // everything they reach is also tested in-process above, on both targets.
    #[cfg(not(target_arch = "arm"))]
    pub mod cli;
}
