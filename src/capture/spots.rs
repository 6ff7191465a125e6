//! SPOTS: frames taken where the touch point enters spots on concentric rings.
//!
//! The user keeps a finger still in space on the screen and moves the camera, so the touch
//! point slides over the screen by the camera's own displacement (opposite in sign, scaled
//! by the screen's pixel density). A spot on the screen is therefore a place in the synthetic
//! aperture: rings of spots around the point where the finger landed sample the aperture on
//! concentric circles, and the frame taken when the point is inside a spot sits there.
//!
//! Layout: a centre spot, and ring `k` (1..=N) of radius `k R / N` holding `6k` spots
//! (hexagonal packing: neighbours on a ring are about as far apart as the rings). `R` is
//! 0.3 of the screen's shorter side: with a phone's 10 px/mm, a 14 mm camera sweep for
//! 480 rows. The pattern starts at the screen centre and moves, clamped to stay on the
//! screen, to where the finger lands, until the first spot is taken (after that, moving it
//! would misplace every spot taken since).

use crate::platform::touch::{TouchEvent, TouchKind};

/// One spot on the screen.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Spot {
    /// Centre column, screen pixels.
    pub x: f32,
    /// Centre row, screen pixels.
    pub y: f32,
    /// Ring (0 = the centre spot).
    pub ring: u32,
}

/// Where the rings of spots lie on the screen.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    screen: (usize, usize),
    centre: (f32, f32),
    /// Spot offsets from the centre.
    offsets: Vec<(f32, f32, u32)>,
    /// Radius of the outer ring.
    radius: f32,
    /// Radius of a spot.
    spot_radius: f32,
}

/// Largest ring count: 1 + 3N(N+1) spots, 91 at N = 5; more would be a capture of hundreds.
pub const MAX_RINGS: u32 = 5;

impl Layout {
    /// `rings` rings (1..=[`MAX_RINGS`]) centred on a `width x height` screen.
    ///
    /// # Panics
    /// When `rings` is 0 or above [`MAX_RINGS`] (the command line checks it).
    pub fn new(screen: (usize, usize), rings: u32) -> Layout {
        assert!((1..=MAX_RINGS).contains(&rings), "rings {rings} outside 1..={MAX_RINGS}");
        let radius = 0.3 * screen.0.min(screen.1) as f32;
        let step = radius / rings as f32;
        let mut offsets = vec![(0.0, 0.0, 0)];
        for k in 1..=rings {
            let n = 6 * k;
            let r = step * k as f32;
            // Alternate rings start half a spot turned, so no spot shadows an inner one.
            let phase = if k % 2 == 0 { std::f32::consts::PI / n as f32 } else { 0.0 };
            offsets.extend((0..n).map(|i| {
                let a = phase + std::f32::consts::TAU * i as f32 / n as f32;
                (r * a.cos(), r * a.sin(), k)
            }));
        }
        // Neighbours are `step` apart along a ring's radius and about `1.05 step` along it.
        let spot_radius = 0.36 * step;
        let centre = (screen.0 as f32 / 2.0, screen.1 as f32 / 2.0);
        Layout { screen, centre, offsets, radius, spot_radius }
    }

    /// Number of spots.
    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    /// Always false: there is at least the centre spot.
    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
    }

    /// Spot `i`.
    ///
    /// # Panics
    /// When `i >= len()`.
    pub fn spot(&self, i: usize) -> Spot {
        let (dx, dy, ring) = self.offsets[i];
        Spot { x: self.centre.0 + dx, y: self.centre.1 + dy, ring }
    }

    /// Every spot.
    pub fn spots(&self) -> impl Iterator<Item = Spot> + '_ {
        (0..self.len()).map(|i| self.spot(i))
    }

    /// Radius of a spot, screen pixels.
    pub fn spot_radius(&self) -> f32 {
        self.spot_radius
    }

    /// The pattern's centre.
    pub fn centre(&self) -> (f32, f32) {
        self.centre
    }

    /// Moves the pattern's centre to `(x, y)`, clamped so every spot stays on the screen.
    pub fn recentre(&mut self, x: f32, y: f32) {
        let margin = self.radius + self.spot_radius;
        let clamp = |v: f32, len: usize| {
            let (lo, hi) = (margin, len as f32 - margin);
            if lo > hi { len as f32 / 2.0 } else { v.clamp(lo, hi) }
        };
        self.centre = (clamp(x, self.screen.0), clamp(y, self.screen.1));
    }

    /// The spot containing the point `(x, y)`, if any (spots do not overlap).
    pub fn hit(&self, x: f32, y: f32) -> Option<usize> {
        let r2 = self.spot_radius * self.spot_radius;
        self.spots().position(|s| (s.x - x).powi(2) + (s.y - y).powi(2) <= r2)
    }
}

