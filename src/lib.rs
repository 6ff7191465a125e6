//! painted-aperture: a shallow depth of field for small fixed-aperture cameras, by synthetic
//! aperture. One sharp detail still, many frames taken while the camera moves, every frame
//! aligned on the chosen plane and averaged, the result composed at full resolution.
//!
//! The core ([`raster`], [`kernels`], [`features`], [`geometry`], [`estimate`], [`align`],
//! [`register`], [`aperture`], [`compose`], [`render`], [`synthetic`]) is pure and deterministic;
//! [`session`], [`capture`], [`platform`], [`ui`] and [`fsio`] face the file system and the
//! devices. See
//! DESIGN.md (flow and formats) and ARCHITECTURE.md (how the code is laid out).
#![deny(missing_docs)]
// Errors carry paths and entries for one-line messages; they are cold, so their size does
// not matter more than their clarity.
#![allow(clippy::result_large_err)]

pub mod align;
pub mod aperture;
pub mod bench;
pub mod capture;
pub mod compose;
pub mod demo;
pub mod estimate;
pub mod features;
pub mod fsio;
pub mod geometry;
pub mod kernels;
pub mod platform;
pub mod raster;
pub mod register;
pub mod render;
pub mod session;
pub mod synthetic;
pub mod ui;
