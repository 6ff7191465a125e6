//! The pixel layout of fbdev memory, and the one conversion from the [`Canvas`] into it.
//!
//! A layout is what the kernel's `fb_var_screeninfo` and `fb_fix_screeninfo` say: bits per
//! pixel, where red, green, blue (and alpha, `transp`) sit in a pixel value, and the bytes
//! from one line to the next (`line_length`, which may exceed the visible width). A pixel
//! value is stored little endian, the CPU's order on every device this runs on.
//!
//! [`convert`] works on a plain byte buffer, so the device's mapped memory and the in-memory
//! twin ([`super::MemoryFramebuffer`]) run exactly the same code. Each channel keeps its top
//! `length` bits (truncation, no dithering: the viewfinder changes every frame, so dithering
//! patterns would only crawl). The fast paths are the canvas's own layout (row copies) and
//! RGB565 (the N900's); any other layout of 1- to 8-bit channels is one general kernel with
//! the shifts as data. All three are checked bit for bit against [`super::scalar::convert`].

use super::{lanes, Canvas, Unsupported};
use crate::raster::Rgb;

/// Where one channel sits in a pixel value: `length` bits from bit `offset` (0 = least
/// significant), as in `struct fb_bitfield`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Field {
    /// First bit.
    pub offset: u32,
    /// Bits (0: the channel is absent).
    pub length: u32,
}

impl Field {
    /// `length` bits from bit `offset`.
    pub const fn new(offset: u32, length: u32) -> Self {
        Field { offset, length }
    }

    /// The field's bits in a pixel value.
    pub fn mask(self) -> u32 {
        if self.length == 0 {
            0
        } else {
            (u32::MAX >> (32 - self.length)) << self.offset
        }
    }
}

/// The red, green, blue and alpha fields of a layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fields {
    /// Red.
    pub red: Field,
    /// Green.
    pub green: Field,
    /// Blue.
    pub blue: Field,
    /// Alpha (`transp`); every conversion writes it opaque (all ones). Length 0 when absent.
    pub transp: Field,
}

impl std::fmt::Display for Fields {
    /// `r5@11 g6@5 b5@0` (length @ offset), then the alpha field when there is one.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (r, g, b, a) = (self.red, self.green, self.blue, self.transp);
        write!(f, "r{}@{} g{}@{} b{}@{}", r.length, r.offset, g.length, g.offset, b.length, b.offset)?;
        if a.length > 0 {
            write!(f, " a{}@{}", a.length, a.offset)?;
        }
        Ok(())
    }
}

/// The conversion a layout takes: chosen once, when the layout is checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Packing {
    /// 32 bpp, red at 16, green at 8, blue at 0, no alpha: the canvas's own bytes.
    Copy,
    /// 16 bpp, red 5 bits at 11, green 6 at 5, blue 5 at 0.
    Rgb565,
    /// Anything else: per channel, the top `8 - drop` bits shifted to `offset`.
    General(Shifts),
}

/// The general kernel's parameters: per canvas channel (blue, green, red: the canvas's byte
/// order) the bits dropped and the offset, the always-set bits (alpha) and the bits copied
/// from the canvas's X byte (bits 24..32 when no field uses them, else none).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shifts {
    /// Low bits dropped from each 8-bit channel, blue, green, red.
    pub drop: [u32; 3],
    /// Bit offset of each channel's kept bits, blue, green, red.
    pub offset: [u32; 3],
    /// Bits set in every pixel (the alpha field).
    pub ones: u32,
    /// Bits taken from the canvas pixel as it is (its X byte), when free.
    pub keep: u32,
}

/// The memory layout of a framebuffer: visible size, line length, bits per pixel and fields.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FbLayout {
    width: usize,
    height: usize,
    stride: usize,
    bits_per_pixel: u32,
    fields: Fields,
    packing: Packing,
}

/// The padding byte of a 32-bit pixel: bits 24..32.
const TOP_BYTE: u32 = 0xff00_0000;

