//! A synthetic capture with exact ground truth: textured fronto-parallel planes at a few
//! depths, a detail camera at the origin and frame cameras translated on rings (as SPOTS
//! takes them), all pinhole, looking down +Z. [`Scene::surface`] is a single slanted or
//! curved low-texture surface instead, for the models beyond a shift.
//!
//! A frame camera at offset `t` sees a point of plane depth `Z` shifted by `f t / Z` pixels,
//! so the map from frame pixels to detail pixels for plane `k` is exactly
//! `x_d = s x_f + (s - 1) / 2 + f_d t_x / Z_k` (and the same in y), `s` the detail/frame
//! size ratio: the pixel-centre convention of DESIGN.md. [`Scene::frame_to_detail`] gives
//! that matrix and [`Scene::aperture_position`] its translation part. On a surface of varying
//! depth each detail pixel has its own correspondence ([`Scene::frame_point`]): a slanted plane
//! maps by an exact affine map (a translating camera keeps the plane homography's last row),
//! a curved one by none.
//!
//! Textures are sums of sinusoids below the frames' Nyquist limit (a falling spectrum), and each pixel averages
//! 3x3 samples over its area (plane edges are the only sharp features), so images at both
//! resolutions are faithful samplings of one continuous scene. Values come from `sin`, so
//! they may differ by one grey level between platforms' libm; the maps are exact.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::raster::Rgb;

/// A plane of the scene.
#[derive(Debug, Clone)]
pub struct ScenePlane {
    /// Distance from the camera plane (world units), at world `X = Y = 0`.
    pub depth: f64,
    /// Extent at that depth, `[x0, y0, x1, y1]` in world units; `None` fills the view.
    pub rect: Option<[f64; 4]>,
    /// Mean colour.
    base: [f64; 3],
    /// Colour the pattern modulates.
    tint: [f64; 3],
    /// Pattern waves: frequency x, y (cycles per world unit), phase, amplitude.
    waves: Vec<[f64; 4]>,
    /// The depth's slope in world X and Y, and its curvature in X: the surface is
    /// `Z = depth + slope . (X, Y) + bend X^2` (all 0: fronto-parallel).
    slope: [f64; 2],
    bend: f64,
}

impl ScenePlane {
    /// Where the ray from `t` (on the camera plane) along `(dx, dy, 1)` meets the surface,
    /// if it does ahead of the camera: the depth of the point. The surface equation at
    /// `t + s (dx, dy)` is a quadratic `A s^2 + B s + C = 0` in `s`; the near root in the form
    /// that stays exact as `A` goes to 0 (a plane: `s = C / -B`, and `depth` itself when flat).
    fn meet(&self, t: [f64; 2], dx: f64, dy: f64) -> Option<f64> {
        let ([a, b], c) = (self.slope, self.bend);
        let qa = c * dx * dx;
        let qb = 2.0 * c * t[0] * dx + a * dx + b * dy - 1.0;
        let qc = self.depth + a * t[0] + b * t[1] + c * t[0] * t[0];
        let disc = qb * qb - 4.0 * qa * qc;
        let s = 2.0 * qc / (-qb + disc.max(0.0).sqrt());
        (disc >= 0.0 && s.is_finite() && s > 0.0).then_some(s)
    }

    fn colour(&self, x: f64, y: f64) -> [f64; 3] {
        self.tinted(self.waves.iter().map(|w| w[3] * (std::f64::consts::TAU * (w[0] * x + w[1] * y) + w[2]).sin()).sum())
    }

    /// The colour where the waves sum to `p`.
    fn tinted(&self, p: f64) -> [f64; 3] {
        [0, 1, 2].map(|c| self.base[c] + self.tint[c] * p)
    }

    fn contains(&self, x: f64, y: f64) -> bool {
        self.rect.is_none_or(|[x0, y0, x1, y1]| x >= x0 && x < x1 && y >= y0 && y < y1)
    }
}

