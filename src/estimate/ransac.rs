//! RANSAC with MSAC scoring (Torr & Zisserman 2000: inliers cost their squared residual,
//! outliers the squared threshold), progressive sampling from the best-ranked matches first
//! (PROSAC-like, Chum & Matas 2005, with a linear growth schedule), the adaptive iteration
//! count under a hard cap, local optimisation by least-squares refits on the inliers
//! (LO-RANSAC, Chum et al. 2003), and a minimum-inlier acceptance test.

use glam::{DMat3, DVec2};
use rand::Rng;

use super::EstimateError;
use crate::geometry::{fit, is_degenerate_sample, residuals, ModelClass, Transform};

/// RANSAC settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ransac {
    threshold: f64,
    confidence: f64,
    max_iterations: u32,
    min_inliers: usize,
    refits: u32,
    progressive: bool,
}

impl Default for Ransac {
    fn default() -> Self {
        Ransac { threshold: 1.0, confidence: 0.999, max_iterations: 500, min_inliers: 8, refits: 4, progressive: true }
    }
}

impl Ransac {
    /// Inlier threshold on the transfer error, pixels. Default: 1.0.
    #[must_use]
    pub fn threshold(mut self, px: f64) -> Self {
        self.threshold = px;
        self
    }

    /// Probability of having drawn one all-inlier sample before stopping. Default: 0.999.
    #[must_use]
    pub fn confidence(mut self, p: f64) -> Self {
        self.confidence = p;
        self
    }

    /// Hard cap on hypotheses (the speed knob). Default: 500.
    #[must_use]
    pub fn max_iterations(mut self, n: u32) -> Self {
        self.max_iterations = n;
        self
    }

    /// Fewest inliers an accepted estimate has (at least the class's minimal sample + 1, so a
    /// minimal sample alone never passes). Default: 8.
    #[must_use]
    pub fn min_inliers(mut self, n: usize) -> Self {
        self.min_inliers = n;
        self
    }

    /// Least-squares refits on the inliers after each new best hypothesis. Default: 4.
    #[must_use]
    pub fn refits(mut self, n: u32) -> Self {
        self.refits = n;
        self
    }

    /// Sample the best-ranked correspondences first (input order is the ranking). Default: true.
    #[must_use]
    pub fn progressive(mut self, on: bool) -> Self {
        self.progressive = on;
        self
    }

    /// The inlier threshold, pixels.
    pub fn inlier_threshold(&self) -> f64 {
        self.threshold
    }

    fn need(&self, class: ModelClass) -> usize {
        self.min_inliers.max(class.min_samples() + 1)
    }
}

/// An accepted estimate.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// The transform (frame to reference).
    pub transform: Transform,
    /// Indices (into the input) of the inliers.
    pub inliers: Vec<usize>,
    /// RMS transfer error of the inliers, pixels.
    pub rms: f64,
    /// Hypotheses drawn.
    pub iterations: u32,
}

/// MSAC cost of `m` over all correspondences, and its inlier count.
fn cost(m: &DMat3, src: &[DVec2], dst: &[DVec2], t2: f64) -> (f64, usize) {
    residuals(m, src, dst).fold((0.0, 0), |(c, n), r| {
        let r2 = r * r;
        if r2 < t2 { (c + r2, n + 1) } else { (c + t2, n) }
    })
}

fn inliers(m: &DMat3, src: &[DVec2], dst: &[DVec2], t: f64) -> Vec<usize> {
    residuals(m, src, dst).enumerate().filter(|&(_, r)| r < t).map(|(i, _)| i).collect()
}

fn subset(idx: &[usize], pts: &[DVec2]) -> Vec<DVec2> {
    idx.iter().map(|&i| pts[i]).collect()
}