fn shifts_of(bits_per_pixel: u32, f: &Fields) -> Shifts {
    let ch = [f.blue, f.green, f.red];
    let used = f.red.mask() | f.green.mask() | f.blue.mask() | f.transp.mask();
    Shifts {
        drop: ch.map(|f| 8 - f.length),
        offset: ch.map(|f| f.offset),
        ones: f.transp.mask(),
        keep: if bits_per_pixel == 32 && used & TOP_BYTE == 0 { TOP_BYTE } else { 0 },
    }
}

impl FbLayout {
    /// Checks and wraps a layout: 16, 24 or 32 bits per pixel; red, green and blue each 1 to
    /// 8 bits inside the pixel, not overlapping each other or alpha; a line of at least
    /// `width` pixels; a non-empty size.
    pub fn new(width: usize, height: usize, stride: usize, bits_per_pixel: u32, fields: Fields) -> Result<Self, Unsupported> {
        if ![16, 24, 32].contains(&bits_per_pixel) {
            return Err(Unsupported::Depth { bits_per_pixel });
        }
        if width == 0 || height == 0 {
            return Err(Unsupported::Empty { width, height });
        }
        let channels = [("red", fields.red), ("green", fields.green), ("blue", fields.blue), ("transp", fields.transp)];
        let mut used = 0u32;
        for (i, (channel, f)) in channels.into_iter().enumerate() {
            let colour = i < 3;
            let fits = f.offset.checked_add(f.length).is_some_and(|end| end <= bits_per_pixel);
            if !fits || (colour && !(1..=8).contains(&f.length)) || f.length > 8 {
                return Err(Unsupported::Field { channel, field: f, bits_per_pixel });
            }
            if used & f.mask() != 0 {
                return Err(Unsupported::Overlap { fields });
            }
            used |= f.mask();
        }
        let bytes = bits_per_pixel as usize / 8;
        let needed = width.checked_mul(bytes).ok_or(Unsupported::Stride { stride, needed: usize::MAX })?;
        if stride < needed {
            return Err(Unsupported::Stride { stride, needed });
        }
        let packing = if bits_per_pixel == 32 && fields.transp.length == 0 && (fields.red, fields.green, fields.blue) == (Field::new(16, 8), Field::new(8, 8), Field::new(0, 8)) {
            Packing::Copy
        } else if bits_per_pixel == 16 && fields.transp.length == 0 && (fields.red, fields.green, fields.blue) == (Field::new(11, 5), Field::new(5, 6), Field::new(0, 5)) {
            Packing::Rgb565
        } else {
            Packing::General(shifts_of(bits_per_pixel, &fields))
        };
        Ok(FbLayout { width, height, stride, bits_per_pixel, fields, packing })
    }

    /// XRGB8888 (memory order B, G, R, X), the canvas's own layout, rows packed.
    pub fn xrgb8888(width: usize, height: usize) -> Self {
        Self::new(width, height, width * 4, 32, Fields { red: Field::new(16, 8), green: Field::new(8, 8), blue: Field::new(0, 8), transp: Field::default() }).expect("XRGB8888 is a valid layout")
    }

    /// RGB565 (a little-endian u16, red in the top bits), rows packed.
    pub fn rgb565(width: usize, height: usize) -> Self {
        Self::new(width, height, width * 2, 16, Fields { red: Field::new(11, 5), green: Field::new(5, 6), blue: Field::new(0, 5), transp: Field::default() }).expect("RGB565 is a valid layout")
    }

    /// Visible width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Visible height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Bytes from one line to the next.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// Bits per pixel: 16, 24 or 32.
    pub fn bits_per_pixel(&self) -> u32 {
        self.bits_per_pixel
    }

    /// Bytes per pixel: 2, 3 or 4.
    pub fn bytes_per_pixel(&self) -> usize {
        self.bits_per_pixel as usize / 8
    }

    /// The channel fields.
    pub fn fields(&self) -> Fields {
        self.fields
    }

    #[cfg(test)]
    pub(super) fn packing(&self) -> Packing {
        self.packing
    }

    /// The general kernel's parameters for this layout (whatever path it takes).
    #[cfg(test)]
    pub(super) fn shifts(&self) -> Shifts {
        shifts_of(self.bits_per_pixel, &self.fields)
    }

