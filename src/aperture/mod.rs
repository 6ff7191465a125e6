//! Blending frames into the synthetic aperture. For now the plain, unregistered average
//! (what a lens would give if it were focused on the plane the session's frames already
//! agree on, such as the rectified chess light field's reference plane).

use crate::raster::Rgb;

/// Streams frames into per-pixel sums; holds one u32 per channel sample, never the frames.
#[derive(Debug, Clone)]
pub struct Average {
    width: usize,
    height: usize,
    sums: Vec<u32>,
    count: u32,
}

impl Average {
    /// An empty average of `width x height` frames.
    pub fn new(width: usize, height: usize) -> Self {
        Average { width, height, sums: vec![0; width * height * 3], count: 0 }
    }

    /// Adds a frame.
    ///
    /// # Panics
    /// When the frame's size differs from the average's, or after 2^24 frames (the u32 sums
    /// hold 255 * 2^24 at most).
    pub fn add(&mut self, frame: &Rgb) {
        assert_eq!((frame.width(), frame.height()), (self.width, self.height), "frame size");
        assert!(self.count < 1 << 24, "too many frames for u32 sums");
        for (s, &v) in self.sums.iter_mut().zip(frame.as_slice()) {
            *s += v as u32;
        }
        self.count += 1;
    }

    /// Frames added so far.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// The mean, rounded half up; `None` before the first frame.
    pub fn mean(&self) -> Option<Rgb> {
        let n = self.count;
        if n == 0 {
            return None;
        }
        let data = self.sums.iter().map(|&s| ((s + n / 2) / n) as u8).collect();
        Some(Rgb::from_vec(self.width, self.height, data).expect("sums have the frame's size"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_rounds_half_up() {
        let mut a = Average::new(2, 1);
        assert!(a.mean().is_none());
        a.add(&Rgb::from_fn(2, 1, |x, _| [x as u8, 10, 255]));
        a.add(&Rgb::from_fn(2, 1, |_, _| [1, 11, 255]));
        assert_eq!(a.mean().unwrap().as_slice(), &[1, 11, 255, 1, 11, 255]);
        assert_eq!(a.count(), 2);
    }
}