/// A screen rectangle `[x0, y0, x1, y1)`, the "done" button.
pub type Rect = [i32; 4];

/// The "done" button of a `width x height` screen: the top right corner, a fifth of the width
/// by an eighth of the height (at least 96x48, a fingertip).
pub fn done_button(screen: (usize, usize)) -> Rect {
    let (w, h) = (screen.0 as i32, screen.1 as i32);
    let (bw, bh) = ((w / 5).max(96).min(w), (h / 8).max(48).min(h));
    [w - bw, 0, w, bh]
}

fn inside(r: &Rect, x: i32, y: i32) -> bool {
    (r[0]..r[2]).contains(&x) && (r[1]..r[3]).contains(&y)
}

/// What the SPOTS controller asks of the capture loop after a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decision {
    /// Keep this frame for spot `spot`.
    Take {
        /// The spot.
        spot: usize,
    },
    /// The touch point is in an open spot, but the frame is blurred: the spot stays open.
    Blurred {
        /// The spot.
        spot: usize,
    },
    /// Nothing to take.
    Skip,
}

/// The SPOTS state: the layout, which spots are taken, where the finger is.
#[derive(Debug, Clone)]
pub struct Spots {
    layout: Layout,
    taken: Vec<bool>,
    finger: Option<(i32, i32)>,
    done: Rect,
    /// A touch that landed on the "done" button and has not lifted.
    pressing_done: bool,
    finished: bool,
}

impl Spots {
    /// SPOTS on a `width x height` screen with `rings` rings.
    pub fn new(screen: (usize, usize), rings: u32) -> Spots {
        let layout = Layout::new(screen, rings);
        let taken = vec![false; layout.len()];
        Spots { layout, taken, finger: None, done: done_button(screen), pressing_done: false, finished: false }
    }

    /// The layout as it is now.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Whether spot `i` has its frame.
    pub fn is_taken(&self, i: usize) -> bool {
        self.taken[i]
    }

    /// Spots taken so far.
    pub fn taken_count(&self) -> usize {
        self.taken.iter().filter(|&&t| t).count()
    }

    /// The finger's position, while it is down.
    pub fn finger(&self) -> Option<(i32, i32)> {
        self.finger
    }

    /// The "done" button.
    pub fn done_button(&self) -> Rect {
        self.done
    }

    /// True once every spot is taken or "done" was tapped.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Follows a touch event. A touch that lands on "done" and lifts there finishes the
    /// capture; it never takes a spot. A landing elsewhere, before the first spot is taken,
    /// moves the pattern there: the finger's place in space is the aperture's centre.
    pub fn on_touch(&mut self, e: &TouchEvent) {
        match e.kind {
            TouchKind::Down => {
                if inside(&self.done, e.x, e.y) {
                    self.pressing_done = true;
                    self.finger = None;
                    return;
                }
                if self.taken_count() == 0 {
                    self.layout.recentre(e.x as f32, e.y as f32);
                }
                self.finger = Some((e.x, e.y));
            }
            TouchKind::Move if !self.pressing_done => self.finger = Some((e.x, e.y)),
            TouchKind::Move => {}
            TouchKind::Up => {
                if self.pressing_done && inside(&self.done, e.x, e.y) {
                    self.finished = true;
                }
                self.pressing_done = false;
                self.finger = None;
            }
        }
    }

    /// Decides about the frame that arrived now, given whether it is sharp enough
    /// ([`super::sharpness::Sharpness::accept`]): with the finger in an open spot, a sharp
    /// frame is taken for it. Call [`Spots::mark_taken`] once the frame is stored.
    pub fn on_frame(&self, sharp: bool) -> Decision {
        if self.finished {
            return Decision::Skip;
        }
        let Some((x, y)) = self.finger else { return Decision::Skip };
        match self.layout.hit(x as f32, y as f32) {
            Some(spot) if !self.taken[spot] => {
                if sharp { Decision::Take { spot } } else { Decision::Blurred { spot } }
            }
            _ => Decision::Skip,
        }
    }

