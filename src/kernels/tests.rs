//! Each vector-friendly kernel against its scalar oracle, on sizes that hit every border case
//! (1-pixel, odd, even, wider than a vector) and random contents. Runs on every target.

use proptest::prelude::*;

use super::{lanes, pyr_down_size, scalar, Taps, BRIEF_BITS};
use crate::raster::resize::taps;
use crate::raster::Filter;

/// Runs the oracle and the fast kernel on outputs of `n` elements, filled differently first
/// (0 and 1) so an output the fast path forgets to write shows, and requires equal results.
fn agree<T: Copy + From<u8> + PartialEq + std::fmt::Debug>(n: usize, oracle: impl FnOnce(&mut [T]), fast: impl FnOnce(&mut [T]), what: &str) {
    let (mut a, mut b) = (vec![T::from(0); n], vec![T::from(1); n]);
    oracle(&mut a);
    fast(&mut b);
    assert_eq!(a, b, "{what}");
}

fn pyr_both<const C: usize>(src: &[u8], w: usize, h: usize) {
    let (ow, oh) = pyr_down_size(w, h);
    agree::<u8>(ow * oh * C, |o| scalar::pyr_down(src, w, h, C, o), |o| lanes::pyr_down(src, w, h, C, o), &format!("pyr_down {w}x{h}x{C}"));
}

fn resample_both<const C: usize>(src: &[u8], xt: &Taps, yt: &Taps) {
    let what = format!("resample {}x{} -> {}x{} x{C}", xt.src_len(), yt.src_len(), xt.len(), yt.len());
    agree::<u8>(xt.len() * yt.len() * C, |o| scalar::resample(src, xt, yt, C, o), |o| lanes::resample(src, xt, yt, C, o), &what);
}

#[test]
fn extremes_agree() {
    // All 0, all 255 (largest sums: the bit budget's worst case), and a checkerboard.
    for w in [1, 2, 3, 17, 33] {
        for h in [1, 2, 5] {
            for f in [|_| 0u8, |_| 255, |i: usize| if i % 2 == 0 { 255 } else { 0 }] {
                let g: Vec<u8> = (0..w * h).map(f).collect();
                let rgb: Vec<u8> = (0..w * h * 3).map(f).collect();
                pyr_both::<1>(&g, w, h);
                pyr_both::<3>(&rgb, w, h);
                for (ow, oh) in [(1, 1), (w * 2 + 1, h + 3), (w.div_ceil(3), h)] {
                    for filter in [Filter::Bilinear, Filter::Area] {
                        let (xt, yt) = (taps(filter, w, ow), taps(filter, h, oh));
                        resample_both::<1>(&g, &xt, &yt);
                        resample_both::<3>(&rgb, &xt, &yt);
                    }
                }
            }
        }
    }
    let white = vec![255u8; 9 * 4];
    let (xt, yt) = (taps(Filter::Area, 9, 4), taps(Filter::Area, 4, 3));
    let mut out = vec![0; 12];
    super::resample(&white, &xt, &yt, 1, &mut out);
    assert!(out.iter().all(|&v| v == 255), "white stays white: {out:?}");
}

fn image(max: usize) -> impl Strategy<Value = (usize, usize, Vec<u8>)> {
    (1..max, 1..max).prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<u8>(), w * h * 3)))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn pyr_down_matches_oracle((w, h, px) in image(40)) {
        pyr_both::<1>(&px[..w * h], w, h);
        pyr_both::<3>(&px, w, h);
    }

    #[test]
    fn resample_matches_oracle((w, h, px) in image(40), ow in 1usize..60, oh in 1usize..60, area in any::<bool>()) {
        let filter = if area { Filter::Area } else { Filter::Bilinear };
        let (xt, yt) = (taps(filter, w, ow), taps(filter, h, oh));
        resample_both::<1>(&px[..w * h], &xt, &yt);
        resample_both::<3>(&px, &xt, &yt);
    }
}

fn harris_both(src: &[u8], w: usize, h: usize) {
    agree::<i32>(w * h, |o| scalar::harris(src, w, h, o), |o| lanes::harris(src, w, h, o), &format!("harris {w}x{h}"));
}

#[test]
fn harris_extremes_agree_and_find_a_corner() {
    for (w, h) in [(1, 1), (2, 1), (1, 3), (6, 5), (33, 9)] {
        harris_both(&vec![255; w * h], w, h);
        let checker: Vec<u8> = (0..w * h).map(|i| if ((i % w) / 2 + (i / w) / 2) % 2 == 0 { 255 } else { 0 }).collect();
        harris_both(&checker, w, h);
    }
    // A bright square on black: the strongest response is at a corner, edges are negative.
    let (w, h) = (24, 24);
    let img: Vec<u8> = (0..w * h).map(|i| if (8..16).contains(&(i % w)) && (8..16).contains(&(i / w)) { 200 } else { 10 }).collect();
    let mut r = vec![0; w * h];
    super::harris(&img, w, h, &mut r);
    let best = (0..w * h).max_by_key(|&i| r[i]).unwrap();
    let (bx, by) = (best % w, best / w);
    // (The 5x5 box window pulls the peak up to 2 px inside the square's corner at 7.5 / 15.5.)
    let near = |v: usize| (6..=10).contains(&v) || (13..=17).contains(&v);
    assert!(near(bx) && near(by), "corner at ({bx}, {by})");
    assert!(r[12 * w + 8] < 0, "edge response {}", r[12 * w + 8]);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn harris_matches_oracle((w, h, px) in image(30)) {
        harris_both(&px[..w * h], w, h);
    }
}

