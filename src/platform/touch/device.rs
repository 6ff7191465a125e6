//! A real evdev touchscreen as an [`EventSource`]: found among `/dev/input/event*` or named,
//! grabbed (EVIOCGRAB: its events come to the capture alone), read without blocking, waited
//! on with poll(2), its state read back with the EVIOCG* ioctls after `SYN_DROPPED`.
//!
//! The raw device (`evdev::RawDevice`) is used rather than `evdev::Device`, whose own
//! `SYN_DROPPED` handling replays only the selected slot's axes and so cannot restore
//! multi-touch state; the decoder does the resync itself from every slot (EVIOCGMTSLOTS).
//! The device's clock is switched to CLOCK_MONOTONIC (EVIOCSCLOCKID; the default is the wall
//! clock, which jumps) so each event's kernel time converts to the capture clock.

use std::fs;
use std::io;
use std::os::fd::{AsFd, AsRawFd};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use evdev::raw_stream::RawDevice;
use evdev::{AbsoluteAxisCode, InputEvent, KeyCode, PropType};
use nix::errno::Errno;
use nix::poll::{PollFd, PollFlags, PollTimeout};

use super::decode::{Contact, DeviceAxes, Protocol, Snapshot, MAX_SLOTS};
use super::map::{AbsRange, Rotation};
use super::source::{EvdevTouch, EventSource};
use super::TouchError;

/// Where `--touch auto` looks.
pub const INPUT_DIR: &str = "/dev/input";

/// Reads per call before returning: a device cannot outrun this (32 events a read), and it
/// keeps one call bounded whatever happens.
const MAX_READS: usize = 1024;

/// The kernel's evdev ioctls evdev 0.13 keeps private, declared with nix as its own are.
mod ioctl {
    // EVIOCSCLOCKID takes a pointer to the clock id (drivers/input/evdev.c copies an int in).
    nix::ioctl_write_ptr!(eviocsclockid, b'E', 0xa0, nix::libc::c_int);
    // EVIOCGMTSLOTS(len): in, the axis code in the first u32; out, one value a slot after it.
    nix::ioctl_read_buf!(eviocgmtslots, b'E', 0x0a, i32);
}

/// An open evdev touchscreen.
#[derive(Debug)]
pub struct DeviceEvents {
    dev: RawDevice,
    path: PathBuf,
    axes: DeviceAxes,
    /// The capture's start on CLOCK_MONOTONIC, which the device now stamps with.
    epoch: Duration,
    start: Instant,
}

impl EvdevTouch<DeviceEvents> {
    /// The touchscreen at `path` (a `/dev/input/event*` node).
    ///
    /// # Errors
    /// Permission denied, not an input device, not a touchscreen, an empty axis range.
    pub fn open(
        path: &Path,
        screen: (usize, usize),
        rotate: Rotation,
        start: Instant,
    ) -> Result<Self, TouchError> {
        let dev = open_node(path)?;
        let axes = touch_axes(&dev, path)?.ok_or_else(|| TouchError::NotTouch {
            path: path.to_owned(),
            name: dev.name().unwrap_or("unnamed").to_owned(),
        })?;
        Self::from_device(dev, path.to_owned(), axes, screen, rotate, start)
    }

    /// The first device in [`INPUT_DIR`] with touch axes, direct touchscreens
    /// (INPUT_PROP_DIRECT: the panel is on the screen) before tablets and the like.
    ///
    /// # Errors
    /// [`TouchError::NotFound`], saying how many devices were looked at and which could not
    /// be opened for lack of permission.
    pub fn open_auto(
        screen: (usize, usize),
        rotate: Rotation,
        start: Instant,
    ) -> Result<Self, TouchError> {
        let (path, dev, axes) = find(Path::new(INPUT_DIR))?;
        Self::from_device(dev, path, axes, screen, rotate, start)
    }

