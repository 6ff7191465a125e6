//! Layouts byte by byte, strides, bad buffers, and every fast row converter against its
//! oracle (property tests on random rows and frames, on every target).

use super::*;

fn one(data: &[u8], stride: usize) -> [Plane<'_>; 1] {
    [Plane { data, stride }]
}

#[test]
fn rgb_layouts_byte_by_byte() {
    // One red-ish pixel (R=200, G=100, B=50) in each layout.
    let cases: [(PixelFormat, &[u8]); 3] = [
        (PixelFormat::Bgr888, &[200, 100, 50]),
        (PixelFormat::Rgb888, &[50, 100, 200]),
        (PixelFormat::Xrgb8888, &[50, 100, 200, 0]),
    ];
    for (f, bytes) in cases {
        let img = to_rgb(f, 1, 1, &one(bytes, bytes.len())).unwrap();
        assert_eq!(img.pixel(0, 0), [200, 100, 50], "{f:?}");
    }
    // Pure red in RGB565 is 0xF800, stored little endian.
    let img = to_rgb(PixelFormat::Rgb565, 1, 1, &one(&[0x00, 0xf8], 2)).unwrap();
    assert_eq!(img.pixel(0, 0), [255, 0, 0]);
}

#[test]
fn encode_then_decode_round_trips() {
    let img = Rgb::from_fn(5, 3, |x, y| [(x * 50) as u8, (y * 100) as u8, 77]);
    for f in [PixelFormat::Bgr888, PixelFormat::Rgb888, PixelFormat::Xrgb8888] {
        let bytes = from_rgb(f, &img).unwrap();
        assert_eq!(to_rgb(f, 5, 3, &one(&bytes, 5 * f.bytes_per_pixel())).unwrap(), img, "{f:?}");
    }
    // RGB565 keeps the top 5/6/5 bits: each channel within 8 (red, blue) or 4 (green).
    let bytes = from_rgb(PixelFormat::Rgb565, &img).unwrap();
    let back = to_rgb(PixelFormat::Rgb565, 5, 3, &one(&bytes, 10)).unwrap();
    for (a, b) in img.as_slice().iter().zip(back.as_slice()) {
        assert!((*a as i32 - *b as i32).abs() <= 8);
    }
}

#[test]
fn yuv_reference_colours() {
    // BT.601 limited range: Y=16 black, Y=235 white, (81, 90, 240) is red.
    assert_eq!(yuv_to_rgb(16, 128, 128), [0, 0, 0]);
    assert_eq!(yuv_to_rgb(235, 128, 128), [255, 255, 255]);
    let [r, g, b] = yuv_to_rgb(81, 90, 240);
    assert!(r >= 253 && g <= 2 && b <= 2, "{r} {g} {b}");
}

#[test]
fn yuyv_and_nv12_agree_with_strides() {
    // 4x2 image; rows padded to a stride of 12 bytes (YUYV) and 6 (NV12).
    let ys = [16u8, 60, 120, 235, 40, 80, 160, 200];
    let (u, v) = (90u8, 240u8);
    let mut yuyv = vec![0u8; 12 * 2];
    for r in 0..2 {
        for p in 0..2 {
            let o = r * 12 + p * 4;
            yuyv[o..o + 4].copy_from_slice(&[ys[r * 4 + p * 2], u, ys[r * 4 + p * 2 + 1], v]);
        }
    }
    let mut luma = vec![0u8; 6 * 2];
    luma[..4].copy_from_slice(&ys[..4]);
    luma[6..10].copy_from_slice(&ys[4..]);
    let chroma = [u, v, u, v, 9, 9];
    let a = to_rgb(PixelFormat::Yuyv, 4, 2, &one(&yuyv, 12)).unwrap();
    let nv12 = [Plane { data: &luma, stride: 6 }, Plane { data: &chroma, stride: 6 }];
    let b = to_rgb(PixelFormat::Nv12, 4, 2, &nv12).unwrap();
    assert_eq!(a, b);
    assert_eq!(a.pixel(3, 0), yuv_to_rgb(235, u, v));
    let g = to_gray(PixelFormat::Nv12, 4, 2, &nv12).unwrap();
    assert_eq!(g, to_gray(PixelFormat::Yuyv, 4, 2, &one(&yuyv, 12)).unwrap());
    assert_eq!((g.pixel(0, 0), g.pixel(3, 0)), ([0], [255]));
}

