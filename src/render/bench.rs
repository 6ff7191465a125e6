//! `aperture bench --render`: warp + blend of 640x480 frames, then compose to a 2592x1968
//! detail (a 5-megapixel still over a VGA viewfinder), on a synthetic capture whose maps are
//! known, so registration is left out. Frames are decoded before the clock starts.
//!
//! Peak memory is measured on the real, streaming `render` of the same session (registration
//! included), before this process decodes all frames for the timing: the kernel's high-water
//! mark (`VmHWM` of /proc/self/status).

use std::path::Path;
use std::time::Instant;

use glam::DMat3;
use serde::Serialize;

use crate::aperture::{Accumulator, Aperture};
use crate::compose::{self, Matte};
use crate::kernels::WARP_WEIGHT_TOTAL;
use crate::raster::{resize, Filter, Rgb};
use crate::register::{scaling, ModelChoice, Preset, Region, Settings};
use crate::session::{Session, SessionError};
use crate::synthetic::Scene;

use super::{render, RenderError, RenderSettings};

/// The compose target: a 5-megapixel detail.
pub const DETAIL: (usize, usize) = (2592, 1968);

/// The capture: 640x480 frames of a scene rendered at 2560x1920 (scale 4); 64 frames on
/// three rings, or 8 with `quick`.
pub fn scene(quick: bool) -> Scene {
    let rings: &[(f64, usize)] = if quick { &[(0.03, 8)] } else { &[(0.02, 8), (0.04, 16), (0.06, 40)] };
    Scene::new(43, (2560, 1920), 4, rings)
}

/// Opens the cached session in `dir` (detail resized to [`DETAIL`]), making it when missing.
/// Returns whether it had to be made (then the memory high-water mark includes that).
pub fn session(scene: &Scene, dir: &Path) -> Result<(Session, bool), SessionError> {
    let fits = |s: &Session| s.len() == scene.offsets.len() && s.detail_size() == DETAIL;
    crate::bench::cached_session(dir, fits, || resize(&scene.detail(), DETAIL.0, DETAIL.1, Filter::Bicubic), scene.offsets.len(), |i| scene.frame(i))
}

/// The numbers.
#[derive(Debug, Clone, Serialize)]
pub struct RenderBench {
    /// Frames blended.
    pub frames: usize,
    /// Warp + accumulate + finish of all frames, ms (median of the repeats).
    pub warp_ms: f64,
    /// The same per frame.
    pub warp_ms_per_frame: f64,
    /// Matte + upsample + composite to [`DETAIL`], ms (median).
    pub compose_ms: f64,
    /// Both.
    pub total_ms: f64,
    /// Peak resident memory of a full streaming render of the session, MB (null where
    /// /proc/self/status is missing).
    pub peak_rss_mb: Option<f64>,
}

/// Peak resident set size so far, MB.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status.lines().find_map(|l| l.strip_prefix("VmHWM:"))?.trim().trim_end_matches("kB").trim().parse().ok()?;
    Some(kb / 1024.0)
}

/// Runs the benchmark; `passes` warps only (no compose, no RSS run): the frames added that many
/// times into one accumulation, the instruction-count probe of qemu/bench-render (the
/// difference of two such runs is pure warp + accumulate).
pub fn run(scene: &Scene, session: &Session, repeat: usize, passes: Option<usize>) -> Result<RenderBench, RenderError> {
    let (fw, fh) = session.frame_size();
    let focus = {
        let [x, y, w, h] = scene.plane_region(1, 400, 300).expect("the box is visible");
        let s = DETAIL.0 as f64 / scene.detail_size.0 as f64;
        Region { x: (x as f64 * s) as u32, y: (y as f64 * s) as u32, w: (w as f64 * s) as u32, h: (h as f64 * s) as u32 }
    };
    let peak_rss_mb = if passes.is_none() {
        let settings = RenderSettings::new(focus, Settings::preset(Preset::Fast, ModelChoice::Auto, 1));
        render(session, &settings, &mut |_, _, _| {})?;
        peak_rss_mb()
    } else {
        None
    };
    let detail = session.load_detail()?;
    let reference = resize(&detail, fw, fh, Filter::Area);
    let reference_gray = reference.to_gray();
    let frames: Vec<Rgb> = (0..session.len()).map(|i| session.load_frame(i)).collect::<Result<_, _>>()?;
    // True maps: scene frame -> scene detail, then scene detail -> the resized detail; the
    // blend works in reference pixels (the detail at frame size).
    let to_detail = scaling(scene.detail_size, DETAIL);
    let to_ref = scaling(DETAIL, (fw, fh));
    let positions: Vec<Option<[f64; 2]>> = (0..frames.len()).map(|i| Some(scene.aperture_position(i, 1))).collect();
    // The probe adds the frames `passes` times into one accumulator: its weights share the
    // budget.
    let weights = Aperture::default().weights(&positions)?.quantized(WARP_WEIGHT_TOTAL / passes.unwrap_or(1).max(1) as u16);
    let maps: Vec<DMat3> = (0..frames.len()).map(|i| (to_ref * to_detail * DMat3::from_cols_array(&scene.frame_to_detail(i, 1)).transpose()).inverse()).collect();
    let add_all = |acc: &mut Accumulator| {
        for ((f, m), &w) in frames.iter().zip(&maps).zip(&weights) {
            acc.add(f, m, w);
        }
    };
    let blend = || {
        let mut acc = Accumulator::new(fw, fh);
        add_all(&mut acc);
        acc.finish(&reference)
    };
    if let Some(n) = passes {
        let mut acc = Accumulator::new(fw, fh);
        for _ in 0..n {
            add_all(&mut acc);
        }
        std::hint::black_box(acc.finish(&reference));
        return Ok(RenderBench { frames: frames.len(), warp_ms: 0.0, warp_ms_per_frame: 0.0, compose_ms: 0.0, total_ms: 0.0, peak_rss_mb });
    }
    let matte = Matte::default();
    let (mut warp, mut compose) = (Vec::new(), Vec::new());
    for _ in 0..repeat.max(1) {
        let t = Instant::now();
        let b = blend();
        let deviation = b.deviation(&reference);
        warp.push(t.elapsed().as_secs_f64() * 1e3);
        let mut out = detail.clone();
        let t = Instant::now();
        let evidence = compose::stack_evidence(&reference_gray, &deviation, &matte);
        let m = compose::guided_matte(&evidence, &reference_gray, &detail, &matte);
        compose::composite(&mut out, &b.image, &m);
        compose.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(out);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (warp_ms, compose_ms) = (median(&mut warp), median(&mut compose));
    Ok(RenderBench { frames: frames.len(), warp_ms, warp_ms_per_frame: warp_ms / frames.len() as f64, compose_ms, total_ms: warp_ms + compose_ms, peak_rss_mb })
}
