//! Composing at the detail resolution: the blend upsampled (Catmull-Rom), a matte that says
//! where the picture is in focus, and `detail * m + blend * (1 - m)`.
//!
//! Two mattes:
//! - [`MatteKind::Stack`] (default) reads the frames themselves: on the focal plane the
//!   aligned frames agree with each other and with the detail, off it parallax makes them
//!   disagree. Each reference pixel's deviation across frames
//!   ([`crate::aperture::Blend::deviation`]) is compared with the local variance of the
//!   reference around it, so a textured in-focus pixel (small deviation next to a large
//!   variance) and an off-plane one (a deviation as large as the variance: the texture moved)
//!   are told apart whatever the contrast. That evidence is smoothed along the detail image's
//!   edges by a guided filter (He, Sun and Tang 2013) solved at frame resolution and applied
//!   at the detail's (the "fast guided filter", He and Sun 2015), so the matte's edges are the
//!   detail image's edges.
//! - [`MatteKind::Seed`], the original system's: a detail pixel is in focus when some blend
//!   pixel of its 3x3 neighbourhood matches it within a threshold in every channel; then a
//!   Gaussian blur (three box passes).

use serde::Serialize;

use crate::aperture::Parallax;
use crate::kernels;
use crate::raster::{luma, resize, resize_rows, Filter, Gray, Rgb};

/// Which matte.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MatteKind {
    /// The original system's colour-difference test.
    Seed,
    /// Consistency across the aligned frames, smoothed along the detail's edges.
    Stack,
}

/// Matte settings (both kinds; each reads its own).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Matte {
    /// Which matte.
    pub kind: MatteKind,
    /// `stack`: deviation / local variance at or below which a pixel is fully in focus. A
    /// texture whose frames disagree by shifts of RMS `s` frame pixels reads about `s^2 / 2`
    /// (the 5x5 window's variance of position is 2 px^2): 0.35 is in focus to about 0.85 px,
    /// the default out-of-focus ratio 0.7 out from about 1.2 px.
    pub in_focus_ratio: f32,
    /// `stack`: ratio at or above which it is fully out of focus.
    pub out_of_focus_ratio: f32,
    /// `stack`: variance added to the local variance (grey levels squared): a floor for the
    /// 8-bit quantization, so flat areas are not judged by rounding alone. (Where the frames'
    /// noise exceeds the texture, a flat in-focus area takes the blend: it is flat, and the
    /// blend is the less noisy of the two there.)
    pub noise_variance: f32,
    /// `stack`: guided-filter radius, frame pixels.
    pub radius: usize,
    /// `stack`: guided-filter regulariser (guide in 0..1 units squared): edges of lower
    /// contrast than its square root are smoothed over.
    pub eps: f32,
    /// `seed`: largest colour difference of an in-focus pixel, per channel.
    pub threshold: u8,
    /// `seed`: radius of each of the three box passes of the blur, detail pixels.
    pub blur_radius: usize,
}

impl Default for Matte {
    fn default() -> Self {
        Matte { kind: MatteKind::Stack, in_focus_ratio: 0.35, out_of_focus_ratio: 0.7, noise_variance: 1.0, radius: 2, eps: 4e-3, threshold: 12, blur_radius: 2 }
    }
}

/// Window radius (frame pixels) of the `stack` statistics: 5x5.
const STACK_RADIUS: usize = 2;

/// Per-pixel mean over a `(2r + 1)^2` window clamped at the borders (separable running sums).
pub(crate) fn box_mean(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
    let pass = |src: &[f32], len: usize, stride: usize, lines: usize, step: usize| {
        let mut out = vec![0f32; src.len()];
        for l in 0..lines {
            let at = |i: usize| src[l * step + i * stride];
            let mut sum: f64 = (0..=r.min(len - 1)).map(at).map(f64::from).sum();
            for i in 0..len {
                let (lo, hi) = (i.saturating_sub(r), (i + r).min(len - 1));
                out[l * step + i * stride] = (sum / (hi - lo + 1) as f64) as f32;
                if i + r + 1 < len {
                    sum += at(i + r + 1) as f64;
                }
                if i >= r {
                    sum -= at(i - r) as f64;
                }
            }
        }
        out
    };
    if w == 0 || h == 0 {
        return Vec::new();
    }
    let rows = pass(src, w, 1, h, w);
    pass(&rows, h, w, w, 1)
}

