//! The libcamera backend (crate `libcamera` 0.3.0: the newest that builds against Debian 12's
//! libcamera 0.0.3; its `CameraList` has no iterator, hence `0..len()` and `get`).
//!
//! libcamera's objects borrow one another (`Camera<'manager>`, `ActiveCamera<'camera>`), so
//! one thread owns them all, on its stack: the camera manager, the acquired camera, the
//! buffer allocator and the requests. [`LibcameraSource`] talks to it through channels and
//! waits for each answer; the request-completed callback, which libcamera runs on its own
//! thread, only forwards the request into the same channel. Every frame is copied out of its
//! buffer (a [`Frame`] owns its planes) and the request goes straight back to the camera.
//! While the caller is busy, the newest completed frame is held and an older one goes back
//! unread (the sequence gap shows it): the viewfinder shows the latest picture.
//!
//! Faults: the thread answers `open` only after the camera is acquired, so "no camera found"
//! and "busy" come before the caller creates anything; a request completing with an error or
//! cancelled, and a camera that delivers nothing for [`STALL_TIMEOUT`] (libcamera 0.0.3 has
//! no hotplug signal), end the stream with one error. Dropping the source stops and releases
//! the camera, on every path but one: libcamera 0.0.3 aborts the process when a camera is
//! stopped with requests it never gave back (`queuedRequests_.empty()` asserted in
//! `PipelineHandler::stop`), which is what a device that went away leaves, so the camera is
//! stopped only once every request is back, and otherwise left alive, leaked (`settle`).
//!
//! libcamera allows one camera manager per process (a second one aborts the process), so
//! managers are serialised by a process-wide lock: a second [`open`] or [`list_cameras`]
//! waits for the first camera to be dropped, up to [`MANAGER_WAIT`], and then fails.
//!
//! libcamera logs to stderr, with colour codes, from the first call on. Unless the user set
//! `LIBCAMERA_LOG_FILE` or `LIBCAMERA_LOG_LEVELS` (then libcamera logs as they say), its log
//! is switched off before the first manager starts (`logging::log_set_target(None)`), so the
//! terminal shows only our one-line errors, which name the operation and the OS error.

use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Mutex, MutexGuard, Once, TryLockError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use libcamera::camera::{ActiveCamera, CameraConfiguration, CameraConfigurationStatus};
use libcamera::camera_manager::CameraManager;
use libcamera::framebuffer::AsFrameBuffer;
use libcamera::framebuffer_allocator::{FrameBuffer, FrameBufferAllocator};
use libcamera::framebuffer_map::{MemoryMappedFrameBuffer, MemoryMappedFrameBufferError};
use libcamera::framebuffer::FrameMetadataStatus;
use libcamera::geometry::Size;
use libcamera::logging::{log_set_target, LoggingTarget};
use libcamera::pixel_format::PixelFormat as LcFormat;
use libcamera::request::{Request, RequestStatus, ReuseFlag};
use libcamera::stream::{Stream, StreamRole};
use serde_json::{Map, Value};

use super::{CameraInfo, CaptureError, Frame, FrameSource, OwnedPlane, STALL_TIMEOUT};
use crate::raster::PixelFormat;

/// How long a second camera manager waits for the first to go.
pub const MANAGER_WAIT: Duration = Duration::from_secs(5);
/// How long the first frame of a stream may take after start (pipeline start-up).
const START_TIMEOUT: Duration = Duration::from_secs(10);
/// The viewfinder size asked for; the camera answers with the nearest it can do.
const VIEWFINDER: (u32, u32) = (640, 480);

/// The formats we convert, by libcamera fourcc (DRM codes: little-endian ASCII), in the order
/// chosen when the camera's own default is none of them: YUV first (half the bytes a pixel).
/// `AR24` (ARGB8888) has XRGB8888's memory layout; its alpha byte is ignored.
const FORMATS: [(&[u8; 4], PixelFormat); 7] = [
    (b"YUYV", PixelFormat::Yuyv),
    (b"NV12", PixelFormat::Nv12),
    (b"BG24", PixelFormat::Bgr888),
    (b"RG24", PixelFormat::Rgb888),
    (b"XR24", PixelFormat::Xrgb8888),
    (b"AR24", PixelFormat::Xrgb8888),
    (b"RG16", PixelFormat::Rgb565),
];

