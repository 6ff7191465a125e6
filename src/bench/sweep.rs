//! The speed-accuracy sweep: registration configurations (the presets, and each with one
//! knob turned: detector density, RANSAC cap and threshold, model, class by the residual,
//! gate, refinement levels and convergence, direct refinement off, matching near a predicted
//! shift, the maps solved together) run on every data set
//! ([`super::data`]), timed alike (host, single thread, median of the repeats) and scored by
//! the one registration error. Across the sets each configuration gets the geometric means
//! of its times and of its median errors (each set counts alike, whatever its scale); the
//! configurations no other beats on both are the Pareto front.

use std::path::Path;

use glam::DMat3;
use serde::Serialize;

use super::data::{errors, floor, DataSet, Truth};
use super::insns::Counter;
use crate::geometry::ModelClass;
use crate::raster::{resize, Filter};
use crate::register::{scaling, ModelChoice, Preset, Reference, Settings};
use crate::session::SessionError;

/// One configuration of registration.
#[derive(Debug, Clone)]
pub struct Config {
    /// `preset` or `preset/knob`.
    pub name: String,
    /// The settings.
    pub settings: Settings,
}

/// The configurations of a sweep: with `quick`, the presets and 19 variations (22 in all);
/// else 33 in all.
pub fn configs(quick: bool) -> Vec<Config> {
    let base = |p| Settings::preset(p, ModelChoice::Auto, 1);
    let mut out: Vec<Config> = [Preset::Fast, Preset::Balanced, Preset::Accurate].into_iter().map(|p| Config { name: super::name(p).into(), settings: base(p) }).collect();
    let mut vary = |p: Preset, knob: &str, f: &dyn Fn(Settings) -> Settings| out.push(Config { name: format!("{}/{knob}", super::name(p)), settings: f(base(p)) });
    let fixed = |c: ModelClass| move |s: Settings| Settings { model: ModelChoice::Fixed(c), ..s };
    vary(Preset::Fast, "cell12", &|s| Settings { detector: s.detector.cell(12), ..s });
    vary(Preset::Fast, "no-direct", &|s| Settings { direct: s.direct.iterations(0), ..s });
    vary(Preset::Balanced, "no-direct", &|s| Settings { direct: s.direct.iterations(0), ..s });
    vary(Preset::Balanced, "ransac100", &|s| Settings { ransac: s.ransac.max_iterations(100), ..s });
    vary(Preset::Balanced, "translation", &fixed(ModelClass::Translation));
    vary(Preset::Accurate, "homography", &fixed(ModelClass::Homography));
    // What the full sweep found on its front (2026-12-22), so the quick one shows the trade.
    vary(Preset::Fast, "2-per-cell", &|s| Settings { detector: s.detector.per_cell(2), ..s });
    vary(Preset::Fast, "ransac400", &|s| Settings { ransac: s.ransac.max_iterations(400), ..s });
    vary(Preset::Fast, "levels1", &|s| Settings { refine_from: 1, ..s });
    vary(Preset::Balanced, "affine", &fixed(ModelClass::Affine));
    vary(Preset::Accurate, "levels0", &|s| Settings { refine_from: 0, ..s });
    vary(Preset::Accurate, "lk100", &|s| Settings { direct: s.direct.iterations(100), ..s });
    // And the knobs that filled its gaps (2026-12-22, second round): the class by the
    // residual, or affine fixed, on `fast`; its convergence finer; `accurate` at the steady-hand
    // gate (with its wide second try), or denser.
    vary(Preset::Fast, "residual", &|s| Settings { by_residual: true, ..s });
    vary(Preset::Fast, "affine", &fixed(ModelClass::Affine));
    vary(Preset::Fast, "tol1e-3", &|s| Settings { direct: s.direct.tolerance(1e-3), ..s });
    vary(Preset::Accurate, "gate8", &|s| Settings { gate: 0.08, ..s });
    vary(Preset::Accurate, "cell10", &|s| Settings { detector: s.detector.cell(10), ..s });
    // Between `fast/residual` and `accurate/gate8` on the quick front (8 frames a set) there
    // was nothing (2026-12-22, once the configurations were timed in turn): both knobs at once.
    vary(Preset::Fast, "2-per-cell+residual", &|s| Settings { detector: s.detector.per_cell(2), by_residual: true, ..s });
    // The maps solved together (2026-12-24: on for `accurate` alone).
    vary(Preset::Accurate, "no-joint", &|s| Settings { joint: false, ..s });
    if !quick {
        vary(Preset::Balanced, "joint", &|s| Settings { joint: true, ..s });
        vary(Preset::Fast, "similarity", &fixed(ModelClass::Similarity));
        vary(Preset::Balanced, "threshold1", &|s| Settings { ransac: s.ransac.threshold(1.0), ..s });
        vary(Preset::Balanced, "threshold3", &|s| Settings { ransac: s.ransac.threshold(3.0), ..s });
        vary(Preset::Balanced, "levels0", &|s| Settings { refine_from: 0, ..s });
        vary(Preset::Balanced, "levels2", &|s| Settings { refine_from: 2, ..s });
        vary(Preset::Balanced, "similarity", &fixed(ModelClass::Similarity));
        vary(Preset::Balanced, "homography", &fixed(ModelClass::Homography));
        vary(Preset::Accurate, "translation", &fixed(ModelClass::Translation));
        // Matching near the coarse search's shift (2026-12-24: on for `fast` alone).
        vary(Preset::Fast, "no-predict", &|s| Settings { predict: false, ..s });
        vary(Preset::Balanced, "predict", &|s| Settings { predict: true, ..s });
    }
    out
}

