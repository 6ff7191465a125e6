//! STREAM: frames as fast as the camera gives them while the user circles the camera.
//!
//! Every frame that is not blurred is kept. Each one's aperture position (the focal plane's
//! parallax against the detail still, DESIGN.md) is estimated live with the `fast`
//! registration on the centre region or the region the user tapped, at half the frame's
//! resolution (a quarter of the work; the position only has to be good to a pixel or two for
//! the coverage display). The aperture is centred on the detail's viewpoint, so coverage is
//! counted in [`SECTORS`] directions around it: a direction is sampled by frames far enough
//! out (at least half the median radius: frames near the centre sample no direction). The
//! capture stops at the frame count asked for, when every direction has its share, or on
//! "done".

use glam::{DMat3, DVec3};

use super::spots::{done_button, Rect};
use crate::platform::touch::{TouchEvent, TouchKind};
use crate::kernels::pyr_down_size;
use crate::raster::{pyramid::pyr_down, Gray};
use crate::register::{self, ModelChoice, Preset, Reference, Region, Settings};

/// Directions the coverage ring shows.
pub const SECTORS: usize = 12;

/// Where the frames sit in the aperture, by direction.
#[derive(Debug, Clone)]
pub struct Coverage {
    positions: Vec<[f64; 2]>,
    per_sector: u32,
}

impl Coverage {
    /// Coverage for a capture of `frames` frames: each direction wants a share of half of
    /// them (the other half may sit anywhere, inside the ring included).
    pub fn new(frames: usize) -> Coverage {
        Coverage { positions: Vec::new(), per_sector: frames.div_ceil(2 * SECTORS).max(1) as u32 }
    }

    /// A frame at aperture position `p` (detail pixels).
    pub fn add(&mut self, p: [f64; 2]) {
        self.positions.push(p);
    }

    /// Forgets every position (the live region changed: positions on another plane differ).
    pub fn clear(&mut self) {
        self.positions.clear();
    }

    /// Frames each direction wants.
    pub fn per_sector(&self) -> u32 {
        self.per_sector
    }

    /// Frames per direction; sector `k` spans angles `[k, k + 1) * 360 / SECTORS` degrees
    /// from the x axis (y down, so clockwise on the screen).
    pub fn counts(&self) -> [u32; SECTORS] {
        let mut radii: Vec<f64> = self.positions.iter().map(|p| p[0].hypot(p[1])).collect();
        radii.sort_by(f64::total_cmp);
        let mut counts = [0; SECTORS];
        let Some(&median) = radii.get(radii.len() / 2) else { return counts };
        for p in &self.positions {
            let r = p[0].hypot(p[1]);
            if r > 0.0 && r >= median / 2.0 {
                let a = p[1].atan2(p[0]).rem_euclid(std::f64::consts::TAU);
                counts[((a / std::f64::consts::TAU * SECTORS as f64) as usize).min(SECTORS - 1)] += 1;
            }
        }
        counts
    }

    /// True when every direction has its share.
    pub fn is_full(&self) -> bool {
        self.counts().iter().all(|&c| c >= self.per_sector)
    }
}

/// The live registration of STREAM: the `fast` preset on one region, at half resolution.
pub struct Live {
    reference: Reference,
    settings: Settings,
    /// Half-resolution frame pixels to detail pixels, the plain scaling (no parallax).
    scaling: DMat3,
    centre: DVec3,
    region: Region,
}

impl Live {
    /// Registration of `frame_size` frames on `region` (detail pixels) of the detail still.
    pub fn new(detail: &Gray, frame_size: (usize, usize), region: Region) -> Live {
        let half = pyr_down_size(frame_size.0, frame_size.1);
        let settings = Settings::preset(Preset::Fast, ModelChoice::Auto, 1);
        let reference = Reference::new(detail, half, region, &settings);
        let scaling = register::scaling(half, (detail.width(), detail.height()));
        let centre = DVec3::new((half.0 as f64 - 1.0) / 2.0, (half.1 as f64 - 1.0) / 2.0, 1.0);
        Live { reference, settings, scaling, centre, region }
    }

    /// The region it registers on.
    pub fn region(&self) -> Region {
        self.region
    }

