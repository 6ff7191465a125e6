//! `aperture capture`: the detail still, the frames of SPOTS or STREAM, the focus region the
//! user picks, the preview.
//!
//! One loop per frame: the touch events up to the frame's time (so a replayed capture, frames
//! and touches on one recorded clock, is deterministic), the blur test, the mode's decision,
//! the frame into the session as it is taken (raw, so writing keeps up with the camera), the
//! viewfinder on the screen. Every touch event used is appended to `SESSION/touch.log`.
//!
//! A fault during capture (the camera stops, the touchscreen goes away, the disk fills) ends
//! it: the frames taken are on disk, the session stays marked incomplete, and the error says
//! so. When the capture ends well the session is marked complete at once; the focus pick and
//! the preview come after, then the raw frames become PNGs ([`crate::session::compact`]); the
//! folder stays locked until then, so `aperture check --repair` is refused until the capture is over.

use std::path::{Path, PathBuf};
use std::time::Instant;

use super::sharpness::{self, Sharpness};
use super::spots::{self, Spots};
use super::stream::{self, Live, Stream};
use super::{CaptureError, Frame, FrameSource};
use crate::platform::screen::Screen;
use crate::platform::touch::{Touch, TouchError, TouchEvent, TouchKind, TouchLog};
use crate::raster::{Gray, RasterError};
use crate::register::{self, FailureKind, Region, RegisterError};
use crate::render::{Reconstruct, RenderError};
use crate::render::preview::PreviewSet;
use crate::session::{self, FrameEntry, Mode, Session, SessionError, SessionWriter, Storage};
use crate::ui::{views, Fit, FittedImage, Rect, Viewfinder};

/// Which capture, and how many frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CaptureMode {
    /// Spots on `rings` concentric rings.
    Spots {
        /// Ring count (1..=[`spots::MAX_RINGS`]).
        rings: u32,
    },
    /// Frames as fast as they come, up to `frames`.
    Stream {
        /// Frames to keep at most.
        frames: usize,
    },
}

/// The devices of a capture.
pub struct Devices {
    /// The camera (or a replayed session).
    pub camera: Box<dyn FrameSource>,
    /// The touchscreen or a replayed log; `None` for `--touch none`.
    pub touch: Option<Box<dyn Touch>>,
    /// The screen.
    pub screen: Box<dyn Screen>,
    /// When the touch clock started (its events' `t_ms` count from there).
    pub touch_start: Instant,
    /// The touch events are a replayed log, on the capture's recorded clock already.
    pub touch_replayed: bool,
}

/// What a finished capture made.
#[derive(Debug)]
pub struct Captured {
    /// The session, complete, its frames PNGs.
    pub session: Session,
    /// The focus region the user picked (detail pixels).
    pub focus: Region,
}

