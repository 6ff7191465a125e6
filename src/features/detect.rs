//! Harris corners inside a region, strongest per grid cell, with a quadratic sub-pixel peak.

use glam::DVec2;

use super::PATCH_RADIUS;
use crate::kernels;
use crate::raster::Gray;

/// Detector settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detector {
    cell: usize,
    per_cell: usize,
    min_response: i32,
}

/// The smallest cell [`Detector::dense_enough`] makes (two Harris windows across).
pub const MIN_CELL: usize = 6;

impl Default for Detector {
    fn default() -> Self {
        Detector { cell: 12, per_cell: 2, min_response: 1 }
    }
}

impl Detector {
    /// Grid cell size in pixels: each cell keeps its strongest corners, so features spread over
    /// the region and a small region still gets some. Default: 12.
    #[must_use]
    pub fn cell(mut self, px: usize) -> Self {
        self.cell = px.max(1);
        self
    }

    /// Corners kept per cell. Default: 2.
    #[must_use]
    pub fn per_cell(mut self, n: usize) -> Self {
        self.per_cell = n;
        self
    }

    /// The same detector with its cell shrunk (down to `MIN_CELL` pixels) until a
    /// `width x height` region holds cells for at least `features` corners: a sparse preset
    /// on a small region still finds enough to fit, instead of falling back to the much
    /// slower featureless search.
    #[must_use]
    pub fn dense_enough(mut self, width: f64, height: f64, features: usize) -> Self {
        let cells = features.div_ceil(self.per_cell.max(1)) as f64;
        let fits = ((width.max(0.0) * height.max(0.0) / cells).sqrt() as usize).max(MIN_CELL);
        self.cell = self.cell.min(fits);
        self
    }

    /// Weakest response kept (the fixed-point Harris response; edges are negative, flat areas
    /// 0). Default: 1.
    #[must_use]
    pub fn min_response(mut self, r: i32) -> Self {
        self.min_response = r;
        self
    }
}

/// Corners of `img` inside `[x0, y0, x1, y1)` (clipped to the part of the image where a
/// descriptor patch fits), positions sub-pixel, strongest first within each cell, cells in
/// raster order.
pub fn detect(img: &Gray, region: [usize; 4], cfg: &Detector) -> Vec<(DVec2, i32)> {
    detect_near(img, region, None, cfg)
}