fn to_unit(g: &Gray) -> Vec<f32> {
    g.as_slice().iter().map(|&v| v as f32 / 255.0).collect()
}

/// The `stack` evidence at frame resolution: 1 in focus, 0 out, from each reference pixel's
/// deviation across frames against the reference's local variance.
pub fn stack_evidence(reference: &Gray, deviation: &[f32], m: &Matte) -> Vec<f32> {
    let (w, h) = (reference.width(), reference.height());
    let g: Vec<f32> = reference.as_slice().iter().map(|&v| v as f32).collect();
    let g2: Vec<f32> = g.iter().map(|v| v * v).collect();
    let (mean, mean2) = (box_mean(&g, w, h, STACK_RADIUS), box_mean(&g2, w, h, STACK_RADIUS));
    let variance: Vec<f32> = mean.iter().zip(&mean2).map(|(&mu, &mu2)| (mu2 - mu * mu).max(0.0)).collect();
    // Both averaged over the same window again: one pixel's deviation is noisy (an in-focus
    // pixel's interpolation error depends on its sub-pixel phase in each frame).
    let (deviation, variance) = (box_mean(deviation, w, h, STACK_RADIUS), box_mean(&variance, w, h, STACK_RADIUS));
    let span = m.out_of_focus_ratio - m.in_focus_ratio;
    deviation
        .iter()
        .zip(&variance)
        .map(|(&s, &v)| ((m.out_of_focus_ratio - s / (v + m.noise_variance)) / span).clamp(0.0, 1.0))
        .collect()
}

/// The `stack` matte inside the focus regions: `evidence` raised to 1 over each box (frame
/// pixels `[x0, x1) x [y0, y1)`) except where the sweep found a textured surface more than
/// `margin` (parallax scale) outside the box's own depths (the 5th to 95th percentile of its
/// textured pixels), falling to the frames' evidence `margin` further. The user picked the
/// region as the subject: a subject with depth of its own (grass, a face) stays as sharp as
/// the detail through its depth, though the aperture blurs it a little; a far background seen
/// within the region still blurs.
pub fn region_evidence(evidence: &mut [f32], parallax: &Parallax, boxes: &[(usize, usize, usize, usize)], margin: f64) {
    let w = parallax.width;
    for &b @ (x0, y0, x1, y1) in boxes {
        let [lo, hi] = parallax.quantiles(b, &[0.05, 0.95])[..] else { unreachable!("two quantiles") };
        for y in y0..y1.min(parallax.height) {
            let row = y * w + x0.min(x1).min(w)..y * w + x1.min(w);
            for ((e, &a), &textured) in evidence[row.clone()].iter_mut().zip(&parallax.scale[row.clone()]).zip(&parallax.textured[row]) {
                let a = a as f64;
                let off = if textured { (lo - a).max(a - hi) - margin } else { 0.0 };
                *e = e.max((1.0 - off.max(0.0) / margin).clamp(0.0, 1.0) as f32);
            }
        }
    }
}

/// Where the guided filter's output is stretched from (0.2..0.8 becomes 0..1): the soft
/// edge keeps its place, confident pixels become exact (in focus, the composite is the detail
/// itself).
const STRETCH: (f32, f32) = (0.2, 0.6);

