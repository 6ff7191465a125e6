//! Where an image goes on the screen: the largest scale that fits a rectangle, centred,
//! letterboxed; and the pixel mappings both ways, in integer maths.
//!
//! Mappings follow the pixel-centre convention of DESIGN.md: image pixel `x` covers
//! `[x, x + 1)`, its centre `x + 0.5`, and a scale `s` maps the centre to `(x + 0.5) * s`.
//! [`Fit::to_image`] takes the image pixel under a screen pixel's centre (nearest-neighbour
//! sampling); [`Fit::to_screen`] the screen pixel under an image pixel's centre. Each is the
//! inverse of the other on the side that has fewer pixels: `to_image(to_screen(p)) == p` when
//! the image is enlarged (or shown 1:1), `to_screen(to_image(q)) == q` when it is shrunk.

use super::Rect;

/// An image of `width x height` placed in a rectangle: the largest scale at which it fits
/// (aspect ratio kept), centred, the rest of the rectangle left over (letterbox).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fit {
    image: (usize, usize),
    rect: Rect,
}

impl Fit {
    /// Places an image of `width x height` in `into`. The shown size is `into`'s width or
    /// height (whichever limits) and the other side scaled to match, rounded to the nearest
    /// pixel (at least 1); an empty image or rectangle gives an empty [`Fit::rect`].
    pub fn new(width: usize, height: usize, into: Rect) -> Self {
        let (iw, ih, rw, rh) = (width as u64, height as u64, into.w as u64, into.h as u64);
        let (w, h) = if iw == 0 || ih == 0 || rw == 0 || rh == 0 {
            (0, 0)
        } else if iw * rh >= ih * rw {
            (rw, ((ih * rw * 2 + iw) / (iw * 2)).clamp(1, rh)) // width limits
        } else {
            (((iw * rh * 2 + ih) / (ih * 2)).clamp(1, rw), rh)
        };
        let rect = Rect { x: into.x + ((rw - w) / 2) as i32, y: into.y + ((rh - h) / 2) as i32, w: w as u32, h: h as u32 };
        Fit { image: (width, height), rect }
    }

    /// Places an image on a whole `screen_width x screen_height` screen.
    pub fn screen(width: usize, height: usize, screen_width: usize, screen_height: usize) -> Self {
        Self::new(width, height, Rect::new(0, 0, screen_width as u32, screen_height as u32))
    }

    /// Where the image is shown, in screen pixels.
    pub fn rect(&self) -> Rect {
        self.rect
    }

    /// The image's width and height.
    pub fn image_size(&self) -> (usize, usize) {
        self.image
    }

    /// True when the image is shown at exactly one screen pixel per image pixel.
    pub fn is_one_to_one(&self) -> bool {
        (self.rect.w as usize, self.rect.h as usize) == self.image
    }

    /// The image column under the centre of screen column `x` (relative to nothing: a
    /// screen coordinate), clamped into the image.
    fn column(&self, x: i64) -> usize {
        map_clamped(x - self.rect.x as i64, self.rect.w as u64, self.image.0 as u64)
    }

    fn row(&self, y: i64) -> usize {
        map_clamped(y - self.rect.y as i64, self.rect.h as u64, self.image.1 as u64)
    }

    /// The image pixel shown at screen pixel (`x`, `y`), or `None` outside [`Fit::rect`].
    pub fn to_image(&self, x: i32, y: i32) -> Option<(usize, usize)> {
        self.rect.contains(x, y).then(|| (self.column(x as i64), self.row(y as i64)))
    }

    /// The image pixel shown nearest to screen pixel (`x`, `y`): [`Fit::to_image`] with the
    /// point first moved into [`Fit::rect`] (a drag that leaves the picture stays on its
    /// edge). `(0, 0)` for an empty image.
    pub fn to_image_clamped(&self, x: i32, y: i32) -> (usize, usize) {
        (self.column(x as i64), self.row(y as i64))
    }