    fn from_device(
        mut dev: RawDevice,
        path: PathBuf,
        axes: DeviceAxes,
        screen: (usize, usize),
        rotate: Rotation,
        start: Instant,
    ) -> Result<Self, TouchError> {
        let open_err = |source| TouchError::Open { path: path.clone(), source };
        // Exclusive: a desktop or console on the same device does not act on the capture's
        // touches, and a device another program holds is said so instead of staying silent.
        dev.grab().map_err(|e| match e.raw_os_error().map(Errno::from_raw) {
            Some(Errno::EBUSY) => TouchError::Busy { path: path.clone() },
            _ => open_err(e),
        })?;
        set_nonblocking(&dev).map_err(open_err)?;
        let clock = nix::libc::CLOCK_MONOTONIC;
        // SAFETY: the fd is open for the call and the pointer is to a live c_int.
        unsafe { ioctl::eviocsclockid(dev.as_raw_fd(), &clock) }
            .map_err(|e| open_err(e.into()))?;
        let mono = nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC)
            .map_err(|e| open_err(e.into()))?;
        let mono = Duration::from(mono);
        let epoch = mono.saturating_sub(start.elapsed());
        EvdevTouch::new(DeviceEvents { dev, path, axes, epoch, start }, axes, screen, rotate)
    }
}

/// Opens an event node, naming a refused permission as such.
fn open_node(path: &Path) -> Result<RawDevice, TouchError> {
    let path_buf = path.to_owned();
    RawDevice::open(path).map_err(|source| match source.raw_os_error().map(Errno::from_raw) {
        Some(Errno::EACCES | Errno::EPERM) => TouchError::PermissionDenied { path: path_buf },
        // The evdev ioctls refused: a file, or another kind of device (ENOSYS is how
        // qemu's user-mode emulation refuses an ioctl it does not translate).
        Some(Errno::ENOTTY | Errno::EINVAL | Errno::ENOSYS) => TouchError::NotInput { path: path_buf },
        _ => TouchError::Open { path: path_buf, source },
    })
}

fn set_nonblocking(dev: &RawDevice) -> io::Result<()> {
    use nix::fcntl::{fcntl, FcntlArg, OFlag};
    let flags = OFlag::from_bits_retain(fcntl(dev.as_raw_fd(), FcntlArg::F_GETFL)?);
    fcntl(dev.as_raw_fd(), FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK))?;
    Ok(())
}

/// The first touch device among `dir`'s `event<N>` nodes in number order, a direct one
/// first.
fn find(dir: &Path) -> Result<(PathBuf, RawDevice, DeviceAxes), TouchError> {
    let mut nodes: Vec<(u32, PathBuf)> = match fs::read_dir(dir) {
        Ok(entries) => entries
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let n = e.file_name().to_str()?.strip_prefix("event")?.parse().ok()?;
                Some((n, e.path()))
            })
            .collect(),
        Err(_) => Vec::new(),
    };
    nodes.sort();
    let (mut scanned, mut denied, mut fallback) = (0, Vec::new(), None);
    for (_, path) in nodes {
        let dev = match open_node(&path) {
            Ok(dev) => dev,
            Err(TouchError::PermissionDenied { path }) => {
                denied.push(path);
                continue;
            }
            // Not an input device, or gone between the listing and the open.
            Err(_) => continue,
        };
        scanned += 1;
        let Ok(Some(axes)) = touch_axes(&dev, &path) else { continue };
        if dev.properties().contains(PropType::DIRECT) {
            return Ok((path, dev, axes));
        }
        fallback.get_or_insert((path, dev, axes));
    }
    fallback.ok_or(TouchError::NotFound { dir: dir.to_owned(), scanned, denied })
}

