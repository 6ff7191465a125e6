//! Aperture weights: which frames take part in the blend, and how much each counts.
//!
//! A frame's aperture position (DESIGN.md) is where its viewpoint sits in the synthetic lens,
//! measured as the parallax of the focal plane in detail pixels; the detail image's viewpoint
//! is the centre. The blur a blend gives an off-plane point is the distribution of those
//! positions scaled by the point's depth, so the frames' weights are the aperture's shape.
//!
//! Each frame stands for the part of the aperture nearer to it than to any other frame (its
//! Voronoi cell), so its weight is the integral of the shape over that cell: unevenly spaced
//! frames (STREAM waves the camera in circles, dwelling at the turns) still give an even
//! aperture, and a frame alone in a sparse part counts for the area it covers. The integral
//! is a sum over a fixed grid of sample points: no randomness, the same weights everywhere.

use std::path::{Path, PathBuf};

use crate::raster::{io as rio, Gray, RasterError};

/// Sample points per side of the grid the cells are integrated on (128^2 = 16384 points:
/// weights good to about 1/16384 of the aperture).
const GRID: usize = 128;

/// The aperture's shape (bokeh), on the unit square `[-1, 1]^2` (x right, y down).
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A round aperture.
    Disc,
    /// A regular hexagon with corners left and right, inscribed in the unit circle.
    Hexagon,
    /// A five-pointed star, one point up, inner radius 0.4 of the outer.
    Star,
    /// A mask drawn by the user: grey 0 (closed) to 255 (open), a transparent pixel closed;
    /// its longer side spans the square, centred (a shape keeps its proportions).
    Mask(Gray),
}

/// Why the aperture has no frame in it, or its shape could not be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ApertureError {
    /// Not a shape name nor an image file.
    #[error("bokeh {name:?}: not disc, hexagon, star or a mask image ({})", rio::READABLE)]
    UnknownShape {
        /// What was given.
        name: String,
    },
    /// The mask image could not be read.
    #[error("bokeh mask: {0}")]
    Mask(#[source] RasterError),
    /// The mask is black everywhere.
    #[error("bokeh mask {path}: no open (non-black, non-transparent) pixel")]
    ClosedMask {
        /// The mask file.
        path: PathBuf,
    },
    /// No registered frame lies inside the aperture.
    #[error("no registered frame inside the aperture{} ({registered} registered{}){}", .radius.map_or(String::new(), |r| format!(" radius {} px", number_text(r))), .nearest.map_or(String::new(), |d| format!(", the nearest {} px from the centre", number_text(d))), if .radius.is_some() { ": use a larger --aperture" } else { "" })]
    Empty {
        /// Frames registered.
        registered: usize,
        /// The radius asked for.
        radius: Option<f64>,
        /// The distance of the registered frame nearest the centre, detail pixels.
        nearest: Option<f64>,
    },
    /// The aperture radius is not a positive number.
    #[error("--aperture {}: the radius must be a number of pixels above 0{}", number_text(*.0), if *.0 == f64::INFINITY { " and finite (the number given is too large for one)" } else { "" })]
    Radius(f64),
}

/// A number for people: at most three decimals, and powers of ten for the very small or
/// large (`--aperture 1e-300` is not printed with 300 digits).
pub fn number_text(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-3..1e9).contains(&v.abs()) {
        return format!("{v:.2e}");
    }
    let s = format!("{v:.3}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_owned() } else { s }
}

/// The names of the built-in shapes.
const NAMED: [&str; 3] = ["disc", "hexagon", "star"];

impl Shape {
    /// The mask file `name` asks for, when it is not a built-in shape's name (an input the
    /// outputs must not overwrite).
    pub fn mask_file(name: &str) -> Option<&Path> {
        (!NAMED.contains(&name)).then(|| Path::new(name))
    }

    /// A shape by name (`disc`, `hexagon`, `star`) or a mask image file (`.png`, `.jpg`).
    pub fn parse(name: &str) -> Result<Shape, ApertureError> {
        match name {
            "disc" => Ok(Shape::Disc),
            "hexagon" => Ok(Shape::Hexagon),
            "star" => Ok(Shape::Star),
            _ if rio::readable(Path::new(name)) => {
                let path = Path::new(name);
                let mask = rio::load_coverage(path).map_err(ApertureError::Mask)?;
                if mask.as_slice().iter().all(|&v| v == 0) {
                    return Err(ApertureError::ClosedMask { path: path.to_owned() });
                }
                Ok(Shape::Mask(mask))
            }
            _ => Err(ApertureError::UnknownShape { name: name.to_owned() }),
        }
    }

