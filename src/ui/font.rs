//! Text from a built-in 5x7 bitmap font: digits, capitals and a few signs, enough for labels
//! such as `DONE`, `12/16` or `TAP THE SUBJECT` on a small screen read at arm's length.
//! Each glyph is 5x7 pixels in a 6x9 cell (one column and two lines of spacing), scaled by
//! an integer factor (each font pixel a `scale x scale` square). Lower case is drawn as
//! capitals; a character the font lacks is drawn as a hollow box, so it shows without
//! failing.

use super::{fill_rect, Paint, Rect};
use crate::platform::screen::Canvas;

/// Glyph width in font pixels.
pub const GLYPH_W: u32 = 5;
/// Glyph height in font pixels.
pub const GLYPH_H: u32 = 7;
/// Horizontal advance per character in font pixels (glyph and one column of spacing).
pub const ADVANCE: u32 = GLYPH_W + 1;
/// Vertical advance per line in font pixels (glyph and two lines of spacing).
pub const LINE: u32 = GLYPH_H + 2;

/// The glyphs: seven rows each, top first, bit 4 the leftmost column.
const GLYPHS: &[(char, [u8; 7])] = &[
    ('0', [0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110]),
    ('1', [0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('2', [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111]),
    ('3', [0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110]),
    ('4', [0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010]),
    ('5', [0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110]),
    ('6', [0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110]),
    ('7', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000]),
    ('8', [0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110]),
    ('9', [0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100]),
    ('A', [0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('B', [0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110]),
    ('C', [0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110]),
    ('D', [0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100]),
    ('E', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111]),
    ('F', [0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('G', [0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111]),
    ('H', [0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001]),
    ('I', [0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110]),
    ('J', [0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100]),
    ('K', [0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001]),
    ('L', [0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111]),
    ('M', [0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001]),
    ('N', [0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001]),
    ('O', [0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('P', [0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000]),
    ('Q', [0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101]),
    ('R', [0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001]),
    ('S', [0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110]),
    ('T', [0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100]),
    ('U', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110]),
    ('V', [0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100]),
    ('W', [0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010]),
    ('X', [0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001]),
    ('Y', [0b10001, 0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100]),
    ('Z', [0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111]),
    (' ', [0; 7]),
    ('.', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100]),
    (',', [0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000]),
    (':', [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000]),
    (';', [0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000]),
    ('/', [0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000]),
    ('-', [0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000]),
    ('+', [0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000]),
    ('=', [0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000]),
    ('%', [0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011]),
    ('!', [0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100]),
    ('?', [0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100]),
    ('(', [0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010]),
    (')', [0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000]),
    ('<', [0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010]),
    ('>', [0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000]),
    ('\'', [0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000]),
    ('"', [0b01010, 0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000]),
    ('#', [0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010]),
    ('*', [0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000]),
    ('_', [0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111]),
];

/// What a character the font lacks is drawn as: a hollow box.
const MISSING: [u8; 7] = [0b11111, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b11111];

/// The glyph of `c` (lower case as capitals; a hollow box when the font lacks it).
pub fn glyph(c: char) -> [u8; 7] {
    let c = c.to_ascii_uppercase();
    GLYPHS.iter().find(|(g, _)| *g == c).map_or(MISSING, |(_, rows)| *rows)
}

/// Width and height in pixels of `s` drawn at `scale`: the longest line's characters times
/// the advance, less the trailing spacing column; lines (split at `\n`) times the line
/// advance, less the spacing under the last. `(0, 0)` for an empty string.
pub fn text_size(s: &str, scale: u32) -> (u32, u32) {
    let longest = s.split('\n').map(|l| l.chars().count() as u32).max().unwrap_or(0);
    let lines = s.split('\n').count() as u32;
    if longest == 0 && lines <= 1 {
        return (0, 0);
    }
    let w = (longest * ADVANCE).saturating_sub(1) * scale;
    (w, (lines * LINE - (LINE - GLYPH_H)) * scale)
}

/// Draws `s` with its top-left corner at (`x`, `y`), each font pixel a `scale x scale`
/// square (`scale` 0 draws nothing), lines split at `\n`. Returns the rectangle
/// [`text_size`] gives, placed there (to centre text, measure first).
pub fn text(canvas: &mut Canvas, x: i32, y: i32, s: &str, scale: u32, paint: impl Into<Paint>) -> Rect {
    let paint = paint.into();
    let step = scale as i32;
    for (line, chars) in s.split('\n').enumerate() {
        let top = y + line as i32 * (LINE as i32 * step);
        for (i, c) in chars.chars().enumerate() {
            let left = x + i as i32 * (ADVANCE as i32 * step);
            for (row, bits) in glyph(c).iter().enumerate() {
                for col in 0..GLYPH_W {
                    if bits >> (GLYPH_W - 1 - col) & 1 == 1 {
                        fill_rect(canvas, Rect::new(left + col as i32 * step, top + row as i32 * step, scale, scale), paint);
                    }
                }
            }
        }
    }
    let (w, h) = text_size(s, scale);
    Rect::new(x, y, w, h)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ui::Color;

    /// The canvas as '#' (any channel set) and '.' rows.
    fn picture(c: &Canvas) -> Vec<String> {
        (0..c.height()).map(|y| c.row(y).chunks_exact(4).map(|p| if p[..3] != [0, 0, 0] { '#' } else { '.' }).collect()).collect()
    }

    #[test]
    fn glyphs_are_unique_and_fit() {
        for (i, (c, rows)) in GLYPHS.iter().enumerate() {
            assert!(rows.iter().all(|&r| r < 1 << GLYPH_W), "{c:?} wider than the glyph");
            assert!(GLYPHS[..i].iter().all(|(d, r)| d != c && (r != rows || *c == ' ')), "{c:?} repeated");
        }
        for c in "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ ./-:%!?".chars() {
            assert_ne!(glyph(c), MISSING, "{c:?}");
        }
        assert_eq!(glyph('e'), glyph('E'));
        assert_eq!(glyph('~'), MISSING);
    }

    #[test]
    fn draws_pixel_exact() {
        let mut c = Canvas::new(13, 8);
        let r = text(&mut c, 1, 0, "1-", 1, Color::WHITE);
        assert_eq!(r, Rect::new(1, 0, 11, 7));
        let want = [
            "...#.........",
            "..##.........",
            "...#.........",
            "...#...#####.",
            "...#.........",
            "...#.........",
            "..###........",
            ".............",
        ];
        assert_eq!(picture(&c), want);
        // Scale 2 doubles every font pixel; clipping keeps the part on the canvas.
        let mut c = Canvas::new(4, 3);
        text(&mut c, -2, 1, "T", 2, Color::WHITE);
        assert_eq!(picture(&c), ["....", "####", "####"]);
    }

    #[test]
    fn sizes() {
        assert_eq!(text_size("", 3), (0, 0));
        assert_eq!(text_size("DONE", 1), (23, 7));
        assert_eq!(text_size("12/16", 3), (87, 21));
        assert_eq!(text_size("TAP\nTHE SUBJECT", 2), (130, 32));
    }
}