/// `n` pattern waves up to `kmax` cycles per world unit: frequencies log-uniform from 1/50 of
/// it, amplitudes falling as 1/sqrt(f) (a natural-image-like spectrum, so every pyramid level
/// keeps some texture) and summing to `amp`.
fn waves(rng: &mut ChaCha8Rng, kmax: f64, n: usize, amp: f64) -> Vec<[f64; 4]> {
    let mut waves: Vec<[f64; 4]> = (0..n)
        .map(|_| {
            let k = kmax * (0.02f64.ln() * rng.random::<f64>()).exp();
            let a = std::f64::consts::TAU * rng.random::<f64>();
            [k * a.cos(), k * a.sin(), std::f64::consts::TAU * rng.random::<f64>(), (kmax / k).sqrt()]
        })
        .collect();
    let total: f64 = waves.iter().map(|w| w[3]).sum();
    waves.iter_mut().for_each(|w| w[3] *= amp / total);
    waves
}

/// A surface of [`Scene::surface`]: `Z = depth + slope . (X, Y) + bend X^2` (world units).
#[derive(Debug, Clone, Copy)]
pub struct Surface {
    /// Depth at `X = Y = 0`.
    pub depth: f64,
    /// The depth's slope in X and Y.
    pub slope: [f64; 2],
    /// Its curvature in X.
    pub bend: f64,
}

/// The scene, its cameras and the truth.
#[derive(Debug, Clone)]
pub struct Scene {
    /// Planes, front (smallest depth) first.
    pub planes: Vec<ScenePlane>,
    /// Detail image size.
    pub detail_size: (usize, usize),
    /// Detail focal length in pixels.
    pub focal: f64,
    /// Detail size / frame size (an integer, so both sizes are whole).
    pub scale: usize,
    /// Camera offset of each frame (world units), ring by ring.
    pub offsets: Vec<[f64; 2]>,
}

impl Scene {
    /// The standard scene: 800x600 detail, 400x300 frames on three rings (8, 12 and 16
    /// frames), a textured background at depth 10, a textured box at 5 and a nearly flat
    /// plaster-like panel at 2.5 (few corners: the low-texture case).
    pub fn standard(seed: u64) -> Scene {
        Scene::new(seed, (800, 600), 2, &[(0.02, 8), (0.04, 12), (0.06, 16)])
    }