    /// Frame number `index` (full-size grey)'s aperture position in detail pixels, or `None`
    /// when it does not register.
    pub fn position(&self, frame: &Gray, index: usize) -> Option<[f64; 2]> {
        let half = pyr_down(frame);
        let report = register::register_frame(&self.reference, &half, &self.settings, index).ok()?;
        let m = DMat3::from_cols_array(&report.matrix?).transpose();
        let (a, b) = (m * self.centre, self.scaling * self.centre);
        let p = [a.x / a.z - b.x, a.y / a.z - b.y];
        p.iter().all(|v| v.is_finite()).then_some(p)
    }
}

/// The centre region STREAM registers on before the user taps one: a third of the detail's
/// shorter side, square, in the middle.
pub fn centre_region(detail: (usize, usize)) -> Region {
    region_at(detail, detail.0 as f64 / 2.0, detail.1 as f64 / 2.0)
}

/// A square region a third of the detail's shorter side centred on `(x, y)` (detail pixels),
/// moved inside the detail where it would stick out.
pub fn region_at(detail: (usize, usize), x: f64, y: f64) -> Region {
    let side = (detail.0.min(detail.1) / 3).max(1) as f64;
    let place = |c: f64, len: usize| (c - side / 2.0).round().clamp(0.0, (len as f64 - side).max(0.0)) as u32;
    Region { x: place(x, detail.0), y: place(y, detail.1), w: side as u32, h: side as u32 }
}

/// What the STREAM controller says about a frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Decision {
    /// Keep it.
    Take,
    /// Blurred: dropped.
    Blurred,
    /// The capture is over.
    Stop,
}

/// The STREAM state: frames kept, coverage, the "done" button and taps.
#[derive(Debug, Clone)]
pub struct Stream {
    wanted: usize,
    kept: usize,
    coverage: Coverage,
    done: Rect,
    /// Where a touch landed, while it is down.
    landed: Option<(i32, i32)>,
    tapped: Option<(i32, i32)>,
    finished: bool,
}

/// A touch that moves less than this (screen pixels) between landing and lifting is a tap.
const TAP_SLOP: i32 = 24;

impl Stream {
    /// STREAM on a `width x height` screen, stopping at `frames` frames.
    pub fn new(screen: (usize, usize), frames: usize) -> Stream {
        Stream { wanted: frames, kept: 0, coverage: Coverage::new(frames), done: done_button(screen), landed: None, tapped: None, finished: false }
    }

    /// Frames kept so far.
    pub fn kept(&self) -> usize {
        self.kept
    }

    /// Frames asked for.
    pub fn wanted(&self) -> usize {
        self.wanted
    }

    /// The coverage so far.
    pub fn coverage(&self) -> &Coverage {
        &self.coverage
    }

    /// The "done" button.
    pub fn done_button(&self) -> Rect {
        self.done
    }

    /// True once the capture is over.
    pub fn is_finished(&self) -> bool {
        self.finished
    }

    /// Follows a touch: a tap on "done" ends the capture; a tap elsewhere asks for the live
    /// region there ([`Stream::take_tap`]).
    pub fn on_touch(&mut self, e: &TouchEvent) {
        match e.kind {
            TouchKind::Down => self.landed = Some((e.x, e.y)),
            TouchKind::Move => {}
            TouchKind::Up => {
                if let Some((x, y)) = self.landed.take() {
                    if (e.x - x).abs().max((e.y - y).abs()) <= TAP_SLOP {
                        let on_done = |x, y| (self.done[0]..self.done[2]).contains(&x) && (self.done[1]..self.done[3]).contains(&y);
                        if on_done(x, y) && on_done(e.x, e.y) {
                            self.finished = true;
                        } else {
                            self.tapped = Some((x, y));
                        }
                    }
                }
            }
        }
    }

    /// A tap on the viewfinder since the last call (screen pixels), once.
    pub fn take_tap(&mut self) -> Option<(i32, i32)> {
        self.tapped.take()
    }

    /// The live region changed: coverage starts again on the new plane.
    pub fn region_changed(&mut self) {
        self.coverage.clear();
    }

