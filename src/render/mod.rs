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
//! fronto-parallel planes). The stack's scales span the scene's own depths, through the focal
//! plane (`a = 1`): a depth sweep ([`crate::aperture::Sweep`]) finds each pixel's scale first.

pub mod bench;
mod files;
pub mod preview;
mod report;

use std::borrow::Cow;
use std::time::{Duration, Instant};

use glam::{DMat3, DVec3};

pub use files::{refuse, render_to_files, Outputs};
pub use report::{ApertureFrame, ApertureReport, FailedReport, PlaneReport, RenderReport, Timings};

use crate::aperture::{Accumulator, Aperture, ApertureError, Blend, Cells, Fineness, Spread, Sweep, SWEEP, SWEEP_FRAMES};
use crate::fsio::FsError;
use crate::compose::{self, Matte, MatteKind};
use crate::kernels::WARP_WEIGHT_TOTAL;
use crate::raster::{resize, Filter, Gray, RasterError, Rgb};
use crate::register::{self, FrameReport, Reference, Region, RegisterError, Registration, Settings, Size};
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
    /// How the aperture between the frames is filled.
    pub reconstruct: Reconstruct,
    /// How finely [`Reconstruct::Spread`] samples each frame's cell.
    pub fineness: Fineness,
}

/// How the aperture between the frames is filled ([`crate::aperture::reconstruct`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Reconstruct {
    /// Each frame is one point of the aperture: the plain weighted average (few frames leave
    /// shifted copies of what is out of focus).
    #[default]
    None,
    /// Each frame fills its cell of the aperture, moved by each pixel's parallax (from a
    /// depth sweep): a smooth blur from few frames.
    Spread,
}

impl Reconstruct {
    /// The name in reports and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Reconstruct::None => "none",
            Reconstruct::Spread => "spread",
        }
    }
}

impl RenderSettings {
    /// One plane in focus at `focus`, registered with `register`: every frame in the
    /// aperture, the default (`stack`) matte, one image.
    pub fn new(focus: Region, register: Settings) -> Self {
        RenderSettings { focus, planes: Vec::new(), aperture: Aperture::default(), matte: Matte::default(), register, focus_stack: None, reconstruct: Reconstruct::None, fineness: Fineness::RENDER }
    }
}

/// Most images a focus stack makes: each takes a pass over the frames, so a hundred would
/// take minutes and nothing would be gained over 64 steps of depth.
pub const MAX_FOCUS_STACK: usize = 64;
/// Most extra focal planes: each holds a reference pyramid and an accumulator, and more
/// than a few sharp planes is no longer a shallow depth of field.
pub const MAX_PLANES: usize = 8;

