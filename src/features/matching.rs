//! Matching reference features into a frame: Hamming nearest neighbours within a gate on the
//! displacement (the camera moves little between the detail still and a frame), kept when
//! mutual, clearly better than the runner-up (Lowe's ratio test), and close enough.

use super::{hamming, Feature};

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

/// Best and second-best (distance, index) of `d` over candidates.
fn two_best(cands: impl Iterator<Item = (u32, usize)>) -> Option<((u32, usize), u32)> {
    let mut best: Option<(u32, usize)> = None;
    let mut second = u32::MAX;
    for (d, i) in cands {
        match best {
            Some((bd, _)) if d >= bd => second = second.min(d),
            _ => {
                if let Some((bd, _)) = best {
                    second = second.min(bd);
                }
                best = Some((d, i));
            }
        }
    }
    best.map(|b| (b, second))
}

/// Matches, best (smallest distance) first; ties by reference index.
pub fn match_features(reference: &[Feature], frame: &[Feature], cfg: &Matcher) -> Vec<Match> {
    let g2 = cfg.gate * cfg.gate;
    let near = |a: &Feature, b: &Feature| a.pos.distance_squared(b.pos) <= g2;
    // Frame -> reference nearest neighbour, for the mutual check.
    let back: Vec<Option<usize>> = frame
        .iter()
        .map(|f| two_best(reference.iter().enumerate().filter(|(_, r)| near(r, f)).map(|(i, r)| (hamming(&r.desc, &f.desc), i))).map(|((_, i), _)| i))
        .collect();
    let mut out: Vec<Match> = reference
        .iter()
        .enumerate()
        .filter_map(|(ri, r)| {
            let ((d, fi), second) = two_best(frame.iter().enumerate().filter(|(_, f)| near(r, f)).map(|(i, f)| (hamming(&r.desc, &f.desc), i)))?;
            let distinct = second == u32::MAX || (d as f64) < cfg.ratio * second as f64;
            (d <= cfg.max_distance && distinct && back[fi] == Some(ri)).then_some(Match { reference: ri, frame: fi, distance: d })
        })
        .collect();
    out.sort_by_key(|m| (m.distance, m.reference));
    out
}

#[cfg(test)]
mod tests {
    use glam::DVec2;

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
}
