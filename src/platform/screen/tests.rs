//! Screens on their in-memory twins: the conversion into 16, 24 and 32 bpp layouts with
//! several bitfield orders, strides wider than a line and picture offsets (fast paths
//! against the oracle, bytes pinned by hand), panning, the PNG screen and the `--screen`
//! spec.

use proptest::prelude::*;

use super::*;
use crate::raster::{io, Rgb};

fn fields(r: (u32, u32), g: (u32, u32), b: (u32, u32), a: (u32, u32)) -> Fields {
    let f = |(offset, length)| Field::new(offset, length);
    Fields { red: f(r), green: f(g), blue: f(b), transp: f(a) }
}

/// Layouts seen on devices (and two odd ones): name, bits per pixel, fields.
fn layouts() -> Vec<(&'static str, u32, Fields)> {
    vec![
        ("RGB565", 16, fields((11, 5), (5, 6), (0, 5), (0, 0))),
        ("BGR565", 16, fields((0, 5), (5, 6), (11, 5), (0, 0))),
        ("XRGB1555", 16, fields((10, 5), (5, 5), (0, 5), (0, 0))),
        ("ARGB1555", 16, fields((10, 5), (5, 5), (0, 5), (15, 1))),
        ("RGB888", 24, fields((16, 8), (8, 8), (0, 8), (0, 0))),
        ("BGR888", 24, fields((0, 8), (8, 8), (16, 8), (0, 0))),
        ("XRGB8888", 32, fields((16, 8), (8, 8), (0, 8), (0, 0))),
        ("XBGR8888", 32, fields((0, 8), (8, 8), (16, 8), (0, 0))),
        ("ARGB8888", 32, fields((16, 8), (8, 8), (0, 8), (24, 8))),
        ("RGBX8888", 32, fields((24, 8), (16, 8), (8, 8), (0, 0))),
        ("565 in 32", 32, fields((20, 5), (9, 6), (1, 5), (0, 0))),
    ]
}

fn canvas_from(w: usize, h: usize, bytes: &[u8]) -> Canvas {
    Canvas::from_fn(w, h, |x, y| std::array::from_fn(|c| bytes[((y * w + x) * 4 + c) % bytes.len()]))
}

/// Converts with the fast path and the oracle into memory pre-filled with different
/// patterns and requires equal bytes inside the picture and untouched bytes outside it.
fn convert_both(canvas: &Canvas, layout: &FbLayout, origin: (usize, usize), lines: usize) {
    let len = layout.stride() * lines;
    let (mut fast, mut slow) = (vec![0xa5u8; len], vec![0xa5u8; len]);
    convert(canvas, layout, &mut fast, origin);
    scalar::convert(canvas, layout, &mut slow, origin);
    assert_eq!(fast, slow, "{layout:?} at {origin:?}");
    let bytes = layout.bytes_per_pixel();
    for (i, &b) in fast.iter().enumerate() {
        let (line, col) = (i / layout.stride(), i % layout.stride() / bytes);
        let inside = (origin.1..origin.1 + layout.height()).contains(&line) && (origin.0..origin.0 + layout.width()).contains(&col) && i % layout.stride() < (origin.0 + layout.width()) * bytes;
        if !inside {
            assert_eq!(b, 0xa5, "byte {i} outside the picture written ({layout:?})");
        }
    }
}

#[test]
fn fast_paths_are_chosen() {
    let (_, _, f565) = layouts()[0];
    let (_, _, fx) = layouts()[6];
    assert_eq!(FbLayout::new(4, 2, 8, 16, f565).unwrap().packing(), layout::Packing::Rgb565);
    assert_eq!(FbLayout::new(4, 2, 16, 32, fx).unwrap().packing(), layout::Packing::Copy);
    assert_eq!(FbLayout::rgb565(4, 2).packing(), layout::Packing::Rgb565);
    assert_eq!(FbLayout::xrgb8888(4, 2).packing(), layout::Packing::Copy);
    for (name, bpp, f) in layouts().into_iter().skip(1).filter(|(n, _, _)| *n != "XRGB8888") {
        assert!(matches!(FbLayout::new(4, 2, 16, bpp, f).unwrap().packing(), layout::Packing::General(_)), "{name}");
    }
}