    /// The shape's name for reports (`mask` for a user's image).
    pub fn name(&self) -> &'static str {
        match self {
            Shape::Disc => "disc",
            Shape::Hexagon => "hexagon",
            Shape::Star => "star",
            Shape::Mask(_) => "mask",
        }
    }

    /// Openness at `(u, v)` of the unit square, 0 to 1.
    pub fn openness(&self, u: f64, v: f64) -> f64 {
        let open = |inside: bool| if inside { 1.0 } else { 0.0 };
        match self {
            Shape::Disc => open(u * u + v * v <= 1.0),
            // Inscribed in the unit circle, corners at angles 0, 60, ...: |v| <= sqrt(3)/2 and
            // the two slanted edges.
            Shape::Hexagon => {
                let (u, v) = (u.abs(), v.abs());
                open(v <= 3f64.sqrt() / 2.0 && 3f64.sqrt() * u + v <= 3f64.sqrt())
            }
            Shape::Star => open(in_star(u, v)),
            Shape::Mask(m) => {
                // The square is the longer side's; the shorter is centred in it, closed
                // beyond.
                let side = m.width().max(m.height()) as f64;
                let at = |c: f64, n: usize| {
                    let p = ((c + 1.0) / 2.0 * side - (side - n as f64) / 2.0).floor();
                    (0.0..n as f64).contains(&p).then_some(p as usize)
                };
                match (at(u, m.width()), at(v, m.height())) {
                    (Some(px), Some(py)) => m.pixel(px, py)[0] as f64 / 255.0,
                    _ => 0.0,
                }
            }
        }
    }
}

/// Point in the five-pointed star (even-odd rule over its ten corners).
fn in_star(u: f64, v: f64) -> bool {
    let corner = |k: usize| {
        let r = if k.is_multiple_of(2) { 1.0 } else { 0.4 };
        // Point 0 straight up (y down, so -1).
        let a = std::f64::consts::PI * k as f64 / 5.0 - std::f64::consts::FRAC_PI_2;
        (r * a.cos(), r * a.sin())
    };
    let mut inside = false;
    for k in 0..10 {
        let ((x0, y0), (x1, y1)) = (corner(k), corner((k + 1) % 10));
        if (y0 > v) != (y1 > v) && u < x0 + (v - y0) / (y1 - y0) * (x1 - x0) {
            inside = !inside;
        }
    }
    inside
}

/// The aperture a render asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct Aperture {
    /// Keep frames within this radius of the centre (detail pixels of focal-plane parallax);
    /// `None` keeps every registered frame.
    pub radius: Option<f64>,
    /// Its shape.
    pub shape: Shape,
}

impl Default for Aperture {
    fn default() -> Self {
        Aperture { radius: None, shape: Shape::Disc }
    }
}

/// The weights of one blend.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// Each frame's share of the aperture (0 for frames left out); they sum to 1.
    pub share: Vec<f64>,
    /// Radius of the aperture the shape was stretched over, detail pixels.
    pub extent: f64,
}

impl Aperture {
    /// Weights for frames at `positions` (`None`: not registered).
    pub fn weights(&self, positions: &[Option<[f64; 2]>]) -> Result<Weights, ApertureError> {
        if let Some(r) = self.radius {
            if !(r > 0.0 && r.is_finite()) {
                return Err(ApertureError::Radius(r));
            }
        }
        let registered = positions.iter().flatten().count();
        let nearest = positions.iter().flatten().map(|p| p[0].hypot(p[1])).min_by(f64::total_cmp);
        let kept: Vec<(usize, [f64; 2])> = positions
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.map(|p| (i, p)))
            .filter(|(_, p)| self.radius.is_none_or(|r| p[0].hypot(p[1]) <= r))
            .collect();
        let empty = || ApertureError::Empty { registered, radius: self.radius, nearest };
        if kept.is_empty() {
            return Err(empty());
        }
        // The aperture reaches half a frame spacing past the outermost frame (each frame
        // stands for the area around it), but never past the radius asked for.
        let far = kept.iter().map(|(_, p)| p[0].hypot(p[1])).fold(0.0, f64::max);
        let extent = (far + median_spacing(&kept) / 2.0).min(self.radius.unwrap_or(f64::INFINITY)).max(1e-6);
        let mut share = vec![0.0; positions.len()];
        grid_cells(&self.shape, &kept, extent, GRID, |k, _, _, open| share[k] += open);
        let total: f64 = share.iter().sum();
        if total <= 0.0 {
            return Err(empty());
        }
        share.iter_mut().for_each(|w| *w /= total);
        Ok(Weights { share, extent })
    }
}

