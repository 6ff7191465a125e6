//! Reconstruction between the aperture samples: each frame stands for its whole aperture cell,
//! not for one point of it, so a few frames blur the background smoothly instead of leaving
//! shifted copies of it (the ghosting of a plain average).
//!
//! The method is the wide reconstruction filter of Isaksen et al. 2000 with the plane +
//! parallax model of Vaish et al. 2004. A translating camera shows a point whose parallax
//! scale is `a` (0 at infinity, 1 on the focal plane) `(a - 1) u` away from where the
//! reference shows it, in a frame registered on the focal plane, `u` the frame's aperture
//! position (the sign as in the code). So the view from another position `u'` of the frame's
//! cell is the registered frame read `(a - 1) (u' - u)` away ([`Spread::add`] samples it so,
//! over the cell), and the cells together are the drawn aperture: the bokeh of a point light
//! is the shape, filled.
//!
//! The parallax scale of each pixel comes from a sweep ([`Sweep`]): the frames (for the
//! whole picture at most [`SWEEP_FRAMES`], spread over the aperture), at half resolution,
//! aligned on each of [`SWEEP`]'s planes; per pixel, the plane on which they agree
//! best with the reference over a 5x5 window. Where nothing varies (no texture), the plane
//! nearest the focal plane is kept: spreading a flat area changes nothing and costs nothing.
//!
//! Occlusion is as the reference view sees it: each output pixel spreads by its own surface's
//! parallax, so an in-focus pixel is a plain average (one sample a frame). A nearer surface's
//! blur over a farther one is not modelled: at depth edges the result is what each frame
//! shows there (BENCHMARKS.md measures the cost of that).

use std::borrow::Cow;

use glam::{DMat3, DVec2, DVec3};

use super::weights::grid_cells;
use super::{Accumulator, Blend, Shape, Weights};
use crate::compose::box_mean;
use crate::kernels::{WARP_FRAC_BITS, WARP_WEIGHT_TOTAL};
use crate::raster::{resize, Filter, Rgb};
use crate::register::scaling;

/// The parallax scales the sweep tries: infinity (0) to a third of the focal distance (3).
pub const SWEEP: [f64; 13] = [0.0, 0.25, 0.5, 0.75, 1.0, 1.25, 1.5, 1.75, 2.0, 2.25, 2.5, 2.75, 3.0];

/// Most frames the whole picture's sweep reads ([`Weights::spread_out`]): past a few dozen,
/// frames add little to a surface's depth, and each is decoded again and warped once a
/// plane. With 24 of the handheld session's 62 frames, 2.3% of the pixels textured in both
/// maps move by more than a sweep step (2.8% with 16, 2.2% with 32).
pub const SWEEP_FRAMES: usize = 24;

/// How finely the cells are sampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fineness {
    /// Largest spacing of the samples of a cell, output pixels: each sample is read from the
    /// frame's pyramid level as coarse as that spacing, so they overlap into a continuous
    /// blur.
    pub spacing: f64,
    /// Finest sampling grid over the aperture, `2^max_level` points a side (the cost a pixel
    /// is at most about `0.8 * 4^max_level` samples).
    pub max_level: u32,
}

impl Fineness {
    /// The render's: samples at most a pixel apart, up to 32 a side of the aperture.
    pub const RENDER: Fineness = Fineness { spacing: 1.0, max_level: 5 };
    /// The device preview's: samples up to 2 pixels apart, at most 8 a side (about 50 a
    /// blurred pixel instead of 800), from the coarser pyramid levels that spacing reads.
    pub const PREVIEW: Fineness = Fineness { spacing: 2.0, max_level: 3 };
}

/// Per reference pixel, the parallax scale of the surface it shows (0 at infinity, 1 on the
/// focal plane).
#[derive(Debug, Clone, PartialEq)]
pub struct Parallax {
    /// Width in reference pixels.
    pub width: usize,
    /// Height.
    pub height: usize,
    /// The scales, row-major.
    pub scale: Vec<f32>,
    /// Where the sweep found one plane clearly best (texture to tell the planes apart).
    pub textured: Vec<bool>,
}