#[test]
fn bad_buffers_are_errors() {
    let short = [0u8; 5];
    assert!(matches!(to_rgb(PixelFormat::Bgr888, 2, 1, &one(&short, 6)), Err(RasterError::BufferSize { .. })));
    assert!(matches!(to_rgb(PixelFormat::Bgr888, 2, 1, &one(&short, 2)), Err(RasterError::BufferSize { .. })));
    assert!(matches!(to_rgb(PixelFormat::Yuyv, 3, 1, &one(&[0; 8], 8)), Err(RasterError::Layout { .. })));
    assert!(matches!(to_rgb(PixelFormat::Nv12, 2, 2, &one(&[0; 8], 2)), Err(RasterError::Layout { .. })));
    assert!(matches!(to_rgb(PixelFormat::Bgr888, usize::MAX, 2, &one(&short, 6)), Err(RasterError::TooLarge { .. })));
    assert!(from_rgb(PixelFormat::Nv12, &Rgb::new(2, 2)).is_err());
}

#[test]
fn y_to_gray_in_u16_lanes_is_exact() {
    // Every luma value: the fast kernel's halved u16 formula against the oracle's i32 one.
    let src: Vec<u8> = (0..=255).collect();
    let (mut a, mut b) = (vec![0; 256], vec![1; 256]);
    scalar::y_gray(&src, &mut a);
    lanes::y_gray(&src, &mut b);
    assert_eq!(a, b);
    assert_eq!((a[16], a[235], a[255]), (0, 255, 255));
}

#[test]
fn every_chroma_pair_agrees() {
    // All 65536 (U, V) pairs, each in a YUYV row and an NV12 row with luma from 0 to 255 in
    // steps of 5 plus the range limits: where the i16 regrouping would overflow or round
    // differently, it is at extreme chroma (python3 over all 2^24 triples agrees too).
    let ys: Vec<u8> = (0..=255).step_by(5).chain([1, 15, 16, 17, 234, 235, 236, 254]).collect();
    let ys: Vec<u8> = ys.iter().chain(&ys[..ys.len() % 2]).copied().collect(); // even count
    let w = ys.len();
    let (mut a, mut b) = (vec![0; 3 * w], vec![1; 3 * w]);
    let (mut yuyv, mut uv) = (vec![0; 2 * w], vec![0; w]);
    for u in 0..=255u8 {
        for v in 0..=255u8 {
            for (i, p) in ys.chunks_exact(2).enumerate() {
                yuyv[4 * i..4 * i + 4].copy_from_slice(&[p[0], u, p[1], v]);
                uv[2 * i..2 * i + 2].copy_from_slice(&[u, v]);
            }
            scalar::yuyv_rgb(&yuyv, &mut a);
            lanes::yuyv_rgb(&yuyv, &mut b);
            assert_eq!(a, b, "YUYV u {u} v {v}");
            lanes::nv12_rgb(&ys, &uv, &mut b);
            assert_eq!(a, b, "NV12 u {u} v {v}");
        }
    }
}

/// A frame in `format`, `w` x `h`, from `bytes` repeated, each row padded by `pad` bytes:
/// its planes and their stride.
fn frame(format: PixelFormat, w: usize, h: usize, pad: usize, bytes: &[u8]) -> Vec<(Vec<u8>, usize)> {
    let mut take = bytes.iter().copied().cycle();
    let mut plane = |row: usize, rows: usize| ((0..(row + pad) * rows).map(|_| take.next().unwrap_or(0)).collect(), row + pad);
    match format {
        PixelFormat::Nv12 => vec![plane(w, h), plane(w, h / 2)],
        f => vec![plane(w * f.bytes_per_pixel(), h)],
    }
}

