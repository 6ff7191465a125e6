//! BRIEF-256 (Calonder et al. 2010) with ORB's smoothing: each of the 256 bits compares the
//! sums of two 5x5 boxes in a 31x31 patch, read from an image of box sums ([`BoxSums`]).
//! The test pattern is fixed: drawn once from a seeded ChaCha stream with integer arithmetic
//! only (a bell-shaped mean of three uniform offsets), so it is the same on every target.

use std::sync::OnceLock;

use glam::DVec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::kernels::{BriefPattern, BRIEF_BITS};
use crate::raster::Gray;

pub use crate::kernels::Descriptor;

/// Box half-width (5x5 boxes).
const BOX: i32 = crate::kernels::BOX5_RADIUS as i32;
/// Largest test offset (31x31 patch).
const REACH: i32 = 15;
/// Distance from a feature to the image border for its descriptor to fit.
pub const PATCH_RADIUS: usize = (REACH + BOX + 1) as usize;

/// Orientation bins of steered descriptors (11.25 degrees each).
pub const ANGLE_BINS: usize = 32;

type Pattern = [[(i32, i32); 2]; BRIEF_BITS];

/// Pairs of (dx, dy) offsets, one pair per bit, inside the disc of radius `REACH` (so every
/// rotation of the pattern stays inside the patch).
fn pattern() -> &'static Pattern {
    static PATTERN: OnceLock<Pattern> = OnceLock::new();
    PATTERN.get_or_init(|| {
        let mut rng = ChaCha8Rng::seed_from_u64(0xB81E_F256);
        let mut offset = || loop {
            let mut u = || rng.random_range(0..=2 * REACH as u32) as i32 - REACH;
            let p = ((u() + u() + u()) / 3, (u() + u() + u()) / 3);
            if p.0 * p.0 + p.1 * p.1 <= REACH * REACH {
                break p;
            }
        };
        std::array::from_fn(|_| loop {
            let pair = [offset(), offset()];
            if pair[0] != pair[1] {
                break pair;
            }
        })
    })
}

/// The pattern rotated to each orientation bin (offsets rounded to the nearest pixel, and
/// clamped to the disc, which rounding can leave by under a pixel).
fn steered() -> &'static [Pattern] {
    static STEERED: OnceLock<Vec<Pattern>> = OnceLock::new();
    STEERED.get_or_init(|| {
        (0..ANGLE_BINS)
            .map(|k| {
                let (sin, cos) = (std::f64::consts::TAU * k as f64 / ANGLE_BINS as f64).sin_cos();
                let rot = |(x, y): (i32, i32)| {
                    let (x, y) = (x as f64, y as f64);
                    let (rx, ry) = ((x * cos - y * sin).round(), (x * sin + y * cos).round());
                    (rx.clamp(-REACH as f64, REACH as f64) as i32, ry.clamp(-REACH as f64, REACH as f64) as i32)
                };
                pattern().map(|[a, b]| [rot(a), rot(b)])
            })
            .collect()
    })
}

/// Orientation bin of the patch at (x, y): the direction of its intensity centroid (Rosin;
/// as in ORB), over the disc of radius `REACH`.
fn orientation(img: &Gray, x: i32, y: i32) -> usize {
    // Half-width of the disc on each row (integer square root, no floats).
    let half = |dy: i32| (0..=REACH).rev().find(|u| u * u + dy * dy <= REACH * REACH).unwrap_or(0);
    // i32 is enough: |m| <= 15 * 255 * 709 pixels < 2.8e6.
    let (mut m10, mut m01) = (0i32, 0i32);
    for dy in -REACH..=REACH {
        let u = half(dy);
        let row = &img.row((y + dy) as usize)[(x - u) as usize..=(x + u) as usize];
        let (mut sum, mut moment) = (0i32, 0i32);
        for (dx, &v) in (-u..=u).zip(row) {
            sum += v as i32;
            moment += dx * v as i32;
        }
        m10 += moment;
        m01 += dy * sum;
    }
    let a = (m01 as f64).atan2(m10 as f64);
    ((a / std::f64::consts::TAU * ANGLE_BINS as f64).round() as i64).rem_euclid(ANGLE_BINS as i64) as usize
}

/// 5x5 box sums of an image, the smoothed image the tests compare; `sums[y * w + x]` is the
/// box centred at (x, y), 0 within 2 pixels of the border. Each descriptor bit is two loads
/// and a compare.
pub struct BoxSums {
    w: usize,
    sums: Vec<u16>,
}

impl BoxSums {
    /// The box sums of `img` ([`crate::kernels::box5`]).
    pub fn new(img: &Gray) -> Self {
        let mut sums = vec![0u16; img.width() * img.height()];
        crate::kernels::box5(img.as_slice(), img.width(), img.height(), &mut sums);
        BoxSums { w: img.width(), sums }
    }