#[test]
fn bytes_by_hand() {
    // One pixel R=255, G=128, B=1, X=7 in each layout, little endian.
    let canvas = Canvas::from_vec(1, 1, vec![1, 128, 255, 7]).unwrap();
    let want: [(&str, &[u8]); 11] = [
        ("RGB565", &[0x00, 0xfc]),   // 11111 100000 00000
        ("BGR565", &[0x1f, 0x04]),   // 00000 100000 11111
        ("XRGB1555", &[0x00, 0x7e]), // 0 11111 10000 00000
        ("ARGB1555", &[0x00, 0xfe]), // alpha set
        ("RGB888", &[1, 128, 255]),
        ("BGR888", &[255, 128, 1]),
        ("XRGB8888", &[1, 128, 255, 7]), // the canvas's own bytes, X included
        ("XBGR8888", &[255, 128, 1, 7]),
        ("ARGB8888", &[1, 128, 255, 255]),
        ("RGBX8888", &[0, 1, 128, 255]), // no free top byte: the padding is zero
        ("565 in 32", &[0x00, 0x40, 0xf0, 0x01]), // g 32 << 9, r 31 << 20: red reaches bit 24, no free byte
    ];
    for ((name, bpp, f), (wname, bytes)) in layouts().into_iter().zip(want) {
        assert_eq!(name, wname);
        let layout = FbLayout::new(1, 1, bpp as usize / 8, bpp, f).unwrap();
        let mut mem = vec![0u8; bpp as usize / 8];
        convert(&canvas, &layout, &mut mem, (0, 0));
        assert_eq!(mem, bytes, "{name}");
    }
}

#[test]
fn every_layout_with_wide_strides_and_offsets() {
    let bytes: Vec<u8> = (0..1009u32).map(|i| (i.wrapping_mul(2654435761) >> 13) as u8).collect();
    for (name, bpp, f) in layouts() {
        let bytes_pp = bpp as usize / 8;
        for (w, h, extra, origin) in [(1, 1, 0, (0, 0)), (37, 5, 0, (0, 0)), (37, 5, 13, (0, 0)), (16, 3, 7 * bytes_pp, (5, 2)), (33, 4, 3 * bytes_pp + 2, (3, 1))] {
            let layout = FbLayout::new(w, h, w * bytes_pp + extra, bpp, f).unwrap();
            convert_both(&canvas_from(w, h, &bytes), &layout, origin, h + origin.1 + 1);
        }
        // Colours the layout can hold read back exactly.
        let layout = FbLayout::new(9, 2, 9 * bytes_pp + 4, bpp, f).unwrap();
        let keep = |v: u8, field: Field| layout::widen(v as u32 >> (8 - field.length), field.length);
        let rgb = Rgb::from_fn(9, 2, |x, y| [(x * 29 + y * 71) as u8, (x * 53) as u8, (y * 97 + x) as u8]);
        let exact = Rgb::from_fn(9, 2, |x, y| {
            let [r, g, b] = rgb.pixel(x, y);
            [keep(r, f.red), keep(g, f.green), keep(b, f.blue)]
        });
        let canvas = Canvas::from_fn(9, 2, |x, y| {
            let [r, g, b] = exact.pixel(x, y);
            [b, g, r, 255]
        });
        let mut mem = vec![0u8; layout.stride() * 4];
        convert(&canvas, &layout, &mut mem, (0, 1));
        assert_eq!(read_back(&layout, &mem, (0, 1)), exact, "{name}");
    }
}

#[test]
fn fast_kernels_equal_the_general_one() {
    let bytes: Vec<u8> = (0..=255).collect();
    let canvas = canvas_from(64, 4, &bytes);
    for layout in [FbLayout::rgb565(64, 1), FbLayout::xrgb8888(64, 1)] {
        let n = 64 * layout.bytes_per_pixel();
        let (mut fast, mut general) = (vec![0u8; n], vec![1u8; n]);
        for y in 0..4 {
            let src = canvas.row(y);
            if layout.bytes_per_pixel() == 2 {
                lanes::pack_rgb565(src, &mut fast);
                lanes::pack_fields::<2>(src, &layout.shifts(), &mut general);
            } else {
                fast.copy_from_slice(src);
                lanes::pack_fields::<4>(src, &layout.shifts(), &mut general);
            }
            assert_eq!(fast, general, "{layout:?} row {y}");
        }
    }
}