/// Errors that end a capture. Those after the session was started say what it kept.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RunError {
    /// The camera failed before the session was made: nothing was written.
    #[error(transparent)]
    Camera(#[from] CaptureError),
    /// The session folder could not be made (nothing was written).
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The touch log could not be started.
    #[error(transparent)]
    Touch(#[from] TouchError),
    /// The still did not have the layout it claimed.
    #[error("camera still: {0}")]
    Still(#[from] RasterError),
    /// SPOTS without a touchscreen could never take a frame.
    #[error("--mode spots needs a touchscreen (--touch none works with --mode stream)")]
    SpotsNeedTouch,
    /// Something failed during the capture; every frame taken before it is in the session.
    #[error("{cause}; the {kept} frames taken are kept in {} (incomplete: render it with --allow-incomplete)", .dir.display())]
    Stopped {
        /// What went wrong, in one line.
        cause: String,
        /// Frames on disk.
        kept: usize,
        /// The session folder.
        dir: PathBuf,
    },
    /// The capture ended, or failed, before its first frame: the folder is as it was.
    #[error("{cause}; no frame was taken, so nothing is kept in {}", .dir.display())]
    NothingTaken {
        /// What ended it, in one line.
        cause: String,
        /// The session folder asked for.
        dir: PathBuf,
    },
    /// The capture is complete on disk, but making its frames PNGs failed part way.
    #[error("{source}; the capture is complete in {} (some frames stay PPM: aperture render reads both)", .dir.display())]
    Compact {
        /// What failed (it names the file).
        source: SessionError,
        /// The session folder.
        dir: PathBuf,
    },
    /// The capture is complete on disk but the focus pick or the preview failed.
    #[error("{cause}; the capture is complete in {} (render it with aperture render)", .dir.display())]
    Preview {
        /// What went wrong, in one line.
        cause: String,
        /// The session folder.
        dir: PathBuf,
    },
}

/// Runs a whole capture into a new session at `out`; its preview fills the aperture as
/// `reconstruct` says.
pub fn capture(mut d: Devices, mode: CaptureMode, out: &Path, reconstruct: Reconstruct) -> Result<Captured, RunError> {
    if matches!(mode, CaptureMode::Spots { .. }) && d.touch.is_none() {
        return Err(RunError::SpotsNeedTouch);
    }
    let still = d.camera.still()?;
    // The camera's clock starts at the still; a live touchscreen's started when it opened.
    let skew = if d.touch_replayed { 0 } else { d.touch_start.elapsed().as_millis() as u64 };
    let detail = still.to_rgb()?;
    drop(still);
    let mut device = d.camera.describe();
    device.insert("touch".into(), d.touch.as_ref().map_or("none".to_owned(), |t| t.describe()).into());
    let (sw, sh) = d.screen.size();
    device.insert("screen".into(), format!("{sw}x{sh}").into());
    let session_mode = match mode {
        CaptureMode::Spots { .. } => Mode::Spots,
        CaptureMode::Stream { .. } => Mode::Stream,
    };
    let mut writer = SessionWriter::create_stored(out, session_mode, device, &detail, None, Storage::Raw)?;
    let mut log = TouchLog::create(&writer.beside(session::TOUCH_LOG))?;
    let mut take = Take { out, writer: &mut writer, log: &mut log, skew };
    let frame_size = take.stopped(d.camera.start_viewfinder())?;
    let mut preview = PreviewSet::new(&detail, frame_size, (sw, sh), reconstruct);
    let detail_gray = detail.to_gray();
    let live = match mode {
        CaptureMode::Spots { rings } => {
            spots_loop(&mut d, &mut take, &mut preview, Spots::new((sw, sh), rings), frame_size)?;
            None
        }
        CaptureMode::Stream { frames } => Some(stream_loop(&mut d, &mut take, &mut preview, &detail_gray, Stream::new((sw, sh), frames), frame_size)?),
    };
    drop(d.camera); // stops the camera
    if writer.is_empty() {
        return Err(RunError::NothingTaken { cause: "the capture ended before its first frame".into(), dir: out.to_owned() });
    }
    // Complete, and still locked until compacted: a repair never meets the capture.
    let session = writer.complete().map_err(|e| RunError::Stopped { cause: e.to_string(), kept: writer.len(), dir: out.to_owned() })?;

    let after = |cause: String| RunError::Preview { cause, dir: out.to_owned() };
    let default = live.unwrap_or_else(|| stream::centre_region(session.detail_size()));
    let fitted = FittedImage::new(&detail, Fit::screen(detail.width(), detail.height(), sw, sh));
    drop(detail);
    let focus = match d.touch.as_deref_mut() {
        Some(touch) => pick_and_preview(touch, d.screen.as_mut(), &mut log, &fitted, &preview, default, skew).map_err(after),
        None => show_preview(d.screen.as_mut(), &preview, default).map(|()| default).map_err(|e| after(e.to_string())),
    };
    let focus = focus.and_then(|f| log.finish().map(|()| f).map_err(|e| after(e.to_string())));
    drop(preview);
    // The frames become PNGs also when the pick or the preview failed: the take is whole.
    let session = session::compact(&session).map_err(|source| RunError::Compact { source, dir: out.to_owned() })?;
    drop(writer);
    Ok(Captured { session, focus: focus? })
}

/// Why a preview is not on the screen.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// The render failed (no frame registered on the region, say).
    #[error("preview: {0}")]
    Render(#[from] RenderError),
    /// No frame registered on the region at the preview's size (its frames are the
    /// screen's, smaller than a render's): said in the user's own region, with what the
    /// preview can change.
    #[error("preview: no frame registered on the focus region {focus}{}: {}: {}", if *.reduced { format!(" at the preview's size (frames of {}x{} for the {}x{} screen)", .frames.0, .frames.1, .screen.0, .screen.1) } else { String::new() }, .kind.what(), advice(*.reduced, *.screen_helps))]
    NoneRegistered {
        /// The focus region, detail pixels.
        focus: Region,
        /// The preview's frame size.
        frames: (usize, usize),
        /// The screen's size.
        screen: (usize, usize),
        /// The most common reason.
        kind: FailureKind,
        /// Whether the preview's frames are smaller than the capture's.
        reduced: bool,
        /// Whether a larger screen would keep them larger.
        screen_helps: bool,
    },
    /// The preview's frames are too small for the region to register, and no screen makes
    /// them larger (the detail is shown whole).
    #[error("preview: the focus region {focus} cannot register at the preview's size (frames of {}x{}): {}", .frames.0, .frames.1, if *.reduced { "`aperture render` registers the full frames" } else { "the frames are too small for any region to register" })]
    FramesTooSmall {
        /// The focus region, detail pixels.
        focus: Region,
        /// The preview's frame size.
        frames: (usize, usize),
        /// Whether they are smaller than the capture's.
        reduced: bool,
    },
    /// The screen is too small to hold the region at the least size that registers.
    #[error("preview: the {}x{} screen is too small to preview the focus region {focus}: use a larger screen", .screen.0, .screen.1)]
    ScreenTooSmall {
        /// The focus region, detail pixels.
        focus: Region,
        /// The screen's size.
        screen: (usize, usize),
    },
    /// The screen failed.
    #[error("{0}")]
    Screen(String),
}

/// What a user can do about a region the preview does not register on.
fn advice(reduced: bool, screen_helps: bool) -> &'static str {
    match (screen_helps, reduced) {
        (true, _) => "choose another area or a larger screen (`aperture render` registers the full frames)",
        (false, true) => "choose another area (`aperture render` registers the full frames)",
        (false, false) => "choose another area",
    }
}

/// Renders the preview focused on `focus` (detail pixels) and shows it.
pub fn show_preview(screen: &mut dyn Screen, preview: &PreviewSet, focus: Region) -> Result<(), PreviewError> {
    let (sw, sh) = screen.size();
    // A larger screen keeps larger frames only where the screen is what made them smaller.
    let (reduced, screen_helps) = (preview.reduces_frames(), preview.reduces_frames() && preview.screen_limits());
    let rendered = preview.render(focus).map_err(|e| match e {
        RenderError::Register(RegisterError::NoneRegistered { kind, .. }) => PreviewError::NoneRegistered { focus, frames: preview.frame_size(), screen: (sw, sh), kind, reduced, screen_helps },
        RenderError::Register(RegisterError::TooSmall { .. }) if screen_helps => PreviewError::ScreenTooSmall { focus, screen: (sw, sh) },
        RenderError::Register(RegisterError::TooSmall { .. }) => PreviewError::FramesTooSmall { focus, frames: preview.frame_size(), reduced },
        e => PreviewError::Render(e),
    })?;
    let image = &rendered.images[0];
    let shown = FittedImage::new(image, Fit::screen(image.width(), image.height(), sw, sh));
    views::preview(screen.canvas(), &shown, preview.to_preview(focus));
    screen.present().map_err(|e| PreviewError::Screen(e.to_string()))
}

/// The user picks the focus region and sees its preview. A region no frame registers on is
/// said on the pick screen, in a few words, and the user picks again: on the device there is
/// no terminal to read the error in. When the user does not pick within [`PICK_WAIT_MS`],
/// `default` is previewed, and its failure is the error.
fn pick_and_preview(touch: &mut dyn Touch, screen: &mut dyn Screen, log: &mut TouchLog, detail: &FittedImage, preview: &PreviewSet, default: Region, skew: u64) -> Result<Region, String> {
    let mut hint = "TAP THE SUBJECT";
    loop {
        let picked = pick(touch, screen, log, detail, hint, skew)?;
        let focus = picked.unwrap_or(default);
        match show_preview(screen, preview, focus) {
            Ok(()) => return Ok(focus),
            Err(PreviewError::NoneRegistered { kind, .. }) if picked.is_some() => hint = pick_again(kind),
            Err(e) => return Err(e.to_string()),
        }
    }
}

/// The pick screen's words after a region did not register (short: one line on a phone).
fn pick_again(kind: FailureKind) -> &'static str {
    match kind {
        FailureKind::LittleTexture => "TOO PLAIN: TAP A DETAILED AREA",
        FailureKind::Repeats => "PATTERN REPEATS: TAP ANOTHER AREA",
        _ => "CANNOT ALIGN THERE: TAP ANOTHER AREA",
    }
}

