//! OpenCV beside the sweep: benches/opencv.py (ORB-1000 + brute-force matching + a
//! translation fit or findHomography with RANSAC or MAGSAC, SIFT + ratio test +
//! findHomography) run on the same frames and regions in its own virtual environment
//! (opencv-python-headless, installed by pip on first use), its maps scored by the sweep.

use std::path::Path;
use std::process::Command;

use glam::DMat3;
use serde_json::json;

use super::data::DataSet;
use super::sweep::External;

/// The gate the script crops frames with: `balanced`'s (the fraction of the frame width).
const GATE: f64 = 0.15;

/// Makes ready to [`run`] `script`: it is there, and the virtual environment in `venv` has
/// OpenCV (made when missing); else why not (no python3, no network for pip).
pub fn environment(script: &Path, venv: &Path) -> Result<(), String> {
    if !script.is_file() {
        return Err(format!("{} not found (run the bench from the repository)", script.display()));
    }
    let python = venv.join("bin/python");
    let has_cv = |p: &Path| Command::new(p).args(["-c", "import cv2, numpy"]).output().is_ok_and(|o| o.status.success());
    if !has_cv(&python) {
        let step = |cmd: &mut Command, what: &str| -> Result<(), String> {
            let o = cmd.output().map_err(|e| format!("{what}: {e}"))?;
            if o.status.success() {
                Ok(())
            } else {
                Err(format!("{what}: {}", String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("failed")))
            }
        };
        step(Command::new("python3").arg("-m").arg("venv").arg(venv), "python3 -m venv")?;
        step(Command::new(venv.join("bin/pip")).args(["install", "--quiet", "opencv-python-headless", "numpy"]), "pip install opencv-python-headless")?;
    }
    Ok(())
}

/// Runs `script` on `sets` (each its first `max_frames` frames, `repeat` times) in the
/// virtual environment `venv` that [`environment`] made ready: the results and OpenCV's
/// version, or why it failed (a script error).
pub fn run(script: &Path, venv: &Path, sets: &[DataSet], max_frames: usize, repeat: usize) -> Result<(Vec<External>, String), String> {
    let python = venv.join("bin/python");
    let file = |s: &DataSet, f: &str| s.session.dir().join(f).to_string_lossy().into_owned();
    let job = json!({ "sets": sets.iter().map(|s| json!({
        "name": s.name,
        "detail": file(s, &s.session.meta().detail.file),
        "frames": s.session.frames().iter().take(max_frames).map(|f| file(s, &f.file)).collect::<Vec<_>>(),
        "frame_size": [s.session.frame_size().0, s.session.frame_size().1],
        "focus": [s.focus.x, s.focus.y, s.focus.w, s.focus.h],
        "gate": GATE,
        "repeat": repeat,
    })).collect::<Vec<_>>() });
    // The job and its answer sit beside the environment (the bench's cache), replaced each run.
    let (job_path, out_path) = (venv.with_extension("job.json"), venv.with_extension("out.json"));
    std::fs::write(&job_path, job.to_string()).map_err(|e| format!("{}: {e}", job_path.display()))?;
    let o = Command::new(&python).arg(script).arg(&job_path).arg(&out_path).output().map_err(|e| format!("{}: {e}", python.display()))?;
    if !o.status.success() {
        return Err(format!("{}: {}", script.display(), String::from_utf8_lossy(&o.stderr).lines().last().unwrap_or("failed")));
    }
    let out: serde_json::Value = std::fs::read(&out_path).ok().and_then(|b| serde_json::from_slice(&b).ok()).ok_or_else(|| format!("{}: no readable results", script.display()))?;
    let results = out["results"].as_array().ok_or("no results")?;
    let ext = results
        .iter()
        .map(|r| External {
            config: r["config"].as_str().unwrap_or("opencv/?").to_owned(),
            set: r["set"].as_str().unwrap_or("?").to_owned(),
            ms_per_frame: r["ms_per_frame"].as_f64().unwrap_or(f64::NAN),
            maps: r["maps"].as_array().map(|m| m.iter().map(matrix).collect()).unwrap_or_default(),
        })
        .collect();
    Ok((ext, out["opencv"].as_str().unwrap_or("?").to_owned()))
}

/// A row-major 3x3 from JSON (nine numbers), as the sweep's column-major matrix.
fn matrix(v: &serde_json::Value) -> Option<DMat3> {
    let a: Vec<f64> = v.as_array()?.iter().filter_map(serde_json::Value::as_f64).collect();
    let m = DMat3::from_cols_array(&<[f64; 9]>::try_from(a).ok()?).transpose();
    m.is_finite().then_some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_come_back_row_major_or_not_at_all() {
        let m = matrix(&json!([1.0, 0.0, 5.0, 0.0, 1.0, -2.0, 0.0, 0.0, 1.0])).unwrap();
        assert_eq!(m * glam::DVec3::new(1.0, 1.0, 1.0), glam::DVec3::new(6.0, -1.0, 1.0));
        assert_eq!(matrix(&json!(null)), None);
        assert_eq!(matrix(&json!([1.0, 2.0])), None);
    }

    #[test]
    fn a_missing_script_is_a_reason_not_a_failure() {
        let e = environment(Path::new("no/such/opencv.py"), Path::new("no/venv")).unwrap_err();
        assert!(e.contains("not found"), "{e}");
    }
}
