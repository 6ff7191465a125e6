//! Robust estimation: RANSAC over the model classes of [`crate::geometry`] ([`ransac`]) and
//! the choice of the simplest class the data support ([`select`], Torr's GRIC).
//!
//! One engine serves all four classes: the class is a run-time value, because model
//! selection runs the same loop for each in turn and the minimal solvers are the
//! least-squares fits of [`crate::geometry::fit`] on minimal samples.
//!
//! Determinism: the RNG is passed in and only ever asked for `u32`s (rand's `usize` ranges
//! draw differently on 32- and 64-bit targets), and the arithmetic is plain IEEE f64 apart
//! from one `ln` in the adaptive stopping rule, so one seed gives one answer on the host and
//! on ARM.

mod ransac;
mod select;

pub use ransac::{ransac, Estimate, Ransac};
pub use select::{gric, select, Selection};

use crate::geometry::ModelClass;

/// Why no transform could be estimated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EstimateError {
    /// Fewer usable correspondences than the class or the acceptance test needs.
    #[error("{class}: {have} usable matches, {need} needed", class = .class.name())]
    TooFew {
        /// The class being fitted.
        class: ModelClass,
        /// Correspondences with finite coordinates.
        have: usize,
        /// What was needed.
        need: usize,
    },
    /// No hypothesis gathered enough inliers.
    #[error("{class}: best hypothesis has {best} inliers, {need} needed", class = .class.name())]
    NoConsensus {
        /// The class being fitted.
        class: ModelClass,
        /// Inliers of the best hypothesis (0 when every sample was degenerate).
        best: usize,
        /// The acceptance threshold.
        need: usize,
    },
}

#[cfg(test)]
mod tests;