    #[cfg(test)]
    fn at(&self, x: i32, y: i32) -> u16 {
        self.sums[y as usize * self.w + x as usize]
    }
}

/// Descriptors of features at `points` (rounded to the nearest pixel); `None` for a point
/// whose patch leaves the image. `oriented` steers each pattern to the patch's orientation
/// (rotation invariance, for camera roll; costs a moment sum per feature and some
/// distinctiveness).
pub fn describe(img: &Gray, boxes: &BoxSums, points: &[DVec2], oriented: bool) -> Vec<Option<Descriptor>> {
    let r = PATCH_RADIUS as f64 - 1.0;
    let (w, h) = (img.width() as f64, img.height() as f64);
    // Each pattern's offsets as signed row-major indices for this image width, computed once
    // per pattern used: a bit is then two loads and a compare ([`crate::kernels::brief_bits`]).
    let stride = boxes.w as isize;
    let to_index = |p: &Pattern| BriefPattern::new(p.map(|[a, b]| [a.1 as isize * stride + a.0 as isize, b.1 as isize * stride + b.0 as isize]));
    let plain = to_index(pattern());
    let mut steered_index: Vec<Option<BriefPattern>> = vec![None; if oriented { ANGLE_BINS } else { 0 }];
    points
        .iter()
        .map(|p| {
            let (x, y) = (p.x.round(), p.y.round());
            if !(x >= r && y >= r && x < w - r && y < h - r) {
                return None;
            }
            let (x, y) = (x as i32, y as i32);
            let offsets = if oriented {
                let bin = orientation(img, x, y);
                &*steered_index[bin].get_or_insert_with(|| to_index(&steered()[bin]))
            } else {
                &plain
            };
            Some(crate::kernels::brief_bits(&boxes.sums, y as usize * boxes.w + x as usize, offsets))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hamming(a: &Descriptor, b: &Descriptor) -> u32 {
        let mut d = [0];
        crate::kernels::hamming_many(a, std::slice::from_ref(b), &mut d);
        d[0]
    }

    #[test]
    fn descriptors_follow_the_texture() {
        let img = Gray::from_fn(80, 80, |x, y| [((x * 7 + y * 13) % 29 * 8) as u8]);
        let shifted = Gray::from_fn(80, 80, |x, y| [(((x + 3) * 7 + y * 13) % 29 * 8) as u8]);
        let (ia, ib) = (BoxSums::new(&img), BoxSums::new(&shifted));
        // Box sums against their definition.
        for (x, y) in [(2, 2), (40, 17), (77, 77)] {
            let want: u32 = (y - 2..=y + 2).flat_map(|v| (x - 2..=x + 2).map(move |u| (u, v))).map(|(u, v)| img.pixel(u, v)[0] as u32).sum();
            assert_eq!(ia.at(x as i32, y as i32) as u32, want, "box at ({x}, {y})");
        }
        let p = DVec2::new(40.0, 40.0);
        let a = describe(&img, &ia, &[p], false)[0].unwrap();
        let same = describe(&shifted, &ib, &[p - DVec2::new(3.0, 0.0)], false)[0].unwrap();
        let other = describe(&img, &ia, &[p + DVec2::new(5.0, 2.0)], false)[0].unwrap();
        assert_eq!(hamming(&a, &same), 0);
        assert!(hamming(&a, &other) > 40, "{}", hamming(&a, &other));
        assert!(describe(&img, &ia, &[DVec2::new(5.0, 40.0)], false)[0].is_none(), "patch leaves the image");
        assert!(steered().iter().flatten().flatten().all(|&(dx, dy)| dx.abs() <= REACH && dy.abs() <= REACH));
    }

    #[test]
    fn steered_descriptors_survive_a_quarter_turn() {
        // A blob pattern and the same rotated by 90 degrees about the centre.
        let f = |x: f64, y: f64| ((x * 0.31).sin() * (y * 0.17 + x * 0.05).cos() * 90.0 + (x * 0.07 - y * 0.11).sin() * 30.0 + 128.0) as u8;
        let img = Gray::from_fn(81, 81, |x, y| [f(x as f64 - 40.0, y as f64 - 40.0)]);
        let rot = Gray::from_fn(81, 81, |x, y| [f(y as f64 - 40.0, 40.0 - x as f64)]);
        let (ba, bb) = (BoxSums::new(&img), BoxSums::new(&rot));
        let c = [DVec2::new(40.0, 40.0)];
        let (a, b) = (describe(&img, &ba, &c, true)[0].unwrap(), describe(&rot, &bb, &c, true)[0].unwrap());
        let (ua, ub) = (describe(&img, &ba, &c, false)[0].unwrap(), describe(&rot, &bb, &c, false)[0].unwrap());
        assert!(hamming(&a, &b) < 40 && hamming(&ua, &ub) > 80, "steered {} plain {}", hamming(&a, &b), hamming(&ua, &ub));
    }
}