/// The parts of a running capture that keep what it takes.
struct Take<'a> {
    out: &'a Path,
    writer: &'a mut SessionWriter,
    log: &'a mut TouchLog,
    /// Live touch time minus capture time, ms.
    skew: u64,
}

impl Take<'_> {
    /// A fault: the capture stops, keeping what is on disk.
    fn stopped<T, E: std::fmt::Display>(&self, r: Result<T, E>) -> Result<T, RunError> {
        r.map_err(|e| match self.writer.len() {
            0 => RunError::NothingTaken { cause: e.to_string(), dir: self.out.to_owned() },
            kept => RunError::Stopped { cause: e.to_string(), kept, dir: self.out.to_owned() },
        })
    }

    /// The touch events up to capture time `now`, on the capture clock, logged.
    fn touches(&mut self, touch: Option<&mut (dyn Touch + 'static)>, now: u64) -> Result<Vec<TouchEvent>, RunError> {
        let Some(touch) = touch else { return Ok(Vec::new()) };
        let events = self.stopped(touch.poll(now + self.skew))?;
        let events: Vec<TouchEvent> = events.into_iter().map(|e| TouchEvent { t_ms: e.t_ms.saturating_sub(self.skew), ..e }).collect();
        for e in &events {
            let logged = self.log.append(e);
            self.stopped(logged)?;
        }
        Ok(events)
    }

    /// The next frame, or `None` when the source ended; a camera fault stops the capture.
    fn next(&self, camera: &mut dyn FrameSource) -> Result<Option<Frame>, RunError> {
        self.stopped(camera.next_frame())
    }

    /// Stores `frame` with `entry`, and keeps it for the preview.
    fn keep(&mut self, frame: &Frame, mut entry: FrameEntry, preview: &mut PreviewSet) -> Result<(), RunError> {
        let rgb = self.stopped(frame.to_rgb())?;
        entry.t_ms = Some(frame.t_ms);
        let added = self.writer.add_frame(&rgb, entry);
        let i = self.stopped(added)?;
        preview.add(&rgb, format!("frame {}", i + 1));
        Ok(())
    }

    /// Grey of a frame, its directional sharpness and the blur test.
    fn sharp(&self, frame: &Frame, blur: &mut Sharpness) -> Result<(Gray, [f64; 4], bool), RunError> {
        let gray = self.stopped(frame.to_gray())?;
        let energy = sharpness::measure(&gray);
        let ok = blur.accept(energy);
        Ok((gray, energy, ok))
    }

    /// Shows what was drawn.
    fn present(&self, screen: &mut dyn Screen, drawn: Result<(), RasterError>) -> Result<(), RunError> {
        self.stopped(drawn)?;
        self.stopped(screen.present())
    }
}

