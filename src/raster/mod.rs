//! Images as the pipeline sees them: 8-bit planes of interleaved channels (`Gray`, `Rgb`).
//!
//! The types are deliberately plain (width, height, a `Vec<u8>` of `width * height * C`
//! bytes, rows packed with no padding) so every kernel can walk them as slices. Camera and
//! screen buffers, which have strides and other layouts, are converted at the edge
//! ([`format`](mod@format)). Coordinates follow DESIGN.md: pixel centres at integers, (0, 0) top-left.

pub mod format;
pub mod io;
pub mod pyramid;
pub mod resize;

pub use format::{Plane, PixelFormat};
pub use pyramid::Pyramid;
pub use resize::{resize, resize_rows, Filter};

/// Errors of the raster subsystem.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RasterError {
    /// `width * height * channels` does not fit in memory addressing.
    #[error("image size {width}x{height}x{channels} overflows")]
    TooLarge {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
        /// Channels per pixel.
        channels: usize,
    },
    /// A buffer's length does not match the size it is said to hold.
    #[error("{what}: buffer holds {len} bytes, {needed} needed")]
    BufferSize {
        /// What the buffer is (a format or plane name).
        what: &'static str,
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        len: usize,
    },
    /// A pixel format needs even dimensions (chroma subsampling) or a plane count it did not get.
    #[error("{format:?}: {reason} (image {width}x{height})")]
    Layout {
        /// The format.
        format: PixelFormat,
        /// What is wrong.
        reason: &'static str,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// An image has zero width or height where that means nothing.
    #[error("empty image ({width}x{height})")]
    Empty {
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// A file could not be read or decoded as an image.
    #[error("{path}: {}", decoder_said(source))]
    Decode {
        /// The file.
        path: std::path::PathBuf,
        /// What the decoder said.
        #[source]
        source: image::ImageError,
    },
    /// A file whose pixels decode but which stops before its format's end (a PNG's `IEND`
    /// chunk, a JPEG's end-of-image marker): cut short.
    #[error("{path}: the file ends before {end} (cut short)")]
    CutShort {
        /// The file.
        path: std::path::PathBuf,
        /// The end it lacks, in words (`its IEND chunk`).
        end: &'static str,
    },
    /// A file whose content starts as no image type does.
    #[error("{path}: not an image: its content starts as none of the types read ({})", io::READABLE)]
    NotAnImage {
        /// The file.
        path: std::path::PathBuf,
    },
    /// An image file of no bytes (a copy that failed, a name made in advance).
    #[error("{path}: the file is empty (0 bytes), not an image")]
    EmptyFile {
        /// The file.
        path: std::path::PathBuf,
    },
    /// An image could not be encoded.
    #[error("{path}: {source}")]
    Encode {
        /// The file being written.
        path: std::path::PathBuf,
        /// What the encoder said.
        #[source]
        source: image::ImageError,
    },
    /// The file name does not say PNG or JPEG.
    #[error("{path}: unknown image type (use .png, .jpg or .jpeg)")]
    UnknownExtension {
        /// The file.
        path: std::path::PathBuf,
    },
    /// The file is not a regular file of readable size.
    #[error(transparent)]
    File(#[from] crate::fsio::FsError),
    /// Writing the file failed.
    #[error("{path}: {}", crate::fsio::said(source))]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
}

/// What a decoder said, in words a user reads: a file too large for the memory limit, one
/// that ends before its pixels do (the decoder says `failed to fill whole buffer`), and a
/// PNG chunk's checksum without the chunk type's debug dump.
pub fn decoder_said(e: &image::ImageError) -> String {
    use image::error::{ImageError, LimitErrorKind};
    match e {
        ImageError::Limits(l) if matches!(l.kind(), LimitErrorKind::InsufficientMemory) => format!("too large to decode in the memory limit ({} MiB)", image::Limits::default().max_alloc.unwrap_or(0) >> 20),
        ImageError::IoError(io) if io.kind() == std::io::ErrorKind::UnexpectedEof => "the file ends before its pixels do (cut short)".into(),
        other => {
            let said = other.to_string();
            // The png crate ends a chunk's error with its `ChunkType { .. }` debug form.
            match said.find(" while decoding ChunkType {") {
                Some(i) => format!("{} (damaged)", &said[..i]),
                None => said,
            }
        }
    }
}

/// An 8-bit image with `C` interleaved channels, rows packed (stride = `width * C`).
#[derive(Clone, PartialEq, Eq)]
pub struct Raster<const C: usize> {
    width: usize,
    height: usize,
    data: Vec<u8>,
}

/// One channel: luma or any single plane.
pub type Gray = Raster<1>;
/// Three channels in R, G, B order.
pub type Rgb = Raster<3>;

impl<const C: usize> std::fmt::Debug for Raster<C> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Raster<{C}>({}x{})", self.width, self.height)
    }
}

/// `width * height * channels`, widened and checked before anything is allocated.
fn byte_len(width: usize, height: usize, channels: usize) -> Result<usize, RasterError> {
    width
        .checked_mul(height)
        .and_then(|n| n.checked_mul(channels))
        .ok_or(RasterError::TooLarge { width, height, channels })
}