/// The device's touch protocol and position ranges; `None` when it has no touch axes.
fn touch_axes(dev: &RawDevice, path: &Path) -> Result<Option<DeviceAxes>, TouchError> {
    let Some(abs) = dev.supported_absolute_axes() else { return Ok(None) };
    let info = dev.get_abs_state().map_err(|source| TouchError::Open { path: path.to_owned(), source })?;
    let range = |a: AbsoluteAxisCode| {
        let i = &info[usize::from(a.0)];
        AbsRange { min: i.minimum, max: i.maximum }
    };
    use AbsoluteAxisCode as A;
    let mt = [A::ABS_MT_SLOT, A::ABS_MT_POSITION_X, A::ABS_MT_POSITION_Y, A::ABS_MT_TRACKING_ID];
    if mt.iter().all(|&a| abs.contains(a)) {
        let slots = usize::try_from(range(A::ABS_MT_SLOT).max).map_or(1, |m| m.saturating_add(1));
        return Ok(Some(DeviceAxes {
            protocol: Protocol::MultiTouch { slots },
            x: range(A::ABS_MT_POSITION_X),
            y: range(A::ABS_MT_POSITION_Y),
        }));
    }
    if !(abs.contains(A::ABS_X) && abs.contains(A::ABS_Y)) {
        return Ok(None);
    }
    let keys = dev.supported_keys();
    let has = |k| keys.is_some_and(|keys| keys.contains(k));
    let button = [KeyCode::BTN_TOUCH, KeyCode::BTN_LEFT].into_iter().find(|&k| has(k));
    Ok(button.map(|button| DeviceAxes {
        protocol: Protocol::SingleTouch { button },
        x: range(A::ABS_X),
        y: range(A::ABS_Y),
    }))
}

impl DeviceEvents {
    /// A failed read or ioctl: ENODEV means the device went away.
    fn failed(&self, source: io::Error) -> TouchError {
        read_error(&self.path, source)
    }

    /// One axis's value in every slot.
    fn slot_values(&self, axis: AbsoluteAxisCode, n: usize) -> Result<Vec<i32>, TouchError> {
        let mut buf = vec![0i32; n + 1];
        buf[0] = i32::from(axis.0);
        // SAFETY: the fd is open, and the request's length is the buffer's (the macro builds
        // it from the slice), so the kernel writes inside it.
        unsafe { ioctl::eviocgmtslots(self.dev.as_raw_fd(), &mut buf) }
            .map_err(|e| self.failed(e.into()))?;
        buf.remove(0);
        Ok(buf)
    }
}

/// An event's kernel time (CLOCK_MONOTONIC, which evdev puts in the wall-clock-typed
/// timeval) on the capture clock that started at `epoch`.
fn capture_ms(epoch: Duration, ev: &InputEvent) -> u64 {
    let t = ev.timestamp().duration_since(SystemTime::UNIX_EPOCH).unwrap_or_default();
    u64::try_from(t.saturating_sub(epoch).as_millis()).unwrap_or(u64::MAX)
}

/// A read's OS error as a touch error: ENODEV (the device was removed) is [`TouchError::Gone`].
fn read_error(path: &Path, source: io::Error) -> TouchError {
    if source.raw_os_error() == Some(Errno::ENODEV as i32) {
        TouchError::Gone { path: path.to_owned() }
    } else {
        TouchError::Read { path: path.to_owned(), source }
    }
}

impl EventSource for DeviceEvents {
    fn read(
        &mut self,
        _until_ms: Option<u64>,
        out: &mut Vec<(u64, InputEvent)>,
    ) -> Result<(), TouchError> {
        for _ in 0..MAX_READS {
            let before = out.len();
            let epoch = self.epoch;
            match self.dev.fetch_events() {
                Ok(events) => out.extend(events.map(|e| (capture_ms(epoch, &e), e))),
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(read_error(&self.path, e)),
            }
            if out.len() == before {
                break;
            }
        }
        Ok(())
    }

    fn wait(&mut self, timeout: Duration) -> Result<bool, TouchError> {
        let timeout = PollTimeout::try_from(timeout).unwrap_or(PollTimeout::MAX);
        let mut fds = [PollFd::new(self.dev.as_fd(), PollFlags::POLLIN)];
        match nix::poll::poll(&mut fds, timeout) {
            Ok(0) => Ok(false),
            Ok(_) => {
                let gone = PollFlags::POLLERR | PollFlags::POLLHUP | PollFlags::POLLNVAL;
                if fds[0].revents().is_some_and(|r| r.intersects(gone)) {
                    return Err(TouchError::Gone { path: self.path.clone() });
                }
                Ok(true)
            }
            // A signal: let the caller's loop read (nothing) and wait again.
            Err(Errno::EINTR) => Ok(true),
            Err(e) => Err(self.failed(e.into())),
        }
    }

