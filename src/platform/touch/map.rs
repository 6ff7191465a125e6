//! From a device's raw axis values to screen pixels: scale each axis's absinfo range onto the
//! panel's pixels, then turn by the mounting rotation. Integer arithmetic only, so the host
//! and the device map every raw value to the same pixel.

use std::fmt;
use std::str::FromStr;

use super::TouchError;

/// The largest screen side accepted, in pixels. Far above any phone panel; it bounds the
/// mapping's products to `2^32 (raw span) * 2^16 * 2`, well inside `i64`.
pub const MAX_SCREEN_SIDE: usize = 1 << 16;

/// A raw axis range as the device's absinfo reports it (`minimum..=maximum`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AbsRange {
    /// The value at the panel's left or top edge.
    pub min: i32,
    /// The value at the panel's right or bottom edge.
    pub max: i32,
}

/// How the touch panel is mounted against the screen, in degrees clockwise, as the user
/// looking at the screen sees it (`--rotate`).
///
/// The panel's own origin (its raw minimum x and minimum y) sits at the screen's top-left
/// corner for `0`, top-right for `90`, bottom-right for `180` and bottom-left for `270`. With
/// `W`x`H` the screen and `(px, py)` a touch in the panel's own pixels (`px` along its raw x
/// axis, spanning `H` pixels for 90 and 270 and `W` otherwise), the screen point is:
///
/// | rotate | screen x    | screen y    | the panel's raw x axis points |
/// |--------|-------------|-------------|-------------------------------|
/// | 0      | `px`        | `py`        | right                         |
/// | 90     | `W-1-py`    | `px`        | down                          |
/// | 180    | `W-1-px`    | `H-1-py`    | left                          |
/// | 270    | `py`        | `H-1-px`    | up                            |
///
/// If touches land mirrored through the centre, the panel needs 180; if they land turned a
/// quarter, 90 and 270 are each other's inverse, so the other one is right.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rotation {
    /// Panel and screen share their axes.
    #[default]
    R0,
    /// The panel is turned a quarter clockwise.
    R90,
    /// The panel is upside down.
    R180,
    /// The panel is turned a quarter anticlockwise.
    R270,
}

impl Rotation {
    /// Every rotation, in order.
    pub const ALL: [Rotation; 4] = [Rotation::R0, Rotation::R90, Rotation::R180, Rotation::R270];

    /// The rotation in degrees clockwise.
    pub fn degrees(self) -> u32 {
        match self {
            Rotation::R0 => 0,
            Rotation::R90 => 90,
            Rotation::R180 => 180,
            Rotation::R270 => 270,
        }
    }

    /// Whether the panel's axes are swapped against the screen's.
    fn quarter(self) -> bool {
        matches!(self, Rotation::R90 | Rotation::R270)
    }
}

impl fmt::Display for Rotation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.degrees())
    }
}

impl FromStr for Rotation {
    type Err = TouchError;

    /// Parses `0`, `90`, `180` or `270`.
    fn from_str(s: &str) -> Result<Self, TouchError> {
        match s {
            "0" => Ok(Rotation::R0),
            "90" => Ok(Rotation::R90),
            "180" => Ok(Rotation::R180),
            "270" => Ok(Rotation::R270),
            _ => Err(TouchError::BadRotation { text: s.to_owned() }),
        }
    }
}

/// Maps raw `(x, y)` axis values of one device to screen pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Mapping {
    x: AbsRange,
    y: AbsRange,
    width: i32,
    height: i32,
    rotate: Rotation,
}

impl Mapping {
    /// A mapping from the device's ranges onto a `screen` (width, height) panel mounted at
    /// `rotate`. `device` names the device in errors.
    ///
    /// # Errors
    /// [`TouchError::EmptyRange`] when an axis has `max <= min` (nothing to scale),
    /// [`TouchError::BadScreen`] when a screen side is 0 or above [`MAX_SCREEN_SIDE`].
    pub fn new(
        device: &str,
        x: AbsRange,
        y: AbsRange,
        screen: (usize, usize),
        rotate: Rotation,
    ) -> Result<Mapping, TouchError> {
        let (w, h) = screen;
        if w == 0 || h == 0 || w > MAX_SCREEN_SIDE || h > MAX_SCREEN_SIDE {
            return Err(TouchError::BadScreen { width: w, height: h });
        }
        for (axis, r) in [("x", x), ("y", y)] {
            if r.max <= r.min {
                return Err(TouchError::EmptyRange {
                    device: device.to_owned(),
                    axis,
                    min: r.min,
                    max: r.max,
                });
            }
        }
        // Both sides are at most 2^16, checked above.
        Ok(Mapping { x, y, width: w as i32, height: h as i32, rotate })
    }

