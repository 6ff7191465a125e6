//! BRIEF-256 (Calonder et al. 2010) with ORB's smoothing: each of the 256 bits compares the
//! sums of two 5x5 boxes in a 31x31 patch, read from an integral image (so no blur pass).
//! The test pattern is fixed: drawn once from a seeded ChaCha stream with integer arithmetic
//! only (a bell-shaped mean of three uniform offsets), so it is the same on every target.

use std::sync::OnceLock;

use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::raster::Gray;

/// 256 bits.
pub type Descriptor = [u64; 4];

/// Box half-width (5x5 boxes).
const BOX: i32 = 2;
/// Largest test offset (31x31 patch).
const REACH: i32 = 15;
/// Distance from a feature to the image border for its descriptor to fit.
pub const PATCH_RADIUS: usize = (REACH + BOX + 1) as usize;

/// Pairs of (dx, dy) offsets, one pair per bit.
fn pattern() -> &'static [[(i32, i32); 2]; 256] {
    static PATTERN: OnceLock<[[(i32, i32); 2]; 256]> = OnceLock::new();
    PATTERN.get_or_init(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(0xB81E_F256);
        let mut offset = || {
            let mut u = || rng.random_range(0..=2 * REACH as u32) as i32 - REACH;
            (u() + u() + u()) / 3
        };
        std::array::from_fn(|_| loop {
            let pair = [(offset(), offset()), (offset(), offset())];
            if pair[0] != pair[1] {
                break pair;
            }
        })
    })
}

/// Summed-area table with a zero first row and column: `(w + 1) x (h + 1)` u32 (at most
/// 255 * w * h, so images up to 16.8 M pixels).
pub struct Integral {
    w: usize,
    sums: Vec<u32>,
}

impl Integral {
    /// The table of `img`.
    pub fn new(img: &Gray) -> Self {
        let (w, h) = (img.width(), img.height());
        let mut sums = vec![0u32; (w + 1) * (h + 1)];
        for y in 0..h {
            let mut run = 0u32;
            for x in 0..w {
                run += img.row(y)[x] as u32;
                sums[(y + 1) * (w + 1) + x + 1] = sums[y * (w + 1) + x + 1] + run;
            }
        }
        Integral { w, sums }
    }

    /// Sum of the 5x5 box centred at (x, y); the box must lie inside the image.
    fn box5(&self, x: i32, y: i32) -> u32 {
        let s = self.w + 1;
        let (x0, y0, x1, y1) = ((x - BOX) as usize, (y - BOX) as usize, (x + BOX + 1) as usize, (y + BOX + 1) as usize);
        self.sums[y1 * s + x1] + self.sums[y0 * s + x0] - self.sums[y0 * s + x1] - self.sums[y1 * s + x0]
    }
}

/// Descriptors of features at `points` (rounded to the nearest pixel); `None` for a point
/// whose patch leaves the image.
pub fn describe(img: &Gray, integral: &Integral, points: &[DVec2]) -> Vec<Option<Descriptor>> {
    let r = PATCH_RADIUS as f64 - 1.0;
    let (w, h) = (img.width() as f64, img.height() as f64);
    points
        .iter()
        .map(|p| {
            let (x, y) = (p.x.round(), p.y.round());
            if !(x >= r && y >= r && x < w - r && y < h - r) {
                return None;
            }
            let (x, y) = (x as i32, y as i32);
            let mut d = [0u64; 4];
            for (i, [a, b]) in pattern().iter().enumerate() {
                if integral.box5(x + a.0, y + a.1) < integral.box5(x + b.0, y + b.1) {
                    d[i / 64] |= 1 << (i % 64);
                }
            }
            Some(d)
        })
        .collect()
}

/// Bits that differ (NEON: `vcnt.8` and pairwise adds).
pub fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
    a.iter().zip(b).map(|(x, y)| (x ^ y).count_ones()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptors_follow_the_texture() {
        let img = Gray::from_fn(80, 80, |x, y| [((x * 7 + y * 13) % 29 * 8) as u8]);
        let shifted = Gray::from_fn(80, 80, |x, y| [(((x + 3) * 7 + y * 13) % 29 * 8) as u8]);
        let (ia, ib) = (Integral::new(&img), Integral::new(&shifted));
        let p = DVec2::new(40.0, 40.0);
        let a = describe(&img, &ia, &[p])[0].unwrap();
        let same = describe(&shifted, &ib, &[p - DVec2::new(3.0, 0.0)])[0].unwrap();
        let other = describe(&img, &ia, &[p + DVec2::new(5.0, 2.0)])[0].unwrap();
        assert_eq!(hamming(&a, &same), 0);
        assert!(hamming(&a, &other) > 40, "{}", hamming(&a, &other));
        assert!(describe(&img, &ia, &[DVec2::new(5.0, 40.0)])[0].is_none(), "patch leaves the image");
        assert!(pattern().iter().flatten().all(|&(dx, dy)| dx.abs() <= REACH && dy.abs() <= REACH));
    }
}
