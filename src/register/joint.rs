//! Joint registration ([`Settings::joint`]): every frame also aligned directly on its nearest
//! neighbours in the aperture, and all maps solved together.
//!
//! A frame registered on the reference alone carries that one alignment's noise, and the
//! synthetic aperture sees it as the focal plane's wobble from frame to frame. Neighbouring
//! frames are nearly the same view, so aligning one on another is a second, independent
//! measurement of where the region lies in both; as in the global alignment of a panorama
//! (Szeliski 2006, "Image alignment and stitching", 5.1), each point of the region is placed
//! in every frame by least squares over the frames' own maps and those pairwise ones, and
//! each frame's map is fitted again to its points. The reference stays every frame's anchor,
//! so the maps stay on the reference's plane; what goes is noise that differs between frames.

use std::collections::BTreeSet;

use glam::{DMat3, DVec2};

use super::{crop_around, FrameReport, Reference, Settings, MAX_RESIDUAL};
use crate::align::{self, Target};
use crate::geometry::{apply, fit, Transform};
use crate::raster::{Gray, Pyramid};

/// Neighbours each frame is aligned on. In the full sweep every set with more than one frame
/// came out more accurate with four; two did less on the synthetic surfaces (slant 0.028
/// against 0.021 px), six and eight less on cotton wall and the chess pawn (pairs farther
/// apart in the aperture agree less).
const NEIGHBOURS: usize = 4;

/// Frame pixels kept around the region as a frame's map places it: the room the maps may
/// move in between a frame's first answer and the capture's settled class, and direct
/// alignment's border.
const MARGIN: f64 = 16.0;

/// Largest difference, frame pixels at a corner of the region, between a pair's own map and
/// the one the two frames' maps imply: past it the pair is not measuring the same surface
/// (another part of a 3D region seen by two views apart). On the 8-frame quick chess pawn,
/// whose pairs differ by 0.13 px (median) and the tenth of them by over 0.37, the solve took
/// the error from 0.132 to 0.188 px with every pair and to 0.148 without those past the
/// rule (the full sweep's 24 frames: 0.166 -> 0.141 with it).
const MOST_GAP: f64 = 0.3;

/// Grid points a side over the region at which the maps are solved.
const POINTS: usize = 5;

/// The part of each registered frame the solve reads, kept while the frames are registered.
#[derive(Debug, Default)]
pub struct Crops {
    /// Per frame (in registration order): the crop and its origin in the frame.
    crops: Vec<Option<(Gray, DVec2)>>,
}

/// The corners of the box `[x0, y0, x1, y1]`.
fn corners([x0, y0, x1, y1]: [f64; 4]) -> [DVec2; 4] {
    [DVec2::new(x0, y0), DVec2::new(x1, y0), DVec2::new(x0, y1), DVec2::new(x1, y1)]
}

/// Reference pixels to frame pixels, of a registered frame's report.
fn to_frame(reference: &Reference, report: &FrameReport) -> Option<DMat3> {
    let m = reference.to_detail.inverse() * Transform::from_row_major(report.model?, report.matrix?).m;
    Some(m.inverse()).filter(|m| m.is_finite())
}

/// The bounding box `[x0, y0, x1, y1]` of the reference's region in a frame, by `to_frame`;
/// `None` where a corner does not map.
fn region_in(reference: &Reference, to_frame: &DMat3) -> Option<[f64; 4]> {
    let seen = corners(reference.target.region()).map(|c| apply(to_frame, c));
    let (lo, hi) = seen.iter().try_fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), p| p.map(|p| (lo.min(p), hi.max(p))))?;
    Some([lo.x, lo.y, hi.x, hi.y])
}

/// A frame taking part in the solve.
struct Member {
    /// Its index among the reports.
    index: usize,
    /// Reference pixels to its crop's.
    to_crop: DMat3,
    /// Its crop's origin in the frame.
    origin: DVec2,
    /// Its crop (direct alignment from the maps reads level 0 alone) with the region's box in
    /// it, as a template and as the image the others are aligned in.
    target: Target,
}

impl Crops {
    /// Keeps the part of `frame` (grey) around the region as `report`, the next frame's, maps it.
    pub fn keep(&mut self, reference: &Reference, frame: &Gray, report: &FrameReport) {
        let crop = to_frame(reference, report)
            .and_then(|m| region_in(reference, &m))
            .map(|region| crop_around(frame, region, MARGIN))
            .filter(|(crop, _)| crop.width() > 0 && crop.height() > 0);
        self.crops.push(crop);
    }

