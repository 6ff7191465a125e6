//! `aperture bench`: the speed-accuracy sweep of registration on a synthetic capture with
//! exact truth (640x480 frames of a 1280x960 detail, the focus region on the textured box).
//! For each preset: wall time per frame (detect + describe + match + estimate + refine; PNG
//! decoding and the once-per-session reference excluded), median of the repeats, and the
//! focus-region corner error against the true maps.
//!
//! The session is rendered once and cached on disk ([`default_cache`]), so the ARM side
//! (qemu/bench-arm) reads the same frames without paying for rendering under emulation.
//!
//! On a user's own session there is no truth: [`run_session`] reports, per preset, the time
//! and the photometric residual of the focus region instead, so the trade shows for their
//! own scene.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DMat3;
use serde::Serialize;

use crate::geometry::{corner_error, ModelClass, Transform};
use crate::register::{scaling, ModelChoice, Preset, Reference, Region, Registration, Settings};
use crate::raster::{resize, Filter, Gray, Rgb};
use crate::session::{FrameEntry, Mode, Session, SessionError, SessionWriter};
use crate::synthetic::Scene;
use insns::Counter;

pub mod data;
pub mod insns;
pub mod opencv;
pub mod sweep;

/// Scene seed of the benchmark capture.
const SEED: u64 = 42;

/// The benchmark scene: `frames` frames on rings (quick: 8, else 36).
pub fn scene(quick: bool) -> Scene {
    let rings: &[(f64, usize)] = if quick { &[(0.03, 8)] } else { &[(0.02, 8), (0.04, 12), (0.06, 16)] };
    Scene::new(SEED, (1280, 960), 2, rings)
}

/// The focus region: 200x150 detail pixels on the textured box (plane 1).
pub fn focus(scene: &Scene) -> Region {
    let [x, y, w, h] = scene.plane_region(1, 200, 150).expect("the box is visible");
    Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 }
}

/// Opens the cached session of `scene` in `dir`, rendering it first when missing.
pub fn session(scene: &Scene, dir: &Path) -> Result<Session, SessionError> {
    let fits = |s: &Session| s.len() == scene.offsets.len();
    cached_session(dir, fits, || scene.detail(), scene.offsets.len(), |i| scene.frame(i)).map(|(s, _)| s)
}

/// The `device.generator` of a benchmark's capture: the only sessions a benchmark replaces.
const GENERATOR: &str = "aperture bench";

/// Where a benchmark caches its capture `name` by default: the user's cache folder
/// (`$XDG_CACHE_HOME`, else `~/.cache`, else the system's temporary folder), never the
/// folder the command happens to run in.
pub fn default_cache(name: &str) -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME").map(PathBuf::from).filter(|p| p.is_absolute());
    let base = base.or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache"))).unwrap_or_else(std::env::temp_dir);
    base.join("painted-aperture").join(name)
}

/// Opens the complete capture cached in `dir` when `fits` it, else makes it from `detail`
/// and `frame(0..n)`; returns whether it was made. A folder that holds anything a benchmark
/// did not make (a user's capture given as `--session`) is refused, never replaced.
pub fn cached_session(dir: &Path, fits: impl Fn(&Session) -> bool, detail: impl FnOnce() -> Rgb, n: usize, frame: impl Fn(usize) -> Rgb) -> Result<(Session, bool), SessionError> {
    if let Ok(s) = Session::load(dir) {
        if s.is_complete() && s.meta().device.get("generator").and_then(|g| g.as_str()) == Some(GENERATOR) && fits(&s) {
            return Ok((s, false));
        }
    }
    if dir.exists() {
        let index = dir.join(crate::session::INDEX);
        let ours = crate::fsio::read_bounded(&index, crate::session::MAX_INDEX, "a session index")
            .ok()
            .and_then(|b| serde_json::from_slice::<serde_json::Value>(&b).ok())
            .is_some_and(|v| v["device"]["generator"] == GENERATOR);
        if !ours {
            return Err(SessionError::NotACache { path: dir.to_owned() });
        }
        std::fs::remove_dir_all(dir).map_err(|source| SessionError::Io { path: dir.to_owned(), source })?;
    }
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent).map_err(|source| SessionError::Io { path: parent.to_owned(), source })?;
    }
    let mut device = serde_json::Map::new();
    device.insert("generator".into(), GENERATOR.into());
    let mut w = SessionWriter::create(dir, Mode::Spots, device, &detail(), None)?;
    for i in 0..n {
        w.add_frame(&frame(i), FrameEntry { spot: Some(i as u32), ..FrameEntry::default() })?;
    }
    Ok((w.finish()?, true))
}

