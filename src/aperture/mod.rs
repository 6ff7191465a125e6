//! The synthetic aperture: every registered frame warped into the reference (the detail
//! image's view at frame resolution) and accumulated with its aperture weight.
//!
//! Frames stream through an [`Accumulator`], which holds per-pixel sums, never the frames.
//! Each reference pixel keeps the total weight of the frames that saw it (its coverage), so a
//! pixel near a frame border is the mean of the frames that cover it: borders never darken
//! or smear the blend. The per-pixel spread across frames (their variance) is kept as well:
//! in-focus pixels agree from frame to frame, off-plane ones do not, which is what the
//! `stack` matte reads.
//!
//! Warping is fixed point ([`kernels::warp_accumulate`]): Q16 source positions per output
//! row span, Q8 bilinear weights. A row of an affine map is one span; a homography's rows are
//! cut into spans of [`PROJECTIVE_SPAN`] outputs, exact at both ends and linear between.

pub mod reconstruct;
pub mod weights;

use glam::{DMat3, DVec3};

pub use reconstruct::{Cells, Fineness, Parallax, Spread, Sweep, SWEEP, SWEEP_FRAMES};
pub use weights::{Aperture, ApertureError, Shape, Weights};

use crate::kernels::{self, Span, WarpRow, WARP_COORD_BITS, WARP_FRAC_BITS, WARP_WEIGHT_TOTAL};
use crate::raster::Rgb;

impl Blend {
    /// Per pixel, the weighted mean squared difference between the frames and `reference`
    /// (mean of the channels): the spread across frames plus the squared difference of their
    /// mean from the reference. On the focal plane both are small; off it, frames that agree
    /// with each other but not with the reference (a highlight that moved away in every frame)
    /// still show.
    ///
    /// # Panics
    /// When `reference` is not the blend's size.
    pub fn deviation(&self, reference: &Rgb) -> Vec<f32> {
        assert_eq!((reference.width(), reference.height()), (self.image.width(), self.image.height()), "reference size");
        self.spread
            .iter()
            .zip(self.image.as_slice().chunks_exact(3).zip(reference.as_slice().chunks_exact(3)))
            .map(|(&s, (b, r))| s + b.iter().zip(r).map(|(&u, &v)| (u as f32 - v as f32).powi(2)).sum::<f32>() / 3.0)
            .collect()
    }
}

/// Outputs per linear piece of a projective row (the error of the linear step stays far
/// below 1/100 pixel for the mild perspective of a hand-held frame).
pub const PROJECTIVE_SPAN: usize = 16;

/// Weighted sums of warped frames at the reference size.
#[derive(Debug, Clone)]
pub struct Accumulator {
    width: usize,
    height: usize,
    /// Sum of Q8 sample times weight, one plane per channel.
    acc: [Vec<u32>; 3],
    /// Sum of squared green sample ([`kernels::warp_square`]) times weight.
    sq: Vec<u32>,
    /// Per row, the coverage difference: `width + 1` entries whose prefix sum is the weight
    /// that covered each pixel.
    cover: Vec<i32>,
    /// Weight added so far (the bit budget caps it at [`WARP_WEIGHT_TOTAL`]).
    total: u32,
    /// The warp kernel's work row.
    samples: Vec<u16>,
}

/// The blend of an accumulation.
#[derive(Debug, Clone)]
pub struct Blend {
    /// The weighted mean of the frames (pixels no frame covered come from the fallback).
    pub image: Rgb,
    /// Per pixel, the weighted variance of green across frames, in grey levels squared (0
    /// where no frame covered the pixel).
    pub spread: Vec<f32>,
    /// Pixels no frame covered.
    pub uncovered: usize,
}

/// `v` in Q16, rounded half away from zero and saturated to i32, as `f64::round() as i32`
/// (NaN gives 0). By truncation and a comparison: ARMv7 has no rounding instruction, and
/// `round` is a libm call, four per row.
fn q16(v: f64) -> i32 {
    let t = v * (1 << WARP_COORD_BITS) as f64;
    let i = t as i32;
    let f = t - i as f64;
    i.saturating_add((f >= 0.5) as i32).saturating_sub((f <= -0.5) as i32)
}

impl Accumulator {
    /// An empty accumulation of `width x height` reference pixels.
    pub fn new(width: usize, height: usize) -> Self {
        let plane = || vec![0; width * height];
        Accumulator { width, height, acc: [plane(), plane(), plane()], sq: plane(), cover: vec![0; (width + 1) * height], total: 0, samples: vec![0; 3 * width] }
    }