/// Our format for a libcamera one (linear layout only: a modifier means tiling or compression).
fn ours(f: LcFormat) -> Option<PixelFormat> {
    (f.modifier() == 0).then(|| FORMATS.iter().find(|(cc, _)| u32::from_le_bytes(**cc) == f.fourcc()).map(|&(_, p)| p)).flatten()
}

/// libcamera's name of a format (`YUYV`, `BGR888` ...), through its Debug.
fn name(f: LcFormat) -> String {
    format!("{f:?}")
}

/// libcamera returns negative errno values; `io::Error` wants them positive.
fn os_error(e: std::io::Error) -> std::io::Error {
    match e.raw_os_error() {
        Some(n) if n < 0 => std::io::Error::from_raw_os_error(-n),
        _ => e,
    }
}

static MANAGER: Mutex<()> = Mutex::new(());

/// Holds the process's one camera manager slot, waiting up to [`MANAGER_WAIT`] for it.
fn manager_slot() -> Result<MutexGuard<'static, ()>, CaptureError> {
    let deadline = Instant::now() + MANAGER_WAIT;
    loop {
        match MANAGER.try_lock() {
            Ok(g) => return Ok(g),
            // The lock guards no data, only the manager's lifetime: a panic while holding it
            // (the manager was dropped in unwinding) leaves nothing inconsistent.
            Err(TryLockError::Poisoned(p)) => return Ok(p.into_inner()),
            Err(TryLockError::WouldBlock) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            Err(TryLockError::WouldBlock) => return Err(CaptureError::ManagerInUse),
        }
    }
}

/// Starts a camera manager with libcamera's log quiet (see the module doc).
fn start_manager() -> Result<CameraManager, CaptureError> {
    static QUIET: Once = Once::new();
    QUIET.call_once(|| {
        if std::env::var_os("LIBCAMERA_LOG_FILE").is_none() && std::env::var_os("LIBCAMERA_LOG_LEVELS").is_none() {
            // Best effort: if libcamera refuses, its log stays on and nothing else changes.
            let _ = log_set_target(LoggingTarget::None);
        }
    });
    CameraManager::new().map_err(|e| CaptureError::Manager { source: os_error(e) })
}

/// Starts libcamera's camera manager and lists its cameras (none on a build machine).
pub fn list_cameras() -> Result<Vec<CameraInfo>, CaptureError> {
    with_manager(|manager| {
        let cameras = manager.cameras();
        (0..cameras.len()).filter_map(|i| cameras.get(i)).map(|c| CameraInfo { id: c.id().to_owned() }).collect()
    })
}

/// Runs `f` with a camera manager of its own, holding the process's one manager slot (see the
/// module doc): for callers that need libcamera itself, such as the device tests.
pub fn with_manager<R>(f: impl FnOnce(&CameraManager) -> R) -> Result<R, CaptureError> {
    let _slot = manager_slot()?;
    let manager = start_manager()?;
    Ok(f(&manager))
}

/// Opens camera `index` (see [`super::open`]).
pub fn open(index: usize) -> Result<Box<dyn FrameSource>, CaptureError> {
    Ok(Box::new(LibcameraSource::open(index)?))
}

/// What the camera thread receives: commands from the source, finished requests from
/// libcamera's callback.
enum Event {
    Still,
    StartViewfinder,
    Next,
    Stop,
    Completed(Request),
}

/// A configured stream, as the camera adjusted it.
#[derive(Debug, Clone, Copy)]
struct StreamInfo {
    format: PixelFormat,
    fourcc: LcFormat,
    width: usize,
    height: usize,
    stride: usize,
    buffers: usize,
}

impl StreamInfo {
    fn describe(&self) -> Value {
        serde_json::json!({"format": name(self.fourcc), "width": self.width, "height": self.height, "stride": self.stride, "buffers": self.buffers})
    }
}