impl Parallax {
    /// The scales at quantiles `qs` (0..1) of the reference pixels `[x0, x1) x [y0, y1)`
    /// (clamped to the image): of its textured pixels, of all where none is, 1 for an empty
    /// box.
    pub fn quantiles(&self, (x0, y0, x1, y1): (usize, usize, usize, usize), qs: &[f64]) -> Vec<f64> {
        let (x1, y1) = (x1.min(self.width), y1.min(self.height));
        let inside = || (y0.min(y1)..y1).flat_map(|y| y * self.width + x0.min(x1)..y * self.width + x1);
        let mut v: Vec<f32> = inside().filter(|&i| self.textured[i]).map(|i| self.scale[i]).collect();
        if v.is_empty() {
            v = inside().map(|i| self.scale[i]).collect();
        }
        v.sort_by(f32::total_cmp);
        qs.iter().map(|q| v.get(((v.len() as f64 - 1.0) * q).round() as usize).map_or(1.0, |&a| a as f64)).collect()
    }

    /// Median scale over a box, as [`Parallax::quantiles`]: the plane a region shows.
    pub fn median(&self, within: (usize, usize, usize, usize)) -> f64 {
        self.quantiles(within, &[0.5])[0]
    }

    /// `n` (at least 2) parallax scales for a focus stack, far to near: evenly over the
    /// scene's own depth range (the 2nd to 98th percentile of the textured pixels' scales,
    /// stretched to take in the focal plane, at least a sweep step a slice but never past
    /// the sweep), the one nearest the focal plane moved onto it, so the chosen plane is
    /// always one of them.
    pub fn stack(&self, n: usize) -> Vec<f64> {
        let mut v: Vec<f32> = self.scale.iter().zip(&self.textured).filter(|(_, &t)| t).map(|(&a, _)| a).collect();
        v.sort_by(f32::total_cmp);
        let at = |q: f64| v.get(((v.len() as f64 - 1.0) * q).round() as usize).map_or(1.0, |&a| a as f64);
        let (mut lo, mut hi) = (at(0.02).min(1.0), at(0.98).max(1.0));
        // Beyond the sweep nothing was measured: a long stack slices it finer instead.
        let (first, last) = (SWEEP[0], SWEEP[SWEEP.len() - 1]);
        let least = ((SWEEP[1] - first) * (n - 1) as f64).min(last - first);
        if hi - lo < least {
            let grow = (least - (hi - lo)) / 2.0;
            (lo, hi) = (lo - grow, hi + grow);
            if lo < first {
                (lo, hi) = (first, hi + first - lo);
            } else if hi > last {
                (lo, hi) = (lo - (hi - last), last);
            }
        }
        let mut scales: Vec<f64> = (0..n).map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64).collect();
        let nearest = (0..n).min_by(|&a, &b| (scales[a] - 1.0).abs().total_cmp(&(scales[b] - 1.0).abs())).expect("n >= 2");
        scales[nearest] = 1.0;
        scales
    }
}

/// The depth sweep: frames accumulated at half resolution on each plane of [`SWEEP`], over a
/// window of the reference (the whole of it, or only the focus regions the matte reads).
#[derive(Debug)]
pub struct Sweep {
    accs: Vec<Accumulator>,
    /// The window of the reference at half resolution.
    reference: Rgb,
    /// Half-resolution window pixels to reference pixels.
    from_half: DMat3,
    /// The reference's size, and the window `[x0, x1) x [y0, y1)` in it.
    full: (usize, usize),
    window: (usize, usize, usize, usize),
}

impl Sweep {
    /// A sweep against `reference` (the detail at frame resolution) over its pixels
    /// `window` (`[x0, x1) x [y0, y1)`, clamped to it).
    pub fn new(reference: &Rgb, window: (usize, usize, usize, usize)) -> Sweep {
        let full = (reference.width(), reference.height());
        let (x1, y1) = (window.2.clamp(1, full.0), window.3.clamp(1, full.1));
        let window = (window.0.min(x1 - 1), window.1.min(y1 - 1), x1, y1);
        let size = (window.2 - window.0, window.3 - window.1);
        let half = halved(size);
        let offset = DMat3::from_translation(DVec2::new(window.0 as f64, window.1 as f64));
        Sweep {
            accs: SWEEP.iter().map(|_| Accumulator::new(half.0, half.1)).collect(),
            reference: resize(&reference.crop(window.0, window.1, window.2, window.3), half.0, half.1, Filter::Area),
            from_half: offset * scaling(size, half).inverse(),
            full,
            window,
        }
    }

