//! One pyramid level of [`super::align`], with integer per-pixel work.
//!
//! Once per level ([`Template::new`]): the region's template pixels as Q4 intensities, one
//! steepest-descent image per parameter (the central difference times the warp Jacobian at
//! the pixel's centred coordinates, scaled by 2^[`SD_BITS`] and rounded to nearest, ties to
//! even: within [`kernels::SD_MAX`] by construction, so it never saturates), and their
//! sums over all pixels, the Gauss-Newton matrix among them, in i64 (exact).
//!
//! Per iteration ([`Template::step`]): the warped frame sampled at the template pixels (Q4),
//! its dot products with itself, the template and each steepest-descent image, exact, and the
//! template sums of the pixels the warp took out of the frame subtracted. The normalised error
//! `e = (v - mean v) * gain - (t - mean t)` is affine in the sample `v`, so
//! `sum sd * e = gain * (sum sd v - mean v * sum sd) - (sum sd t - mean t * sum sd)`: formed
//! from the exact sums in i128, it loses nothing, and the error image never exists.

use glam::{DMat3, DVec2, DVec3};

use super::{increment, jacobian, level_matrix, solve_spd, AlignError, DirectAlign, COARSE_MIN_PIXELS};
use crate::geometry::ModelClass;
use crate::kernels::{self, POS_BITS, SAMPLE_BITS, SD_BITS};
use crate::raster::Gray;

/// Sums over the template pixels in use, exact: count, `sum t`, `sum t^2`, `sum sd_r`,
/// `sum sd_r t` and the Gauss-Newton matrix `sum sd_r sd_q` (both triangles).
#[derive(Debug, Clone, Copy)]
struct Sums {
    t: i64,
    tt: i64,
    sd: [i64; 8],
    sdt: [i64; 8],
    hess: [[i64; 8]; 8],
}

/// The template side of one level: everything that does not depend on the warp.
#[derive(Debug, Clone)]
pub(super) struct Template {
    /// The region on this level, inclusive: `[x0, y0, x1, y1]`.
    rect: [usize; 4],
    class: ModelClass,
    /// Centre and scale of the centred coordinates the parameters live in.
    centre: DVec2,
    scale: f64,
    /// Q4 intensities, row-major over `rect`.
    t: Vec<i16>,
    /// Steepest-descent images, Q[`SD_BITS`], one per parameter.
    sd: Vec<Vec<i16>>,
    all: Sums,
}

/// One Gauss-Newton step at a warp.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Step {
    /// The parameter update, in the centred coordinates of [`increment`].
    pub dp: [f64; 8],
    /// RMS normalised error before the step, in template standard deviations.
    pub residual: f64,
    /// Template pixels the warp keeps inside the frame.
    pub pixels: usize,
}

