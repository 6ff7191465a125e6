//! Model selection by Torr's Geometric Robust Information Criterion (GRIC; Torr 1998,
//! "Geometric motion segmentation and model selection"):
//!
//! `GRIC = sum_i min(e_i^2 / sigma^2, lambda3 (r - d)) + lambda1 d n + lambda2 k`
//!
//! with `r = 4` (a correspondence is a point of R^4), `d = 2` (every class here is a map of
//! the plane, a 2-manifold in R^4), `k` the class's parameters, `n` the correspondences,
//! `lambda1 = ln r`, `lambda2 = ln(r n)`, `lambda3 = 2`. The residual term rewards fit and is
//! capped for outliers; `lambda2 k` charges each parameter. Since `d` is the same for all four
//! classes, the choice is between fit and parameter count: the simplest class whose fit is
//! as good as the noise explains wins.

use glam::DVec2;
use rand::Rng;

use super::{ransac, Estimate, EstimateError, Ransac};
use crate::geometry::{residuals, ModelClass};

/// The chosen estimate and every class's score.
#[derive(Debug, Clone, PartialEq)]
pub struct Selection {
    /// The class with the lowest GRIC, its estimate.
    pub chosen: Estimate,
    /// GRIC of each class tried (`None`: RANSAC found no estimate), in the order tried.
    pub scores: Vec<(ModelClass, Option<f64>)>,
    /// The noise level the scores used, pixels.
    pub sigma: f64,
}

/// GRIC of a fitted `class` with transfer errors `errors` at noise `sigma` (pixels).
pub fn gric(class: ModelClass, errors: impl Iterator<Item = f64>, sigma: f64) -> f64 {
    const R: f64 = 4.0;
    const D: f64 = 2.0;
    const LAMBDA3: f64 = 2.0;
    let s2 = sigma * sigma;
    let (mut rho, mut n) = (0.0, 0usize);
    for e in errors {
        rho += (e * e / s2).min(LAMBDA3 * (R - D));
        n += 1;
    }
    let n_f = n as f64;
    rho + R.ln() * D * n_f + (R * n_f).ln() * class.params() as f64
}

/// Runs RANSAC for each class of `classes` (in order, one RNG stream) and keeps the lowest
/// GRIC; ties go to the class tried first, so list the simplest first. With `sigma` given,
/// a homography listed after the affine map is tried only when that scores lowest so far.
///
/// `sigma` is the noise level; `None` estimates it from the most general class tried
/// (median inlier residual / 1.1774, the Rayleigh median), floored at `min_sigma` so that
/// near-perfect data do not make sub-noise deviations look significant.
///
/// # Panics
/// When `classes` is empty or `src` and `dst` differ in length.
pub fn select<R: Rng + ?Sized>(
    classes: &[ModelClass],
    src: &[DVec2],
    dst: &[DVec2],
    cfg: &Ransac,
    sigma: Option<f64>,
    min_sigma: f64,
    rng: &mut R,
) -> Result<Selection, EstimateError> {
    assert!(!classes.is_empty(), "no classes to select from");
    let (fs, fd): (Vec<DVec2>, Vec<DVec2>) = src.iter().zip(dst).filter(|(s, d)| s.is_finite() && d.is_finite()).map(|(s, d)| (*s, *d)).unzip();
    type Fit = (ModelClass, Result<Estimate, EstimateError>);
    let score = |(c, f): &Fit, sigma: f64| f.as_ref().ok().map(|e| gric(*c, residuals(&e.transform.m, &fs, &fd), sigma));
    let mut fits: Vec<Fit> = Vec::with_capacity(classes.len());
    for &c in classes {
        // With the noise level known, the homography is fitted only where the affine map beat
        // the simpler classes: perspective shows first as an affine part, and the homography's
        // RANSAC (its refits a 9x9 eigenproblem each) was a sixth of a `fast` frame.
        if let (ModelClass::Homography, Some(sigma)) = (c, sigma) {
            let tried_affine = fits.iter().any(|f| f.0 == ModelClass::Affine);
            if tried_affine && lowest(fits.iter().filter_map(|f| Some((f.0, score(f, sigma.max(min_sigma))?)))).is_none_or(|(k, _)| k != ModelClass::Affine) {
                continue;
            }
        }
        fits.push((c, ransac(c, src, dst, cfg, rng)));
    }
    let sigma = sigma.unwrap_or_else(|| {
        let general = fits.iter().rev().find_map(|(_, f)| f.as_ref().ok());
        general.map_or(min_sigma, |e| {
            let pick = |pts: &[DVec2]| e.inliers.iter().map(|&i| pts[i]).collect::<Vec<_>>();
            let mut r: Vec<f64> = residuals(&e.transform.m, &pick(src), &pick(dst)).collect();
            r.sort_by(f64::total_cmp);
            r.get(r.len() / 2).map_or(min_sigma, |m| m / 1.1774)
        })
    });
    let sigma = sigma.max(min_sigma);
    let scores: Vec<(ModelClass, Option<f64>)> = fits.iter().map(|f| (f.0, score(f, sigma))).collect();
    match lowest(scores.iter().enumerate().filter_map(|(i, (_, s))| s.map(|s| (i, s)))) {
        Some((i, _)) => {
            let chosen = fits.into_iter().nth(i).and_then(|(_, f)| f.ok()).expect("scored fits are Ok");
            Ok(Selection { chosen, scores, sigma })
        }
        // Every class failed: report the simplest class's reason.
        None => Err(fits.into_iter().next().and_then(|(_, f)| f.err()).expect("all fits failed")),
    }
}

/// The entry with the lowest score; on a tie the earlier (simpler class) stays.
fn lowest<T>(scored: impl Iterator<Item = (T, f64)>) -> Option<(T, f64)> {
    scored.reduce(|b, x| if x.1 < b.1 { x } else { b })
}
