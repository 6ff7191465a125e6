//! The sweep's data sets and the one registration error (DESIGN.md, Measures) each is scored by.
//!
//! A data set is a session, a focus region and what is known of the truth there: exact maps
//! (the synthetic scene, graf's homographies), the camera positions of a planar gantry (chess,
//! cotton: the maps of one surface are linear in the camera position), per-pixel
//! correspondences (Middlebury's disparity, the synthetic slanted and curved surfaces), or
//! nothing (the handheld video: the photometric residual instead). Sessions of files that are
//! not sessions are made once in the bench's cache folder.

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec2, DVec3};

use crate::raster::{io as rio, Gray, RasterError, Rgb};
use crate::register::Region;
use crate::session::{import, ImportOptions, Session, SessionError};
use crate::synthetic::{Scene, Surface};

/// What is known of the maps of a data set's frames.
#[derive(Debug, Clone)]
pub enum Truth {
    /// Exact maps, frame pixels to detail pixels, one per frame.
    Maps(Vec<DMat3>),
    /// Each frame's camera position on a planar gantry (any unit).
    Gantry(Vec<[f64; 2]>),
    /// Per frame, true correspondences `(frame point, detail point)` over the focus region.
    Points(Vec<Vec<(DVec2, DVec2)>>),
    /// Nothing: scored by the photometric residual ([`super::residual`]).
    Photometric,
}

/// A session, its focus region and its truth.
#[derive(Debug)]
pub struct DataSet {
    /// Short name (`cotton-face`).
    pub name: String,
    /// The frames.
    pub session: Session,
    /// Focus region, detail pixels.
    pub focus: Region,
    /// What the error is measured against.
    pub truth: Truth,
    /// A stress test beyond what a capture does (graf's 20-40 degree turns): in the tables,
    /// not in the Pareto front.
    pub stress: bool,
}

/// Why a data set could not be made.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// A session could not be read or made.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// An image could not be read.
    #[error(transparent)]
    Raster(#[from] RasterError),
    /// A truth file could not be read.
    #[error("{path}: {why}")]
    Truth {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
    },
}

/// Where the data is: the repository's tests/data, ../shared/data (either may be missing),
/// and the cache the made sessions go to.
#[derive(Debug, Clone)]
pub struct Sources {
    /// The repository's test data.
    pub tests: PathBuf,
    /// The larger real sets.
    pub shared: PathBuf,
    /// Where made sessions are kept.
    pub cache: PathBuf,
}

fn region(x: u32, y: u32, w: u32, h: u32) -> Region {
    Region { x, y, w, h }
}

/// The name of every data set [`data_sets`] makes, in its order (for `--sets`).
pub const NAMES: [&str; 16] = [
    "synthetic", "synthetic-slant", "synthetic-curve", "chess-pawn", "graf", "middlebury-art", "middlebury-teddy", "middlebury-books", "middlebury-dolls", "middlebury-cones", "cotton-face",
    "cotton-collar", "cotton-wall", "chess640", "handheld-book", "handheld-grass",
];

