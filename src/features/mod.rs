//! Point features for registration: Harris corners on a grid ([`detect`]), 256-bit binary
//! descriptors ([`describe`], BRIEF with box-smoothed tests as in ORB), and matching
//! ([`match_features`]: Hamming distance, mutual nearest neighbours, ratio test, gate on the
//! displacement).
//!
//! Harris (not FAST): the camera only translates, so corners keep their shape between frames
//! and the structure tensor's response is repeatable and peaks smoothly, which gives the
//! sub-pixel fit something to fit; FAST's segment test is faster but its score is blocky. The
//! response is the fixed-point kernel of [`crate::kernels`].

mod brief;
mod detect;
mod matching;

pub use brief::{describe, BoxSums, Descriptor, PATCH_RADIUS};
pub use detect::{detect, detect_near, Detector};
pub use matching::{match_features, Match, Matcher};

use glam::DVec2;

/// A detected, described feature.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Feature {
    /// Position in pixels (sub-pixel).
    pub pos: DVec2,
    /// Harris response (see [`crate::kernels::harris`]).
    pub score: i32,
    /// The descriptor.
    pub desc: Descriptor,
}