    /// The screen pixel where image pixel (`x`, `y`)'s centre is shown (outside
    /// [`Fit::rect`] for a pixel outside the image).
    pub fn to_screen(&self, x: i64, y: i64) -> (i32, i32) {
        let sx = self.rect.x as i64 + map(x, self.image.0 as u64, self.rect.w as u64);
        let sy = self.rect.y as i64 + map(y, self.image.1 as u64, self.rect.h as u64);
        (sx.clamp(i32::MIN as i64, i32::MAX as i64) as i32, sy.clamp(i32::MIN as i64, i32::MAX as i64) as i32)
    }

    /// The image pixels a screen rectangle covers (those whose centres it contains, at least
    /// the one under its top-left pixel), clipped to the image: `(x, y, w, h)` in image
    /// pixels, the form of a focus region. For a box the user dragged on the shown image.
    pub fn rect_to_image(&self, r: Rect) -> (usize, usize, usize, usize) {
        let (x0, y0) = self.to_image_clamped(r.x, r.y);
        let (x1, y1) = self.to_image_clamped(r.x.saturating_add(r.w.max(1) as i32 - 1), r.y.saturating_add(r.h.max(1) as i32 - 1));
        (x0, y0, x1 + 1 - x0, y1 + 1 - y0)
    }

    /// The screen rectangle that shows image pixels `(x, y, w, h)`: the screen pixels
    /// [`Fit::to_image`] maps into the region (at least one pixel, where a shrunk region
    /// falls between screen pixels). For drawing a focus region over the shown image.
    pub fn rect_to_screen(&self, x: usize, y: usize, w: usize, h: usize) -> Rect {
        let (iw, ih) = (self.image.0 as u64, self.image.1 as u64);
        let (rw, rh) = (self.rect.w as u64, self.rect.h as u64);
        let (x0, x1) = (first_showing(x, iw, rw), first_showing(x + w, iw, rw));
        let (y0, y1) = (first_showing(y, ih, rh), first_showing(y + h, ih, rh));
        Rect { x: self.rect.x + x0 as i32, y: self.rect.y + y0 as i32, w: (x1 - x0).max(1) as u32, h: (y1 - y0).max(1) as u32 }
    }
}

/// The first pixel of an axis of `to` pixels whose centre maps to pixel `v` or beyond of an
/// axis of `from` pixels over the same extent: the least `s` with `(s + 1/2) * from / to >= v`,
/// `ceil((2 v to - from) / (2 from))`, at least 0 and at most `to`.
fn first_showing(v: usize, from: u64, to: u64) -> u64 {
    if from == 0 {
        return 0;
    }
    let num = 2 * v as i128 * to as i128 - from as i128;
    let den = 2 * from as i128;
    (num.div_euclid(den) + (num.rem_euclid(den) != 0) as i128).clamp(0, to as i128) as u64
}

/// The pixel of an axis of `to` pixels under the centre of pixel `v` of an axis of `from`
/// pixels over the same extent: `floor((v + 1/2) * to / from)`, exact in integers (floor
/// also for negative `v`). 0 when `from` is 0.
fn map(v: i64, from: u64, to: u64) -> i64 {
    if from == 0 {
        return 0;
    }
    ((2 * v as i128 + 1) * to as i128).div_euclid(2 * from as i128) as i64
}