/// One preset's numbers.
#[derive(Debug, Clone, Serialize)]
pub struct PresetResult {
    /// Preset name.
    pub preset: &'static str,
    /// Frames registered / frames.
    pub registered: usize,
    /// Frames.
    pub frames: usize,
    /// Wall time per frame, ms: median over the repeats of the mean over frames.
    pub ms_per_frame: f64,
    /// ARM instructions per frame (counted under qemu/count --marks, else `None`).
    pub insns_per_frame: Option<f64>,
    /// Median focus-region corner error, detail pixels.
    pub median_error_px: f64,
    /// Worst focus-region corner error, detail pixels.
    pub worst_error_px: f64,
}

/// The preset's name, as the command line spells it.
pub(crate) fn name(p: Preset) -> &'static str {
    match p {
        Preset::Fast => "fast",
        Preset::Balanced => "balanced",
        Preset::Accurate => "accurate",
    }
}

/// `frames` registered by each of `runs` (a reference and its settings) `repeat` times, the
/// runs in turn within each repeat, so that a slow spell of the machine falls on all of them
/// alike and their ratios hold (its speed wanders by up to 2x within a sweep); `each(k)`
/// before each registration pass of run `k`. With a `counter`, each run's first pass is
/// counted in ARM instructions too (under qemu/count --marks).
pub(crate) fn timed(runs: &[(&Reference, &Settings)], frames: &[Gray], repeat: usize, counter: Option<&Counter>, mut each: impl FnMut(usize)) -> Vec<Timed> {
    let mut times = vec![Vec::new(); runs.len()];
    let mut found = vec![Vec::new(); runs.len()];
    let mut insns = vec![None; runs.len()];
    let per_frame = |v: f64| v / frames.len().max(1) as f64;
    for pass in 0..repeat.max(1) {
        for (k, &(reference, settings)) in runs.iter().enumerate() {
            each(k);
            let t0 = Instant::now();
            let (reports, n) = Counter::maybe(counter.filter(|_| pass == 0), || {
                let mut registration = Registration::new(reference, settings);
                for f in frames {
                    registration.add(f, "");
                }
                registration.finish(|i| Ok::<_, std::convert::Infallible>(&frames[i]))
            });
            times[k].push(per_frame(t0.elapsed().as_secs_f64() * 1e3));
            let Ok(reports) = reports;
            found[k] = reports.into_iter().map(|r| r.matrix).collect();
            insns[k] = insns[k].or(n.map(|n| per_frame(n as f64)));
        }
    }
    times
        .into_iter()
        .zip(found)
        .zip(insns)
        .map(|((mut t, f), insns_per_frame)| {
            t.sort_by(f64::total_cmp);
            Timed { ms_per_frame: t[t.len() / 2], insns_per_frame, found: f.into_iter().map(|m| m.map(|m| DMat3::from_cols_array(&m).transpose())).collect() }
        })
        .collect()
}

/// One run's numbers from [`timed`].
pub(crate) struct Timed {
    /// The median over the repeats of the wall time per frame, ms.
    pub ms_per_frame: f64,
    /// ARM instructions per frame (with a counter).
    pub insns_per_frame: Option<f64>,
    /// Each frame's matrix (frame pixels to detail pixels), or `None`.
    pub found: Vec<Option<DMat3>>,
}

/// The first `n` frames of `session`, grey.
pub(crate) fn gray_frames(session: &Session, n: usize) -> Result<Vec<Gray>, SessionError> {
    (0..n).map(|i| session.load_frame(i).map(|f| f.to_gray())).collect()
}

/// The median and the largest of `v` (NaN when empty).
pub(crate) fn median_worst(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    (v.get(v.len() / 2).copied().unwrap_or(f64::NAN), v.last().copied().unwrap_or(f64::NAN))
}

