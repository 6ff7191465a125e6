//! The NCC translation search that gives [`super::align`] its start when no feature fit does.

use glam::{DMat3, DVec2, DVec3};

use super::level_matrix;
use crate::raster::Pyramid;

/// Exhaustive search for the shift of `region` (reference level-0 pixels, `[x0, y0, x1, y1]`)
/// that best matches the frame, on pyramid level `level`, over +-`radius` pixels of that level
/// around `init`'s shift, by normalised cross-correlation. The start for [`super::align`] when no
/// feature fit is there to give one: Lucas-Kanade only converges from within about a pixel of
/// the answer at its coarsest level, and a low-texture region's coarse levels carry little.
/// Returns `init` with its translation replaced (level-0 pixels), the best correlation, and
/// the best correlation more than 2 pixels (of that level) away from it: a runner-up close to
/// the best means the region's texture repeats or is too weak to say where it is.
pub fn search_translation(template: &Pyramid<1>, image: &Pyramid<1>, region: [f64; 4], init: DMat3, level: usize, radius: i32) -> (DMat3, f64, f64) {
    let l = level.min(template.len() - 1).min(image.len() - 1);
    let (t, img) = (template.level(l), image.level(l));
    let lm = level_matrix(l);
    let a = lm * DVec3::new(region[0], region[1], 1.0);
    let b = lm * DVec3::new(region[2], region[3], 1.0);
    let (x0, y0) = (a.x.ceil().max(0.0) as usize, a.y.ceil().max(0.0) as usize);
    let (x1, y1) = ((b.x.floor() as usize).min(t.width() - 1), (b.y.floor() as usize).min(t.height() - 1));
    let tv: Vec<(i64, i64, f64)> = (y0..=y1).flat_map(|y| (x0..=x1).map(move |x| (x as i64, y as i64, t.row(y)[x] as f64))).collect();
    let base = lm * init * lm.inverse() * DVec3::new((x0 + x1) as f64 / 2.0, (y0 + y1) as f64 / 2.0, 1.0);
    let centre_shift = (base.x / base.z - (x0 + x1) as f64 / 2.0, base.y / base.z - (y0 + y1) as f64 / 2.0);
    let (sx, sy) = (centre_shift.0.round() as i64, centre_shift.1.round() as i64);
    let (w, h) = (img.width() as i64, img.height() as i64);
    let mut scores = Vec::new();
    for dy in -radius as i64..=radius as i64 {
        for dx in -radius as i64..=radius as i64 {
            let (ox, oy) = (sx + dx, sy + dy);
            let (mut n, mut st, mut si, mut stt, mut sii, mut sti) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
            for &(x, y, v) in &tv {
                let (u, w2) = (x + ox, y + oy);
                if u < 0 || w2 < 0 || u >= w || w2 >= h {
                    continue;
                }
                let iv = img.as_slice()[(w2 * w + u) as usize] as f64;
                n += 1.0;
                st += v;
                si += iv;
                stt += v * v;
                sii += iv * iv;
                sti += v * iv;
            }
            if n < tv.len() as f64 * 0.5 {
                continue;
            }
            let cov = sti - st * si / n;
            let den = ((stt - st * st / n) * (sii - si * si / n)).sqrt();
            let ncc = if den > 0.0 { cov / den } else { 0.0 };
            scores.push((ncc, ox, oy));
        }
    }
    let best = scores.iter().copied().fold((f64::NEG_INFINITY, sx, sy), |b, s| if s.0 > b.0 { s } else { b });
    let second = scores.iter().filter(|s| (s.1 - best.1).abs() > 2 || (s.2 - best.2).abs() > 2).map(|s| s.0).fold(f64::NEG_INFINITY, f64::max);
    let scale = (1u64 << l) as f64;
    let shift = DVec2::new(best.1 as f64, best.2 as f64) * scale;
    // Replace the shift of the region's centre, keeping the rest of `init`.
    let c0 = DVec2::new((region[0] + region[2]) / 2.0, (region[1] + region[3]) / 2.0);
    let now = init * c0.extend(1.0);
    let delta = c0 + shift - DVec2::new(now.x / now.z, now.y / now.z);
    (DMat3::from_translation(delta) * init, best.0, second)
}
