//! The NCC translation search that gives [`super::align`] its start when no feature fit does.

use glam::{DMat3, DVec2, DVec3};

use super::level_matrix;
use crate::kernels::{correlate, dot_u8, DOT_U8_ROUNDS};
use crate::raster::{Gray, Pyramid};

/// Exhaustive search for the shift of `region` (reference level-0 pixels, `[x0, y0, x1, y1]`)
/// that best matches the frame, on pyramid level `level`, over +-`radius` pixels of that level
/// around `init`'s shift, by normalised cross-correlation. The start for [`super::align`] when no
/// feature fit is there to give one (and, on a coarse level, the shift `fast` matches its
/// features near): Lucas-Kanade only converges from within about a pixel of
/// the answer at its coarsest level, and a low-texture region's coarse levels carry little.
/// Returns `init` with its translation replaced (level-0 pixels), the best correlation, and
/// the runner-up: a runner-up close to the best means the region's texture repeats or is too
/// weak to say where it is. For a strong best (at least `STRONG_PEAK`) the runner-up is the
/// best other peak (`peaks`), so a coarse, smooth texture's broad peak counts as one place;
/// below, it is the best shift more than 2 pixels away, so a weak match must stand out from
/// everything around it (a detail of another scene, or turned, correlates up to 0.9 with some shift, on a hill).
pub fn search_translation(template: &Pyramid<1>, image: &Pyramid<1>, region: [f64; 4], init: DMat3, level: usize, radius: i32) -> (DMat3, f64, f64) {
    let grid = Grid::new(template, image, region, init, level);
    let scores = grid.scores(radius);
    grid.answer(&scores, radius, region, init)
}

/// Where a search looks: the template's pixels on its level and the shift it starts from.
pub(super) struct Grid<'a> {
    /// The template's and the frame's level.
    pub t: &'a Gray,
    pub img: &'a Gray,
    level: usize,
    /// The template pixels searched, inclusive (an empty range when the region misses it).
    pub x: (usize, usize),
    pub y: (usize, usize),
    /// The shift the search is centred on, in level pixels.
    pub start: (i64, i64),
}

impl<'a> Grid<'a> {
    pub(super) fn new(template: &'a Pyramid<1>, image: &'a Pyramid<1>, region: [f64; 4], init: DMat3, level: usize) -> Grid<'a> {
        let l = level.min(template.len() - 1).min(image.len() - 1);
        let (t, img) = (template.level(l), image.level(l));
        let lm = level_matrix(l);
        let a = lm * DVec3::new(region[0], region[1], 1.0);
        let b = lm * DVec3::new(region[2], region[3], 1.0);
        let (x0, y0) = (a.x.ceil().max(0.0) as usize, a.y.ceil().max(0.0) as usize);
        let (x1, y1) = ((b.x.floor() as usize).min(t.width() - 1), (b.y.floor() as usize).min(t.height() - 1));
        let base = lm * init * lm.inverse() * DVec3::new((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0, 1.0);
        let centre_shift = (base.x / base.z - (x0 + x1) as f64 / 2.0, base.y / base.z - (y0 + y1) as f64 / 2.0);
        let start = (centre_shift.0.round() as i64, centre_shift.1.round() as i64);
        Grid { t, img, level: l, x: (x0, x1), y: (y0, y1), start }
    }