/// Errors that stop a render.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RenderError {
    /// A region is outside the detail image or too small, no frame registered, or the
    /// session is unreadable.
    #[error(transparent)]
    Register(#[from] RegisterError),
    /// The aperture holds no frame, or its radius or shape is wrong.
    #[error(transparent)]
    Aperture(#[from] ApertureError),
    /// A frame or the detail could not be read.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// A focus stack needs 2 to [`MAX_FOCUS_STACK`] images.
    #[error("--focus-stack {0}: a focus stack has 2 to {MAX_FOCUS_STACK} images")]
    Stack(usize),
    /// A focus stack's images each focus on one depth of their own: a --plane has no place.
    #[error("--plane with --focus-stack: each image of a stack is in focus at one depth of its own; use one or the other")]
    StackWithPlanes,
    /// More planes than [`MAX_PLANES`].
    #[error("{0} --plane regions: at most {MAX_PLANES}")]
    Planes(usize),
    /// An image output's name says no type a render writes.
    #[error("{role} {}: unknown image type (use .png, .jpg or .jpeg)", .path.display())]
    OutputType {
        /// The option (`--out`, `--blend-out`, `--matte-out`).
        role: &'static str,
        /// The path given.
        path: std::path::PathBuf,
    },
    /// A JPEG output of a detail larger than a JPEG can be (found before the work, not after).
    #[error("{role} {}: a JPEG is at most {max} pixels a side, and the render is {w}x{h}: write a .png", .path.display(), max = crate::raster::io::JPEG_MAX_SIDE)]
    JpegTooLarge {
        /// The option (`--out`, `--blend-out`, `--matte-out`).
        role: &'static str,
        /// The path given.
        path: std::path::PathBuf,
        /// The render's width.
        w: usize,
        /// Its height.
        h: usize,
    },
    /// An output path is unusable or collides with an input ([`crate::fsio::check_paths`]),
    /// or the report could not be written.
    #[error(transparent)]
    Paths(#[from] FsError),
    /// An output image has no known type or could not be written.
    #[error(transparent)]
    Image(#[from] RasterError),
}

impl RenderSettings {
    /// Every focal region, the focus first, without repeats.
    pub(crate) fn regions(&self) -> Vec<Region> {
        let mut regions = vec![self.focus];
        for p in &self.planes {
            if !regions.contains(p) {
                regions.push(*p);
            }
        }
        regions
    }

    /// Checks everything that can be checked before the work, for a session with this
    /// detail and frame size: regions inside and large enough, counts within their caps,
    /// the aperture radius.
    pub fn check(&self, detail: (usize, usize), frame: (usize, usize)) -> Result<(), RenderError> {
        self.focus.check("focus region", detail, frame)?;
        for p in &self.planes {
            p.check("--plane region", detail, frame)?;
        }
        if self.planes.len() > MAX_PLANES {
            return Err(RenderError::Planes(self.planes.len()));
        }
        if let Some(n) = self.focus_stack.filter(|n| !(2..=MAX_FOCUS_STACK).contains(n)) {
            return Err(RenderError::Stack(n));
        }
        if self.focus_stack.is_some() && !self.planes.is_empty() {
            return Err(RenderError::StackWithPlanes);
        }
        if let Some(r) = self.aperture.radius.filter(|r| !(*r > 0.0 && r.is_finite())) {
            return Err(ApertureError::Radius(r).into());
        }
        Ok(())
    }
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

/// Where each composite goes as soon as it is made (its index, far to near, and the image),
/// so a focus stack never holds more than one.
pub type Sink<'a> = &'a mut dyn FnMut(usize, Rgb) -> Result<(), RenderError>;

/// The frame-to-reference maps of one blend: per frame, reference pixels to frame pixels.
type Maps = Vec<Option<DMat3>>;

/// The frames a render reads: a session on disk, or the frames a capture keeps in memory for
/// its preview ([`InMemory`]: decoding them again would cost more than the render itself).
pub trait Frames {
    /// Detail image width and height.
    fn detail_size(&self) -> (usize, usize);
    /// Width and height shared by all frames.
    fn frame_size(&self) -> (usize, usize);
    /// Number of frames.
    fn len(&self) -> usize;
    /// Always false for frames a render can use.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Frame `i`'s name in reports (a session's frame file).
    fn name(&self, i: usize) -> &str;
    /// The detail image.
    fn detail(&self) -> Result<Rgb, SessionError>;
    /// Frame `i` (0-based).
    fn frame(&self, i: usize) -> Result<Cow<'_, Rgb>, SessionError>;
}

impl Frames for Session {
    fn detail_size(&self) -> (usize, usize) {
        Session::detail_size(self)
    }
    fn frame_size(&self) -> (usize, usize) {
        Session::frame_size(self)
    }
    fn len(&self) -> usize {
        Session::len(self)
    }
    fn name(&self, i: usize) -> &str {
        &self.frames()[i].file
    }
    fn detail(&self) -> Result<Rgb, SessionError> {
        self.load_detail()
    }
    fn frame(&self, i: usize) -> Result<Cow<'_, Rgb>, SessionError> {
        self.load_frame(i).map(Cow::Owned)
    }
}

/// A detail image and frames held in memory, all frames of one size.
#[derive(Debug, Clone)]
pub struct InMemory {
    detail: Rgb,
    frames: Vec<Rgb>,
    names: Vec<String>,
}

impl InMemory {
    /// The detail and the frames, each named `names[i]` in reports.
    ///
    /// # Panics
    /// When the frames differ in size, or `names` is not one a frame.
    pub fn new(detail: Rgb, frames: Vec<Rgb>, names: Vec<String>) -> InMemory {
        assert_eq!(frames.len(), names.len(), "one name a frame");
        assert!(frames.windows(2).all(|w| (w[0].width(), w[0].height()) == (w[1].width(), w[1].height())), "frames of one size");
        InMemory { detail, frames, names }
    }

    /// Adds a frame named `name`.
    ///
    /// # Panics
    /// When it differs in size from the frames before it.
    pub fn push(&mut self, frame: Rgb, name: String) {
        assert!(self.frames.first().is_none_or(|f| (f.width(), f.height()) == (frame.width(), frame.height())), "frames of one size");
        self.frames.push(frame);
        self.names.push(name);
    }

    /// The detail image.
    pub fn detail_image(&self) -> &Rgb {
        &self.detail
    }
}

impl Frames for InMemory {
    fn detail_size(&self) -> (usize, usize) {
        (self.detail.width(), self.detail.height())
    }
    fn frame_size(&self) -> (usize, usize) {
        self.frames.first().map_or((0, 0), |f| (f.width(), f.height()))
    }
    fn len(&self) -> usize {
        self.frames.len()
    }
    fn name(&self, i: usize) -> &str {
        &self.names[i]
    }
    fn detail(&self) -> Result<Rgb, SessionError> {
        Ok(self.detail.clone())
    }
    fn frame(&self, i: usize) -> Result<Cow<'_, Rgb>, SessionError> {
        Ok(Cow::Borrowed(&self.frames[i]))
    }
}

/// Renders `session` with `settings`, keeping every image.
pub fn render(session: &dyn Frames, settings: &RenderSettings, progress: Progress) -> Result<Rendered, RenderError> {
    let mut images = Vec::new();
    let registered = register_planes(session, settings, progress)?;
    let (blend, matte, report) = registered.finish(progress, &mut |_, img| {
        images.push(img);
        Ok(())
    })?;
    Ok(Rendered { images, blend, matte, report })
}

/// A render after its first pass: every frame registered on every focal plane.
pub struct Registered<'a> {
    session: &'a dyn Frames,
    settings: &'a RenderSettings,
    regions: Vec<Region>,
    detail: Rgb,
    reference: Rgb,
    reference_gray: Gray,
    reports: Vec<Vec<FrameReport>>,
    started: Instant,
    loaded: Duration,
    registered: Duration,
}

/// Pass 1 of a render: checks the settings ([`RenderSettings::check`]), then registers
/// every frame on each focal plane.
pub fn register_planes<'a>(session: &'a dyn Frames, settings: &'a RenderSettings, progress: Progress) -> Result<Registered<'a>, RenderError> {
    let started = Instant::now();
    let (fw, fh) = session.frame_size();
    settings.check(session.detail_size(), (fw, fh))?;
    let regions = settings.regions();
    let detail = session.detail()?;
    let reference = resize(&detail, fw, fh, Filter::Area);
    let reference_gray = reference.to_gray();
    let references: Vec<Reference> = {
        let detail_gray = detail.to_gray();
        regions.iter().map(|&r| Reference::new(&detail_gray, (fw, fh), r, &settings.register)).collect()
    };
    let loaded = started.elapsed();
    let t = Instant::now();
    let mut registrations: Vec<Registration> = references.iter().map(|r| Registration::new(r, &settings.register)).collect();
    for i in 0..session.len() {
        let gray = session.frame(i)?.to_gray();
        for registration in &mut registrations {
            registration.add(&gray, session.name(i));
        }
        progress("register", i + 1, session.len());
    }
    let reports = registrations.into_iter().map(|r| r.finish(|i| session.frame(i).map(|f| f.to_gray()))).collect::<Result<Vec<_>, _>>()?;
    Ok(Registered { session, settings, regions, detail, reference, reference_gray, reports, started, loaded, registered: t.elapsed() })
}

impl Registered<'_> {
    /// Pass 2 and compose: aperture weights, warp and accumulate, composite. Each image goes
    /// to `sink` as it is made; returns the last blend (frame resolution), the last matte
    /// and the report.
    pub fn finish(self, progress: Progress, sink: Sink) -> Result<(Rgb, Gray, RenderReport), RenderError> {
        let Registered { session, settings, regions, mut detail, reference, reference_gray, reports, started, loaded, registered } = self;
        // Every region: a plane no frame registers on would be the detail itself, and the
        // matte would keep all of the picture sharp.
        for (k, (frames, region)) in reports.iter().zip(&regions).enumerate() {
            register::check_registered(frames, if k == 0 { "focus region" } else { "--plane region" }, *region)?;
        }
        let (dw, dh) = session.detail_size();
        let (fw, fh) = session.frame_size();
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
        // The focal plane's map of a frame with its parallax scaled by `a`: the map of the plane
        // at `a` times the focal plane's inverse depth, reference pixels to frame pixels.
        let scaled = |m: DMat3, a: f64| inverse_to_ref(&(to_detail + (m - to_detail) * a));
        let first = matrices(0);
        // The regions in reference pixels.
        let boxes: Vec<(usize, usize, usize, usize)> = {
            let (sx, sy) = (fw as f64 / dw as f64, fh as f64 / dh as f64);
            let at = |v: u32, s: f64| (v as f64 * s) as usize;
            regions.iter().map(|r| (at(r.x, sx), at(r.y, sy), at(r.x + r.w, sx), at(r.y + r.h, sy))).collect()
        };
        // The depth sweep at half resolution: over the whole picture for reconstruction and for
        // a focus stack's depths, a pass of its own before the blend; else over the focus
        // regions for the `stack` matte, fed during the blend's pass.
        let t = Instant::now();
        let sweep = |window| Sweep::new(&reference, window);
        let swept = |i: usize| first[i].filter(|_| quantized[i] > 0);
        let add = |sweep: &mut Sweep, i: usize, m: DMat3, frame: &Rgb| sweep.add(frame, &SWEEP.map(|a| scaled(m, a)), quantized[i]);
        let parallax = if settings.reconstruct == Reconstruct::Spread || settings.focus_stack.is_some() {
            // At most SWEEP_FRAMES frames, spread over the aperture. (The focus regions' sweep
            // below reads every frame: the blend's pass decodes them anyway, and its windows
            // are small.)
            let mut whole = sweep((0, 0, fw, fh));
            let few = weights.spread_out(&positions, SWEEP_FRAMES);
            for (n, &i) in few.iter().enumerate() {
                if let Some(m) = swept(i) {
                    add(&mut whole, i, m, &*session.frame(i)?);
                }
                progress("depth", n + 1, few.len());
            }
            Some(whole.finish())
        } else {
            None
        };
        let mut regional = (parallax.is_none() && settings.matte.kind == MatteKind::Stack).then(|| sweep(boxes.iter().fold((fw, fh, 0, 0), |u, b| (u.0.min(b.0), u.1.min(b.1), u.2.max(b.2), u.3.max(b.3)))));
        let mut depth = t.elapsed();
        // A focus stack's parallax scales: the scene's own depth range, through the focal plane.
        let scales: Option<Vec<f64>> = settings.focus_stack.zip(parallax.as_ref()).map(|(n, p)| p.stack(n));
        let jobs: Vec<Maps> = match &scales {
            Some(scales) => scales.iter().map(|&a| first.iter().map(|m| m.map(|m| scaled(m, a))).collect()).collect(),
            None => (0..regions.len()).map(|p| matrices(p).iter().map(|m| m.map(|m| inverse_to_ref(&m))).collect()).collect(),
        };
        // Each image's focus regions, with their own depths (the matte keeps them in focus
        // through those): every plane of a plain image; the focal region, in the stack's image
        // focused on it.
        let subjects: Vec<Vec<usize>> = match &scales {
            Some(scales) => scales.iter().map(|&a| if a == 1.0 { vec![0] } else { Vec::new() }).collect(),
            None => vec![(0..regions.len()).collect()],
        };
        // A pixel whose depth is this much off its region's depths is blurred by about a pixel.
        let margin = 1.0 / (weights.moments(&positions).1 * fw as f64 / dw as f64).max(1e-9);
        let spread = match (settings.reconstruct, &parallax) {
            (Reconstruct::Spread, Some(parallax)) => {
                // The parallax scale each image is focused at: a stack's own, the focal plane's 1,
                // another plane's the median over its region.
                let focus: Vec<f64> = scales.clone().unwrap_or_else(|| boxes.iter().enumerate().map(|(p, &b)| if p == 0 { 1.0 } else { parallax.median(b) }).collect());
                Some((parallax, Cells::new(&settings.aperture.shape, &positions, &weights, settings.fineness), focus))
            }
            _ => None,
        };

        // Pass 2, one image at a time: the planes of one image share a pass over the frames
        // and are combined; each depth of a focus stack takes its own pass, and its image goes
        // out before the next is begun (neither N accumulators nor N images are held).
        let groups: Vec<Vec<usize>> = if settings.focus_stack.is_some() { (0..jobs.len()).map(|j| vec![j]).collect() } else { vec![(0..jobs.len()).collect()] };
        let (mut warped, mut composed) = (Duration::ZERO, Duration::ZERO);
        let mut uncovered = 0;
        let mut last = None;
        let mut in_focus = 0.0;
        for (g, group) in groups.iter().enumerate() {
            let (t, mut swept_here) = (Instant::now(), Duration::ZERO);
            let mut accs: Vec<Blender> = group
                .iter()
                .map(|&j| match &spread {
                    Some((parallax, cells, focus)) => Blender::Spread(Spread::new(parallax, focus[j], cells, fw as f64 / dw as f64)),
                    None => Blender::Plain(Accumulator::new(fw, fh)),
                })
                .collect();
            for i in 0..session.len() {
                if quantized[i] == 0 || group.iter().all(|&j| jobs[j][i].is_none()) {
                    continue;
                }
                let frame = session.frame(i)?;
                for (acc, &j) in accs.iter_mut().zip(group) {
                    if let Some(map) = &jobs[j][i] {
                        acc.add(&frame, map, i, quantized[i]);
                    }
                }
                if let Some((sweep, m)) = regional.as_mut().zip(swept(i)) {
                    let t = Instant::now();
                    add(sweep, i, m, &frame);
                    swept_here += t.elapsed();
                }
                progress("blend", g * session.len() + i + 1, groups.len() * session.len());
            }
            let blends: Vec<Blend> = accs.iter().map(|a| a.finish(&reference)).collect();
            // The sums are not needed past here: freed before the compose's peak.
            drop(accs);
            uncovered = blends.iter().map(|b| b.uncovered).fold(uncovered, usize::max);
            warped += t.elapsed() - swept_here;
            let t = Instant::now();
            let found = regional.take().map(Sweep::finish);
            depth += swept_here + t.elapsed();

            let t = Instant::now();
            let (small, deviation) = combine(&blends, &reference);
            drop(blends);
            let mut evidence = compose::stack_evidence(&reference_gray, &deviation, &settings.matte);
            if let (Some(parallax), MatteKind::Stack) = (parallax.as_ref().or(found.as_ref()), settings.matte.kind) {
                let within: Vec<_> = subjects[g].iter().map(|&p| boxes[p]).collect();
                compose::region_evidence(&mut evidence, parallax, &within, margin);
            }
            drop(found);
            in_focus = evidence.iter().map(|&v| v as f64).sum::<f64>() / evidence.len().max(1) as f64;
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
            let mut out = if g + 1 == groups.len() { std::mem::replace(&mut detail, Rgb::new(0, 0)) } else { detail.clone() };
            compose::composite(&mut out, blend, &matte);
            composed += t.elapsed();
            sink(g, out)?;
            progress("compose", g + 1, groups.len());
            last = Some((small, matte));
        }
        let (blend, matte) = last.expect("at least one image");

        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        let mut report = RenderReport::new(
            Size { width: dw, height: dh },
            &regions,
            reports,
            ApertureReport::new(&settings.aperture, &weights, &positions, session),
            settings.matte,
            (in_focus, uncovered),
            scales,
            Timings { load: ms(loaded), register: ms(registered), depth: ms(depth), warp: ms(warped), compose: ms(composed), total: ms(started.elapsed()) },
        );
        report.reconstruct = settings.reconstruct.name();
        Ok((blend, matte, report))
    }
}

/// One image's accumulation: plain, or reconstructing.
enum Blender<'a> {
    Plain(Accumulator),
    Spread(Spread<'a>),
}

impl Blender<'_> {
    /// Adds frame `i`, `map` its map (reference pixels to frame pixels), with its quantized
    /// `weight` (the spread takes the cells' exact shares).
    fn add(&mut self, frame: &Rgb, map: &DMat3, i: usize, weight: u16) {
        match self {
            Blender::Plain(acc) => acc.add(frame, map, weight),
            Blender::Spread(acc) => acc.add(frame, map, i, weight),
        }
    }

    fn finish(&self, fallback: &Rgb) -> Blend {
        match self {
            Blender::Plain(acc) => acc.finish(fallback),
            Blender::Spread(acc) => acc.finish(fallback),
        }
    }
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