/// [`detect`]'s corners of the cells that meet the pixels `zone` (`[x0, y0, x1, y1]`,
/// inclusive) or lie within a pixel of it, all of them: the same corners as [`detect`] on the
/// whole region for every cell there, in the same order, without the response of the cells
/// that would be thrown away.
pub fn detect_near(img: &Gray, region: [usize; 4], zone: Option<[f64; 4]>, cfg: &Detector) -> Vec<(DVec2, i32)> {
    let (w, h) = (img.width(), img.height());
    let b = PATCH_RADIUS;
    let [mut x0, mut y0, mut x1, mut y1] = [region[0].max(b), region[1].max(b), region[2].min(w.saturating_sub(b)), region[3].min(h.saturating_sub(b))];
    if let Some([zx0, zy0, zx1, zy1]) = zone {
        // Whole cells of the region's grid, so that each keeps the corners it has there.
        let c = cfg.cell as f64;
        let first = |o: usize, z: f64| o + (((z - 1.0 - o as f64) / c).floor().max(0.0) as usize) * cfg.cell;
        let last = |o: usize, z: f64| o.saturating_add((((z + 2.0 - o as f64) / c).ceil().max(0.0) as usize).saturating_mul(cfg.cell));
        (x0, y0, x1, y1) = (first(x0, zx0), first(y0, zy0), last(x0, zx1).min(x1), last(y0, zy1).min(y1));
    }
    if x0 >= x1 || y0 >= y1 {
        return Vec::new();
    }
    // Response on the region plus a margin of 4: 3 for the kernel's window and gradient, 1 for
    // the neighbours the peak test and the sub-pixel fit read.
    let m = 4;
    let (cx0, cy0, cx1, cy1) = (x0.saturating_sub(m), y0.saturating_sub(m), (x1 + m).min(w), (y1 + m).min(h));
    let cw = cx1 - cx0;
    let mut crop = Vec::with_capacity(cw * (cy1 - cy0));
    for y in cy0..cy1 {
        crop.extend_from_slice(&img.row(y)[cx0..cx1]);
    }
    let mut resp = vec![0i32; crop.len()];
    kernels::harris(&crop, cw, cy1 - cy0, &mut resp);
    let r = |x: usize, y: usize| resp[(y - cy0) * cw + (x - cx0)];
    let row = |y: usize| &resp[(y - cy0) * cw..][..cw];

    // Each cell's strongest `per_cell` peaks, strongest first (ties in raster order: peaks
    // come in raster order, and one displaces only weaker ones), kept as the rows are scanned:
    // no list of every peak to sort. (A cell holds at most `cell^2` peaks.)
    let (gw, gh) = ((x1 - x0).div_ceil(cfg.cell), (y1 - y0).div_ceil(cfg.cell));
    let k = cfg.per_cell.min(cfg.cell * cfg.cell);
    let mut best = vec![(0i32, 0usize, 0usize); gw * gh * k];
    let mut held = vec![0usize; gw * gh];
    let mut peaks = vec![0u8; x1 - x0];
    // The cell column of each column (no division a peak).
    let column: Vec<usize> = (0..x1 - x0).map(|i| i / cfg.cell).collect();
    for y in y0..y1 {
        let here = row(y);
        peak_row(row(y - 1), here, row(y + 1), x0 - cx0, cfg.min_response, &mut peaks);
        let cells = (y - y0) / cfg.cell * gw;
        let mut keep = |from: usize, flags: &[u8]| {
            for (i, _) in flags.iter().enumerate().filter(|(_, &p)| p != 0) {
                let x = x0 + from + i;
                let (v, c) = (here[x - cx0], cells + column[from + i]);
                let (cell, n) = (&mut best[c * k..][..k], held[c]);
                if n < k || cell.last().is_some_and(|e| e.0 < v) {
                    // Into its place from the end (a full cell loses its weakest).
                    let mut at = n.min(k - 1);
                    while at > 0 && cell[at - 1].0 < v {
                        cell[at] = cell[at - 1];
                        at -= 1;
                    }
                    cell[at] = (v, y, x);
                    held[c] = (n + 1).min(k);
                }
            }
        };
        // Peaks are rare (about 1 pixel in 70): eight flags a word, so most of a row is a few
        // word tests.
        let words = peaks.chunks_exact(8);
        let tail = words.remainder();
        for (w, word) in words.enumerate() {
            if u64::from_ne_bytes(word.try_into().expect("eight flags")) != 0 {
                keep(8 * w, word);
            }
        }
        keep(peaks.len() - tail.len(), tail);
    }
    let mut out = Vec::new();
    for (c, &n) in held.iter().enumerate() {
        for &(v, y, x) in &best[c * k..][..n] {
            let dx = peak_offset(r(x - 1, y), v, r(x + 1, y));
            let dy = peak_offset(r(x, y - 1), v, r(x, y + 1));
            out.push((DVec2::new(x as f64 + dx, y as f64 + dy), v));
        }
    }
    out
}

/// Marks the peaks of row `mid` from column `from` on, one per entry of `out` (1, else 0): at
/// least `min` and a strict maximum over the 8 neighbours, a tie going to the first in raster
/// order.
/// The neighbours before it in raster order are beaten strictly, the ones after it matched at
/// least: two maxima of four, so the loop has no data-dependent branch and vectorizes (NEON
/// `vmax.s32`, `vcgt.s32`/`vcge.s32`, `vand`).
fn peak_row(up: &[i32], mid: &[i32], down: &[i32], from: usize, min: i32, out: &mut [u8]) {
    let n = out.len();
    let (u, m, d) = (&up[from - 1..from + n + 1], &mid[from - 1..from + n + 1], &down[from - 1..from + n + 1]);
    // An index loop: written over `out.iter_mut().enumerate()`, LLVM did not vectorize it
    // for ARM.
    for i in 0..n {
        let v = m[i + 1];
        let before = u[i].max(u[i + 1]).max(u[i + 2].max(m[i]));
        let after = m[i + 2].max(d[i]).max(d[i + 1].max(d[i + 2]));
        out[i] = ((v >= min) & (v > before) & (v >= after)) as u8;
    }
}

