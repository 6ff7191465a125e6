//! The real framebuffer, inside the emulated device (virtio-gpu `/dev/fb0`, 800x480x32;
//! `APERTURE_FB` names another): known pictures presented through the screen, then the
//! framebuffer memory read back through `read(2)` (not the screen's own mapping) and the
//! device's settings read again (which half it shows). Needs the console unbound from the
//! framebuffer (`echo 0 > /sys/class/vtconsole/vtcon1/bind`), or its cursor draws over the
//! picture. Built with the `device-test` feature only.

use painted_aperture::platform::screen::{open_fbdev, read_back, scalar, FbDevice, Fbdev, Screen};
use painted_aperture::raster::Rgb;

fn device() -> std::path::PathBuf {
    std::env::var_os("APERTURE_FB").unwrap_or_else(|| "/dev/fb0".into()).into()
}

#[test]
fn presents_known_pictures() {
    let path = device();
    let mut fb = open_fbdev(&path).unwrap_or_else(|e| panic!("{e}"));
    let layout = *fb.layout();
    let (w, h) = fb.size();
    eprintln!("{}: {w}x{h}, {} bpp, {}, line {} bytes, double-buffered: {}", path.display(), layout.bits_per_pixel(), layout.fields(), layout.stride(), fb.double_buffered());
    for round in 0..4u8 {
        // A different picture each round: gradients, a cross and the round in one corner.
        fb.canvas().as_mut_slice().chunks_exact_mut(4).enumerate().for_each(|(i, p)| {
            let (x, y) = (i % w, i / w);
            let cross = x == w / 2 || y == h / 2;
            p.copy_from_slice(&[(x * 255 / w) as u8 ^ round, (y * 255 / h) as u8, if cross { 255 } else { round * 60 }, 255]);
        });
        fb.present().unwrap_or_else(|e| panic!("{e}"));
        // What the picture must read back as: the oracle's conversion, read back alike.
        let mut want = vec![0u8; layout.bytes_needed((0, 0)).unwrap()];
        scalar::convert(fb.canvas(), &layout, &mut want, (0, 0));
        let want: Rgb = read_back(&layout, &want, (0, 0));
        let memory = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: read: {e}", path.display()));
        let origin = fb.shown_origin();
        let got = read_back(&layout, &memory, origin);
        let wrong = want.as_slice().chunks_exact(3).zip(got.as_slice().chunks_exact(3)).filter(|(a, b)| a != b).count();
        assert_eq!(wrong, 0, "round {round}: {wrong} pixels differ at {origin:?}");
        // The device shows the buffer the screen says it does.
        let now = Fbdev::open(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((now.info().xoffset as usize, now.info().yoffset as usize), origin, "round {round}: the device shows another buffer");
    }
}