/// What the camera thread answers.
enum Reply {
    Opened(Result<(String, String), CaptureError>),
    Still(Result<(Frame, StreamInfo), CaptureError>),
    Viewfinder(Result<StreamInfo, CaptureError>),
    Frame(Result<Frame, CaptureError>),
}

/// A libcamera camera as a [`FrameSource`].
pub struct LibcameraSource {
    id: String,
    version: String,
    events: Sender<Event>,
    replies: Receiver<Reply>,
    thread: Option<JoinHandle<()>>,
    still: Option<StreamInfo>,
    viewfinder: Option<StreamInfo>,
    ended: bool,
}

impl LibcameraSource {
    /// Starts the camera thread, which starts libcamera, finds camera `index` and acquires it.
    pub fn open(index: usize) -> Result<LibcameraSource, CaptureError> {
        let (events, inbox) = mpsc::channel();
        let (answer, replies) = mpsc::channel();
        let forward = events.clone();
        let thread = std::thread::Builder::new()
            .name("libcamera".into())
            .spawn(move || camera_thread(index, inbox, forward, answer))
            .map_err(|source| CaptureError::Spawn { source })?;
        let mut source = LibcameraSource { id: format!("libcamera:{index}"), version: String::new(), events, replies, thread: Some(thread), still: None, viewfinder: None, ended: false };
        // The manager slot may take MANAGER_WAIT, libcamera's start-up a few seconds more.
        match source.replies.recv_timeout(MANAGER_WAIT + START_TIMEOUT) {
            Ok(Reply::Opened(Ok((id, version)))) => {
                (source.id, source.version) = (id, version);
                Ok(source)
            }
            Ok(Reply::Opened(Err(e))) => Err(e),
            Ok(_) | Err(RecvTimeoutError::Disconnected) => Err(CaptureError::Thread { id: source.id.clone() }),
            Err(RecvTimeoutError::Timeout) => Err(CaptureError::Stopped { id: source.id.clone(), waited: MANAGER_WAIT + START_TIMEOUT }),
        }
    }

    /// Sends a command and waits for its answer, which the thread gives within its own
    /// bounded waits; a thread that neither answers nor ends in twice that is hung in libcamera.
    fn ask(&mut self, event: Event) -> Result<Reply, CaptureError> {
        let lost = |id: &str| CaptureError::Thread { id: id.to_owned() };
        if self.ended {
            return Err(CaptureError::Order { call: "a camera call", needs: "a stream that has not ended" });
        }
        self.events.send(event).map_err(|_| lost(&self.id))?;
        match self.replies.recv_timeout(2 * START_TIMEOUT) {
            Ok(r) => Ok(r),
            Err(RecvTimeoutError::Disconnected) => Err(lost(&self.id)),
            Err(RecvTimeoutError::Timeout) => Err(CaptureError::Stopped { id: self.id.clone(), waited: 2 * START_TIMEOUT }),
        }
    }
}

impl FrameSource for LibcameraSource {
    fn still(&mut self) -> Result<Frame, CaptureError> {
        if self.viewfinder.is_some() {
            return Err(CaptureError::Order { call: "still", needs: "no running viewfinder" });
        }
        match self.ask(Event::Still)? {
            Reply::Still(Ok((frame, info))) => {
                self.still = Some(info);
                Ok(frame)
            }
            Reply::Still(Err(e)) => Err(e),
            _ => Err(CaptureError::Thread { id: self.id.clone() }),
        }
    }

    fn start_viewfinder(&mut self) -> Result<(usize, usize), CaptureError> {
        match self.ask(Event::StartViewfinder)? {
            Reply::Viewfinder(Ok(info)) => {
                self.viewfinder = Some(info);
                Ok((info.width, info.height))
            }
            Reply::Viewfinder(Err(e)) => Err(e),
            _ => Err(CaptureError::Thread { id: self.id.clone() }),
        }
    }