    /// The maps of `reports` (the frames kept, in the same order) solved together. Frames
    /// that failed, whose crop no longer holds the region, or that no pair reached keep their
    /// maps; with fewer than three frames, or no pair, nothing changes.
    pub fn solve(self, reference: &Reference, reports: &mut [FrameReport], settings: &Settings) {
        let members: Vec<Member> = reports
            .iter()
            .zip(self.crops)
            .enumerate()
            .filter_map(|(index, (r, c))| {
                let (crop, origin) = c?;
                let m = to_frame(reference, r)?;
                let [x0, y0, x1, y1] = region_in(reference, &m)?;
                let b = [x0 - origin.x, y0 - origin.y, x1 - origin.x, y1 - origin.y];
                let inside = b[0] >= 2.0 && b[1] >= 2.0 && b[2] + 2.0 <= crop.width() as f64 && b[3] + 2.0 <= crop.height() as f64;
                inside.then(|| Member { index, to_crop: DMat3::from_translation(-origin) * m, origin, target: Target::new(Pyramid::new(crop, 1), b) })
            })
            .collect();
        let n = members.len();
        if n < 3 {
            return;
        }
        let [x0, y0, x1, y1] = reference.target.region();
        let centre = DVec2::new((x0 + x1) / 2.0, (y0 + y1) / 2.0);
        // Where each frame shows the region's centre (frame pixels: the crops' origins differ).
        let at: Vec<DVec2> = members.iter().map(|f| apply(&f.to_crop, centre).map_or(DVec2::INFINITY, |p| p + f.origin)).collect();
        // Each frame's region aligned in its nearest neighbours, from where their maps put it:
        // (a, b, map from a's crop pixels to b's).
        let mut pairs: Vec<(usize, usize, DMat3)> = Vec::new();
        for (a, member) in members.iter().enumerate() {
            let class = reports[member.index].model.expect("a registered frame has a class");
            let mut near: Vec<usize> = (0..n).filter(|&b| b != a).collect();
            near.sort_by(|&p, &q| (at[p] - at[a]).length_squared().total_cmp(&(at[q] - at[a]).length_squared()).then(p.cmp(&q)));
            for &b in near.iter().take(NEIGHBOURS) {
                let implied = members[b].to_crop * member.to_crop.inverse();
                let Ok(found) = align::align(&member.target, members[b].target.pyramid(), class, implied, 0, &settings.direct) else { continue };
                let gap = corners(member.target.region()).into_iter().map(|c| match (apply(&found.warp, c), apply(&implied, c)) {
                    (Some(p), Some(q)) => p.distance(q),
                    _ => f64::INFINITY,
                });
                if found.residual <= MAX_RESIDUAL && gap.fold(0.0, f64::max) <= MOST_GAP {
                    pairs.push((a, b, found.warp));
                }
            }
        }
        if pairs.is_empty() {
            return;
        }
        // Per grid point, every frame's position of it: its own map's, moved by the least
        // squares correction over the maps and the pairs.
        let grid: Vec<DVec2> = (0..POINTS * POINTS).map(|k| DVec2::new(x0 + (x1 - x0) * (k % POINTS) as f64 / (POINTS - 1) as f64, y0 + (y1 - y0) * (k / POINTS) as f64 / (POINTS - 1) as f64)).collect();
        let mut placed: Vec<Vec<DVec2>> = vec![Vec::with_capacity(grid.len()); n];
        for &q in &grid {
            let Some(start) = members.iter().map(|f| apply(&f.to_crop, q)).collect::<Option<Vec<DVec2>>>() else { return };
            let Some(moved) = corrections(&start, &pairs) else { return };
            for (p, (s, d)) in placed.iter_mut().zip(start.iter().zip(moved)) {
                p.push(*s + d);
            }
        }
        for (k, (member, points)) in members.iter().zip(&placed).enumerate() {
            let neighbours: BTreeSet<usize> = pairs.iter().filter_map(|&(a, b, _)| (a == k).then_some(b).or((b == k).then_some(a))).collect();
            if neighbours.is_empty() {
                continue;
            }
            let r = &mut reports[member.index];
            let class = r.model.expect("a registered frame has a class");
            let points: Vec<DVec2> = points.iter().map(|p| *p + member.origin).collect();
            if let Some(m) = fit(class, &points, &grid).map(|m| reference.to_detail * m).filter(|m| m.is_finite()) {
                // Scaled as every report's matrix (`m[8]` = 1): the render's planes mix maps
                // linearly, which holds only for one scale.
                r.matrix = Some(Transform { class, m }.to_row_major());
                r.neighbours = neighbours.len();
            }
        }
    }
}