    /// A scene with the standard planes, the given detail size and scale, and rings of
    /// `(radius, frame count)`.
    pub fn new(seed: u64, detail_size: (usize, usize), scale: usize, rings: &[(f64, usize)]) -> Scene {
        assert!(scale >= 1 && detail_size.0.is_multiple_of(scale) && detail_size.1.is_multiple_of(scale), "detail size must be a multiple of scale");
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let focal = detail_size.0 as f64;
        let frame_focal = focal / scale as f64;
        // The finest texture: 0.3 cycles per frame pixel at the plane's depth.
        let mut plane = |depth: f64, rect, base, tint, n: usize, amp: f64| {
            ScenePlane { depth, rect, base, tint, waves: waves(&mut rng, 0.3 * frame_focal / depth, n, amp), slope: [0.0; 2], bend: 0.0 }
        };
        let planes = vec![
            plane(2.5, Some([-0.9, -0.2, -0.3, 0.55]), [205.0, 195.0, 180.0], [0.6, 0.6, 0.6], 12, 18.0),
            plane(5.0, Some([0.1, -1.2, 1.6, 0.9]), [90.0, 140.0, 110.0], [1.0, 0.9, 0.7], 8, 140.0),
            plane(10.0, None, [120.0, 110.0, 140.0], [0.8, 0.9, 1.0], 10, 180.0),
        ];
        let offsets = rings
            .iter()
            .flat_map(|&(r, n)| (0..n).map(move |k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                [r * a.cos(), r * a.sin()]
            }))
            .collect();
        Scene { planes, detail_size, focal, scale, offsets }
    }

    /// One low-texture surface filling the view, seen by frames on `rings` as in
    /// [`Scene::new`]; its texture as fine as the frames resolve where it is nearest.
    pub fn surface(seed: u64, detail_size: (usize, usize), scale: usize, rings: &[(f64, usize)], shape: Surface) -> Scene {
        let mut scene = Scene::new(seed, detail_size, scale, rings);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EED);
        let Surface { depth, slope, bend } = shape;
        let flat = ScenePlane { depth, rect: None, base: [180.0, 170.0, 155.0], tint: [0.7, 0.7, 0.7], waves: Vec::new(), slope, bend };
        // Its nearest point the detail camera sees, on a 9x9 grid of rays over the view.
        let (hx, hy) = (detail_size.0 as f64 / 2.0 / scene.focal, detail_size.1 as f64 / 2.0 / scene.focal);
        let near = (0..81).filter_map(|i| flat.meet([0.0; 2], hx * ((i % 9) as f64 / 4.0 - 1.0), hy * ((i / 9) as f64 / 4.0 - 1.0))).fold(depth, f64::min);
        let waves = waves(&mut rng, 0.3 * scene.focal / scale as f64 / near, 14, 30.0);
        scene.planes = vec![ScenePlane { waves, ..flat }];
        scene
    }

    /// Where frame `i` sees the point detail pixel `(x, y)` (its centre) shows, in frame
    /// pixels: the ray through it meets the front-most surface, and frame `i`'s camera
    /// projects that point (what the frame sees there may be a nearer surface: regions from
    /// [`Scene::plane_region`] have none).
    pub fn frame_point(&self, i: usize, x: f64, y: f64) -> [f64; 2] {
        let (w, h) = self.detail_size;
        let (dx, dy) = ((x - (w as f64 - 1.0) / 2.0) / self.focal, (y - (h as f64 - 1.0) / 2.0) / self.focal);
        let z = self.planes[self.hit([0.0; 2], dx, dy)].meet([0.0; 2], dx, dy).expect("the detail camera sees the surface it hits");
        let (fw, fh) = self.frame_size();
        let ff = self.focal / self.scale as f64;
        let t = self.offsets[i];
        [ff * (z * dx - t[0]) / z + (fw as f64 - 1.0) / 2.0, ff * (z * dy - t[1]) / z + (fh as f64 - 1.0) / 2.0]
    }

    /// Frame size.
    pub fn frame_size(&self) -> (usize, usize) {
        (self.detail_size.0 / self.scale, self.detail_size.1 / self.scale)
    }

    /// Renders the detail image (camera at the origin).
    pub fn detail(&self) -> Rgb {
        self.draw([0.0, 0.0], self.detail_size, self.focal, true)
    }

    /// Renders frame `i`.
    pub fn frame(&self, i: usize) -> Rgb {
        self.draw(self.offsets[i], self.frame_size(), self.focal / self.scale as f64, true)
    }

    /// The exact map (3x3, row-major) from frame `i`'s pixels to detail pixels on plane `k`.
    pub fn frame_to_detail(&self, i: usize, k: usize) -> [f64; 9] {
        let s = self.scale as f64;
        let [dx, dy] = self.aperture_position(i, k);
        let c = (s - 1.0) / 2.0;
        [s, 0.0, c + dx, 0.0, s, c + dy, 0.0, 0.0, 1.0]
    }

    /// Frame `i`'s aperture position for plane `k`: the parallax `f t / Z` in detail pixels.
    pub fn aperture_position(&self, i: usize, k: usize) -> [f64; 2] {
        let z = self.planes[k].depth;
        self.offsets[i].map(|t| self.focal * t / z)
    }

    /// A `w x h` rectangle `[x, y, w, h]` of detail pixels where plane `k` is seen alone, with
    /// a margin of the largest parallax of any frame, so no frame sees another plane there
    /// either (first such place in raster order, on an 8-pixel grid); `None` if there is none.
    pub fn plane_region(&self, k: usize, w: usize, h: usize) -> Option<[usize; 4]> {
        let margin = (0..self.offsets.len())
            .map(|i| self.aperture_position(i, 0).iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max)
            .ceil() as usize
            + 2;
        let labels = self.detail_labels();
        let (dw, dh) = self.detail_size;
        let (bw, bh) = (w + 2 * margin, h + 2 * margin);
        let alone = |x0: usize, y0: usize| (y0..y0 + bh).all(|y| labels[y * dw + x0..y * dw + x0 + bw].iter().all(|&l| l as usize == k));
        (0..dh.checked_sub(bh)? + 1)
            .step_by(8)
            .flat_map(|y| (0..=dw - bw.min(dw)).step_by(8).map(move |x| (x, y)))
            .find(|&(x, y)| x + bw <= dw && alone(x, y))
            .map(|(x, y)| [x + margin, y + margin, w, h])
    }

    /// Which plane each detail pixel's centre sees (row-major, one byte per pixel).
    pub fn detail_labels(&self) -> Vec<u8> {
        self.labels([0.0, 0.0], self.detail_size, self.focal)
    }

    /// Which plane each pixel centre of frame `i` sees.
    pub fn frame_labels(&self, i: usize) -> Vec<u8> {
        self.labels(self.offsets[i], self.frame_size(), self.focal / self.scale as f64)
    }

    fn labels(&self, t: [f64; 2], (w, h): (usize, usize), focal: f64) -> Vec<u8> {
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        (0..w * h).map(|i| self.hit(t, ((i % w) as f64 - cx) / focal, ((i / w) as f64 - cy) / focal) as u8).collect()
    }

    /// Index of the front-most plane the ray from `t` along (dx, dy, 1) meets (the last one,
    /// the background, where it meets no other).
    fn hit(&self, t: [f64; 2], dx: f64, dy: f64) -> usize {
        let last = self.planes.len() - 1;
        let within = |k: usize| self.planes[k].meet(t, dx, dy).filter(|&s| self.planes[k].contains(t[0] + s * dx, t[1] + s * dy));
        (0..last).filter_map(|k| within(k).map(|s| (s, k))).min_by(|a, b| a.0.total_cmp(&b.0)).map_or(last, |(_, k)| k)
    }

    /// The image camera `t` sees, each pixel the mean of 3x3 samples; with `tables`, the
    /// fronto-parallel planes' waves from [`Flat`] tables, else every sample traced alone.
    fn draw(&self, t: [f64; 2], (w, h): (usize, usize), focal: f64, tables: bool) -> Rgb {
        const N: usize = 3; // samples per axis within a pixel
        // The ray slope of each sample column and row.
        let slopes = |n: usize, c: f64| -> Vec<f64> { (0..n * N).map(|u| ((u / N) as f64 + ((u % N) as f64 + 0.5) / N as f64 - 0.5 - c) / focal).collect() };
        let (sx, sy) = (slopes(w, (w as f64 - 1.0) / 2.0), slopes(h, (h as f64 - 1.0) / 2.0));
        let flat: Vec<Option<Flat>> = self.planes.iter().map(|p| tables.then(|| Flat::new(p, t, &sx, &sy)).flatten()).collect();
        let all_flat: Option<Vec<&Flat>> = flat.iter().map(Option::as_ref).collect();
        let last = self.planes.len() - 1;
        Rgb::from_fn(w, h, |x, y| {
            let mut acc = [0.0; 3];
            for (v, &dy) in sy.iter().enumerate().skip(y * N).take(N) {
                for (u, &dx) in sx.iter().enumerate().skip(x * N).take(N) {
                    let k = match &all_flat {
                        // As `hit`: the nearest front plane that covers the sample.
                        Some(f) => (0..last).filter(|&k| f[k].covers(u, v)).min_by(|&a, &b| self.planes[a].depth.total_cmp(&self.planes[b].depth)).unwrap_or(last),
                        None => self.hit(t, dx, dy),
                    };
                    let p = &self.planes[k];
                    let c = match &flat[k] {
                        Some(f) => f.colour(p, u, v),
                        None => {
                            let s = p.meet(t, dx, dy).unwrap_or(p.depth);
                            p.colour(t[0] + s * dx, t[1] + s * dy)
                        }
                    };
                    acc.iter_mut().zip(c).for_each(|(a, v)| *a += v);
                }
            }
            acc.map(|v| (v / (N * N) as f64).round().clamp(0.0, 255.0) as u8)
        })
    }
}

