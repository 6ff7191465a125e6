//! The screen the UI draws on. The UI draws into a [`Canvas`] in one fixed layout; each
//! [`Screen`] converts that to its own pixel format on [`Screen::present`].

use crate::raster::Raster;

/// What the UI draws into: screen-sized, 4 bytes a pixel in memory order B, G, R, X (DRM
/// `XRGB8888`, the usual 32 bpp fbdev layout), rows packed.
pub type Canvas = Raster<4>;

/// A screen: an fbdev framebuffer, or an in-memory one that writes what it shows as PNGs.
pub trait Screen {
    /// Visible width and height in pixels.
    fn size(&self) -> (usize, usize);
    /// The buffer to draw the next picture into (screen-sized).
    fn canvas(&mut self) -> &mut Canvas;
    /// Shows what was drawn into the canvas.
    fn present(&mut self) -> Result<(), ScreenError>;
}

/// Errors of the screen.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ScreenError {}