    /// Spot `spot` has its frame on disk; the capture is finished when it was the last.
    pub fn mark_taken(&mut self, spot: usize) {
        self.taken[spot] = true;
        if self.taken.iter().all(|&t| t) {
            self.finished = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ev(kind: TouchKind, x: i32, y: i32) -> TouchEvent {
        TouchEvent { t_ms: 0, kind, x, y }
    }

    #[test]
    fn rings_hold_one_plus_3n_n_plus_1_spots_that_do_not_overlap() {
        for rings in 1..=MAX_RINGS {
            let l = Layout::new((800, 480), rings);
            assert_eq!(l.len(), 1 + 3 * (rings * (rings + 1)) as usize);
            let s: Vec<Spot> = l.spots().collect();
            for (i, a) in s.iter().enumerate() {
                assert!(a.x - l.spot_radius() >= 0.0 && a.x + l.spot_radius() <= 800.0 && a.y - l.spot_radius() >= 0.0 && a.y + l.spot_radius() <= 480.0, "{a:?} off screen");
                for b in &s[i + 1..] {
                    let d = ((a.x - b.x).powi(2) + (a.y - b.y).powi(2)).sqrt();
                    assert!(d > 2.0 * l.spot_radius(), "rings {rings}: {a:?} and {b:?} overlap");
                }
                assert_eq!(l.hit(a.x, a.y), Some(i));
            }
        }
    }

    #[test]
    fn pattern_follows_the_first_landing_clamped_then_stays() {
        let mut s = Spots::new((800, 480), 2);
        s.on_touch(&ev(TouchKind::Down, 300, 250));
        assert_eq!(s.layout().centre(), (300.0, 250.0));
        s.on_touch(&ev(TouchKind::Up, 300, 250));
        s.on_touch(&ev(TouchKind::Down, 5, 5));
        let (cx, cy) = s.layout().centre();
        let margin = 0.3 * 480.0 + s.layout().spot_radius();
        assert!((cx - margin).abs() < 1e-3 && (cy - margin).abs() < 1e-3, "clamped to {cx},{cy}");
        assert_eq!(s.on_frame(true), Decision::Skip, "(5, 5) is in no spot");
        s.on_touch(&ev(TouchKind::Move, cx as i32, cy as i32));
        assert_eq!(s.on_frame(true), Decision::Take { spot: 0 });
        s.mark_taken(0);
        s.on_touch(&ev(TouchKind::Up, cx as i32, cy as i32));
        s.on_touch(&ev(TouchKind::Down, 400, 240));
        assert_eq!(s.layout().centre(), (cx, cy), "no move after the first spot");
    }

    #[test]
    fn blurred_frames_leave_the_spot_open_and_taken_spots_are_not_taken_again() {
        let mut s = Spots::new((800, 480), 1);
        s.on_touch(&ev(TouchKind::Down, 400, 240));
        assert_eq!(s.on_frame(false), Decision::Blurred { spot: 0 });
        assert_eq!(s.on_frame(true), Decision::Take { spot: 0 });
        s.mark_taken(0);
        assert_eq!(s.on_frame(true), Decision::Skip);
        for i in 1..s.layout().len() {
            let p = s.layout().spot(i);
            s.on_touch(&ev(TouchKind::Move, p.x.round() as i32, p.y.round() as i32));
            assert_eq!(s.on_frame(true), Decision::Take { spot: i });
            assert!(!s.is_finished());
            s.mark_taken(i);
        }
        assert!(s.is_finished() && s.taken_count() == 7);
        assert_eq!(s.on_frame(true), Decision::Skip);
    }

    #[test]
    fn done_needs_a_tap_that_lands_and_lifts_on_the_button() {
        let mut s = Spots::new((800, 480), 2);
        let [x0, y0, x1, y1] = s.done_button();
        assert_eq!([x0, y0, x1, y1], [640, 0, 800, 60]);
        // The holding finger sliding onto the button and lifting there is not a tap.
        s.on_touch(&ev(TouchKind::Down, 400, 240));
        s.on_touch(&ev(TouchKind::Move, 700, 30));
        s.on_touch(&ev(TouchKind::Up, 700, 30));
        assert!(!s.is_finished());
        // Landing on it and sliding off cancels.
        s.on_touch(&ev(TouchKind::Down, 700, 30));
        s.on_touch(&ev(TouchKind::Move, 500, 300));
        assert_eq!(s.finger(), None, "a press on done does not move the touch point");
        s.on_touch(&ev(TouchKind::Up, 500, 300));
        assert!(!s.is_finished());
        s.on_touch(&ev(TouchKind::Down, 700, 30));
        s.on_touch(&ev(TouchKind::Up, 705, 33));
        assert!(s.is_finished());
        assert_eq!(s.on_frame(true), Decision::Skip);
    }
}