    fn next_frame(&mut self) -> Result<Option<Frame>, CaptureError> {
        if self.ended {
            return Ok(None);
        }
        if self.viewfinder.is_none() {
            return Err(CaptureError::Order { call: "next_frame", needs: "start_viewfinder" });
        }
        let reply = self.ask(Event::Next);
        match reply {
            Ok(Reply::Frame(Ok(frame))) => Ok(Some(frame)),
            Ok(Reply::Frame(Err(e))) | Err(e) => {
                self.ended = true;
                Err(e)
            }
            Ok(_) => {
                self.ended = true;
                Err(CaptureError::Thread { id: self.id.clone() })
            }
        }
    }

    fn describe(&self) -> Map<String, Value> {
        let mut m = Map::new();
        m.insert("camera".into(), "libcamera".into());
        m.insert("id".into(), self.id.clone().into());
        m.insert("libcamera".into(), self.version.clone().into());
        if let Some(s) = &self.still {
            m.insert("still".into(), s.describe());
        }
        if let Some(v) = &self.viewfinder {
            m.insert("viewfinder".into(), v.describe());
        }
        m
    }
}

impl Drop for LibcameraSource {
    fn drop(&mut self) {
        // The thread stops the camera, frees its buffers, releases it and ends.
        let _ = self.events.send(Event::Stop);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The camera thread: owns every libcamera object, answers one command at a time.
fn camera_thread(index: usize, inbox: Receiver<Event>, forward: Sender<Event>, answer: Sender<Reply>) {
    let slot = match manager_slot() {
        Ok(s) => s,
        Err(e) => return drop(answer.send(Reply::Opened(Err(e)))),
    };
    let manager = match start_manager() {
        Ok(m) => m,
        Err(e) => return drop(answer.send(Reply::Opened(Err(e)))),
    };
    let cameras = manager.cameras();
    let camera = match cameras.get(index) {
        Some(c) => c,
        None if cameras.is_empty() => return drop(answer.send(Reply::Opened(Err(CaptureError::NoCamera)))),
        None => return drop(answer.send(Reply::Opened(Err(CaptureError::NoSuchCamera { index, count: cameras.len() })))),
    };
    let id = camera.id().to_owned();
    let mut cam = match camera.acquire().map_err(os_error) {
        Ok(c) => c,
        Err(e) if e.kind() == std::io::ErrorKind::ResourceBusy => return drop(answer.send(Reply::Opened(Err(CaptureError::Busy { id })))),
        Err(source) => return drop(answer.send(Reply::Opened(Err(CaptureError::Camera { id, op: "acquire", source })))),
    };
    // Runs on libcamera's thread: hand the request over, nothing else. A send fails only
    // once this thread is gone, and then nobody wants the request.
    cam.on_request_completed(move |req| drop(forward.send(Event::Completed(req))));
    if answer.send(Reply::Opened(Ok((id.clone(), manager.version().to_owned())))).is_err() {
        return;
    }
    let mut cam = Camera { cam, id, inbox: &inbox, clock: Clock::new(), lost: false };
    cam.serve(&answer);
    if cam.lost {
        // Stopping or releasing a camera that kept requests aborts the process (see `settle`):
        // it is left as it is, its memory with it, for as long as the process runs.
        std::mem::forget(cam);
    } else {
        drop(cam);
    }
    // Objects drop in reverse order: the camera (stopped, released), then the list and the
    // manager, then the slot for the next manager.
    drop(camera);
    drop(cameras);
    drop(manager);
    drop(slot);
}

/// Frame times: ms since the still, from the buffers' timestamps (ns, the kernel's monotonic
/// clock) when they have them, from this process's clock otherwise.
struct Clock {
    start: Instant,
    start_ns: Option<u64>,
}

impl Clock {
    fn new() -> Clock {
        Clock { start: Instant::now(), start_ns: None }
    }

    fn restart(&mut self, ns: u64) {
        self.start = Instant::now();
        self.start_ns = (ns > 0).then_some(ns);
    }

    fn ms(&self, ns: u64) -> u64 {
        match self.start_ns {
            Some(s) if ns >= s => (ns - s) / 1_000_000,
            _ => self.start.elapsed().as_millis() as u64,
        }
    }
}

/// The acquired camera and what the thread needs with it.
struct Camera<'c, 'd> {
    cam: ActiveCamera<'d>,
    id: String,
    inbox: &'c Receiver<Event>,
    clock: Clock,
    /// Requests the camera never gave back (the device went away): it must not be stopped.
    lost: bool,
}

/// A configured, started stream. Its requests are queued in the camera, or `held` here: the
/// newest completed one, which nobody has asked for yet.
struct Running {
    stream: Stream,
    info: StreamInfo,
    held: Option<Request>,
    /// A fault seen while nobody was asking, reported by the next `next`.
    fault: Option<CaptureError>,
    /// Whether a frame came yet (the first may take the pipeline's start-up).
    delivered: bool,
    /// Requests queued in the camera, not yet back.
    queued: usize,
    /// Requests back after a fault, kept until the camera is stopped: the last one dropped
    /// frees the buffers, which a running camera still uses.
    parked: Vec<Request>,
}

impl Camera<'_, '_> {
    /// Answers commands until `Stop` (or the source is gone, or the camera is lost), then
    /// stops the camera if it gave back every request.
    fn serve(&mut self, answer: &Sender<Reply>) {
        let mut viewfinder: Option<Running> = None;
        loop {
            let Ok(event) = self.inbox.recv() else { break };
            let reply = match event {
                Event::Stop => break,
                Event::Completed(req) => {
                    match &mut viewfinder {
                        Some(r) => self.arrived(r, req),
                        // A request of a stopped stream, cancelled: its buffer goes with it.
                        None => drop(req),
                    }
                    continue;
                }
                Event::Still if viewfinder.is_some() => Reply::Still(Err(CaptureError::Order { call: "still", needs: "no running viewfinder" })),
                Event::Still => Reply::Still(self.still()),
                Event::StartViewfinder if viewfinder.is_some() => Reply::Viewfinder(Err(CaptureError::Order { call: "start_viewfinder", needs: "no running viewfinder" })),
                Event::StartViewfinder => Reply::Viewfinder(self.start_viewfinder().map(|r| {
                    let info = r.info;
                    viewfinder = Some(r);
                    info
                })),
                Event::Next => match &mut viewfinder {
                    None => Reply::Frame(Err(CaptureError::Order { call: "next_frame", needs: "start_viewfinder" })),
                    Some(r) => match self.next(r, STALL_TIMEOUT) {
                        Flow::Frame(f, _) => Reply::Frame(Ok(f)),
                        // A fault ends the stream, and this thread with it.
                        Flow::Fault(e) => {
                            let _ = answer.send(Reply::Frame(Err(e)));
                            break;
                        }
                        Flow::Stop => break,
                    },
                },
            };
            if answer.send(reply).is_err() || self.lost {
                break;
            }
        }
        if let Some(r) = &mut viewfinder {
            self.settle(r);
        }
        if self.lost {
            // The camera may still use the buffers: they stay, as the camera does.
            std::mem::forget(viewfinder);
            return;
        }
        let _ = self.cam.stop();
        drop(viewfinder);
        self.drain();
    }

    /// Waits (up to [`STALL_TIMEOUT`]) for every request still in the camera, queueing none
    /// again. libcamera 0.0.3 aborts the process when a camera is stopped with requests it
    /// never returned, which is what a device that went away leaves; if they do not come
    /// back, the camera is `lost` and is never stopped.
    fn settle(&mut self, r: &mut Running) {
        let deadline = Instant::now() + STALL_TIMEOUT;
        while r.queued > 0 {
            match self.inbox.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
                Ok(Event::Completed(req)) => {
                    r.queued -= 1;
                    r.parked.push(req);
                }
                // Already stopping; the source sends nothing else while it waits.
                Ok(_) => {}
                Err(_) => {
                    self.lost = true;
                    return;
                }
            }
        }
    }

    /// Drops every request that has come back (a stopped camera cancels all it held).
    fn drain(&self) {
        while let Ok(e) = self.inbox.try_recv() {
            drop(e);
        }
    }

    /// Generates, adjusts and applies a one-stream configuration.
    fn configure(&mut self, role: StreamRole, what: &'static str, size: impl FnOnce(&libcamera::stream::StreamFormatsRef<'_>, LcFormat) -> Option<Size>) -> Result<(CameraConfiguration, StreamInfo), CaptureError> {
        let id = self.id.clone();
        let bad = |reason| CaptureError::Configuration { id: id.clone(), stream: what, reason };
        let mut cfg = self.cam.generate_configuration(&[role]).ok_or_else(|| bad("the camera has no configuration for it"))?;
        {
            let mut sc = cfg.get_mut(0).ok_or_else(|| bad("the configuration has no stream"))?;
            let formats = sc.formats();
            let offered: Vec<LcFormat> = formats.pixel_formats().into_iter().collect();
            let default = sc.get_pixel_format();
            let pick = ours(default).map(|_| default).or_else(|| FORMATS.iter().find_map(|(cc, _)| offered.iter().copied().find(|f| f.modifier() == 0 && f.fourcc() == u32::from_le_bytes(**cc))));
            let Some(pick) = pick else {
                return Err(CaptureError::Unsupported { id, stream: what, offered: offered.into_iter().map(name).collect() });
            };
            let want = size(&formats, pick);
            sc.set_pixel_format(pick);
            if let Some(s) = want {
                sc.set_size(s);
            }
        }
        if let CameraConfigurationStatus::Invalid = cfg.validate() {
            return Err(bad("the camera refused every configuration tried"));
        }
        self.cam.configure(&mut cfg).map_err(|e| CaptureError::Camera { id: self.id.clone(), op: if what == "still" { "configure still" } else { "configure viewfinder" }, source: os_error(e) })?;
        // Read back after configure: validation may have changed the format and size, and
        // the stride is known only now.
        let sc = cfg.get(0).ok_or_else(|| bad("the configuration has no stream"))?;
        let fourcc = sc.get_pixel_format();
        let format = ours(fourcc).ok_or_else(|| bad("the camera changed the pixel format to one this build does not convert"))?;
        let Size { width, height } = sc.get_size();
        let (width, height) = (width as usize, height as usize);
        if width == 0 || height == 0 {
            return Err(bad("the camera gave an empty frame size"));
        }
        if matches!(format, PixelFormat::Yuyv | PixelFormat::Nv12) && (width % 2 == 1 || (format == PixelFormat::Nv12 && height % 2 == 1)) {
            return Err(bad("the camera gave an odd frame size for a YUV format"));
        }
        let stride = sc.get_stride() as usize;
        if stride < width * format.bytes_per_pixel() {
            return Err(bad("the camera gave a stride shorter than a row"));
        }
        let info = StreamInfo { format, fourcc, width, height, stride, buffers: sc.get_buffer_count() as usize };
        Ok((cfg, info))
    }

