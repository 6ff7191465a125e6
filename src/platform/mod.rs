//! The device's input and output, each behind a trait with an in-memory twin for tests:
//! [`touch`] (evdev touchscreens, a replayed `touch.log`, or none) and [`screen`] (fbdev, or
//! numbered PNGs for tests and headless use). Thin and apart from the core: nothing here knows
//! about registration or rendering.

pub mod screen;
pub mod touch;