const ALL: [PixelFormat; 6] = [PixelFormat::Yuyv, PixelFormat::Nv12, PixelFormat::Bgr888, PixelFormat::Rgb888, PixelFormat::Rgb565, PixelFormat::Xrgb8888];

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 64, ..Default::default() })]

    /// Whole frames, with strides wider than the rows, through both row converter sets:
    /// widths cross [`lanes::BLOCK`] and every vector width, with odd remainders.
    #[test]
    fn fast_conversions_equal_the_oracle(
        half_w in 1usize..(lanes::BLOCK + 20),
        half_h in 1usize..4,
        pad in 0usize..9,
        bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 1..4096),
    ) {
        let (w, h) = (2 * half_w, 2 * half_h);
        for f in ALL {
            let data = frame(f, w, h, pad, &bytes);
            let planes: Vec<Plane<'_>> = data.iter().map(|(d, stride)| Plane { data: d, stride: *stride }).collect();
            proptest::prop_assert_eq!(to_rgb(f, w, h, &planes).unwrap(), scalar::to_rgb(f, w, h, &planes).unwrap(), "{:?} rgb {}x{} pad {}", f, w, h, pad);
            proptest::prop_assert_eq!(to_gray(f, w, h, &planes).unwrap(), scalar::to_gray(f, w, h, &planes).unwrap(), "{:?} gray {}x{} pad {}", f, w, h, pad);
        }
    }

    /// Any picture through the RGB camera and screen layouts and back: exact for the 24 and
    /// 32-bit ones, within the bits RGB565 keeps (8 levels red and blue, 4 green) for it.
    #[test]
    fn rgb_layouts_round_trip_any_picture((w, h, px) in proptest::strategy::Strategy::prop_flat_map((1usize..40, 1usize..12), |(w, h)| (proptest::strategy::Just(w), proptest::strategy::Just(h), proptest::collection::vec(proptest::prelude::any::<u8>(), 3 * w * h)))) {
        let img = Rgb::from_vec(w, h, px).unwrap();
        for f in [PixelFormat::Bgr888, PixelFormat::Rgb888, PixelFormat::Xrgb8888] {
            let bytes = from_rgb(f, &img).unwrap();
            proptest::prop_assert_eq!(&to_rgb(f, w, h, &one(&bytes, w * f.bytes_per_pixel())).unwrap(), &img, "{:?}", f);
        }
        let bytes = from_rgb(PixelFormat::Rgb565, &img).unwrap();
        let back = to_rgb(PixelFormat::Rgb565, w, h, &one(&bytes, 2 * w)).unwrap();
        for (i, (a, b)) in img.as_slice().iter().zip(back.as_slice()).enumerate() {
            proptest::prop_assert!(a.abs_diff(*b) <= if i % 3 == 1 { 4 } else { 8 }, "channel {} of {}: {} back as {}", i % 3, i / 3, a, b);
        }
    }

    /// Rows of any length (odd ones too for the packed formats, which allow them).
    #[test]
    fn packed_rows_of_any_width_agree(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..700)) {
        let w3 = bytes.len() / 12 * 3;
        let (w, src3, src4) = (w3 / 3, &bytes[..w3], &bytes[..w3 / 3 * 4]);
        let (mut a, mut b) = (vec![0; w3], vec![1; w3]);
        scalar::packed_rgb::<3, 2, 0>(src3, &mut a);
        lanes::packed_rgb::<3, 2, 0>(src3, &mut b);
        proptest::prop_assert_eq!(&a, &b);
        scalar::packed_rgb::<4, 2, 0>(src4, &mut a);
        lanes::packed_rgb::<4, 2, 0>(src4, &mut b);
        proptest::prop_assert_eq!(&a, &b);
        let (mut a, mut b) = (vec![0; w], vec![1; w]);
        scalar::packed_gray::<3, 0, 2>(src3, &mut a);
        lanes::packed_gray::<3, 0, 2>(src3, &mut b);
        proptest::prop_assert_eq!(&a, &b);
        let gray = Rgb::from_vec(w, 1, src3.to_vec()).unwrap().to_gray();
        proptest::prop_assert_eq!(gray.as_slice(), &a[..]);
        scalar::packed_gray::<4, 2, 0>(src4, &mut a);
        lanes::packed_gray::<4, 2, 0>(src4, &mut b);
        proptest::prop_assert_eq!(&a, &b);
    }
}