    /// Allocates the stream's buffers, one request each, and starts the camera with them all
    /// queued.
    fn start(&mut self, cfg: &CameraConfiguration, info: StreamInfo, what: &'static str) -> Result<Running, CaptureError> {
        let id = self.id.clone();
        let err = |op, e| CaptureError::Camera { id: id.clone(), op, source: os_error(e) };
        let stream = cfg.get(0).and_then(|s| s.stream()).ok_or_else(|| CaptureError::Configuration { id: self.id.clone(), stream: what, reason: "no stream after configure" })?;
        let mut alloc = FrameBufferAllocator::new(&self.cam);
        let buffers = alloc.alloc(&stream).map_err(|e| err("allocate buffers", e))?;
        let mut requests = Vec::with_capacity(buffers.len());
        for b in buffers {
            let mapped = MemoryMappedFrameBuffer::new(b).map_err(|e| self.map_error(e))?;
            let mut req = self.cam.create_request(None).ok_or_else(|| err("create request", std::io::Error::from(std::io::ErrorKind::OutOfMemory)))?;
            req.add_buffer(&stream, mapped).map_err(|e| err("add buffer", e))?;
            requests.push(req);
        }
        self.cam.start(None).map_err(|e| err(if what == "still" { "start still" } else { "start viewfinder" }, e))?;
        let mut r = Running { stream, info, held: None, fault: None, delivered: false, queued: 0, parked: Vec::new() };
        for req in requests {
            if let Err(e) = self.cam.queue_request(req) {
                self.settle(&mut r);
                if self.lost {
                    std::mem::forget(r);
                } else {
                    let _ = self.cam.stop();
                    drop(r);
                    self.drain();
                }
                return Err(err("queue request", e));
            }
            r.queued += 1;
        }
        Ok(r)
    }