impl Template {
    /// The template of `region` (reference level-0 pixels) on level `l` of the reference,
    /// `t`; `None` when under a pixel of it lies inside the border the gradients need.
    pub(super) fn new(t: &Gray, l: usize, region: [f64; 4], class: ModelClass) -> Option<Template> {
        let lm = level_matrix(l);
        let a = lm * DVec3::new(region[0], region[1], 1.0);
        let b = lm * DVec3::new(region[2], region[3], 1.0);
        let (x0, y0) = ((a.x.ceil().max(1.0)) as usize, (a.y.ceil().max(1.0)) as usize);
        let (x1, y1) = ((b.x.floor() as usize).min(t.width().saturating_sub(2)), (b.y.floor() as usize).min(t.height().saturating_sub(2)));
        if x0 > x1 || y0 > y1 {
            return None;
        }
        // Centred, scaled coordinates: the centre of the region, and its half-diagonal.
        let centre = DVec2::new((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0);
        let scale = (DVec2::new((x1 - x0) as f64, (y1 - y0) as f64).length() / 2.0).max(1.0);
        let k = class.params();
        let n = (x1 - x0 + 1) * (y1 - y0 + 1);
        let (mut tq, mut sd) = (vec![0i16; n], vec![vec![0i16; n]; k]);
        let (mut jx, mut jy) = ([0.0; 8], [0.0; 8]);
        let sd_one = (1 << SD_BITS) as f64;
        let mut i = 0;
        for y in y0..=y1 {
            let (up, row, down) = (t.row(y - 1), t.row(y), t.row(y + 1));
            for x in x0..=x1 {
                let gx = row[x + 1] as f64 - row[x - 1] as f64;
                let gy = down[x] as f64 - up[x] as f64;
                jacobian(class, (x as f64 - centre.x) / scale, (y as f64 - centre.y) / scale, &mut jx, &mut jy);
                tq[i] = (row[x] as i16) << SAMPLE_BITS;
                for (r, plane) in sd.iter_mut().enumerate() {
                    let v = round_even((gx * jx[r] + gy * jy[r]) * sd_one);
                    debug_assert!(v.abs() <= kernels::SD_MAX as f64, "steepest descent {v} over its budget");
                    plane[i] = v as i16;
                }
                i += 1;
            }
        }
        let mut all = Sums { t: 0, tt: 0, sd: [0; 8], sdt: [0; 8], hess: [[0; 8]; 8] };
        let mut d = [0i64; 10];
        let planes: Vec<&[i16]> = std::iter::once(&tq[..]).chain(sd.iter().map(|p| &p[..])).collect();
        kernels::dots(&tq, &planes, &mut d[..2 + k]);
        (all.t, all.tt) = (d[0], d[1]);
        all.sdt[..k].copy_from_slice(&d[2..2 + k]);
        // Products of two steepest-descent values (up to 2^29 each) exceed the i32 lanes of
        // `kernels::dots`; this is once per level, so plain i64.
        for r in 0..k {
            all.sd[r] = sd[r].iter().map(|&v| v as i64).sum();
            for q in 0..=r {
                let h = sd[r].iter().zip(&sd[q]).map(|(&a, &b)| a as i64 * b as i64).sum();
                (all.hess[r][q], all.hess[q][r]) = (h, h);
            }
        }
        Some(Template { rect: [x0, y0, x1, y1], class, centre, scale, t: tq, sd, all })
    }

    /// Template pixels.
    pub(super) fn len(&self) -> usize {
        self.t.len()
    }

    /// The region's corners on this level.
    pub(super) fn corners(&self) -> [DVec3; 4] {
        let [x0, y0, x1, y1] = self.rect.map(|v| v as f64);
        [DVec3::new(x0, y0, 1.0), DVec3::new(x1, y0, 1.0), DVec3::new(x0, y1, 1.0), DVec3::new(x1, y1, 1.0)]
    }

    /// Level pixels to the centred, scaled coordinates.
    pub(super) fn norm(&self) -> DMat3 {
        let (c, s) = (self.centre, self.scale);
        DMat3::from_cols_array(&[1.0 / s, 0.0, 0.0, 0.0, 1.0 / s, 0.0, -c.x / s, -c.y / s, 1.0])
    }

    /// Samples `img` at the template pixels warped by `wl` (level pixels to level pixels) into
    /// `v` (Q4); pixels that land outside the frame get 0 and their index in `outside`.
    ///
    /// Positions are rounded to Q8 (nearest, ties to even) in f64; one outside
    /// `[0, w - 1] x [0, h - 1]` after rounding, or not finite, is outside. A pure shift
    /// inside the frame takes the vector kernel; any other warp a per-pixel gather, whose
    /// positions an affine warp steps through in integers (below).
    fn sample(&self, img: &Gray, wl: &DMat3, v: &mut [i16], outside: &mut Vec<usize>) {
        outside.clear();
        let [x0, y0, x1, y1] = self.rect;
        let (cols, rows) = (x1 - x0 + 1, y1 - y0 + 1);
        let (w, h) = (img.width(), img.height());
        if w < 2 || h < 2 {
            v.fill(0);
            outside.extend(0..v.len());
            return;
        }
        let q8 = |c: f64| round_even(c * (1 << POS_BITS) as f64);
        let (xmax, ymax) = (((w - 1) << POS_BITS) as f64, ((h - 1) << POS_BITS) as f64);
        let inside = |x: f64, y: f64| x >= 0.0 && y >= 0.0 && x <= xmax && y <= ymax;
        if wl.x_axis == DVec3::X && wl.y_axis == DVec3::Y && wl.z_axis.z == 1.0 {
            let (sx, sy) = (q8(x0 as f64 + wl.z_axis.x), q8(y0 as f64 + wl.z_axis.y));
            // The columns and rows whose positions are inside: a rectangle, sampled by the
            // kernel; the rest is outside (a region near the frame's edge often sticks out).
            let one = (1 << POS_BITS) as f64;
            let span = |s: f64, max: f64, n: usize| ((-s / one).ceil().max(0.0), ((max - s) / one).floor().min((n - 1) as f64));
            let ((ca, cb), (ra, rb)) = (span(sx, xmax, cols), span(sy, ymax, rows));
            if ca == 0.0 && ra == 0.0 && cb == (cols - 1) as f64 && rb == (rows - 1) as f64 {
                kernels::bilinear_shift(img.as_slice(), w, h, (sx as i32, sy as i32), cols, v);
                return;
            }
            if sx.is_finite() && sy.is_finite() && ca <= cb && ra <= rb {
                let ((ca, cb), (ra, rb)) = ((ca as usize, cb as usize), (ra as usize, rb as usize));
                let n = cb - ca + 1;
                let mut inner = vec![0i16; n * (rb - ra + 1)];
                let at = |s: f64, k: usize| (s + (k << POS_BITS) as f64) as i32;
                kernels::bilinear_shift(img.as_slice(), w, h, (at(sx, ca), at(sy, ra)), n, &mut inner);
                v.fill(0);
                for (r, row) in v.chunks_exact_mut(cols).enumerate() {
                    if (ra..=rb).contains(&r) {
                        row[ca..=cb].copy_from_slice(&inner[(r - ra) * n..(r - ra + 1) * n]);
                        outside.extend((0..ca).chain(cb + 1..cols).map(|c| r * cols + c));
                    } else {
                        outside.extend(r * cols..(r + 1) * cols);
                    }
                }
                return;
            }
        }
        // An affine warp moves a row's positions by one constant a pixel: Q40 integers (the
        // row's first position and the step, each rounded once, then added), rounded to Q8
        // half up, are the f64 positions within 2^-29 pixel (the step's rounding over 4096
        // columns), and cost no f64 work a pixel (the Cortex-A8's VFP is not pipelined: that
        // work was most of a `fast` registration's sampling). Corners within a million pixels
        // keep every position inside i64.
        let affine = wl.x_axis.z == 0.0 && wl.y_axis.z == 0.0 && wl.z_axis.z == 1.0;
        if affine && self.corners().iter().all(|&p| (*wl * p).truncate().abs().max_element() < 1e6) {
            const FRACTION: u32 = 32;
            let q40 = |c: f64| (c * (1u64 << (POS_BITS + FRACTION)) as f64).round() as i64;
            let (dx, dy, half) = (q40(wl.x_axis.x), q40(wl.x_axis.y), 1i64 << (FRACTION - 1));
            let (xmax, ymax) = (((w - 1) << POS_BITS) as i64, ((h - 1) << POS_BITS) as i64);
            for (r, row) in v.chunks_exact_mut(cols).enumerate() {
                let p = *wl * DVec3::new(x0 as f64, (y0 + r) as f64, 1.0);
                let (mut x, mut y) = (q40(p.x), q40(p.y));
                for (c, o) in row.iter_mut().enumerate() {
                    let (qx, qy) = ((x + half) >> FRACTION, (y + half) >> FRACTION);
                    if qx >= 0 && qy >= 0 && qx <= xmax && qy <= ymax {
                        *o = kernels::bilinear_point(img.as_slice(), w, h, qx as i32, qy as i32);
                    } else {
                        *o = 0;
                        outside.push(r * cols + c);
                    }
                    (x, y) = (x + dx, y + dy);
                }
            }
            return;
        }
        for (r, row) in v.chunks_exact_mut(cols).enumerate() {
            for (c, o) in row.iter_mut().enumerate() {
                let q = *wl * DVec3::new((x0 + c) as f64, (y0 + r) as f64, 1.0);
                let (x, y) = (q8(q.x / q.z), q8(q.y / q.z));
                if inside(x, y) {
                    *o = kernels::bilinear_point(img.as_slice(), w, h, x as i32, y as i32);
                } else {
                    *o = 0;
                    outside.push(r * cols + c);
                }
            }
        }
    }

    /// The Gauss-Newton step of the normalised error at warp `wl`; `v` (one sample per
    /// template pixel) and `outside` are scratch. Needs `need` pixels inside the frame.
    pub(super) fn step(&self, img: &Gray, wl: &DMat3, need: usize, v: &mut [i16], outside: &mut Vec<usize>) -> Result<Step, AlignError> {
        self.sample(img, wl, v, outside);
        let k = self.class.params();
        let n = self.len() - outside.len();
        if n < need {
            return Err(AlignError::TooFewPixels { have: n, need });
        }
        // Template sums of the pixels that are in.
        let mut s = self.all;
        for &i in outside.iter() {
            let t = self.t[i] as i64;
            (s.t, s.tt) = (s.t - t, s.tt - t * t);
            for r in 0..k {
                let a = self.sd[r][i] as i64;
                (s.sd[r], s.sdt[r]) = (s.sd[r] - a, s.sdt[r] - a * t);
                for q in 0..k {
                    s.hess[r][q] -= a * self.sd[q][i] as i64;
                }
            }
        }
        // d = [sum v, sum v^2, sum v t, sum v sd_r...]; outside pixels are 0 in `v`.
        let mut d = [0i64; 11];
        let planes: Vec<&[i16]> = [&v[..], &self.t[..]].into_iter().chain(self.sd.iter().map(|p| &p[..])).collect();
        kernels::dots(v, &planes, &mut d[..3 + k]);
        // n^2 times the variances and the covariance, exact in i128.
        let nn = n as i128;
        let (sv, st) = (d[0] as i128, s.t as i128);
        let var_t = nn * s.tt as i128 - st * st;
        let var_v = nn * d[1] as i128 - sv * sv;
        if var_t <= 0 || var_v <= 0 {
            return Err(AlignError::Flat);
        }
        let cov = nn * d[2] as i128 - sv * st;
        let (var_t, var_v) = (var_t as f64, var_v as f64);
        // The frame normalised to the template's mean and spread.
        let gain = (var_t / var_v).sqrt();
        let mut rhs = [0.0; 8];
        for r in 0..k {
            let ssd = s.sd[r] as i128;
            let with_v = nn * d[3 + r] as i128 - sv * ssd; // n sum sd_r (v - mean v)
            let with_t = nn * s.sdt[r] as i128 - st * ssd; // n sum sd_r (t - mean t)
            rhs[r] = (gain * with_v as f64 - with_t as f64) / n as f64;
        }
        let hess = s.hess.map(|row| row.map(|h| h as f64));
        let mut dp = solve_spd(&hess, &rhs, k).ok_or(AlignError::Singular(self.class))?;
        // Back to intensity levels per parameter unit: the steepest-descent images are
        // 2^SD_BITS / (scale / 2) times the true ones (the central difference spans 2 pixels,
        // and the centred coordinates are level pixels / scale), the error 2^SAMPLE_BITS times.
        let unit = (1 << (SD_BITS + 1)) as f64 / ((1 << SAMPLE_BITS) as f64 * self.scale);
        dp.iter_mut().for_each(|p| *p *= unit);
        // The mean squared normalised error is 2 (1 - ZNCC) template variances.
        let ncc = cov as f64 / (var_t * var_v).sqrt();
        Ok(Step { dp, residual: (2.0 * (1.0 - ncc)).max(0.0).sqrt(), pixels: n })
    }
}

/// `v` rounded to the nearest integer, ties to even, exactly for `|v| < 2^51`: adding and
/// taking away 1.5 * 2^52 leaves no fraction bits, and IEEE addition rounds to nearest even
/// (Rust never reassociates floats, so x86_64 and ARM agree). NaN and infinities pass through;
/// larger values come back within 1 (positions that far are outside any image).
/// `f64::round` is a libm call on both targets, and this runs per template pixel and
/// parameter, and per pixel of a general warp.
fn round_even(v: f64) -> f64 {
    const MAGIC: f64 = 6_755_399_441_055_744.0;
    (v + MAGIC) - MAGIC
}

/// The smallest step a level resolves, level pixels: half the Q8 position quantum. Samples
/// are taken at positions rounded to 1/256 pixel, so steps below this only trade one rounding
/// for another (the iteration would hop within the quantum until its cap); they end the level
/// whatever the configured tolerance.
const RESOLVED: f64 = 0.5 / (1 << POS_BITS) as f64;

/// One level (`l`) of [`super::align`]: Gauss-Newton steps of `tpl` into `img` from `warp`
/// (level 0 coordinates); the new warp, the residual at the start and at the end, and the
/// pixels used.
pub(super) fn align_level(tpl: &Template, img: &Gray, l: usize, warp: DMat3, cfg: &DirectAlign) -> Result<(DMat3, f64, f64, usize), AlignError> {
    let class = tpl.class;
    let lm = level_matrix(l);
    let norm = tpl.norm();
    // Coarse levels may use few pixels (their answer is only a start); level 0 must have the
    // configured minimum.
    let need = if l == 0 { cfg.min_pixels } else { COARSE_MIN_PIXELS.max(2 * class.params()) };
    let mut wl = lm * warp * lm.inverse();
    let mut last = (f64::INFINITY, 0);
    let mut start = None;
    let (mut v, mut outside) = (vec![0; tpl.len()], Vec::new());
    for _ in 0..cfg.iterations {
        let s = tpl.step(img, &wl, need, &mut v, &mut outside)?;
        let step = if class == ModelClass::Translation {
            // A shift made as one, exactly: a warp that is a pure shift stays one, and sampling
            // keeps the shift kernel (through `norm` and back, 1e-16 left in the linear part
            // sent every pixel down the general gather).
            DMat3::from_translation(DVec2::new(s.dp[0], s.dp[1]) * tpl.scale)
        } else {
            norm.inverse() * increment(class, &s.dp[..class.params()]) * norm
        };
        wl *= step.inverse();
        if !wl.is_finite() {
            return Err(AlignError::Diverged);
        }
        last = (s.residual, s.pixels);
        start.get_or_insert(last.0);
        // Largest motion of a region corner caused by this step.
        let moved = tpl.corners().iter().map(|&p| (step * p).truncate() / (step * p).z - p.truncate()).map(DVec2::length).fold(0.0, f64::max);
        if moved < cfg.tolerance.max(RESOLVED) {
            break;
        }
    }
    Ok((lm.inverse() * wl * lm, start.unwrap_or(last.0), last.0, last.1))
}
