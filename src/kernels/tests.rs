//! Each vector-friendly kernel against its scalar oracle, on sizes that hit every border case
//! (1-pixel, odd, even, wider than a vector) and random contents. Runs on every target.

use proptest::prelude::*;

use super::{lanes, pyr_down_size, scalar, Taps};
use crate::raster::resize::taps;
use crate::raster::Filter;

fn pyr_both<const C: usize>(src: &[u8], w: usize, h: usize) {
    let (ow, oh) = pyr_down_size(w, h);
    let mut a = vec![0; ow * oh * C];
    let mut b = vec![1; ow * oh * C];
    scalar::pyr_down(src, w, h, C, &mut a);
    lanes::pyr_down(src, w, h, C, &mut b);
    assert_eq!(a, b, "pyr_down {w}x{h}x{C}");
}

fn resample_both<const C: usize>(src: &[u8], xt: &Taps, yt: &Taps) {
    let n = xt.len() * yt.len() * C;
    let (mut a, mut b) = (vec![0; n], vec![1; n]);
    scalar::resample(src, xt, yt, C, &mut a);
    lanes::resample(src, xt, yt, C, &mut b);
    assert_eq!(a, b, "resample {}x{} -> {}x{} x{C}", xt.src_len(), yt.src_len(), xt.len(), yt.len());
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