/// Every data set found in `src` that is `wanted` by name (quick: the synthetic captures'
/// 8-frame versions), and a line for each wanted that is not there.
pub fn data_sets(src: &Sources, quick: bool, wanted: &dyn Fn(&str) -> bool) -> Result<(Vec<DataSet>, Vec<String>), DataError> {
    let mut sets = Vec::new();
    let mut missing = Vec::new();
    if wanted("synthetic") {
        let scene = super::scene(quick);
        let session = super::session(&scene, &src.cache.join(if quick { "bench-session-quick" } else { "bench-session" }))?;
        let maps = (0..session.len()).map(|i| DMat3::from_cols_array(&scene.frame_to_detail(i, 1)).transpose()).collect();
        sets.push(DataSet { name: "synthetic".into(), session, focus: super::focus(&scene), truth: Truth::Maps(maps), stress: false });
    }
    for (name, slope, bend) in [("synthetic-slant", [0.5, 0.3], 0.0), ("synthetic-curve", [0.0, 0.0], 0.25)] {
        if wanted(name) {
            sets.push(surface_set(name, slope, bend, quick, &src.cache)?);
        }
    }

    let chess = src.tests.join("chess");
    match Session::load(&chess) {
        _ if !wanted("chess-pawn") => {}
        Ok(s) => {
            let truth = gantry(&s, chess_position)?;
            sets.push(DataSet { name: "chess-pawn".into(), session: s, focus: region(970, 440, 90, 160), truth, stress: false });
        }
        Err(_) => missing.push(format!("chess: no session at {}", chess.display())),
    }
    let graf = if src.shared.join("oxford_graf/H1to4p").exists() { src.shared.join("oxford_graf") } else { src.tests.join("oxford_graf") };
    if wanted("graf") {
        match graf_set(&graf, &src.cache) {
            Ok(set) => sets.push(set),
            Err(e) => missing.push(format!("graf: {e}")),
        }
    }
    for (scene, left, right, disp, scale, base) in [
        ("Art", "view1", "view5", "disp1", 3.0, &src.tests),
        ("Teddy", "im2", "im6", "disp2", 4.0, &src.tests),
        ("Books", "view1", "view5", "disp1", 3.0, &src.shared),
        ("Dolls", "view1", "view5", "disp1", 3.0, &src.shared),
        ("Cones", "im2", "im6", "disp2", 4.0, &src.shared),
    ] {
        let dir = if base == &src.tests { base.join("middlebury").join(scene) } else { base.join("middlebury_stereo_pairs").join(scene) };
        if !wanted(&format!("middlebury-{}", scene.to_lowercase())) {
            continue;
        }
        if !dir.join(format!("{disp}.png")).exists() {
            missing.push(format!("middlebury {scene}: not in {}", dir.display()));
            continue;
        }
        sets.push(stereo_set(scene, &dir, left, right, disp, scale, &src.cache)?);
    }
    let cotton = src.shared.join("hci_cotton_star");
    let regions = [("cotton-face", region(280, 180, 90, 110)), ("cotton-collar", region(60, 250, 120, 80)), ("cotton-wall", region(20, 40, 100, 100))];
    let regions: Vec<_> = regions.into_iter().filter(|(name, _)| wanted(name)).collect();
    if cotton.is_dir() && !regions.is_empty() {
        let s = imported(&cotton, &src.cache.join("bench-data/cotton"), Some("input_Cam040.png"), 256)?;
        for (name, focus) in regions {
            sets.push(DataSet { name: name.into(), session: s.clone(), focus, truth: gantry(&s, cotton_position)?, stress: false });
        }
    } else if !regions.is_empty() {
        missing.push(format!("cotton: {} not found", cotton.display()));
    }
    let chess640 = src.shared.join("stanford_chess_5x5");
    match std::fs::read_dir(&chess640).ok().and_then(|d| d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).find(|n| n.starts_with("out_08_08_"))) {
        _ if !wanted("chess640") => {}
        Some(detail) => {
            let s = imported(&chess640, &src.cache.join("bench-data/chess640"), Some(&detail), 640)?;
            let truth = gantry(&s, chess_position)?;
            sets.push(DataSet { name: "chess640".into(), session: s, focus: region(560, 300, 280, 200), truth, stress: false });
        }
        None => missing.push(format!("chess640: {} not found", chess640.display())),
    }
    let handheld = src.shared.join("handheld_iphone5_desk_video/frames_every8");
    let regions: Vec<_> = [("handheld-book", region(150, 100, 90, 150)), ("handheld-grass", region(100, 20, 250, 70))].into_iter().filter(|(name, _)| wanted(name)).collect();
    if handheld.is_dir() && !regions.is_empty() {
        let s = imported(&handheld, &src.cache.join("bench-data/handheld"), None, 640)?;
        for (name, focus) in regions {
            sets.push(DataSet { name: name.into(), session: s.clone(), focus, truth: Truth::Photometric, stress: false });
        }
    } else if !regions.is_empty() {
        missing.push(format!("handheld: {} not found", handheld.display()));
    }
    Ok((sets, missing))
}

/// The session imported from `dir` into `out`, made once (an import leaves nothing behind
/// when it fails, so a session there is whole).
fn imported(dir: &Path, out: &Path, detail: Option<&str>, frame_width: usize) -> Result<Session, DataError> {
    if let Ok(s) = Session::load(out) {
        return Ok(s);
    }
    if let Some(parent) = out.parent() {
        std::fs::create_dir_all(parent).map_err(|source| SessionError::Io { path: parent.to_owned(), source })?;
    }
    Ok(import(dir, out, &ImportOptions { detail: detail.map(PathBuf::from), frame_width }, |_| {})?)
}

/// The gantry position of each frame, from its source file name.
fn gantry(s: &Session, position: fn(&str) -> Option<[f64; 2]>) -> Result<Truth, DataError> {
    let positions = s.frames().iter().map(|f| f.source.as_deref().and_then(position).ok_or_else(|| DataError::Truth { path: s.dir().join(&f.file), why: format!("no gantry position in its source name {:?}", f.source) }));
    Ok(Truth::Gantry(positions.collect::<Result<_, _>>()?))
}

