//! An RGB image (the detail still, the preview blend) shown in its [`Fit`]: resized once to
//! the shown size ([`crate::raster::resize`]: the area filter when shrinking, bilinear when
//! enlarging), then copied into the canvas on every redraw, so a screen that redraws on each
//! touch move (a dragged focus box) pays a row copy, not a resize.

use super::{draw, Color, Fit};
use crate::platform::screen::Canvas;
use crate::raster::{resize, Filter, Rgb};

/// An image resized to its place on the screen.
#[derive(Debug, Clone)]
pub struct FittedImage {
    fit: Fit,
    pixels: Rgb,
}

impl FittedImage {
    /// Resizes `img` to `fit`'s rectangle (`fit` made for `img`'s size).
    ///
    /// # Panics
    /// When `fit` was made for another image size.
    pub fn new(img: &Rgb, fit: Fit) -> Self {
        assert_eq!(fit.image_size(), (img.width(), img.height()), "fit made for another image size");
        let r = fit.rect();
        let (w, h) = (r.w as usize, r.h as usize);
        let pixels = if (w, h) == (img.width(), img.height()) {
            img.clone()
        } else if img.is_empty() {
            Rgb::new(w, h)
        } else {
            let filter = if w < img.width() || h < img.height() { Filter::Area } else { Filter::Bilinear };
            resize(img, w, h, filter)
        };
        FittedImage { fit, pixels }
    }

    /// Where the image goes (and the mappings for taps on it).
    pub fn fit(&self) -> &Fit {
        &self.fit
    }

    /// The resized pixels.
    pub fn pixels(&self) -> &Rgb {
        &self.pixels
    }

    /// Draws the image into its rectangle (clipped) and clears the rest of the canvas to
    /// `background`.
    pub fn draw(&self, canvas: &mut Canvas, background: Color) {
        let r = self.fit.rect();
        let bg = background.bgrx();
        let Some((x0, y0, x1, y1)) = r.clip(canvas.width(), canvas.height()) else {
            return draw::clear(canvas, background);
        };
        for y in 0..canvas.height() {
            let row = canvas.row_mut(y);
            if !(y0..y1).contains(&y) {
                draw::fill_pixels(row, bg);
                continue;
            }
            draw::fill_pixels(&mut row[..x0 * 4], bg);
            draw::fill_pixels(&mut row[x1 * 4..], bg);
            let row = row.as_chunks_mut::<4>().0;
            let sx = (x0 as i64 - r.x as i64) as usize;
            let src = &self.pixels.row((y as i64 - r.y as i64) as usize)[sx * 3..(sx + x1 - x0) * 3];
            for (d, s) in row[x0..x1].iter_mut().zip(src.as_chunks::<3>().0) {
                *d = [s[2], s[1], s[0], 255];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ui::Rect;

    #[test]
    fn draws_in_place_and_clears_around() {
        let img = Rgb::from_fn(2, 1, |x, _| if x == 0 { [255, 0, 0] } else { [0, 0, 255] });
        // 2x1 on a 6x5 canvas: 6x3, bars of 1 line above and below.
        let f = FittedImage::new(&img, Fit::screen(2, 1, 6, 5));
        assert_eq!(f.fit().rect(), Rect::new(0, 1, 6, 3));
        let mut c = Canvas::new(6, 5);
        c.as_mut_slice().fill(7);
        f.draw(&mut c, Color::rgb(1, 2, 3));
        assert_eq!(c.pixel(0, 0), [3, 2, 1, 255]);
        assert_eq!(c.pixel(5, 4), [3, 2, 1, 255]);
        assert_eq!(c.pixel(0, 2), [0, 0, 255, 255]); // red, as B, G, R, X
        assert_eq!(c.pixel(5, 2), [255, 0, 0, 255]); // blue
        // Shrinking averages (area filter): a 4x4 checkerboard to 2x2 is grey.
        let board = Rgb::from_fn(4, 4, |x, y| [if (x + y) % 2 == 0 { 255 } else { 0 }; 3]);
        let small = FittedImage::new(&board, Fit::screen(4, 4, 2, 2));
        assert!(small.pixels().as_slice().iter().all(|&v| v == 128 || v == 127), "{:?}", small.pixels().as_slice());
    }
}