    fn map_error(&self, e: MemoryMappedFrameBufferError) -> CaptureError {
        match e {
            MemoryMappedFrameBufferError::PlaneOutOfBounds { index, offset, len, fd_len } => CaptureError::Buffer { id: self.id.clone(), plane: index, len: fd_len.saturating_sub(offset), needed: len },
            MemoryMappedFrameBufferError::MemoryMapError(source) => CaptureError::Camera { id: self.id.clone(), op: "map buffer", source },
        }
    }

    /// The detail still: the still stream at the largest size it offers, one frame, stopped.
    fn still(&mut self) -> Result<(Frame, StreamInfo), CaptureError> {
        let (cfg, info) = self.configure(StreamRole::StillCapture, "still", |formats, f| {
            let sizes = formats.sizes(f);
            let range = formats.range(f).max;
            sizes.into_iter().chain([range]).filter(|s| s.width > 0 && s.height > 0).max_by_key(|s| s.width as u64 * s.height as u64)
        })?;
        let mut r = self.start(&cfg, info, "still")?;
        let got = self.next(&mut r, START_TIMEOUT);
        // A camera that just delivered is there: stopping cancels the other requests. After
        // a fault, first see that they all come back.
        if !matches!(got, Flow::Frame(..)) {
            self.settle(&mut r);
        }
        if self.lost {
            std::mem::forget(r);
        } else {
            let _ = self.cam.stop();
            drop(r);
            self.drain();
        }
        match got {
            Flow::Frame(mut f, ns) => {
                // The still is t = 0 of the capture.
                self.clock.restart(ns);
                f.t_ms = 0;
                Ok((f, info))
            }
            Flow::Fault(e) => Err(e),
            Flow::Stop => Err(CaptureError::Order { call: "still", needs: "an open camera (it was being dropped)" }),
        }
    }