    /// Adds `frame` with `weight`, `maps[j]` its map (reference pixels to frame pixels) for
    /// the plane `SWEEP[j]`.
    ///
    /// # Panics
    /// As [`Accumulator::add`], or when `maps` is not one a plane.
    pub fn add(&mut self, frame: &Rgb, maps: &[DMat3], weight: u16) {
        assert_eq!(maps.len(), SWEEP.len(), "a map a plane");
        // Only the part of the frame the window's maps reach is halved, from an even corner
        // (the same 2x2 blocks as the whole frame's).
        let (x0, y0, x1, y1) = self.window;
        let (mut lo, mut hi) = (DVec2::INFINITY, DVec2::NEG_INFINITY);
        for m in maps {
            for (x, y) in [(x0, y0), (x1, y0), (x0, y1), (x1, y1)] {
                let p = *m * DVec3::new(x as f64, y as f64, 1.0);
                (lo, hi) = (lo.min(p.truncate() / p.z), hi.max(p.truncate() / p.z));
            }
        }
        let span = |lo: f64, hi: f64, n: usize| {
            let a = ((lo - 2.0).clamp(0.0, (n - 1) as f64) as usize) & !1;
            (a, ((hi + 3.0).clamp(0.0, n as f64) as usize).max(a + 1))
        };
        let ((cx0, cx1), (cy0, cy1)) = (span(lo.x, hi.x, frame.width()), span(lo.y, hi.y, frame.height()));
        let small = halve(&frame.crop(cx0, cy0, cx1, cy1));
        let to_half = scaling((cx1 - cx0, cy1 - cy0), (small.width(), small.height())) * DMat3::from_translation(DVec2::new(-(cx0 as f64), -(cy0 as f64)));
        for (acc, m) in self.accs.iter_mut().zip(maps) {
            acc.add(&small, &(to_half * *m * self.from_half), weight);
        }
    }

    /// The parallax scale of every reference pixel.
    pub fn finish(self) -> Parallax {
        let (hw, hh) = (self.reference.width(), self.reference.height());
        let costs: Vec<Vec<f32>> = self.accs.iter().map(|a| box_mean(&a.finish(&self.reference).deviation(&self.reference), hw, hh, 2)).collect();
        // The planes in order of distance from the focal plane: among those that fit about as
        // well as the best, the nearest wins (flat areas fit every plane).
        let mut order: Vec<usize> = (0..SWEEP.len()).collect();
        order.sort_by(|&a, &b| (SWEEP[a] - 1.0).abs().total_cmp(&(SWEEP[b] - 1.0).abs()));
        let mut textured_half = vec![false; hw * hh];
        let half: Vec<f32> = (0..hw * hh)
            .map(|i| {
                let best = costs.iter().map(|c| c[i]).fold(f32::INFINITY, f32::min);
                let mean = costs.iter().map(|c| c[i]).sum::<f32>() / costs.len() as f32;
                textured_half[i] = mean > 2.0 * best + 4.0;
                let j = *order.iter().find(|&&j| costs[j][i] <= best * 1.05 + 1.0).expect("the best is in the order");
                // Between planes: the vertex of the parabola through the neighbours.
                let mut a = SWEEP[j];
                if j > 0 && j + 1 < SWEEP.len() {
                    let (l, c, r) = (costs[j - 1][i] as f64, costs[j][i] as f64, costs[j + 1][i] as f64);
                    let curve = l - 2.0 * c + r;
                    if curve > 0.0 {
                        a += ((l - r) / (2.0 * curve)).clamp(-0.5, 0.5) * (SWEEP[1] - SWEEP[0]);
                    }
                }
                a as f32
            })
            .collect();
        // Back to full resolution: nearest half pixel (the scale is smooth within surfaces,
        // and bilinear would invent scales between surfaces at their edges). Outside the
        // window: the focal plane, untextured.
        let (w, h) = self.full;
        let (x0, y0, x1, y1) = self.window;
        let to_half = self.from_half.inverse();
        let mut parallax = Parallax { width: w, height: h, scale: vec![1.0; w * h], textured: vec![false; w * h] };
        for y in y0..y1 {
            for x in x0..x1 {
                let p = to_half * DVec3::new(x as f64, y as f64, 1.0);
                let j = (p.y + 0.5).clamp(0.0, (hh - 1) as f64) as usize * hw + (p.x + 0.5).clamp(0.0, (hw - 1) as f64) as usize;
                parallax.scale[y * w + x] = half[j];
                parallax.textured[y * w + x] = textured_half[j];
            }
        }
        parallax
    }
}