/// The `stack` matte at the detail resolution: `evidence` (frame resolution) smoothed by a
/// guided filter with the reference as guide, its linear coefficients upsampled bilinearly
/// and applied to the detail's grey, then stretched so that confident pixels are exactly 0 or 255.
///
/// The coefficients are upsampled along x once per frame row (two rows are kept), so each
/// detail row is a contiguous blend of two rows and one multiply-add on the grey.
pub fn guided_matte(evidence: &[f32], reference: &Gray, detail: &Rgb, m: &Matte) -> Gray {
    let (w, h) = (reference.width(), reference.height());
    let (a, b) = {
        let i = to_unit(reference);
        let mean = |v: &[f32]| box_mean(v, w, h, m.radius);
        let (mi, mp) = (mean(&i), mean(evidence));
        let mii = mean(&i.iter().map(|v| v * v).collect::<Vec<_>>());
        let mip = mean(&i.iter().zip(evidence).map(|(a, b)| a * b).collect::<Vec<_>>());
        let a: Vec<f32> = (0..w * h).map(|k| (mip[k] - mi[k] * mp[k]) / (mii[k] - mi[k] * mi[k] + m.eps)).collect();
        let b: Vec<f32> = (0..w * h).map(|k| mp[k] - a[k] * mi[k]).collect();
        (mean(&a), mean(&b))
    };
    // Fold the guide's 1/255 and the stretch into the coefficients: the output is then
    // `a' * grey + b'` in 0..255 directly.
    let (lo, span) = STRETCH;
    let a: Vec<f32> = a.iter().map(|v| v / span).collect();
    let b: Vec<f32> = b.iter().map(|v| (v - lo) * 255.0 / span).collect();
    let (dw, dh) = (detail.width(), detail.height());
    // Bilinear positions of detail pixels in the frame grid (pixel centres, DESIGN.md).
    let axis = |n: usize, to: usize| -> Vec<(usize, usize, f32)> {
        (0..to)
            .map(|d| {
                let s = ((d as f32 + 0.5) * n as f32 / to as f32 - 0.5).clamp(0.0, (n - 1) as f32);
                let k = (s.floor() as usize).min(n.saturating_sub(2));
                (k, (k + 1).min(n - 1), s - k as f32)
            })
            .collect()
    };
    let (xs, ys) = (axis(w, dw), axis(h, dh));
    let along_x = |r: usize, out: &mut (usize, Vec<f32>, Vec<f32>)| {
        let (ra, rb) = (&a[r * w..(r + 1) * w], &b[r * w..(r + 1) * w]);
        for ((oa, ob), &(x0, x1, fx)) in out.1.iter_mut().zip(out.2.iter_mut()).zip(&xs) {
            *oa = ra[x0] + (ra[x1] - ra[x0]) * fx;
            *ob = rb[x0] + (rb[x1] - rb[x0]) * fx;
        }
        out.0 = r;
    };
    let mut rows = [(usize::MAX, vec![0f32; dw], vec![0f32; dw]), (usize::MAX, vec![0f32; dw], vec![0f32; dw])];
    let mut out = Gray::new(dw, dh);
    let mut grey = vec![0f32; dw];
    for (y, &(y0, y1, fy)) in ys.iter().enumerate() {
        if rows[0].0 != y0 {
            if rows[1].0 == y0 {
                rows.swap(0, 1);
            } else {
                along_x(y0, &mut rows[0]);
            }
        }
        if rows[1].0 != y1 {
            along_x(y1, &mut rows[1]);
        }
        for (g, p) in grey.iter_mut().zip(detail.row(y).chunks_exact(3)) {
            *g = luma(p[0], p[1], p[2]) as f32;
        }
        let [(_, a0, b0), (_, a1, b1)] = &rows;
        for (((((o, &g), &a0), &a1), &b0), &b1) in out.row_mut(y).iter_mut().zip(&grey).zip(a0).zip(a1).zip(b0).zip(b1) {
            let v = (a0 + (a1 - a0) * fy) * g + b0 + (b1 - b0) * fy;
            *o = (v.clamp(0.0, 255.0) + 0.5) as u8;
        }
    }
    out
}

/// The filter that enlarges the blend to the detail's size.
const ENLARGE: Filter = Filter::Bicubic;

