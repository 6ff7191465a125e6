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

use glam::{DMat3, DVec2, DVec3};

use crate::geometry::ModelClass;
use crate::raster::{Gray, Pyramid};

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

    /// Stop a level when no corner of the region moves more than this, pixels of that level.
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

/// Bilinear sample at (x, y); `None` outside the pixel centres' hull.
fn sample(img: &Gray, x: f64, y: f64) -> Option<f64> {
    let (w, h) = (img.width(), img.height());
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = ((x.floor() as usize).min(w.saturating_sub(2)), (y.floor() as usize).min(h.saturating_sub(2)));
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let px = |xx: usize, yy: usize| img.as_slice()[yy.min(h - 1) * w + xx.min(w - 1)] as f64;
    let top = px(x0, y0) * (1.0 - fx) + px(x0 + 1, y0) * fx;
    let bottom = px(x0, y0 + 1) * (1.0 - fx) + px(x0 + 1, y0 + 1) * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

/// Adds `sign * sd sd^T` to the lower triangle of `h` (the first `k` rows and columns).
fn accumulate_outer(h: &mut [[f64; 8]; 8], sd: &[f64; 8], k: usize, sign: f64) {
    for r in 0..k {
        let a = sign * sd[r];
        for (q, hq) in h[r][..=r].iter_mut().enumerate() {
            *hq += a * sd[q];
        }
    }
}

/// Mean and standard deviation.
fn mean_std(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut n, mut s1, mut s2) = (0.0, 0.0, 0.0);
    for v in values {
        n += 1.0;
        s1 += v;
        s2 += v * v;
    }
    let m = s1 / n;
    (m, (s2 / n - m * m).max(0.0).sqrt())
}

