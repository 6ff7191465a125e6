//! Registration of a session's frames on the focus region: the pipeline of `aperture register`.
//!
//! The reference is the detail image scaled to the frames' size. Its Harris/BRIEF features
//! inside the focus region are matched into each frame (gated by the expected displacement;
//! with `fast`, near the shift a correlation search on a coarse level finds first),
//! RANSAC fits the model (or, with `auto`, each model, GRIC choosing the simplest the matches
//! support), and direct alignment of the region's intensities refines the fit to sub-pixel
//! accuracy. Where features are too few (a low-texture subject), a correlation search and
//! direct alignment register the frame alone. A frame neither can register is reported
//! `failed` with the reason, never with a guessed matrix. With `accurate`, the intensities
//! choose the class too: each is aligned directly and scored by its photometric residual
//! (feature positions are too coarse to see a slant of a pixel across the region; the
//! residual is not).
//!
//! Matrices map frame pixels to detail pixels (DESIGN.md).

mod failure;
pub mod joint;

pub use failure::{check_registered, few_registered, Failure, FailureKind};

use std::borrow::Borrow;
use std::collections::BTreeMap;
use std::str::FromStr;
use std::sync::OnceLock;
use std::time::Instant;

use glam::{DMat3, DVec2};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use crate::align::{self, DirectAlign};
use crate::estimate::{self, Ransac};
use crate::features::{self, BoxSums, Detector, Feature, Matcher, PATCH_RADIUS};
use crate::geometry::{corner_error, residuals, ModelClass, Transform};
use crate::raster::{resize, Filter, Gray, Pyramid};
use crate::session::{Session, SessionError};

/// A focus region `X,Y,W,H` in detail pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Region {
    /// Left edge.
    pub x: u32,
    /// Top edge.
    pub y: u32,
    /// Width.
    pub w: u32,
    /// Height.
    pub h: u32,
}

impl FromStr for Region {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        let [x, y, w, h] = parts[..] else {
            return Err(format!("{s:?}: expected X,Y,W,H (four whole numbers)"));
        };
        let num = |v: &str, name: &str| {
            v.parse::<u32>().map_err(|e| match e.kind() {
                std::num::IntErrorKind::PosOverflow => format!("{s:?}: {name} {v} is larger than any image ({} at most)", u32::MAX),
                _ => format!("{s:?}: {name} {v:?} is not a whole number >= 0"),
            })
        };
        let r = Region { x: num(x, "X")?, y: num(y, "Y")?, w: num(w, "W")?, h: num(h, "H")? };
        if r.w == 0 || r.h == 0 {
            return Err(format!("{s:?}: the region has zero area"));
        }
        Ok(r)
    }
}

impl std::fmt::Display for Region {
    /// `X,Y,W,H`, as the command line takes it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{},{},{},{}", self.x, self.y, self.w, self.h)
    }
}

/// Fewest frame pixels a region spans per side: below that, no feature nor correlation
/// search has anything to work on.
pub const MIN_REGION_FRAME_PX: usize = 8;

impl Region {
    /// Checks the region lies inside a `detail` image (width, height) and spans at least
    /// [`MIN_REGION_FRAME_PX`] frame pixels a side in frames of `frame` size; `role` names it
    /// in the error (`focus region`, `--plane region`).
    pub fn check(&self, role: &'static str, detail: (usize, usize), frame: (usize, usize)) -> Result<(), RegisterError> {
        let (width, height) = detail;
        let inside = self.x as u64 + self.w as u64 <= width as u64 && self.y as u64 + self.h as u64 <= height as u64;
        let (min_w, min_h) = Region::min_size(detail, frame);
        if !inside {
            return Err(RegisterError::Region { role, region: *self, width, height, least: (min_w, min_h) });
        }
        if (self.w as usize) < min_w || (self.h as usize) < min_h {
            return Err(RegisterError::TooSmall { role, region: *self, min_w, min_h });
        }
        Ok(())
    }

    /// The smallest region [`Region::check`] takes, in detail pixels: [`MIN_REGION_FRAME_PX`]
    /// frame pixels a side (detail pixels per frame pixel, rounded up, on each axis).
    pub fn min_size(detail: (usize, usize), frame: (usize, usize)) -> (usize, usize) {
        let min = |d: usize, f: usize| (MIN_REGION_FRAME_PX * d).div_ceil(f.max(1));
        (min(detail.0, frame.0), min(detail.1, frame.1))
    }

    /// Where the region leaves a `width x height` image, and the largest region that fits
    /// there, or the nearest that fits: either at least `least` (what registers).
    fn outside(&self, width: usize, height: usize, least: (usize, usize)) -> String {
        let (w, h) = (width as u64, height as u64);
        let (x, y, rw, rh) = (self.x as u64, self.y as u64, self.w as u64, self.h as u64);
        let (lw, lh) = (least.0 as u64, least.1 as u64);
        let mut edges = Vec::new();
        if x + rw > w {
            edges.push(format!("right edge (x + w = {} > {width})", x + rw));
        }
        if y + rh > h {
            edges.push(format!("bottom edge (y + h = {} > {height})", y + rh));
        }
        let region = |x: u64, y: u64, w: u64, h: u64| Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
        let fit = if x < w && y < h && rw.min(w - x) >= lw && rh.min(h - y) >= lh {
            format!("the largest region there that fits is {}", region(x, y, rw.min(w - x), rh.min(h - y)))
        } else {
            let (fw, fh) = (rw.max(lw).min(w), rh.max(lh).min(h));
            let what = if fw > rw.min(w) || fh > rh.min(h) { "that fits and is large enough to register" } else { "of that size that fits" };
            format!("the nearest region {what} is {}", region(x.min(w - fw), y.min(h - fh), fw, fh))
        };
        format!("past its {}: {fit}", edges.join(" and its "))
    }

    /// `[x, y, w, h]` as f64.
    pub fn rect(&self) -> [f64; 4] {
        [self.x as f64, self.y as f64, self.w as f64, self.h as f64]
    }
}

/// Which model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelChoice {
    /// Each class, kept by GRIC.
    Auto,
    /// This class only.
    Fixed(ModelClass),
}

/// Speed against accuracy.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Preset {
    /// Few features, few hypotheses, one refinement level.
    Fast,
    /// The default.
    Balanced,
    /// Dense features, many hypotheses, tight refinement.
    Accurate,
}