    /// Decides about a frame: `sharp` from the blur test. Call [`Stream::taken`] once a kept
    /// frame is on disk.
    pub fn on_frame(&self, sharp: bool) -> Decision {
        if self.finished {
            Decision::Stop
        } else if sharp {
            Decision::Take
        } else {
            Decision::Blurred
        }
    }

    /// A kept frame is on disk, at aperture position `position` if it registered.
    pub fn taken(&mut self, position: Option<[f64; 2]>) {
        self.kept += 1;
        if let Some(p) = position {
            self.coverage.add(p);
        }
        if self.kept >= self.wanted || self.coverage.is_full() {
            self.finished = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::synthetic::Scene;

    #[test]
    fn coverage_counts_directions_outside_half_the_median_radius() {
        let mut c = Coverage::new(48);
        assert_eq!(c.per_sector(), 2);
        assert_eq!(c.counts(), [0; SECTORS]);
        for k in 0..SECTORS {
            let a = std::f64::consts::TAU * (k as f64 + 0.5) / SECTORS as f64;
            c.add([10.0 * a.cos(), 10.0 * a.sin()]);
        }
        assert_eq!(c.counts(), [1; SECTORS]);
        assert!(!c.is_full());
        c.add([0.5, 0.0]);
        assert_eq!(c.counts(), [1; SECTORS], "a frame near the centre samples no direction");
        for k in 0..SECTORS {
            let a = std::f64::consts::TAU * (k as f64 + 0.5) / SECTORS as f64;
            c.add([8.0 * a.cos(), 8.0 * a.sin()]);
        }
        assert!(c.is_full());
        // Sector 3 spans 90..120 degrees: straight down on the screen (y down) is sector 3.
        let mut d = Coverage::new(1);
        d.add([0.0, 5.0]);
        assert_eq!(d.counts()[3], 1);
    }

    #[test]
    fn stops_at_the_frame_count_or_full_coverage_or_done() {
        let mut s = Stream::new((800, 480), 3);
        assert_eq!(s.on_frame(false), Decision::Blurred);
        for _ in 0..3 {
            assert_eq!(s.on_frame(true), Decision::Take);
            s.taken(None);
        }
        assert!(s.is_finished());
        assert_eq!(s.on_frame(true), Decision::Stop);
        let mut s = Stream::new((800, 480), 64);
        let ev = |kind, x, y| TouchEvent { t_ms: 0, kind, x, y };
        s.on_touch(&ev(TouchKind::Down, 300, 200));
        s.on_touch(&ev(TouchKind::Up, 310, 205));
        assert_eq!((s.take_tap(), s.take_tap()), (Some((300, 200)), None));
        s.on_touch(&ev(TouchKind::Down, 300, 200));
        s.on_touch(&ev(TouchKind::Up, 400, 205));
        assert_eq!(s.take_tap(), None, "a drag is not a tap");
        s.on_touch(&ev(TouchKind::Down, 700, 20));
        s.on_touch(&ev(TouchKind::Up, 702, 22));
        assert!(s.is_finished() && s.take_tap().is_none());
    }

    #[test]
    fn regions_stay_inside_the_detail() {
        assert_eq!(centre_region((900, 600)), Region { x: 350, y: 200, w: 200, h: 200 });
        assert_eq!(region_at((900, 600), 5.0, 590.0), Region { x: 0, y: 400, w: 200, h: 200 });
    }

    #[test]
    fn live_positions_follow_the_scene_parallax() {
        // A 640x480 detail and 320x240 frames; the box plane (index 1) is the focal plane.
        let scene = Scene::new(5, (640, 480), 2, &[(0.03, 8)]);
        let detail = scene.detail().to_gray();
        let [x, y, w, h] = scene.plane_region(1, 120, 120).expect("the box has room for a region");
        let region = Region { x: x as u32, y: y as u32, w: w as u32, h: h as u32 };
        let live = Live::new(&detail, scene.frame_size(), region);
        for i in 0..scene.offsets.len() {
            let truth = scene.aperture_position(i, 1);
            let p = live.position(&scene.frame(i).to_gray(), i).expect("registers");
            let err = (p[0] - truth[0]).hypot(p[1] - truth[1]);
            assert!(err < 1.5, "frame {i}: {p:?} against {truth:?}");
        }
    }
}