    /// The screen pixel of raw values `(rx, ry)`: each clamped into its range, scaled so the
    /// range's ends land on the panel's first and last pixel (rounded to nearest, ties up),
    /// then rotated. Always inside the screen.
    pub fn map(&self, rx: i32, ry: i32) -> (i32, i32) {
        let (w, h) = (self.width, self.height);
        let (pw, ph) = if self.rotate.quarter() { (h, w) } else { (w, h) };
        let px = scale(rx, self.x, pw);
        let py = scale(ry, self.y, ph);
        match self.rotate {
            Rotation::R0 => (px, py),
            Rotation::R90 => (w - 1 - py, px),
            Rotation::R180 => (w - 1 - px, h - 1 - py),
            Rotation::R270 => (py, h - 1 - px),
        }
    }
}

/// `v` clamped into `r`, then `r.min..=r.max` onto `0..=n-1`, rounded to nearest with ties
/// up: `((v - min) * (n - 1) * 2 + span) / (2 * span)`. In i64: `span < 2^32`, `n <= 2^16`.
fn scale(v: i32, r: AbsRange, n: i32) -> i32 {
    let span = i64::from(r.max) - i64::from(r.min);
    let off = i64::from(v.clamp(r.min, r.max)) - i64::from(r.min);
    let steps = i64::from(n - 1);
    // off <= span, so the quotient is at most n - 1 and fits i32.
    ((off * steps * 2 + span) / (2 * span)) as i32
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mapping(x: (i32, i32), y: (i32, i32), screen: (usize, usize), r: Rotation) -> Mapping {
        let x = AbsRange { min: x.0, max: x.1 };
        let y = AbsRange { min: y.0, max: y.1 };
        Mapping::new("test", x, y, screen, r).unwrap()
    }

    #[test]
    fn range_ends_land_on_the_edge_pixels_and_outside_values_clamp() {
        // A non-zero minimum and a range far larger than the screen.
        let m = mapping((-100, 32667), (200, 9_000_200), (800, 480), Rotation::R0);
        assert_eq!(m.map(-100, 200), (0, 0));
        assert_eq!(m.map(32667, 9_000_200), (799, 479));
        assert_eq!(m.map(-5000, i32::MIN), (0, 0));
        assert_eq!(m.map(i32::MAX, i32::MAX), (799, 479));
        // The middle of each range is the middle of the screen (799 / 2 = 399.5 rounds up).
        assert_eq!(m.map(16283 + 1, 4_500_200), (400, 240));
    }

    #[test]
    fn a_range_smaller_than_the_screen_spreads_over_it() {
        // 0..=9 onto 0..=99: each raw step is 11 pixels.
        let m = mapping((0, 9), (0, 9), (100, 100), Rotation::R0);
        let xs: Vec<i32> = (0..10).map(|v| m.map(v, 0).0).collect();
        assert_eq!(xs, [0, 11, 22, 33, 44, 55, 66, 77, 88, 99]);
    }

    #[test]
    fn the_whole_i32_range_maps_without_overflow() {
        let m = mapping((i32::MIN, i32::MAX), (i32::MIN, i32::MAX), (MAX_SCREEN_SIDE, 3), Rotation::R0);
        assert_eq!(m.map(i32::MIN, i32::MIN), (0, 0));
        assert_eq!(m.map(i32::MAX, i32::MAX), (MAX_SCREEN_SIDE as i32 - 1, 2));
        assert_eq!(m.map(0, 0), (32768, 1));
    }

    /// Each rotation on a 4x3 screen (the panel 3x4 for the quarter turns), on a raw range
    /// of one unit a pixel with a non-zero minimum: the panel's corners and its raw x axis.
    #[test]
    fn each_rotation_puts_the_panel_origin_and_axes_where_documented() {
        let screen = (4, 3);
        // (rotation, panel origin on screen, one step along raw x, one step along raw y)
        let cases = [
            (Rotation::R0, (0, 0), (1, 0), (0, 1)),
            (Rotation::R90, (3, 0), (0, 1), (-1, 0)),
            (Rotation::R180, (3, 2), (-1, 0), (0, -1)),
            (Rotation::R270, (0, 2), (0, -1), (1, 0)),
        ];
        for (r, origin, dx, dy) in cases {
            let (pw, ph) = if r.quarter() { (3, 4) } else { (4, 3) };
            let m = mapping((10, 10 + pw - 1), (20, 20 + ph - 1), screen, r);
            assert_eq!(m.map(10, 20), origin, "{r}");
            assert_eq!(m.map(11, 20), (origin.0 + dx.0, origin.1 + dx.1), "{r} raw x");
            assert_eq!(m.map(10, 21), (origin.0 + dy.0, origin.1 + dy.1), "{r} raw y");
            // The far panel corner is the screen corner opposite the origin.
            assert_eq!(m.map(10 + pw - 1, 20 + ph - 1), (3 - origin.0, 2 - origin.1), "{r} far");
        }
    }

    #[test]
    fn every_rotation_covers_the_screen_exactly() {
        for r in Rotation::ALL {
            let (pw, ph) = if r.quarter() { (3, 5) } else { (5, 3) };
            let m = mapping((0, pw - 1), (0, ph - 1), (5, 3), r);
            let mut seen = std::collections::HashSet::new();
            for rx in 0..pw {
                for ry in 0..ph {
                    let (x, y) = m.map(rx, ry);
                    assert!((0..5).contains(&x) && (0..3).contains(&y), "{r}: ({x}, {y})");
                    seen.insert((x, y));
                }
            }
            assert_eq!(seen.len(), 15, "{r}");
        }
    }

    #[test]
    fn empty_ranges_and_bad_screens_are_errors() {
        let ok = AbsRange { min: 0, max: 10 };
        let flat = AbsRange { min: 5, max: 5 };
        let e = Mapping::new("/dev/input/event3", ok, flat, (800, 480), Rotation::R0).unwrap_err();
        assert_eq!(e.to_string(), "touchscreen /dev/input/event3: the y axis has an empty range 5..5");
        assert!(matches!(
            Mapping::new("t", ok, ok, (0, 480), Rotation::R0),
            Err(TouchError::BadScreen { width: 0, height: 480 })
        ));
        assert!(Mapping::new("t", ok, ok, (MAX_SCREEN_SIDE + 1, 480), Rotation::R0).is_err());
    }

    #[test]
    fn rotations_parse_from_degrees_only() {
        for r in Rotation::ALL {
            assert_eq!(r.to_string().parse::<Rotation>().unwrap(), r);
        }
        for bad in ["", "45", "-90", "360", "90 ", "R90"] {
            let e = bad.parse::<Rotation>().unwrap_err();
            assert_eq!(e.to_string(), format!("--rotate must be 0, 90, 180 or 270 (degrees clockwise), not `{bad}`"));
        }
    }
}

