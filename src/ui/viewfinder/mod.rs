//! The live viewfinder: a camera frame, in the camera's pixel format, converted and scaled
//! into its [`Fit`] on the canvas in one pass, the rest of the canvas cleared.
//!
//! Scaling is nearest neighbour. The frame is 640x480 (or 636x480: vimc) and the screen
//! 800x480, so the fit is 1:1 and there is nothing to interpolate: each source row is
//! converted straight into its canvas row. Other sizes (another camera or screen) convert a
//! source row once into a work row and pick columns from it by a table; bilinear would
//! blend four pixels per output where a viewfinder that moves at 30 fps shows no difference
//! worth the cost (BENCHMARKS.md, Screen). Conversion is a vector kernel per format
//! ([`lanes`]: YUV in exact i16 lanes); [`scalar`] is the oracle.

pub mod lanes;
pub mod scalar;
#[cfg(test)]
mod tests;

use super::draw::fill_pixels;
use super::{Color, Fit};
use crate::platform::screen::Canvas;
use crate::raster::{format, PixelFormat, Plane, RasterError};

/// Draws camera frames of one size into one place on the canvas, keeping its tables and
/// work rows from frame to frame (the frame loop allocates nothing).
#[derive(Debug, Clone)]
pub struct Viewfinder {
    fit: Fit,
    /// Source column of each column of the fit's rectangle, and source row of each row.
    xs: Vec<u32>,
    ys: Vec<u32>,
    /// A source row converted to canvas pixels (the scaled path).
    row: Vec<u8>,
    /// Planar blue, green and red of a YUV source row.
    planar: [Vec<u8>; 3],
}

impl Viewfinder {
    /// A viewfinder for frames of `fit`'s image size, drawn into `fit`'s rectangle.
    pub fn new(fit: Fit) -> Self {
        let w = fit.image_size().0;
        let r = fit.rect();
        let xs = (0..r.w as i32).map(|i| fit.to_image_clamped(r.x + i, r.y).0 as u32).collect();
        let ys = (0..r.h as i32).map(|j| fit.to_image_clamped(r.x, r.y + j).1 as u32).collect();
        Viewfinder { fit, xs, ys, row: vec![0; w * 4], planar: [vec![0; w], vec![0; w], vec![0; w]] }
    }

    /// Where frames go (and the mappings between screen and frame pixels).
    pub fn fit(&self) -> &Fit {
        &self.fit
    }

    /// Draws one frame (`format`, `planes`, of the fit's image size) into the fit's
    /// rectangle on the canvas (clipped) and clears the rest to `background`.
    ///
    /// Errors, leaving the canvas alone, when the planes do not hold such a frame (plane
    /// count, odd YUV dimensions, a plane too short for its rows and stride).
    pub fn draw(&mut self, canvas: &mut Canvas, format: PixelFormat, planes: &[Plane<'_>], background: Color) -> Result<(), RasterError> {
        let (w, h) = self.fit.image_size();
        format::check_planes(format, w, h, planes)?;
        let (cw, ch) = (canvas.width(), canvas.height());
        let r = self.fit.rect();
        let bg = background.bgrx();
        let Some((x0, y0, x1, y1)) = r.clip(cw, ch) else {
            super::clear(canvas, background);
            return Ok(());
        };
        // Canvas columns x0..x1 show rectangle columns from `first`; 1:1 when the whole
        // source row lands on the canvas unscaled.
        let first = (x0 as i64 - r.x as i64) as usize;
        let direct = r.w as usize == w && first == 0 && x1 - x0 == w;
        let mut last: Option<(u32, usize)> = None; // source row and canvas row last drawn
        for y in 0..ch {
            let row = canvas.row_mut(y);
            if !(y0..y1).contains(&y) {
                fill_pixels(row, bg);
                continue;
            }
            fill_pixels(&mut row[..x0 * 4], bg);
            fill_pixels(&mut row[x1 * 4..], bg);
            let sy = self.ys[(y as i64 - r.y as i64) as usize];
            if let Some((_, above)) = last.filter(|&(s, _)| s == sy) {
                // An enlarged frame repeats source rows: copy the canvas row already made.
                let width = canvas.width() * 4;
                canvas.as_mut_slice().copy_within(above * width + x0 * 4..above * width + x1 * 4, y * width + x0 * 4);
                continue;
            }
            let out = &mut canvas.row_mut(y)[x0 * 4..x1 * 4];
            if direct {
                convert_row(format, planes, sy as usize, w, &mut self.planar, out);
            } else {
                convert_row(format, planes, sy as usize, w, &mut self.planar, &mut self.row);
                lanes::gather_columns(&self.row, &self.xs[first..], out);
            }
            last = Some((sy, y));
        }
        Ok(())
    }
}

/// Pixels a vector step of the YUV kernels covers at most (32: two `vst4.8` of planar
/// rows), even, so a part boundary never splits a chroma pair.
const VECTOR_PIXELS: usize = 32;

/// Runs a row kernel `f` over pixels `0..w` without a scalar remainder: on the largest
/// multiple of [`VECTOR_PIXELS`], then once more on the last `VECTOR_PIXELS` pixels, which
/// overlap the first part (the kernels are pure functions of their inputs, so the overlap
/// is written twice with the same values). For 636-pixel rows (vimc) the remainder loop
/// took a tenth of the frame.
fn in_whole_vectors(w: usize, mut f: impl FnMut(std::ops::Range<usize>)) {
    let whole = w - w % VECTOR_PIXELS;
    if whole == w || w < VECTOR_PIXELS {
        return f(0..w);
    }
    f(0..whole);
    f(w - VECTOR_PIXELS..w);
}

/// Converts source row `sy` (`w` pixels; the planes already checked) into canvas pixels.
fn convert_row(format: PixelFormat, planes: &[Plane<'_>], sy: usize, w: usize, [b, g, r]: &mut [Vec<u8>; 3], out: &mut [u8]) {
    fn row<'a>(p: &Plane<'a>, sy: usize, bytes: usize) -> &'a [u8] {
        &p.data[sy * p.stride..][..bytes]
    }
    match format {
        PixelFormat::Yuyv => {
            let src = row(&planes[0], sy, w * 2);
            in_whole_vectors(w, |x| lanes::yuyv_to_planar(&src[x.start * 2..x.end * 2], &mut b[x.clone()], &mut g[x.clone()], &mut r[x]));
            in_whole_vectors(w, |x| lanes::planar_to_bgrx(&b[x.clone()], &g[x.clone()], &r[x.clone()], &mut out[x.start * 4..x.end * 4]));
        }
        PixelFormat::Nv12 => {
            let (luma, uv) = (row(&planes[0], sy, w), row(&planes[1], sy / 2, w));
            in_whole_vectors(w, |x| lanes::nv12_to_planar(&luma[x.clone()], &uv[x.clone()], &mut b[x.clone()], &mut g[x.clone()], &mut r[x]));
            in_whole_vectors(w, |x| lanes::planar_to_bgrx(&b[x.clone()], &g[x.clone()], &r[x.clone()], &mut out[x.start * 4..x.end * 4]));
        }
        PixelFormat::Rgb888 => lanes::rgb24_to_bgrx::<false>(row(&planes[0], sy, w * 3), out),
        PixelFormat::Bgr888 => lanes::rgb24_to_bgrx::<true>(row(&planes[0], sy, w * 3), out),
        PixelFormat::Xrgb8888 => lanes::xrgb_to_bgrx(row(&planes[0], sy, w * 4), out),
        PixelFormat::Rgb565 => lanes::rgb565_to_bgrx(row(&planes[0], sy, w * 2), out),
    }
}