    /// Adds `frame` warped by `to_frame` (reference pixels to frame pixels) with `weight`.
    ///
    /// # Panics
    /// When the weights added would pass [`WARP_WEIGHT_TOTAL`] (the caller quantizes the
    /// aperture's shares to that total: [`Weights::quantized`]).
    pub fn add(&mut self, frame: &Rgb, to_frame: &DMat3, weight: u16) {
        let w = self.width;
        self.add_runs(frame, to_frame, weight, |_, runs| runs.push((0, w)));
    }

    /// [`Accumulator::add`] on some pixels only: those of the runs `[a, b)` that `runs(y, out)`
    /// pushes for row `y` (in order, apart). The whole row as one run is [`Accumulator::add`].
    pub fn add_runs(&mut self, frame: &Rgb, to_frame: &DMat3, weight: u16, mut runs: impl FnMut(usize, &mut Vec<(usize, usize)>)) {
        self.total += weight as u32;
        assert!(self.total <= WARP_WEIGHT_TOTAL as u32, "frame weights sum past the accumulator's budget");
        if weight == 0 {
            return;
        }
        let (fw, fh) = (frame.width(), frame.height());
        let h = to_frame.transpose().to_cols_array(); // row-major
        let affine = h[6] == 0.0 && h[7] == 0.0 && h[8] == 1.0;
        let w = self.width;
        let mut row_runs = Vec::new();
        for y in 0..self.height {
            let at = |x: f64| {
                let p = *to_frame * DVec3::new(x, y as f64, 1.0);
                (p.x / p.z, p.y / p.z)
            };
            // An affine row is one span (cut to where it can reach the frame); a projective
            // row is pieces of PROJECTIVE_SPAN outputs.
            let (start, end, step) = if affine {
                match inside_run(at(0.0), (h[0], h[3]), w, fw, fh) {
                    Some((a, b)) => (a, b, usize::MAX),
                    None => continue,
                }
            } else {
                (0, w, PROJECTIVE_SPAN)
            };
            row_runs.clear();
            runs(y, &mut row_runs);
            let pieces = row_runs.iter().flat_map(|&(a, b)| {
                let (a, b) = (a.max(start), b.min(end));
                (a..b).step_by(step).map(move |p| (p, p.saturating_add(step).min(b)))
            });
            for (a, b) in pieces {
                let (x0, y0) = at(a as f64);
                let (dx, dy) = if affine {
                    (h[0], h[3])
                } else {
                    let (x1, y1) = at(b as f64);
                    ((x1 - x0) / (b - a) as f64, (y1 - y0) / (b - a) as f64)
                };
                // Far outside any image (a wild homography piece): nothing to sample.
                let limit = (1i64 << (31 - WARP_COORD_BITS)) as f64 / 2.0;
                if !(x0.abs() < limit && y0.abs() < limit && (x0 + dx * (b - a) as f64).abs() < limit && (y0 + dy * (b - a) as f64).abs() < limit) {
                    continue;
                }
                let span = Span { x: q16(x0), y: q16(y0), dx: q16(dx), dy: q16(dy) };
                let (lo, hi) = (y * w + a, y * w + b);
                let [r, g, bl] = &mut self.acc;
                // Coverage differences add up, so the kernel writes straight into the row's
                // (pieces of a projective row share their boundary entry).
                let cover = &mut self.cover[y * (w + 1) + a..=y * (w + 1) + b];
                kernels::warp_accumulate(frame.as_slice(), fw, fh, span, weight, WarpRow { acc: [&mut r[lo..hi], &mut g[lo..hi], &mut bl[lo..hi]], sq: &mut self.sq[lo..hi], cover, samples: &mut self.samples });
            }
        }
    }

    /// The blend; pixels no frame covered take `fallback`'s (the reference itself).
    ///
    /// # Panics
    /// When `fallback` is not the accumulator's size.
    pub fn finish(&self, fallback: &Rgb) -> Blend {
        assert_eq!((fallback.width(), fallback.height()), (self.width, self.height), "fallback size");
        let mut image = fallback.clone();
        let mut spread = vec![0f32; self.width * self.height];
        let mut uncovered = 0;
        let one = (1u64 << WARP_FRAC_BITS) as f64;
        self.each_sum(|i, c, acc, sq| {
            if c <= 0 {
                uncovered += 1;
                return;
            }
            let px = &mut image.as_mut_slice()[3 * i..3 * i + 3];
            // One reciprocal instead of divisions. The mean is rounded half up:
            // floor((a + 128 c) / (256 c)). In f64 that floor is exact: the quotient's
            // denominator is below 2^24, so a non-integer quotient is at least 2^-24 from
            // the next integer, far more than the two roundings (2^-44 at 255).
            let inv = 1.0 / c as f64;
            for (v, a) in px.iter_mut().zip(acc) {
                *v = ((a as f64 + (c << (WARP_FRAC_BITS - 1)) as f64) * inv / one) as u8;
            }
            let mean = acc[1] as f64 * inv / one;
            spread[i] = (sq as f64 * inv - mean * mean).max(0.0) as f32;
        });
        Blend { image, spread, uncovered }
    }