fn box5_both(src: &[u8], w: usize, h: usize) {
    agree::<u16>(w * h, |o| scalar::box5(src, w, h, o), |o| lanes::box5(src, w, h, o), &format!("box5 {w}x{h}"));
}

#[test]
fn box5_extremes_agree() {
    for (w, h) in [(1, 1), (4, 9), (5, 5), (6, 7), (40, 6)] {
        box5_both(&vec![255; w * h], w, h);
        box5_both(&(0..w * h).map(|i| (i * 37 % 256) as u8).collect::<Vec<_>>(), w, h);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn box5_matches_oracle((w, h, px) in image(30)) {
        box5_both(&px[..w * h], w, h);
    }
}

/// Offset pairs from absolute indices into the sums (relative to `centre`).
fn pairs_at(idx: &[usize], centre: usize) -> [[isize; 2]; BRIEF_BITS] {
    std::array::from_fn(|i| [idx[2 * i] as isize - centre as isize, idx[2 * i + 1] as isize - centre as isize])
}

#[test]
fn brief_bits_number_the_tests_in_order() {
    // Sums 0, 1, 2, ...: test i compares index i + 1 with 600 - i. Only the tests listed as
    // `less` read a smaller sum first, so exactly their bits are set, on both paths.
    let sums: Vec<u16> = (0..700).collect();
    for less in [vec![], vec![0], vec![63, 64], vec![7, 8, 100, 255], (0..256).collect()] {
        let idx: Vec<usize> = (0..BRIEF_BITS).flat_map(|i| if less.contains(&i) { [i + 1, 600 - i] } else { [600 - i, i + 1] }).collect();
        let pairs = pairs_at(&idx, 300);
        let want: [u64; 4] = std::array::from_fn(|w| less.iter().filter(|&&i| i / 64 == w).fold(0, |m, &i| m | 1 << (i % 64)));
        assert_eq!(scalar::brief_bits(&sums, 300, &pairs), want, "bits {less:?}");
        assert_eq!(lanes::brief_bits(&sums, 300, &pairs), want, "bits {less:?}");
    }
    // Equal sums are not less; the extremes of u16 compare correctly.
    let flat = vec![u16::MAX; 9];
    let pairs = [[-4, 4]; BRIEF_BITS];
    assert_eq!(lanes::brief_bits(&flat, 4, &pairs), [0; 4]);
    let ends = [0, 0, 0, 0, 0, 0, 0, 0, u16::MAX];
    assert_eq!(lanes::brief_bits(&ends, 4, &pairs), [u64::MAX; 4]);
    assert_eq!(scalar::brief_bits(&ends, 4, &pairs), [u64::MAX; 4]);
}

#[test]
fn hamming_many_extremes() {
    let set = [[0; 4], [u64::MAX; 4], [1, 0, 0, 1 << 63], [0, u64::MAX, 0, 0x5555_5555_5555_5555]];
    for query in [[0; 4], [u64::MAX; 4], [0xF0F0, 3, 0, u64::MAX]] {
        agree::<u32>(set.len(), |o| scalar::hamming_many(&query, &set, o), |o| lanes::hamming_many(&query, &set, o), &format!("hamming {query:x?}"));
    }
    let mut d = [0; 4];
    lanes::hamming_many(&[0; 4], &set, &mut d);
    assert_eq!(d, [0, 256, 2, 96]);
    lanes::hamming_many(&[0; 4], &[], &mut []);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn brief_bits_match_oracle(sums in proptest::collection::vec(any::<u16>(), 1..400), seeds in proptest::collection::vec(any::<usize>(), 2 * BRIEF_BITS + 1)) {
        // Few distinct values too (ties), by reducing some sums modulo 4.
        let sums: Vec<u16> = sums.iter().enumerate().map(|(i, &s)| if i % 3 == 0 { s % 4 } else { s }).collect();
        let n = sums.len();
        let idx: Vec<usize> = seeds[1..].iter().map(|&s| s % n).collect();
        let centre = seeds[0] % n;
        let pairs = pairs_at(&idx, centre);
        prop_assert_eq!(scalar::brief_bits(&sums, centre, &pairs), lanes::brief_bits(&sums, centre, &pairs));
    }

    #[test]
    fn hamming_many_matches_oracle(query in any::<[u64; 4]>(), set in proptest::collection::vec(any::<[u64; 4]>(), 0..40)) {
        agree::<u32>(set.len(), |o| scalar::hamming_many(&query, &set, o), |o| lanes::hamming_many(&query, &set, o), "hamming_many");
    }
}