/// Errors that stop a whole registration (a frame's own failure is in its report instead).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RegisterError {
    /// A region leaves the detail image.
    #[error("{role} {region} is outside the {width}x{height} detail image, {}", .region.outside(*.width, *.height, *.least))]
    Region {
        /// Which region (`focus region`, `--plane region`).
        role: &'static str,
        /// The region.
        region: Region,
        /// Detail width.
        width: usize,
        /// Detail height.
        height: usize,
        /// The least size that registers, detail pixels.
        least: (usize, usize),
    },
    /// A region is too small to register.
    #[error("{role} {region} is too small to register: at least {min_w}x{min_h} detail pixels here ({MIN_REGION_FRAME_PX} frame pixels a side)")]
    TooSmall {
        /// Which region.
        role: &'static str,
        /// The region.
        region: Region,
        /// Smallest width, detail pixels.
        min_w: usize,
        /// Smallest height, detail pixels.
        min_h: usize,
    },
    /// No frame registered on the region: the most common reason, with what to do.
    #[error("no frame registered on the {role} {region}: {} ({count} of {frames} frames; frame {example_frame}: {example}): {}", .kind.what(), .kind.advice())]
    NoneRegistered {
        /// Which region (`focus region`, `--plane region`).
        role: &'static str,
        /// The region.
        region: Region,
        /// Frames in the session.
        frames: usize,
        /// The most common reason.
        kind: FailureKind,
        /// Frames that failed for it.
        count: usize,
        /// A frame that failed for it (1-based).
        example_frame: usize,
        /// That frame's own account.
        example: String,
    },
    /// The session could not be read.
    #[error(transparent)]
    Session(#[from] SessionError),
}

/// The widest gate a preset has, as a fraction of the frame width.
const WIDE_GATE: f64 = 0.15;

/// All settings of a registration.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Which model.
    pub model: ModelChoice,
    /// The feature detector.
    pub detector: Detector,
    /// RANSAC.
    pub ransac: Ransac,
    /// Direct alignment.
    pub direct: DirectAlign,
    /// Pyramid level direct refinement starts from, after a feature fit.
    pub refine_from: usize,
    /// Largest displacement of the focus region between reference and frame, as a fraction of
    /// the frame width.
    pub gate: f64,
    /// Fewest matches before falling back to direct alignment alone.
    pub min_matches: usize,
    /// A frame the plain descriptors cannot place (a `NoMatch` or `NotAligned` failure) gets a
    /// last look, at the wide gate, with descriptors steered to each feature's orientation
    /// (survives camera roll: graf's 20-40 degree turns). Steering on every frame cost
    /// `accurate` a fifth of its time and matched worse without roll (Middlebury Dolls 1.134
    /// px against 0.996).
    pub oriented: bool,
    /// With `auto`: align every class directly after the fit and keep the one the
    /// photometric residual supports ([`photometric_score`]) instead of the features' GRIC.
    pub by_residual: bool,
    /// Find the region's shift first by the translation search on a coarse level, then match
    /// features only near it (`predicted_shift`), on corners detected near it: a fraction of
    /// the gate's corners to find, describe and match.
    pub predict: bool,
    /// After the capture's class is settled, every frame also aligned on its nearest
    /// neighbours and the maps solved together ([`joint`]): `accurate`'s error on cotton
    /// 0.017-0.056 -> 0.009-0.035 px, chess 640 0.144 -> 0.134, the synthetic planes 0.016 ->
    /// 0.012.
    pub joint: bool,
    /// The RNG seed.
    pub seed: u64,
}

impl Settings {
    /// The settings of a preset.
    pub fn preset(p: Preset, model: ModelChoice, seed: u64) -> Settings {
        // The gate is the largest expected motion of the focus region between the detail and
        // a frame, as a fraction of the frame width: `fast` assumes a steady hand (8%), and a
        // frame that moved farther gets the wide gate's second try ([`register_frame`]).
        let (cell, per_cell, iters, lk, tol, gate) = match p {
            Preset::Fast => (16, 1, 100, 8, 1e-2, 0.08),
            Preset::Balanced => (12, 2, 400, 20, 2e-3, WIDE_GATE),
            Preset::Accurate => (14, 2, 2000, 50, 2e-4, WIDE_GATE),
        };
        Settings {
            model,
            detector: Detector::default().cell(cell).per_cell(per_cell),
            // Feature positions are good to about a pixel (more with noise); direct alignment
            // makes the fit sub-pixel afterwards.
            ransac: Ransac::default().threshold(2.0).max_iterations(iters),
            direct: DirectAlign::default().iterations(lk).tolerance(tol),
            refine_from: if p == Preset::Fast { 0 } else { 1 },
            gate,
            min_matches: 8,
            oriented: p == Preset::Accurate,
            by_residual: p == Preset::Accurate,
            predict: p == Preset::Fast,
            joint: p == Preset::Accurate,
            seed,
        }
    }
}

/// How a frame was registered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Feature fit refined by direct alignment.
    FeaturesDirect,
    /// Feature fit alone (direct refinement failed or disagreed).
    Features,
    /// Direct alignment alone (too few features).
    Direct,
}

/// One frame's result, as `register --json` writes it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrameReport {
    /// The frame file (relative to the session).
    pub file: String,
    /// `ok` or `failed`.
    pub status: &'static str,
    /// Why it failed.
    pub error: Option<String>,
    /// The kind of failure, in the user's terms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reason: Option<FailureKind>,
    /// The model class fitted.
    pub model: Option<ModelClass>,
    /// Frame pixels to detail pixels, row-major.
    pub matrix: Option<[f64; 9]>,
    /// How it was registered.
    pub method: Option<Method>,
    /// Feature matches found (with [`Settings::predict`], near the predicted shift where there
    /// was one).
    pub matches: usize,
    /// RANSAC inliers among them.
    pub inliers: usize,
    /// RMS transfer error of the inliers, detail pixels.
    pub rms_px: Option<f64>,
    /// GRIC of each class tried (lower is better; null where RANSAC found nothing), with
    /// `--model auto`.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub scores: BTreeMap<ModelClass, Option<f64>>,
    /// [`photometric_score`] of each class aligned (lower is better), with `--model auto`
    /// and the `accurate` preset.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub photometric: BTreeMap<ModelClass, f64>,
    /// Neighbouring frames whose alignment with this one entered its map
    /// ([`Settings::joint`]); left out of the JSON where none did.
    #[serde(skip_serializing_if = "is_zero")]
    pub neighbours: usize,
    /// Wall time for this frame, milliseconds (excluding decoding).
    pub time_ms: f64,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

