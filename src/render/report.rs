//! The `render --report` JSON: the registration's frame list, plus the aperture weights, the
//! matte settings, quality measures and stage timings.

use serde::Serialize;

use crate::aperture::{Aperture, Weights};
use crate::compose::Matte;
use crate::register::{FrameReport, Region, Size};
use super::Frames;
use crate::session::Session;

/// A frame's place in the aperture.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ApertureFrame {
    /// The frame file.
    pub file: String,
    /// Its aperture position (focal-plane parallax, detail pixels); null if not registered.
    pub position: Option<[f64; 2]>,
    /// Its share of the blend (0: left out).
    pub weight: f64,
}

/// The aperture as the blend used it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ApertureReport {
    /// The radius asked for (null: all frames).
    pub radius: Option<f64>,
    /// The shape's name.
    pub shape: &'static str,
    /// Radius the shape was stretched over, detail pixels.
    pub extent: f64,
    /// Weighted mean position: the aperture's centre as the blend sees it.
    pub centre: [f64; 2],
    /// Weighted RMS radius.
    pub rms_radius: f64,
    /// Frames with a weight above 0.
    pub used: usize,
    /// Effective number of frames, `1 / sum(weight^2)`: ghosting (what is left of discrete
    /// copies of the background) falls as its square root grows.
    pub effective_frames: f64,
    /// Every frame.
    pub frames: Vec<ApertureFrame>,
}

impl ApertureReport {
    /// The report of `weights` over `frames`.
    pub fn new(aperture: &Aperture, weights: &Weights, positions: &[Option<[f64; 2]>], frames: &dyn Frames) -> Self {
        let (centre, rms_radius) = weights.moments(positions);
        ApertureReport {
            radius: aperture.radius,
            shape: aperture.shape.name(),
            extent: weights.extent,
            centre,
            rms_radius,
            used: weights.share.iter().filter(|&&w| w > 0.0).count(),
            effective_frames: 1.0 / weights.share.iter().map(|w| w * w).sum::<f64>(),
            frames: positions.iter().zip(&weights.share).enumerate().map(|(i, (&position, &weight))| ApertureFrame { file: frames.name(i).to_owned(), position, weight }).collect(),
        }
    }
}

/// An extra focal plane and its registration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlaneReport {
    /// The plane's region.
    pub region: Region,
    /// Its frames.
    pub frames: Vec<FrameReport>,
}

/// Wall time per stage, milliseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Timings {
    /// Decoding the detail and preparing the references.
    pub load: f64,
    /// Registration (with frame decoding).
    pub register: f64,
    /// The depth sweep of `--reconstruct` (with frame decoding; 0 without).
    pub depth: f64,
    /// Warp and accumulate (with frame decoding).
    pub warp: f64,
    /// Upsample, matte and composite.
    pub compose: f64,
    /// All of it.
    pub total: f64,
}

/// The whole report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RenderReport {
    /// Report format version.
    pub version: u32,
    /// `ok` (a render that failed writes a [`FailedReport`]).
    pub status: &'static str,
    /// Detail image size.
    pub detail: Size,
    /// The focus region.
    pub focus: Region,
    /// The focal plane's registration, one entry per frame (as `register --json`).
    pub frames: Vec<FrameReport>,
    /// Files left out because their registration failed.
    pub left_out: Vec<String>,
    /// More planes kept in focus.
    pub planes: Vec<PlaneReport>,
    /// The aperture.
    pub aperture: ApertureReport,
    /// The matte settings.
    pub matte: Matte,
    /// Share of the reference the matte's evidence puts in focus (0..1).
    pub in_focus_share: f64,
    /// Reference pixels no frame covered (filled from the detail).
    pub uncovered_px: usize,
    /// The focus stack's parallax scales, far (0: infinity) to near; null for one image.
    pub focus_stack: Option<Vec<f64>>,
    /// How the aperture between the frames was filled: `none` (each frame is a point of it)
    /// or `spread` (each frame fills its cell).
    pub reconstruct: &'static str,
    /// Stage timings.
    pub timings_ms: Timings,
}

impl RenderReport {
    /// Assembles the report; `measures` are (in-focus share, uncovered pixels).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn new(detail: Size, regions: &[Region], reports: Vec<Vec<FrameReport>>, aperture: ApertureReport, matte: Matte, measures: (f64, usize), focus_stack: Option<Vec<f64>>, timings_ms: Timings) -> Self {
        let (frames, left_out, planes) = split(regions, reports);
        RenderReport {
            version: 1,
            status: "ok",
            detail,
            focus: regions[0],
            frames,
            left_out,
            planes,
            aperture,
            matte,
            in_focus_share: measures.0,
            uncovered_px: measures.1,
            focus_stack,
            reconstruct: "none",
            timings_ms,
        }
    }
}

/// The focal plane's frames, the files left out of it, and the other planes' frames.
fn split(regions: &[Region], mut reports: Vec<Vec<FrameReport>>) -> (Vec<FrameReport>, Vec<String>, Vec<PlaneReport>) {
    let frames = if reports.is_empty() { Vec::new() } else { reports.remove(0) };
    let left_out = frames.iter().filter(|f| f.status != "ok").map(|f| f.file.clone()).collect();
    let planes = regions[1..].iter().zip(reports).map(|(&region, frames)| PlaneReport { region, frames }).collect();
    (frames, left_out, planes)
}

/// The report of a render that failed: why, and the registration as far as it went (empty
/// when the failure came before it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FailedReport {
    /// Report format version.
    pub version: u32,
    /// `failed`.
    pub status: &'static str,
    /// The error, as the command printed it.
    pub error: String,
    /// Detail image size.
    pub detail: Size,
    /// The focus region.
    pub focus: Region,
    /// The focal plane's registration, one entry per frame.
    pub frames: Vec<FrameReport>,
    /// Files whose registration failed.
    pub left_out: Vec<String>,
    /// More planes asked for.
    pub planes: Vec<PlaneReport>,
}

impl FailedReport {
    /// The report of `error` in a render of `session` on `regions` (the focus first), with
    /// the registration `reports` made so far (one list per region, or none).
    pub fn new(error: &dyn std::error::Error, session: &Session, regions: &[Region], reports: Vec<Vec<FrameReport>>) -> Self {
        let (width, height) = session.detail_size();
        let (frames, left_out, planes) = split(regions, reports);
        FailedReport { version: 1, status: "failed", error: error.to_string(), detail: Size { width, height }, focus: regions[0], frames, left_out, planes }
    }
}
