//! `replay:SESSION`: a recorded session played back as a camera. The detail image is the
//! still, the frames follow in order, each with its recorded `t_ms` (frame `i` at
//! `i x 1000 / 30` ms where the session has none, as imported ones), delivered no earlier
//! than that after the still ([`Pace::Recorded`]) or at once ([`Pace::Fast`]). Frames come
//! in a real camera layout: `Bgr888` (memory R, G, B), the decoded PNG's bytes.
//!
//! For tests, [`ReplaySource::fail_request_at`] and [`ReplaySource::disappear_at`] inject
//! the two mid-stream faults of a live camera, with the errors the libcamera source gives.

use std::path::Path;
use std::time::{Duration, Instant};

use serde_json::{Map, Value};

use super::{CaptureError, Frame, FrameSource, OwnedPlane, Pace, STALL_TIMEOUT};
use crate::raster::{PixelFormat, Rgb};
use crate::session::Session;

/// The id a replay gives in errors (where libcamera gives the camera's).
const ID: &str = "replay";
/// The frame rate assumed for frames with no recorded time.
const DEFAULT_FPS: u64 = 30;

/// A mid-stream fault to inject.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Fault {
    /// The request of frame k completes with an error.
    Request,
    /// The camera goes away before frame k.
    Gone,
}

/// A recorded session played back as a [`FrameSource`].
#[derive(Debug)]
pub struct ReplaySource {
    session: Session,
    pace: Pace,
    /// When the still was taken (t = 0 of the recorded times); set by `still` or, without
    /// one, by `start_viewfinder`.
    clock: Option<Instant>,
    streaming: bool,
    next: usize,
    ended: bool,
    fault: Option<(usize, Fault)>,
}

impl ReplaySource {
    /// Loads and checks the session in `dir` (every error names the file).
    pub fn open(dir: &Path, pace: Pace) -> Result<ReplaySource, CaptureError> {
        let session = Session::load(dir).map_err(|source| CaptureError::Replay { source })?;
        Ok(ReplaySource { session, pace, clock: None, streaming: false, next: 0, ended: false, fault: None })
    }

    /// Frames `0..k` are delivered, then the request of frame `k` completes with an error
    /// ([`CaptureError::RequestFailed`]). Default: no fault.
    #[must_use]
    pub fn fail_request_at(mut self, k: usize) -> Self {
        self.fault = Some((k, Fault::Request));
        self
    }

    /// Frames `0..k` are delivered, then the camera goes away: no frame comes, and after
    /// [`STALL_TIMEOUT`] ([`Pace::Recorded`]; at once with [`Pace::Fast`]) the error is
    /// [`CaptureError::Stopped`], as from libcamera. Default: no fault.
    #[must_use]
    pub fn disappear_at(mut self, k: usize) -> Self {
        self.fault = Some((k, Fault::Gone));
        self
    }

    /// The session being replayed.
    pub fn session(&self) -> &Session {
        &self.session
    }

    /// Frame `i`'s time: as recorded, or at [`DEFAULT_FPS`] (rounded to the nearest ms).
    fn t_ms(&self, i: usize) -> u64 {
        self.session.frames()[i].t_ms.unwrap_or((i as u64 * 1000 + DEFAULT_FPS / 2) / DEFAULT_FPS)
    }

    /// Sleeps until `t` after the still, when pacing as recorded.
    fn wait_until(&self, t: Duration) {
        if let (Pace::Recorded, Some(clock)) = (self.pace, self.clock) {
            if let Some(left) = (clock + t).checked_duration_since(Instant::now()) {
                std::thread::sleep(left);
            }
        }
    }

    fn frame(img: Rgb, t_ms: u64, sequence: u64) -> Frame {
        let (width, height) = (img.width(), img.height());
        Frame { format: PixelFormat::Bgr888, width, height, planes: vec![OwnedPlane { data: img.into_vec(), stride: width * 3 }], t_ms, sequence }
    }
}

impl FrameSource for ReplaySource {
    fn still(&mut self) -> Result<Frame, CaptureError> {
        if self.streaming {
            return Err(CaptureError::Order { call: "still", needs: "no running viewfinder" });
        }
        let img = self.session.load_detail().map_err(|source| CaptureError::Replay { source })?;
        self.clock = Some(Instant::now());
        Ok(Self::frame(img, 0, 0))
    }

    fn start_viewfinder(&mut self) -> Result<(usize, usize), CaptureError> {
        self.clock.get_or_insert_with(Instant::now);
        self.streaming = true;
        Ok(self.session.frame_size())
    }

    fn next_frame(&mut self) -> Result<Option<Frame>, CaptureError> {
        if !self.streaming {
            return Err(CaptureError::Order { call: "next_frame", needs: "start_viewfinder" });
        }
        let i = self.next;
        if self.ended || i >= self.session.len() {
            return Ok(None);
        }
        if let Some((k, fault)) = self.fault.filter(|&(k, _)| k == i) {
            self.ended = true;
            return Err(match fault {
                Fault::Request => {
                    self.wait_until(Duration::from_millis(self.t_ms(k)));
                    CaptureError::RequestFailed { id: ID.to_owned(), sequence: k as u64, status: "failed" }
                }
                Fault::Gone => {
                    let last = if k == 0 { Duration::ZERO } else { Duration::from_millis(self.t_ms(k - 1)) };
                    self.wait_until(last + STALL_TIMEOUT);
                    CaptureError::Stopped { id: ID.to_owned(), waited: STALL_TIMEOUT }
                }
            });
        }
        let t_ms = self.t_ms(i);
        let img = match self.session.load_frame(i) {
            Ok(img) => img,
            Err(source) => {
                self.ended = true;
                return Err(CaptureError::Replay { source });
            }
        };
        self.wait_until(Duration::from_millis(t_ms));
        self.next += 1;
        Ok(Some(Self::frame(img, t_ms, i as u64)))
    }

    fn describe(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("camera".into(), "replay".into());
        m.insert("replay".into(), self.session.dir().display().to_string().into());
        m.insert("pace".into(), (if self.pace == Pace::Recorded { "recorded" } else { "fast" }).into());
        let recorded = &self.session.meta().device;
        if !recorded.is_empty() {
            m.insert("recorded_device".into(), Value::Object(recorded.clone()));
        }
        m
    }
}
