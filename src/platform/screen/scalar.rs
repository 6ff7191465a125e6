//! The oracle of [`super::convert`]: each pixel alone, straight from the layout's fields.
//! Safe and plain; the tests hold the fast paths to it bit for bit.

use super::{Canvas, FbLayout};

/// [`super::convert`], from the definition: per pixel, each channel's top `length` bits at
/// its offset, alpha all ones, the free top byte of a 32-bit pixel from the canvas's X byte,
/// written little endian at `origin` + (x, y).
///
/// # Panics
/// As [`super::convert`].
pub fn convert(canvas: &Canvas, layout: &FbLayout, dst: &mut [u8], origin: (usize, usize)) {
    assert_eq!((canvas.width(), canvas.height()), (layout.width(), layout.height()), "canvas size");
    let f = layout.fields();
    let bytes = layout.bytes_per_pixel();
    let used = f.red.mask() | f.green.mask() | f.blue.mask() | f.transp.mask();
    for y in 0..layout.height() {
        for x in 0..layout.width() {
            let [b, g, r, pad] = canvas.pixel(x, y);
            let mut v = 0u32;
            for (c, field) in [(r, f.red), (g, f.green), (b, f.blue)] {
                v |= (c as u32 >> (8 - field.length)) << field.offset;
            }
            v |= f.transp.mask();
            if bytes == 4 && used >> 24 == 0 {
                v |= (pad as u32) << 24;
            }
            let at = (origin.1 + y) * layout.stride() + (origin.0 + x) * bytes;
            dst[at..at + bytes].copy_from_slice(&v.to_le_bytes()[..bytes]);
        }
    }
}
