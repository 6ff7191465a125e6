//! Matching reference features into a frame: Hamming nearest neighbours within a gate on the
//! displacement (the camera moves little between the detail still and a frame), kept when
//! mutual, clearly better than the runner-up (Lowe's ratio test), and close enough.

use glam::DVec2;

use super::{Descriptor, Feature};
use crate::kernels;

/// Matcher settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Matcher {
    gate: f64,
    ratio: f64,
    max_distance: u32,
}

impl Default for Matcher {
    fn default() -> Self {
        Matcher { gate: 40.0, ratio: 0.8, max_distance: 64 }
    }
}

impl Matcher {
    /// Largest displacement between a reference feature and its match, pixels. Default: 40.
    #[must_use]
    pub fn gate(mut self, px: f64) -> Self {
        self.gate = px;
        self
    }

    /// Best distance must be under `ratio` times the second best. Default: 0.8.
    #[must_use]
    pub fn ratio(mut self, r: f64) -> Self {
        self.ratio = r;
        self
    }

    /// Largest Hamming distance of a match (of 256 bits). Default: 64.
    #[must_use]
    pub fn max_distance(mut self, d: u32) -> Self {
        self.max_distance = d;
        self
    }
}

/// A match: indices into the reference and frame feature lists, and the Hamming distance.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Match {
    /// Index of the reference feature.
    pub reference: usize,
    /// Index of the frame feature.
    pub frame: usize,
    /// Hamming distance.
    pub distance: u32,
}

/// Best and second-best of one reference feature's candidates: `best` is the smallest
/// (distance, frame index), `second` the smallest distance of the others, so the outcome does
/// not depend on the order candidates come in.
#[derive(Clone, Copy)]
struct TwoBest {
    best: Option<(u32, usize)>,
    second: u32,
}

impl TwoBest {
    const NONE: TwoBest = TwoBest { best: None, second: u32::MAX };

    fn offer(&mut self, d: u32, i: usize) {
        match self.best {
            Some(b) if (d, i) > b => self.second = self.second.min(d),
            _ => {
                if let Some((bd, _)) = self.best {
                    self.second = self.second.min(bd);
                }
                self.best = Some((d, i));
            }
        }
    }
}

/// Frame features sorted into square buckets wider than the gate (row-major), so everything
/// within the gate of a point lies in the 3x3 buckets around it: three runs of consecutive
/// slots, whose descriptors are contiguous for [`kernels::hamming_many`].
struct Buckets {
    origin: DVec2,
    side: f64,
    cols: usize,
    rows: usize,
    /// Bucket `b` holds slots `start[b] .. start[b + 1]`.
    start: Vec<usize>,
    /// Frame feature index of each slot.
    index: Vec<usize>,
    /// Descriptor of each slot.
    desc: Vec<Descriptor>,
}

/// Most buckets along a side: a small gate gets buckets wider than itself instead of a huge
/// grid.
const MAX_BUCKETS: f64 = 32.0;
/// Buckets are this much wider than the gate: then two points within the gate are, in bucket
/// units, less than 1 - 1e-6 apart exactly and still under 1 after rounding (errors near
/// 1e-14), so their buckets are neighbours.
const SLACK: f64 = 1e-6;

impl Buckets {
    fn new(frame: &[Feature], gate: f64) -> Buckets {
        let lo = frame.iter().fold(DVec2::INFINITY, |m, f| m.min(f.pos));
        let hi = frame.iter().fold(DVec2::NEG_INFINITY, |m, f| m.max(f.pos));
        let extent = if frame.is_empty() { 0.0 } else { (hi - lo).max_element() };
        let side = (gate * (1.0 + SLACK)).max(extent / MAX_BUCKETS).max(1.0);
        let count = |len: f64| (len / side).floor() as usize + 1;
        let (cols, rows) = if frame.is_empty() { (1, 1) } else { (count(hi.x - lo.x), count(hi.y - lo.y)) };
        let mut b = Buckets { origin: lo, side, cols, rows, start: vec![0; cols * rows + 1], index: Vec::new(), desc: Vec::new() };
        // Counting sort by bucket; features keep their order inside a bucket.
        let bucket: Vec<usize> = frame.iter().map(|f| b.cell(f.pos).map(|(x, y)| y as usize * cols + x as usize).expect("inside its own grid")).collect();
        for &k in &bucket {
            b.start[k + 1] += 1;
        }
        for k in 0..cols * rows {
            b.start[k + 1] += b.start[k];
        }
        let mut next = b.start.clone();
        b.index = vec![0; frame.len()];
        for (i, &k) in bucket.iter().enumerate() {
            b.index[next[k]] = i;
            next[k] += 1;
        }
        b.desc = b.index.iter().map(|&i| frame[i].desc).collect();
        b
    }

    /// Bucket column and row of `p` (possibly outside the grid); `None` for NaN.
    fn cell(&self, p: DVec2) -> Option<(i64, i64)> {
        let c = ((p - self.origin) / self.side).floor();
        c.is_finite().then_some((c.x as i64, c.y as i64))
    }

    /// Runs of slots that hold every frame feature within the gate of `p`.
    fn runs(&self, p: DVec2) -> impl Iterator<Item = std::ops::Range<usize>> + '_ {
        let (cols, rows) = (self.cols as i64, self.rows as i64);
        let span = self.cell(p).map(|(x, y)| (x.saturating_sub(1).max(0), x.saturating_add(1).min(cols - 1), y.saturating_sub(1).max(0), y.saturating_add(1).min(rows - 1)));
        let (x0, x1, y0, y1) = span.unwrap_or((0, -1, 0, -1));
        (y0..=y1).filter(move |_| x0 <= x1).map(move |y| self.start[(y * cols + x0) as usize]..self.start[(y * cols + x1) as usize + 1])
    }
}