/// Every open point of an `n x n` grid over the aperture of radius `extent`, with the kept
/// frame `(index, position)` nearest to it: `each(frame, point, frame position, openness)`.
/// Nothing when `kept` is empty.
pub(super) fn grid_cells(shape: &Shape, kept: &[(usize, [f64; 2])], extent: f64, n: usize, mut each: impl FnMut(usize, [f64; 2], [f64; 2], f64)) {
    for j in 0..n {
        for i in 0..n {
            let (u, v) = ((2 * i + 1) as f64 / n as f64 - 1.0, (2 * j + 1) as f64 / n as f64 - 1.0);
            let open = shape.openness(u, v);
            if open > 0.0 {
                let (x, y) = (u * extent, v * extent);
                if let Some(&(k, p)) = kept.iter().min_by(|a, b| dist2(a.1, x, y).total_cmp(&dist2(b.1, x, y))) {
                    each(k, [x, y], p, open);
                }
            }
        }
    }
}

fn dist2(p: [f64; 2], x: f64, y: f64) -> f64 {
    (p[0] - x) * (p[0] - x) + (p[1] - y) * (p[1] - y)
}

/// Median distance from each frame to its nearest neighbour (0 for a single frame).
fn median_spacing(kept: &[(usize, [f64; 2])]) -> f64 {
    let mut d: Vec<f64> = kept
        .iter()
        .map(|(i, p)| kept.iter().filter(|(j, _)| j != i).map(|(_, q)| dist2(*q, p[0], p[1]).sqrt()).fold(f64::INFINITY, f64::min))
        .filter(|d| d.is_finite())
        .collect();
    d.sort_by(f64::total_cmp);
    d.get(d.len() / 2).copied().unwrap_or(0.0)
}

impl Weights {
    /// The shares as u16 weights for the fixed-point accumulator: `floor(share * total)`,
    /// so they sum to at most `total` (the accumulator's bit budget).
    pub fn quantized(&self, total: u16) -> Vec<u16> {
        self.share.iter().map(|&s| (s * total as f64).floor() as u16).collect()
    }

    /// The weighted mean position and RMS radius of the kept frames: the aperture's centre
    /// and size as the blend sees them.
    pub fn moments(&self, positions: &[Option<[f64; 2]>]) -> ([f64; 2], f64) {
        let mut c = [0.0; 2];
        let mut r2 = 0.0;
        for (w, p) in self.share.iter().zip(positions) {
            if let Some(p) = p {
                c[0] += w * p[0];
                c[1] += w * p[1];
                r2 += w * (p[0] * p[0] + p[1] * p[1]);
            }
        }
        (c, r2.sqrt())
    }

    /// The frames with a share and a position: `(index, position)`.
    pub(super) fn kept(&self, positions: &[Option<[f64; 2]>]) -> Vec<(usize, [f64; 2])> {
        positions.iter().enumerate().filter_map(|(i, p)| p.filter(|_| self.share[i] > 0.0).map(|p| (i, p))).collect()
    }

