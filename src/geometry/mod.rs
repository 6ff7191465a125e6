//! Plane-to-plane transforms between a frame and the reference, from the least general to the
//! most: translation (2 parameters), similarity (4), affine (6), homography (8). A camera that
//! only translates in front of a plane needs the first; the rest absorb rotation, zoom, tilt.
//!
//! Matrices map frame pixels to reference pixels (DESIGN.md), are f64 and row-major at the
//! API (`[f64; 9]`); internally glam's column-major `DMat3`. Fits ([`fit`]) condition their
//! points first (Hartley: centroid to the origin, mean distance sqrt 2), so coordinates up to
//! thousands of pixels cost no precision, and refuse degenerate samples with `None`.

mod eigen;
mod fit;

pub use fit::{fit, is_degenerate_sample, residuals};

use glam::{DMat3, DVec2, DVec3};
use serde::{Deserialize, Serialize};

/// The kind of transform.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelClass {
    /// `x' = x + t`.
    Translation,
    /// Rotation, uniform scale and translation (no reflection).
    Similarity,
    /// Any linear map plus translation (no reflection).
    Affine,
    /// A plane projective map.
    Homography,
}

impl ModelClass {
    /// All classes, least general first.
    pub const ALL: [ModelClass; 4] = [ModelClass::Translation, ModelClass::Similarity, ModelClass::Affine, ModelClass::Homography];

    /// Degrees of freedom.
    pub fn params(self) -> usize {
        match self {
            ModelClass::Translation => 2,
            ModelClass::Similarity => 4,
            ModelClass::Affine => 6,
            ModelClass::Homography => 8,
        }
    }

    /// Correspondences a minimal sample needs (each gives two equations).
    pub fn min_samples(self) -> usize {
        self.params() / 2
    }

    /// The lower-case name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            ModelClass::Translation => "translation",
            ModelClass::Similarity => "similarity",
            ModelClass::Affine => "affine",
            ModelClass::Homography => "homography",
        }
    }
}

/// A transform with its class.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    /// What kind of transform `m` is.
    pub class: ModelClass,
    /// The matrix (frame pixels to reference pixels).
    pub m: DMat3,
}

impl Transform {
    /// The identity, of class `class`.
    pub fn identity(class: ModelClass) -> Self {
        Transform { class, m: DMat3::IDENTITY }
    }

    /// A pure translation.
    pub fn translation(t: DVec2) -> Self {
        Transform { class: ModelClass::Translation, m: DMat3::from_translation(t) }
    }

    /// From a row-major 3x3 array.
    pub fn from_row_major(class: ModelClass, r: [f64; 9]) -> Self {
        Transform { class, m: DMat3::from_cols_array(&r).transpose() }
    }

    /// The row-major 3x3 array, scaled so that `m[8]` is 1 when that is possible (reports
    /// read better; a homography with `h33` near 0 is left as it is).
    pub fn to_row_major(&self) -> [f64; 9] {
        let r = self.m.transpose().to_cols_array();
        let s = r[8];
        if s.abs() > 1e-12 { r.map(|v| v / s) } else { r }
    }

    /// Maps a point; `None` where the point maps to infinity (homography horizon) or the
    /// result is not finite.
    pub fn apply(&self, p: DVec2) -> Option<DVec2> {
        apply(&self.m, p)
    }

    /// The inverse transform, when the matrix is invertible.
    pub fn inverse(&self) -> Option<Transform> {
        let det = self.m.determinant();
        (det.is_finite() && det.abs() > 1e-300).then(|| Transform { class: self.class, m: self.m.inverse() })
    }
}

/// `m` applied to `p` in homogeneous coordinates.
pub(crate) fn apply(m: &DMat3, p: DVec2) -> Option<DVec2> {
    let v = *m * DVec3::new(p.x, p.y, 1.0);
    let q = DVec2::new(v.x / v.z, v.y / v.z);
    (v.z.abs() > 1e-12 * (v.x.abs() + v.y.abs()).max(1.0) && q.is_finite()).then_some(q)
}

/// The registration error of DESIGN.md: mean distance between where `est` and `truth` send
/// the four corners of the rectangle `[x, y, w, h]`. Infinite when either fails to map one.
pub fn corner_error(est: &Transform, truth: &Transform, rect: [f64; 4]) -> f64 {
    let [x, y, w, h] = rect;
    let corners = [DVec2::new(x, y), DVec2::new(x + w, y), DVec2::new(x, y + h), DVec2::new(x + w, y + h)];
    let mut sum = 0.0;
    for c in corners {
        match (est.apply(c), truth.apply(c)) {
            (Some(a), Some(b)) => sum += a.distance(b),
            _ => return f64::INFINITY,
        }
    }
    sum / 4.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_major_round_trip_and_apply() {
        let r = [1.0, 0.1, 5.0, -0.2, 0.9, 7.0, 1e-4, 2e-4, 1.0];
        let t = Transform::from_row_major(ModelClass::Homography, r);
        assert_eq!(t.to_row_major(), r);
        let p = t.apply(DVec2::new(10.0, 20.0)).unwrap();
        let w = 1e-4 * 10.0 + 2e-4 * 20.0 + 1.0;
        assert!((p.x - (10.0 + 2.0 + 5.0) / w).abs() < 1e-12 && (p.y - (-2.0 + 18.0 + 7.0) / w).abs() < 1e-12);
        let back = t.inverse().unwrap().apply(p).unwrap();
        assert!(back.distance(DVec2::new(10.0, 20.0)) < 1e-9);
        let horizon = Transform::from_row_major(ModelClass::Homography, [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -0.01, 0.0, 1.0]);
        assert!(horizon.apply(DVec2::new(100.0, 3.0)).is_none());
        assert!(Transform::from_row_major(ModelClass::Affine, [0.0; 9]).inverse().is_none());
    }

    #[test]
    fn corner_error_of_a_shift() {
        let a = Transform::translation(DVec2::new(3.0, 4.0));
        assert_eq!(corner_error(&a, &Transform::identity(ModelClass::Translation), [0.0, 0.0, 10.0, 10.0]), 5.0);
    }
}