#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Any range, value, screen and rotation lands on the screen; along each raw axis the
        /// screen coordinate moves one way only.
        #[test]
        fn any_value_maps_onto_the_screen_monotonically(
            (min, max) in (any::<i32>(), any::<i32>()).prop_filter("a range", |(a, b)| a < b),
            v in any::<i32>(),
            dv in 0..1_000_000i32,
            w in 1..2000usize,
            h in 1..2000usize,
            r in proptest::sample::select(Rotation::ALL.to_vec()),
        ) {
            let range = AbsRange { min, max };
            let m = Mapping::new("p", range, range, (w, h), r).unwrap();
            let (x, y) = m.map(v, v);
            prop_assert!((0..w as i32).contains(&x) && (0..h as i32).contains(&y));
            let v2 = v.saturating_add(dv);
            let (ax, ay) = (m.map(v2, min), m.map(min, v2));
            let (bx, by) = (m.map(v, min), m.map(min, v));
            // One raw axis moves one screen coordinate; which one and which way is the
            // rotation's (its table).
            let (sx, sy): ((i32, i32), (i32, i32)) = match r {
                Rotation::R0 => ((1, 0), (0, 1)),
                Rotation::R90 => ((0, 1), (-1, 0)),
                Rotation::R180 => ((-1, 0), (0, -1)),
                Rotation::R270 => ((0, -1), (1, 0)),
            };
            let along = |a: (i32, i32), b: (i32, i32), s: (i32, i32)| {
                (a.0 - b.0) * s.0 + (a.1 - b.1) * s.1 >= 0 && (a.0 - b.0) * s.1 == 0 && (a.1 - b.1) * s.0 == 0
            };
            prop_assert!(along(ax, bx, sx), "raw x: {bx:?} -> {ax:?}");
            prop_assert!(along(ay, by, sy), "raw y: {by:?} -> {ay:?}");
        }
    }
}
