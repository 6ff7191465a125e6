//! Integration tests on the recorded sessions in tests/data and on synthetic scenes. The same
//! binary runs on the host and, through the configured qemu-arm runner, on the device target.
// As in the library: the session errors are large and cold.
#![allow(clippy::result_large_err)]

mod it {
    pub mod camera;
    pub mod capture;
    pub mod check;
    pub mod data;
    // Touch through real kernel devices (uinput). Under the `device-test` feature (run inside
    // the emulated device) a missing /dev/uinput fails it; in a plain run it runs where
    // /dev/uinput exists and prints that it skipped elsewhere.
    pub mod device_touch;
    // The real /dev/fb0, inside the emulated device (qemu/device-test).
    #[cfg(feature = "device-test")]
    pub mod device_screen;
    // The real camera (vimc in the emulated device): run there by qemu/device-run --tests.
    #[cfg(all(feature = "device-test", feature = "libcamera"))]
    pub mod device_camera;
    pub mod kernels;
    pub mod register;
    pub mod reconstruct;
    pub mod render;
    pub mod safety;
    pub mod session;
    pub mod util;
    // These spawn the `aperture` binary. Under qemu-arm user emulation a test process cannot
    // exec another ARM binary (no binfmt_misc on build machines), so they run on the host;
    // everything they reach is also tested in-process above, on both targets.
    #[cfg(not(target_arch = "arm"))]
    pub mod cli;
    #[cfg(not(target_arch = "arm"))]
    pub mod cli_capture;
    #[cfg(not(target_arch = "arm"))]
    pub mod cli_check;
}