/// [`map`] with `v` clamped into `0..from` first; the result is in `0..to` (0 for an empty axis).
fn map_clamped(v: i64, from: u64, to: u64) -> usize {
    if from == 0 || to == 0 {
        return 0;
    }
    map(v.clamp(0, from as i64 - 1), from, to) as usize
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn letterboxes_and_centres() {
        // A 4:3 frame on the 800x480 screen: height-limited, 1:1, centred.
        let f = Fit::screen(640, 480, 800, 480);
        assert_eq!(f.rect(), Rect::new(80, 0, 640, 480));
        assert!(f.is_one_to_one());
        assert_eq!(Fit::screen(636, 480, 800, 480).rect(), Rect::new(82, 0, 636, 480));
        // The detail still (2592x1968): 632.2 -> 632 wide.
        assert_eq!(Fit::screen(2592, 1968, 800, 480).rect(), Rect::new(84, 0, 632, 480));
        // Wider than the screen: width-limited, bars above and below.
        assert_eq!(Fit::screen(1600, 400, 800, 480).rect(), Rect::new(0, 140, 800, 200));
        // Inside a rectangle that does not start at the origin.
        assert_eq!(Fit::new(10, 10, Rect::new(5, 7, 20, 40)).rect(), Rect::new(5, 17, 20, 20));
        assert_eq!(Fit::screen(0, 10, 800, 480).rect().w, 0);
    }

    #[test]
    fn mappings_by_hand() {
        // 4 image pixels on 8 screen pixels (x2) starting at column 10.
        let f = Fit::new(4, 1, Rect::new(10, 0, 8, 2));
        assert_eq!(f.rect(), Rect::new(10, 0, 8, 2));
        let cols: Vec<usize> = (10..18).map(|x| f.to_image(x, 0).unwrap().0).collect();
        assert_eq!(cols, [0, 0, 1, 1, 2, 2, 3, 3]);
        assert_eq!(f.to_image(9, 0), None);
        assert_eq!(f.to_image(18, 0), None);
        assert_eq!(f.to_image_clamped(-50, 9), (0, 0));
        assert_eq!(f.to_image_clamped(500, -9), (3, 0));
        // Pixel 1's centre 1.5 is at 3.0 on screen: the pixel starting there, column 13.
        assert_eq!(f.to_screen(1, 0), (13, 1));
        assert_eq!(f.rect_to_screen(1, 0, 2, 1), Rect::new(12, 0, 4, 2));
        assert_eq!(f.rect_to_image(Rect::new(12, 0, 4, 2)), (1, 0, 2, 1));
        // 3 pixels on 4 (x4/3): screen pixel 3's centre 3.5 is image 2.625, the first on
        // image pixel 2.
        let g = Fit::new(3, 3, Rect::new(0, 0, 4, 4));
        assert_eq!((0..4).map(|x| g.to_image(x, 0).unwrap().0).collect::<Vec<_>>(), [0, 1, 1, 2]);
        assert_eq!(g.rect_to_screen(2, 0, 1, 3), Rect::new(3, 0, 1, 4));
    }

    proptest! {
        #[test]
        fn round_trips(iw in 1usize..3000, ih in 1usize..3000, sw in 1u32..1000, sh in 1u32..1000, px in 0.0f64..1.0, py in 0.0f64..1.0) {
            let f = Fit::new(iw, ih, Rect::new(3, -2, sw, sh));
            let r = f.rect();
            // Image -> screen -> image on enlarged axes; screen -> image -> screen on shrunk ones.
            let (x, y) = ((px * iw as f64) as usize, (py * ih as f64) as usize);
            let (sx, sy) = f.to_screen(x as i64, y as i64);
            prop_assert!(r.contains(sx, sy));
            let back = f.to_image(sx, sy).unwrap();
            if r.w as usize >= iw { prop_assert_eq!(back.0, x); }
            if r.h as usize >= ih { prop_assert_eq!(back.1, y); }
            let (qx, qy) = (r.x + (px * r.w as f64) as i32, r.y + (py * r.h as f64) as i32);
            let (ix, iy) = f.to_image(qx, qy).unwrap();
            let again = f.to_screen(ix as i64, iy as i64);
            if r.w as usize <= iw { prop_assert_eq!(again.0, qx); }
            if r.h as usize <= ih { prop_assert_eq!(again.1, qy); }
            // A region's screen rectangle maps back to the region where it is enlarged.
            let (w, h) = (iw - x, ih - y);
            let (rx, ry, rw, rh) = f.rect_to_image(f.rect_to_screen(x, y, w, h));
            if r.w as usize >= iw { prop_assert_eq!((rx, rw), (x, w)); }
            if r.h as usize >= ih { prop_assert_eq!((ry, rh), (y, h)); }
        }
    }
}