fn spots_loop(d: &mut Devices, t: &mut Take, preview: &mut PreviewSet, mut s: Spots, frame_size: (usize, usize)) -> Result<(), RunError> {
    let (sw, sh) = d.screen.size();
    let mut vf = Viewfinder::new(Fit::screen(frame_size.0, frame_size.1, sw, sh));
    let mut blur = Sharpness::new();
    while let Some(frame) = t.next(d.camera.as_mut())? {
        for e in t.touches(d.touch.as_deref_mut(), frame.t_ms)? {
            s.on_touch(&e);
        }
        let (_, energy, ok) = t.sharp(&frame, &mut blur)?;
        if let spots::Decision::Take { spot } = s.on_frame(ok) {
            let touch = s.finger().map(|(x, y)| [x as f64, y as f64]);
            t.keep(&frame, FrameEntry { spot: Some(spot as u32), touch, sharpness: Some(sharpness::score(&energy)), ..FrameEntry::default() }, preview)?;
            s.mark_taken(spot);
        }
        let drawn = views::spots(d.screen.canvas(), &mut vf, &frame, &s);
        t.present(d.screen.as_mut(), drawn)?;
        if s.is_finished() {
            break;
        }
    }
    Ok(())
}

/// STREAM; returns the live region, the default focus.
fn stream_loop(d: &mut Devices, t: &mut Take, preview: &mut PreviewSet, detail: &Gray, mut s: Stream, frame_size: (usize, usize)) -> Result<Region, RunError> {
    let (sw, sh) = d.screen.size();
    let dsize = (detail.width(), detail.height());
    let mut vf = Viewfinder::new(Fit::screen(frame_size.0, frame_size.1, sw, sh));
    let mut blur = Sharpness::new();
    // Frame pixels to detail pixels (the plain scaling): taps to regions, regions to the screen.
    let to_detail = register::scaling(frame_size, dsize);
    let on_screen = |fit: &Fit, r: Region| {
        let to_frame = to_detail.inverse();
        let a = to_frame.transform_point2(glam::DVec2::new(r.x as f64, r.y as f64)).max(glam::DVec2::ZERO);
        let b = to_frame.transform_point2(glam::DVec2::new((r.x + r.w) as f64, (r.y + r.h) as f64));
        fit.rect_to_screen(a.x as usize, a.y as usize, (b.x - a.x).max(1.0) as usize, (b.y - a.y).max(1.0) as usize)
    };
    let mut live = Live::new(detail, frame_size, stream::centre_region(dsize));
    let mut live_box = on_screen(vf.fit(), live.region());
    while let Some(frame) = t.next(d.camera.as_mut())? {
        for e in t.touches(d.touch.as_deref_mut(), frame.t_ms)? {
            s.on_touch(&e);
        }
        if let Some((fx, fy)) = s.take_tap().and_then(|(x, y)| vf.fit().to_image(x, y)) {
            let p = to_detail.transform_point2(glam::DVec2::new(fx as f64, fy as f64));
            live = Live::new(detail, frame_size, stream::region_at(dsize, p.x, p.y));
            live_box = on_screen(vf.fit(), live.region());
            s.region_changed();
        }
        let (gray, energy, ok) = t.sharp(&frame, &mut blur)?;
        let blurred = match s.on_frame(ok) {
            stream::Decision::Stop => break,
            stream::Decision::Blurred => true,
            stream::Decision::Take => {
                t.keep(&frame, FrameEntry { sharpness: Some(sharpness::score(&energy)), ..FrameEntry::default() }, preview)?;
                s.taken(live.position(&gray, t.writer.len() - 1));
                false
            }
        };
        let drawn = views::stream(d.screen.canvas(), &mut vf, &frame, &s, live_box, blurred);
        t.present(d.screen.as_mut(), drawn)?;
        if s.is_finished() {
            break;
        }
    }
    Ok(live.region())
}

