//! Shapes on the canvas: rectangles (filled, outlined), discs, rings and sectors of an
//! annulus, each painted opaque or blended ([`Paint`]) and clipped to the canvas.
//!
//! Round shapes are sets of pixel centres, in integers: a disc of radius `r` centred on
//! pixel (`cx`, `cy`) is every pixel with `dx² + dy² <= r² + r`, the centres within about
//! `r + 1/2` (so it is `2r + 1` pixels across and round at the poles, where `<= r²` would
//! leave a one-pixel nub). A ring is a disc minus a smaller one; a sector keeps the pixels
//! of an annulus whose direction from the centre lies in an angle range. Every shape paints
//! each pixel at most once, so a blended shape has no darker seams. Each row is found as
//! spans (an integer square root per row), so a shape costs about its rows plus its pixels.

use super::{Color, Paint, Rect};
use crate::platform::screen::Canvas;

/// Fills the whole canvas with `color`.
pub fn clear(canvas: &mut Canvas, color: Color) {
    fill_pixels(canvas.as_mut_slice(), color.bgrx());
}

/// The mix of a colour channel `c` over `p` with `alpha / 255` of `c`, rounded to nearest:
/// `round((c alpha + p (255 - alpha)) / 255)`, exact for every input (the sum is at most
/// 255 * 255, where `(t + (t >> 8)) >> 8` with `t = sum + 128` is the rounded division).
/// The definition [`blend_pixels`] is tested against.
#[cfg(test)]
fn mix(c: u8, p: u8, alpha: u8) -> u8 {
    let t = c as u32 * alpha as u32 + p as u32 * (255 - alpha as u32) + 128;
    ((t + (t >> 8)) >> 8) as u8
}

/// Paints pixels `x0 .. x1` of a canvas row (bounds already clipped).
fn paint_span(row: &mut [u8], x0: usize, x1: usize, paint: Paint) {
    let bytes = &mut row[x0 * 4..x1 * 4];
    match paint {
        Paint::Solid(c) => fill_pixels(bytes, c.bgrx()),
        Paint::Blend(c, alpha) => blend_pixels(bytes, c, alpha),
    }
}

/// Mixes `c` over every pixel of `bytes` with `alpha / 255`: [`mix`] on each channel, two
/// channels at a time in the 16-bit halves of a word (blue and red, then green and X), so
/// the loop runs in u32 lanes (NEON `vmul.i32`, four pixels a step). Exact: a half holds at
/// most 255 * 255 + 128 < 2^16, and `(t >> 8) & 0x00ff00ff` is each half's `t >> 8`. X is
/// set to 255.
fn blend_pixels(bytes: &mut [u8], c: Color, alpha: u8) {
    const LOW: u32 = 0x00ff_00ff;
    const BIAS: u32 = 0x0080_0080;
    let (a, inv) = (alpha as u32, 255 - alpha as u32);
    let cw = u32::from_le_bytes(c.bgrx());
    let (c_br, c_gx) = ((cw & LOW) * a, (cw >> 8 & LOW) * a);
    for px in bytes.as_chunks_mut::<4>().0 {
        let p = u32::from_le_bytes(*px);
        let br = (p & LOW) * inv + c_br + BIAS;
        let gx = (p >> 8 & LOW) * inv + c_gx + BIAS;
        let br = (br + (br >> 8 & LOW)) >> 8 & LOW;
        let gx = (gx + (gx >> 8 & LOW)) & !LOW;
        *px = (br | gx | 0xff00_0000).to_le_bytes();
    }
}

/// Sets every pixel of `bytes` (whole pixels) to `px`, a word at a time.
pub(crate) fn fill_pixels(bytes: &mut [u8], px: [u8; 4]) {
    let word = u32::from_le_bytes(px);
    for p in bytes.as_chunks_mut::<4>().0 {
        *p = word.to_le_bytes();
    }
}

/// Paints pixels `x0 .. x1` (exclusive) of line `y`, clipped.
fn hspan(canvas: &mut Canvas, y: i64, x0: i64, x1: i64, paint: Paint) {
    let (w, h) = (canvas.width() as i64, canvas.height() as i64);
    let (x0, x1) = (x0.max(0), x1.min(w));
    if (0..h).contains(&y) && x0 < x1 {
        paint_span(canvas.row_mut(y as usize), x0 as usize, x1 as usize, paint);
    }
}

/// Fills a rectangle.
pub fn fill_rect(canvas: &mut Canvas, r: Rect, paint: impl Into<Paint>) {
    let paint = paint.into();
    if let Some((x0, y0, x1, y1)) = r.clip(canvas.width(), canvas.height()) {
        for y in y0..y1 {
            paint_span(canvas.row_mut(y), x0, x1, paint);
        }
    }
}

