//! The screen the UI draws on. The UI draws into a [`Canvas`] in one fixed layout; each
//! [`Screen`] converts that to its own pixel format on [`Screen::present`].
//!
//! Screens: an fbdev framebuffer ([`Framebuffer`] over [`Fbdev`], double-buffered by panning
//! where the device allows it), its in-memory twin ([`MemoryFramebuffer`], the same code over
//! a `Vec<u8>`), and [`PngScreen`], which writes each picture as a numbered PNG. [`open`]
//! makes the one a [`ScreenSpec`] (`--screen /dev/fbN | png:DIR[:WxH]`) names.
//!
//! The conversion into fbdev memory ([`convert`]) is one function over a byte buffer with
//! the device's layout; [`lanes`] holds its vector-friendly row kernels, [`scalar`] the oracle.

mod fbdev;
pub mod lanes;
mod layout;
mod png;
pub mod scalar;
#[cfg(test)]
mod tests;

use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::str::FromStr;

pub use fbdev::{FbDevice, FbInfo, Fbdev, Framebuffer, MemoryFb, MemoryFramebuffer, FB_TYPE_PACKED_PIXELS, FB_VISUAL_TRUECOLOR};
pub use layout::{convert, read_back, FbLayout, Field, Fields, Shifts};
pub use png::PngScreen;

use crate::raster::{Raster, RasterError};

/// What the UI draws into: screen-sized, 4 bytes a pixel in memory order B, G, R, X (DRM
/// `XRGB8888`, the usual 32 bpp fbdev layout), rows packed. The X byte is padding: the
/// drawing code writes 255 (opaque, should a device read it as alpha) and the screens
/// ignore it, except that a 32 bpp framebuffer with the same layout gets the bytes as they are.
pub type Canvas = Raster<4>;

/// A screen: an fbdev framebuffer, or an in-memory one that writes what it shows as PNGs.
pub trait Screen {
    /// Visible width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// The buffer to draw the next picture into (screen-sized). It keeps what was drawn
    /// after a present. Replacing it with a canvas of another size is a programming error
    /// (`present` panics).
    fn canvas(&mut self) -> &mut Canvas;
    /// Shows what was drawn into the canvas.
    fn present(&mut self) -> Result<(), ScreenError>;
}

/// Width and height of a `png:DIR` screen when the spec gives none: the N900's screen.
pub const DEFAULT_PNG_SIZE: (usize, usize) = (800, 480);
/// Largest width or height of a `png:DIR:WxH` screen.
pub const MAX_PNG_SIDE: usize = 8192;

/// Which screen to use: `--screen /dev/fbN | png:DIR[:WxH]`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ScreenSpec {
    /// An fbdev device (an absolute path, such as `/dev/fb0`).
    Fbdev(PathBuf),
    /// Numbered PNGs in a folder, at a size.
    Png {
        /// The folder.
        dir: PathBuf,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
}

impl FromStr for ScreenSpec {
    type Err = ScreenError;

    /// Parses `/dev/fbN` (any absolute path) or `png:DIR` (800x480) or `png:DIR:WxH`.
    ///
    /// ```
    /// use painted_aperture::platform::screen::ScreenSpec;
    /// let spec: ScreenSpec = "png:out:320x240".parse().unwrap();
    /// assert_eq!(spec, ScreenSpec::Png { dir: "out".into(), width: 320, height: 240 });
    /// assert!("fb0".parse::<ScreenSpec>().is_err());
    /// ```
    fn from_str(s: &str) -> Result<Self, ScreenError> {
        ScreenSpec::try_from(OsStr::new(s))
    }
}

impl TryFrom<&OsStr> for ScreenSpec {
    type Error = ScreenError;

    /// As [`FromStr`], keeping the path's bytes as given (a Linux file name need not be UTF-8).
    fn try_from(s: &OsStr) -> Result<Self, ScreenError> {
        let bad = |reason| ScreenError::Spec { spec: s.to_string_lossy().into_owned(), reason };
        let Some(rest) = s.as_bytes().strip_prefix(b"png:") else {
            return if s.as_bytes().starts_with(b"/") { Ok(ScreenSpec::Fbdev(s.into())) } else { Err(bad("expected /dev/fbN or png:DIR[:WxH]")) };
        };
        // A last `:` part that starts as a number does (`640x480`, or a mistyped `640,480`)
        // is the size, and must be one: a typo is not made part of the folder's name.
        let (dir, size) = match rest.iter().rposition(|&c| c == b':') {
            Some(i) if rest.get(i + 1).is_some_and(|&c| c.is_ascii_digit() || c == b'-' || c == b'+') => (&rest[..i], Some(&rest[i + 1..])),
            _ => (rest, None),
        };
        if dir.is_empty() {
            return Err(bad("png: needs a folder (png:DIR or png:DIR:WxH)"));
        }
        let (width, height) = match size {
            None => DEFAULT_PNG_SIZE,
            Some(size) => {
                let side = |v: &str| v.parse::<usize>().ok().filter(|&v| (1..=MAX_PNG_SIDE).contains(&v));
                let wh = std::str::from_utf8(size).ok().and_then(|size| size.split_once(['x', 'X']));
                wh.and_then(|(w, h)| side(w).zip(side(h))).ok_or(bad("the size must be WxH, each 1 to 8192"))?
            }
        };
        Ok(ScreenSpec::Png { dir: OsStr::from_bytes(dir).into(), width, height })
    }
}