/// Runs `presets` over the session `repeat` times each (with a `counter`, each one's first
/// pass counted in ARM instructions).
pub fn run(scene: &Scene, session: &Session, presets: &[Preset], repeat: usize, counter: Option<&Counter>) -> Result<Vec<PresetResult>, SessionError> {
    let focus = focus(scene);
    let frames = gray_frames(session, session.len())?;
    let detail = session.load_detail()?.to_gray();
    let mut out = Vec::new();
    for &p in presets {
        let settings = Settings::preset(p, ModelChoice::Auto, 1);
        let reference = Reference::new(&detail, session.frame_size(), focus, &settings);
        let Timed { ms_per_frame, insns_per_frame, found } = timed(&[(&reference, &settings)], &frames, repeat, counter, |_| {}).remove(0);
        let errors: Vec<f64> = found
            .iter()
            .enumerate()
            .filter_map(|(i, m)| {
                let truth = Transform { class: ModelClass::Homography, m: DMat3::from_cols_array(&scene.frame_to_detail(i, 1)).transpose() };
                m.map(|m| corner_error(&Transform { class: ModelClass::Homography, m }, &truth, focus.rect()))
            })
            .collect();
        let registered = errors.len();
        let (median_error_px, worst_error_px) = median_worst(errors);
        out.push(PresetResult { preset: name(p), registered, frames: frames.len(), ms_per_frame, insns_per_frame, median_error_px, worst_error_px });
    }
    Ok(out)
}

/// One preset's numbers on a user's session.
#[derive(Debug, Clone, Serialize)]
pub struct SessionResult {
    /// Preset name.
    pub preset: &'static str,
    /// Frames registered / frames.
    pub registered: usize,
    /// Frames.
    pub frames: usize,
    /// Wall time per frame, ms: median over the repeats of the mean over frames.
    pub ms_per_frame: f64,
    /// ARM instructions per frame (counted under qemu/count --marks, else `None`).
    pub insns_per_frame: Option<f64>,
    /// Median over the registered frames of the photometric residual ([`residual`]), grey levels.
    pub median_residual: f64,
    /// The largest of them.
    pub worst_residual: f64,
}

/// Runs `presets` on `focus` of a user's `session`, `repeat` times each (with a `counter`, as
/// [`run`]).
pub fn run_session(session: &Session, focus: Region, presets: &[Preset], repeat: usize, counter: Option<&Counter>) -> Result<Vec<SessionResult>, SessionError> {
    let frames = gray_frames(session, session.len())?;
    let detail = session.load_detail()?.to_gray();
    let small = resize(&detail, session.frame_size().0, session.frame_size().1, Filter::Area);
    let to_detail = scaling(session.frame_size(), session.detail_size());
    let settings: Vec<Settings> = presets.iter().map(|&p| Settings::preset(p, ModelChoice::Auto, 1)).collect();
    let references: Vec<Reference> = settings.iter().map(|s| Reference::new(&detail, session.frame_size(), focus, s)).collect();
    let runs: Vec<(&Reference, &Settings)> = references.iter().zip(&settings).collect();
    let results = timed(&runs, &frames, repeat, counter, |_| {});
    Ok(presets
        .iter()
        .zip(results)
        .map(|(&p, Timed { ms_per_frame, insns_per_frame, found })| {
            let residuals: Vec<f64> = found.iter().zip(&frames).filter_map(|(m, f)| residual(&small, &to_detail, focus, f, m.as_ref()?)).collect();
            let (median_residual, worst_residual) = median_worst(residuals);
            SessionResult { preset: name(p), registered: found.iter().flatten().count(), frames: frames.len(), ms_per_frame, insns_per_frame, median_residual, worst_residual }
        })
        .collect())
}

