//! What the screen shows: the live viewfinder with the SPOTS overlay or the STREAM coverage
//! ring, the detail still for picking the focus region, and the preview blend. Everything
//! draws into a [`crate::platform::screen::Canvas`]; nothing here touches a device.
//!
//! The pieces are drawing primitives the capture screens are composed from: [`Fit`] (where
//! an image goes, and tap coordinates back to image pixels), the [`Viewfinder`] (a camera
//! frame converted and scaled in one pass), [`FittedImage`] (a still or the preview),
//! shapes ([`draw`]: rectangles, discs, rings, annulus sectors, each opaque or blended) and
//! [`text`] from a built-in bitmap font. All of them clip to the canvas and use integer
//! maths only, so a picture is the same on every target, pixel for pixel.

pub mod draw;
mod fit;
pub mod font;
mod image;
pub mod viewfinder;
pub mod views;

pub use draw::{clear, disc, fill_rect, rect_outline, ring, sector, Angle};
pub use fit::Fit;
pub use font::{text, text_size};
pub use image::FittedImage;
pub use viewfinder::Viewfinder;

/// An opaque colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Color {
    /// Red.
    pub r: u8,
    /// Green.
    pub g: u8,
    /// Blue.
    pub b: u8,
}

impl Color {
    /// Black.
    pub const BLACK: Color = Color::rgb(0, 0, 0);
    /// White.
    pub const WHITE: Color = Color::rgb(255, 255, 255);
    /// Middle grey.
    pub const GREY: Color = Color::rgb(128, 128, 128);
    /// Red.
    pub const RED: Color = Color::rgb(230, 40, 40);
    /// Green.
    pub const GREEN: Color = Color::rgb(40, 200, 80);
    /// Yellow.
    pub const YELLOW: Color = Color::rgb(250, 210, 40);

    /// A colour from its channels.
    pub const fn rgb(r: u8, g: u8, b: u8) -> Self {
        Color { r, g, b }
    }

    /// The colour as a canvas pixel: B, G, R, X (X = 255).
    pub const fn bgrx(self) -> [u8; 4] {
        [self.b, self.g, self.r, 255]
    }
}

/// How a shape covers the pixels it touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Paint {
    /// Replaces them with the colour.
    Solid(Color),
    /// Mixes the colour over them: `alpha / 255` of the colour (0 leaves them, 255 is
    /// [`Paint::Solid`]), rounded to nearest.
    Blend(Color, u8),
}

impl From<Color> for Paint {
    fn from(c: Color) -> Self {
        Paint::Solid(c)
    }
}

/// A rectangle of screen pixels: columns `x .. x + w`, lines `y .. y + h`. It may lie partly
/// or wholly off the canvas; drawing clips it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Rect {
    /// Left column.
    pub x: i32,
    /// Top line.
    pub y: i32,
    /// Width in pixels.
    pub w: u32,
    /// Height in pixels.
    pub h: u32,
}

impl Rect {
    /// The rectangle at (`x`, `y`) of `w x h` pixels.
    pub const fn new(x: i32, y: i32, w: u32, h: u32) -> Self {
        Rect { x, y, w, h }
    }

    /// True when pixel (`x`, `y`) is inside.
    pub fn contains(&self, x: i32, y: i32) -> bool {
        let (dx, dy) = (x as i64 - self.x as i64, y as i64 - self.y as i64);
        (0..self.w as i64).contains(&dx) && (0..self.h as i64).contains(&dy)
    }

    /// The part inside a `width x height` canvas as `(x0, y0, x1, y1)`, ends exclusive;
    /// `None` when nothing is inside.
    pub fn clip(&self, width: usize, height: usize) -> Option<(usize, usize, usize, usize)> {
        let span = |a: i32, len: u32, max: usize| {
            let (lo, hi) = ((a as i64).max(0), (a as i64 + len as i64).min(max as i64));
            (lo < hi).then_some((lo as usize, hi as usize))
        };
        let ((x0, x1), (y0, y1)) = (span(self.x, self.w, width)?, span(self.y, self.h, height)?);
        Some((x0, y0, x1, y1))
    }
}