    fn start_viewfinder(&mut self) -> Result<Running, CaptureError> {
        let (cfg, info) = self.configure(StreamRole::ViewFinder, "viewfinder", |_, _| Some(Size { width: VIEWFINDER.0, height: VIEWFINDER.1 }))?;
        self.start(&cfg, info, "viewfinder")
    }

    /// A request came back while nobody was asking: hold it (giving the one held before back
    /// to the camera unread), or note the fault, after which nothing is queued again.
    fn arrived(&mut self, r: &mut Running, req: Request) {
        r.queued -= 1;
        if r.fault.is_some() {
            return r.parked.push(req); // the stream has ended
        }
        if let Err(e) = self.check(&req, &r.stream) {
            r.fault = Some(e);
        } else if let Some(old) = r.held.replace(req) {
            if let Err(e) = self.requeue(r, old) {
                r.fault = Some(e);
            }
        }
    }

    /// The next frame: the held one, or the next to complete within `timeout` (the first of
    /// a stream within [`START_TIMEOUT`]); copied out, its request queued again.
    fn next(&mut self, r: &mut Running, timeout: Duration) -> Flow {
        if let Some(e) = r.fault.take() {
            return Flow::Fault(e);
        }
        let timeout = if r.delivered { timeout } else { timeout.max(START_TIMEOUT) };
        let req = match r.held.take() {
            Some(req) => req,
            None => loop {
                match self.inbox.recv_timeout(timeout) {
                    Ok(Event::Completed(req)) => {
                        r.queued -= 1;
                        match self.check(&req, &r.stream) {
                            Ok(()) => break req,
                            Err(e) => {
                                r.parked.push(req);
                                return Flow::Fault(e);
                            }
                        }
                    }
                    Ok(Event::Stop) | Err(RecvTimeoutError::Disconnected) => return Flow::Stop,
                    // The source waits for this answer before it sends another command.
                    Ok(_) => {}
                    Err(RecvTimeoutError::Timeout) => return Flow::Fault(CaptureError::Stopped { id: self.id.clone(), waited: timeout }),
                }
            },
        };
        let frame = self.copy(&req, &r.stream, &r.info);
        if let Err(e) = self.requeue(r, req) {
            return Flow::Fault(e);
        }
        r.delivered = true;
        match frame {
            Ok((f, ns)) => Flow::Frame(f, ns),
            Err(e) => Flow::Fault(e),
        }
    }

