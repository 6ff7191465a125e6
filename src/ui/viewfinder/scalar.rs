//! The viewfinder's oracle, from the definition: the whole frame converted to RGB by
//! [`crate::raster::format::to_rgb`] (the conversion the session uses), then each canvas
//! pixel inside the fit's rectangle takes the image pixel [`Fit::to_image`] names, and every
//! other pixel the background. Slow on purpose; the tests hold [`super::Viewfinder`] to it.

use crate::platform::screen::Canvas;
use crate::raster::{format, PixelFormat, Plane, RasterError};
use crate::ui::{Color, Fit};

/// Draws the frame (`format`, `planes`, of `fit`'s image size) into its fit on the canvas
/// and clears the rest to `background`.
pub fn draw(canvas: &mut Canvas, fit: &Fit, format: PixelFormat, planes: &[Plane<'_>], background: Color) -> Result<(), RasterError> {
    let (w, h) = fit.image_size();
    let rgb = format::to_rgb(format, w, h, planes)?;
    for y in 0..canvas.height() {
        for x in 0..canvas.width() {
            let px = match fit.to_image(x as i32, y as i32) {
                Some((sx, sy)) => {
                    let [r, g, b] = rgb.pixel(sx, sy);
                    [b, g, r, 255]
                }
                None => background.bgrx(),
            };
            let i = (y * canvas.width() + x) * 4;
            canvas.as_mut_slice()[i..i + 4].copy_from_slice(&px);
        }
    }
    Ok(())
}