/// The outline of a rectangle: bands `width` pixels wide along its inside edges (the whole
/// rectangle when they meet).
pub fn rect_outline(canvas: &mut Canvas, r: Rect, width: u32, paint: impl Into<Paint>) {
    let paint = paint.into();
    if width.saturating_mul(2) >= r.w.min(r.h) {
        return fill_rect(canvas, r, paint);
    }
    let inner_h = r.h - 2 * width;
    fill_rect(canvas, Rect::new(r.x, r.y, r.w, width), paint);
    fill_rect(canvas, Rect::new(r.x, r.y + (r.h - width) as i32, r.w, width), paint);
    fill_rect(canvas, Rect::new(r.x, r.y + width as i32, width, inner_h), paint);
    fill_rect(canvas, Rect::new(r.x + (r.w - width) as i32, r.y + width as i32, width, inner_h), paint);
}

/// Half-width of row `dy` of the disc of radius `r`: the largest `dx` with
/// `dx² + dy² <= r² + r`, or `None` when the row is outside the disc.
fn half_width(r: i64, dy: i64) -> Option<i64> {
    let room = r * r + r - dy * dy;
    (room >= 0).then(|| (room as u64).isqrt() as i64)
}

/// The canvas lines a shape of radius `r` around line `cy` can touch.
fn rows(canvas: &Canvas, cy: i64, r: i64) -> std::ops::RangeInclusive<i64> {
    (cy - r).max(0)..=(cy + r).min(canvas.height() as i64 - 1)
}

/// A filled disc of radius `radius` (pixels with `dx² + dy² <= r² + r`) around (`cx`, `cy`).
pub fn disc(canvas: &mut Canvas, cx: i32, cy: i32, radius: u32, paint: impl Into<Paint>) {
    let (paint, cx, cy, r) = (paint.into(), cx as i64, cy as i64, radius as i64);
    for y in rows(canvas, cy, r) {
        if let Some(hw) = half_width(r, y - cy) {
            hspan(canvas, y, cx - hw, cx + hw + 1, paint);
        }
    }
}

/// A ring: the disc of radius `radius` minus the disc of radius `radius - width` (so the
/// ring is `width` pixels thick along the axes; a full disc when `width > radius`).
pub fn ring(canvas: &mut Canvas, cx: i32, cy: i32, radius: u32, width: u32, paint: impl Into<Paint>) {
    if width == 0 {
        return;
    }
    let (paint, cx, cy, r) = (paint.into(), cx as i64, cy as i64, radius as i64);
    let inner = r - width as i64;
    for y in rows(canvas, cy, r) {
        let Some(outer) = half_width(r, y - cy) else { continue };
        match (inner >= 0).then(|| half_width(inner, y - cy)).flatten() {
            Some(hole) => {
                hspan(canvas, y, cx - outer, cx - hole, paint);
                hspan(canvas, y, cx + hole + 1, cx + outer + 1, paint);
            }
            None => hspan(canvas, y, cx - outer, cx + outer + 1, paint),
        }
    }
}

/// An angle in 1/65536 of a turn, growing clockwise on the screen (x right, y down): 0 points
/// right, a quarter turn down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct Angle(pub u32);

impl Angle {
    /// Units in a turn.
    pub const TURN: u32 = 1 << 16;
    /// A whole turn (as a sweep: the whole annulus).
    pub const FULL: Angle = Angle(Self::TURN);

    /// `degrees` (any integer, clockwise on screen), rounded to the nearest unit, in one turn.
    pub fn degrees(degrees: i32) -> Self {
        let units = (degrees as i64 * Self::TURN as i64 * 2 + 360).div_euclid(720);
        Angle(units.rem_euclid(Self::TURN as i64) as u32)
    }

    /// `k / n` of a turn, rounded down (so `n` sectors of `Angle::turns(1, n)` starting at
    /// `Angle::turns(k, n)` tile the annulus with shared edges). `n` 0 gives 0.
    pub fn turns(k: u32, n: u32) -> Self {
        if n == 0 {
            return Angle(0);
        }
        Angle((k as u64 * Self::TURN as u64 / n as u64) as u32)
    }
}