/// One configuration on one data set.
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// The configuration.
    pub config: String,
    /// The data set.
    pub set: String,
    /// Frames registered.
    pub registered: usize,
    /// Frames run.
    pub frames: usize,
    /// Host wall time per frame, ms (median of the repeats).
    pub ms_per_frame: f64,
    /// ARM instructions per frame: counted where the sweep ran under qemu/count --marks, or
    /// taken from such a sweep ([`with_insns`]); else `None`.
    pub insns_per_frame: Option<f64>,
    /// Median registration error of the registered frames, detail pixels (`None` where the
    /// set has no geometric truth).
    pub error_px: Option<f64>,
    /// Median photometric residual of the registered frames, grey levels.
    pub residual: f64,
}

/// One configuration across the sets.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The configuration.
    pub config: String,
    /// Geometric mean over the sets of the time per frame, ms.
    pub ms_per_frame: f64,
    /// Geometric mean over the sets of the ARM instructions per frame, where every set has
    /// them.
    pub insns_per_frame: Option<f64>,
    /// Geometric mean over the sets with geometric truth of the median error, detail pixels.
    pub error_px: f64,
    /// Sets where it registered fewer than 90% of the frames (it is then left off the front).
    pub fails_on: Vec<String>,
    /// On the Pareto front.
    pub front: bool,
}

/// A data set as the sweep ran it.
#[derive(Debug, Clone, Serialize)]
pub struct SetInfo {
    /// The set's name.
    pub name: String,
    /// Its focus region, detail pixels.
    pub focus: crate::register::Region,
    /// Its floor, detail pixels (per-pixel truths only).
    pub floor_px: Option<f64>,
    /// Left out of the summary and the front ([`DataSet::stress`]).
    pub stress: bool,
}

/// Everything a sweep measured.
#[derive(Debug, Clone, Serialize)]
pub struct Sweep {
    /// Per configuration and data set.
    pub rows: Vec<Row>,
    /// Per configuration, over the sets that are not stress tests.
    pub summary: Vec<Summary>,
    /// Per data set: its name, focus region and, with a per-pixel truth, the floor (the error
    /// of the best affine map of the true correspondences).
    pub sets: Vec<SetInfo>,
}

/// Maps found by another program (OpenCV, [`super::opencv`]) on a data set, scored here by
/// the same measures.
#[derive(Debug, Clone)]
pub struct External {
    /// The configuration's name.
    pub config: String,
    /// The data set's name.
    pub set: String,
    /// Its time per frame, ms, as it measured it.
    pub ms_per_frame: f64,
    /// Per frame, frame pixels to detail pixels, or `None`.
    pub maps: Vec<Option<DMat3>>,
}