/// `out_RR_CC_A_B_.png`: the Stanford archive's gantry position (A, B).
fn chess_position(name: &str) -> Option<[f64; 2]> {
    let parts: Vec<&str> = name.split('_').collect();
    Some([parts.get(3)?.parse().ok()?, parts.get(4)?.parse().ok()?])
}

/// `input_CamNNN.png`: camera NNN of HCI's 9x9 grid, row by row.
fn cotton_position(name: &str) -> Option<[f64; 2]> {
    let n: usize = name.strip_prefix("input_Cam")?.strip_suffix(".png")?.parse().ok()?;
    Some([(n % 9) as f64, (n / 9) as f64])
}

/// A session of `detail` and `frames` (image files) cached in `dir`.
fn pair_session(dir: &Path, detail: &Path, frames: &[PathBuf]) -> Result<Session, DataError> {
    let detail = rio::load_rgb(detail)?;
    let frames: Vec<Rgb> = frames.iter().map(|f| rio::load_rgb(f)).collect::<Result<_, _>>()?;
    let n = frames.len();
    Ok(super::cached_session(dir, |s| s.len() == n, || detail, n, |i| frames[i].clone())?.0)
}

/// graf: img1 the detail, img2..img4 the frames, H1toNp their truth (img1 pixels to imgN's).
/// img5 and img6 are left out: 50-60 degree turns of the camera, which no capture of a
/// synthetic aperture makes (and no configuration registers).
fn graf_set(dir: &Path, cache: &Path) -> Result<DataSet, DataError> {
    let n = (2..=4).take_while(|k| dir.join(format!("img{k}.png")).exists()).count();
    if n == 0 {
        return Err(DataError::Truth { path: dir.to_owned(), why: "no img2.png".into() });
    }
    let mut maps = Vec::new();
    for k in 2..2 + n {
        let path = dir.join(format!("H1to{k}p"));
        let text = std::fs::read_to_string(&path).map_err(|e| DataError::Truth { path: path.clone(), why: e.to_string() })?;
        let v: Vec<f64> = text.split_whitespace().filter_map(|t| t.parse().ok()).collect();
        let m: [f64; 9] = v.try_into().map_err(|_| DataError::Truth { path: path.clone(), why: "not nine numbers".into() })?;
        maps.push(DMat3::from_cols_array(&m).transpose().inverse());
    }
    let frames: Vec<PathBuf> = (2..2 + n).map(|k| dir.join(format!("img{k}.png"))).collect();
    let session = pair_session(&cache.join(format!("bench-data/graf{}", n + 1)), &dir.join("img1.png"), &frames)?;
    Ok(DataSet { name: "graf".into(), session, focus: region(32, 32, 736, 576), truth: Truth::Maps(maps), stress: true })
}

/// A synthetic low-texture surface ([`Scene::surface`]) at depth 4, a 640x480 detail and
/// 320x240 frames on the bench capture's rings (quick: the 8 of one ring): its exact
/// correspondences every 4 detail pixels over a 240x180 focus region in the middle.
fn surface_set(name: &str, slope: [f64; 2], bend: f64, quick: bool, cache: &Path) -> Result<DataSet, DataError> {
    let rings: &[(f64, usize)] = if quick { &[(0.03, 8)] } else { &[(0.02, 8), (0.04, 12), (0.06, 16)] };
    let scene = Scene::surface(super::SEED, (640, 480), 2, rings, Surface { depth: 4.0, slope, bend });
    let dir = cache.join(format!("bench-{name}{}", if quick { "-quick" } else { "" }));
    let session = super::session(&scene, &dir)?;
    let focus = region(200, 150, 240, 180);
    let pts: Vec<DVec2> = (0..45).flat_map(|j| (0..60).map(move |i| DVec2::new(201.5 + 4.0 * i as f64, 151.5 + 4.0 * j as f64))).collect();
    let pairs = (0..scene.offsets.len()).map(|i| pts.iter().map(|&p| (DVec2::from_array(scene.frame_point(i, p.x, p.y)), p)).collect()).collect();
    Ok(DataSet { name: name.into(), session, focus, truth: Truth::Points(pairs), stress: false })
}

/// A Middlebury pair: the left view the detail, the right one the frame; the region the
/// 96x96 window of known disparity that varies least (a surface, slanted or not).
fn stereo_set(scene: &str, dir: &Path, left: &str, right: &str, disp: &str, scale: f64, cache: &Path) -> Result<DataSet, DataError> {
    let session = pair_session(&cache.join(format!("bench-data/middlebury-{scene}")), &dir.join(format!("{left}.png")), &[dir.join(format!("{right}.png"))])?;
    let d: Gray = rio::load_gray(&dir.join(format!("{disp}.png")))?;
    let disparity: Vec<f64> = d.as_slice().iter().map(|&v| if v == 0 { f64::NAN } else { v as f64 / scale }).collect();
    let focus = steadiest_window(&disparity, d.width(), d.height(), 96);
    let truth = Truth::Points(vec![disparity_points(&disparity, d.width(), focus)]);
    Ok(DataSet { name: format!("middlebury-{}", scene.to_lowercase()), session, focus, truth, stress: false })
}

