//! Least-squares fits of each model class; on a minimal sample they are the minimal solvers.
//!
//! All classes but translation are fitted on Hartley-normalised points (each set moved to its
//! centroid and scaled to mean distance sqrt 2) and mapped back, so a 4096-pixel image is as
//! well conditioned as a unit square. The homography is the DLT: the unit null vector of
//! `A^T A` (smallest eigenvalue), with no component forced to 1, so maps with `h33` near 0 are
//! still found. Exactly four points (RANSAC's minimal samples) take the 8x8 system with
//! `h33 = 1` instead, safe there because conditioning centres both point sets (see
//! `homography4`), and fall back to the DLT when it is singular.

use glam::{DMat2, DMat3, DVec2};

use super::eigen::symmetric_eigen;
use super::{apply, ModelClass};

/// Smallest ratio of the second-smallest to the largest eigenvalue of the DLT's normal matrix:
/// below it the null space is not one-dimensional (three collinear points, or fewer than
/// four independent ones) and the homography is not determined.
const DLT_RANK_GAP: f64 = 1e-10;
/// Smallest `det / trace^2` of a conditioned 2x2 scatter matrix: below it the points are
/// collinear (the affine fit is not determined).
const SCATTER_MIN: f64 = 1e-10;

/// Fits `class` to `src -> dst` by least squares. `None` when there are too few
/// correspondences, a coordinate is not finite, the points are degenerate for the class
/// (coincident, collinear), or the fit would reflect the image (a camera cannot mirror it).
pub fn fit(class: ModelClass, src: &[DVec2], dst: &[DVec2]) -> Option<DMat3> {
    if src.len() != dst.len() || src.len() < class.min_samples() || !src.iter().chain(dst).all(|p| p.is_finite()) {
        return None;
    }
    if class == ModelClass::Translation {
        let t = dst.iter().zip(src).map(|(d, s)| *d - *s).sum::<DVec2>() / src.len() as f64;
        return Some(DMat3::from_translation(t));
    }
    let (ts, ns) = condition(src)?;
    let (td, nd) = condition(dst)?;
    let mn = match class {
        ModelClass::Similarity => similarity(&ns, &nd)?,
        ModelClass::Affine => affine(&ns, &nd)?,
        _ => homography(&ns, &nd)?,
    };
    let m = td.inverse() * mn * ts;
    (m.is_finite() && keeps_orientation(&m, src)).then_some(m)
}

/// True when every point of `src` lies on the same side of `m`'s horizon (the homogeneous
/// `w` has one sign) and `m` does not mirror the image there: the Jacobian's determinant,
/// `det(m) / w^3`, is positive.
fn keeps_orientation(m: &DMat3, src: &[DVec2]) -> bool {
    let row = m.row(2);
    let w = |p: &DVec2| row.dot(p.extend(1.0));
    let sign = w(&src[0]).signum();
    src.iter().all(|p| w(p) * sign > 0.0) && m.determinant() * sign > 0.0
}

/// Hartley conditioning: the similarity taking `pts` to centroid 0 and mean distance sqrt 2,
/// and the conditioned points. `None` when all points coincide.
fn condition(pts: &[DVec2]) -> Option<(DMat3, Vec<DVec2>)> {
    let c = pts.iter().sum::<DVec2>() / pts.len() as f64;
    let mean = pts.iter().map(|p| p.distance(c)).sum::<f64>() / pts.len() as f64;
    if mean.is_nan() || mean <= 1e-9 * c.length().max(1.0) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / mean;
    let t = DMat3::from_scale_angle_translation(DVec2::splat(s), 0.0, -c * s);
    Some((t, pts.iter().map(|p| (*p - c) * s).collect()))
}

/// Centred points: `x' = a x - b y`, `y' = b x + a y` (Umeyama without reflection).
fn similarity(s: &[DVec2], d: &[DVec2]) -> Option<DMat3> {
    let (mut num_a, mut num_b, mut den) = (0.0, 0.0, 0.0);
    for (p, q) in s.iter().zip(d) {
        num_a += p.x * q.x + p.y * q.y;
        num_b += p.x * q.y - p.y * q.x;
        den += p.length_squared();
    }
    let (a, b) = (num_a / den, num_b / den);
    (a * a + b * b > 1e-12).then(|| DMat3::from_cols_array(&[a, b, 0.0, -b, a, 0.0, 0.0, 0.0, 1.0]))
}