    /// The NCC of every shift, row by row (`2 radius + 1` square, `dy` outer); `-inf` where the
    /// shift keeps less than half of the template inside the frame.
    ///
    /// A shift is scored on the part of the template it keeps inside the frame. The sums are
    /// exact integers: the template's and the frame's sums and sums of squares from summed-area
    /// tables, the cross term from products of pixel rows ([`correlate`], [`dot_u8`] where a
    /// shift leaves columns out); the score is formed in
    /// f64 as the definition does (`tests::scores_by_definition`, a sum over every pixel), so
    /// the two agree bit for bit.
    pub(super) fn scores(&self, radius: i32) -> Vec<f64> {
        let ((x0, x1), (y0, y1), (t, img)) = (self.x, self.y, (self.t, self.img));
        let (w, h) = (img.width() as i64, img.height() as i64);
        let total = if x1 >= x0 && y1 >= y0 { (x1 - x0 + 1) * (y1 - y0 + 1) } else { 0 };
        let r = radius as i64;
        // Summed-area tables (and widened rows, for `correlate`) of the template's rectangle
        // and of the frame's pixels some shift reaches, not of the whole images.
        let span = |a: usize, b: usize, shift: i64, len: i64| ((a as i64 + shift - r).max(0), (b as i64 + shift + r).min(len - 1));
        let ((ua, ub), (va, vb)) = (span(x0, x1, self.start.0, w), span(y0, y1, self.start.1, h));
        let ts = Sums::new(t, [x0 as i64, y0 as i64, x1 as i64, y1 as i64]);
        let is = Sums::new(img, [ua, va, ub, vb]);
        let side = 2 * radius as usize + 1;
        // The shifts `dx` that keep every column inside the frame: a row of them shares each
        // template row, so their cross terms come from one correlation a row
        // ([`correlate`]) instead of a dot product a row and shift.
        let whole = ((-(x0 as i64) - self.start.0).max(-r), (w - 1 - x1 as i64 - self.start.0).min(r));
        let (mut cross, mut row, mut partial) = (vec![0u64; side], vec![0u32; side], vec![0u32; side]);
        let len = (x1 + 1).saturating_sub(x0);
        // The template's rows correlated with the zeros after them up to a whole number of
        // vector steps ([`STEP`]): the vector loop then has no scalar tail (on ARM the last
        // three of a row of 11 took as long as the eight before them).
        let padded = len.next_multiple_of(STEP);
        // Row correlations are summed in u32 (vector adds) for as many rows as stay within
        // its budget, then widened.
        let per_widening = (DOT_U8_ROUNDS / padded.max(1)).max(1);
        // The whole template's sums, for the shifts that keep all of it.
        let whole_template = if total > 0 { ts.rect(x0, y0, len, y1 + 1 - y0) } else { (0, 0) };
        let mut scores = Vec::with_capacity(side * side);
        for dy in -r..=r {
            let oy = self.start.1 + dy;
            let (ya, yb) = ((y0 as i64).max(-oy), (y1 as i64).min(h - 1 - oy));
            // Rows that keep under half the template are -inf whatever the columns.
            // (A row past `correlate`'s u32 budget, 65536 pixels, takes the dot products.)
            let batch = total > 0 && whole.0 <= whole.1 && ya <= yb && padded <= DOT_U8_ROUNDS && ((yb - ya + 1) as usize * len) as f64 >= total as f64 * 0.5;
            if batch {
                let k = (whole.1 - whole.0 + 1) as usize;
                cross[..k].fill(0);
                partial[..k].fill(0);
                let u = (x0 as i64 + self.start.0 + whole.0) as usize;
                for (n, y) in (ya as usize..=yb as usize).enumerate() {
                    correlate(ts.row(x0, y, padded), is.row(u, (y as i64 + oy) as usize, padded + k - 1), &mut row[..k]);
                    partial[..k].iter_mut().zip(&row[..k]).for_each(|(p, &v)| *p += v);
                    if (n + 1) % per_widening == 0 || y == yb as usize {
                        cross[..k].iter_mut().zip(&mut partial[..k]).for_each(|(c, p)| *c += std::mem::take(p) as u64);
                    }
                }
            }
            // The shifts that keep the whole template (the common case): its sums, the frame's
            // over the same rectangle, the row's cross terms; what the general case below
            // makes of them, without its per-shift clipping in i64.
            let rows = (y1 + 1).saturating_sub(y0);
            let full_rows = batch && (ya, yb) == (y0 as i64, y1 as i64);
            let (st, stt) = whole_template;
            for dx in -r..=r {
                if full_rows && (whole.0..=whole.1).contains(&dx) {
                    let (si, sii) = is.rect((x0 as i64 + self.start.0 + dx) as usize, (y0 as i64 + oy) as usize, len, rows);
                    scores.push(ncc(total as f64, [st, si, stt, sii, cross[(dx - whole.0) as usize]].map(exact_f64)));
                    continue;
                }
                let ox = self.start.0 + dx;
                // The template pixels this shift keeps inside the frame: a rectangle.
                let (xa, xb) = ((x0 as i64).max(-ox), (x1 as i64).min(w - 1 - ox));
                let count = if xb >= xa && yb >= ya { ((xb - xa + 1) * (yb - ya + 1)) as usize } else { 0 };
                if count == 0 {
                    // The definition's 0 / 0 is 0 for an empty region, too little otherwise.
                    scores.push(if total == 0 { 0.0 } else { f64::NEG_INFINITY });
                    continue;
                }
                if (count as f64) < total as f64 * 0.5 {
                    scores.push(f64::NEG_INFINITY);
                    continue;
                }
                let (xa, xb, ya, yb) = (xa as usize, xb as usize, ya as usize, yb as usize);
                let (u, v) = ((xa as i64 + ox) as usize, (ya as i64 + oy) as usize);
                let (st, stt) = if count == total { whole_template } else { ts.rect(xa, ya, xb - xa + 1, yb - ya + 1) };
                let (si, sii) = is.rect(u, v, xb - xa + 1, yb - ya + 1);
                let sti = if batch && (whole.0..=whole.1).contains(&dx) {
                    cross[(dx - whole.0) as usize]
                } else {
                    (ya..=yb).map(|y| dot_u8(&t.row(y)[xa..=xb], &img.row((y as i64 + oy) as usize)[u..])).sum()
                };
                scores.push(ncc(count as f64, [st, si, stt, sii, sti].map(exact_f64)));
            }
        }
        scores
    }