/// Runs `configs` on `sets`: each set's first `max_frames` frames, `repeat` times each, the
/// configurations in turn (`super::timed`, counting ARM instructions with a `counter`);
/// `progress(set, config)` before each pass. `external(set)` (another program's results on
/// that set, scored beside them) is asked for just before the set's own runs, so that both
/// are timed in the same spell of the machine.
pub fn sweep(sets: &[DataSet], configs: &[Config], mut external: impl FnMut(&DataSet) -> Vec<External>, max_frames: usize, repeat: usize, counter: Option<&Counter>, mut progress: impl FnMut(&str, &str)) -> Result<Sweep, SessionError> {
    let mut rows = Vec::new();
    let mut names: Vec<String> = configs.iter().map(|c| c.name.clone()).collect();
    for set in sets {
        let theirs = external(set);
        let s = &set.session;
        let n = s.len().min(max_frames);
        let frames = super::gray_frames(s, n)?;
        let detail = s.load_detail()?.to_gray();
        let small = resize(&detail, s.frame_size().0, s.frame_size().1, Filter::Area);
        let to_detail = scaling(s.frame_size(), s.detail_size());
        let row = |config: &str, ms_per_frame: f64, insns_per_frame: Option<f64>, found: &[Option<DMat3>]| {
            let residuals = found.iter().zip(&frames).filter_map(|(m, f)| super::residual(&small, &to_detail, set.focus, f, m.as_ref()?)).collect();
            let errs: Vec<f64> = errors(set, found).into_iter().flatten().collect();
            let error_px = (!matches!(set.truth, Truth::Photometric)).then(|| super::median_worst(errs).0);
            Row { config: config.to_owned(), set: set.name.clone(), registered: found.iter().flatten().count(), frames: n, ms_per_frame, insns_per_frame, error_px, residual: super::median_worst(residuals).0 }
        };
        let references: Vec<Reference> = configs.iter().map(|c| Reference::new(&detail, s.frame_size(), set.focus, &c.settings)).collect();
        let runs: Vec<(&Reference, &Settings)> = references.iter().zip(configs.iter().map(|c| &c.settings)).collect();
        let results = super::timed(&runs, &frames, repeat, counter, |k| progress(&set.name, &configs[k].name));
        for (c, t) in configs.iter().zip(results) {
            rows.push(row(&c.name, t.ms_per_frame, t.insns_per_frame, &t.found));
        }
        for e in theirs.iter().filter(|e| e.set == set.name) {
            rows.push(row(&e.config, e.ms_per_frame, None, &e.maps[..e.maps.len().min(n)]));
            if !names.contains(&e.config) {
                names.push(e.config.clone());
            }
        }
    }
    let counted: Vec<Row> = rows.iter().filter(|r| sets.iter().any(|s| s.name == r.set && !s.stress)).cloned().collect();
    let summary = summarize(&names, &counted);
    let sets = sets.iter().map(|s| SetInfo { name: s.name.clone(), focus: s.focus, floor_px: floor(s), stress: s.stress }).collect();
    Ok(Sweep { rows, summary, sets })
}

/// The geometric mean (each set counts alike, whatever its scale), floored at 1e-6.
fn geometric_mean(v: &[f64]) -> f64 {
    (v.iter().map(|x| x.max(1e-6).ln()).sum::<f64>() / v.len().max(1) as f64).exp()
}

fn summarize(names: &[String], rows: &[Row]) -> Vec<Summary> {
    let mut out: Vec<Summary> = names
        .iter()
        .map(|name| {
            let mine: Vec<&Row> = rows.iter().filter(|r| &r.config == name).collect();
            let ms = geometric_mean(&mine.iter().map(|r| r.ms_per_frame).collect::<Vec<_>>());
            let insns_per_frame = mean_insns(&mine);
            let errs: Vec<f64> = mine.iter().filter_map(|r| r.error_px).filter(|e| e.is_finite()).collect();
            let error_px = if errs.is_empty() { f64::NAN } else { geometric_mean(&errs) };
            let fails_on = mine.iter().filter(|r| r.registered * 10 < r.frames * 9).map(|r| r.set.clone()).collect();
            Summary { config: name.clone(), ms_per_frame: ms, insns_per_frame, error_px, fails_on, front: false }
        })
        .collect();
    let ok = |s: &Summary| s.fails_on.is_empty() && s.error_px.is_finite();
    for i in 0..out.len() {
        let (t, e) = (out[i].ms_per_frame, out[i].error_px);
        out[i].front = ok(&out[i]) && !out.iter().any(|o| ok(o) && o.ms_per_frame <= t && o.error_px <= e && (o.ms_per_frame < t || o.error_px < e));
    }
    out
}