/// A touch that moves at least this far (screen pixels) is a dragged box, not a tap.
const DRAG: i32 = 24;
/// How long a live pick waits for the user before taking the default region (ms).
const PICK_WAIT_MS: u64 = 5 * 60 * 1000;

/// The focus region: a tap on the shown detail (a square around it, as STREAM's regions) or a
/// dragged box; `default` when there is no touch, the log ends, or no one touches the screen
/// for [`PICK_WAIT_MS`].
fn pick(touch: &mut dyn Touch, screen: &mut dyn Screen, log: &mut TouchLog, detail: &FittedImage, hint: &str, skew: u64) -> Result<Option<Region>, String> {
    let fit = *detail.fit();
    let dsize = fit.image_size();
    views::pick(screen.canvas(), detail, None, hint);
    screen.present().map_err(|e| e.to_string())?;
    let mut landed: Option<(i32, i32)> = None;
    let started = Instant::now();
    loop {
        let left = PICK_WAIT_MS.saturating_sub(started.elapsed().as_millis() as u64);
        let Some(e) = touch.wait(left).map_err(|e| e.to_string())? else { return Ok(None) };
        let e = TouchEvent { t_ms: e.t_ms.saturating_sub(skew), ..e };
        log.append(&e).map_err(|e| e.to_string())?;
        match (e.kind, landed) {
            (TouchKind::Down, _) => landed = Some((e.x, e.y)),
            (TouchKind::Move, Some((x, y))) => {
                let r = Rect::new(x.min(e.x), y.min(e.y), x.abs_diff(e.x), y.abs_diff(e.y));
                views::pick(screen.canvas(), detail, Some(r), hint);
                screen.present().map_err(|e| e.to_string())?;
            }
            (TouchKind::Up, Some((x, y))) => {
                landed = None;
                if (e.x - x).abs().max((e.y - y).abs()) < DRAG {
                    if let Some((ix, iy)) = fit.to_image(x, y) {
                        return Ok(Some(stream::region_at(dsize, ix as f64, iy as f64)));
                    }
                } else {
                    let (x0, y0, w, h) = fit.rect_to_image(Rect::new(x.min(e.x), y.min(e.y), x.abs_diff(e.x), y.abs_diff(e.y)));
                    return Ok(Some(dragged(dsize, x0, y0, w, h)));
                }
            }
            _ => {}
        }
    }
}

/// A dragged box as a region: at least a tenth of the detail's shorter side each way
/// (registration needs texture to hold on to), grown about its centre, kept inside the detail.
fn dragged(detail: (usize, usize), x: usize, y: usize, w: usize, h: usize) -> Region {
    let min = (detail.0.min(detail.1) / 10).max(1);
    let grow = |p: usize, len: usize, total: usize| {
        let grown = len.max(min).min(total);
        let p = (p + len / 2).saturating_sub(grown / 2).min(total - grown);
        (p as u32, grown as u32)
    };
    let (x, w) = grow(x, w, detail.0);
    let (y, h) = grow(y, h, detail.1);
    Region { x, y, w, h }
}