impl<const C: usize> Raster<C> {
    /// A black image.
    ///
    /// # Panics
    /// When `width * height * C` overflows `usize` (use [`Raster::from_vec`] for sizes from input).
    pub fn new(width: usize, height: usize) -> Self {
        let len = byte_len(width, height, C).expect("image size overflows usize");
        Raster { width, height, data: vec![0; len] }
    }

    /// Wraps packed rows; the length must be exactly `width * height * C`.
    pub fn from_vec(width: usize, height: usize, data: Vec<u8>) -> Result<Self, RasterError> {
        let needed = byte_len(width, height, C)?;
        if data.len() != needed {
            return Err(RasterError::BufferSize { what: "raster", needed, len: data.len() });
        }
        Ok(Raster { width, height, data })
    }

    /// Builds an image from a function of (x, y).
    ///
    /// ```
    /// use painted_aperture::raster::Gray;
    /// let ramp = Gray::from_fn(4, 1, |x, _| [x as u8 * 10]);
    /// assert_eq!(ramp.as_slice(), &[0, 10, 20, 30]);
    /// ```
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> [u8; C]) -> Self {
        let mut img = Self::new(width, height);
        for y in 0..height {
            for (x, px) in img.row_mut(y).chunks_exact_mut(C).enumerate() {
                px.copy_from_slice(&f(x, y));
            }
        }
        img
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// True when the image has no pixels.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// All bytes, row after row.
    pub fn as_slice(&self) -> &[u8] {
        &self.data
    }

    /// All bytes, row after row, writable.
    pub fn as_mut_slice(&mut self) -> &mut [u8] {
        &mut self.data
    }

    /// The bytes, consuming the image.
    pub fn into_vec(self) -> Vec<u8> {
        self.data
    }

    /// Row `y` (`width * C` bytes).
    ///
    /// # Panics
    /// When `y >= height`.
    pub fn row(&self, y: usize) -> &[u8] {
        let n = self.width * C;
        &self.data[y * n..(y + 1) * n]
    }

    /// Row `y`, writable.
    ///
    /// # Panics
    /// When `y >= height`.
    pub fn row_mut(&mut self, y: usize) -> &mut [u8] {
        let n = self.width * C;
        &mut self.data[y * n..(y + 1) * n]
    }

    /// The pixel at (x, y).
    ///
    /// # Panics
    /// When (x, y) is outside the image.
    pub fn pixel(&self, x: usize, y: usize) -> [u8; C] {
        assert!(x < self.width && y < self.height, "pixel ({x}, {y}) outside {self:?}");
        let i = (y * self.width + x) * C;
        self.data[i..i + C].try_into().expect("slice of length C")
    }
}

impl<const C: usize> Raster<C> {
    /// The part `[x0, x1) x [y0, y1)`, copied.
    ///
    /// # Panics
    /// When the rectangle is not inside the image.
    pub fn crop(&self, x0: usize, y0: usize, x1: usize, y1: usize) -> Self {
        assert!(x0 <= x1 && y0 <= y1 && x1 <= self.width && y1 <= self.height, "crop outside {self:?}");
        let mut data = Vec::with_capacity((x1 - x0) * (y1 - y0) * C);
        for y in y0..y1 {
            data.extend_from_slice(&self.row(y)[x0 * C..x1 * C]);
        }
        Raster { width: x1 - x0, height: y1 - y0, data }
    }
}

impl Rgb {
    /// Luma by BT.601 weights in Q8 (77, 150, 29: they sum to 256, so white stays 255),
    /// rounded half up (`luma`, through the vector-friendly row converter).
    pub fn to_gray(&self) -> Gray {
        let mut out = Gray::new(self.width, self.height);
        format::lanes::packed_gray::<3, 0, 2>(&self.data, &mut out.data);
        out
    }
}

impl Gray {
    /// The same grey in all three channels.
    pub fn to_rgb(&self) -> Rgb {
        let data = self.data.iter().flat_map(|&v| [v, v, v]).collect();
        Rgb { width: self.width, height: self.height, data }
    }
}

/// BT.601 luma of one RGB pixel, Q8 weights, rounded half up; never exceeds 255.
#[inline(always)]
pub(crate) fn luma(r: u8, g: u8, b: u8) -> u8 {
    ((77 * r as u32 + 150 * g as u32 + 29 * b as u32 + 128) >> 8) as u8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn from_vec_checks_length() {
        assert!(Gray::from_vec(2, 2, vec![0; 4]).is_ok());
        assert!(matches!(Rgb::from_vec(2, 2, vec![0; 4]), Err(RasterError::BufferSize { .. })));
        assert!(matches!(Rgb::from_vec(usize::MAX, 2, vec![]), Err(RasterError::TooLarge { .. })));
    }

    #[test]
    fn luma_keeps_white_and_black() {
        assert_eq!(luma(255, 255, 255), 255);
        assert_eq!(luma(0, 0, 0), 0);
        let img = Rgb::from_fn(3, 1, |x, _| [x as u8 * 100; 3]);
        assert_eq!(img.to_gray().as_slice(), &[0, 100, 200]);
        assert_eq!(img.to_gray().to_rgb(), img);
    }
}