/// The geometric mean of `rows`' ARM instructions per frame, where each has them.
fn mean_insns(rows: &[&Row]) -> Option<f64> {
    let v: Option<Vec<f64>> = rows.iter().map(|r| r.insns_per_frame).collect();
    v.filter(|v| !v.is_empty()).map(|v| geometric_mean(&v))
}

/// Fills in `sw`'s ARM instructions per frame from `counted`, the JSON of the same sweep run
/// under qemu/count --marks (qemu/bench-arm --sweep), row by row (set and configuration), and
/// the summary's means from them; how many rows got a count.
pub fn with_insns(sw: &mut Sweep, counted: &serde_json::Value) -> usize {
    let empty = Vec::new();
    let theirs = counted["rows"].as_array().unwrap_or(&empty);
    let mut filled = 0;
    for r in &mut sw.rows {
        let same = |o: &&serde_json::Value| o["set"] == r.set.as_str() && o["config"] == r.config.as_str();
        r.insns_per_frame = theirs.iter().find(same).and_then(|o| o["insns_per_frame"].as_f64());
        filled += usize::from(r.insns_per_frame.is_some());
    }
    let stress: Vec<&str> = sw.sets.iter().filter(|s| s.stress).map(|s| s.name.as_str()).collect();
    for s in &mut sw.summary {
        let mine: Vec<&Row> = sw.rows.iter().filter(|r| r.config == s.config && !stress.contains(&r.set.as_str())).collect();
        s.insns_per_frame = mean_insns(&mine);
    }
    filled
}

/// The sweep as text: per set, each configuration's numbers; then the summary, the front marked.
pub fn print(sw: &Sweep) -> String {
    use std::fmt::Write;
    // ARM instructions, where the sweep has them.
    let counted = sw.rows.iter().any(|r| r.insns_per_frame.is_some());
    let insns = |v: Option<f64>| super::insns::cell(counted, v, 9);
    let head = super::insns::head(counted, 9);
    let mut t = String::new();
    let mut last = "";
    for r in &sw.rows {
        if r.set != last {
            last = &r.set;
            let info = sw.sets.iter().find(|s| s.name == r.set);
            let focus = info.map(|s| format!(", focus {}", s.focus)).unwrap_or_default();
            let floor = info.and_then(|s| s.floor_px).map(|f| format!(" (affine floor {f:.3} px)")).unwrap_or_default();
            let floor = if info.is_some_and(|s| s.stress) { format!("{floor} (a stress test: not in the summary)") } else { floor };
            let _ = writeln!(t, "\n{}{focus}{floor}\n{:<34} {:>10} {:>9}{head} {:>10} {:>9}", r.set, "config", "registered", "ms/frame", "error px", "residual");
        }
        let err = r.error_px.map(|e| format!("{e:.3}")).unwrap_or_else(|| "-".into());
        let _ = writeln!(t, "{:<34} {:>7}/{:<2} {:>9.3}{} {:>10} {:>9.2}", r.config, r.registered, r.frames, r.ms_per_frame, insns(r.insns_per_frame), err, r.residual);
    }
    let means = if counted { "ms/frame, of ARM instructions" } else { "ms/frame" };
    let _ = writeln!(t, "\nacross the sets (geometric means over the sets of {means} and of the median error; * the Pareto front)\n{:<34} {:>9}{head} {:>10}  fails on", "config", "ms/frame", "error px");
    for s in &sw.summary {
        let _ = writeln!(t, "{:<32}{} {:>9.3}{} {:>10.3}  {}", s.config, if s.front { " *" } else { "  " }, s.ms_per_frame, insns(s.insns_per_frame), s.error_px, s.fails_on.join(", "));
    }
    t
}