    /// `init` with the best shift of `scores`, the best score and the runner-up.
    pub(super) fn answer(&self, scores: &[f64], radius: i32, region: [f64; 4], init: DMat3) -> (DMat3, f64, f64) {
        let (best, runner_up) = peaks(scores, 2 * radius as usize + 1);
        let (score, (dx, dy)) = match best {
            Some(i) => (scores[i], ((i % (2 * radius as usize + 1)) as i64 - radius as i64, (i / (2 * radius as usize + 1)) as i64 - radius as i64)),
            None => (f64::NEG_INFINITY, (0, 0)),
        };
        let scale = (1u64 << self.level) as f64;
        let shift = DVec2::new((self.start.0 + dx) as f64, (self.start.1 + dy) as f64) * scale;
        // Replace the shift of the region's centre, keeping the rest of `init`.
        let c0 = DVec2::new((region[0] + region[2]) / 2.0, (region[1] + region[3]) / 2.0);
        let now = init * c0.extend(1.0);
        let delta = c0 + shift - DVec2::new(now.x / now.z, now.y / now.z);
        (DMat3::from_translation(delta) * init, score, runner_up)
    }
}

/// `v as f64`, exactly so below 2^53 (the sums here are below 2^48), from its two 32-bit
/// halves: ARMv7 converts a u32 to f64 in one instruction but a u64 in a library call
/// (`__aeabi_ul2d`: 8% of `fast`'s instructions on the chess pawn, five per shift scored).
pub(super) fn exact_f64(v: u64) -> f64 {
    (v >> 32) as u32 as f64 * 4294967296.0 + v as u32 as f64
}

/// The normalised cross-correlation of `n` pixel pairs from their sums `[t, i, tt, ii, ti]`;
/// 0 where either side is flat.
pub(super) fn ncc(n: f64, [st, si, stt, sii, sti]: [f64; 5]) -> f64 {
    let cov = sti - st * si / n;
    let den = ((stt - st * st / n) * (sii - si * si / n)).sqrt();
    if den > 0.0 {
        cov / den
    } else {
        0.0
    }
}

/// A best correlation at least this strong needs only to be the one peak of the search.
pub const STRONG_PEAK: f64 = 0.95;

/// The best cell of a `side`-wide score grid (the first in row order among equals; `None` when
/// no cell was scored) and the runner-up more than 2 cells from it (`-inf` when there is
/// none): for a best of at least [`STRONG_PEAK`] the best other local maximum (a cell no lower
/// than its eight neighbours), otherwise the best cell. A repeating texture gives a second
/// peak; a coarse, smooth one a broad single peak, whose slopes are not another place.
fn peaks(scores: &[f64], side: usize) -> (Option<usize>, f64) {
    let best = scores.iter().enumerate().filter(|(_, s)| s.is_finite()).fold(None, |b: Option<(usize, f64)>, (i, &s)| match b {
        Some((_, v)) if v >= s => b,
        _ => Some((i, s)),
    });
    let Some((bi, top)) = best else { return (None, f64::NEG_INFINITY) };
    let (bx, by) = ((bi % side) as i64, (bi / side) as i64);
    let at = |x: i64, y: i64| if x < 0 || y < 0 || x >= side as i64 || y >= side as i64 { f64::NEG_INFINITY } else { scores[y as usize * side + x as usize] };
    // The largest score that passes; a cell no higher than the largest so far is not tested
    // (the neighbourhood test, nine reads, was most of a search's scoring). Row by row, so
    // that a cell's place is not a division (on ARM, a library call).
    let mut runner_up = f64::NEG_INFINITY;
    for (y, row) in scores.chunks(side).enumerate() {
        let y = y as i64;
        for (x, &s) in row.iter().enumerate() {
            let x = x as i64;
            if s > runner_up && s.is_finite() && ((x - bx).abs() > 2 || (y - by).abs() > 2) && (top < STRONG_PEAK || (-1..=1).all(|dy| (-1..=1).all(|dx| at(x + dx, y + dy) <= s))) {
                runner_up = s;
            }
        }
    }
    (Some(bi), runner_up)
}