/// A sample of a frame's cell: where in the aperture, relative to the frame's position (detail
/// pixels), and its share of the frame's weight.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Sample {
    offset: [f64; 2],
    share: f64,
}

/// Each frame's cell sampled on grids of `2^l` points a side over the aperture, `l = 0..=`
/// [`Fineness::max_level`]: the grid points nearest to the frame among the kept ones, weighted
/// by the shape's openness. A frame with no point of a grid samples its own position.
#[derive(Debug, Clone)]
pub struct Cells {
    /// Per level, per frame, the samples.
    levels: Vec<Vec<Vec<Sample>>>,
    /// Per level, per frame: it has no point of the grid (its one sample is its own position).
    own: Vec<Vec<bool>>,
    extent: f64,
    fineness: Fineness,
}

impl Cells {
    /// The cells of the frames at `positions` with `weights` (frames of weight 0 have none).
    pub fn new(shape: &Shape, positions: &[Option<[f64; 2]>], weights: &Weights, fineness: Fineness) -> Cells {
        let kept = weights.kept(positions);
        let extent = weights.extent;
        let (levels, own) = (0..=fineness.max_level)
            .map(|l| {
                let mut cells: Vec<Vec<Sample>> = vec![Vec::new(); positions.len()];
                grid_cells(shape, &kept, extent, 1 << l, |k, at, p, open| cells[k].push(Sample { offset: [at[0] - p[0], at[1] - p[1]], share: open }));
                let own: Vec<bool> = cells.iter().map(Vec::is_empty).collect();
                for (k, cell) in cells.iter_mut().enumerate() {
                    if cell.is_empty() {
                        cell.push(Sample { offset: [0.0, 0.0], share: 1.0 });
                    }
                    let total: f64 = cell.iter().map(|s| s.share).sum();
                    cell.iter_mut().for_each(|s| s.share *= weights.share[k] / total);
                }
                (cells, own)
            })
            .unzip();
        Cells { levels, own, extent, fineness }
    }

    /// The grid level and frame pyramid level for a pixel whose parallax relative to the
    /// plane in focus is `k`, at `s` reference pixels a detail pixel: the coarsest grid whose
    /// samples are at most [`Fineness::spacing`] apart (or the finest), and the pyramid level
    /// whose pixels are about as large as that spacing.
    fn level(&self, k: f64, s: f64) -> (usize, usize) {
        let blur = 2.0 * self.extent * k.abs() * s;
        let mut l = 0;
        while l < self.fineness.max_level && blur / (1u64 << l) as f64 > self.fineness.spacing {
            l += 1;
        }
        let spacing = blur / (1u64 << l) as f64;
        let mut m = 0;
        while m < MAX_PYRAMID && (2u64 << m) as f64 <= spacing {
            m += 1;
        }
        (l as usize, m)
    }
}

/// Coarsest frame pyramid level a sample reads (16-pixel blocks).
const MAX_PYRAMID: usize = 4;