/// A fronto-parallel plane's waves at one camera's sample columns and rows. There a ray
/// meets the plane at its depth, so world X depends on the column alone and Y on the row,
/// and each wave `sin(a X + b Y + c)` is `sin(a X) cos(b Y + c) + cos(a X) sin(b Y + c)`:
/// a few products a sample instead of a `sin` a wave (drawing the standard scene's 37 images
/// took seconds on the host and minutes under qemu-arm).
struct Flat {
    /// Per column, then per wave: `sin` and `cos` of the X part.
    cols: Vec<(f64, f64)>,
    /// Per row, then per wave: of the Y part and the phase.
    rows: Vec<(f64, f64)>,
    /// Whether each column, and each row, is within the plane's extent.
    within: (Vec<bool>, Vec<bool>),
}

impl Flat {
    /// The tables of `p` for camera `t` at sample slopes `sx`, `sy`; `None` unless `p` is
    /// fronto-parallel and ahead of the camera (the rest are traced sample by sample).
    fn new(p: &ScenePlane, t: [f64; 2], sx: &[f64], sy: &[f64]) -> Option<Flat> {
        (p.slope == [0.0; 2] && p.bend == 0.0 && p.depth > 0.0).then(|| {
            let tau = std::f64::consts::TAU;
            let table = |s: &[f64], t: f64, f: &dyn Fn(&[f64; 4], f64) -> f64| s.iter().flat_map(|&d| p.waves.iter().map(move |w| f(w, t + p.depth * d).sin_cos())).collect();
            let [x0, y0, x1, y1] = p.rect.unwrap_or([f64::NEG_INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::INFINITY]);
            let within = |s: &[f64], t: f64, lo: f64, hi: f64| s.iter().map(|&d| (lo..hi).contains(&(t + p.depth * d))).collect();
            Flat {
                cols: table(sx, t[0], &|w, x| tau * w[0] * x),
                rows: table(sy, t[1], &|w, y| tau * w[1] * y + w[2]),
                within: (within(sx, t[0], x0, x1), within(sy, t[1], y0, y1)),
            }
        })
    }

