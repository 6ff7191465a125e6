//! `aperture render`: registration, aperture, blend and composite, end to end.
//!
//! Two passes over the frames, so no frame is held longer than it takes to use it: the
//! first registers every frame on each focal plane (the aperture weights need every frame's
//! position before any frame is blended: density compensation looks at all of them), the
//! second warps each frame into one accumulator per plane. Then, at frame resolution, the
//! planes' blends are combined per pixel (each weighted by how well its frames agree there,
//! so every plane's region comes from the blend that is sharp on it), the blend is upsampled
//! to the detail resolution, and the matte composes it with the detail image.
//!
//! Refocusing needs no recapture: any region can be a focal plane. A focus stack sweeps depth
//! without registering again: the camera translates, so the map of a plane at inverse depth
//! `a / Z` is the focal plane's map with its parallax scaled by `a` (exact for
//! fronto-parallel planes), from `a = 0` (infinity) to `a = 2` (half the focal distance).

pub mod bench;
mod report;

use std::time::Instant;

use glam::{DMat3, DVec3};

pub use report::{ApertureFrame, ApertureReport, PlaneReport, RenderReport, Timings};

use crate::aperture::{Accumulator, Aperture, ApertureError, Blend};
use crate::compose::{self, Matte, MatteKind};
use crate::kernels::WARP_WEIGHT_TOTAL;
use crate::raster::{resize, Filter, Gray, Rgb};
use crate::register::{self, FrameReport, Reference, Region, RegisterError, Settings, Size};
use crate::session::{Session, SessionError};

/// Everything a render is asked for.
#[derive(Debug, Clone)]
pub struct RenderSettings {
    /// The focal plane's region (detail pixels).
    pub focus: Region,
    /// More regions to keep in focus at once.
    pub planes: Vec<Region>,
    /// Which frames, weighted how.
    pub aperture: Aperture,
    /// The matte.
    pub matte: Matte,
    /// Registration.
    pub register: Settings,
    /// Instead of one image, this many refocused images sweeping depth.
    pub focus_stack: Option<usize>,
}

impl RenderSettings {
    /// One plane in focus at `focus`, registered with `register`: every frame in the
    /// aperture, the default (`stack`) matte, one image.
    pub fn new(focus: Region, register: Settings) -> Self {
        RenderSettings { focus, planes: Vec::new(), aperture: Aperture::default(), matte: Matte::default(), register, focus_stack: None }
    }
}