/// Fits `class` to `src -> dst` robustly. The input order is the match ranking, best first
/// (used by progressive sampling). Correspondences with a non-finite coordinate are never
/// sampled and never inliers.
///
/// # Panics
/// When `src` and `dst` differ in length.
pub fn ransac<R: Rng + ?Sized>(class: ModelClass, src: &[DVec2], dst: &[DVec2], cfg: &Ransac, rng: &mut R) -> Result<Estimate, EstimateError> {
    assert_eq!(src.len(), dst.len(), "correspondence lists differ in length");
    let finite: Vec<usize> = (0..src.len()).filter(|&i| src[i].is_finite() && dst[i].is_finite()).collect();
    let m = class.min_samples();
    let need = cfg.need(class);
    if finite.len() < need {
        return Err(EstimateError::TooFew { class, have: finite.len(), need });
    }
    let n = finite.len();
    let t2 = cfg.threshold * cfg.threshold;
    // Degenerate-sample distance: a tenth of the threshold, at least a thousandth of a pixel.
    let min_dist = (cfg.threshold * 0.1).max(1e-3);
    let mut best: Option<(DMat3, f64, usize)> = None;
    let mut needed = cfg.max_iterations;
    let mut iterations = 0;
    let mut sample = [0usize; 4];
    let (mut ss, mut sd) = ([DVec2::ZERO; 4], [DVec2::ZERO; 4]);
    while iterations < needed.min(cfg.max_iterations) {
        iterations += 1;
        // Progressive pool: the best 2m + t matches at iteration t, then all of them.
        let pool = if cfg.progressive { n.min(2 * m + iterations as usize) } else { n };
        draw(rng, pool, &mut sample[..m]);
        for k in 0..m {
            ss[k] = src[finite[sample[k]]];
            sd[k] = dst[finite[sample[k]]];
        }
        if is_degenerate_sample(class, &ss[..m], &sd[..m], min_dist) {
            continue;
        }
        let Some(h) = fit(class, &ss[..m], &sd[..m]) else { continue };
        let (c, count) = cost(&h, src, dst, t2);
        if best.is_some_and(|(_, bc, _)| c >= bc) {
            continue;
        }
        let (h, c, count) = refine(class, h, c, count, src, dst, cfg);
        best = Some((h, c, count));
        needed = iterations_needed(count as f64 / n as f64, m, cfg.confidence);
    }
    let Some((h, _, count)) = best else {
        return Err(EstimateError::NoConsensus { class, best: 0, need });
    };
    if count < need {
        return Err(EstimateError::NoConsensus { class, best: count, need });
    }
    let idx = inliers(&h, src, dst, cfg.threshold);
    let rms = (residuals(&h, &subset(&idx, src), &subset(&idx, dst)).map(|r| r * r).sum::<f64>() / idx.len() as f64).sqrt();
    Ok(Estimate { transform: Transform { class, m: h }, inliers: idx, rms, iterations })
}

/// Local optimisation: refit on the inliers while the MSAC cost falls.
fn refine(class: ModelClass, mut h: DMat3, mut c: f64, mut count: usize, src: &[DVec2], dst: &[DVec2], cfg: &Ransac) -> (DMat3, f64, usize) {
    let t2 = cfg.threshold * cfg.threshold;
    for _ in 0..cfg.refits {
        let idx = inliers(&h, src, dst, cfg.threshold);
        let Some(h2) = fit(class, &subset(&idx, src), &subset(&idx, dst)) else { break };
        let (c2, n2) = cost(&h2, src, dst, t2);
        if c2 >= c {
            break;
        }
        (h, c, count) = (h2, c2, n2);
    }
    (h, c, count)
}

/// Distinct indices in `0..pool` into `out`, by rejection (samples are at most 4 long).
fn draw<R: Rng + ?Sized>(rng: &mut R, pool: usize, out: &mut [usize]) {
    debug_assert!(pool >= out.len() && pool <= u32::MAX as usize);
    for k in 0..out.len() {
        out[k] = loop {
            let i = rng.random_range(0..pool as u32) as usize;
            if !out[..k].contains(&i) {
                break i;
            }
        };
    }
}

/// Hypotheses needed to draw an all-inlier sample of size `m` with probability `confidence`
/// when a fraction `w` of the matches are inliers.
fn iterations_needed(w: f64, m: usize, confidence: f64) -> u32 {
    let p_good = w.powi(m as i32);
    if p_good >= 1.0 - 1e-12 {
        return 1;
    }
    if p_good <= 0.0 {
        return u32::MAX;
    }
    let k = (1.0 - confidence).ln() / (1.0 - p_good).ln();
    if k.is_finite() { k.ceil().clamp(1.0, u32::MAX as f64) as u32 } else { u32::MAX }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn iteration_count_follows_the_formula() {
        // 50% inliers, 4-point samples, 99% confidence: 72 hypotheses (Hartley & Zisserman table 4.3).
        assert_eq!(iterations_needed(0.5, 4, 0.99), 72);
        assert_eq!(iterations_needed(1.0, 4, 0.99), 1);
        assert_eq!(iterations_needed(0.0, 2, 0.99), u32::MAX);
    }
}
