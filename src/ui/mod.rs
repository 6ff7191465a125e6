//! What the screen shows: the live viewfinder with the SPOTS overlay or the STREAM coverage
//! ring, the detail still for picking the focus region, and the preview blend. Everything
//! draws into a [`crate::platform::screen::Canvas`]; nothing here touches a device.
