//! Resizing with the pixel-centre convention of DESIGN.md: a factor `s = src / dst` maps
//! output `x` to source `(x + 0.5) * s - 0.5`, so the image edges line up (as OpenCV and PIL).
//!
//! Filters become per-axis tap tables ([`Taps`], Q14 weights, computed in f64 and rounded
//! half away from zero, the rounding residue put on the largest weight so every output's
//! weights sum to exactly 1.0); the fixed-point kernel then runs in two passes. The f64 steps
//! are plain IEEE arithmetic (no fused multiply-add), so the tables, and hence the images,
//! are the same on every target.

use super::Raster;
use crate::kernels::{self, Taps, WEIGHT_BITS};

/// How output pixels are made from source pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum Filter {
    /// Linear interpolation between the two nearest source pixels (borders replicated).
    /// Cheap; aliases when shrinking by more than 2.
    Bilinear,
    /// Each output is the mean of the source area it covers (pixel areas weighted by
    /// overlap), like OpenCV's `INTER_AREA`: the right filter for shrinking. Enlarging gives
    /// sharp-edged pixel replication with blended seams.
    Area,
    /// Catmull-Rom cubic (Keys' kernel with a = -1/2, borders replicated): interpolates like
    /// bilinear but keeps edges and fine texture sharper, with a slight overshoot (clamped).
    /// The filter for enlarging, such as the blend to the detail resolution.
    Bicubic,
}

/// Resizes `img` to `width x height`.
///
/// ```
/// use painted_aperture::raster::{resize, Filter, Gray};
/// // Halving samples the source at 2x + 0.5: between pixels 0 and 1, 2 and 3.
/// let ramp = Gray::from_fn(4, 1, |x, _| [x as u8 * 10]);
/// assert_eq!(resize(&ramp, 2, 1, Filter::Bilinear).as_slice(), &[5, 25]);
/// ```
///
/// # Panics
/// When `img` is empty but the target is not (there is nothing to sample).
pub fn resize<const C: usize>(img: &Raster<C>, width: usize, height: usize, filter: Filter) -> Raster<C> {
    let mut out = Raster::new(width, height);
    kernels::resample(img.as_slice(), &taps(filter, img.width(), width), &taps(filter, img.height(), height), C, out.as_mut_slice());
    out
}

/// [`resize`] a row at a time: `each(y, row)` takes output row `y` (interleaved channels),
/// top to bottom, and no output image is made.
///
/// # Panics
/// As [`resize`].
pub fn resize_rows<const C: usize>(img: &Raster<C>, width: usize, height: usize, filter: Filter, mut each: impl FnMut(usize, &[u8])) {
    kernels::resample_rows(img.as_slice(), &taps(filter, img.width(), width), &taps(filter, img.height(), height), C, &mut each);
}

/// The tap table that resamples `src_len` samples to `dst_len` with `filter`.
///
/// # Panics
/// When `src_len` is 0 and `dst_len` is not.
pub fn taps(filter: Filter, src_len: usize, dst_len: usize) -> Taps {
    assert!(src_len > 0 || dst_len == 0, "cannot resample an empty axis to {dst_len}");
    let scale = src_len as f64 / dst_len.max(1) as f64;
    let windows: Vec<(usize, Vec<f64>)> = (0..dst_len)
        .map(|i| match filter {
            Filter::Bilinear => bilinear(i, scale, src_len),
            Filter::Area => area(i, scale, src_len),
            Filter::Bicubic => bicubic(i, scale, src_len),
        })
        .collect();
    quantize(windows, src_len)
}

fn bilinear(i: usize, scale: f64, src_len: usize) -> (usize, Vec<f64>) {
    if src_len == 1 {
        return (0, vec![1.0]);
    }
    let sx = ((i as f64 + 0.5) * scale - 0.5).clamp(0.0, (src_len - 1) as f64);
    let start = (sx.floor() as usize).min(src_len - 2);
    let f = sx - start as f64;
    (start, vec![1.0 - f, f])
}

/// Keys' cubic with a = -1/2 at distance `d` (Keys 1981, eq. 15).
fn keys(d: f64) -> f64 {
    let d = d.abs();
    if d < 1.0 {
        (1.5 * d - 2.5) * d * d + 1.0
    } else if d < 2.0 {
        ((-0.5 * d + 2.5) * d - 4.0) * d + 2.0
    } else {
        0.0
    }
}

fn bicubic(i: usize, scale: f64, src_len: usize) -> (usize, Vec<f64>) {
    // Four taps around the sample point; taps past a border fold onto the edge pixel.
    let sx = ((i as f64 + 0.5) * scale - 0.5).clamp(0.0, (src_len - 1) as f64);
    let base = sx.floor() as i64 - 1;
    let mut w = vec![0.0; src_len.min(4)];
    let start = base.clamp(0, (src_len - w.len()) as i64);
    for k in 0..4 {
        let j = (base + k).clamp(0, src_len as i64 - 1);
        w[(j - start) as usize] += keys(sx - (base + k) as f64);
    }
    (start as usize, w)
}