    /// Bytes a buffer needs to hold a visible picture whose top-left pixel is at `origin`
    /// (column, line) of the memory: up to the end of its last visible pixel. `None` on
    /// overflow.
    pub fn bytes_needed(&self, origin: (usize, usize)) -> Option<usize> {
        let last = origin.1.checked_add(self.height - 1)?.checked_mul(self.stride)?;
        let end = origin.0.checked_add(self.width)?.checked_mul(self.bytes_per_pixel())?;
        if end > self.stride {
            return None; // a line would run into the next one
        }
        last.checked_add(end)
    }

    /// The byte where the picture at `origin` starts.
    fn start(&self, origin: (usize, usize)) -> usize {
        origin.1 * self.stride + origin.0 * self.bytes_per_pixel()
    }
}

/// Converts the canvas into framebuffer memory `dst` laid out as `layout`, its top-left
/// pixel at `origin` (column, line: the device's `xoffset`, `yoffset`). Bytes outside the
/// visible picture (the rest of each line, other lines) are left alone.
///
/// Each pixel value is: the top `length` bits of each 8-bit channel at its `offset`; alpha
/// all ones; bits 24..32 of a 32-bit pixel that no field uses copied from the canvas's X
/// byte (so the canvas's own layout is a row copy); every other bit zero. Stored little
/// endian, `bits_per_pixel / 8` bytes.
///
/// # Panics
/// When the canvas's size differs from the layout's, or `dst` is shorter than
/// [`FbLayout::bytes_needed`] at `origin` (the screens check both when they are opened).
pub fn convert(canvas: &Canvas, layout: &FbLayout, dst: &mut [u8], origin: (usize, usize)) {
    let (w, h) = (layout.width, layout.height);
    assert_eq!((canvas.width(), canvas.height()), (w, h), "canvas size differs from the framebuffer's");
    let needed = layout.bytes_needed(origin).expect("picture position overflows");
    assert!(dst.len() >= needed, "framebuffer memory of {} bytes, {needed} needed", dst.len());
    let (start, bytes) = (layout.start(origin), layout.bytes_per_pixel());
    for y in 0..h {
        let src = canvas.row(y);
        let out = &mut dst[start + y * layout.stride..][..w * bytes];
        match layout.packing {
            Packing::Copy => out.copy_from_slice(src),
            Packing::Rgb565 => lanes::pack_rgb565(src, out),
            Packing::General(s) => match bytes {
                2 => lanes::pack_fields::<2>(src, &s, out),
                3 => lanes::pack_fields::<3>(src, &s, out),
                _ => lanes::pack_fields::<4>(src, &s, out),
            },
        }
    }
}

/// Reads back the visible picture at `origin` of framebuffer memory `src`: each channel's
/// bits widened to 8 by repeating them from the top (so 5-bit 31 is 255 and 0 is 0, and a
/// converted canvas whose channels fit the fields reads back exactly). For tests and the
/// device check; not a hot path.
///
/// # Panics
/// When `src` is shorter than [`FbLayout::bytes_needed`] at `origin`.
pub fn read_back(layout: &FbLayout, src: &[u8], origin: (usize, usize)) -> Rgb {
    let needed = layout.bytes_needed(origin).expect("picture position overflows");
    assert!(src.len() >= needed, "framebuffer memory of {} bytes, {needed} needed", src.len());
    let (start, bytes) = (layout.start(origin), layout.bytes_per_pixel());
    let channel = |v: u32, f: Field| widen((v >> f.offset) & (f.mask() >> f.offset), f.length);
    let f = layout.fields;
    Rgb::from_fn(layout.width, layout.height, |x, y| {
        let at = start + y * layout.stride + x * bytes;
        let mut le = [0u8; 4];
        le[..bytes].copy_from_slice(&src[at..at + bytes]);
        let v = u32::from_le_bytes(le);
        [channel(v, f.red), channel(v, f.green), channel(v, f.blue)]
    })
}

/// `bits`, a `length`-bit channel value (1 to 8 bits), widened to 8 bits by repeating its
/// bits from the top (5-bit 31 is 255, 0 is 0, 16 is 132).
pub(super) fn widen(bits: u32, length: u32) -> u8 {
    let mut out = 0u32;
    let mut filled = 0;
    while filled < 8 {
        out |= (bits << 8) >> (length + filled);
        filled += length;
    }
    out as u8
}
