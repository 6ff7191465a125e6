//! [`EvdevTouch`]: a [`Touch`] made of an [`EventSource`] and the decoder. The real device
//! ([`super::DeviceEvents`]) and the in-memory twin ([`ScriptedEvents`]) are both event
//! sources, so decoding, mapping, stamping and the poll/wait rules are one code path; only
//! where the raw events come from differs.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use evdev::InputEvent;

use super::decode::{Decoder, DeviceAxes, Feed, Snapshot};
use super::map::{Mapping, Rotation};
use super::{Touch, TouchError, TouchEvent};

/// Where raw evdev events come from.
pub trait EventSource {
    /// Appends the events queued now, without blocking, each with its time on the capture
    /// clock. `until_ms` is the caller's `now_ms` when polling (a script delivers its batches
    /// up to it; a device delivers its whole queue), `None` when waiting (a script delivers
    /// its next batch).
    fn read(
        &mut self,
        until_ms: Option<u64>,
        out: &mut Vec<(u64, InputEvent)>,
    ) -> Result<(), TouchError>;
    /// Waits at most `timeout` for events to read: `false` when it timed out. A script
    /// answers at once whether it has anything left.
    fn wait(&mut self, timeout: Duration) -> Result<bool, TouchError>;
    /// The device's state now: what a resync after `SYN_DROPPED` starts from.
    fn state(&mut self) -> Result<Snapshot, TouchError>;
    /// The capture clock now (a script: the time of the last batch read).
    fn now_ms(&self) -> u64;
    /// Names the source for the user.
    fn describe(&self) -> String;
}

/// A touchscreen: events from `S`, decoded and mapped to screen pixels.
#[derive(Debug)]
pub struct EvdevTouch<S> {
    source: S,
    decoder: Decoder,
    /// Raw events read and not yet decoded (reused between reads).
    raw: Vec<(u64, InputEvent)>,
    /// Decoded events not yet returned.
    pending: VecDeque<TouchEvent>,
    /// The last stamp given, so stamps never go back.
    last_ms: u64,
}

impl<S: EventSource> EvdevTouch<S> {
    /// Touch from `source`, a device with `axes`, mapped onto `screen` (width, height) with
    /// the panel mounted at `rotate`. Fingers down at this moment are not followed.
    ///
    /// # Errors
    /// An empty axis range or unusable screen size; the source's state not readable.
    pub fn new(
        mut source: S,
        axes: DeviceAxes,
        screen: (usize, usize),
        rotate: Rotation,
    ) -> Result<Self, TouchError> {
        let map = Mapping::new(&source.describe(), axes.x, axes.y, screen, rotate)?;
        let state = source.state()?;
        Ok(EvdevTouch {
            decoder: Decoder::new(axes, map, &state),
            source,
            raw: Vec::new(),
            pending: VecDeque::new(),
            last_ms: 0,
        })
    }

    /// Decodes what was read into `pending`, stamps capped at `ceiling_ms`.
    fn decode(&mut self, ceiling_ms: u64) -> Result<(), TouchError> {
        let mut out = Vec::new();
        let mut raw = std::mem::take(&mut self.raw);
        for (t, ev) in raw.drain(..) {
            // Capped (an event read during this call may carry a time after the caller's
            // now) and never before an earlier stamp.
            let t = t.min(ceiling_ms).max(self.last_ms);
            self.last_ms = t;
            if self.decoder.feed(&ev, t, &mut out) == Feed::Resync {
                let state = self.source.state()?;
                self.decoder.resync(&state, t, &mut out);
            }
        }
        self.raw = raw;
        self.pending.extend(out);
        Ok(())
    }
}

impl<S: EventSource> Touch for EvdevTouch<S> {
    fn poll(&mut self, now_ms: u64) -> Result<Vec<TouchEvent>, TouchError> {
        self.source.read(Some(now_ms), &mut self.raw)?;
        self.decode(now_ms)?;
        let n = self.pending.iter().take_while(|e| e.t_ms <= now_ms).count();
        Ok(self.pending.drain(..n).collect())
    }