/// The blend enlarged to `width x height`, as [`composite`] uses it.
pub fn enlarge(blend: &Rgb, width: usize, height: usize) -> Rgb {
    resize(blend, width, height, ENLARGE)
}

/// The `seed` matte: 255 where some pixel of `blend`'s 3x3 neighbourhood (the blend
/// enlarged to the detail's size) matches `detail` within `threshold` in every channel, then
/// blurred.
pub fn seed_matte(detail: &Rgb, blend: &Rgb, m: &Matte) -> Gray {
    let (w, h) = (detail.width(), detail.height());
    let t = m.threshold;
    let hard: Vec<f32> = (0..w * h)
        .map(|k| {
            let (x, y) = (k % w, k / w);
            let d = detail.pixel(x, y);
            let near = (y.saturating_sub(1)..(y + 2).min(h)).any(|v| (x.saturating_sub(1)..(x + 2).min(w)).any(|u| blend.pixel(u, v).iter().zip(&d).all(|(a, b)| a.abs_diff(*b) <= t)));
            if near { 1.0 } else { 0.0 }
        })
        .collect();
    let blurred = (0..3).fold(hard, |v, _| box_mean(&v, w, h, m.blur_radius));
    Gray::from_vec(w, h, blurred.iter().map(|v| (v * 255.0).round() as u8).collect()).expect("matte has the detail's size")
}