    /// At most `n` of the kept frames spread over the aperture, in frame order: the frame
    /// nearest the aperture's centre, then in turn the one farthest from those chosen (all
    /// kept frames when there are no more than `n`).
    pub fn spread_out(&self, positions: &[Option<[f64; 2]>], n: usize) -> Vec<usize> {
        let kept = self.kept(positions);
        if kept.len() <= n {
            return kept.iter().map(|&(i, _)| i).collect();
        }
        let (c, _) = self.moments(positions);
        let first = (0..kept.len()).min_by(|&a, &b| dist2(kept[a].1, c[0], c[1]).total_cmp(&dist2(kept[b].1, c[0], c[1]))).expect("more kept than n");
        let mut gap: Vec<f64> = kept.iter().map(|&(_, p)| dist2(p, kept[first].1[0], kept[first].1[1])).collect();
        let mut chosen = vec![first];
        while chosen.len() < n {
            let next = (0..kept.len()).max_by(|&a, &b| gap[a].total_cmp(&gap[b]).then(b.cmp(&a))).expect("kept frames");
            chosen.push(next);
            let q = kept[next].1;
            gap.iter_mut().zip(&kept).for_each(|(g, &(_, p))| *g = g.min(dist2(p, q[0], q[1])));
        }
        let mut frames: Vec<usize> = chosen.iter().map(|&k| kept[k].0).collect();
        frames.sort_unstable();
        frames
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ring(n: usize, r: f64, phase: f64) -> Vec<[f64; 2]> {
        (0..n).map(|k| std::f64::consts::TAU * (k as f64 + phase) / n as f64).map(|a| [r * a.cos(), r * a.sin()]).collect()
    }

    #[test]
    fn a_spread_out_subset_covers_the_aperture() {
        // Three rings of 8, 16 and 24: 8 of them reach every ring and every side.
        let pts: Vec<Option<[f64; 2]>> = [(8, 5.0), (16, 10.0), (24, 15.0)].iter().flat_map(|&(n, r)| ring(n, r, 0.25)).map(Some).collect();
        let w = Aperture::default().weights(&pts).unwrap();
        let some = w.spread_out(&pts, 8);
        assert_eq!(some.len(), 8);
        assert!(some.windows(2).all(|p| p[0] < p[1]), "{some:?}");
        let at = |i: usize| pts[i].unwrap();
        // No point of the aperture is farther than 9 from a chosen frame (ring spacing 5).
        let worst = pts.iter().flatten().map(|p| some.iter().map(|&i| dist2(at(i), p[0], p[1]).sqrt()).fold(f64::INFINITY, f64::min)).fold(0.0, f64::max);
        assert!(worst <= 9.0, "{worst} {some:?}");
        assert!(some.iter().any(|&i| at(i)[0] > 10.0) && some.iter().any(|&i| at(i)[0] < -10.0));
        // All of them when asked for as many; frames of no weight never.
        assert_eq!(w.spread_out(&pts, 48), (0..48).collect::<Vec<_>>());
        let mut none = pts.clone();
        none[3] = None;
        assert!(!Aperture::default().weights(&none).unwrap().spread_out(&none, 8).contains(&3));
    }

    #[test]
    fn density_compensation_centres_an_uneven_aperture() {
        // A disc sampled four times more densely on its right half (a STREAM capture that
        // dwelt there): equal weights pull the aperture right; cell weights do not.
        let mut pts: Vec<Option<[f64; 2]>> = Vec::new();
        for (n, r) in [(8, 5.0), (16, 10.0), (24, 15.0)] {
            for (k, p) in ring(4 * n, r, 0.5).into_iter().enumerate() {
                if p[0] > 0.0 || k % 4 == 0 {
                    pts.push(Some(p));
                }
            }
        }
        let equal = pts.iter().flatten().map(|p| p[0]).sum::<f64>() / pts.len() as f64;
        let w = Aperture::default().weights(&pts).unwrap();
        let (c, _) = w.moments(&pts);
        assert!(equal > 3.0, "equal weights are biased: {equal}");
        assert!(c[0].abs() < 0.3 && c[1].abs() < 0.3, "compensated centre {c:?}");
        assert!((w.share.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn radius_keeps_inner_frames_and_shapes_weight_them() {
        let pts: Vec<Option<[f64; 2]>> = [ring(8, 5.0, 0.0), ring(16, 12.0, 0.0)].concat().into_iter().map(Some).chain([None]).collect();
        let w = Aperture { radius: Some(6.0), shape: Shape::Disc }.weights(&pts).unwrap();
        assert!(w.share[..8].iter().all(|&s| (s - 0.125).abs() < 1e-3), "{:?}", &w.share[..8]);
        assert!(w.share[8..].iter().all(|&s| s == 0.0));
        assert!(w.extent <= 6.0);
        // A star leaves frames between its points with less weight than those on them.
        let star = Aperture { radius: None, shape: Shape::Star }.weights(&pts).unwrap();
        let up = (8..24).min_by(|&a, &b| pts[a].unwrap()[1].total_cmp(&pts[b].unwrap()[1])).unwrap();
        let down = (8..24).max_by(|&a, &b| pts[a].unwrap()[1].total_cmp(&pts[b].unwrap()[1])).unwrap();
        assert!(star.share[up] > 2.0 * star.share[down], "point {} vs notch {}", star.share[up], star.share[down]);
        let q = star.quantized(u16::MAX);
        assert!(q.iter().map(|&v| v as u32).sum::<u32>() <= u16::MAX as u32);
    }

    #[test]
    fn empty_apertures_and_bad_shapes_are_errors() {
        let pts = vec![Some([10.0, 0.0]), None];
        let e = Aperture { radius: Some(2.0), shape: Shape::Disc }.weights(&pts).unwrap_err();
        assert_eq!(e.to_string(), "no registered frame inside the aperture radius 2 px (1 registered, the nearest 10 px from the centre): use a larger --aperture");
        let e = Aperture { radius: Some(1e-300), shape: Shape::Disc }.weights(&pts).unwrap_err().to_string();
        assert!(e.contains("radius 1.00e-300 px") && e.len() < 160, "{e}");
        assert_eq!(Aperture { radius: Some(0.0), shape: Shape::Disc }.weights(&pts).unwrap_err().to_string(), "--aperture 0: the radius must be a number of pixels above 0");
        assert_eq!((number_text(2.5), number_text(1400.0), number_text(0.0125)), ("2.5".into(), "1400".into(), "0.013".into()));
        assert!(matches!(Aperture::default().weights(&[None]), Err(ApertureError::Empty { registered: 0, .. })));
        assert!(matches!(Aperture { radius: Some(-1.0), shape: Shape::Disc }.weights(&pts), Err(ApertureError::Radius(_))));
        let e = Aperture { radius: Some(f64::INFINITY), shape: Shape::Disc }.weights(&pts).unwrap_err().to_string();
        assert_eq!(e, "--aperture inf: the radius must be a number of pixels above 0 and finite (the number given is too large for one)");
        assert!(matches!(Shape::parse("heart"), Err(ApertureError::UnknownShape { .. })));
        assert!(matches!(Shape::parse("/nonexistent/mask.png"), Err(ApertureError::Mask(_))));
        // One frame alone is a valid (pinhole) aperture.
        assert_eq!(Aperture::default().weights(&pts).unwrap().share, vec![1.0, 0.0]);
    }

    #[test]
    fn shapes_are_what_they_say() {
        assert!(Shape::Hexagon.openness(0.99, 0.0) > 0.0 && Shape::Hexagon.openness(0.0, 0.9) == 0.0);
        assert!(Shape::Star.openness(0.0, -0.9) > 0.0 && Shape::Star.openness(0.0, 0.9) == 0.0);
        let mask = Gray::from_fn(4, 4, |x, _| [if x < 2 { 0 } else { 255 }]);
        assert_eq!(Shape::Mask(mask.clone()).openness(-0.5, 0.0), 0.0);
        assert_eq!(Shape::Mask(mask).openness(0.5, 0.0), 1.0);
        // A wide canvas, all open: the band across the middle, as drawn, not the whole square.
        let wide = Shape::Mask(Gray::from_fn(400, 100, |_, _| [255]));
        assert_eq!((wide.openness(-0.99, 0.0), wide.openness(0.99, 0.2), wide.openness(0.0, 0.3), wide.openness(0.0, -0.3)), (1.0, 1.0, 0.0, 0.0));
        // A circle drawn on it keeps its proportions: open at its edge across and down alike.
        let circle = Shape::Mask(Gray::from_fn(400, 100, |x, y| [if (x as f64 - 199.5).hypot(y as f64 - 49.5) <= 50.0 { 255 } else { 0 }]));
        for (u, v) in [(0.24, 0.0), (0.0, 0.24), (-0.24, 0.0), (0.0, -0.24)] {
            assert_eq!(circle.openness(u, v), 1.0, "({u}, {v})");
        }
        assert_eq!((circle.openness(0.27, 0.0), circle.openness(0.0, 0.27)), (0.0, 0.0));
    }
}