/// Draws the summary as an SVG: time per frame against error (both log), the front joined.
pub fn plot(sw: &Sweep, path: &Path) -> Result<(), String> {
    use plotters::prelude::*;
    let pts: Vec<&Summary> = sw.summary.iter().filter(|s| s.error_px.is_finite()).collect();
    let (t0, t1) = pts.iter().fold((f64::INFINITY, 0f64), |(a, b), s| (a.min(s.ms_per_frame), b.max(s.ms_per_frame)));
    let (e0, e1) = pts.iter().fold((f64::INFINITY, 0f64), |(a, b), s| (a.min(s.error_px), b.max(s.error_px)));
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    let draw = || -> Result<(), Box<dyn std::error::Error>> {
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("registration: time against error (Pareto front joined)", ("sans-serif", 20))
            .margin(20)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((t0 * 0.8..t1 * 1.25).log_scale(), (e0 * 0.8..e1 * 1.25).log_scale())?;
        chart.configure_mesh().light_line_style(WHITE).x_desc("host ms per frame (geometric mean over the sets)").y_desc("registration error, detail px (geometric mean of the sets' medians)").draw()?;
        let mut front: Vec<(f64, f64)> = pts.iter().filter(|s| s.front).map(|s| (s.ms_per_frame, s.error_px)).collect();
        front.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart.draw_series(LineSeries::new(front, &RED))?;
        chart.draw_series(pts.iter().map(|s| {
            let colour = if s.front { RED } else if s.fails_on.is_empty() { BLUE } else { RGBColor(160, 160, 160) };
            EmptyElement::at((s.ms_per_frame, s.error_px)) + Circle::new((0, 0), 4, colour.filled()) + Text::new(s.config.clone(), (6, -6), ("sans-serif", 12))
        }))?;
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A data set of a small synthetic session (the error measures read only its sizes).
    fn set(truth: Truth) -> (DataSet, tempfile::TempDir) {
        let dir = tempfile::tempdir().unwrap();
        let img = crate::raster::Rgb::from_fn(64, 48, |x, y| [x as u8, y as u8, 0]);
        let session = crate::bench::cached_session(&dir.path().join("s"), |_| true, || img.clone(), 1, |_| img.clone()).unwrap().0;
        (DataSet { name: "t".into(), session, focus: crate::register::Region { x: 8, y: 8, w: 32, h: 24 }, truth, stress: false }, dir)
    }

    fn shift(x: f64, y: f64) -> DMat3 {
        DMat3::from_translation(glam::DVec2::new(x, y))
    }

    #[test]
    fn the_truth_scores_zero_and_a_shift_its_length() {
        let truth: Vec<DMat3> = (0..4).map(|i| shift(i as f64 * 1.5, -(i as f64))).collect();
        let (s, _dir) = set(Truth::Maps(truth.clone()));
        let exact: Vec<Option<DMat3>> = truth.iter().copied().map(Some).collect();
        assert!(errors(&s, &exact).iter().all(|e| e.is_some_and(|e| e < 1e-9)));
        let off: Vec<Option<DMat3>> = truth.iter().map(|m| Some(shift(0.3, 0.4) * *m)).collect();
        assert!(errors(&s, &off).iter().all(|e| e.is_some_and(|e| (e - 0.5).abs() < 1e-9)));
        let mut none = exact.clone();
        none[0] = None;
        assert_eq!(errors(&s, &none)[0], None);
    }

    #[test]
    fn a_gantry_scores_what_is_not_linear_in_the_position() {
        // Shifts of one surface: 2 px per unit of camera position; frame 3 is 0.6 px off.
        let pos: Vec<[f64; 2]> = (0..9).map(|i| [(i % 3) as f64, (i / 3) as f64]).collect();
        let (s, _dir) = set(Truth::Gantry(pos.clone()));
        let found: Vec<Option<DMat3>> = pos.iter().enumerate().map(|(i, p)| Some(shift(2.0 * p[0] + if i == 3 { 0.6 } else { 0.0 }, 2.0 * p[1]))).collect();
        let e: Vec<f64> = errors(&s, &found).into_iter().map(Option::unwrap).collect();
        // Least squares spreads the 0.6 px: most of it stays on frame 3.
        assert!(e[3] > 0.4 && e.iter().enumerate().all(|(i, &v)| i == 3 || v < 0.2), "{e:?}");
        let linear: Vec<Option<DMat3>> = pos.iter().map(|p| Some(shift(2.0 * p[0] - 1.0, 2.0 * p[1]))).collect();
        assert!(errors(&s, &linear).iter().all(|e| e.is_some_and(|e| e < 1e-9)));
        assert!(errors(&s, &[None, None, None, found[3], None, None, None, None, None]).iter().all(Option::is_none), "fewer than four frames: no fit");
    }

    #[test]
    fn disparity_error_and_its_affine_floor() {
        use super::super::data::disparity_points;
        // A plane slanted in x (disparity 3 + x / 16) and one with a step in it.
        let points = |d: Vec<f64>| Truth::Points(vec![disparity_points(&d, 64, crate::register::Region { x: 8, y: 8, w: 32, h: 24 })]);
        let slanted: Vec<f64> = (0..64 * 48).map(|i| 3.0 + (i % 64) as f64 / 16.0).collect();
        let (s, _dir) = set(points(slanted));
        assert!(floor(&s).unwrap() < 1e-9, "an affine map is exact on a plane");
        // A translation by the mean disparity misses by the slant: mean |x - 24| / 16 over x in 8..40.
        let e = errors(&s, &[Some(shift(3.0 + 23.5 / 16.0, 0.0))])[0].unwrap();
        assert!((e - 0.5).abs() < 0.02, "{e}");
        let step: Vec<f64> = (0..64 * 48).map(|i| if i % 64 < 24 { 2.0 } else { 4.0 }).collect();
        assert!(floor(&set(points(step)).0).unwrap() > 0.3);
        assert_eq!(floor(&set(Truth::Photometric).0), None);
    }

    #[test]
    fn arm_counts_fill_the_rows_they_name_and_the_means_of_the_configurations_counted_everywhere() {
        let row = |c: &str, set: &str| Row { config: c.into(), set: set.into(), registered: 1, frames: 1, ms_per_frame: 1.0, insns_per_frame: None, error_px: Some(0.1), residual: 1.0 };
        let names: Vec<String> = ["a", "b"].map(String::from).to_vec();
        let rows = vec![row("a", "s"), row("b", "s"), row("a", "t"), row("b", "t"), row("a", "x")];
        let info = |name: &str, stress| SetInfo { name: name.into(), focus: crate::register::Region { x: 0, y: 0, w: 1, h: 1 }, floor_px: None, stress };
        let mut sw = Sweep { summary: summarize(&names, &rows), rows, sets: vec![info("s", false), info("t", false), info("x", true)] };
        let counted = serde_json::json!({ "rows": [
            { "set": "s", "config": "a", "insns_per_frame": 2e6 },
            { "set": "t", "config": "a", "insns_per_frame": 8e6 },
            { "set": "s", "config": "b", "insns_per_frame": 1e6 },
            { "set": "t", "config": "b", "insns_per_frame": null },
            { "set": "x", "config": "a", "insns_per_frame": 1e9 },
        ] });
        assert_eq!(with_insns(&mut sw, &counted), 4);
        // `a`: the geometric mean of 2 and 8 M (the stress test's left out); `b` lacks one set.
        assert!((sw.summary[0].insns_per_frame.unwrap() - 4e6).abs() < 1.0, "{:?}", sw.summary[0]);
        assert_eq!(sw.summary[1].insns_per_frame, None);
        assert_eq!(with_insns(&mut sw, &serde_json::json!({ "rows": [] })), 0);
        assert!(sw.rows.iter().all(|r| r.insns_per_frame.is_none()), "a second fill replaces the first");
    }

    #[test]
    fn the_front_keeps_what_nothing_beats() {
        let names: Vec<String> = ["a", "b", "c", "d"].map(String::from).to_vec();
        let row = |c: &str, ms: f64, e: f64, reg: usize| Row { config: c.into(), set: "s".into(), registered: reg, frames: 10, ms_per_frame: ms, insns_per_frame: None, error_px: Some(e), residual: 1.0 };
        // a fast and rough, b slow and exact, c beaten by a on both, d the best but failing.
        let s = summarize(&names, &[row("a", 1.0, 0.5, 10), row("b", 4.0, 0.1, 10), row("c", 2.0, 0.6, 10), row("d", 0.5, 0.05, 5)]);
        assert_eq!(s.iter().map(|s| s.front).collect::<Vec<_>>(), [true, true, false, false]);
        assert_eq!(s[3].fails_on, ["s"]);
    }
}