    fn wait(&mut self, timeout_ms: u64) -> Result<Option<TouchEvent>, TouchError> {
        // None: beyond what the clock can hold, as good as for ever.
        let deadline = Instant::now().checked_add(Duration::from_millis(timeout_ms));
        loop {
            if let Some(e) = self.pending.pop_front() {
                return Ok(Some(e));
            }
            let left = deadline.map_or(Duration::MAX, |d| d.saturating_duration_since(Instant::now()));
            if !self.source.wait(left)? {
                return Ok(None);
            }
            self.source.read(None, &mut self.raw)?;
            let now = self.source.now_ms();
            self.decode(now)?;
            // Readable but nothing for us (hovering, another finger): wait on while time is
            // left.
            if self.pending.is_empty() && left.is_zero() {
                return Ok(None);
            }
        }
    }

    fn describe(&self) -> String {
        self.source.describe()
    }
}

/// The in-memory twin of a touchscreen: batches of `evdev::InputEvent`s built in a test, each
/// delivered at its time on the capture clock, optionally ending with the device gone.
#[derive(Debug, Clone)]
pub struct ScriptedEvents {
    batches: VecDeque<Batch>,
    /// What `state` answers: the initial state, then the last one a delivered batch set.
    state: Snapshot,
    now_ms: u64,
    /// After the last batch the device disappears (reads fail as ENODEV makes them).
    gone: Option<PathBuf>,
}

#[derive(Debug, Clone)]
struct Batch {
    t_ms: u64,
    events: Vec<InputEvent>,
    state: Option<Snapshot>,
}

impl ScriptedEvents {
    /// A script whose device is in `state` when opened.
    pub fn new(state: Snapshot) -> ScriptedEvents {
        ScriptedEvents { batches: VecDeque::new(), state, now_ms: 0, gone: None }
    }

    /// Adds `events`, queued by the kernel at `t_ms`.
    #[must_use]
    pub fn batch(mut self, t_ms: u64, events: &[InputEvent]) -> ScriptedEvents {
        self.batches.push_back(Batch { t_ms, events: events.to_vec(), state: None });
        self
    }

    /// Adds `events` at `t_ms`, after which the device's state reads as `state` (what a
    /// resync after a `SYN_DROPPED` in them sees).
    #[must_use]
    pub fn batch_then_state(mut self, t_ms: u64, events: &[InputEvent], state: Snapshot) -> Self {
        self.batches.push_back(Batch { t_ms, events: events.to_vec(), state: Some(state) });
        self
    }

    /// After the last batch, the device at `path` disappears.
    #[must_use]
    pub fn then_gone(mut self, path: impl Into<PathBuf>) -> ScriptedEvents {
        self.gone = Some(path.into());
        self
    }

    fn deliver(&mut self, out: &mut Vec<(u64, InputEvent)>) -> Result<bool, TouchError> {
        let Some(b) = self.batches.pop_front() else {
            return match &self.gone {
                Some(path) => Err(TouchError::Gone { path: path.clone() }),
                None => Ok(false),
            };
        };
        self.now_ms = self.now_ms.max(b.t_ms);
        out.extend(b.events.into_iter().map(|e| (b.t_ms, e)));
        if let Some(s) = b.state {
            self.state = s;
        }
        Ok(true)
    }
}

impl EventSource for ScriptedEvents {
    fn read(
        &mut self,
        until_ms: Option<u64>,
        out: &mut Vec<(u64, InputEvent)>,
    ) -> Result<(), TouchError> {
        match until_ms {
            None => {
                self.deliver(out)?;
            }
            Some(until) => {
                while self.batches.front().is_none_or(|b| b.t_ms <= until) {
                    if !self.deliver(out)? {
                        break;
                    }
                }
            }
        }
        Ok(())
    }

    fn wait(&mut self, _timeout: Duration) -> Result<bool, TouchError> {
        Ok(!self.batches.is_empty() || self.gone.is_some())
    }

    fn state(&mut self) -> Result<Snapshot, TouchError> {
        Ok(self.state.clone())
    }

    fn now_ms(&self) -> u64 {
        self.now_ms
    }

    fn describe(&self) -> String {
        format!("scripted touchscreen ({} batches left)", self.batches.len())
    }
}

#[cfg(test)]
mod tests {
    use super::super::decode::tests::{abs, id, key, mx, my, report, syn};
    use super::super::decode::{Contact, Protocol};
    use super::super::map::AbsRange;
    use super::super::TouchKind::{self, Down, Move, Up};
    use super::*;
    use evdev::{AbsoluteAxisCode as A, KeyCode, SynchronizationCode};

    fn kinds(events: &[TouchEvent]) -> Vec<(u64, TouchKind, i32, i32)> {
        events.iter().map(|e| (e.t_ms, e.kind, e.x, e.y)).collect()
    }

