//! Direct alignment: the focus region's intensities aligned coarse to fine by inverse-
//! compositional Lucas-Kanade (Baker & Matthews 2004) under the chosen model class. It is the
//! sub-pixel refinement after a feature fit, and the registration itself where a subject has
//! too few corners (plaster, skin, a painted wall).
//!
//! Brightness and contrast changes between frames are taken out by normalising both the
//! template and the warped frame to zero mean and unit variance over the pixels both see
//! (a ZNCC-flavoured error), so exposure drift does not bias the geometry.
//!
//! The warp is parameterised in coordinates centred on the region and scaled by its size,
//! so the Gauss-Newton system is well conditioned whatever the image size; each level works on
//! its own pyramid level with the pixel-centre convention of [`crate::raster::Pyramid`].
//!
//! # Fixed point
//! The per-pixel work is integer (`level.rs` has the details, `kernels` the bit budgets):
//! the warped frame is sampled bilinearly at Q8 positions into Q4 intensities
//! ([`crate::kernels::bilinear_shift`] for a pure shift, the common case, else a per-pixel
//! gather of [`crate::kernels::bilinear_point`]), the template's steepest-descent images are
//! Q6 in i16, and each iteration's sums (of the samples, their squares, and their products
//! with the template and with every steepest-descent image) are exact i64 dot products
//! ([`crate::kernels::dots`]). The normalised error is never formed per pixel: it is affine in
//! the sample, so its products with the steepest-descent images follow from those sums
//! exactly, in i128, and the squared error from the correlation (`2 (1 - ZNCC)`).
//!
//! What stays f64 is per iteration or per level: the warp, the 8x8 Gauss-Newton solve, the
//! warp update and the convergence test; per pixel, only the positions of a general
//! (non-shift) warp, computed in f64 and rounded to Q8 before the integer sampling (a pure
//! shift needs one position). Rounding positions to 1/256 pixel bounds the sampling error
//! (see `kernels`) and shows as at most about 1/512 pixel in the estimate, so a level also
//! stops once its steps fall under that; the accuracy tests of the integration suite and the
//! golden report hold with it.

use std::sync::OnceLock;

use glam::DMat3;

use crate::geometry::ModelClass;
use crate::raster::Pyramid;

mod level;
mod search;

pub use search::search_translation;

/// Direct-alignment settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectAlign {
    iterations: usize,
    tolerance: f64,
    min_pixels: usize,
}

impl Default for DirectAlign {
    fn default() -> Self {
        DirectAlign { iterations: 30, tolerance: 1e-3, min_pixels: 64 }
    }
}

impl DirectAlign {
    /// Gauss-Newton steps per level at most. Default: 30.
    #[must_use]
    pub fn iterations(mut self, n: usize) -> Self {
        self.iterations = n;
        self
    }

    /// Stop a level when no corner of the region moves more than this, pixels of that level;
    /// steps under 1/512 pixel (half the fixed-point position quantum) always stop it.
    /// Default: 0.001.
    #[must_use]
    pub fn tolerance(mut self, px: f64) -> Self {
        self.tolerance = px;
        self
    }
}

/// Why direct alignment gave no answer.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum AlignError {
    /// The region has too few pixels with texture, or left the frame.
    #[error("direct alignment: {have} usable pixels in the focus region, {need} needed")]
    TooFewPixels {
        /// Pixels that had texture and stayed inside the frame.
        have: usize,
        /// The minimum.
        need: usize,
    },
    /// The region is flat (no intensity variation to align).
    #[error("direct alignment: the focus region is flat")]
    Flat,
    /// The Gauss-Newton system is singular (texture along one direction only).
    #[error("direct alignment: the focus region's texture does not fix the {class} parameters", class = .0.name())]
    Singular(ModelClass),
    /// The estimate left the image or stopped being finite.
    #[error("direct alignment diverged")]
    Diverged,
}

/// Result of an alignment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aligned {
    /// The warp from reference pixels to frame pixels (level 0).
    pub warp: DMat3,
    /// RMS of the normalised intensity error at the finest level, at the end (unitless, in
    /// units of the template's standard deviation: 0 is perfect, about 1.4 is unrelated content).
    pub residual: f64,
    /// The same at the start of the finest level: what the warp it was given scored.
    pub start_residual: f64,
    /// Pixels used at the finest level.
    pub pixels: usize,
}

/// The reference side of direct alignment: the template pyramid and the region every frame
/// aligns, with each level's template (its Q4 pixels, steepest-descent images and their sums)
/// built for a class on first use and kept. That is the inverse-compositional method's point:
/// the template side is the same for every frame, so it is made once, not once a frame (it
/// cost more than the Gauss-Newton steps of a `fast` refinement).
#[derive(Debug)]
pub struct Target {
    pyramid: Pyramid<1>,
    region: [f64; 4],
    /// Per level, per class of [`ModelClass::ALL`].
    templates: Vec<[OnceLock<Option<level::Template>>; 4]>,
}

impl Target {
    /// Aligns `region` (`[x0, y0, x1, y1]`, level-0 pixels) of `pyramid`.
    pub fn new(pyramid: Pyramid<1>, region: [f64; 4]) -> Target {
        let templates = (0..pyramid.len()).map(|_| Default::default()).collect();
        Target { pyramid, region, templates }
    }

    /// The template pyramid.
    pub fn pyramid(&self) -> &Pyramid<1> {
        &self.pyramid
    }