/// Weighted sums of frames spread over their cells, at the reference size: the reconstructing
/// twin of [`Accumulator`] (f32, one gather a sample), for one image focused at one parallax
/// scale.
///
/// A frame with no point of a pixel's grid samples its own position there, as a plain blend
/// does; where that is at full resolution (most pixels of most frames: a grid of `4^l`
/// points has a point for few of many frames), the sample goes to a plain [`Accumulator`]
/// (fixed point, vector rows) instead of the f32 gather, and the two sums meet in
/// [`Spread::finish`].
#[derive(Debug, Clone)]
pub struct Spread<'a> {
    width: usize,
    height: usize,
    cells: &'a Cells,
    /// Reference pixels a detail pixel.
    detail_to_ref: f64,
    /// Per pixel, the parallax relative to the plane in focus.
    rel: Vec<f32>,
    /// Per pixel, its grid level and frame pyramid level ([`Cells::level`]).
    levels: Vec<(u8, u8)>,
    /// The deepest pyramid level any pixel reads.
    depth: usize,
    /// Sum of weight times sample, per channel, interleaved.
    acc: Vec<f32>,
    /// Sum of weight times the squared green sample.
    sq: Vec<f32>,
    /// Sum of weight.
    cover: Vec<f32>,
    /// The samples of frames at their own position, full resolution.
    plain: Accumulator,
}