    /// A multi-touch touchscreen reporting 100..=4195 in x and 0..=8191 in y (ranges larger
    /// than the screen, one with a non-zero minimum) mounted at each rotation on 800x480.
    #[test]
    fn mt_twin_maps_through_each_rotation() {
        let axes = DeviceAxes {
            protocol: Protocol::MultiTouch { slots: 5 },
            x: AbsRange { min: 100, max: 4195 },
            y: AbsRange { min: 0, max: 8191 },
        };
        // Raw: the panel's origin corner, then its far corner.
        let ev = [
            id(1), mx(100), my(0), report(),
            mx(4195), my(8191), report(),
            id(-1), report(),
        ];
        let want = [
            (Rotation::R0, (0, 0), (799, 479)),
            (Rotation::R90, (799, 0), (0, 479)),
            (Rotation::R180, (799, 479), (0, 0)),
            (Rotation::R270, (0, 479), (799, 0)),
        ];
        for (r, a, b) in want {
            let script = ScriptedEvents::new(Snapshot::empty(5)).batch(10, &ev);
            let mut t = EvdevTouch::new(script, axes, (800, 480), r).unwrap();
            let got = kinds(&t.poll(10).unwrap());
            assert_eq!(got, [(10, Down, a.0, a.1), (10, Move, b.0, b.1), (10, Up, b.0, b.1)], "{r}");
        }
    }

    /// QEMU's virtio tablet: ABS 0..=32767 and BTN_LEFT, at each rotation on 800x480; the
    /// middle of the range is the middle of the screen.
    #[test]
    fn single_touch_twin_maps_through_each_rotation() {
        let axes = DeviceAxes {
            protocol: Protocol::SingleTouch { button: KeyCode::BTN_LEFT },
            x: AbsRange { min: 0, max: 32767 },
            y: AbsRange { min: 0, max: 32767 },
        };
        // A quarter along raw x, at the top of raw y.
        let ev = [abs(A::ABS_X, 8192), abs(A::ABS_Y, 0), key(KeyCode::BTN_LEFT, 1), report()];
        // Panel pixels along raw x: 800 (0, 180) or 480 (90, 270) wide; 8192/32767 of it.
        let want = [
            (Rotation::R0, (200, 0)),
            (Rotation::R90, (799, 120)),
            (Rotation::R180, (599, 479)),
            (Rotation::R270, (0, 359)),
        ];
        for (r, p) in want {
            let script = ScriptedEvents::new(Snapshot::empty(1)).batch(3, &ev);
            let mut t = EvdevTouch::new(script, axes, (800, 480), r).unwrap();
            assert_eq!(kinds(&t.poll(3).unwrap()), [(3, Down, p.0, p.1)], "{r}");
        }
    }

    fn tablet() -> DeviceAxes {
        DeviceAxes {
            protocol: Protocol::SingleTouch { button: KeyCode::BTN_TOUCH },
            x: AbsRange { min: 0, max: 99 },
            y: AbsRange { min: 0, max: 99 },
        }
    }

    #[test]
    fn poll_returns_only_what_happened_by_now() {
        let script = ScriptedEvents::new(Snapshot::empty(1))
            .batch(5, &[key(KeyCode::BTN_TOUCH, 1), report()])
            .batch(40, &[abs(A::ABS_X, 50), report()])
            .batch(41, &[key(KeyCode::BTN_TOUCH, 0), report()]);
        let mut t = EvdevTouch::new(script, tablet(), (100, 100), Rotation::R0).unwrap();
        assert_eq!(kinds(&t.poll(4).unwrap()), []);
        assert_eq!(kinds(&t.poll(39).unwrap()), [(5, Down, 0, 0)]);
        assert_eq!(kinds(&t.poll(100).unwrap()), [(40, Move, 50, 0), (41, Up, 50, 0)]);
        assert_eq!(t.wait(0).unwrap(), None);
    }

    #[test]
    fn a_frame_split_across_reads_is_decoded_whole() {
        let script = ScriptedEvents::new(Snapshot::empty(1))
            .batch(5, &[key(KeyCode::BTN_TOUCH, 1), abs(A::ABS_X, 10)])
            .batch(6, &[abs(A::ABS_Y, 20), report()]);
        let mut t = EvdevTouch::new(script, tablet(), (100, 100), Rotation::R0).unwrap();
        assert_eq!(kinds(&t.poll(5).unwrap()), []);
        assert_eq!(kinds(&t.poll(6).unwrap()), [(6, Down, 10, 20)]);
    }