    /// The region, level-0 pixels.
    pub fn region(&self) -> [f64; 4] {
        self.region
    }

    /// Level `l`'s template for `class`; `None` when the region has no pixel inside that
    /// level's gradient border.
    fn template(&self, l: usize, class: ModelClass) -> Option<&level::Template> {
        let c = ModelClass::ALL.iter().position(|&a| a == class).expect("every class is in ALL");
        self.templates[l][c].get_or_init(|| level::Template::new(self.pyramid.level(l), l, self.region, class)).as_ref()
    }
}

/// Fewest pixels a coarse level works with.
const COARSE_MIN_PIXELS: usize = 16;

/// Level-`l` coordinates of level-0 ones: `x_l = (x + 0.5) / 2^l - 0.5`.
fn level_matrix(l: usize) -> DMat3 {
    let s = 1.0 / (1u64 << l) as f64;
    DMat3::from_cols_array(&[s, 0.0, 0.0, 0.0, s, 0.0, 0.5 * s - 0.5, 0.5 * s - 0.5, 1.0])
}

/// The incremental warp of parameters `p` in centred, scaled coordinates.
fn increment(class: ModelClass, p: &[f64]) -> DMat3 {
    let r = match class {
        ModelClass::Translation => [1.0, 0.0, p[0], 0.0, 1.0, p[1], 0.0, 0.0, 1.0],
        ModelClass::Similarity => [1.0 + p[0], -p[1], p[2], p[1], 1.0 + p[0], p[3], 0.0, 0.0, 1.0],
        ModelClass::Affine => [1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], 0.0, 0.0, 1.0],
        ModelClass::Homography => [1.0 + p[0], p[1], p[2], p[3], 1.0 + p[4], p[5], p[6], p[7], 1.0],
    };
    DMat3::from_cols_array(&r).transpose()
}

/// dW/dp at the identity, at centred coordinates (u, v): the x row then the y row.
fn jacobian(class: ModelClass, u: f64, v: f64, jx: &mut [f64; 8], jy: &mut [f64; 8]) {
    match class {
        ModelClass::Translation => {
            (jx[0], jx[1], jy[0], jy[1]) = (1.0, 0.0, 0.0, 1.0);
        }
        ModelClass::Similarity => {
            jx[..4].copy_from_slice(&[u, -v, 1.0, 0.0]);
            jy[..4].copy_from_slice(&[v, u, 0.0, 1.0]);
        }
        ModelClass::Affine => {
            jx[..6].copy_from_slice(&[u, v, 1.0, 0.0, 0.0, 0.0]);
            jy[..6].copy_from_slice(&[0.0, 0.0, 0.0, u, v, 1.0]);
        }
        ModelClass::Homography => {
            jx.copy_from_slice(&[u, v, 1.0, 0.0, 0.0, 0.0, -u * u, -u * v]);
            jy.copy_from_slice(&[0.0, 0.0, 0.0, u, v, 1.0, -u * v, -v * v]);
        }
    }
}

/// Solves the symmetric positive-definite `k x k` system by Cholesky; `None` when it is not
/// positive definite enough (relative pivot under 1e-12).
fn solve_spd(a: &[[f64; 8]; 8], b: &[f64; 8], k: usize) -> Option<[f64; 8]> {
    let mut l = [[0.0; 8]; 8];
    let scale = (0..k).map(|i| a[i][i]).fold(0.0, f64::max);
    for i in 0..k {
        for j in 0..=i {
            let s: f64 = a[i][j] - (0..j).map(|m| l[i][m] * l[j][m]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 1e-12 * scale {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut y = [0.0; 8];
    for i in 0..k {
        y[i] = (b[i] - (0..i).map(|m| l[i][m] * y[m]).sum::<f64>()) / l[i][i];
    }
    let mut x = [0.0; 8];
    for i in (0..k).rev() {
        x[i] = (y[i] - (i + 1..k).map(|m| l[m][i] * x[m]).sum::<f64>()) / l[i][i];
    }
    Some(x)
}

/// Aligns the target's region into the image pyramid under `class`, starting from `init`
/// (reference to frame, level 0), from level `start_level` (clamped to both pyramids) down
/// to 0.
pub fn align(target: &Target, image: &Pyramid<1>, class: ModelClass, init: DMat3, start_level: usize, cfg: &DirectAlign) -> Result<Aligned, AlignError> {
    let top = start_level.min(target.pyramid.len() - 1).min(image.len() - 1);
    let mut warp = init;
    let mut last = None;
    for l in (0..=top).rev() {
        // Coarse levels only find the shift (more parameters there, from a far start, fit the
        // blur instead); levels 1 and 0 fit the full class. A coarse level too small or too
        // flat to say anything is skipped; level 0 decides.
        let class_here = if l >= 2 { ModelClass::Translation } else { class };
        let tpl = target.template(l, class_here).ok_or(AlignError::TooFewPixels { have: 0, need: cfg.min_pixels });
        match tpl.and_then(|tpl| level::align_level(tpl, image.level(l), l, warp, cfg)) {
            Ok((w, start, residual, pixels)) => {
                warp = w;
                last = Some((start, residual, pixels));
            }
            Err(e) if l == 0 => return Err(e),
            Err(_) => {}
        }
    }
    let (start_residual, residual, pixels) = last.ok_or(AlignError::TooFewPixels { have: 0, need: cfg.min_pixels })?;
    Ok(Aligned { warp, residual, start_residual, pixels })
}

#[cfg(test)]
mod tests;
