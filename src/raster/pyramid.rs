//! Gaussian pyramid: each level half the size of the one below, smoothed by the binomial
//! [1 3 3 1] / 8 filter of [`crate::kernels::PYR_TAPS`] (a small Gaussian, sigma 0.87) and
//! sampled at the pixel-centre positions of a resize by one half. A point `p` of level 0
//! lies at `(p + 0.5) / 2^k - 0.5` on level `k` ([`Pyramid::to_level`]).

use super::Raster;
use crate::kernels;

/// Levels 0 (the base) to `len() - 1`.
#[derive(Debug, Clone)]
pub struct Pyramid<const C: usize> {
    levels: Vec<Raster<C>>,
}

impl<const C: usize> Pyramid<C> {
    /// Builds up to `levels` levels (at least the base), stopping early at a 1x1 level.
    pub fn new(base: Raster<C>, levels: usize) -> Self {
        let mut p = Pyramid { levels: vec![base] };
        p.extend_to(levels);
        p
    }

    /// Adds levels up to `levels`, as [`Pyramid::new`] would have built them (for a caller
    /// that needs the coarse ones only sometimes).
    pub fn extend_to(&mut self, levels: usize) {
        while self.levels.len() < levels {
            let prev = self.levels.last().expect("base level");
            if prev.width() <= 1 && prev.height() <= 1 {
                break;
            }
            self.levels.push(pyr_down(prev));
        }
    }

    /// Number of levels.
    pub fn len(&self) -> usize {
        self.levels.len()
    }

    /// Always false: a pyramid has its base.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Level `k` (0 is the base).
    ///
    /// # Panics
    /// When `k >= len()`.
    pub fn level(&self, k: usize) -> &Raster<C> {
        &self.levels[k]
    }

    /// A level-0 coordinate on level `k` (x or y alike).
    pub fn to_level(p: f64, k: usize) -> f64 {
        (p + 0.5) / (1u64 << k) as f64 - 0.5
    }

    /// A level-`k` coordinate on level 0.
    pub fn from_level(p: f64, k: usize) -> f64 {
        (p + 0.5) * (1u64 << k) as f64 - 0.5
    }
}

/// One level down (size rounded up).
pub fn pyr_down<const C: usize>(img: &Raster<C>) -> Raster<C> {
    let (w, h) = kernels::pyr_down_size(img.width(), img.height());
    let mut out = Raster::new(w, h);
    kernels::pyr_down(img.as_slice(), img.width(), img.height(), C, out.as_mut_slice());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::{resize, Filter, Gray};

    #[test]
    fn extended_levels_are_the_ones_new_builds() {
        let img = Gray::from_fn(37, 21, |x, y| [((x * 7 + y * 13) % 251) as u8]);
        let mut p = Pyramid::new(img.clone(), 1);
        p.extend_to(4);
        let q = Pyramid::new(img, 4);
        assert_eq!(p.len(), 4);
        assert!((0..4).all(|k| p.level(k).as_slice() == q.level(k).as_slice()));
    }

    #[test]
    fn flat_stays_flat_and_sizes_round_up() {
        let p = Pyramid::new(Gray::from_fn(9, 4, |_, _| [200]), 10);
        let sizes: Vec<_> = (0..p.len()).map(|k| (p.level(k).width(), p.level(k).height())).collect();
        assert_eq!(sizes, [(9, 4), (5, 2), (3, 1), (2, 1), (1, 1)]);
        assert!((0..p.len()).all(|k| p.level(k).as_slice().iter().all(|&v| v == 200)));
    }

    #[test]
    fn level_matches_half_resize_on_a_ramp() {
        // On a linear ramp the symmetric filter reproduces the sample at 2x + 0.5, which is
        // where a resize by one half samples too (away from the clamped border).
        let img = Gray::from_fn(16, 2, |x, _| [(8 * x) as u8]);
        let down = pyr_down(&img);
        let half = resize(&img, 8, 1, Filter::Bilinear);
        assert_eq!(&down.row(0)[1..7], &half.as_slice()[1..7]);
        assert_eq!(Pyramid::<1>::to_level(Pyramid::<1>::from_level(3.0, 2), 2), 3.0);
    }
}