/// The `size x size` window (on a 16-pixel grid, clear of the left border where the other
/// view has no match) whose known disparity has the smallest spread about its own best plane
/// (a surface, slanted allowed), with at most 2% unknown.
fn steadiest_window(d: &[f64], w: usize, h: usize, size: usize) -> Region {
    let mut best = (f64::INFINITY, 0, 0);
    for y in (16..h.saturating_sub(size + 16)).step_by(16) {
        for x in (96..w.saturating_sub(size + 16)).step_by(16) {
            let pts: Vec<(f64, f64, f64)> = (y..y + size).flat_map(|yy| (x..x + size).map(move |xx| (xx, yy))).map(|(xx, yy)| (xx as f64, yy as f64, d[yy * w + xx])).filter(|p| p.2.is_finite()).collect();
            if pts.len() * 50 < size * size * 49 {
                continue;
            }
            let spread = plane_spread(&pts);
            if spread < best.0 {
                best = (spread, x, y);
            }
        }
    }
    region(best.1 as u32, best.2 as u32, size as u32, size as u32)
}

/// RMS of `z` about its least-squares plane in `x, y`.
fn plane_spread(pts: &[(f64, f64, f64)]) -> f64 {
    let rows: Vec<([f64; 3], [f64; 2])> = pts.iter().map(|&(x, y, z)| ([1.0, x, y], [z, 0.0])).collect();
    let r = linear_fit(&rows).1;
    (r.iter().map(|v| v[0] * v[0]).sum::<f64>() / r.len().max(1) as f64).sqrt()
}

/// Least squares of `y ~ x` (3 regressors, 2 outputs) by the normal equations: the fitted
/// values and the residuals. A singular system fits the mean.
fn linear_fit(rows: &[([f64; 3], [f64; 2])]) -> (Vec<[f64; 2]>, Vec<[f64; 2]>) {
    let mut ata = DMat3::ZERO;
    let mut aty = [DVec3::ZERO; 2];
    for (x, y) in rows {
        let v = DVec3::from_array(*x);
        ata += DMat3::from_cols(v * x[0], v * x[1], v * x[2]);
        for k in 0..2 {
            aty[k] += v * y[k];
        }
    }
    let coef = if ata.determinant().abs() > 1e-12 * ata.x_axis.x.abs().max(1.0).powi(3) {
        let inv = ata.inverse();
        [inv * aty[0], inv * aty[1]]
    } else {
        let n = rows.len().max(1) as f64;
        [DVec3::new(aty[0].x / n, 0.0, 0.0), DVec3::new(aty[1].x / n, 0.0, 0.0)]
    };
    let fitted: Vec<[f64; 2]> = rows.iter().map(|(x, _)| [0, 1].map(|k| coef[k].dot(DVec3::from_array(*x)))).collect();
    let resid = rows.iter().zip(&fitted).map(|((_, y), f)| [y[0] - f[0], y[1] - f[1]]).collect();
    (fitted, resid)
}

/// A grid of `n x n` points over `focus` (pixel centres, detail pixels).
fn grid(focus: Region, n: usize) -> Vec<DVec2> {
    let [x, y, w, h] = focus.rect();
    (0..n).flat_map(|j| (0..n).map(move |i| DVec2::new(x + (i as f64 + 0.5) * w / n as f64, y + (j as f64 + 0.5) * h / n as f64))).collect()
}

fn apply(m: &DMat3, p: DVec2) -> DVec2 {
    let q = *m * p.extend(1.0);
    DVec2::new(q.x / q.z, q.y / q.z)
}

/// Points per side of the grid the geometric errors average over.
const GRID: usize = 16;

