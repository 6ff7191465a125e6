//! The preview shown on the device right after capture: the same render, at screen size.
//!
//! The device has about three seconds between the last frame and the preview (1.8 G ARM
//! instructions for 64 frames). Decoding the session's frames again would cost more than that
//! alone, so the capture keeps each frame as it takes it, scaled down, in a [`PreviewSet`].
//! Sizes: the detail is scaled to fit the screen (never enlarged), and the frames to half
//! of that (never enlarged): the blend is enlarged two times into the composite anyway, and
//! registration at half size costs a quarter. Registration uses the `fast` preset, and a
//! reconstruction [`Fineness::PREVIEW`].

use super::{render, Frames, InMemory, Reconstruct, RenderError, RenderSettings, Rendered};
use crate::aperture::Fineness;
use crate::raster::{resize, Filter, Rgb};
use crate::register::{ModelChoice, Preset, Region, Settings};

/// Frames kept for the preview, at preview size, with the detail at screen size.
pub struct PreviewSet {
    /// The detail at preview size and the frames kept.
    set: InMemory,
    full_detail: (usize, usize),
    full_frames: (usize, usize),
    frame_size: (usize, usize),
    reconstruct: Reconstruct,
}

/// `size` scaled by `s` (at most 1), each side at least 1 pixel.
fn scaled(size: (usize, usize), s: f64) -> (usize, usize) {
    let s = s.min(1.0);
    (((size.0 as f64 * s).round() as usize).max(1), ((size.1 as f64 * s).round() as usize).max(1))
}

impl PreviewSet {
    /// A set for frames of `frame_size` against `detail`, shown on a `screen` of that size,
    /// its aperture filled as `reconstruct` says.
    pub fn new(detail: &Rgb, frame_size: (usize, usize), screen: (usize, usize), reconstruct: Reconstruct) -> PreviewSet {
        let full = (detail.width(), detail.height());
        let fit = (screen.0 as f64 / full.0 as f64).min(screen.1 as f64 / full.1 as f64);
        let shown = scaled(full, fit);
        let small = if shown == full { detail.clone() } else { resize(detail, shown.0, shown.1, Filter::Area) };
        let half = (shown.0 as f64 / 2.0 / frame_size.0 as f64).min(shown.1 as f64 / 2.0 / frame_size.1 as f64);
        PreviewSet { set: InMemory::new(small, Vec::new(), Vec::new()), full_detail: full, full_frames: frame_size, frame_size: scaled(frame_size, half), reconstruct }
    }

    /// The size frames are kept at.
    pub fn frame_size(&self) -> (usize, usize) {
        self.frame_size
    }

    /// Whether frames are kept smaller than they are.
    pub fn reduces_frames(&self) -> bool {
        self.frame_size != self.full_frames
    }

    /// Whether the screen makes the preview smaller: the detail is shown reduced to fit it,
    /// and frames are kept at most half the size shown (a larger screen keeps both larger).
    pub fn screen_limits(&self) -> bool {
        (self.detail().width(), self.detail().height()) != self.full_detail
    }

    /// The detail at preview size.
    pub fn detail(&self) -> &Rgb {
        self.set.detail_image()
    }

    /// Frames kept.
    pub fn len(&self) -> usize {
        self.set.len()
    }

    /// True before the first frame.
    pub fn is_empty(&self) -> bool {
        self.set.len() == 0
    }

    /// Keeps `frame` (full frame size), named `name` in the report.
    pub fn add(&mut self, frame: &Rgb, name: String) {
        let (w, h) = self.frame_size;
        self.set.push(if (frame.width(), frame.height()) == (w, h) { frame.clone() } else { resize(frame, w, h, Filter::Area) }, name);
    }

    /// `focus` (full detail pixels) in preview detail pixels: scaled by the preview's factor,
    /// rounded outwards so the region never shrinks below what was asked, and grown about its
    /// centre (inside the picture) to the least the preview's smaller frames register: a
    /// region the render takes is one the preview shows.
    pub fn to_preview(&self, focus: Region) -> Region {
        let detail = self.detail();
        let (sx, sy) = (detail.width() as f64 / self.full_detail.0 as f64, detail.height() as f64 / self.full_detail.1 as f64);
        let x0 = (focus.x as f64 * sx).floor();
        let y0 = (focus.y as f64 * sy).floor();
        let x1 = (((focus.x + focus.w) as f64 * sx).ceil()).min(detail.width() as f64);
        let y1 = (((focus.y + focus.h) as f64 * sy).ceil()).min(detail.height() as f64);
        let (min_w, min_h) = Region::min_size((detail.width(), detail.height()), self.frame_size);
        let grow = |lo: f64, hi: f64, min: usize, size: usize| {
            let len = (hi - lo).max(min as f64).min(size as f64);
            let start = ((lo + hi - len) / 2.0).floor().clamp(0.0, size as f64 - len);
            (start as u32, len as u32)
        };
        let ((x, w), (y, h)) = (grow(x0, x1, min_w, detail.width()), grow(y0, y1, min_h, detail.height()));
        Region { x, y, w: w.max(1), h: h.max(1) }
    }