/// Vertex of the parabola through (-1, a), (0, b), (1, c), within half a pixel.
fn peak_offset(a: i32, b: i32, c: i32) -> f64 {
    let (a, b, c) = (a as f64, b as f64, c as f64);
    let den = a - 2.0 * b + c;
    if den >= 0.0 { 0.0 } else { (0.5 * (a - c) / den).clamp(-0.5, 0.5) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corners_of_squares_spread_over_cells() {
        // Bright squares on a grid: every square gives corners, none outside the region.
        let img = Gray::from_fn(200, 120, |x, y| [if (x / 20) % 2 == 1 && (y / 20) % 2 == 1 { 220 } else { 30 }]);
        let f = detect(&img, [0, 0, 200, 120], &Detector::default());
        assert!(f.len() >= 12, "{} corners", f.len());
        assert!(f.iter().all(|(p, _)| p.x >= 16.0 && p.x < 184.0 && p.y >= 16.0 && p.y < 104.0));
        let region = detect(&img, [40, 40, 100, 80], &Detector::default());
        assert!(!region.is_empty() && region.iter().all(|(p, _)| p.x >= 40.0 && p.x < 100.0 && p.y >= 40.0 && p.y < 80.0));
        // Flat and saturated images have no corners.
        assert!(detect(&Gray::from_fn(64, 64, |_, _| [255]), [0, 0, 64, 64], &Detector::default()).is_empty());
        assert!(detect(&Gray::new(64, 64), [0, 0, 64, 64], &Detector::default()).is_empty());
        assert!(detect(&img, [150, 0, 10, 5], &Detector::default()).is_empty(), "empty region");
    }

    #[test]
    fn corners_near_a_zone_are_the_whole_regions_there() {
        // A busy image: every cell meeting the zone (or a pixel from it) keeps what it has on
        // the whole region, in the same order; no cell far from it is looked at.
        let img = Gray::from_fn(160, 120, |x, y| [((x * 37 + y * 91 + (x * y) % 23) % 251) as u8]);
        let cfg = Detector::default().cell(10);
        let all = detect(&img, [0, 0, 160, 120], &cfg);
        for zone in [[40.5, 30.0, 90.2, 70.7], [10.0, 15.0, 45.0, 40.0], [130.0, 90.0, 170.0, 130.0], [63.0, 47.0, 70.0, 52.0]] {
            let near = detect_near(&img, [0, 0, 160, 120], Some(zone), &cfg);
            let inside = |p: DVec2| p.x >= zone[0] - 1.0 && p.y >= zone[1] - 1.0 && p.x <= zone[2] + 1.0 && p.y <= zone[3] + 1.0;
            let want: Vec<_> = all.iter().filter(|(p, _)| inside(*p)).collect();
            let got: Vec<_> = near.iter().filter(|(p, _)| inside(*p)).collect();
            assert_eq!(got, want, "zone {zone:?}");
            assert!(near.len() < all.len() && !want.is_empty(), "zone {zone:?}: {} of {}", near.len(), all.len());
        }
    }

    #[test]
    fn each_cells_strongest_peaks_in_order() {
        // Against the definition: every peak of the whole image's response (the scalar
        // kernel), grouped by cell, strongest first with ties in raster order, `per_cell` of
        // them. A coarse, repeating image gives equal responses, so the ties are exercised.
        let img = Gray::from_fn(90, 70, |x, y| [(((x / 3) * 7 + (y / 3) * 13) % 5 * 50) as u8]);
        let mut resp = vec![0; 90 * 70];
        kernels::scalar::harris(img.as_slice(), 90, 70, &mut resp);
        let r = |x: usize, y: usize| resp[y * 90 + x];
        let region = [20, 18, 70, 52];
        for (cell, per_cell) in [(5, 1), (5, 3), (7, 2), (12, 40)] {
            let mut want: Vec<(usize, std::cmp::Reverse<i32>, usize, usize)> = Vec::new();
            for y in region[1]..region[3] {
                for x in region[0]..region[2] {
                    let v = r(x, y);
                    let before = [r(x - 1, y - 1), r(x, y - 1), r(x + 1, y - 1), r(x - 1, y)];
                    let after = [r(x + 1, y), r(x - 1, y + 1), r(x, y + 1), r(x + 1, y + 1)];
                    if v >= 1 && before.iter().all(|&b| v > b) && after.iter().all(|&a| v >= a) {
                        let c = (y - region[1]) / cell * (region[2] - region[0]).div_ceil(cell) + (x - region[0]) / cell;
                        want.push((c, std::cmp::Reverse(v), y, x));
                    }
                }
            }
            want.sort_unstable();
            let want: Vec<_> = want.chunk_by(|a, b| a.0 == b.0).flat_map(|c| c.iter().take(per_cell)).map(|&(_, v, y, x)| (v.0, x, y)).collect();
            let got = detect(&img, region, &Detector::default().cell(cell).per_cell(per_cell));
            assert_eq!(got.len(), want.len(), "cell {cell}, {per_cell} a cell");
            for ((p, v), &(wv, x, y)) in got.iter().zip(&want) {
                assert!(*v == wv && (p.x - x as f64).abs() <= 0.5 && (p.y - y as f64).abs() <= 0.5, "cell {cell}: {p} {v}, want ({x}, {y}) {wv}");
            }
        }
    }

    #[test]
    fn sub_pixel_peak() {
        assert_eq!(peak_offset(1, 4, 1), 0.0);
        assert!((peak_offset(2, 4, 3) - 1.0 / 6.0).abs() < 1e-12);
        assert_eq!(peak_offset(4, 4, 4), 0.0, "flat: no offset");
    }
}