impl FrameReport {
    /// A frame that could not be registered, and why (file and time filled in by the caller).
    pub fn failed(why: Failure) -> FrameReport {
        FrameReport { file: String::new(), status: "failed", error: Some(why.detail), reason: Some(why.kind), model: None, matrix: None, method: None, matches: 0, inliers: 0, rms_px: None, scores: BTreeMap::new(), photometric: BTreeMap::new(), neighbours: 0, time_ms: 0.0 }
    }
}

/// The report of a whole registration.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// Report format version.
    pub version: u32,
    /// Detail image size.
    pub detail: Size,
    /// The focus region.
    pub focus: Region,
    /// One entry per frame, in session order.
    pub frames: Vec<FrameReport>,
    /// Wall time of the whole registration, milliseconds (excluding decoding).
    pub total_ms: f64,
}

/// Width and height.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Size {
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
}

/// The reference side, prepared once per registration.
pub struct Reference {
    /// The pyramid and the focus region in reference pixels, `[x0, y0, x1, y1]`, with the
    /// region's direct-alignment templates.
    target: align::Target,
    /// The corners found in the focus region, and their descriptors: as they are, and steered
    /// (on first use, for the last look: [`Settings::oriented`]).
    corners: Vec<(DVec2, i32)>,
    features: Vec<Feature>,
    steered: OnceLock<Vec<Feature>>,
    /// Reference pixels to detail pixels.
    to_detail: DMat3,
    /// Mean absolute intensity step inside the focus region (grey levels a pixel).
    texture: f64,
    /// The settings' detector made dense enough for the region ([`MIN_FEATURES`]); frames
    /// are detected with it too.
    detector: Detector,
}

/// The largest photometric residual of an accepted frame over the focus region, the direct
/// alignment's `sqrt(2 (1 - ZNCC))`: 0.8 is a correlation of 0.68. (On graf, right maps score
/// 0.40-0.48, wrong ones 1.08-1.16.)
const MAX_RESIDUAL: f64 = 0.8;

/// Corners a focus region should offer at least: three times the matches a fit needs (the
/// other views miss some, and RANSAC wants a margin of inliers).
const MIN_FEATURES: usize = 24;

/// Below this mean step (grey levels a pixel, horizontal plus vertical) a region is plain:
/// sensor noise averaged down to frame size stays under it, any visible pattern is above.
const PLAIN_REGION: f64 = 3.0;