    #[test]
    fn wait_returns_the_next_event_and_skips_reads_without_one() {
        let script = ScriptedEvents::new(Snapshot::empty(1))
            .batch(5, &[abs(A::ABS_X, 10), report()]) // hovering: no event
            .batch(9, &[key(KeyCode::BTN_TOUCH, 1), report()])
            .batch(12, &[key(KeyCode::BTN_TOUCH, 0), report()]);
        let mut t = EvdevTouch::new(script, tablet(), (100, 100), Rotation::R0).unwrap();
        // Any timeout, however long.
        let e = t.wait(u64::MAX).unwrap().unwrap();
        assert_eq!((e.t_ms, e.kind, e.x), (9, Down, 10));
        assert_eq!(t.wait(1000).unwrap().map(|e| e.kind), Some(Up));
        assert_eq!(t.wait(1000).unwrap(), None);
    }

    /// A device-like source: every read delivers its whole queue, whatever `until_ms`.
    struct Queue(Vec<(u64, InputEvent)>);

    impl EventSource for Queue {
        fn read(&mut self, _: Option<u64>, out: &mut Vec<(u64, InputEvent)>) -> Result<(), TouchError> {
            out.append(&mut self.0);
            Ok(())
        }
        fn wait(&mut self, _: Duration) -> Result<bool, TouchError> {
            Ok(!self.0.is_empty())
        }
        fn state(&mut self) -> Result<Snapshot, TouchError> {
            Ok(Snapshot::empty(1))
        }
        fn now_ms(&self) -> u64 {
            0
        }
        fn describe(&self) -> String {
            "queue".into()
        }
    }

    #[test]
    fn stamps_are_capped_at_now_and_never_go_back() {
        let down = [(50, key(KeyCode::BTN_TOUCH, 1)), (50, report())];
        let mut t = EvdevTouch::new(Queue(down.to_vec()), tablet(), (100, 100), Rotation::R0).unwrap();
        // Read while polling at 30, the kernel's 50 is after the caller's now: capped.
        assert_eq!(kinds(&t.poll(30).unwrap()), [(30, Down, 0, 0)]);
        // A caller's now behind an earlier one: the stamp stays at 30, and the event waits
        // for a poll that reaches it.
        t.source.0 = vec![(55, abs(A::ABS_X, 9)), (55, report())];
        assert_eq!(kinds(&t.poll(20).unwrap()), []);
        assert_eq!(kinds(&t.poll(40).unwrap()), [(30, Move, 9, 0)]);
    }

    #[test]
    fn syn_dropped_resyncs_from_the_devices_state() {
        let axes = DeviceAxes {
            protocol: Protocol::MultiTouch { slots: 2 },
            x: AbsRange { min: 0, max: 99 },
            y: AbsRange { min: 0, max: 99 },
        };
        let lifted = Snapshot { slot: 0, contacts: vec![Contact { id: -1, x: 70, y: 80 }, Contact::EMPTY] };
        let script = ScriptedEvents::new(Snapshot::empty(2))
            .batch(5, &[id(3), mx(10), report()])
            // The queue overflowed while the finger moved and lifted; what was kept of it
            // (a stray position) is discarded up to the report.
            .batch_then_state(30, &[syn(SynchronizationCode::SYN_DROPPED), mx(40), report()], lifted);
        let mut t = EvdevTouch::new(script, axes, (100, 100), Rotation::R0).unwrap();
        assert_eq!(kinds(&t.poll(100).unwrap()), [(5, Down, 10, 0), (30, Up, 70, 80)]);
    }

    #[test]
    fn the_device_going_away_is_an_error_not_a_hang() {
        let script = ScriptedEvents::new(Snapshot::empty(1))
            .batch(5, &[key(KeyCode::BTN_TOUCH, 1), report()])
            .then_gone("/dev/input/event7");
        let mut t = EvdevTouch::new(script, tablet(), (100, 100), Rotation::R0).unwrap();
        assert_eq!(t.wait(10).unwrap().map(|e| e.kind), Some(Down));
        let e = t.wait(10).unwrap_err();
        assert_eq!(e.to_string(), "touchscreen /dev/input/event7 disappeared");
        assert!(t.poll(100).is_err());
    }
}