    /// A request that completed with an error or was cancelled: the stream is broken.
    fn check(&self, req: &Request, stream: &Stream) -> Result<(), CaptureError> {
        let failed = |sequence: u32, status| Err(CaptureError::RequestFailed { id: self.id.clone(), sequence: sequence as u64, status });
        if req.status() == RequestStatus::Cancelled {
            return failed(req.sequence(), "was cancelled");
        }
        let meta = req.buffer::<MemoryMappedFrameBuffer<FrameBuffer>>(stream).and_then(|fb| fb.metadata().map(|m| (m.status(), m.sequence())));
        match meta {
            Some((FrameMetadataStatus::Error, seq)) => failed(seq, "failed"),
            Some((FrameMetadataStatus::Cancelled, seq)) => failed(seq, "was cancelled"),
            _ => Ok(()),
        }
    }

    fn requeue(&self, r: &mut Running, mut req: Request) -> Result<(), CaptureError> {
        req.reuse(ReuseFlag::REUSE_BUFFERS);
        self.cam.queue_request(req).map_err(|e| CaptureError::Camera { id: self.id.clone(), op: "queue request", source: os_error(e) })?;
        r.queued += 1;
        Ok(())
    }

    /// Copies a completed request's planes out, `stride x rows` each (the last row only as
    /// long as the mapping holds it); with the buffer's timestamp.
    fn copy(&self, req: &Request, stream: &Stream, info: &StreamInfo) -> Result<(Frame, u64), CaptureError> {
        let fb: &MemoryMappedFrameBuffer<FrameBuffer> = req.buffer(stream).ok_or_else(|| CaptureError::Buffer { id: self.id.clone(), plane: 0, len: 0, needed: info.stride * info.height })?;
        let meta = fb.metadata();
        let (sequence, ns) = meta.as_ref().map_or((req.sequence() as u64, 0), |m| (m.sequence() as u64, m.timestamp()));
        let mapped = fb.data();
        let (w, h, stride) = (info.width, info.height, info.stride);
        // (plane bytes, rows, bytes a row holds)
        let layout: Vec<(&[u8], usize, usize)> = match (info.format, mapped.as_slice()) {
            // NV12 in one buffer: the chroma rows follow the luma rows.
            (PixelFormat::Nv12, [one]) => {
                let (y, uv) = one.split_at(one.len().min(stride * h));
                vec![(y, h, w), (uv, h / 2, w)]
            }
            (PixelFormat::Nv12, [y, uv, ..]) => vec![(y, h, w), (uv, h / 2, w)],
            (f, [p, ..]) => vec![(p, h, w * f.bytes_per_pixel())],
            (_, []) => return Err(CaptureError::Buffer { id: self.id.clone(), plane: 0, len: 0, needed: stride * h }),
        };
        let mut planes = Vec::with_capacity(layout.len());
        for (i, (data, rows, row)) in layout.into_iter().enumerate() {
            let needed = stride * (rows - 1) + row;
            if data.len() < needed {
                return Err(CaptureError::Buffer { id: self.id.clone(), plane: i, len: data.len(), needed });
            }
            planes.push(OwnedPlane { data: data[..data.len().min(stride * rows)].to_vec(), stride });
        }
        Ok((Frame { format: info.format, width: w, height: h, planes, t_ms: self.clock.ms(ns), sequence }, ns))
    }
}

/// How a wait for a frame ended.
enum Flow {
    /// A frame, and its buffer's timestamp in ns (0 when it has none).
    Frame(Frame, u64),
    Fault(CaptureError),
    Stop,
}