/// The corrections `d` to the positions `start` (one a frame) of one point that minimise
/// `sum |d_k|^2 + sum over pairs |x_b + d_b - W(x_a + d_a)|^2`, `W` linearised at `x_a`:
/// conjugate gradients on the normal equations (each frame's own term makes them positive
/// definite). `None` where they do not converge.
fn corrections(start: &[DVec2], pairs: &[(usize, usize, DMat3)]) -> Option<Vec<DVec2>> {
    // Per pair: the residual at d = 0 and the Jacobian of W at x_a (columns).
    let terms: Vec<(usize, usize, DVec2, [DVec2; 2])> = pairs
        .iter()
        .map(|&(a, b, w)| {
            let p = w * start[a].extend(1.0);
            let u = p.truncate() / p.z;
            let jacobian = [(w.x_axis.truncate() - u * w.x_axis.z) / p.z, (w.y_axis.truncate() - u * w.y_axis.z) / p.z];
            (a, b, start[b] - u, jacobian)
        })
        .collect();
    let n = start.len();
    let transposed = |j: [DVec2; 2], r: DVec2| DVec2::new(j[0].dot(r), j[1].dot(r));
    // A^T A d, and A^T r at d = 0.
    let normal = |d: &[DVec2], out: &mut [DVec2]| {
        out.copy_from_slice(d);
        for &(a, b, _, j) in &terms {
            let r = d[b] - (j[0] * d[a].x + j[1] * d[a].y);
            out[b] += r;
            out[a] -= transposed(j, r);
        }
    };
    let mut rhs = vec![DVec2::ZERO; n];
    for &(a, b, r, j) in &terms {
        rhs[b] -= r;
        rhs[a] += transposed(j, r);
    }
    let dot = |x: &[DVec2], y: &[DVec2]| x.iter().zip(y).map(|(p, q)| p.dot(*q)).sum::<f64>();
    let mut d = vec![DVec2::ZERO; n];
    let mut r = rhs.clone();
    let mut p = r.clone();
    let mut ap = vec![DVec2::ZERO; n];
    let mut rr = dot(&r, &r);
    let tolerance = 1e-16 * dot(&rhs, &rhs).max(1e-300);
    for _ in 0..4 * n + 8 {
        if rr <= tolerance {
            return Some(d);
        }
        normal(&p, &mut ap);
        let alpha = rr / dot(&p, &ap);
        d.iter_mut().zip(&p).for_each(|(x, q)| *x += alpha * *q);
        r.iter_mut().zip(&ap).for_each(|(x, q)| *x -= alpha * *q);
        let next = dot(&r, &r);
        p.iter_mut().zip(&r).for_each(|(x, q)| *x = *q + (next / rr) * *x);
        rr = next;
    }
    (rr <= 1e-8 * dot(&rhs, &rhs).max(1e-300)).then_some(d).filter(|d| d.iter().all(|v| v.is_finite()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_corrections_split_a_pairs_disagreement() {
        // Two frames whose maps put a point 0.3 px off what their pair measured: the least
        // squares moves each by a third of it, towards the other.
        let start = [DVec2::new(10.0, 20.0), DVec2::new(15.3, 20.0)];
        let pairs = [(0, 1, DMat3::from_translation(DVec2::new(5.0, 0.0)))];
        let d = corrections(&start, &pairs).expect("converges");
        assert!((d[0] - DVec2::new(0.1, 0.0)).length() < 1e-12 && (d[1] - DVec2::new(-0.1, 0.0)).length() < 1e-12, "{d:?}");
        // An affine pair (scaling by 2 about the origin): r = x1 + d1 - 2 (x0 + d0); with e =
        // x1 - 2 x0 the minimum is d0 = 2e / 6, d1 = -e / 6.
        let start = [DVec2::new(1.0, 1.0), DVec2::new(2.6, 2.0)];
        let pairs = [(0, 1, DMat3::from_scale(DVec2::splat(2.0)))];
        let d = corrections(&start, &pairs).expect("converges");
        let e = DVec2::new(0.6, 0.0);
        assert!((d[0] - e / 3.0).length() < 1e-12 && (d[1] + e / 6.0).length() < 1e-12, "{d:?}");
        // No pairs: nothing moves.
        assert_eq!(corrections(&start, &[]), Some(vec![DVec2::ZERO; 2]));
    }
}