/// `detail * m + blend * (1 - m)` in place. A blend of another size (the frames') is
/// brought to the detail's ([`enlarge`]'s filter) a row at a time, each row composited as it comes, so no
/// detail-sized blend is held (15 MB at 5 megapixels); one of the detail's size is used as
/// it is.
///
/// # Panics
/// When the matte's size is not the detail's.
pub fn composite(detail: &mut Rgb, blend: &Rgb, matte: &Gray) {
    let (w, h) = (detail.width(), detail.height());
    assert_eq!((w, h), (matte.width(), matte.height()), "matte size");
    if (blend.width(), blend.height()) == (w, h) {
        for y in 0..h {
            kernels::composite(detail.row_mut(y), blend.row(y), matte.row(y));
        }
    } else {
        resize_rows(blend, w, h, ENLARGE, |y, row| kernels::composite(detail.row_mut(y), row, matte.row(y)));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_mean_is_a_clamped_window_mean() {
        let v: Vec<f32> = (0..12).map(|i| i as f32).collect();
        let m = box_mean(&v, 4, 3, 1);
        // Corner (0,0): mean of 0, 1, 4, 5.
        assert!((m[0] - 2.5).abs() < 1e-6);
        // Centre (1,1): mean of 0..=2, 4..=6, 8..=10.
        assert!((m[5] - 5.0).abs() < 1e-6);
        assert_eq!(box_mean(&[3.0], 1, 1, 5), vec![3.0]);
    }

    #[test]
    fn stack_evidence_separates_agreeing_from_moving_texture() {
        let reference = Gray::from_fn(16, 16, |x, y| [if (x / 2 + y / 2) % 2 == 0 { 40 } else { 200 }]);
        let m = Matte::default();
        // Texture with variance 6400: a deviation of 100 agrees, one of 6400 moved.
        let calm = stack_evidence(&reference, &vec![100.0; 256], &m);
        let moved = stack_evidence(&reference, &vec![6400.0; 256], &m);
        assert!(calm.iter().all(|&v| v == 1.0) && moved.iter().all(|&v| v == 0.0));
    }

    #[test]
    fn region_evidence_keeps_the_regions_depths_in_focus() {
        // A 12x6 picture; the box [2, 10) x [1, 5) shows a subject over scales 0.9..1.1, one
        // far pixel (0.2) and one untextured pixel; the margin is 0.05.
        let (w, h) = (12, 6);
        let mut scale: Vec<f32> = (0..w * h).map(|i| 0.9 + 0.2 * (i % 7) as f32 / 6.0).collect();
        let mut textured = vec![true; w * h];
        let (far, flat) = (2 * w + 4, 3 * w + 6);
        scale[far] = 0.2;
        textured[flat] = false;
        scale[flat] = 3.0;
        let parallax = Parallax { width: w, height: h, scale, textured };
        let mut evidence = vec![0.25f32; w * h];
        evidence[far - 1] = 0.0;
        region_evidence(&mut evidence, &parallax, &[(2, 1, 10, 5)], 0.05);
        for (i, &e) in evidence.iter().enumerate() {
            let inside = (2..10).contains(&(i % w)) && (1..5).contains(&(i / w));
            let want = if inside && i != far { 1.0 } else { 0.25 };
            assert_eq!(e, want, "pixel {i}");
        }
        // A surface the margin past the depths is still in focus, twice the margin past it is
        // at the frames' evidence, between them half way.
        let edge = |a: f32| {
            let p = Parallax { scale: parallax.scale.iter().enumerate().map(|(i, &s)| if i == far { a } else { s }).collect(), ..parallax.clone() };
            let mut e = vec![0f32; w * h];
            region_evidence(&mut e, &p, &[(2, 1, 10, 5)], 0.05);
            e[far]
        };
        assert!((edge(1.1 + 0.075) - 0.5).abs() < 1e-3 && edge(1.1 + 0.05) == 1.0 && edge(1.1 + 0.1) == 0.0, "{} {} {}", edge(1.175), edge(1.15), edge(1.2));
    }

    #[test]
    fn guided_matte_follows_detail_edges() {
        // Evidence says "left half in focus" at frame resolution; the detail's edge sits at
        // x = 13 of 32 detail pixels (not on the frame grid): the matte cuts there.
        let small = Gray::from_fn(16, 8, |x, _| [if x < 6 { 50 } else { 200 }]);
        let detail = Rgb::from_fn(32, 16, |x, _| [if x < 13 { 50 } else { 200 }; 3]);
        let evidence: Vec<f32> = (0..128).map(|k| if k % 16 < 6 { 1.0 } else { 0.0 }).collect();
        let m = guided_matte(&evidence, &small, &detail, &Matte::default());
        for y in 0..16 {
            assert!(m.row(y)[..12].iter().all(|&v| v == 255) && m.row(y)[14..].iter().all(|&v| v == 0), "{:?}", m.row(y));
        }
    }

    #[test]
    fn seed_matte_marks_matching_pixels() {
        let detail = Rgb::from_fn(20, 10, |x, _| [(x * 10) as u8; 3]);
        let blend = Rgb::from_fn(20, 10, |x, _| if x < 10 { [(x * 10) as u8; 3] } else { [0; 3] });
        let m = seed_matte(&detail, &blend, &Matte { kind: MatteKind::Seed, ..Matte::default() });
        assert_eq!(m.pixel(2, 5)[0], 255);
        assert_eq!(m.pixel(17, 5)[0], 0);
    }

    #[test]
    fn composite_streams_the_enlargement_exactly() {
        // Row by row from a frame-sized blend, or from the blend enlarged whole: the same
        // image, the same as the kernel's composite of the enlarged rows.
        let detail = Rgb::from_fn(37, 23, |x, y| [(x * 7) as u8, (y * 11) as u8, ((x ^ y) * 5) as u8]);
        let blend = Rgb::from_fn(9, 6, |x, y| [(x * 29) as u8, (y * 41) as u8, ((x + y) * 13) as u8]);
        let matte = Gray::from_fn(37, 23, |x, y| [((x * 13 + y * 5) % 256) as u8]);
        let enlarged = enlarge(&blend, 37, 23);
        let (mut streamed, mut whole, mut want) = (detail.clone(), detail.clone(), detail.clone());
        composite(&mut streamed, &blend, &matte);
        composite(&mut whole, &enlarged, &matte);
        for y in 0..23 {
            kernels::scalar::composite(want.row_mut(y), enlarged.row(y), matte.row(y));
        }
        assert_eq!(streamed.as_slice(), want.as_slice());
        assert_eq!(whole.as_slice(), want.as_slice());
    }
}