#[test]
fn bad_layouts_say_which() {
    let f = layouts()[0].2;
    let msg = |e: Unsupported| e.to_string();
    assert_eq!(msg(FbLayout::new(4, 4, 8, 8, f).unwrap_err()), "8 bits per pixel (16, 24 and 32 are supported)");
    let ten = fields((20, 10), (10, 10), (0, 10), (0, 0));
    assert!(msg(FbLayout::new(4, 4, 16, 32, ten).unwrap_err()).starts_with("red bitfield of 10 bits at bit 20 in a 32-bit pixel"));
    let outside = fields((12, 5), (5, 6), (0, 5), (0, 0));
    assert!(matches!(FbLayout::new(4, 4, 8, 16, outside), Err(Unsupported::Field { channel: "red", .. })));
    let overlap = fields((10, 6), (5, 6), (0, 5), (0, 0));
    assert_eq!(msg(FbLayout::new(4, 4, 8, 16, overlap).unwrap_err()), "overlapping bitfields r6@10 g6@5 b5@0");
    assert_eq!(msg(FbLayout::new(4, 4, 7, 16, f).unwrap_err()), "line length 7 bytes, a visible line needs 8");
    assert!(matches!(FbLayout::new(0, 4, 8, 16, f), Err(Unsupported::Empty { .. })));
}

/// A 32 bpp twin of `w x h` with `lines` of virtual height, its pan step and resizability.
fn twin(w: u32, h: u32, lines: u32, ypanstep: u16, resizable: bool) -> MemoryFb {
    let mut info = FbInfo::packed(w, h, w * 4 + 8, 32, layouts()[6].2);
    info.yres_virtual = lines;
    info.smem_len = info.line_length * lines;
    info.ypanstep = ypanstep;
    MemoryFb::new(info).resizable(resizable)
}

fn paint(screen: &mut dyn Screen, value: u8) {
    screen.canvas().as_mut_slice().chunks_exact_mut(4).for_each(|p| p.copy_from_slice(&[value, value, value, 255]));
}

/// The grey level of a picture that is all one grey.
fn level(img: &Rgb) -> u8 {
    let v = img.as_slice()[0];
    assert!(img.as_slice().iter().all(|&b| b == v), "not a uniform picture");
    v
}

#[test]
fn pans_between_two_halves() {
    let mut fb = MemoryFramebuffer::new(twin(6, 4, 8, 1, false)).unwrap();
    assert!(fb.double_buffered());
    assert_eq!(fb.shown_origin(), (0, 0));
    let layout = *fb.layout();
    let half = |fb: &MemoryFramebuffer, y| level(&read_back(&layout, fb.device().memory(), (0, y)));
    for (i, expect_y) in [(1u8, 4), (2, 0), (3, 4)] {
        paint(&mut fb, i * 40);
        fb.present().unwrap();
        assert_eq!(fb.shown_origin(), (0, expect_y), "present {i}");
        assert_eq!(fb.device().info().yoffset as usize, expect_y, "present {i}: the device shows its half");
        assert_eq!(level(&fb.shown()), i * 40);
        assert_eq!(fb.device().pans(), i as usize);
    }
    // The hidden half still holds the picture before.
    assert_eq!(half(&fb, 0), 80);
}