impl<'a> Spread<'a> {
    /// An empty accumulation for an image focused at parallax scale `focus`, over the
    /// reference pixels of `parallax`, `detail_to_ref` reference pixels a detail pixel.
    pub fn new(parallax: &Parallax, focus: f64, cells: &'a Cells, detail_to_ref: f64) -> Spread<'a> {
        let (width, height) = (parallax.width, parallax.height);
        let rel: Vec<f32> = parallax.scale.iter().map(|&a| (a as f64 - focus) as f32).collect();
        // Each pixel's levels depend on its parallax alone: found once, not once a frame.
        let levels: Vec<(u8, u8)> = rel.iter().map(|&k| cells.level(k as f64, detail_to_ref)).map(|(l, m)| (l as u8, m as u8)).collect();
        let depth = levels.iter().map(|&(_, m)| m as usize).max().unwrap_or(0);
        let n = width * height;
        Spread { width, height, cells, detail_to_ref, rel, levels, depth, acc: vec![0.0; 3 * n], sq: vec![0.0; n], cover: vec![0.0; n], plain: Accumulator::new(width, height) }
    }

    /// Adds frame `i` of the cells, `frame`, moved by `to_frame` (reference pixels to frame
    /// pixels, registered on the plane in focus): each sample of its cell is the view from
    /// that point of the aperture, the frame moved by the pixel's parallax. `weight` is its
    /// quantized share ([`Accumulator::add`]), for the samples at its own position.
    pub fn add(&mut self, frame: &Rgb, to_frame: &DMat3, i: usize, weight: u16) {
        let cells = self.cells;
        if cells.levels[0][i].iter().all(|s| s.share == 0.0) {
            return;
        }
        let own = |&(l, m): &(u8, u8)| m == 0 && cells.own[l as usize][i];
        let (w, levels) = (self.width, &self.levels);
        self.plain.add_runs(frame, to_frame, weight, |y, runs| {
            let row = &levels[y * w..(y + 1) * w];
            let mut x = 0;
            while let Some(a) = (x..w).find(|&a| own(&row[a])) {
                let b = (a..w).find(|&b| !own(&row[b])).unwrap_or(w);
                runs.push((a, b));
                x = b;
            }
        });
        let s = self.detail_to_ref;
        // The frame pyramid, as deep as the widest blur needs.
        let mut pyramid = vec![Cow::Borrowed(frame)];
        for m in 1..=self.depth {
            let next = halve(&pyramid[m - 1]);
            pyramid.push(Cow::Owned(next));
        }
        // Cell offsets (detail pixels of aperture) to frame pixels: the map's linear part at
        // the frame's centre, times reference pixels a detail pixel.
        let h = to_frame.transpose().to_cols_array();
        let jac = jacobian(&h, (self.width as f64 / 2.0, self.height as f64 / 2.0));
        let steps: Vec<Vec<([f64; 2], f32)>> = cells
            .levels
            .iter()
            .map(|frames| {
                frames[i]
                    .iter()
                    .map(|c| {
                        let (dx, dy) = (c.offset[0] * s, c.offset[1] * s);
                        ([jac[0] * dx + jac[1] * dy, jac[2] * dx + jac[3] * dy], c.share as f32)
                    })
                    .collect()
            })
            .collect();
        for y in 0..self.height {
            for x in 0..w {
                let idx = y * w + x;
                if own(&self.levels[idx]) {
                    continue;
                }
                let k = self.rel[idx] as f64;
                let (l, m) = (self.levels[idx].0 as usize, self.levels[idx].1 as usize);
                let z = h[6] * x as f64 + h[7] * y as f64 + h[8];
                let (bx, by) = ((h[0] * x as f64 + h[1] * y as f64 + h[2]) / z, (h[3] * x as f64 + h[4] * y as f64 + h[5]) / z);
                let level = &pyramid[m];
                // Frame pixels to this level's pixels (the pixel-centre convention).
                let (sx, sy) = (level.width() as f64 / frame.width() as f64, level.height() as f64 / frame.height() as f64);
                let (mut acc, mut sq, mut cover) = ([0f32; 3], 0f32, 0f32);
                for &(d, share) in &steps[l] {
                    let (px, py) = ((bx + k * d[0] + 0.5) * sx - 0.5, (by + k * d[1] + 0.5) * sy - 0.5);
                    if let Some(v) = bilinear(level, px, py) {
                        for (a, v) in acc.iter_mut().zip(v) {
                            *a += share * v;
                        }
                        sq += share * v[1] * v[1];
                        cover += share;
                    }
                }
                for (a, v) in self.acc[3 * idx..3 * idx + 3].iter_mut().zip(acc) {
                    *a += v;
                }
                self.sq[idx] += sq;
                self.cover[idx] += cover;
            }
        }
    }

    /// The blend; pixels no frame covered take `fallback`'s.
    ///
    /// # Panics
    /// When `fallback` is not the accumulation's size.
    pub fn finish(&self, fallback: &Rgb) -> Blend {
        assert_eq!((fallback.width(), fallback.height()), (self.width, self.height), "fallback size");
        let mut image = fallback.clone();
        let mut spread = vec![0f32; self.width * self.height];
        let mut uncovered = 0;
        // The plain sums in the f32 sums' units: shares of 1, samples in grey levels.
        let unit = 1.0 / WARP_WEIGHT_TOTAL as f32;
        let sample = unit / (1u32 << WARP_FRAC_BITS) as f32;
        self.plain.each_sum(|i, plain_cover, plain_acc, plain_sq| {
            let c = self.cover[i] + plain_cover as f32 * unit;
            if c <= 1e-9 {
                uncovered += 1;
                return;
            }
            let acc: [f32; 3] = std::array::from_fn(|ch| self.acc[3 * i + ch] + plain_acc[ch] as f32 * sample);
            for (o, a) in image.as_mut_slice()[3 * i..3 * i + 3].iter_mut().zip(acc) {
                *o = (a / c).round().clamp(0.0, 255.0) as u8;
            }
            let mean = acc[1] / c;
            spread[i] = ((self.sq[i] + plain_sq as f32 * unit) / c - mean * mean).max(0.0);
        });
        Blend { image, spread, uncovered }
    }
}

/// Half of `(w, h)`, rounded up (at least 1): a pyramid level's size.
fn halved((w, h): (usize, usize)) -> (usize, usize) {
    (w.div_ceil(2).max(1), h.div_ceil(2).max(1))
}

/// `img` at half size, each pixel the mean of the area it covers.
fn halve(img: &Rgb) -> Rgb {
    let (w, h) = halved((img.width(), img.height()));
    resize(img, w, h, Filter::Area)
}

/// The 2x2 linear part of the projective map `h` (row-major) at `p`.
fn jacobian(h: &[f64; 9], (x, y): (f64, f64)) -> [f64; 4] {
    let z = h[6] * x + h[7] * y + h[8];
    let (u, v) = ((h[0] * x + h[1] * y + h[2]) / z, (h[3] * x + h[4] * y + h[5]) / z);
    [(h[0] - u * h[6]) / z, (h[1] - u * h[7]) / z, (h[3] - v * h[6]) / z, (h[4] - v * h[7]) / z]
}

/// Bilinear sample of `img` at `(x, y)` (pixel centres at integers), `None` outside the
/// area where all four neighbours exist.
fn bilinear(img: &Rgb, x: f64, y: f64) -> Option<[f32; 3]> {
    let (w, h) = (img.width(), img.height());
    if !(x >= 0.0 && y >= 0.0 && x <= (w - 1) as f64 && y <= (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = ((x as usize).min(w.saturating_sub(2)), (y as usize).min(h.saturating_sub(2)));
    let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
    let (ax, ay) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
    let s = img.as_slice();
    let (p00, p10, p01, p11) = (3 * (y0 * w + x0), 3 * (y0 * w + x1), 3 * (y1 * w + x0), 3 * (y1 * w + x1));
    // A plain loop, not `[0, 1, 2].map`: on ARM that closure stayed a call a channel (3.7 G
    // of a render's 14.9 G instructions).
    let mut out = [0f32; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let at = |p: usize| s[p + c] as f32;
        *o = (at(p00) * (1.0 - ax) + at(p10) * ax) * (1.0 - ay) + (at(p01) * (1.0 - ax) + at(p11) * ax) * ay;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aperture::Aperture;
    use crate::kernels::WARP_WEIGHT_TOTAL;

    /// Frame positions filling a disc of radius `r` (Vogel's spiral).
    fn sunflower(n: usize, r: f64) -> Vec<Option<[f64; 2]>> {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        (0..n).map(|k| {
            let (rho, a) = (r * ((k as f64 + 0.5) / n as f64).sqrt(), golden * k as f64);
            Some([rho * a.cos(), rho * a.sin()])
        }).collect()
    }

    fn texture(w: usize, h: usize, shift: [f64; 2]) -> Rgb {
        Rgb::from_fn(w, h, |x, y| {
            let (u, v) = (x as f64 - shift[0], y as f64 - shift[1]);
            [(128.0 + 60.0 * (u * 0.31).sin() + 40.0 * (v * 0.23).cos()) as u8, (128.0 + 70.0 * (u * 0.17 + v * 0.11).sin()) as u8, (100.0 + 50.0 * (v * 0.29).sin()) as u8]
        })
    }

    #[test]
    fn a_focus_stack_spans_the_scenes_depths_through_the_focal_plane() {
        // Textured pixels at scales 0.5 and 1.75, a flat area the sweep put at 3.
        let scale: Vec<f32> = (0..300).map(|i| if i < 100 { 0.5 } else if i < 200 { 1.75 } else { 3.0 }).collect();
        let p = Parallax { width: 30, height: 10, textured: (0..300).map(|i| i < 200).collect(), scale };
        assert_eq!(p.stack(3), vec![0.5, 1.0, 1.75]);
        let four = p.stack(4);
        assert!(four.contains(&1.0) && four[0] == 0.5 && four[3] == 1.75, "{four:?}");
        // The focal plane alone: slices a sweep step apart around it; never behind infinity.
        let one = Parallax { width: 2, height: 1, scale: vec![1.0; 2], textured: vec![true; 2] };
        assert_eq!(one.stack(3), vec![0.75, 1.0, 1.25]);
        let far = Parallax { scale: vec![0.0; 2], ..one.clone() };
        assert_eq!(far.stack(8).first(), Some(&0.0));
        assert!((far.stack(8)[7] - 1.75).abs() < 1e-12);
        // A long stack stays inside the sweep, slices finer than its step.
        for p in [&one, &far, &Parallax { scale: vec![3.0; 2], ..one.clone() }] {
            let long = p.stack(64);
            assert!(long[0] == 0.0 && long[63] == 3.0 && long.windows(2).all(|w| w[0] < w[1]), "{long:?}");
        }
        // Nothing textured: the focal plane's neighbourhood.
        assert_eq!(Parallax { textured: vec![false; 2], ..one }.stack(2), vec![1.0, 1.125]);
    }

    #[test]
    fn in_focus_pixels_are_the_plain_average() {
        // Every pixel on the plane in focus: one sample a frame, at its own position, so the
        // blend is the fixed-point accumulator's within a grey level.
        let positions = sunflower(9, 6.0);
        let aperture = Aperture::default();
        let weights = aperture.weights(&positions).unwrap();
        let cells = Cells::new(&aperture.shape, &positions, &weights, Fineness::RENDER);
        let parallax = Parallax { width: 48, height: 40, scale: vec![1.0; 48 * 40], textured: vec![true; 48 * 40] };
        let mut spread = Spread::new(&parallax, 1.0, &cells, 1.0);
        let mut plain = Accumulator::new(48, 40);
        let q = weights.quantized(WARP_WEIGHT_TOTAL);
        for (i, p) in positions.iter().enumerate() {
            let p = p.unwrap();
            let frame = texture(52, 44, [p[0] * 0.3, p[1] * 0.3]);
            let map = DMat3::from_translation(glam::DVec2::new(1.5 + p[0] * 0.3, 2.0 + p[1] * 0.3));
            spread.add(&frame, &map, i, q[i]);
            plain.add(&frame, &map, q[i]);
        }
        let fallback = Rgb::new(48, 40);
        let (a, b) = (spread.finish(&fallback), plain.finish(&fallback));
        assert_eq!(a.uncovered, b.uncovered);
        let worst = a.image.as_slice().iter().zip(b.image.as_slice()).map(|(&u, &v)| (u as i32 - v as i32).abs()).max().unwrap();
        assert!(worst <= 1, "{worst}");
        // And its spread across frames (frames at their own position are the accumulator's).
        let most = a.spread.iter().zip(&b.spread).map(|(u, v)| (u - v).abs()).fold(0f32, f32::max);
        eprintln!("spread off the accumulator's by {most}");
        assert!(most < 1.0, "{most}");
    }

    /// IoU of the pixels above `threshold` with `truth`.
    fn iou(img: &Rgb, threshold: u8, truth: impl Fn(usize, usize) -> bool) -> f64 {
        let (mut both, mut either) = (0, 0);
        for y in 0..img.height() {
            for x in 0..img.width() {
                let (a, b) = (img.pixel(x, y)[1] > threshold, truth(x, y));
                both += (a && b) as usize;
                either += (a || b) as usize;
            }
        }
        both as f64 / either as f64
    }

    #[test]
    fn an_out_of_focus_point_light_is_the_drawn_shape_filled() {
        // A point light at infinity (parallax scale 0, one unit of relative parallax from the
        // plane in focus) seen by 16 frames: a plain average leaves 16 dots; spread, the
        // star, filled (moved by -k u = u: the shape as the frame positions draw it).
        let (w, r, c) = (96usize, 24.0, 48.0);
        let positions = sunflower(16, r);
        let aperture = Aperture { radius: None, shape: Shape::Star };
        let weights = aperture.weights(&positions).unwrap();
        let cells = Cells::new(&aperture.shape, &positions, &weights, Fineness::RENDER);
        let parallax = Parallax { width: w, height: w, scale: vec![0.0; w * w], textured: vec![true; w * w] };
        let q = weights.quantized(WARP_WEIGHT_TOTAL);
        let mut spread = Spread::new(&parallax, 1.0, &cells, 1.0);
        let mut plain = Accumulator::new(w, w);
        for (i, p) in positions.iter().enumerate() {
            // Registered on the focal plane, a point at infinity sits at c + u (k = -1).
            let p = p.unwrap();
            let frame = Rgb::from_fn(w, w, |x, y| if (x as f64 - c - p[0]).hypot(y as f64 - c - p[1]) <= 3.0 { [255; 3] } else { [0; 3] });
            spread.add(&frame, &DMat3::IDENTITY, i, q[i]);
            plain.add(&frame, &DMat3::IDENTITY, q[i]);
        }
        let black = Rgb::new(w, w);
        let (a, b) = (spread.finish(&black).image, plain.finish(&black).image);
        let extent = weights.extent;
        let star = |x: usize, y: usize| Shape::Star.openness((x as f64 - c) / extent, (y as f64 - c) / extent) > 0.0;
        let truth_mean = {
            let (mut s, mut n) = (0.0, 0);
            for y in 0..w {
                for x in (0..w).filter(|&x| star(x, y)) {
                    s += a.pixel(x, y)[1] as f64;
                    n += 1;
                }
            }
            s / n as f64
        };
        let t = (truth_mean / 2.0) as u8;
        let (filled, dots) = (iou(&a, t, star), iou(&b, t, star));
        eprintln!("point light through a star: IoU with the shape {filled:.3} spread, {dots:.3} plain");
        assert!(filled >= 0.8 && dots < 0.5, "spread IoU {filled:.3}, plain {dots:.3} (threshold {t})");
    }
}