/// Errors that stop a render.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A region is outside the detail image, or the session is unreadable.
    #[error(transparent)]
    Register(#[from] RegisterError),
    /// The aperture holds no frame.
    #[error(transparent)]
    Aperture(#[from] ApertureError),
    /// A frame or the detail could not be read.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A focus stack of fewer than two images sweeps nothing.
    #[error("focus stack of {0} images: at least 2 needed")]
    Stack(usize),
}

/// What a render made.
#[derive(Debug, Clone)]
pub struct Rendered {
    /// The composites: one, or the focus stack from far to near.
    pub images: Vec<Rgb>,
    /// The (last) blend at the frames' resolution ([`Rendered::enlarged_blend`] for the
    /// detail's).
    pub blend: Rgb,
    /// The (last) matte at the detail resolution.
    pub matte: Gray,
    /// The report.
    pub report: RenderReport,
}

impl Rendered {
    /// The blend enlarged to the detail's resolution (the matte's), as it went into the
    /// composite.
    pub fn enlarged_blend(&self) -> Rgb {
        compose::enlarge(&self.blend, self.matte.width(), self.matte.height())
    }
}

/// Progress of a render: stage name, done, total.
pub type Progress<'a> = &'a mut dyn FnMut(&str, usize, usize);

/// The frame-to-reference maps of one blend: per frame, reference pixels to frame pixels.
type Maps = Vec<Option<DMat3>>;

/// Renders `session` with `settings`.
pub fn render(session: &Session, settings: &RenderSettings, progress: Progress) -> Result<Rendered, RenderError> {
    let started = Instant::now();
    let (dw, dh) = session.detail_size();
    let (fw, fh) = session.frame_size();
    let mut regions = vec![settings.focus];
    for p in &settings.planes {
        if !regions.contains(p) {
            regions.push(*p);
        }
    }
    for r in &regions {
        r.check(dw, dh)?;
    }
    if let Some(n) = settings.focus_stack.filter(|&n| n < 2) {
        return Err(RenderError::Stack(n));
    }
    let mut detail = session.load_detail()?;
    let reference = resize(&detail, fw, fh, Filter::Area);
    let reference_gray = reference.to_gray();
    let references: Vec<Reference> = {
        let detail_gray = detail.to_gray();
        regions.iter().map(|&r| Reference::new(&detail_gray, (fw, fh), r, &settings.register)).collect()
    };
    let loaded = started.elapsed();

    // Pass 1: registration on every plane.
    let t = Instant::now();
    let mut reports: Vec<Vec<FrameReport>> = vec![Vec::with_capacity(session.len()); regions.len()];
    for i in 0..session.len() {
        let gray = session.load_frame(i)?.to_gray();
        for (p, reference) in references.iter().enumerate() {
            reports[p].push(register::frame_report(reference, &gray, &settings.register, session, i));
        }
        progress("register", i + 1, session.len());
    }
    let registered = t.elapsed();

    // Frame pixels to detail pixels, and the plain scaling a frame at the detail's viewpoint has.
    let to_detail = register::scaling((fw, fh), (dw, dh));
    let to_ref = to_detail.inverse();
    let matrices = |p: usize| -> Vec<Option<DMat3>> { reports[p].iter().map(|f| f.matrix.map(|m| DMat3::from_cols_array(&m).transpose())).collect() };
    let centre = DVec3::new((fw as f64 - 1.0) / 2.0, (fh as f64 - 1.0) / 2.0, 1.0);
    let positions: Vec<Option<[f64; 2]>> = matrices(0)
        .iter()
        .map(|m| m.map(|m| {
            let (a, b) = (m * centre, to_detail * centre);
            [a.x / a.z - b.x, a.y / a.z - b.y]
        }))
        .collect();
    let weights = settings.aperture.weights(&positions)?;
    let quantized = weights.quantized(WARP_WEIGHT_TOTAL);
    let inverse_to_ref = |m: &DMat3| (to_ref * *m).inverse();
    // A focus stack's parallax scales, 0 (the detail's viewpoint) to 2.
    let scales: Option<Vec<f64>> = settings.focus_stack.map(|n| (0..n).map(|k| 2.0 * k as f64 / (n - 1) as f64).collect());
    let jobs: Vec<Maps> = match &scales {
        Some(scales) => {
            let first = matrices(0);
            scales.iter().map(|&a| first.iter().map(|m| m.map(|m| inverse_to_ref(&(to_detail + (m - to_detail) * a)))).collect()).collect()
        }
        None => (0..regions.len()).map(|p| matrices(p).iter().map(|m| m.map(|m| inverse_to_ref(&m))).collect()).collect(),
    };

    // Pass 2: warp and accumulate. Planes share a pass; a focus stack's depths each take one
    // (a stack of accumulators would hold N of them in memory).
    let t = Instant::now();
    let groups: Vec<Vec<usize>> = if settings.focus_stack.is_some() { (0..jobs.len()).map(|j| vec![j]).collect() } else { vec![(0..jobs.len()).collect()] };
    let mut blends: Vec<Blend> = Vec::with_capacity(jobs.len());
    for (g, group) in groups.iter().enumerate() {
        let mut accs: Vec<Accumulator> = group.iter().map(|_| Accumulator::new(fw, fh)).collect();
        for i in 0..session.len() {
            if quantized[i] == 0 || group.iter().all(|&j| jobs[j][i].is_none()) {
                continue;
            }
            let frame = session.load_frame(i)?;
            for (acc, &j) in accs.iter_mut().zip(group) {
                if let Some(map) = &jobs[j][i] {
                    acc.add(&frame, map, quantized[i]);
                }
            }
            progress("blend", g * session.len() + i + 1, groups.len() * session.len());
        }
        blends.extend(accs.iter().map(|a| a.finish(&reference)));
    }
    let warped = t.elapsed();

    // Compose.
    let t = Instant::now();
    let images_wanted = settings.focus_stack.unwrap_or(1);
    let mut images = Vec::with_capacity(images_wanted);
    let mut last = None;
    let uncovered = blends.iter().map(|b| b.uncovered).max().unwrap_or(0);
    let mut measures = (0.0, 0);
    for k in 0..images_wanted {
        let (small, deviation) = match settings.focus_stack {
            Some(_) => (blends[k].image.clone(), blends[k].deviation(&reference)),
            None => combine(&blends, &reference),
        };
        let evidence = compose::stack_evidence(&reference_gray, &deviation, &settings.matte);
        measures = (evidence.iter().map(|&v| v as f64).sum::<f64>() / evidence.len().max(1) as f64, uncovered);
        // The `stack` matte composes from the blend as it is (enlarged a row at a time); the
        // `seed` matte compares with the enlarged blend, which then goes in whole.
        let enlarged;
        let (matte, blend) = match settings.matte.kind {
            MatteKind::Stack => (compose::guided_matte(&evidence, &reference_gray, &detail, &settings.matte), &small),
            MatteKind::Seed => {
                enlarged = compose::enlarge(&small, dw, dh);
                (compose::seed_matte(&detail, &enlarged, &settings.matte), &enlarged)
            }
        };
        // The last image may take the detail itself (no copy of 3 bytes a detail pixel).
        let mut out = if k + 1 == images_wanted { std::mem::replace(&mut detail, Rgb::new(0, 0)) } else { detail.clone() };
        compose::composite(&mut out, blend, &matte);
        images.push(out);
        progress("compose", k + 1, images_wanted);
        last = Some((small, matte));
    }
    let (blend, matte) = last.expect("at least one image");
    let composed = t.elapsed();

    let ms = |d: std::time::Duration| d.as_secs_f64() * 1e3;
    let report = RenderReport::new(
        Size { width: dw, height: dh },
        &regions,
        reports,
        ApertureReport::new(&settings.aperture, &weights, &positions, session),
        settings.matte,
        measures,
        scales,
        Timings { load: ms(loaded), register: ms(registered), warp: ms(warped), compose: ms(composed), total: ms(started.elapsed()) },
    );
    Ok(Rendered { images, blend, matte, report })
}

/// One blend from the planes' blends: per pixel, each plane weighted by how well its frames
/// agree with the reference there (`1 / (deviation + 25)`: a plane that is sharp there
/// dominates; where all disagree alike, they mix evenly), and the least deviation, which the
/// matte reads.
fn combine(blends: &[Blend], reference: &Rgb) -> (Rgb, Vec<f32>) {
    let deviations: Vec<Vec<f32>> = blends.iter().map(|b| b.deviation(reference)).collect();
    if let [one] = blends {
        return (one.image.clone(), deviations.into_iter().next().expect("one blend"));
    }
    let first = &blends[0].image;
    let n = first.width() * first.height();
    let mut image = first.clone();
    let mut least = vec![0f32; n];
    let mut w = vec![0f32; blends.len()];
    for (i, s) in least.iter_mut().enumerate() {
        for (w, d) in w.iter_mut().zip(&deviations) {
            *w = 1.0 / (d[i] + 25.0);
        }
        let total: f32 = w.iter().sum();
        for c in 0..3 {
            let v: f32 = blends.iter().zip(&w).map(|(b, w)| b.image.as_slice()[3 * i + c] as f32 * w).sum();
            image.as_mut_slice()[3 * i + c] = (v / total).round().clamp(0.0, 255.0) as u8;
        }
        *s = deviations.iter().map(|d| d[i]).fold(f32::INFINITY, f32::min);
    }
    (image, least)
}