/// The terms [`correlate`]'s vector loop takes a step on ARM (four u16, one `vmlal.u16` a
/// shift).
const STEP: usize = 4;

/// Zeros after each row of [`Sums::values`]: a row read up to [`PAD`] values past its end
/// stays in the buffer (the template's, zeros, make them add nothing; the frame's are
/// multiplied by them).
const PAD: usize = STEP - 1;

/// A rectangle of an image: its pixels widened to u16 (each row followed by [`PAD`] zeros),
/// and summed-area tables of their values and squares (exact in u64).
struct Sums {
    origin: (usize, usize),
    width: usize,
    values: Vec<u16>,
    stride: usize,
    sum: Vec<u64>,
    squares: Vec<u64>,
}

impl Sums {
    /// Over `[x0, y0, x1, y1]` (inclusive, within `g`; empty when `x1 < x0` or `y1 < y0`).
    fn new(g: &Gray, [x0, y0, x1, y1]: [i64; 4]) -> Sums {
        let (w, h) = ((x1 - x0 + 1).max(0) as usize, (y1 - y0 + 1).max(0) as usize);
        let h = if w == 0 { 0 } else { h };
        let (x0, y0) = (x0.max(0) as usize, y0.max(0) as usize);
        let stride = w + 1;
        let mut values = Vec::with_capacity((w + PAD) * h);
        let (mut sum, mut squares) = (vec![0u64; stride * (h + 1)], vec![0u64; stride * (h + 1)]);
        for y in 0..h {
            let (mut s, mut q) = (0u64, 0u64);
            let row = &g.row(y0 + y)[x0..x0 + w];
            values.extend(row.iter().map(|&v| v as u16));
            values.extend([0; PAD]);
            // Each table row is the one above plus the row's running sum (row slices: no
            // bounds check a pixel).
            let (sum_above, sum_here) = sum[y * stride..(y + 2) * stride].split_at_mut(stride);
            let (sq_above, sq_here) = squares[y * stride..(y + 2) * stride].split_at_mut(stride);
            for ((&v, (s_out, &s_up)), (q_out, &q_up)) in row.iter().zip(sum_here[1..].iter_mut().zip(&sum_above[1..])).zip(sq_here[1..].iter_mut().zip(&sq_above[1..])) {
                s += v as u64;
                q += v as u64 * v as u64;
                *s_out = s_up + s;
                *q_out = q_up + q;
            }
        }
        Sums { origin: (x0, y0), width: w, values, stride, sum, squares }
    }

    /// `len` values of row `y` from column `x` (image coordinates, inside the rectangle; up
    /// to [`PAD`] past its end).
    fn row(&self, x: usize, y: usize, len: usize) -> &[u16] {
        let (x, y) = (x - self.origin.0, y - self.origin.1);
        &self.values[y * (self.width + PAD) + x..][..len]
    }

    /// The sum and the sum of squares over the `w x h` rectangle at `(x, y)` (image
    /// coordinates, inside the table's rectangle).
    #[inline(always)]
    fn rect(&self, x: usize, y: usize, w: usize, h: usize) -> (u64, u64) {
        let (x, y) = (x - self.origin.0, y - self.origin.1);
        let at = |t: &[u64]| {
            let (a, b) = (y * self.stride + x, (y + h) * self.stride + x);
            t[b + w] + t[a] - t[a + w] - t[b]
        };
        (at(&self.sum), at(&self.squares))
    }
}
