//! `aperture bench`: the speed-accuracy sweep of registration on a synthetic capture with
//! exact truth (640x480 frames of a 1280x960 detail, the focus region on the textured box).
//! For each preset: wall time per frame (detect + describe + match + estimate + refine; PNG
//! decoding and the once-per-session reference excluded), median of the repeats, and the
//! focus-region corner error against the true maps.
//!
//! The session is rendered once and cached on disk ([`default_cache`]), so the ARM side
//! (qemu/bench-arm) reads the same frames without paying for rendering under emulation.

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DMat3;
use serde::Serialize;

use crate::geometry::{corner_error, ModelClass, Transform};
use crate::register::{register_frame, ModelChoice, Preset, Reference, Region, Settings};
use crate::raster::Rgb;
use crate::session::{FrameEntry, Mode, Session, SessionError, SessionWriter};
use crate::synthetic::Scene;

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
    /// Median focus-region corner error, detail pixels.
    pub median_error_px: f64,
    /// Worst focus-region corner error, detail pixels.
    pub worst_error_px: f64,
}

/// Runs `presets` over the session `repeat` times each. With `register` false, only decodes
/// the frames and prepares the reference: the baseline an instruction count subtracts.
pub fn run(scene: &Scene, session: &Session, presets: &[Preset], repeat: usize, register: bool) -> Result<Vec<PresetResult>, SessionError> {
    let focus = focus(scene);
    let frames: Vec<_> = (0..session.len()).map(|i| session.load_frame(i).map(|f| f.to_gray())).collect::<Result<_, _>>()?;
    let detail = session.load_detail()?.to_gray();
    let mut out = Vec::new();
    for &p in presets {
        let settings = Settings::preset(p, ModelChoice::Auto, 1);
        let reference = Reference::new(&detail, session.frame_size(), focus, &settings);
        if !register {
            continue;
        }
        let mut times = Vec::new();
        let mut errors = Vec::new();
        let mut registered = 0;
        for _ in 0..repeat.max(1) {
            errors.clear();
            registered = 0;
            let t0 = Instant::now();
            for (i, f) in frames.iter().enumerate() {
                if let Ok(r) = register_frame(&reference, f, &settings, i) {
                    registered += 1;
                    let est = Transform::from_row_major(ModelClass::Homography, r.matrix.expect("ok frames have a matrix"));
                    let truth = Transform { class: ModelClass::Homography, m: DMat3::from_cols_array(&scene.frame_to_detail(i, 1)).transpose() };
                    errors.push(corner_error(&est, &truth, focus.rect()));
                }
            }
            times.push(t0.elapsed().as_secs_f64() * 1e3 / frames.len() as f64);
        }
        times.sort_by(f64::total_cmp);
        errors.sort_by(f64::total_cmp);
        out.push(PresetResult {
            preset: match p {
                Preset::Fast => "fast",
                Preset::Balanced => "balanced",
                Preset::Accurate => "accurate",
            },
            registered,
            frames: frames.len(),
            ms_per_frame: times[times.len() / 2],
            median_error_px: errors.get(errors.len() / 2).copied().unwrap_or(f64::NAN),
            worst_error_px: errors.last().copied().unwrap_or(f64::NAN),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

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