/// The common case of a pure shift whose rectangle `[x0, y0, x1, y1]` (inclusive) lands
/// strictly inside the image: every sample shares one pair of bilinear weights, so rows are
/// interpolated as slices. Fills `out` (row-major over the rectangle) with exactly what
/// [`sample`] gives and returns true; returns false (touching nothing) otherwise.
fn shifted_rectangle(img: &Gray, wl: &DMat3, [x0, y0, x1, y1]: [usize; 4], out: &mut [f64]) -> bool {
    if wl.x_axis != DVec3::X || wl.y_axis != DVec3::Y || wl.z_axis.z != 1.0 {
        return false;
    }
    let (tx, ty) = (wl.z_axis.x, wl.z_axis.y);
    let (ax, ay) = (x0 as f64 + tx, y0 as f64 + ty);
    let (bx, by) = (x1 as f64 + tx, y1 as f64 + ty);
    let (w, h) = (img.width() as f64, img.height() as f64);
    if !(ax >= 0.0 && ay >= 0.0 && bx < w - 1.0 && by < h - 1.0) {
        return false;
    }
    let cols = x1 - x0 + 1;
    for (r, row_out) in out.chunks_exact_mut(cols).enumerate() {
        // Per sample as in `sample`: x0 = floor(x), fx = x - x0, both exact per position.
        let y = (y0 + r) as f64 + ty;
        let yi = y.floor() as usize;
        let fy = y - yi as f64;
        let (top, bottom) = (img.row(yi), img.row(yi + 1));
        for (c, o) in row_out.iter_mut().enumerate() {
            let x = (x0 + c) as f64 + tx;
            let xi = x.floor() as usize;
            let fx = x - xi as f64;
            let t = top[xi] as f64 * (1.0 - fx) + top[xi + 1] as f64 * fx;
            let b = bottom[xi] as f64 * (1.0 - fx) + bottom[xi + 1] as f64 * fx;
            *o = t * (1.0 - fy) + b * fy;
        }
    }
    true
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

/// Aligns `region` (`[x0, y0, x1, y1]`, reference level-0 pixels) of the template pyramid
/// into the image pyramid under `class`, starting from `init` (reference to frame, level 0),
/// from level `start_level` (clamped to both pyramids) down to 0.
pub fn align(template: &Pyramid<1>, image: &Pyramid<1>, region: [f64; 4], class: ModelClass, init: DMat3, start_level: usize, cfg: &DirectAlign) -> Result<Aligned, AlignError> {
    let top = start_level.min(template.len() - 1).min(image.len() - 1);
    let mut warp = init;
    let mut last = None;
    for l in (0..=top).rev() {
        // Coarse levels only find the shift (more parameters there, from a far start, fit the
        // blur instead); levels 1 and 0 fit the full class. A coarse level too small or too
        // flat to say anything is skipped; level 0 decides.
        let class_here = if l >= 2 { ModelClass::Translation } else { class };
        match align_level(template.level(l), image.level(l), l, region, class_here, warp, cfg) {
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

/// Exhaustive search for the shift of `region` (reference level-0 pixels, `[x0, y0, x1, y1]`)
/// that best matches the frame, on pyramid level `level`, over +-`radius` pixels of that level
/// around `init`'s shift, by normalised cross-correlation. The start for [`align`] when no
/// feature fit is there to give one: Lucas-Kanade only converges from within about a pixel of
/// the answer at its coarsest level, and a low-texture region's coarse levels carry little.
/// Returns `init` with its translation replaced (level-0 pixels), the best correlation, and
/// the best correlation more than 2 pixels (of that level) away from it: a runner-up close to
/// the best means the region's texture repeats or is too weak to say where it is.
pub fn search_translation(template: &Pyramid<1>, image: &Pyramid<1>, region: [f64; 4], init: DMat3, level: usize, radius: i32) -> (DMat3, f64, f64) {
    let l = level.min(template.len() - 1).min(image.len() - 1);
    let (t, img) = (template.level(l), image.level(l));
    let lm = level_matrix(l);
    let a = lm * DVec3::new(region[0], region[1], 1.0);
    let b = lm * DVec3::new(region[2], region[3], 1.0);
    let (x0, y0) = (a.x.ceil().max(0.0) as usize, a.y.ceil().max(0.0) as usize);
    let (x1, y1) = ((b.x.floor() as usize).min(t.width() - 1), (b.y.floor() as usize).min(t.height() - 1));
    let tv: Vec<(i64, i64, f64)> = (y0..=y1).flat_map(|y| (x0..=x1).map(move |x| (x as i64, y as i64, t.row(y)[x] as f64))).collect();
    let base = lm * init * lm.inverse() * DVec3::new((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0, 1.0);
    let centre_shift = (base.x / base.z - (x0 + x1) as f64 / 2.0, base.y / base.z - (y0 + y1) as f64 / 2.0);
    let (sx, sy) = (centre_shift.0.round() as i64, centre_shift.1.round() as i64);
    let (w, h) = (img.width() as i64, img.height() as i64);
    let mut scores = Vec::new();
    for dy in -radius as i64..=radius as i64 {
        for dx in -radius as i64..=radius as i64 {
            let (ox, oy) = (sx + dx, sy + dy);
            let (mut n, mut st, mut si, mut stt, mut sii, mut sti) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for &(x, y, v) in &tv {
                let (u, w2) = (x + ox, y + oy);
                if u < 0 || w2 < 0 || u >= w || w2 >= h {
                    continue;
                }
                let iv = img.as_slice()[(w2 * w + u) as usize] as f64;
                n += 1.0;
                st += v;
                si += iv;
                stt += v * v;
                sii += iv * iv;
                sti += v * iv;
            }
            if n < tv.len() as f64 * 0.5 {
                continue;
            }
            let cov = sti - st * si / n;
            let den = ((stt - st * st / n) * (sii - si * si / n)).sqrt();
            let ncc = if den > 0.0 { cov / den } else { 0.0 };
            scores.push((ncc, ox, oy));
        }
    }
    let best = scores.iter().copied().fold((f64::NEG_INFINITY, sx, sy), |b, s| if s.0 > b.0 { s } else { b });
    let second = scores.iter().filter(|s| (s.1 - best.1).abs() > 2 || (s.2 - best.2).abs() > 2).map(|s| s.0).fold(f64::NEG_INFINITY, f64::max);
    let scale = (1u64 << l) as f64;
    let shift = DVec2::new(best.1 as f64, best.2 as f64) * scale;
    // Replace the shift of the region's centre, keeping the rest of `init`.
    let c0 = DVec2::new((region[0] + region[2]) / 2.0, (region[1] + region[3]) / 2.0);
    let now = init * c0.extend(1.0);
    let delta = c0 + shift - DVec2::new(now.x / now.z, now.y / now.z);
    (DMat3::from_translation(delta) * init, best.0, second)
}

/// One level of [`align`]: Gauss-Newton steps from `warp` (level 0 coordinates); the new warp,
/// the residual at the start and at the end, and the pixels used.
fn align_level(t: &Gray, img: &Gray, l: usize, region: [f64; 4], class: ModelClass, warp: DMat3, cfg: &DirectAlign) -> Result<(DMat3, f64, f64, usize), AlignError> {
    let k = class.params();
    let lm = level_matrix(l);
    let [x0, y0, x1, y1] = region;
    let a = lm * DVec3::new(x0, y0, 1.0);
    let b = lm * DVec3::new(x1, y1, 1.0);
    let (lx0, ly0) = ((a.x.ceil().max(1.0)) as usize, (a.y.ceil().max(1.0)) as usize);
    let (lx1, ly1) = ((b.x.floor() as usize).min(t.width().saturating_sub(2)), (b.y.floor() as usize).min(t.height().saturating_sub(2)));
    if lx0 > lx1 || ly0 > ly1 {
        return Err(AlignError::TooFewPixels { have: 0, need: cfg.min_pixels }); // under a pixel here
    }
    // Centred, scaled coordinates: c is the region's centre, s its half-diagonal.
    let c = DVec2::new((lx0 + lx1) as f64 / 2.0, (ly0 + ly1) as f64 / 2.0);
    let s = (DVec2::new((lx1 - lx0) as f64, (ly1 - ly0) as f64).length() / 2.0).max(1.0);
    let norm = DMat3::from_cols_array(&[1.0 / s, 0.0, 0.0, 0.0, 1.0 / s, 0.0, -c.x / s, -c.y / s, 1.0]);
    // Template pixels with texture: intensity, steepest-descent row.
    let tp = |x: usize, y: usize| t.as_slice()[y * t.width() + x] as f64;
    let mut pts: Vec<(DVec2, f64, [f64; 8])> = Vec::new();
    let (mut jx, mut jy) = ([0.0; 8], [0.0; 8]);
    for y in ly0..=ly1 {
        for x in lx0..=lx1 {
            let gx = (tp(x + 1, y) - tp(x - 1, y)) * 0.5 * s;
            let gy = (tp(x, y + 1) - tp(x, y - 1)) * 0.5 * s;
            let (u, v) = ((x as f64 - c.x) / s, (y as f64 - c.y) / s);
            jacobian(class, u, v, &mut jx, &mut jy);
            let sd = std::array::from_fn(|i| gx * jx[i] + gy * jy[i]);
            pts.push((DVec2::new(x as f64, y as f64), tp(x, y), sd));
        }
    }
    // The Gauss-Newton matrix of all template pixels, once (the point of the inverse-
    // compositional form); pixels whose warped position leaves the frame are taken out of it
    // per iteration.
    let mut hess_all = [[0.0; 8]; 8];
    for (_, _, sd) in &pts {
        accumulate_outer(&mut hess_all, sd, k, 1.0);
    }
    let (mt_all, st_all) = mean_std(pts.iter().map(|p| p.1));
    let mut wl = lm * warp * lm.inverse();
    let mut last = (f64::INFINITY, 0);
    let mut start = None;
    // Coarse levels may use few pixels (their answer is only a start); level 0 must have the
    // configured minimum.
    let need = if l == 0 { cfg.min_pixels } else { COARSE_MIN_PIXELS.max(2 * k) };
    let mut samples = vec![f64::NAN; pts.len()];
    for _ in 0..cfg.iterations {
        // Warped samples (NaN outside the frame) and the normalisation over the pixels both
        // images see.
        let (mut n, mut si1, mut si2) = (0usize, 0.0, 0.0);
        let mut outside = Vec::new();
        if !shifted_rectangle(img, &wl, [lx0, ly0, lx1, ly1], &mut samples) {
            for (i, (p, _, _)) in pts.iter().enumerate() {
                let q = wl * p.extend(1.0);
                samples[i] = sample(img, q.x / q.z, q.y / q.z).unwrap_or(f64::NAN);
            }
        }
        for (i, &v) in samples.iter().enumerate() {
            if v.is_nan() {
                outside.push(i);
            } else {
                n += 1;
                si1 += v;
                si2 += v * v;
            }
        }
        if n < need {
            return Err(AlignError::TooFewPixels { have: n, need });
        }
        let nf = n as f64;
        let (mt, st) = if outside.is_empty() { (mt_all, st_all) } else { mean_std(pts.iter().zip(&samples).filter(|(_, v)| !v.is_nan()).map(|(p, _)| p.1)) };
        let mi = si1 / nf;
        let si = (si2 / nf - mi * mi).max(0.0).sqrt();
        if st < 1e-6 || si < 1e-6 {
            return Err(AlignError::Flat);
        }
        let mut hess = hess_all;
        for &i in &outside {
            accumulate_outer(&mut hess, &pts[i].2, k, -1.0);
        }
        let mut rhs = [0.0; 8];
        let mut sse = 0.0;
        let gain = st / si;
        for ((_, tv, sd), &v) in pts.iter().zip(&samples) {
            if v.is_nan() {
                continue;
            }
            // Error in template units: the frame normalised to the template's mean and spread.
            let e = (v - mi) * gain - (tv - mt);
            sse += e * e;
            for r in 0..k {
                rhs[r] += sd[r] * e;
            }
        }
        for r in 1..k {
            let (upper, lower) = hess.split_at_mut(r);
            for (q, row) in upper.iter_mut().enumerate() {
                row[r] = lower[0][q];
            }
        }
        let valid_len = n;
        let dp = solve_spd(&hess, &rhs, k).ok_or(AlignError::Singular(class))?;
        let step = norm.inverse() * increment(class, &dp[..k]) * norm;
        let inv = step.inverse();
        wl *= inv;
        if !wl.is_finite() {
            return Err(AlignError::Diverged);
        }
        last = ((sse / nf).sqrt() / st, valid_len);
        start.get_or_insert(last.0);
        // Largest motion of a region corner caused by this step.
        let moved = [(lx0, ly0), (lx1, ly0), (lx0, ly1), (lx1, ly1)]
            .iter()
            .map(|&(x, y)| {
                let p = DVec3::new(x as f64, y as f64, 1.0);
                let (a, b) = (step * p, p);
                DVec2::new(a.x / a.z - b.x, a.y / a.z - b.y).length()
            })
            .fold(0.0, f64::max);
        if moved < cfg.tolerance {
            break;
        }
    }
    Ok((lm.inverse() * wl * lm, start.unwrap_or(last.0), last.0, last.1))
}

#[cfg(test)]
mod tests;
