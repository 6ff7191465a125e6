//! The capture's pictures, composed from the primitives: the SPOTS and STREAM viewfinders,
//! the detail still for picking the focus region, the preview, and a message.
//!
//! Sizes follow the screen's shorter side, so the same layout reads on an 800x480 phone and
//! on the small PNG screens of the tests. Open spots are rings, taken ones filled discs; the
//! finger is a yellow ring; STREAM's coverage is a ring of sectors around the screen centre,
//! red where a direction has no frame yet, yellow while it has fewer than it wants, green
//! when it has its share.

use super::{disc, fill_rect, rect_outline, ring, sector, text, text_size, Angle, Color, FittedImage, Paint, Rect, Viewfinder};
use crate::capture::spots::{self, Spots};
use crate::capture::stream::{Stream, SECTORS};
use crate::capture::Frame;
use crate::platform::screen::Canvas;
use crate::raster::RasterError;
use crate::register::Region;

/// A font pixel's size in screen pixels: 3 on a 480-row screen, at least 1.
fn text_scale(canvas: &Canvas) -> u32 {
    (canvas.width().min(canvas.height()) as u32 / 160).max(1)
}

/// Line width of rings and outlines.
fn line(canvas: &Canvas) -> u32 {
    (canvas.width().min(canvas.height()) as u32 / 160).max(1)
}

/// `s` centred in `r` on a translucent dark plate.
fn label(canvas: &mut Canvas, r: Rect, s: &str, color: Color) {
    fill_rect(canvas, r, Paint::Blend(Color::BLACK, 150));
    let scale = text_scale(canvas);
    let (w, h) = text_size(s, scale);
    text(canvas, r.x + (r.w as i32 - w as i32) / 2, r.y + (r.h as i32 - h as i32) / 2, s, scale, color);
}

/// A line of text at the top left, on a plate.
fn caption(canvas: &mut Canvas, s: &str) {
    let scale = text_scale(canvas);
    let (w, h) = text_size(s, scale);
    let pad = 2 * scale;
    label(canvas, Rect::new(0, 0, w + 2 * pad, h + 2 * pad), s, Color::WHITE);
}

fn done_button(canvas: &mut Canvas, r: spots::Rect) {
    label(canvas, Rect::new(r[0], r[1], (r[2] - r[0]) as u32, (r[3] - r[1]) as u32), "DONE", Color::WHITE);
}

/// SPOTS: the viewfinder, every spot (open: a ring; taken: a green disc), the finger, the
/// count and "done".
pub fn spots(canvas: &mut Canvas, vf: &mut Viewfinder, frame: &Frame, s: &Spots) -> Result<(), RasterError> {
    vf.draw(canvas, frame.format, &frame.planes(), Color::BLACK)?;
    let layout = s.layout();
    let r = layout.spot_radius().round() as u32;
    let w = line(canvas);
    for (i, spot) in layout.spots().enumerate() {
        let (x, y) = (spot.x.round() as i32, spot.y.round() as i32);
        if s.is_taken(i) {
            disc(canvas, x, y, r, Paint::Blend(Color::GREEN, 200));
        } else {
            ring(canvas, x, y, r, w, Color::WHITE);
        }
    }
    if let Some((x, y)) = s.finger() {
        ring(canvas, x, y, r / 2 + w, 2 * w, Color::YELLOW);
    }
    caption(canvas, &format!("{}/{}", s.taken_count(), layout.len()));
    done_button(canvas, s.done_button());
    Ok(())
}

/// STREAM: the viewfinder, the coverage ring, the live region, the count ("BLUR" while the
/// last frame was dropped) and "done".
pub fn stream(canvas: &mut Canvas, vf: &mut Viewfinder, frame: &Frame, s: &Stream, live: Rect, blurred: bool) -> Result<(), RasterError> {
    vf.draw(canvas, frame.format, &frame.planes(), Color::BLACK)?;
    let (cx, cy) = (canvas.width() as i32 / 2, canvas.height() as i32 / 2);
    let short = canvas.width().min(canvas.height()) as u32;
    let (r_in, r_out) = (short * 36 / 100, short * 42 / 100);
    let want = s.coverage().per_sector();
    for (k, &n) in s.coverage().counts().iter().enumerate() {
        let color = if n == 0 { Color::RED } else if n < want { Color::YELLOW } else { Color::GREEN };
        sector(canvas, cx, cy, r_in, r_out, Angle::turns(k as u32, SECTORS as u32), Angle::turns(1, SECTORS as u32), Paint::Blend(color, 140));
    }
    rect_outline(canvas, live, line(canvas), Color::WHITE);
    let count = format!("{}/{}{}", s.kept(), s.wanted(), if blurred { " BLUR" } else { "" });
    caption(canvas, &count);
    done_button(canvas, s.done_button());
    Ok(())
}

/// The detail still, with a hint, and the box being dragged (screen pixels) if any.
pub fn pick(canvas: &mut Canvas, detail: &FittedImage, dragging: Option<Rect>, hint: &str) {
    detail.draw(canvas, Color::BLACK);
    if let Some(r) = dragging {
        rect_outline(canvas, r, line(canvas), Color::YELLOW);
    }
    caption(canvas, hint);
}

/// The preview, with its focus region (preview image pixels) outlined.
pub fn preview(canvas: &mut Canvas, image: &FittedImage, focus: Region) {
    image.draw(canvas, Color::BLACK);
    let r = image.fit().rect_to_screen(focus.x as usize, focus.y as usize, focus.w as usize, focus.h as usize);
    rect_outline(canvas, r, line(canvas), Color::YELLOW);
    caption(canvas, "PREVIEW");
}

/// A message across the middle of a black screen (a fault, what was kept).
pub fn message(canvas: &mut Canvas, s: &str) {
    super::clear(canvas, Color::BLACK);
    let scale = text_scale(canvas);
    let (_, h) = text_size(s, scale);
    let r = Rect::new(0, (canvas.height() as i32 - h as i32) / 2 - 4 * scale as i32, canvas.width() as u32, h + 8 * scale);
    label(canvas, r, s, Color::WHITE);
}