/// The registration error of each frame (`found`: frame pixels to detail pixels, `None`
/// where it failed), detail pixels; `None` for a failed frame, and for every frame when the
/// truth is [`Truth::Photometric`] (the caller scores those). For a gantry, the fit linear in
/// the camera position is made over the registered frames (at least four).
pub fn errors(set: &DataSet, found: &[Option<DMat3>]) -> Vec<Option<f64>> {
    let pts = grid(set.focus, GRID);
    let mean = |f: &dyn Fn(DVec2) -> f64| Some(pts.iter().map(|&p| f(p)).sum::<f64>() / pts.len() as f64);
    match &set.truth {
        Truth::Maps(truth) => found.iter().zip(truth).map(|(m, t)| {
            let (m, to_frame) = (m.as_ref()?, t.inverse());
            mean(&|p| (apply(m, apply(&to_frame, p)) - p).length())
        }).collect(),
        Truth::Gantry(pos) => {
            let ok: Vec<usize> = (0..found.len()).filter(|&i| found[i].is_some_and(|m| m.inverse().is_finite())).collect();
            if ok.len() < 4 {
                return vec![None; found.len()];
            }
            let inverse: Vec<DMat3> = ok.iter().map(|&i| found[i].expect("registered").inverse()).collect();
            let mut sum = vec![0.0; ok.len()];
            for &p in &pts {
                // Where each frame sees the detail's point p, fitted linear in the position.
                let rows: Vec<([f64; 3], [f64; 2])> = ok.iter().zip(&inverse).map(|(&i, inv)| ([1.0, pos[i][0], pos[i][1]], apply(inv, p).to_array())).collect();
                let (fitted, _) = linear_fit(&rows);
                for (k, (&i, f)) in ok.iter().zip(&fitted).enumerate() {
                    sum[k] += (apply(&found[i].expect("registered"), DVec2::from_array(*f)) - p).length();
                }
            }
            let mut out = vec![None; found.len()];
            for (k, &i) in ok.iter().enumerate() {
                out[i] = Some(sum[k] / pts.len() as f64);
            }
            out
        }
        Truth::Points(pairs) => found.iter().zip(pairs).map(|(m, pairs)| {
            let m = m.as_ref().filter(|_| !pairs.is_empty())?;
            Some(pairs.iter().map(|(q, p)| (apply(m, *q) - *p).length()).sum::<f64>() / pairs.len() as f64)
        }).collect(),
        Truth::Photometric => vec![None; found.len()],
    }
}

/// The correspondences (frame point, detail point) of a disparity map `d` (per detail pixel,
/// rows of `w`, NaN where unknown: detail pixel `x` shows in the other view at `x - d`) over
/// `focus`.
pub(super) fn disparity_points(d: &[f64], w: usize, focus: Region) -> Vec<(DVec2, DVec2)> {
    let [x, y, fw, fh] = focus.rect().map(|v| v as usize);
    (y..y + fh).flat_map(|yy| (x..x + fw).map(move |xx| (xx, yy))).filter_map(|(xx, yy)| {
        let v = d[yy * w + xx];
        v.is_finite().then(|| (DVec2::new(xx as f64 - v, yy as f64), DVec2::new(xx as f64, yy as f64)))
    }).collect()
}

/// The floor of a per-pixel truth: the error of the best least-squares affine map of each
/// frame's true correspondences (what no map of a plane's models does better than by much),
/// the median over the frames; `None` for other truths.
pub fn floor(set: &DataSet) -> Option<f64> {
    let Truth::Points(frames) = &set.truth else { return None };
    let each = frames.iter().filter(|p| !p.is_empty()).map(|pairs| {
        let rows: Vec<([f64; 3], [f64; 2])> = pairs.iter().map(|(q, p)| ([1.0, q.x, q.y], p.to_array())).collect();
        let (_, resid) = linear_fit(&rows);
        resid.iter().map(|r| r[0].hypot(r[1])).sum::<f64>() / resid.len() as f64
    });
    Some(super::median_worst(each.collect()).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gantry_positions_from_the_archives_names() {
        assert_eq!(chess_position("out_00_04_-779.465576_-3335.998291_.png"), Some([-779.465576, -3335.998291]));
        assert_eq!(cotton_position("input_Cam040.png"), Some([4.0, 4.0]));
        assert_eq!(cotton_position("input_Cam013.png"), Some([4.0, 1.0]));
        assert_eq!((chess_position("detail.png"), cotton_position("frame_000.png")), (None, None));
    }

    #[test]
    fn a_plane_fits_exactly_and_a_bump_does_not() {
        let flat: Vec<(f64, f64, f64)> = (0..100).map(|i| ((i % 10) as f64, (i / 10) as f64, 3.0 + 0.5 * (i % 10) as f64 - 0.25 * (i / 10) as f64)).collect();
        assert!(plane_spread(&flat) < 1e-9);
        let bump: Vec<(f64, f64, f64)> = flat.iter().map(|&(x, y, z)| (x, y, z + if x == 5.0 && y == 5.0 { 10.0 } else { 0.0 })).collect();
        assert!(plane_spread(&bump) > 0.9);
    }
}