    /// Each pixel's sums, row-major: `f(index, weight, [sum of weight times Q8 sample; 3],
    /// sum of weight times the squared green sample)`, weights in units of
    /// [`WARP_WEIGHT_TOTAL`].
    pub fn each_sum(&self, mut f: impl FnMut(usize, i64, [u32; 3], u32)) {
        let w = self.width;
        for y in 0..self.height {
            let mut c = 0i64;
            for x in 0..w {
                c += self.cover[y * (w + 1) + x] as i64;
                let i = y * w + x;
                f(i, c, [self.acc[0][i], self.acc[1][i], self.acc[2][i]], self.sq[i]);
            }
        }
    }
}

/// The outputs `[a, b)` of an affine row whose source position `p0 + i * d` keeps the 2x2
/// neighbourhood inside a `fw x fh` frame, widened by two pixels each way (the kernel makes
/// the exact cut); `None` when there are none. The ends are truncated with a saturating
/// `as i32` instead of `floor`/`ceil` (libm calls on the device): truncation is within a
/// pixel of either, and the widening covers it.
fn inside_run((x0, y0): (f64, f64), (dx, dy): (f64, f64), w: usize, fw: usize, fh: usize) -> Option<(usize, usize)> {
    let (mut lo, mut hi) = (0i32, i32::try_from(w).unwrap_or(i32::MAX));
    for (p, d, len) in [(x0, dx, fw as f64), (y0, dy, fh as f64)] {
        // -1 <= p + i d <= len, in outputs i.
        if d.abs() < 1e-12 {
            if p < -1.0 || p > len {
                return None;
            }
        } else {
            let (t0, t1) = ((-1.0 - p) / d, (len - p) / d);
            let (first, last) = if t0 < t1 { (t0, t1) } else { (t1, t0) };
            lo = lo.max((first as i32).saturating_sub(2));
            hi = hi.min((last as i32).saturating_add(2));
        }
    }
    (lo < hi).then_some((lo as usize, hi as usize))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn texture(w: usize, h: usize) -> Rgb {
        Rgb::from_fn(w, h, |x, y| [(x * 7 + y * 3) as u8, (x * x + y) as u8, ((x ^ y) * 5) as u8])
    }

    #[test]
    fn one_frame_at_identity_is_itself_and_borders_fall_back() {
        let f = texture(20, 10);
        let mut a = Accumulator::new(20, 10);
        a.add(&f, &DMat3::IDENTITY, 1000);
        let b = a.finish(&Rgb::from_fn(20, 10, |_, _| [1, 2, 3]));
        // The last column and row have no 2x2 neighbourhood: they fall back.
        for y in 0..10 {
            for x in 0..20 {
                let want = if x < 19 && y < 9 { f.pixel(x, y) } else { [1, 2, 3] };
                assert_eq!(b.image.pixel(x, y), want, "{x},{y}");
            }
        }
        assert_eq!(b.uncovered, 20 + 9);
        assert!(b.spread.iter().all(|&s| s < 0.5));
    }

    #[test]
    fn frames_that_agree_between_grey_levels_have_no_spread() {
        // Columns of 100 and 101 read half a pixel over: every sample is 100.5. Squaring the
        // sample rounded to 8 bits (101) would report 101^2 - 100.5^2 = 100.75 grey levels
        // squared where the frames agree.
        let f = Rgb::from_fn(20, 10, |x, _| [100 + (x % 2) as u8; 3]);
        let mut a = Accumulator::new(16, 8);
        for _ in 0..3 {
            a.add(&f, &DMat3::from_translation(glam::DVec2::new(0.5, 0.0)), 1000);
        }
        let b = a.finish(&Rgb::new(16, 8));
        assert_eq!(b.uncovered, 0);
        assert!(b.spread.iter().all(|&s| s <= 0.5), "{:?}", &b.spread[..4]);
    }

    #[test]
    fn coverage_keeps_borders_bright_and_spread_sees_disagreement() {
        // Two white frames, one shifted 5 pixels: where only one covers, the blend is still
        // white, not half grey. A frame of other content raises the spread.
        let white = Rgb::from_fn(30, 8, |_, _| [255, 255, 255]);
        let mut a = Accumulator::new(30, 8);
        a.add(&white, &DMat3::IDENTITY, 30000);
        a.add(&white, &DMat3::from_translation(glam::DVec2::new(5.0, 0.0)), 30000);
        let b = a.finish(&Rgb::new(30, 8));
        // The shifted frame covers reference x 0..=23 (x + 5 <= 28), the other 0..=28: white
        // throughout, and only the last column (no 2x2 neighbourhood) falls back to black.
        assert!((0..29).all(|x| b.image.pixel(x, 3) == [255; 3]));
        assert_eq!((b.image.pixel(29, 3), b.uncovered), ([0; 3], 8 + 29));
        let mut c = Accumulator::new(30, 8);
        c.add(&white, &DMat3::IDENTITY, 100);
        c.add(&Rgb::new(30, 8), &DMat3::IDENTITY, 100);
        let d = c.finish(&Rgb::new(30, 8));
        assert_eq!(d.image.pixel(3, 3), [128; 3]);
        assert!((d.spread[3 * 30 + 3] - 127.5 * 127.5).abs() < 200.0, "{}", d.spread[3 * 30 + 3]);
    }

    #[test]
    fn affine_and_projective_spans_agree_with_direct_sampling() {
        // A mild homography and the affine part of it: every covered pixel equals bilinear
        // sampling at the exact position within a grey level.
        let f = Rgb::from_fn(64, 48, |x, y| [(x * 4) as u8, (y * 5) as u8, ((x + y) * 2) as u8]);
        for h in [DMat3::from_cols_array(&[0.98, 0.02, 0.0, -0.03, 1.01, 0.0, 2.3, 1.7, 1.0]), DMat3::from_cols_array(&[0.98, 0.02, 1e-4, -0.03, 1.01, -2e-4, 2.3, 1.7, 1.0])] {
            let mut a = Accumulator::new(60, 44);
            a.add(&f, &h, 500);
            let b = a.finish(&Rgb::new(60, 44));
            let mut checked = 0;
            for y in 0..44 {
                for x in 0..60 {
                    let p = h * DVec3::new(x as f64, y as f64, 1.0);
                    let (sx, sy) = (p.x / p.z, p.y / p.z);
                    if sx < 0.5 || sy < 0.5 || sx > 62.5 || sy > 46.5 {
                        continue;
                    }
                    // The ramps are linear, so bilinear sampling is the ramp itself.
                    let want = [4.0 * sx, 5.0 * sy, 2.0 * (sx + sy)];
                    for c in 0..3 {
                        assert!((b.image.pixel(x, y)[c] as f64 - want[c]).abs() <= 1.0, "{x},{y} c{c}: {:?} vs {want:?}", b.image.pixel(x, y));
                    }
                    checked += 1;
                }
            }
            assert!(checked > 2000, "{checked}");
        }
    }

    #[test]
    #[should_panic(expected = "budget")]
    fn weight_budget_is_enforced() {
        let mut a = Accumulator::new(2, 2);
        a.add(&Rgb::new(2, 2), &DMat3::IDENTITY, u16::MAX);
        a.add(&Rgb::new(2, 2), &DMat3::IDENTITY, 1);
    }

    #[test]
    fn q16_rounds_as_f64_round() {
        let halves = (-8i32..8).map(|k| (k as f64 + 0.5) / 65536.0);
        let extremes = [0.0, -0.0, 32767.99, -32768.0, 32768.0, 1e12, -1e12, f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
        let grid = (-3000i32..3000).map(|k| k as f64 * 0.0137 + 1e-7 * (k % 7) as f64);
        for v in halves.chain(extremes).chain(grid) {
            assert_eq!(q16(v), (v * 65536.0).round() as i32, "{v}");
        }
    }

    #[test]
    fn inside_run_keeps_every_output_inside_the_frame() {
        // Rows of random affine maps: every output whose 2x2 neighbourhood is inside the frame
        // is in the run (the kernel cuts the rest).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let (w, fw, fh) = (90usize, 40usize, 30usize);
        for _ in 0..2000 {
            let p = (rng.random_range(-60.0..100.0), rng.random_range(-40.0..70.0));
            let d = [rng.random_range(-1.5..1.5), rng.random_range(-1.0..1.0)].map(|v: f64| if v.abs() < 0.05 { 0.0 } else { v });
            let inside = |i: usize| {
                let (x, y) = (p.0 + i as f64 * d[0], p.1 + i as f64 * d[1]);
                x >= 0.0 && y >= 0.0 && x < (fw - 1) as f64 && y < (fh - 1) as f64
            };
            let run = inside_run(p, (d[0], d[1]), w, fw, fh);
            for i in (0..w).filter(|&i| inside(i)) {
                assert!(run.is_some_and(|(a, b)| (a..b).contains(&i)), "{p:?} {d:?}: output {i} outside {run:?}");
            }
        }
    }
}