    fn state(&mut self) -> Result<Snapshot, TouchError> {
        let abs = self.dev.get_abs_state().map_err(|e| self.failed(e))?;
        let value = |a: AbsoluteAxisCode| abs[usize::from(a.0)].value;
        use AbsoluteAxisCode as A;
        match self.axes.protocol {
            Protocol::MultiTouch { slots } => {
                let n = slots.min(MAX_SLOTS);
                let ids = self.slot_values(A::ABS_MT_TRACKING_ID, n)?;
                let xs = self.slot_values(A::ABS_MT_POSITION_X, n)?;
                let ys = self.slot_values(A::ABS_MT_POSITION_Y, n)?;
                let contacts =
                    (0..n).map(|i| Contact { id: ids[i], x: xs[i], y: ys[i] }).collect();
                Ok(Snapshot { slot: value(A::ABS_MT_SLOT), contacts })
            }
            Protocol::SingleTouch { button } => {
                let keys = self.dev.get_key_state().map_err(|e| self.failed(e))?;
                let id = if keys.contains(button) { 0 } else { -1 };
                let c = Contact { id, x: value(A::ABS_X), y: value(A::ABS_Y) };
                Ok(Snapshot { slot: 0, contacts: vec![c] })
            }
        }
    }

    fn now_ms(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_millis()).unwrap_or(u64::MAX)
    }

    fn describe(&self) -> String {
        let kind = match self.axes.protocol {
            Protocol::MultiTouch { slots } => format!("multi-touch, {slots} slots"),
            Protocol::SingleTouch { button } => format!("single-touch, {button:?}"),
        };
        let (x, y) = (self.axes.x, self.axes.y);
        format!(
            "{} \"{}\" ({kind}, x {}..{}, y {}..{})",
            self.path.display(),
            self.dev.name().unwrap_or("unnamed"),
            x.min,
            x.max,
            y.min,
            y.max
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn enodev_means_gone_and_other_errors_stay_read_errors() {
        let p = Path::new("/dev/input/event5");
        let e = read_error(p, io::Error::from_raw_os_error(Errno::ENODEV as i32));
        assert_eq!(e.to_string(), "touchscreen /dev/input/event5 disappeared");
        let e = read_error(p, io::Error::from_raw_os_error(Errno::EIO as i32));
        assert!(matches!(e, TouchError::Read { .. }), "{e:?}");
        assert!(e.to_string().starts_with("touchscreen /dev/input/event5: read failed: "), "{e}");
    }

    #[test]
    fn auto_finds_nothing_in_a_folder_without_input_devices() {
        let dir = tempfile::tempdir().unwrap();
        // Named like event nodes but plain files: the evdev ioctls fail on them.
        fs::write(dir.path().join("event0"), b"").unwrap();
        fs::write(dir.path().join("mouse0"), b"").unwrap();
        let Err(e) = find(dir.path()) else { panic!("found a touchscreen in a plain folder") };
        let s = e.to_string();
        assert!(s.starts_with("no touchscreen found: "), "{s}");
        assert!(s.contains("has no event devices"), "{s}");
        let Err(e) = find(&dir.path().join("missing")) else { panic!() };
        assert!(matches!(e, TouchError::NotFound { scanned: 0, .. }), "{e:?}");
    }

    #[test]
    fn a_plain_file_is_not_a_touchscreen_device() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("event3");
        fs::write(&p, b"").unwrap();
        let e = EvdevTouch::open(&p, (800, 480), Rotation::R0, Instant::now()).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("{} is not an evdev input device (touchscreens are /dev/input/eventN)", p.display())
        );
        let e = EvdevTouch::open(&dir.path().join("nope"), (800, 480), Rotation::R0, Instant::now())
            .unwrap_err();
        assert!(e.to_string().contains("No such file"), "{e}");
    }
}