    /// Renders the preview focused on `focus` (full detail pixels): the `fast` preset, the
    /// set's reconstruction at [`Fineness::PREVIEW`], every other setting a render's default.
    pub fn render(&self, focus: Region) -> Result<Rendered, RenderError> {
        let settings = RenderSettings { reconstruct: self.reconstruct, fineness: Fineness::PREVIEW, ..RenderSettings::new(self.to_preview(focus), Settings::preset(Preset::Fast, ModelChoice::Auto, 1)) };
        render(&self.set, &settings, &mut |_, _, _| {})
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;

    #[test]
    fn sizes_fit_the_screen_and_are_never_enlarged() {
        let p = PreviewSet::new(&Rgb::new(2592, 1944), (640, 480), (800, 480), Reconstruct::None);
        assert_eq!((p.detail().width(), p.detail().height(), p.frame_size()), (640, 480, (320, 240)));
        let p = PreviewSet::new(&Rgb::new(480, 272), (480, 272), (800, 480), Reconstruct::None);
        assert_eq!((p.detail().width(), p.detail().height(), p.frame_size()), (480, 272, (240, 136)));
        let p = PreviewSet::new(&Rgb::new(200, 100), (50, 25), (800, 480), Reconstruct::None);
        assert_eq!(p.frame_size(), (50, 25), "frames smaller than half the preview stay as they are");
        assert_eq!(p.to_preview(Region { x: 10, y: 10, w: 40, h: 40 }), Region { x: 10, y: 10, w: 40, h: 40 });
        let p = PreviewSet::new(&Rgb::new(2592, 1944), (640, 480), (800, 480), Reconstruct::None);
        assert_eq!(p.to_preview(Region { x: 1001, y: 999, w: 405, h: 405 }), Region { x: 247, y: 246, w: 101, h: 101 });
        // Under the preview's least (16x16 here: its frames are half its detail), grown about
        // its centre; at the picture's edge, inside it.
        assert_eq!(p.to_preview(Region { x: 1200, y: 1000, w: 40, h: 40 }), Region { x: 293, y: 243, w: 16, h: 16 });
        assert_eq!(p.to_preview(Region { x: 0, y: 1920, w: 20, h: 20 }), Region { x: 0, y: 464, w: 16, h: 16 });
    }

    #[test]
    fn the_preview_focuses_where_the_render_does() {
        // The synthetic scene's box plane in focus: the preview's box region is as sharp as the
        // preview's detail there, the background blurred.
        let scene = Scene::new(9, (640, 480), 2, &[(0.03, 8), (0.06, 8)]);
        let detail = scene.detail();
        let mut set = PreviewSet::new(&detail, scene.frame_size(), (800, 480), Reconstruct::None);
        for i in 0..scene.offsets.len() {
            set.add(&scene.frame(i), format!("frames/{:04}.ppm", i + 1));
        }
        let [x, y, w, h] = scene.plane_region(1, 128, 128).expect("the box has room");
        let focus = Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
        let small = set.to_preview(focus);
        let set_frames = set.frame_size();
        let reference = set.detail().clone();
        let [x, y, w, h] = scene.plane_region(2, 64, 64).expect("background has room");
        let back = set.to_preview(Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 });
        let out = set.render(focus).unwrap();
        let img = &out.images[0];
        assert_eq!((img.width(), img.height(), set_frames), (640, 480, (320, 240)));
        assert_eq!(out.report.frames.iter().filter(|f| f.status == "ok").count(), 16, "every frame registers at preview size");
        let diff = |r: Region| {
            let mut d = 0u64;
            for yy in r.y..r.y + r.h {
                for xx in r.x..r.x + r.w {
                    let (a, b) = (img.pixel(xx as usize, yy as usize), reference.pixel(xx as usize, yy as usize));
                    d += (0..3).map(|c| a[c].abs_diff(b[c]) as u64).sum::<u64>();
                }
            }
            d as f64 / (3 * r.w * r.h) as f64
        };
        let inner = Region { x: small.x + small.w / 4, y: small.y + small.h / 4, w: small.w / 2, h: small.h / 2 };
        assert!(diff(inner) < 3.0, "focus region off the detail by {}", diff(inner));
        assert!(diff(back) > 3.0 * diff(inner), "background not blurred: {} against {}", diff(back), diff(inner));
    }
}