#[test]
fn asks_for_room_to_pan_and_draws_directly_when_refused() {
    // A driver that grants a doubled virtual height: double-buffered, memory grown.
    let fb = MemoryFramebuffer::new(twin(6, 4, 4, 1, true)).unwrap();
    assert!(fb.double_buffered());
    assert_eq!(fb.device().info().yres_virtual, 8);
    assert_eq!(fb.device().memory().len(), 8 * (6 * 4 + 8));
    // One that refuses: direct, no pans.
    let mut fb = MemoryFramebuffer::new(twin(6, 4, 4, 1, false)).unwrap();
    assert!(!fb.double_buffered());
    paint(&mut fb, 99);
    fb.present().unwrap();
    paint(&mut fb, 77);
    fb.present().unwrap();
    assert_eq!((fb.shown_origin(), fb.device().pans()), ((0, 0), 0));
    assert_eq!(level(&fb.shown()), 77);
    // Room but no pan step: direct too, at the device's offsets.
    let mut dev = twin(6, 4, 9, 0, false);
    let mut info = dev.info().clone();
    info.yoffset = 3;
    dev = MemoryFb::new(info);
    let mut fb = MemoryFramebuffer::new(dev).unwrap();
    assert!(!fb.double_buffered());
    paint(&mut fb, 55);
    fb.present().unwrap();
    assert_eq!(fb.shown_origin(), (0, 3));
    assert_eq!(level(&read_back(fb.layout(), fb.device().memory(), (0, 3))), 55);
    assert_eq!(fb.device().memory()[..(6 * 4 + 8) * 3].iter().filter(|&&b| b != 0).count(), 0, "lines above the picture untouched");
}

#[test]
fn pan_steps_and_column_offsets() {
    // A pan step of 3 lines with 4 visible: the second picture starts at line 6.
    let mut fb = MemoryFramebuffer::new(twin(6, 4, 10, 3, false)).unwrap();
    paint(&mut fb, 10);
    fb.present().unwrap();
    assert_eq!(fb.shown_origin(), (0, 6));
    // Not enough room for the rounded-up second picture: direct.
    assert!(!MemoryFramebuffer::new(twin(6, 4, 9, 3, false)).unwrap().double_buffered());
    // A visible window starting at column 2 of a wider virtual screen, 16 bpp.
    let mut info = FbInfo::packed(4, 3, 8 * 2, 16, layouts()[0].2);
    (info.xres_virtual, info.xoffset, info.yres_virtual, info.smem_len) = (8, 2, 6, 16 * 6);
    let mut fb = MemoryFramebuffer::new(MemoryFb::new(info)).unwrap();
    assert_eq!(fb.shown_origin(), (2, 0));
    paint(&mut fb, 255);
    fb.present().unwrap();
    assert_eq!(fb.shown_origin(), (2, 3));
    let mem = fb.device().memory();
    let line = &mem[16 * 3..16 * 4];
    assert_eq!(line, [0, 0, 0, 0, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0]);
}

#[test]
fn unsupported_framebuffers_are_errors() {
    let err = |info: FbInfo| MemoryFramebuffer::new(MemoryFb::new(info)).unwrap_err().to_string();
    let mut info = FbInfo::packed(4, 4, 4, 8, layouts()[0].2);
    assert_eq!(err(info.clone()), "memory: unsupported framebuffer: 8 bits per pixel (16, 24 and 32 are supported)");
    info = FbInfo::packed(4, 4, 8, 16, layouts()[0].2);
    info.visual = 3; // FB_VISUAL_PSEUDOCOLOR: a palette
    assert!(err(info.clone()).contains("type 0, visual 3"));
    info.visual = FB_VISUAL_TRUECOLOR;
    info.smem_len = 20;
    assert_eq!(err(info), "memory: unsupported framebuffer: 20 bytes of framebuffer memory, 32 needed");
}