/// Centred points: `M = (sum d s^T) (sum s s^T)^-1`.
fn affine(s: &[DVec2], d: &[DVec2]) -> Option<DMat3> {
    let mut ss = DMat2::ZERO;
    let mut ds = DMat2::ZERO;
    for (p, q) in s.iter().zip(d) {
        ss += DMat2::from_cols(*p * p.x, *p * p.y);
        ds += DMat2::from_cols(*q * p.x, *q * p.y);
    }
    let tr = ss.x_axis.x + ss.y_axis.y;
    if ss.determinant() <= SCATTER_MIN * tr * tr {
        return None;
    }
    let m = ds * ss.inverse();
    Some(DMat3::from_cols(m.x_axis.extend(0.0), m.y_axis.extend(0.0), glam::DVec3::Z))
}

/// Exactly four conditioned correspondences: the 8x8 linear system with `h33 = 1`, by
/// Gaussian elimination with partial pivoting (a tenth of the DLT's cost: RANSAC's minimal
/// solver). Conditioning puts both centroids at the origin, which a non-degenerate
/// homography of the sample maps to a finite point, so `h33` is far from 0 here. `None` when
/// the system is singular (collinear points).
fn homography4(s: &[DVec2], d: &[DVec2]) -> Option<DMat3> {
    let mut a = [[0.0f64; 9]; 8];
    for (i, (p, q)) in s.iter().zip(d).enumerate() {
        a[2 * i] = [p.x, p.y, 1.0, 0.0, 0.0, 0.0, -q.x * p.x, -q.x * p.y, q.x];
        a[2 * i + 1] = [0.0, 0.0, 0.0, p.x, p.y, 1.0, -q.y * p.x, -q.y * p.y, q.y];
    }
    for c in 0..8 {
        let pivot = (c..8).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        let size = a[pivot][c].abs();
        if size.is_nan() || size <= 1e-10 {
            return None;
        }
        a.swap(c, pivot);
        for r in c + 1..8 {
            let f = a[r][c] / a[c][c];
            let pivot_row = a[c];
            for (x, p) in a[r][c..].iter_mut().zip(&pivot_row[c..]) {
                *x -= f * p;
            }
        }
    }
    let mut h = [0.0f64; 9];
    h[8] = 1.0;
    for r in (0..8).rev() {
        let s: f64 = (r + 1..8).map(|k| a[r][k] * h[k]).sum();
        h[r] = (a[r][8] - s) / a[r][r];
    }
    Some(DMat3::from_cols_array(&h).transpose())
}

/// DLT: the null vector of the 2n x 9 system, through the 9x9 normal matrix.
fn homography(s: &[DVec2], d: &[DVec2]) -> Option<DMat3> {
    if s.len() == 4 {
        if let Some(h) = homography4(s, d) {
            return Some(h);
        }
    }
    let mut ata = [[0.0f64; 9]; 9];
    for (p, q) in s.iter().zip(d) {
        let rows = [
            [-p.x, -p.y, -1.0, 0.0, 0.0, 0.0, q.x * p.x, q.x * p.y, q.x],
            [0.0, 0.0, 0.0, -p.x, -p.y, -1.0, q.y * p.x, q.y * p.y, q.y],
        ];
        for r in rows {
            for i in 0..9 {
                for j in 0..9 {
                    ata[i][j] += r[i] * r[j];
                }
            }
        }
    }
    let (vals, vecs) = symmetric_eigen(ata);
    if vals[1].is_nan() || vals[1] <= DLT_RANK_GAP * vals[8] {
        return None;
    }
    let h = vecs[0];
    Some(DMat3::from_cols_array(&h).transpose())
}

/// True when a minimal sample cannot determine `class`: two points (in either image) closer
/// than `min_dist` pixels, or, for affine and homography, three points nearly collinear
/// (the triangle's height under `min_dist`).
pub fn is_degenerate_sample(class: ModelClass, src: &[DVec2], dst: &[DVec2], min_dist: f64) -> bool {
    for pts in [src, dst] {
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                if pts[i].distance(pts[j]) < min_dist {
                    return true;
                }
                if matches!(class, ModelClass::Affine | ModelClass::Homography) {
                    for k in j + 1..pts.len() {
                        let (a, b) = (pts[j] - pts[i], pts[k] - pts[i]);
                        let base = a.length().max(b.length()).max((pts[k] - pts[j]).length());
                        if a.perp_dot(b).abs() < min_dist * base {
                            return true;
                        }
                    }
                }
            }
        }
    }
    false
}

/// Transfer error of each correspondence under `m` (infinite where a point does not map).
pub fn residuals<'a>(m: &DMat3, src: &'a [DVec2], dst: &'a [DVec2]) -> impl Iterator<Item = f64> + 'a {
    let m = *m;
    src.iter().zip(dst).map(move |(s, d)| apply(&m, *s).map_or(f64::INFINITY, |p| p.distance(*d)))
}

#[cfg(test)]
mod tests;