/// Mean of `|I(x+1, y) - I(x, y)| + |I(x, y+1) - I(x, y)|` over the pixels of `[x0, y0, x1,
/// y1)` (clamped to the image) that have both neighbours.
fn mean_gradient(img: &Gray, [x0, y0, x1, y1]: [usize; 4]) -> f64 {
    let (x1, y1) = (x1.min(img.width().saturating_sub(1)), y1.min(img.height().saturating_sub(1)));
    let (mut sum, mut n) = (0u64, 0u64);
    for y in y0..y1 {
        for x in x0..x1 {
            let v = img.pixel(x, y)[0] as i32;
            sum += ((img.pixel(x + 1, y)[0] as i32 - v).unsigned_abs() + (img.pixel(x, y + 1)[0] as i32 - v).unsigned_abs()) as u64;
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { sum as f64 / n as f64 }
}

/// Pixel-centre scaling from `from` pixels to `to` pixels per axis:
/// `x' = (x + 0.5) * s - 0.5`.
pub fn scaling(from: (usize, usize), to: (usize, usize)) -> DMat3 {
    let (sx, sy) = (to.0 as f64 / from.0 as f64, to.1 as f64 / from.1 as f64);
    DMat3::from_cols_array(&[sx, 0.0, 0.0, 0.0, sy, 0.0, 0.5 * sx - 0.5, 0.5 * sy - 0.5, 1.0])
}

fn describe_all(img: &Gray, pts: &[(DVec2, i32)], oriented: bool) -> Vec<Feature> {
    let boxes = BoxSums::new(img);
    let positions: Vec<DVec2> = pts.iter().map(|p| p.0).collect();
    features::describe(img, &boxes, &positions, oriented)
        .into_iter()
        .zip(pts)
        .filter_map(|(d, &(pos, score))| d.map(|desc| Feature { pos, score, desc }))
        .collect()
}

impl Reference {
    /// Prepares the reference: the detail scaled to `frame_size`, its pyramid and the features
    /// inside `focus` (detail pixels).
    pub fn new(detail: &Gray, frame_size: (usize, usize), focus: Region, settings: &Settings) -> Reference {
        let small = resize(detail, frame_size.0, frame_size.1, Filter::Area);
        let to_detail = scaling(frame_size, (detail.width(), detail.height()));
        let to_ref = to_detail.inverse();
        let [x, y, w, h] = focus.rect();
        // The region's edges (not pixel centres) mapped: x_r = (x_d + 0.5) / s - 0.5 at x_d = x - 0.5.
        let a = to_ref * DVec2::new(x - 0.5, y - 0.5).extend(1.0);
        let b = to_ref * DVec2::new(x + w - 0.5, y + h - 0.5).extend(1.0);
        let region = [a.x + 0.5, a.y + 0.5, b.x - 0.5, b.y - 0.5].map(|v| v.max(0.0));
        let r = [region[0].floor() as usize, region[1].floor() as usize, region[2].ceil() as usize + 1, region[3].ceil() as usize + 1];
        let detector = settings.detector.dense_enough(region[2] - region[0], region[3] - region[1], MIN_FEATURES);
        let corners = features::detect(&small, r, &detector);
        let features = describe_all(&small, &corners, false);
        let texture = mean_gradient(&small, r);
        Reference { target: align::Target::new(Pyramid::new(small, 5), region), corners, features, steered: OnceLock::new(), to_detail, texture, detector }
    }

    /// Reference features inside the focus region, their descriptors steered or not.
    pub fn features(&self, steered: bool) -> &[Feature] {
        match steered {
            false => &self.features,
            true => self.steered.get_or_init(|| describe_all(self.target.pyramid().level(0), &self.corners, true)),
        }
    }
}

/// The outcome of one frame, in reference pixels, before it becomes a report line.
struct Registered {
    to_ref: DMat3,
    class: ModelClass,
    method: Method,
    matches: usize,
    inliers: usize,
    rms: Option<f64>,
    scores: Vec<(ModelClass, Option<f64>)>,
    /// Per class aligned by the residual, its [`photometric_score`].
    by_residual: Vec<(ModelClass, f64)>,
}

/// The report of frame number `index`, named `file`, (grey, frame size) against
/// `reference`: [`register_frame`]'s answer (a failure as [`FrameReport::failed`]) and the
/// time that took.
pub fn frame_report(reference: &Reference, frame: &Gray, settings: &Settings, file: &str, index: usize) -> FrameReport {
    let t0 = Instant::now();
    let mut f = register_frame(reference, frame, settings, index).unwrap_or_else(FrameReport::failed);
    f.time_ms = t0.elapsed().as_secs_f64() * 1e3;
    f.file = file.to_owned();
    f
}

/// Registers frame number `index` (grey, frame size) against `reference`: the matrix from
/// frame pixels to detail pixels, or why there is none. The frame's RNG stream comes from the
/// seed and `index`, so a frame's answer does not depend on which frames came before it.
/// A frame a narrow gate finds nothing in is tried once more with `WIDE_GATE`: a hand that
/// is steady most of the time is not steady all of it (with `fast`'s 8%, 9 of the 62
/// handheld book frames were lost that 15% registers), and the try costs only those frames.
/// With [`Settings::oriented`], a frame still unplaced gets a last look with steered
/// descriptors.
pub fn register_frame(reference: &Reference, frame: &Gray, settings: &Settings, index: usize) -> Result<FrameReport, Failure> {
    let mut rng = ChaCha8Rng::seed_from_u64(settings.seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    let wide = Settings { gate: settings.gate.max(WIDE_GATE), ..*settings };
    let r = fit_frame(reference, frame, settings, false, &mut rng)
        .or_else(|e| match e.kind {
            FailureKind::NoMatch if settings.gate < WIDE_GATE => fit_frame(reference, frame, &wide, false, &mut rng),
            _ => Err(e),
        })
        .or_else(|e| match e.kind {
            // Where the steered look fails too, the plain look's account stands.
            FailureKind::NoMatch | FailureKind::NotAligned if settings.oriented => fit_frame(reference, frame, &wide, true, &mut rng).map_err(|_| e),
            _ => Err(e),
        })?;
    let m = reference.to_detail * r.to_ref;
    Ok(FrameReport {
        file: String::new(),
        status: "ok",
        error: None,
        reason: None,
        model: Some(r.class),
        matrix: Some(Transform { class: r.class, m }.to_row_major()),
        method: Some(r.method),
        matches: r.matches,
        inliers: r.inliers,
        rms_px: r.rms.map(|v| v * reference.to_detail.x_axis.x),
        scores: r.scores.into_iter().collect(),
        photometric: r.by_residual.into_iter().collect(),
        neighbours: 0,
        time_ms: 0.0,
    })
}

/// One look at a frame: its features (descriptors `steered` or not) matched within the
/// settings' gate (or near the predicted shift, [`Settings::predict`]) and fitted, else
/// direct alignment from the translation search.
fn fit_frame(reference: &Reference, frame: &Gray, settings: &Settings, steered: bool, rng: &mut ChaCha8Rng) -> Result<Registered, Failure> {
    let gate = settings.gate * frame.width() as f64;
    let [x0, y0, x1, y1] = reference.target.region();
    // Everything per frame works on the part the focus region can reach (the region plus the
    // gate), plus a descriptor patch and some pyramid margin; `offset` maps that crop's
    // pixels to the frame's.
    let (crop, origin) = crop_around(frame, [x0, y0, x1, y1], gate.ceil() + (PATCH_RADIUS + 8) as f64);
    let offset = DMat3::from_translation(origin);
    let to_crop = offset.inverse();
    // Levels: refinement starts at `refine_from`; the searches' are added where they run.
    let mut pyramid = Pyramid::new(crop, settings.refine_from + 1);
    // Features are matched near the shift the coarse search predicts ([`Settings::predict`]),
    // else over the whole gate.
    let predicted = settings.predict.then(|| predicted_shift(reference, &mut pyramid, to_crop, gate)).flatten();
    let (expected, within) = predicted.as_ref().map_or((DVec2::ZERO, gate), |p| (p.shift, p.within));
    let (src, dst) = matched(reference, pyramid.level(0), origin, expected, within, steered);
    let matches = src.len();
    let feature_fit = if matches >= settings.min_matches {
        match settings.model {
            // The noise level that makes the inlier threshold the 95% bound of the transfer
            // error (t^2 = 5.99 sigma^2 for two degrees of freedom; Hartley & Zisserman 4.7).
            ModelChoice::Auto => {
                let sigma = settings.ransac.inlier_threshold() / 5.99f64.sqrt();
                estimate::select(&ModelClass::ALL, &src, &dst, &settings.ransac, Some(sigma), sigma, rng).map(|s| (s.chosen, s.scores))
            }
            ModelChoice::Fixed(c) => estimate::ransac(c, &src, &dst, &settings.ransac, rng).map(|e| (e, Vec::new())),
        }
        .map_err(|e| e.to_string())
    } else {
        Err(format!("{matches} feature matches, {} needed", settings.min_matches))
    };

    // The feature fit's inliers (frame, reference): the features' say on a class the
    // residual prefers.
    let (mut inlier_src, mut inlier_dst): (Vec<DVec2>, Vec<DVec2>) = (Vec::new(), Vec::new());
    let mut registered = match feature_fit {
        Ok((est, scores)) => {
            let class = est.transform.class;
            let inliers = est.inliers.len();
            (inlier_src, inlier_dst) = est.inliers.iter().map(|&i| (src[i], dst[i])).unzip();
            let rms = Some(est.rms);
            let init = to_crop * est.transform.inverse().ok_or(Failure { kind: FailureKind::Inconsistent, detail: "feature fit is singular".into() })?.m;
            // Refine. Keep the feature fit only when refinement fails, or both moves the region
            // farther than the inlier threshold allows and scores a worse photometric residual
            // than the feature fit (a refinement that wandered off); a small move is trusted
            // even when noise makes the residuals too close to compare.
            let refined = align::align(&reference.target, &pyramid, class, init, settings.refine_from, &settings.direct);
            let rect = [x0, y0, x1 - x0, y1 - y0];
            let feature_fit = Transform { class, m: est.transform.m };
            let trusted = |a: &align::Aligned, m: &DMat3| {
                corner_error(&Transform { class, m: *m }, &feature_fit, rect) <= settings.ransac.inlier_threshold() || {
                    // The residual the feature fit itself scores (one pass at level 0).
                    let start = align::align(&reference.target, &pyramid, class, init, 0, &settings.direct.iterations(1));
                    start.is_ok_and(|s| a.residual <= s.start_residual)
                }
            };
            let refined = refined.ok().map(|a| (a, (offset * a.warp).inverse())).filter(|(a, m)| m.is_finite() && trusted(a, m));
            // A fit on a few inliers can be right about their corner of the region and wrong
            // about the rest (a 20-40 degree turn of graf gave 23-28 px off with 10 inliers):
            // what the whole region says is the last word, as on the featureless path.
            // (With direct refinement off, zero steps measure nothing: one step at level 0 does.)
            let left = refined.as_ref().map(|(a, _)| a.residual).filter(|r| r.is_finite()).or_else(|| {
                align::align(&reference.target, &pyramid, class, init, 0, &settings.direct.iterations(1)).ok().map(|s| s.start_residual)
            });
            if let Some(r) = left.filter(|&r| r > MAX_RESIDUAL) {
                return Err(Failure { kind: FailureKind::NotAligned, detail: format!("the {} fit on {inliers} of {} matches leaves a residual of {r:.2} over the region (at most {MAX_RESIDUAL})", class.name(), matches) });
            }
            match refined {
                Some((_, m)) => Registered { to_ref: m, class, method: Method::FeaturesDirect, matches, inliers, rms, scores, by_residual: Vec::new() },
                None => Registered { to_ref: est.transform.m, class, method: Method::Features, matches, inliers, rms, scores, by_residual: Vec::new() },
            }
        }
        Err(why) => {
            // Direct alignment alone: the camera translates, so `auto` means translation here.
            let class = match settings.model {
                ModelChoice::Auto => ModelClass::Translation,
                ModelChoice::Fixed(c) => c,
            };
            let aligned = |pyramid: &Pyramid<1>, start: DMat3, level: usize| align::align(&reference.target, pyramid, class, start, level, &settings.direct);
            // From the prediction's search where there was one (the features near it gave no
            // fit: a low-texture region); where that does not align, as without one.
            let from_prediction = predicted.and_then(|p| aligned(&pyramid, p.start, p.level).ok()).filter(|a| a.residual <= MAX_RESIDUAL);
            let a = match from_prediction {
                Some(a) => a,
                None => {
                    // Search on the coarsest level (at most 2) where the region still spans 12
                    // pixels.
                    let level = coarsest_level((x1 - x0).min(y1 - y0), 12.0, 2).unwrap_or(0);
                    let (start, ncc, runner_up) = search(reference, &mut pyramid, to_crop, gate, level);
                    if !clear_peak(ncc, runner_up) {
                        // The region's own intensity steps say whether it has texture at all; a
                        // good but not unique peak is a repeating pattern; otherwise the frame
                        // does not show it (however many chance feature matches there were).
                        let kind = if reference.texture < PLAIN_REGION {
                            FailureKind::LittleTexture
                        } else if ncc >= 0.5 {
                            FailureKind::Repeats
                        } else {
                            FailureKind::NoMatch
                        };
                        let detail = format!("mean step {:.1} grey levels in the region, {why}; direct search found no unique match (best correlation {ncc:.2}, runner-up {runner_up:.2})", reference.texture);
                        return Err(Failure { kind, detail });
                    }
                    let not_aligned = |detail| Failure { kind: FailureKind::NotAligned, detail };
                    let a = aligned(&pyramid, start, level).map_err(|e| not_aligned(format!("{why}; {e}")))?;
                    if a.residual > MAX_RESIDUAL {
                        return Err(not_aligned(format!("{why}; direct alignment left a residual of {:.2}", a.residual)));
                    }
                    a
                }
            };
            Registered { to_ref: (offset * a.warp).inverse(), class, method: Method::Direct, matches, inliers: 0, rms: None, scores: Vec::new(), by_residual: Vec::new() }
        }
    };
    if settings.by_residual && settings.model == ModelChoice::Auto {
        // A class richer than the fit's that moves the inliers farther from their matches is
        // fitting something else than their surface (a depth edge in the region: on
        // Middlebury Art the residual's affine map was 0.96 px off, the translation 0.52, and
        // it moved the inliers' RMS from 0.81 to 1.18 px).
        let n = inlier_src.len().max(1) as f64;
        let spread = |m: &DMat3| (residuals(m, &inlier_src, &inlier_dst).map(|r| r * r).sum::<f64>() / n).sqrt();
        let base = spread(&registered.to_ref);
        let mut scored = by_residual(reference, &pyramid, offset, registered.to_ref, settings);
        // Within the RMS's own sampling error (about 1 / sqrt(n) of it over n inliers): on the
        // synthetic slant the right class moves it by 1-2%, on Art the wrong one by 45%. (The
        // featureless path has no inliers: no say.)
        let allowed = base * (1.0 + 1.0 / n.sqrt());
        scored.retain(|(c, m, _)| c.params() <= registered.class.params() || spread(m) <= allowed);
        // The best class, when it is another, aligned to convergence from where its scoring
        // ended.
        if let Some(&(class, m, _)) = scored.iter().min_by(|a, b| a.2.total_cmp(&b.2)).filter(|b| b.0 != registered.class) {
            let a = align::align(&reference.target, &pyramid, class, to_crop * m.inverse(), 0, &settings.direct);
            if let Some(m) = a.ok().filter(|a| a.residual <= MAX_RESIDUAL).map(|a| (offset * a.warp).inverse()).filter(|m| m.is_finite()) {
                (registered.class, registered.to_ref) = (class, m);
            }
        }
        registered.by_residual = scored.into_iter().map(|(c, _, score)| (c, score)).collect();
    }
    Ok(registered)
}

/// The part of `frame` within `margin` pixels of the box `[x0, y0, x1, y1]` (frame pixels),
/// clipped to the frame, and its origin in the frame.
fn crop_around(frame: &Gray, [x0, y0, x1, y1]: [f64; 4], margin: f64) -> (Gray, DVec2) {
    let (w, h) = (frame.width() as f64, frame.height() as f64);
    let [cx0, cy0, cx1, cy1] = [(x0 - margin).clamp(0.0, w), (y0 - margin).clamp(0.0, h), (x1 + margin + 1.0).clamp(0.0, w), (y1 + margin + 1.0).clamp(0.0, h)].map(|v| v as usize);
    (frame.crop(cx0, cy0, cx1, cy1), DVec2::new(cx0 as f64, cy0 as f64))
}

/// The reference features' matches in a frame, within `gate` pixels of the displacement
/// `expected` (frame pixels less reference pixels): (frame, reference) positions. Corners
/// are kept only where a match can be: within the gate of the region moved by `expected`
/// (its features lie at most a pixel and a half outside it). They are found on the cells of
/// the crop's grid that meet that zone (the grid stays where it is, so each cell keeps its
/// corners): the matches are the same, and the crop's outer ring cost a quarter of the
/// descriptors and half the corner response on a small region. `crop` is the frame's crop at
/// `origin`.
fn matched(reference: &Reference, crop: &Gray, origin: DVec2, expected: DVec2, gate: f64, steered: bool) -> (Vec<DVec2>, Vec<DVec2>) {
    let [x0, y0, x1, y1] = reference.target.region();
    let reach = gate + 2.0;
    let (lo, hi) = (DVec2::new(x0 - reach, y0 - reach) + expected, DVec2::new(x1 + reach, y1 + reach) + expected);
    let zone = [lo.x - origin.x, lo.y - origin.y, hi.x - origin.x, hi.y - origin.y];
    let corners: Vec<(DVec2, i32)> = features::detect_near(crop, [0, 0, crop.width(), crop.height()], Some(zone), &reference.detector)
        .into_iter()
        .filter(|(p, _)| (*p + origin).cmpge(lo).all() && (*p + origin).cmple(hi).all())
        .collect();
    // Described on the part of the crop their patches cover (the box sums over all of it
    // were a tenth of a `fast` frame); the box filter's own border stays outside it, so the
    // descriptors are the same.
    let m = (PATCH_RADIUS + 4) as f64;
    let [sx0, sy0] = [(zone[0] - m).max(0.0), (zone[1] - m).max(0.0)].map(|v| v.floor() as usize);
    let [sx1, sy1] = [(zone[2] + m + 1.0).min(crop.width() as f64), (zone[3] + m + 1.0).min(crop.height() as f64)].map(|v| v.max(0.0).ceil() as usize);
    let (sx0, sy0) = (sx0.min(sx1), sy0.min(sy1));
    let part = crop.crop(sx0, sy0, sx1, sy1);
    let at = DVec2::new(sx0 as f64, sy0 as f64);
    // Only the corners within the matching gate of a reference feature can match (positions
    // as the matcher sees them: frame pixels less the expected displacement); the others are
    // not described (on the cotton face, 4 in 10 of `fast`'s). The matches are the same:
    // the matcher's candidates are the features within the gate.
    let reference_features = reference.features(steered);
    let to_matched = at + origin - expected;
    let reachable = |p: DVec2| reference_features.iter().any(|r| r.pos.distance_squared(p + to_matched) <= gate * gate);
    let near: Vec<(DVec2, i32)> = corners.iter().map(|&(p, v)| (p - at, v)).filter(|&(p, _)| reachable(p)).collect();
    let mut frame_features = describe_all(&part, &near, steered);
    for f in &mut frame_features {
        f.pos += to_matched;
    }
    features::match_features(reference_features, &frame_features, &Matcher::default().gate(gate))
        .iter()
        .map(|m| (frame_features[m.frame].pos + expected, reference_features[m.reference].pos))
        .unzip()
}

/// The region's displacement in the frame (frame pixels less reference pixels, at its
/// centre) by the translation search over the whole `gate` (pixels; like the featureless
/// search, it looks one step of its level past it) on the coarsest level, 1 to 4, where the
/// region spans 8 pixels, and how far from it a match may be: the search's
/// step there (it finds whole pixels of its level), plus [`PREDICTED_SLACK`] for the map's
/// departure from a shift across the region and the corners' own error. `None` where the
/// search's answer is not clearly one place, or the region too small for a coarse level
/// (matching then takes the whole gate). `pyramid` is the frame's crop, `to_crop` reference
/// pixels to it. (Refining the shift on the finer levels before matching made nothing
/// faster: the search's cost is the level's, and the corners' zone shrank little more.)
fn predicted_shift(reference: &Reference, pyramid: &mut Pyramid<1>, to_crop: DMat3, gate: f64) -> Option<Predicted> {
    let [x0, y0, x1, y1] = reference.target.region();
    let level = coarsest_level((x1 - x0).min(y1 - y0), 8.0, reference.target.pyramid().len() - 1).filter(|&l| l >= 1)?;
    let (start, ncc, runner_up) = search(reference, pyramid, to_crop, gate, level);
    let step = (1u32 << level) as f64;
    let centre = DVec2::new((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let seen = start * centre.extend(1.0);
    let shift = seen.truncate() / seen.z - to_crop.z_axis.truncate() - centre;
    clear_peak(ncc, runner_up).then_some(Predicted { shift, within: step + PREDICTED_SLACK, start, level })
}

/// The translation search ([`align::search_translation`]) for the region in the frame's crop
/// (`pyramid`, built up to `level` here; `to_crop` reference pixels to it) on `level`, over
/// the whole `gate` (pixels) and one step of the level past it: the warp with the best shift,
/// its correlation and the runner-up.
fn search(reference: &Reference, pyramid: &mut Pyramid<1>, to_crop: DMat3, gate: f64, level: usize) -> (DMat3, f64, f64) {
    let radius = (gate / (1u32 << level) as f64).ceil() as i32 + 1;
    pyramid.extend_to(level + 1);
    align::search_translation(reference.target.pyramid(), pyramid, reference.target.region(), to_crop, level, radius)
}

/// The coarsest pyramid level, at most `most`, on which a region of `side` pixels (level 0)
/// still spans `least` pixels.
fn coarsest_level(side: f64, least: f64, most: usize) -> Option<usize> {
    (0..=most).rev().find(|&l| side / (1u32 << l) as f64 >= least)
}

/// A translation search's answer is one place: a good correlation, clearly over the
/// runner-up ([`align::search_translation`]).
fn clear_peak(ncc: f64, runner_up: f64) -> bool {
    ncc >= 0.5 && ncc - runner_up >= 0.05
}

/// [`predicted_shift`]'s answer.
struct Predicted {
    /// The region's displacement, frame pixels less reference pixels.
    shift: DVec2,
    /// How far from it a match may be, pixels.
    within: f64,
    /// The search's warp (reference pixels to the crop's) and its level: where direct
    /// alignment starts when the features give no fit.
    start: DMat3,
    level: usize,
}

/// Pixels a match may be off the predicted displacement beyond the search's step: a region's
/// map is a shift only near its centre (Middlebury's slanted regions, a turned frame), and a
/// corner is good to about a pixel.
const PREDICTED_SLACK: f64 = 4.0;

/// The photometric evidence for a class: `m ln(r^2) + k ln(m)`, `r` the direct alignment's
/// normalised residual over the region, `m` the independent samples in it and `k` the
/// class's parameters (BIC with the residual's variance unknown). A parameter must take out a
/// `ln(m) / m` share of the squared residual to be worth it: fitting noise does not, a slant
/// of a tenth of a pixel across the region does.
pub fn photometric_score(class: ModelClass, residual: f64, samples: f64) -> f64 {
    let m = samples.max(1.0);
    m * residual.max(1e-3).powi(2).ln() + class.params() as f64 * m.ln()
}

/// Gauss-Newton steps that score a class.
const SCORE_STEPS: usize = 8;

/// The classes aligned directly on the region, least general first, from the fit `to_ref`
/// (frame to reference pixels; the crop `offset` in the frame): on the finest level
/// (level 1 cost a third less, but lost a slant of a pixel across a small region),
/// [`SCORE_STEPS`] steps, each class started from the least-squares fit of the last
/// one's map of a 3x3 grid over the region (a nested class starts where the simpler one
/// ended). The homography is tried only when the affine map beat the simpler classes.
/// Frame to reference pixels and [`photometric_score`] of each that aligns within
/// [`MAX_RESIDUAL`].
fn by_residual(reference: &Reference, pyramid: &Pyramid<1>, offset: DMat3, to_ref: DMat3, settings: &Settings) -> Vec<(ModelClass, DMat3, f64)> {
    let [x0, y0, x1, y1] = reference.target.region();
    let grid: Vec<DVec2> = (0..9).map(|i| DVec2::new(x0 + (x1 - x0) * (i % 3) as f64 / 2.0, y0 + (y1 - y0) * (i / 3) as f64 / 2.0)).collect();
    let mut last = offset.inverse() * to_ref.inverse(); // reference to crop
    let mut out: Vec<(ModelClass, DMat3, f64)> = Vec::new();
    for class in ModelClass::ALL {
        let affine_won = || out.last().is_some_and(|a| a.0 == ModelClass::Affine && out.iter().all(|o| o.2 >= a.2));
        if class == ModelClass::Homography && !affine_won() {
            break;
        }
        let warp = Transform { class: ModelClass::Homography, m: last };
        let Some(seen) = grid.iter().map(|&p| warp.apply(p)).collect::<Option<Vec<DVec2>>>() else { break };
        let Some(start) = crate::geometry::fit(class, &grid, &seen) else { continue };
        let Ok(a) = align::align(&reference.target, pyramid, class, start, 0, &settings.direct.iterations(SCORE_STEPS)) else { continue };
        let m = (offset * a.warp).inverse();
        if m.is_finite() && a.residual <= MAX_RESIDUAL {
            last = a.warp;
            // Error images are smooth over about 4x4 pixels (bilinear sampling, both images'
            // own blur): counted pixel by pixel, a bias a richer class absorbs looks like
            // evidence (on an exactly affine synthetic slant the homography scored better in
            // half the frames).
            out.push((class, m, photometric_score(class, a.residual, a.pixels as f64 / 16.0)));
        }
    }
    out
}

/// One model class for the whole capture, as `--model auto` chooses it: the class with the
/// least GRIC summed over the frames that scored it and the other simple classes (a
/// sequence's model, Torr 1998); the homography, which a frame fits only where the affine map
/// led ([`estimate::select`]), only where the affine map wins, against it on the frames that
/// fitted both.
/// Chosen frame by frame, a close call goes one way in one frame and the other way in the
/// next, and the focal plane wobbles between views: on the chess light field at 640 px every
/// fixed class stays within 0.15-0.17 px of a map linear in the camera position, the
/// per-frame choice 0.63-0.74 px. Where frames were scored by the residual, those scores
/// decide instead, among the classes each of those frames aligned. `None` when fewer than
/// two frames scored the simple classes.
pub fn settled_class(reports: &[FrameReport]) -> Option<ModelClass> {
    let ok = || reports.iter().filter(|r| r.status == "ok");
    let photometric: Vec<&FrameReport> = ok().filter(|r| !r.photometric.is_empty()).collect();
    if photometric.len() >= 2 {
        let total = |c: &ModelClass| photometric.iter().map(|r| r.photometric.get(c).copied()).sum::<Option<f64>>();
        return ModelClass::ALL.iter().filter_map(|c| Some((*c, total(c)?))).min_by(|a, b| a.1.total_cmp(&b.1)).map(|(c, _)| c);
    }
    // The least summed over the frames that scored all of `classes`; `None` below two frames.
    let least = |classes: &[ModelClass]| {
        let full: Vec<&FrameReport> = ok().filter(|r| classes.iter().all(|c| r.scores.get(c).is_some_and(Option::is_some))).collect();
        let total = |c: &ModelClass| full.iter().map(|r| r.scores[c].expect("scored")).sum::<f64>();
        (full.len() >= 2).then(|| classes.iter().copied().min_by(|a, b| total(a).total_cmp(&total(b)))).flatten()
    };
    use ModelClass::{Affine, Homography, Similarity, Translation};
    match least(&[Translation, Similarity, Affine])? {
        Affine => least(&[Affine, Homography]).or(Some(Affine)),
        c => Some(c),
    }
}

/// With `--model auto`, every registered frame whose class is not the capture's
/// ([`settled_class`]) registered again with that class fixed (`refit(i, settings)` gives
/// frame `i`'s new report, or the error reading it); a frame the settled class cannot
/// register keeps its own answer.
pub fn settle<E>(reports: &mut [FrameReport], settings: &Settings, mut refit: impl FnMut(usize, &Settings) -> Result<FrameReport, E>) -> Result<(), E> {
    let Some(class) = settled_class(reports).filter(|_| settings.model == ModelChoice::Auto) else { return Ok(()) };
    let fixed = Settings { model: ModelChoice::Fixed(class), ..*settings };
    for (i, r) in reports.iter_mut().enumerate() {
        if r.status == "ok" && r.model != Some(class) {
            let again = refit(i, &fixed)?;
            if again.status == "ok" {
                // The per-class scores stay: they are what the choice was made from.
                let (scores, photometric) = (std::mem::take(&mut r.scores), std::mem::take(&mut r.photometric));
                let spent = r.time_ms;
                *r = FrameReport { scores, photometric, time_ms: spent + again.time_ms, ..again };
            }
        }
    }
    Ok(())
}

/// A capture's frames registered in turn on one reference: each frame's report
/// ([`frame_report`]), then the capture's class ([`settle`]) and, with [`Settings::joint`],
/// the maps solved together ([`joint`]).
pub struct Registration<'a> {
    reference: &'a Reference,
    settings: &'a Settings,
    reports: Vec<FrameReport>,
    crops: Option<joint::Crops>,
}

impl<'a> Registration<'a> {
    /// No frame yet.
    pub fn new(reference: &'a Reference, settings: &'a Settings) -> Self {
        Registration { reference, settings, reports: Vec::new(), crops: settings.joint.then(joint::Crops::default) }
    }

    /// Registers the next frame (grey, frame size), named `file`.
    pub fn add(&mut self, frame: &Gray, file: &str) {
        let mut report = frame_report(self.reference, frame, self.settings, file, self.reports.len());
        if let Some(crops) = &mut self.crops {
            let t0 = Instant::now();
            crops.keep(self.reference, frame, &report);
            report.time_ms += t0.elapsed().as_secs_f64() * 1e3;
        }
        self.reports.push(report);
    }

    /// The reports once the capture is settled (`frame(i)` reads frame `i` again for a
    /// refit) and, with [`Settings::joint`], solved together; the solve's time goes to the
    /// registered frames' `time_ms` in equal parts.
    pub fn finish<G: Borrow<Gray>, E>(self, mut frame: impl FnMut(usize) -> Result<G, E>) -> Result<Vec<FrameReport>, E> {
        let Registration { reference, settings, mut reports, crops } = self;
        let files: Vec<String> = reports.iter().map(|r| r.file.clone()).collect();
        settle(&mut reports, settings, |i, fixed| frame(i).map(|f| frame_report(reference, f.borrow(), fixed, &files[i], i)))?;
        if let Some(crops) = crops {
            let t0 = Instant::now();
            crops.solve(reference, &mut reports, settings);
            let ok = reports.iter().filter(|r| r.status == "ok").count();
            let each = t0.elapsed().as_secs_f64() * 1e3 / ok.max(1) as f64;
            reports.iter_mut().filter(|r| r.status == "ok").for_each(|r| r.time_ms += each);
        }
        Ok(reports)
    }
}

/// Registers every frame of `session` on `focus`; `progress` is called after each frame.
pub fn register(session: &Session, focus: Region, settings: &Settings, mut progress: impl FnMut(usize, usize)) -> Result<Report, RegisterError> {
    let (dw, dh) = session.detail_size();
    focus.check("focus region", (dw, dh), session.frame_size())?;
    let started = Instant::now();
    let detail = session.load_detail()?.to_gray();
    let reference = Reference::new(&detail, session.frame_size(), focus, settings);
    drop(detail);
    let prepared = started.elapsed().as_secs_f64() * 1e3;
    let mut registration = Registration::new(&reference, settings);
    for i in 0..session.len() {
        let gray = session.load_frame(i)?.to_gray();
        registration.add(&gray, &session.frames()[i].file);
        progress(i + 1, session.len());
    }
    let frames = registration.finish(|i| session.load_frame(i).map(|f| f.to_gray()))?;
    let total_ms = prepared + frames.iter().map(|f| f.time_ms).sum::<f64>();
    Ok(Report { version: 1, detail: Size { width: dw, height: dh }, focus, frames, total_ms })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(model: ModelClass, scores: [f64; 4]) -> FrameReport {
        let mut r = FrameReport::failed(Failure { kind: FailureKind::NotAligned, detail: String::new() });
        (r.status, r.error, r.reason, r.model) = ("ok", None, None, Some(model));
        r.scores = ModelClass::ALL.iter().copied().zip(scores.map(Some)).collect();
        r
    }

    #[test]
    fn one_class_for_the_capture_by_the_summed_gric() {
        use ModelClass::{Similarity, Translation};
        // Two frames lean to similarity by a little, one to translation by a lot.
        let mut reports = vec![report(Similarity, [101.0, 100.0, 110.0, 120.0]), report(Similarity, [102.0, 100.0, 110.0, 120.0]), report(Translation, [90.0, 100.0, 110.0, 120.0])];
        assert_eq!(settled_class(&reports), Some(Translation));
        let settings = Settings::preset(Preset::Balanced, ModelChoice::Auto, 1);
        let mut asked = Vec::new();
        let Ok(()) = settle(&mut reports, &settings, |i, fixed| {
            asked.push((i, fixed.model));
            // Frame 1 cannot be registered as a translation: it keeps its own answer.
            Ok::<_, std::convert::Infallible>(if i == 1 { FrameReport::failed(Failure { kind: FailureKind::NotAligned, detail: String::new() }) } else { report(Translation, [0.0; 4]) })
        });
        assert_eq!(asked, [(0, ModelChoice::Fixed(Translation)), (1, ModelChoice::Fixed(Translation))]);
        assert_eq!(reports.iter().map(|r| r.model).collect::<Vec<_>>(), [Some(Translation), Some(Similarity), Some(Translation)]);
        assert_eq!(reports[0].scores[&Translation], Some(101.0), "the scores the choice was made from stay");
        // A fixed model, or a single frame, settles nothing.
        let fixed = Settings { model: ModelChoice::Fixed(Similarity), ..settings };
        let Ok(()) = settle(&mut reports, &fixed, |_, _| -> Result<FrameReport, std::convert::Infallible> { unreachable!("no refit with a fixed model") });
        assert_eq!(settled_class(&reports[..1]), None);
    }

    #[test]
    fn the_capture_takes_the_homography_only_where_the_affine_map_leads() {
        use ModelClass::{Affine, Homography, Translation};
        // Frames the affine map did not lead have no homography score ([`estimate::select`]):
        // they still count among the simpler classes.
        let partial = |scores: [f64; 3]| {
            let mut r = report(Translation, [scores[0], scores[1], scores[2], 0.0]);
            r.scores.remove(&Homography);
            r
        };
        let reports = [partial([90.0, 100.0, 110.0]), partial([90.0, 100.0, 110.0]), report(Affine, [100.0, 100.0, 80.0, 70.0])];
        assert_eq!(settled_class(&reports), Some(Translation), "two frames of three lean to a shift by a lot");
        // Where the affine map wins the capture, the homography is compared on the frames that fitted both.
        let reports = [partial([100.0, 100.0, 80.0]), report(Affine, [100.0, 100.0, 80.0, 70.0]), report(Affine, [100.0, 100.0, 80.0, 75.0])];
        assert_eq!(settled_class(&reports), Some(Homography));
        let reports = [report(Affine, [100.0, 100.0, 80.0, 95.0]), report(Affine, [100.0, 100.0, 80.0, 70.0]), partial([100.0, 100.0, 80.0])];
        assert_eq!(settled_class(&reports), Some(Affine));
        assert_eq!(settled_class(&[partial([100.0, 100.0, 80.0]), partial([100.0, 100.0, 80.0]), report(Affine, [100.0, 100.0, 80.0, 70.0])]), Some(Affine), "one frame with both: the affine map");
    }
}
