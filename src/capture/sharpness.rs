//! Motion-blur rejection: a frame much less sharp than the frames around it is not kept.
//!
//! Motion blur smears along one direction: it takes the gradient energy along that direction
//! away and leaves the one across it. So sharpness is measured in four directions (0, 45,
//! 90 and 135 degrees): the mean squared difference of grey pixels two apart (the middle
//! frequencies blur flattens; sensor noise, added after the optics and so not blurred, sits
//! mostly at the finest), on every second row and column. Each direction is compared with its
//! own running median over the frames seen just before: scene and exposure drift slowly as
//! the camera moves, blur comes and goes within a frame or two, and a median ignores those
//! few. Directions in which the scene has almost no texture (a median under a tenth of the
//! strongest direction's) are left out: their noise would decide.

use std::collections::VecDeque;

use crate::raster::Gray;

/// Frames the running median looks back over (about a second at 30 fps).
pub const WINDOW: usize = 31;

/// A frame is blurred when its energy in some direction is below this share of that
/// direction's running median: motion blur of 5 px takes away about half of it (7 px:
/// two thirds), while frames of a steady hand vary by a few tens of percent.
pub const BLUR_RATIO: f64 = 0.6;

/// Gradient energy in four directions, `[0, 90, 45, 135]` degrees (x right, y down): the mean
/// of `(I(p + 2 d) - I(p))^2 / |d|^2` over samples `p` on every second row and column, `d`
/// the unit step in that direction (so diagonals, 2*sqrt(2) apart, count per pixel of
/// distance like the axes). Zero for images under 5x5.
pub fn measure(gray: &Gray) -> [f64; 4] {
    let (w, h) = (gray.width(), gray.height());
    if w < 5 || h < 5 {
        return [0.0; 4];
    }
    let mut sums = [0u64; 4];
    let mut n = 0u64;
    for y in (2..h - 2).step_by(2) {
        let (row, below) = (gray.row(y), gray.row(y + 2));
        for x in (2..w - 2).step_by(2) {
            let c = row[x] as i32;
            let sq = |v: u8| ((v as i32 - c) * (v as i32 - c)) as u64;
            sums[0] += sq(row[x + 2]);
            sums[1] += sq(below[x]);
            sums[2] += sq(below[x + 2]);
            sums[3] += sq(below[x - 2]);
            n += 1;
        }
    }
    let n = n as f64;
    [sums[0] as f64 / n, sums[1] as f64 / n, sums[2] as f64 / (2.0 * n), sums[3] as f64 / (2.0 * n)]
}

/// One number for a frame's sharpness (what session.json records): the mean of the four
/// directions' energies.
pub fn score(energy: &[f64; 4]) -> f64 {
    energy.iter().sum::<f64>() / 4.0
}

/// The running medians of the recent frames' directional energies, and the blur test.
#[derive(Debug, Clone, Default)]
pub struct Sharpness {
    recent: VecDeque<[f64; 4]>,
}

impl Sharpness {
    /// No history yet.
    pub fn new() -> Sharpness {
        Sharpness::default()
    }

    /// Each direction's median over the recent frames, `None` before the first.
    pub fn medians(&self) -> Option<[f64; 4]> {
        if self.recent.is_empty() {
            return None;
        }
        Some(std::array::from_fn(|d| {
            let mut v: Vec<f64> = self.recent.iter().map(|e| e[d]).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        }))
    }

    /// Whether a frame of directional energies `e` ([`measure`]) is sharp enough against the
    /// frames before it (always, until three have been seen); `e` then joins the history.
    pub fn accept(&mut self, e: [f64; 4]) -> bool {
        let ok = self.recent.len() < 3
            || self.medians().is_some_and(|m| {
                let strongest = m.iter().copied().fold(0.0, f64::max);
                (0..4).all(|d| m[d] < 0.1 * strongest || e[d] >= BLUR_RATIO * m[d])
            });
        if self.recent.len() == WINDOW {
            self.recent.pop_front();
        }
        self.recent.push_back(e);
        ok
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;

    /// Horizontal motion blur: the mean of `len` pixels along each row (clamped).
    pub(crate) fn blur(img: &Gray, len: usize) -> Gray {
        Gray::from_fn(img.width(), img.height(), |x, y| {
            let r = img.row(y);
            let s: usize = (0..len).map(|k| r[(x + k).saturating_sub(len / 2).min(img.width() - 1)] as usize).sum();
            [(s / len) as u8]
        })
    }

    #[test]
    fn flat_is_zero_and_a_step_counts_in_the_directions_that_cross_it() {
        assert_eq!(measure(&Gray::from_fn(10, 10, |_, _| [77])), [0.0; 4]);
        assert_eq!(measure(&Gray::new(4, 9)), [0.0; 4]);
        // 8x6: samples at x = 2, 4 and y = 2 (y + 2 < 6 - 2 + 2). Columns x >= 5 are 100: the
        // sample at x = 4 sees the step going right (x + 2 = 6) and diagonally right-down;
        // the one at x = 2 sees it nowhere; nothing changes down a column.
        let g = Gray::from_fn(8, 6, |x, _| [if x < 5 { 0 } else { 100 }]);
        assert_eq!(measure(&g), [10000.0 / 2.0, 0.0, 10000.0 / 4.0, 0.0]);
        assert_eq!(score(&measure(&g)), (5000.0 + 2500.0) / 4.0);
    }

    #[test]
    fn motion_blur_falls_below_the_ratio_and_the_scene_does_not() {
        let scene = Scene::new(3, (320, 240), 2, &[(0.03, 12)]);
        let mut s = Sharpness::new();
        for i in 0..scene.offsets.len() {
            let f = scene.frame(i).to_gray();
            let blurred = i % 4 == 3;
            // Alternate the blur's direction: along x, then along y (the image turned).
            let img = match (blurred, i % 8 == 3) {
                (false, _) => f,
                (true, true) => blur(&f, 7),
                (true, false) => transpose(&blur(&transpose(&f), 7)),
            };
            assert_eq!(s.accept(measure(&img)), !blurred, "frame {i}");
        }
        // A scene textured along x only, with a faint pattern down the columns in every other
        // frame: down the columns is left out, so those faint changes reject nothing.
        let stripes = |k: usize| Gray::from_fn(64, 64, |x, y| [((x * 37) % 200 + (k % 2) * (y / 2 % 2)) as u8]);
        let mut s = Sharpness::new();
        assert!((0..8).all(|k| s.accept(measure(&stripes(k)))));
        assert!(measure(&stripes(0))[1] == 0.0 && measure(&stripes(1))[1] > 0.0);
    }

    fn transpose(g: &Gray) -> Gray {
        Gray::from_fn(g.height(), g.width(), |x, y| [g.row(x)[y]])
    }
}
