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

/// Frame features sorted into square buckets a fraction of the gate wide (row-major), so
/// everything within the gate of a point lies in the buckets whose rows and columns are within
/// `reach` of its own, trimmed to the gate's disc row by row: runs of consecutive slots, whose
/// descriptors and positions are contiguous for [`kernels::hamming_many`] and the gate test.
/// Buckets a quarter of the gate wide visit about 0.55 of the candidates of gate-wide ones.
struct Buckets {
    origin: DVec2,
    side: f64,
    cols: usize,
    rows: usize,
    /// Bucket columns each way that can hold a point within the gate, by the bucket rows
    /// apart (`across.len() - 1` rows each way at most).
    across: Vec<i64>,
    /// Bucket `b` holds slots `start[b] .. start[b + 1]`.
    start: Vec<usize>,
    /// Frame feature index of each slot.
    index: Vec<usize>,
    /// Descriptor of each slot.
    desc: Vec<Descriptor>,
    /// Position of each slot.
    pos: Vec<DVec2>,
}

/// The cost of visiting a run of buckets, in candidates' distances and gate tests.
const RUN_COST: f64 = 6.0;
/// Most buckets along a side: a small gate gets wider buckets instead of a huge grid.
const MAX_BUCKETS: f64 = 32.0;
/// Relative slack on every bound, far above the rounding error of the cell arithmetic (near
/// 1e-14): a bound may take in a bucket too many, never one too few.
const SLACK: f64 = 1e-9;

/// Buckets away from a point's own, along one axis, that can hold a point within `reach_px`:
/// two coordinates `reach_px` apart fall at most `ceil(reach_px / side)` buckets apart.
fn cells(reach_px: f64, side: f64) -> i64 {
    // The cast saturates (a chord of a huge gate overflows to infinity): every bucket.
    ((reach_px / side * (1.0 + SLACK)).floor() as i64).saturating_add(1)
}

impl Buckets {
    fn new(frame: &[Feature], gate: f64) -> Buckets {
        let lo = frame.iter().fold(DVec2::INFINITY, |m, f| m.min(f.pos));
        let hi = frame.iter().fold(DVec2::NEG_INFINITY, |m, f| m.max(f.pos));
        let extent = if frame.is_empty() { 0.0 } else { (hi - lo).max_element() };
        // Buckets a little wider than the gate over `per_gate`, so the gate spans just under
        // that many: finer buckets visit fewer candidates outside the gate's disc and more
        // runs; a run costs about as much as six candidates (instruction counts). With the
        // features' density, the cheaper of one to four, per reference feature.
        let density = frame.len() as f64 / ((hi.x - lo.x) * (hi.y - lo.y)).max(1.0);
        let cost = |k: f64| (2.0 * k + 1.0) * RUN_COST + density * ((2.0 * k + 1.0) / k * gate).powi(2);
        let per_gate = [1.0, 2.0, 3.0, 4.0].into_iter().min_by(|&a, &b| cost(a).total_cmp(&cost(b))).expect("four choices");
        let side = (gate / per_gate * (1.0 + 1e-6)).max(extent / MAX_BUCKETS).max(1.0);
        let count = |len: f64| (len / side).floor() as usize + 1;
        let (cols, rows) = if frame.is_empty() { (1, 1) } else { (count(hi.x - lo.x), count(hi.y - lo.y)) };
        // Points `k` rows apart are at least `k - 1` bucket sides apart vertically, so that row
        // holds only the chord of the gate's disc that far out. A gate that is not finite: an
        // infinite one has a single bucket, and a NaN one matches nothing.
        let reach = if gate.is_finite() { cells(gate, side) } else { 1 };
        let across = (0..=reach)
            .map(|k| {
                let gap = ((k - 1).max(0) as f64 * side * (1.0 - SLACK)).min(gate);
                cells(((gate - gap) * (gate + gap)).sqrt(), side).min(reach)
            })
            .collect();
        let mut b = Buckets { origin: lo, side, cols, rows, across, start: vec![0; cols * rows + 1], index: Vec::new(), desc: Vec::new(), pos: Vec::new() };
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
        b.pos = b.index.iter().map(|&i| frame[i].pos).collect();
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
        let reach = self.across.len() as i64 - 1;
        self.cell(p).into_iter().flat_map(move |(x, y)| {
            (y.saturating_sub(reach).max(0)..=y.saturating_add(reach).min(rows - 1)).filter_map(move |row| {
                let across = self.across[row.abs_diff(y) as usize];
                let (x0, x1) = (x.saturating_sub(across).max(0), x.saturating_add(across).min(cols - 1));
                (x0 <= x1).then(|| self.start[(row * cols + x0) as usize]..self.start[(row * cols + x1) as usize + 1])
            })
        })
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
    // A candidate farther than `max_distance` is never a match, and as a runner-up it leaves
    // every best within `max_distance` distinct once `ratio` times it exceeds that: then it
    // changes nothing, like most pairs of unrelated descriptors (near 128 bits of 256).
    // (A NaN ratio keeps every candidate: then only a best without a runner-up is distinct.)
    let kept = |d: u32| d <= cfg.max_distance || (cfg.ratio * d as f64).partial_cmp(&(cfg.max_distance as f64)) != Some(std::cmp::Ordering::Greater);
    let cap = (0..=kernels::BRIEF_BITS as u32).rev().find(|&d| kept(d)).unwrap_or(0);
    for ((ri, r), fwd) in reference.iter().enumerate().zip(&mut forward) {
        for run in buckets.runs(r.pos) {
            let dist = &mut dist[..run.len()];
            kernels::hamming_many(&r.desc, &buckets.desc[run.clone()], dist);
            for ((&fi, &d), &pos) in buckets.index[run.clone()].iter().zip(dist.iter()).zip(&buckets.pos[run]) {
                if d <= cap && r.pos.distance_squared(pos) <= g2 {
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
        // Quarter-pixel positions (distances exactly at the gate happen, and points on bucket
        // edges) and few descriptor bits (ties in distance happen).
        proptest::collection::vec((0u16..480, 0u16..360, 0u64..64), 0..max).prop_map(|v| v.into_iter().map(|(x, y, b)| feat(x as f64 / 4.0, y as f64 / 4.0, b * 0x0101)).collect())
    }

    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

        #[test]
        fn buckets_match_brute_force(
            reference in features(30),
            frame in features(80),
            gate in prop_oneof![Just(0.0), Just(10.0), Just(12.0), 0.25f64..150.0, Just(1e300), Just(f64::INFINITY)],
            // Descriptor distances here are 0 to 12: limits below that drop candidates.
            max_distance in 0u32..14,
            ratio in prop_oneof![Just(0.8), Just(0.5), Just(1.0), Just(1.5), Just(0.0), Just(f64::NAN)],
        ) {
            let cfg = Matcher::default().gate(gate).max_distance(max_distance).ratio(ratio);
            prop_assert_eq!(match_features(&reference, &frame, &cfg), naive(&reference, &frame, &cfg));
        }
    }
}
