//! Each vector-friendly kernel against its scalar oracle, on sizes that hit every border case
//! (1-pixel, odd, even, wider than a vector) and random contents. Runs on every target.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};

use super::{lanes, pyr_down_size, scalar, BriefPattern, Taps, BRIEF_BITS, DOT_U8_ROUNDS};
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
            for f in [|_| 0u8, |_| 255, |i: usize| if i.is_multiple_of(2) { 255 } else { 0 }] {
                let g: Vec<u8> = (0..w * h).map(f).collect();
                let rgb: Vec<u8> = (0..w * h * 3).map(f).collect();
                pyr_both::<1>(&g, w, h);
                pyr_both::<3>(&rgb, w, h);
                for (ow, oh) in [(1, 1), (w * 2 + 1, h + 3), (w.div_ceil(3), h)] {
                    for filter in [Filter::Bilinear, Filter::Area, Filter::Bicubic] {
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
    fn resample_matches_oracle((w, h, px) in image(40), ow in 1usize..60, oh in 1usize..60, f in 0usize..3) {
        let filter = [Filter::Area, Filter::Bilinear, Filter::Bicubic][f];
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

/// Both warps on one span; coverage compared as prefix sums (the oracle writes a difference
/// per pixel, the shift path one per run).
fn warp_both(src: &[u8], sw: usize, sh: usize, span: super::Span, w: u16, n: usize) {
    let run = |f: fn(&[u8], usize, usize, super::Span, u16, super::WarpRow)| {
        let (mut acc, mut sq, mut cover) = ([vec![7u32; n], vec![8u32; n], vec![9u32; n]], vec![9u32; n], vec![0i32; n + 1]);
        let [r, g, b] = &mut acc;
        f(src, sw, sh, span, w, super::WarpRow { acc: [r, g, b], sq: &mut sq, cover: &mut cover, samples: &mut vec![5; 3 * n] });
        let cover: Vec<i32> = cover.iter().scan(0, |s, &d| { *s += d; Some(*s) }).collect();
        (acc, sq, cover)
    };
    assert_eq!(run(scalar::warp_accumulate), run(lanes::warp_accumulate), "warp {sw}x{sh} {span:?} n {n}");
}

#[test]
fn bilinear_weights_sum_to_one() {
    for fx in 0..256 {
        for fy in (0..256).step_by(7) {
            let k = super::bilinear_q8(fx, fy);
            assert_eq!(k.iter().map(|&v| v as u32).sum::<u32>(), 256, "{fx} {fy}");
        }
    }
    assert_eq!(super::bilinear_q8(0, 0), [256, 0, 0, 0]);
    assert_eq!(super::bilinear_q8(128, 128), [64; 4]);
}

#[test]
fn warp_extremes_agree() {
    // White (the bit budget's worst case: 65280 * the whole weight total), spans hanging off
    // every edge, a 2x2 source, and the largest weight.
    let white = vec![255u8; 9 * 5 * 3];
    for x in [-20 << 16, -(1 << 15), 0, 3 << 16, 8 << 16, 100 << 16] {
        for y in [-(1 << 16), 0, 2 << 16, (3 << 16) + 40000, 4 << 16] {
            warp_both(&white, 9, 5, super::Span { x, y, dx: 1 << 16, dy: 0 }, u16::MAX, 12);
            warp_both(&white, 9, 5, super::Span { x, y, dx: 70000, dy: -3000 }, u16::MAX, 12);
        }
    }
    let (mut r, mut g, mut b, mut sq, mut cover) = ([0u32], [0u32], [0u32], [0u32], [0i32; 2]);
    lanes::warp_accumulate(&white, 9, 5, super::Span { x: 1 << 15, y: 1 << 15, dx: 1 << 16, dy: 0 }, u16::MAX, super::WarpRow { acc: [&mut r, &mut g, &mut b], sq: &mut sq, cover: &mut cover, samples: &mut [0; 3] });
    assert_eq!((r[0], b[0], sq[0], cover[0]), (65280 * 65535, 65280 * 65535, 65025 * 65535, 65535));
    warp_both(&[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12], 2, 2, super::Span { x: 1000, y: 30000, dx: 1 << 16, dy: 0 }, 300, 3);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn warp_matches_oracle((w, h, px) in image(30), x in -(40i32 << 16)..(40 << 16), y in -(4i32 << 16)..(34 << 16),
                           shift in any::<bool>(), dx in -100000i32..100000, dy in -20000i32..20000, weight in 1u16.., n in 1usize..70) {
        let (dx, dy) = if shift { (1 << 16, 0) } else { (dx, dy) };
        warp_both(&px, w, h, super::Span { x, y, dx, dy }, weight, n);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn composite_matches_oracle(row in proptest::collection::vec((any::<u8>(), any::<u8>(), any::<u8>()), 0..80)) {
        let matte: Vec<u8> = row.iter().map(|p| p.0).collect();
        let detail: Vec<u8> = row.iter().flat_map(|p| [p.1, p.2, p.1 ^ p.2]).collect();
        let blend: Vec<u8> = row.iter().flat_map(|p| [p.2, p.0, p.1]).collect();
        agree::<u8>(detail.len(), |o| { o.copy_from_slice(&detail); scalar::composite(o, &blend, &matte) }, |o| { o.copy_from_slice(&detail); lanes::composite(o, &blend, &matte) }, "composite");
    }
}

#[test]
fn composite_ends_are_exact() {
    let (mut d, b) = (vec![200u8, 10, 255, 0, 0, 0], vec![0u8, 255, 7, 255, 255, 255]);
    lanes::composite(&mut d, &b, &[255, 0]);
    assert_eq!(d, [200, 10, 255, 255, 255, 255]);
}

/// An image of `w x h` u8 and a shifted grid inside it: its Q8 top-left and its columns and
/// rows. Positions reach the last column and row, where the clamp matters.
fn shift_case(max: usize) -> impl Strategy<Value = (usize, usize, Vec<u8>, (i32, i32), usize, usize)> {
    (2..max, 2..max).prop_flat_map(|(w, h)| {
        let span = |n: usize| (1..=n).prop_flat_map(move |k| (Just(k), 0..=(((n - k) << super::POS_BITS) as i32)));
        (Just(w), Just(h), proptest::collection::vec(any::<u8>(), w * h), span(w), span(h))
            .prop_map(|(w, h, px, (cols, x), (rows, y))| (w, h, px, (x, y), cols, rows))
    })
}

fn shift_both(src: &[u8], w: usize, h: usize, at: (i32, i32), cols: usize, rows: usize) {
    let what = format!("bilinear_shift {w}x{h} at {at:?}, {cols}x{rows}");
    agree::<i16>(cols * rows, |o| scalar::bilinear_shift(src, w, h, at, cols, o), |o| lanes::bilinear_shift(src, w, h, at, cols, o), &what);
}

#[test]
fn bilinear_shift_extremes_agree() {
    for (w, h) in [(2, 2), (3, 7), (40, 5)] {
        let (white, checker) = (vec![255u8; w * h], (0..w * h).map(|i| if i % 2 == 0 { 255 } else { 0 }).collect::<Vec<u8>>());
        for img in [&white, &checker] {
            // Integer, half and odd fractions; grids touching the last column and row.
            for (x, y) in [(0, 0), (128, 128), (255, 1), (1, 0), (0, 255)] {
                // As many columns and rows as fit: the last lands on or next to the border.
                let fit = |n: usize, at: i32| (((n - 1) << 8) - at as usize) / 256 + 1;
                let (cols, rows) = (fit(w, x), fit(h, y));
                shift_both(img, w, h, (x, y), cols, rows);
            }
        }
    }
    let mut out = vec![0; 4];
    super::bilinear_shift(&[255; 9], 3, 3, (256, 256), 2, &mut out);
    assert_eq!(out, vec![super::SAMPLE_MAX as i16; 4], "white stays white on the last row and column");
}

/// Plain f64 bilinear interpolation at (x, y): what `align` computed before it was fixed point.
fn bilinear_f64(src: &[u8], w: usize, h: usize, x: f64, y: f64) -> f64 {
    let (xi, yi) = ((x.floor() as usize).min(w - 2), (y.floor() as usize).min(h - 2));
    let (fx, fy) = (x - xi as f64, y - yi as f64);
    let p = |xx: usize, yy: usize| src[yy * w + xx] as f64;
    let top = p(xi, yi) * (1.0 - fx) + p(xi + 1, yi) * fx;
    let bottom = p(xi, yi + 1) * (1.0 - fx) + p(xi + 1, yi + 1) * fx;
    top * (1.0 - fy) + bottom * fy
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn bilinear_shift_matches_oracle((w, h, px, at, cols, rows) in shift_case(40)) {
        shift_both(&px, w, h, at, cols, rows);
    }

    /// The fixed-point sample against exact f64 interpolation at an arbitrary position. The
    /// position is rounded to Q8 (at most 1/512 px off in x and in y) and the bilinear blend
    /// moves by at most D per pixel of position, D the largest difference of the four
    /// neighbours, so the two differ by at most 2 D / 512; the Q4 rounding adds 1/32.
    #[test]
    fn bilinear_point_is_within_its_bound_of_f64((w, h, px) in (2usize..12, 2usize..12).prop_flat_map(|(w, h)| (Just(w), Just(h), proptest::collection::vec(any::<u8>(), w * h))), fx in 0.0..1.0f64, fy in 0.0..1.0f64) {
        let (x, y) = (fx * (w - 1) as f64, fy * (h - 1) as f64);
        let q = super::bilinear_point(&px, w, h, (x * 256.0).round() as i32, (y * 256.0).round() as i32);
        let (xi, yi) = ((x.floor() as usize).min(w - 2), (y.floor() as usize).min(h - 2));
        let n = [px[yi * w + xi], px[yi * w + xi + 1], px[(yi + 1) * w + xi], px[(yi + 1) * w + xi + 1]];
        let d = (*n.iter().max().unwrap() - *n.iter().min().unwrap()) as f64;
        let err = (q as f64 / 16.0 - bilinear_f64(&px, w, h, x, y)).abs();
        prop_assert!(err <= 2.0 * d / 512.0 + 1.0 / 32.0 + 1e-9, "error {err} levels, neighbours {n:?}");
    }

    #[test]
    fn dots_match_oracle((a, p, q) in (0usize..600).prop_flat_map(|n| {
        let (sample, sd) = (super::SAMPLE_MAX as i16, super::SD_MAX as i16);
        let vec = |m: i16| proptest::collection::vec(-m..=m, n);
        (vec(sample), vec(sd), vec(sd))
    })) {
        let planes = [&a[..], &p[..], &q[..]];
        agree::<i64>(4, |o| scalar::dots(&a, &planes, o), |o| lanes::dots(&a, &planes, o), &format!("dots of {}", a.len()));
    }
}

#[test]
fn correlate_agrees_on_every_length_and_shift_count_and_at_its_budget() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(8);
    for n in (0..70).chain([DOT_U8_ROUNDS - 1, DOT_U8_ROUNDS]) {
        for shifts in [0, 1, 2, 7, 8, 9, 16, 23, 64] {
            let a: Vec<u16> = (0..n).map(|_| rng.random::<u8>() as u16).collect();
            let b: Vec<u16> = (0..(n + shifts).saturating_sub(1) + n % 2).map(|_| rng.random::<u8>() as u16).collect();
            let (mut fast, mut oracle) = (vec![1u32; shifts], vec![2u32; shifts]);
            lanes::correlate(&a, &b, &mut fast);
            scalar::correlate(&a, &b, &mut oracle);
            assert_eq!(fast, oracle, "random, {n} long, {shifts} shifts");
            let full = vec![255u16; n + shifts];
            lanes::correlate(&full[..n], &full, &mut fast);
            assert!(fast.iter().all(|&v| v as u64 == 65025 * n as u64), "every product at its largest, {n}");
        }
    }
}

#[test]
fn dot_u8_agrees_on_every_length_and_at_its_budget() {
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    for n in (0..200).chain([DOT_U8_ROUNDS - 1, DOT_U8_ROUNDS, 3 * DOT_U8_ROUNDS + 17]) {
        let a: Vec<u8> = (0..n).map(|_| rng.random()).collect();
        let b: Vec<u8> = (0..n + n % 3).map(|_| rng.random()).collect();
        assert_eq!(lanes::dot_u8(&a, &b), scalar::dot_u8(&a, &b), "random, {n}");
        let full = vec![255u8; n];
        assert_eq!(lanes::dot_u8(&full, &full), 65025 * n as u64, "every product at its largest, {n}");
    }
}

#[test]
fn dots_extremes_agree() {
    // The bit budget's worst case: every product at its largest, one sign, over many blocks
    // (with a short last block).
    for n in [0, 1, 7, 8, 127, 128, 129, 1000] {
        for sign in [1i16, -1] {
            let a = vec![sign * super::SAMPLE_MAX as i16; n];
            let p = vec![super::SD_MAX as i16; n];
            let planes = [&p[..], &a[..]];
            agree::<i64>(3, |o| scalar::dots(&a, &planes, o), |o| lanes::dots(&a, &planes, o), &format!("dots extremes {n}"));
        }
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
        assert_eq!(lanes::brief_bits(&sums, 300, &BriefPattern::new(pairs)), want, "bits {less:?}");
    }
    // Equal sums are not less; the extremes of u16 compare correctly.
    let flat = vec![u16::MAX; 9];
    let pairs = [[-4, 4]; BRIEF_BITS];
    assert_eq!(lanes::brief_bits(&flat, 4, &BriefPattern::new(pairs)), [0; 4]);
    let ends = [0, 0, 0, 0, 0, 0, 0, 0, u16::MAX];
    assert_eq!(lanes::brief_bits(&ends, 4, &BriefPattern::new(pairs)), [u64::MAX; 4]);
    assert_eq!(scalar::brief_bits(&ends, 4, &pairs), [u64::MAX; 4]);
}

#[test]
fn brief_offsets_leaving_the_sums_panic_on_both_paths() {
    // One offset of the 512 past either end: a panic, never a read outside the sums.
    let sums = [7u16; 9];
    for (centre, bad) in [(4, 5), (4, -5), (0, -1), (8, 1)] {
        let mut pairs = [[0, 0]; BRIEF_BITS];
        pairs[BRIEF_BITS / 2][1] = bad;
        let lanes = std::panic::catch_unwind(|| lanes::brief_bits(&sums, centre, &BriefPattern::new(pairs)));
        let scalar = std::panic::catch_unwind(|| scalar::brief_bits(&sums, centre, &pairs));
        assert!(lanes.is_err() && scalar.is_err(), "centre {centre}, offset {bad}");
    }
    let edges = [[-4, 4]; BRIEF_BITS];
    assert_eq!(lanes::brief_bits(&sums, 4, &BriefPattern::new(edges)), [0; 4], "offsets reaching both ends exactly");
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
        prop_assert_eq!(scalar::brief_bits(&sums, centre, &pairs), lanes::brief_bits(&sums, centre, &BriefPattern::new(pairs)));
    }

    #[test]
    fn hamming_many_matches_oracle(query in any::<[u64; 4]>(), set in proptest::collection::vec(any::<[u64; 4]>(), 0..40)) {
        agree::<u32>(set.len(), |o| scalar::hamming_many(&query, &set, o), |o| lanes::hamming_many(&query, &set, o), "hamming_many");
    }
}