/// Matches, best (smallest distance) first; ties by reference index.
///
/// # Panics
/// When a frame feature's position is not finite.
pub fn match_features(reference: &[Feature], frame: &[Feature], cfg: &Matcher) -> Vec<Match> {
    let g2 = cfg.gate * cfg.gate;
    let buckets = Buckets::new(frame, cfg.gate.abs());
    let mut dist = vec![0u32; frame.len()];
    // Per reference feature its two best frame candidates, and per frame feature its nearest
    // reference feature (for the mutual check; the first reference wins a tie, as references
    // are visited in order), from one distance per pair within the gate.
    let mut forward = vec![TwoBest::NONE; reference.len()];
    let mut back: Vec<Option<(u32, usize)>> = vec![None; frame.len()];
    for ((ri, r), fwd) in reference.iter().enumerate().zip(&mut forward) {
        for run in buckets.runs(r.pos) {
            let dist = &mut dist[..run.len()];
            kernels::hamming_many(&r.desc, &buckets.desc[run.clone()], dist);
            for (&fi, &d) in buckets.index[run].iter().zip(dist.iter()) {
                if r.pos.distance_squared(frame[fi].pos) <= g2 {
                    fwd.offer(d, fi);
                    if back[fi].is_none_or(|(bd, _)| d < bd) {
                        back[fi] = Some((d, ri));
                    }
                }
            }
        }
    }
    let mut out: Vec<Match> = forward
        .iter()
        .enumerate()
        .filter_map(|(ri, t)| {
            let (d, fi) = t.best?;
            let distinct = t.second == u32::MAX || (d as f64) < cfg.ratio * t.second as f64;
            (d <= cfg.max_distance && distinct && back[fi].map(|b| b.1) == Some(ri)).then_some(Match { reference: ri, frame: fi, distance: d })
        })
        .collect();
    out.sort_by_key(|m| (m.distance, m.reference));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feat(x: f64, y: f64, bits: u64) -> Feature {
        Feature { pos: DVec2::new(x, y), score: 1, desc: [bits, 0, 0, 0] }
    }

    #[test]
    fn mutual_ratio_and_gate() {
        let reference = [feat(10.0, 10.0, 0b1111), feat(50.0, 10.0, 0xff00), feat(90.0, 10.0, 0)];
        let frame = [
            feat(12.0, 10.0, 0b1110),  // ref 0, distance 1
            feat(52.0, 11.0, 0xff01),  // ref 1, distance 1
            feat(150.0, 10.0, 0xff00), // ref 1's twin, but outside the 40 px gate
            feat(91.0, 10.0, 0b0001),  // ref 2, distance 1 ...
            feat(89.0, 12.0, 0b0010),  // ... and an equally good rival: ratio test drops ref 2
        ];
        let m = match_features(&reference, &frame, &Matcher::default());
        assert_eq!(m.iter().map(|m| (m.reference, m.frame)).collect::<Vec<_>>(), [(0, 0), (1, 1)]);
        assert!(match_features(&reference, &[], &Matcher::default()).is_empty());
        assert!(match_features(&[], &frame, &Matcher::default()).is_empty());
    }

    /// The definition, brute force: every pair within the gate, in index order.
    fn naive(reference: &[Feature], frame: &[Feature], cfg: &Matcher) -> Vec<Match> {
        let near = |a: &Feature, b: &Feature| a.pos.distance_squared(b.pos) <= cfg.gate * cfg.gate;
        let dist = |a: &Feature, b: &Feature| a.desc.iter().zip(&b.desc).map(|(x, y)| (x ^ y).count_ones()).sum::<u32>();
        let two_best = |cands: Vec<(u32, usize)>| {
            let best = cands.iter().copied().min()?;
            let second = cands.iter().filter(|c| **c != best).map(|c| c.0).min().unwrap_or(u32::MAX);
            Some((best, second))
        };
        let back: Vec<Option<usize>> = frame.iter().map(|f| two_best(reference.iter().enumerate().filter(|(_, r)| near(r, f)).map(|(i, r)| (dist(r, f), i)).collect()).map(|(b, _)| b.1)).collect();
        let mut out: Vec<Match> = reference
            .iter()
            .enumerate()
            .filter_map(|(ri, r)| {
                let ((d, fi), second) = two_best(frame.iter().enumerate().filter(|(_, f)| near(r, f)).map(|(i, f)| (dist(r, f), i)).collect())?;
                let distinct = second == u32::MAX || (d as f64) < cfg.ratio * second as f64;
                (d <= cfg.max_distance && distinct && back[fi] == Some(ri)).then_some(Match { reference: ri, frame: fi, distance: d })
            })
            .collect();
        out.sort_by_key(|m| (m.distance, m.reference));
        out
    }

    fn features(max: usize) -> impl Strategy<Value = Vec<Feature>> {
        // Integer positions (distances exactly at the gate happen) and few descriptor bits
        // (ties in distance happen).
        proptest::collection::vec((0u8..120, 0u8..90, 0u64..64), 0..max).prop_map(|v| v.into_iter().map(|(x, y, b)| feat(x as f64, y as f64, b * 0x0101)).collect())
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn buckets_match_brute_force(reference in features(30), frame in features(80), gate in prop_oneof![Just(0.0), Just(10.0), 1.0f64..150.0, Just(f64::INFINITY)]) {
            let cfg = Matcher::default().gate(gate).max_distance(12);
            prop_assert_eq!(match_features(&reference, &frame, &cfg), naive(&reference, &frame, &cfg));
        }
    }
}