fn area(i: usize, scale: f64, src_len: usize) -> (usize, Vec<f64>) {
    // Output i covers source edges [a, b); source pixel j covers [j, j + 1).
    let a = i as f64 * scale;
    let b = ((i + 1) as f64 * scale).min(src_len as f64);
    let start = (a.floor() as usize).min(src_len - 1);
    let end = (b.ceil() as usize).clamp(start + 1, src_len);
    let w = (start..end).map(|j| ((j + 1) as f64).min(b) - (j as f64).max(a)).map(|o| o.max(0.0) / scale).collect();
    (start, w)
}

/// Q14 weights, windows padded to one common length that stays inside the source. The
/// rounding residue goes to the largest weight.
fn quantize(windows: Vec<(usize, Vec<f64>)>, src_len: usize) -> Taps {
    let one = 1i64 << WEIGHT_BITS;
    let n = windows.iter().map(|(_, w)| w.len()).max().unwrap_or(1).min(src_len.max(1));
    let mut starts = Vec::with_capacity(windows.len());
    let mut weights = Vec::with_capacity(windows.len() * n);
    for (start, w) in windows {
        let sum: f64 = w.iter().sum();
        let mut q: Vec<i64> = w.iter().map(|&v| (v / sum * one as f64).round() as i64).collect();
        let big = (0..q.len()).fold(0, |b, k| if q[k] > q[b] { k } else { b });
        q[big] += one - q.iter().sum::<i64>();
        // Slide the window left where it would run past the source end.
        let s = start.min(src_len - n);
        let mut row = vec![0i16; n];
        for (k, v) in q.into_iter().enumerate() {
            row[start + k - s] = v as i16;
        }
        starts.push(s as u32);
        weights.extend_from_slice(&row);
    }
    Taps::new(starts, weights, n, src_len)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::raster::{Gray, Rgb};

    #[test]
    fn same_size_is_identity() {
        let img = Rgb::from_fn(7, 5, |x, y| [(x * 30) as u8, (y * 40) as u8, (x * y) as u8]);
        for f in [Filter::Bilinear, Filter::Area, Filter::Bicubic] {
            assert_eq!(resize(&img, 7, 5, f), img, "{f:?}");
        }
    }

    #[test]
    fn pixel_centres_line_up() {
        // A ramp v = 10x: halving with the pixel-centre convention samples x = 2i + 0.5.
        let img = Gray::from_fn(8, 1, |x, _| [(10 * x) as u8]);
        let half = resize(&img, 4, 1, Filter::Bilinear);
        assert_eq!(half.as_slice(), &[5, 25, 45, 65]);
        assert_eq!(resize(&img, 4, 1, Filter::Area), half);
        // Doubling: output 0 sits at -0.25 (clamped to 0), output 1 at 0.25.
        let double = resize(&img, 16, 1, Filter::Bilinear);
        assert_eq!(&double.as_slice()[..4], &[0, 3, 8, 13]);
    }

    #[test]
    fn area_averages_blocks() {
        let img = Gray::from_fn(6, 3, |x, y| [(x + 6 * y) as u8 * 10]);
        // 3x shrink: each output is the mean of a 3x3 block.
        let out = resize(&img, 2, 1, Filter::Area);
        assert_eq!(out.as_slice(), &[70, 100]);
        // Non-integer factor: 3 -> 2 gives weights 2/3, 1/3 and 1/3, 2/3.
        let out = resize(&Gray::from_fn(3, 1, |x, _| [x as u8 * 90]), 2, 1, Filter::Area);
        assert_eq!(out.as_slice(), &[30, 150]);
    }

    #[test]
    fn bicubic_is_exact_on_ramps_and_clamps_overshoot() {
        // Catmull-Rom reproduces quadratics; on a ramp it is exact away from the borders.
        let ramp = Gray::from_fn(16, 1, |x, _| [(12 * x) as u8]);
        let up = resize(&ramp, 64, 1, Filter::Bicubic);
        for (i, &v) in up.as_slice().iter().enumerate().skip(8).take(48) {
            let want = 12.0 * ((i as f64 + 0.5) / 4.0 - 0.5);
            assert!((v as f64 - want).abs() <= 0.5, "{i}: {v} vs {want}");
        }
        // A step overshoots by about 7%: clamped at 0 and 255, never wrapped.
        let step = Gray::from_fn(8, 1, |x, _| [if x < 4 { 0 } else { 255 }]);
        let up = resize(&step, 32, 1, Filter::Bicubic);
        assert_eq!(&up.as_slice()[..12], &[0; 12]);
        assert_eq!(&up.as_slice()[20..], &[255; 12]);
        assert!(up.as_slice().windows(2).all(|p| p[0] <= p[1]), "{:?}", up.as_slice());
    }

    #[test]
    fn one_pixel_sources_and_targets() {
        let img = Gray::from_fn(1, 1, |_, _| [77]);
        assert_eq!(resize(&img, 3, 2, Filter::Bilinear).as_slice(), &[77; 6]);
        assert_eq!(resize(&img, 3, 2, Filter::Area).as_slice(), &[77; 6]);
        assert_eq!(resize(&img, 3, 2, Filter::Bicubic).as_slice(), &[77; 6]);
        let wide = Gray::from_fn(5, 1, |x, _| [x as u8 * 50]);
        assert_eq!(resize(&wide, 1, 1, Filter::Area).as_slice(), &[100]);
        assert!(resize(&wide, 0, 0, Filter::Area).is_empty());
    }
}