/// Opens the screen `spec` names.
pub fn open(spec: &ScreenSpec) -> Result<Box<dyn Screen>, ScreenError> {
    Ok(match spec {
        ScreenSpec::Fbdev(path) => Box::new(open_fbdev(path)?),
        ScreenSpec::Png { dir, width, height } => Box::new(PngScreen::new(dir, *width, *height)?),
    })
}

/// Opens an fbdev device as a screen (the concrete type: tests read its memory back).
pub fn open_fbdev(path: &std::path::Path) -> Result<Framebuffer<Fbdev>, ScreenError> {
    Framebuffer::new(Fbdev::open(path)?)
}

/// Why a framebuffer's settings cannot be drawn to.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Unsupported {
    /// Not 16, 24 or 32 bits per pixel.
    #[error("{bits_per_pixel} bits per pixel (16, 24 and 32 are supported)")]
    Depth {
        /// Bits per pixel.
        bits_per_pixel: u32,
    },
    /// A channel outside the pixel, or of a length other than 1 to 8 bits.
    #[error("{channel} bitfield of {} bits at bit {} in a {bits_per_pixel}-bit pixel (channels of 1 to 8 bits inside the pixel are supported)", field.length, field.offset)]
    Field {
        /// `red`, `green`, `blue` or `transp`.
        channel: &'static str,
        /// Where it is.
        field: Field,
        /// Bits per pixel.
        bits_per_pixel: u32,
    },
    /// Two channels share bits.
    #[error("overlapping bitfields {fields}")]
    Overlap {
        /// The fields.
        fields: Fields,
    },
    /// Not packed-pixel true colour (a palette, planes, text, grey or FOURCC mode).
    #[error("type {fb_type}, visual {visual}, grayscale {grayscale}, msb_right {msb_right} (packed-pixel true colour is supported)")]
    Kind {
        /// `FB_TYPE_*` (0 is packed pixels).
        fb_type: u32,
        /// `FB_VISUAL_*` (2 is true colour).
        visual: u32,
        /// Non-zero for grey or FOURCC modes.
        grayscale: u32,
        /// A channel stored most significant bit on the right.
        msb_right: bool,
    },
    /// The line length is shorter than a visible line.
    #[error("line length {stride} bytes, a visible line needs {needed}")]
    Stride {
        /// Bytes per line.
        stride: usize,
        /// Bytes of a visible line.
        needed: usize,
    },
    /// The memory is smaller than the pictures it must hold.
    #[error("{len} bytes of framebuffer memory, {needed} needed")]
    Memory {
        /// Bytes of memory.
        len: usize,
        /// Bytes needed.
        needed: usize,
    },
    /// A zero width or height.
    #[error("empty screen ({width}x{height})")]
    Empty {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
}

/// Errors of the screen.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScreenError {
    /// The device does not exist.
    #[error("{}: no such device", path.display())]
    NoDevice {
        /// The device path.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The device exists but could not be opened read-write.
    #[error("{}: cannot open: {source}", path.display())]
    Open {
        /// The device path.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The device does not answer the framebuffer ioctls.
    #[error("{}: not a framebuffer ({source})", path.display())]
    NotFramebuffer {
        /// The device path.
        path: PathBuf,
        /// What the ioctl returned.
        #[source]
        source: std::io::Error,
    },
    /// The framebuffer's layout is not one this screen draws.
    #[error("{}: unsupported framebuffer: {problem}", path.display())]
    Unsupported {
        /// The device path (`memory` for the in-memory twin).
        path: PathBuf,
        /// What is unsupported.
        #[source]
        problem: Unsupported,
    },
    /// Mapping the framebuffer memory failed.
    #[error("{}: cannot map {len} bytes of framebuffer memory: {source}", path.display())]
    Map {
        /// The device path.
        path: PathBuf,
        /// Bytes asked for.
        len: usize,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// Panning to the new picture failed.
    #[error("{}: cannot pan to line {yoffset}: {source}", path.display())]
    Pan {
        /// The device path.
        path: PathBuf,
        /// The first line asked for.
        yoffset: u32,
        /// What the ioctl returned.
        #[source]
        source: std::io::Error,
    },
    /// The folder of a PNG screen could not be created, read or written to.
    #[error("--screen png:{}: {}", path.display(), crate::fsio::said(source))]
    PngDir {
        /// The folder.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// Writing a picture of a PNG screen failed.
    #[error("{}: cannot write the screen picture: {source}", path.display())]
    Png {
        /// The file.
        path: PathBuf,
        /// What went wrong.
        #[source]
        source: RasterError,
    },
    /// A `--screen` value that is neither `/dev/fbN` nor `png:DIR[:WxH]`.
    #[error("--screen {spec:?}: {reason}")]
    Spec {
        /// The value given.
        spec: String,
        /// What is wrong with it.
        reason: &'static str,
    },
}