#[test]
fn png_screen_numbers_its_pictures() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("shots");
    let spec: ScreenSpec = format!("png:{}:5x3", out.display()).parse().unwrap();
    let mut screen = open(&spec).unwrap();
    assert_eq!(screen.size(), (5, 3));
    for i in 0..2u8 {
        screen.canvas().as_mut_slice().chunks_exact_mut(4).enumerate().for_each(|(k, p)| p.copy_from_slice(&[k as u8, i, 200, 9]));
        screen.present().unwrap();
    }
    let first = io::load_rgb(&out.join("0001.png")).unwrap();
    let second = io::load_rgb(&out.join("0002.png")).unwrap();
    assert_eq!((first.width(), first.height()), (5, 3));
    assert_eq!(first.pixel(4, 0), [200, 0, 4]);
    assert_eq!(second.pixel(2, 2), [200, 1, 12]);
    // A second screen on the same folder continues after the last picture, and removes the
    // temporary file of the picture a killed run was writing (only such a file).
    let (left, kept) = (out.join(".0003.png.0123456789abcdef.tmp"), [".0003.png.tmp", ".notes.0123456789abcdef.tmp", "0002.txt"]);
    std::fs::write(&left, b"half").unwrap();
    kept.iter().for_each(|k| std::fs::write(out.join(k), b"mine").unwrap());
    let mut again = PngScreen::new(&out, 5, 3).unwrap();
    assert_eq!(again.next_path(), out.join("0003.png"));
    assert!(left.exists(), "nothing removed before a picture is shown");
    again.present().unwrap();
    assert!(out.join("0003.png").exists() && !left.exists());
    assert!(kept.iter().all(|k| out.join(k).exists()));
    // A folder that cannot be made.
    let file = dir.path().join("file");
    std::fs::write(&file, b"x").unwrap();
    assert!(matches!(PngScreen::new(&file.join("sub"), 2, 2), Err(ScreenError::PngDir { .. })));
}

#[test]
fn specs() {
    let png = |d: &str, w, h| ScreenSpec::Png { dir: d.into(), width: w, height: h };
    let ok = |s: &str| s.parse::<ScreenSpec>().unwrap();
    assert_eq!(ok("/dev/fb0"), ScreenSpec::Fbdev("/dev/fb0".into()));
    assert_eq!(ok("png:out"), png("out", 800, 480));
    assert_eq!(ok("png:out:640x360"), png("out", 640, 360));
    assert_eq!(ok("png:/tmp/a:b"), png("/tmp/a:b", 800, 480));
    assert_eq!(ok("png:out:640X360"), png("out", 640, 360));
    let bad = |s: &str| s.parse::<ScreenSpec>().unwrap_err().to_string();
    assert_eq!(bad("fb0"), "--screen \"fb0\": expected /dev/fbN or png:DIR[:WxH]");
    assert_eq!(bad("png:"), "--screen \"png:\": png: needs a folder (png:DIR or png:DIR:WxH)");
    assert_eq!(bad("png::800x480"), "--screen \"png::800x480\": png: needs a folder (png:DIR or png:DIR:WxH)");
    // A size mistyped is refused, not made part of the folder's name.
    for size in ["0x480", "800x", "800", "99999x2", "8x8x8", "640,480", "640*480", "-5x10", "640x480 "] {
        assert!(bad(&format!("png:out:{size}")).ends_with("the size must be WxH, each 1 to 8192"), "{size}");
    }
}

#[test]
fn devices_that_are_not_framebuffers() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("fb9");
    let e = open(&ScreenSpec::Fbdev(missing.clone())).err().expect("no device");
    assert!(matches!(e, ScreenError::NoDevice { .. }));
    assert_eq!(e.to_string(), format!("{}: no such device", missing.display()));
    let file = dir.path().join("plain");
    std::fs::write(&file, [0u8; 64]).unwrap();
    let e = open(&ScreenSpec::Fbdev(file.clone())).err().expect("not a framebuffer");
    assert!(matches!(e, ScreenError::NotFramebuffer { .. }), "{e}");
    assert!(std::error::Error::source(&e).is_some(), "the OS error is kept");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    #[test]
    fn conversions_match_oracle(l in 0usize..11, w in 1usize..70, h in 1usize..5, extra in 0usize..20, ox in 0usize..4, oy in 0usize..3, bytes in proptest::collection::vec(any::<u8>(), 1..200)) {
        let (_, bpp, f) = layouts()[l];
        let b = bpp as usize / 8;
        let layout = FbLayout::new(w, h, (w + ox) * b + extra, bpp, f).unwrap();
        convert_both(&canvas_from(w, h, &bytes), &layout, (ox, oy), h + oy);
    }
}