    /// [`ScenePlane::contains`] at sample column `u` and row `v`.
    fn covers(&self, u: usize, v: usize) -> bool {
        self.within.0[u] && self.within.1[v]
    }

    /// [`ScenePlane::colour`] at sample column `u` and row `v`.
    fn colour(&self, p: &ScenePlane, u: usize, v: usize) -> [f64; 3] {
        let n = p.waves.len();
        let (cols, rows) = (&self.cols[u * n..(u + 1) * n], &self.rows[v * n..(v + 1) * n]);
        p.tinted(p.waves.iter().zip(cols.iter().zip(rows)).map(|(w, (a, b))| w[3] * (a.0 * b.1 + a.1 * b.0)).sum())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean |frame - detail| on background pixels, the detail area-downsampled to frame
    /// size and shifted by `shift` frame pixels in x.
    fn background_error(scene: &Scene, i: usize, shift: usize) -> f64 {
        let (detail, labels, frame) = (scene.detail(), scene.detail_labels(), scene.frame(i));
        let frame_labels = scene.frame_labels(i);
        let (fw, fh) = scene.frame_size();
        let small = crate::raster::resize(&detail, fw, fh, crate::raster::Filter::Area);
        let (w, h) = scene.detail_size;
        let background = |u: usize, v: usize| {
            (v.saturating_sub(4)..(v + 5).min(h)).all(|b| (u.saturating_sub(4)..(u + 5).min(w)).all(|a| labels[b * w + a] == 2))
        };
        let (mut sum, mut n) = (0.0, 0);
        for y in 0..fh {
            for x in 0..fw - shift {
                if frame_labels[y * fw + x] == 2 && background(2 * (x + shift), 2 * y) {
                    let d = frame.pixel(x, y).into_iter().zip(small.pixel(x + shift, y)).map(|(a, b)| a.abs_diff(b) as f64);
                    sum += d.sum::<f64>() / 3.0;
                    n += 1;
                }
            }
        }
        assert!(n > 300, "{n} background samples");
        sum / n as f64
    }

    #[test]
    fn the_flat_planes_tables_draw_what_tracing_each_sample_does() {
        let scene = Scene::new(11, (120, 90), 3, &[(0.1, 3)]);
        for t in [[0.0; 2], scene.offsets[1]] {
            let (size, focal) = if t == [0.0; 2] { (scene.detail_size, scene.focal) } else { (scene.frame_size(), scene.focal / 3.0) };
            let (fast, traced) = (scene.draw(t, size, focal, true), scene.draw(t, size, focal, false));
            // Only a sum's rounding differs: at most a grey level, and rarely.
            let off: Vec<u8> = fast.as_slice().iter().zip(traced.as_slice()).map(|(a, b)| a.abs_diff(*b)).filter(|&d| d > 0).collect();
            assert!(off.len() * 1000 <= fast.as_slice().len() && off.iter().all(|&d| d == 1), "{} of {} values differ, by up to {:?}", off.len(), fast.as_slice().len(), off.iter().max());
        }
    }

    #[test]
    fn frames_are_the_detail_moved_by_the_plane_map() {
        // Frame 0 sits at t = (0.25, 0): the background (depth 10) moves by f t / Z = 4 detail
        // pixels, 2 frame pixels. With that shift frame and detail agree up to sampling; one
        // pixel off, they do not.
        let scene = Scene::new(7, (160, 120), 2, &[(0.25, 4)]);
        let m = scene.frame_to_detail(0, 2);
        assert_eq!(m, [2.0, 0.0, 4.5, 0.0, 2.0, 0.5, 0.0, 0.0, 1.0]);
        let right = background_error(&scene, 0, 2);
        let wrong = background_error(&scene, 0, 1);
        assert!(right < 2.0 && wrong > 3.0 * right, "true shift {right}, one pixel off {wrong}");
    }

    /// Mean |frame - detail| over a grid of detail pixels, the frame sampled bilinearly at
    /// `frame_point` moved by `off` frame pixels in x.
    fn surface_error(scene: &Scene, i: usize, off: f64) -> f64 {
        let (detail, frame) = (scene.detail().to_gray(), scene.frame(i).to_gray());
        let at = |x: f64, y: f64| {
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (fx, fy) = (x - x0 as f64, y - y0 as f64);
            let p = |a, b| frame.pixel(a, b)[0] as f64;
            (p(x0, y0) * (1.0 - fx) + p(x0 + 1, y0) * fx) * (1.0 - fy) + (p(x0, y0 + 1) * (1.0 - fx) + p(x0 + 1, y0 + 1) * fx) * fy
        };
        let pts: Vec<(usize, usize)> = (40..200).step_by(6).flat_map(|y| (40..280).step_by(6).map(move |x| (x, y))).collect();
        let sum: f64 = pts.iter().map(|&(x, y)| {
            let [u, v] = scene.frame_point(i, x as f64, y as f64);
            (at(u + off, v) - detail.pixel(x, y)[0] as f64).abs()
        }).sum();
        sum / pts.len() as f64
    }

    #[test]
    fn a_slanted_plane_maps_affinely_a_curved_one_does_not_and_frames_show_both_where_it_says() {
        let slant = Scene::surface(3, (320, 240), 2, &[(0.15, 4)], Surface { depth: 4.0, slope: [0.5, 0.3], bend: 0.0 });
        let curve = Scene::surface(3, (320, 240), 2, &[(0.15, 4)], Surface { depth: 4.0, slope: [0.0; 2], bend: 0.25 });
        // An affine map has no second differences; the largest over a grid, frame pixels.
        let bend = |s: &Scene| {
            let p = |x: f64, y: f64| glam::DVec2::from_array(s.frame_point(1, x, y));
            let mut worst = 0f64;
            for y in (40..200).step_by(20) {
                for x in (40..280).step_by(20) {
                    let (x, y) = (x as f64, y as f64);
                    let dxx = p(x + 20.0, y) - 2.0 * p(x, y) + p(x - 20.0, y);
                    let dxy = p(x + 20.0, y + 20.0) - p(x + 20.0, y) - p(x, y + 20.0) + p(x, y);
                    worst = worst.max(dxx.length()).max(dxy.length());
                }
            }
            worst
        };
        assert!(bend(&slant) < 1e-9, "slanted: {}", bend(&slant));
        assert!(bend(&curve) > 1e-3, "curved: {}", bend(&curve));
        for s in [&slant, &curve] {
            let (right, wrong) = (surface_error(s, 1, 0.0), surface_error(s, 1, 1.0));
            assert!(right < 1.5 && wrong > 2.0 * right, "where it says {right}, a pixel off {wrong}");
        }
    }
}