/// The photometric residual of one registered frame, the same for every preset: over the
/// reference pixels (the detail at frame size, `reference`) whose detail position
/// (`to_detail`) is inside `focus` and whose frame position (through `frame_to_detail`'s
/// inverse) is inside the frame, the frame sampled bilinearly, the best gain and offset
/// fitted (exposure may change between frames), and the RMS of what is left, grey levels.
/// `None` when fewer than 16 pixels are seen or the map is singular.
pub fn residual(reference: &Gray, to_detail: &DMat3, focus: Region, frame: &Gray, frame_to_detail: &DMat3) -> Option<f64> {
    let to_frame = frame_to_detail.inverse() * *to_detail;
    if !to_frame.is_finite() {
        return None;
    }
    let [fx, fy, fw, fh] = focus.rect();
    let (w, h) = (frame.width(), frame.height());
    if w < 2 || h < 2 {
        return None;
    }
    let px = |x: usize, y: usize| frame.as_slice()[y * w + x] as f64;
    // The reference pixels that can fall inside the region (`to_detail` scales and shifts).
    let to_ref = to_detail.inverse();
    let (a, b) = (to_ref * glam::DVec3::new(fx, fy, 1.0), to_ref * glam::DVec3::new(fx + fw, fy + fh, 1.0));
    let span = |lo: f64, hi: f64, n: usize| (lo.floor().max(0.0) as usize).min(n)..(hi.ceil().max(0.0) as usize + 1).min(n);
    let mut pairs = Vec::new();
    for y in span(a.y, b.y, reference.height()) {
        for x in span(a.x, b.x, reference.width()) {
            let d = *to_detail * glam::DVec3::new(x as f64, y as f64, 1.0);
            if !(d.x >= fx && d.x < fx + fw && d.y >= fy && d.y < fy + fh) {
                continue;
            }
            let q = to_frame * glam::DVec3::new(x as f64, y as f64, 1.0);
            let (u, v) = (q.x / q.z, q.y / q.z);
            if !(u >= 0.0 && v >= 0.0 && u <= (w - 1) as f64 && v <= (h - 1) as f64) {
                continue;
            }
            let (x0, y0) = ((u as usize).min(w.saturating_sub(2)), (v as usize).min(h.saturating_sub(2)));
            let (a, b) = (u - x0 as f64, v - y0 as f64);
            let top = px(x0, y0) * (1.0 - a) + px(x0 + 1, y0) * a;
            let bottom = px(x0, y0 + 1) * (1.0 - a) + px(x0 + 1, y0 + 1) * a;
            pairs.push((reference.as_slice()[y * reference.width() + x] as f64, top * (1.0 - b) + bottom * b));
        }
    }
    if pairs.len() < 16 {
        return None;
    }
    let n = pairs.len() as f64;
    let (mr, mf) = (pairs.iter().map(|p| p.0).sum::<f64>() / n, pairs.iter().map(|p| p.1).sum::<f64>() / n);
    let (srr, srf, sff) = pairs.iter().fold((0.0, 0.0, 0.0), |(rr, rf, ff), &(r, f)| (rr + (r - mr) * (r - mr), rf + (r - mr) * (f - mf), ff + (f - mf) * (f - mf)));
    // Least squares of f on r: what the gain cannot explain.
    let left = if srr > 0.0 { sff - srf * srf / srr } else { sff };
    Some((left.max(0.0) / n).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_residual_is_least_at_the_true_map() {
        let scene = Scene::new(7, (320, 240), 2, &[(0.03, 2)]);
        let detail = scene.detail().to_gray();
        let (fw, fh) = scene.frame_size();
        let reference = resize(&detail, fw, fh, Filter::Area);
        let to_detail = scaling((fw, fh), (detail.width(), detail.height()));
        let [x, y, w, h] = scene.plane_region(1, 80, 60).expect("the box is visible");
        let focus = Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
        for i in 0..2 {
            let frame = scene.frame(i).to_gray();
            let truth = DMat3::from_cols_array(&scene.frame_to_detail(i, 1)).transpose();
            let at = |dx: f64| residual(&reference, &to_detail, focus, &frame, &(DMat3::from_translation(glam::DVec2::new(dx, 0.0)) * truth)).expect("the region is seen");
            let (best, off) = (at(0.0), at(3.0));
            // The scene's own floor (resampling, 8-bit rounding) is half a grey level.
            assert!(best < 1.0 && off > 5.0 * best, "frame {i}: {best:.2} at the truth, {off:.2} three pixels off");
        }
        // A frame that does not see the region has no residual.
        let far = DMat3::from_translation(glam::DVec2::new(1e4, 0.0));
        assert_eq!(residual(&reference, &to_detail, focus, &scene.frame(0).to_gray(), &far), None);
    }

    #[test]
    fn the_cache_is_never_the_working_folder_and_a_users_session_is_never_replaced() {
        assert!(default_cache("bench-session").is_absolute());
        let dir = tempfile::tempdir().unwrap();
        let detail = Rgb::from_fn(8, 8, |x, y| [x as u8, y as u8, 0]);
        let mut w = SessionWriter::create(dir.path(), Mode::Spots, Default::default(), &detail, None).unwrap();
        w.add_frame(&detail, FrameEntry::default()).unwrap();
        w.finish().unwrap();
        let before = std::fs::read(dir.path().join("session.json")).unwrap();
        let e = cached_session(dir.path(), |_| false, || detail.clone(), 1, |_| detail.clone()).unwrap_err();
        assert!(matches!(e, SessionError::NotACache { .. }), "{e}");
        assert_eq!(std::fs::read(dir.path().join("session.json")).unwrap(), before);
        // Its own cache it makes, reuses and remakes.
        let cache = dir.path().join("cache");
        assert!(cached_session(&cache, |_| true, || detail.clone(), 2, |_| detail.clone()).unwrap().1);
        assert!(!cached_session(&cache, |s| s.len() == 2, || detail.clone(), 2, |_| detail.clone()).unwrap().1);
        assert!(cached_session(&cache, |s| s.len() == 3, || detail.clone(), 3, |_| detail.clone()).unwrap().1);
    }
}