/// The unit vector of `a` (within one turn) in Q16: `(cos, sin) * 65536` rounded, from
/// integer polynomials (Taylor to the 9th/10th power on at most an eighth of a turn, in
/// Q30: the error is far below a Q16 unit), so it is the same on every target.
pub fn unit_vector(a: Angle) -> (i64, i64) {
    const Q: u32 = 30;
    const HALF_PI_Q30: i128 = 1_686_629_713; // pi / 2 * 2^30, rounded
    let a = a.0 % Angle::TURN;
    let (quadrant, r) = (a >> 14, (a & 0x3fff) as i128);
    // Within the quadrant, reduce to at most an eighth of a turn by symmetry.
    let (r, swap) = if r > 0x2000 { (0x4000 - r, true) } else { (r, false) };
    let t = (r * HALF_PI_Q30) >> 14; // radians, Q30, at most pi / 4
    let t2 = (t * t) >> Q;
    let one = 1i128 << Q;
    // Horner forms: sin t = t (1 - t²/6 (1 - t²/20 (1 - t²/42 (1 - t²/72)))), and cos alike.
    let step = |acc: i128, k: i128| one - ((t2 * acc) >> Q) / k;
    let sin = (t * step(step(step(step(one, 72), 42), 20), 6)) >> Q;
    let cos = step(step(step(step(step(one, 90), 56), 30), 12), 2);
    let (c, s) = if swap { (sin, cos) } else { (cos, sin) };
    let q16 = |v: i128| ((v + (1 << 13)) >> 14) as i64;
    let (c, s) = (q16(c), q16(s));
    match quadrant {
        0 => (c, s),
        1 => (-s, c),
        2 => (-c, -s),
        _ => (s, -c),
    }
}

/// True when direction `p` lies in the sector from `start` (included) sweeping `sweep`
/// clockwise (end excluded), with `a`, `b` the unit vectors of its start and end.
fn in_sector(p: (i64, i64), a: (i64, i64), b: (i64, i64), sweep: u32) -> bool {
    let cross = |u: (i64, i64), v: (i64, i64)| u.0 * v.1 - u.1 * v.0;
    let half = Angle::TURN / 2;
    match sweep.cmp(&half) {
        // A wedge of less than half a turn: clockwise of a (or on it), strictly before b.
        std::cmp::Ordering::Less => cross(a, p) >= 0 && cross(b, p) < 0,
        std::cmp::Ordering::Equal => cross(a, p) > 0 || (cross(a, p) == 0 && a.0 * p.0 + a.1 * p.1 > 0),
        // More than half: not in the complement [end, start), which is less than half.
        std::cmp::Ordering::Greater => !(cross(b, p) >= 0 && cross(a, p) < 0),
    }
}

/// A sector of the annulus between radii `r_in` and `r_out` around (`cx`, `cy`): the pixels
/// of the disc of radius `r_out` outside the disc of radius `r_in` whose direction lies from
/// `start` (included) to `start + sweep` clockwise (excluded). A sweep of a turn or more is
/// the whole annulus; sectors that share an edge share no pixel and leave none out.
#[allow(clippy::too_many_arguments)]
pub fn sector(canvas: &mut Canvas, cx: i32, cy: i32, r_in: u32, r_out: u32, start: Angle, sweep: Angle, paint: impl Into<Paint>) {
    if sweep.0 == 0 || r_out <= r_in {
        return;
    }
    let (paint, cx, cy, ro, ri) = (paint.into(), cx as i64, cy as i64, r_out as i64, r_in as i64);
    let full = sweep.0 >= Angle::TURN;
    let (a, b) = (unit_vector(start), unit_vector(Angle(start.0.wrapping_add(sweep.0))));
    let width = canvas.width() as i64;
    for y in rows(canvas, cy, ro) {
        let dy = y - cy;
        let Some(outer) = half_width(ro, dy) else { continue };
        let hole = half_width(ri, dy);
        let spans = match hole {
            Some(h) => [(cx - outer, cx - h), (cx + h + 1, cx + outer + 1)],
            None => [(cx - outer, cx + outer + 1), (0, 0)],
        };
        for (x0, x1) in spans {
            let (x0, x1) = (x0.max(0), x1.min(width));
            if full {
                hspan(canvas, y, x0, x1, paint);
                continue;
            }
            // Runs of pixels inside the angle range, each painted as a span.
            let mut run = None;
            for x in x0..x1 {
                let inside = in_sector((x - cx, dy), a, b, sweep.0);
                match (inside, run) {
                    (true, None) => run = Some(x),
                    (false, Some(s)) => {
                        hspan(canvas, y, s, x, paint);
                        run = None;
                    }
                    _ => {}
                }
            }
            if let Some(s) = run {
                hspan(canvas, y, s, x1, paint);
            }
        }
    }
}

#[cfg(test)]
mod tests;
