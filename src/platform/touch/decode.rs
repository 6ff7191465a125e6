//! The evdev decoder: raw `InputEvent`s in, one finger's down/move/up in screen pixels out.
//! The real device and the in-memory twin both feed this, so the protocol logic is one code
//! path whichever source the events come from.
//!
//! Both protocols are decoded into the same per-slot state. Multi-touch protocol B
//! (Documentation/input/multi-touch-protocol.rst) has one slot per contact, selected by
//! `ABS_MT_SLOT`, with `ABS_MT_TRACKING_ID` >= 0 while a finger is in it and -1 when it
//! lifts; single-touch (`ABS_X`/`ABS_Y` with `BTN_TOUCH`, or `BTN_LEFT` as QEMU's virtio
//! tablet sends) is a device with one slot whose finger is down while the button is held.
//! State changes take effect at `SYN_REPORT`, the end of the device's frame.
//!
//! One finger is followed: the first to touch while no finger is followed. Others are ignored
//! until they lift, and so are fingers already resting on the panel when the device is
//! opened (a thumb holding the phone's edge is not a touch). After `SYN_DROPPED` the kernel's
//! queue overflowed: everything up to the next `SYN_REPORT` is discarded and the state is
//! read back from the device ([`Snapshot`]), as the evdev documentation asks
//! (Documentation/input/event-codes.rst, "EV_SYN").

use evdev::{AbsoluteAxisCode, EventSummary, InputEvent, KeyCode, SynchronizationCode};

use super::map::{AbsRange, Mapping};
use super::{TouchEvent, TouchKind};

/// The most multi-touch slots followed; a device announcing more has the rest ignored (no
/// panel has more than a few tens, and it bounds what an odd device can make us allocate).
pub const MAX_SLOTS: usize = 64;

/// The tracking id of an empty slot.
const NO_CONTACT: i32 = -1;

/// How a device reports touches.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Protocol {
    /// Multi-touch protocol B with this many slots (`ABS_MT_SLOT`'s maximum + 1).
    MultiTouch {
        /// Slots on the device, at most [`MAX_SLOTS`] used.
        slots: usize,
    },
    /// `ABS_X`/`ABS_Y`, the finger down while `button` is held.
    SingleTouch {
        /// `BTN_TOUCH`, or `BTN_LEFT` for a tablet without it.
        button: KeyCode,
    },
}

/// What the decoder needs to know about a device: its protocol and the raw ranges of its
/// position axes (`ABS_MT_POSITION_X/Y` for multi-touch, `ABS_X/Y` otherwise).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceAxes {
    /// Multi- or single-touch.
    pub protocol: Protocol,
    /// The x axis's absinfo range.
    pub x: AbsRange,
    /// The y axis's absinfo range.
    pub y: AbsRange,
}

impl DeviceAxes {
    /// Slots the decoder keeps: one for single-touch.
    pub fn slots(&self) -> usize {
        match self.protocol {
            Protocol::MultiTouch { slots } => slots.clamp(1, MAX_SLOTS),
            Protocol::SingleTouch { .. } => 1,
        }
    }
}

/// One slot of the device's state, in raw units.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Contact {
    /// The tracking id, -1 when no finger is in the slot (single-touch: 0 while the button is
    /// held, -1 otherwise).
    pub id: i32,
    /// Raw x.
    pub x: i32,
    /// Raw y.
    pub y: i32,
}

impl Contact {
    /// An empty slot at raw (0, 0).
    pub const EMPTY: Contact = Contact { id: NO_CONTACT, x: 0, y: 0 };
}

/// The device's state read back from the kernel (at open, and after `SYN_DROPPED`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Snapshot {
    /// The selected slot (`ABS_MT_SLOT`'s value; 0 for single-touch).
    pub slot: i32,
    /// Every slot, in order.
    pub contacts: Vec<Contact>,
}

impl Snapshot {
    /// A device with `slots` slots and no finger down.
    pub fn empty(slots: usize) -> Snapshot {
        Snapshot { slot: 0, contacts: vec![Contact::EMPTY; slots] }
    }
}

/// What [`Decoder::feed`] asks of its caller.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[must_use]
pub enum Feed {
    /// Go on feeding.
    More,
    /// Events were dropped: read the device's state and pass it to [`Decoder::resync`].
    Resync,
}

#[derive(Debug, Clone, Copy)]
struct Slot {
    contact: Contact,
    /// A new finger touched in this slot during the current frame.
    fresh: bool,
}

/// Decodes one device's events into [`TouchEvent`]s for the followed finger.
#[derive(Debug, Clone)]
pub struct Decoder {
    axes: DeviceAxes,
    map: Mapping,
    slots: Vec<Slot>,
    /// The selected slot, `None` when the device selected one beyond those kept.
    current: Option<usize>,
    /// The followed finger: its slot and tracking id.
    follow: Option<(usize, i32)>,
    /// Where the followed finger was last reported, in screen pixels.
    last: (i32, i32),
    /// Discarding events until the next `SYN_REPORT` after a `SYN_DROPPED`.
    dropping: bool,
}

impl Decoder {
    /// A decoder for a device with `axes`, mapping through `map`, starting from the device's
    /// `state` at open (fingers already down there are not followed).
    pub fn new(axes: DeviceAxes, map: Mapping, state: &Snapshot) -> Decoder {
        let empty = Slot { contact: Contact::EMPTY, fresh: false };
        let mut d = Decoder {
            axes,
            map,
            slots: vec![empty; axes.slots()],
            current: Some(0),
            follow: None,
            last: (0, 0),
            dropping: false,
        };
        d.load(state, false);
        d
    }

    /// Feeds one event; a frame's touch events go to `out` at its `SYN_REPORT`, stamped
    /// `t_ms`.
    pub fn feed(&mut self, ev: &InputEvent, t_ms: u64, out: &mut Vec<TouchEvent>) -> Feed {
        let summary = ev.destructure();
        if let EventSummary::Synchronization(_, code, _) = summary {
            if code == SynchronizationCode::SYN_DROPPED {
                self.dropping = true;
            } else if code == SynchronizationCode::SYN_REPORT {
                if std::mem::take(&mut self.dropping) {
                    return Feed::Resync;
                }
                self.end_frame(t_ms, out);
            }
            return Feed::More;
        }
        if self.dropping {
            return Feed::More;
        }
        match (self.axes.protocol, summary) {
            (Protocol::MultiTouch { .. }, EventSummary::AbsoluteAxis(_, code, v)) => match code {
                AbsoluteAxisCode::ABS_MT_SLOT => self.select(v),
                AbsoluteAxisCode::ABS_MT_TRACKING_ID => self.set_id(v),
                AbsoluteAxisCode::ABS_MT_POSITION_X => self.with_current(|c| c.x = v),
                AbsoluteAxisCode::ABS_MT_POSITION_Y => self.with_current(|c| c.y = v),
                _ => {}
            },
            (Protocol::SingleTouch { .. }, EventSummary::AbsoluteAxis(_, code, v)) => match code {
                AbsoluteAxisCode::ABS_X => self.slots[0].contact.x = v,
                AbsoluteAxisCode::ABS_Y => self.slots[0].contact.y = v,
                _ => {}
            },
            (Protocol::SingleTouch { button }, EventSummary::Key(_, key, v)) if key == button => {
                self.current = Some(0);
                // 0 is release; 1 press (2, autorepeat, does not come from touch buttons).
                self.set_id(if v == 0 { NO_CONTACT } else { 0 });
            }
            _ => {}
        }
        Feed::More
    }

    /// Takes the device's `state` read after a `SYN_DROPPED` as the end of a frame stamped
    /// `t_ms`: the followed finger moves or lifts as the state says, and a finger that is
    /// down now but was not before the drop counts as a new touch.
    pub fn resync(&mut self, state: &Snapshot, t_ms: u64, out: &mut Vec<TouchEvent>) {
        self.load(state, true);
        self.end_frame(t_ms, out);
    }

    /// Replaces the slots with `state`; `mark_new` flags slots whose finger changed.
    fn load(&mut self, state: &Snapshot, mark_new: bool) {
        for (slot, c) in self.slots.iter_mut().zip(&state.contacts) {
            slot.fresh = mark_new && c.id != NO_CONTACT && c.id != slot.contact.id;
            slot.contact = *c;
        }
        self.select(state.slot);
    }

    fn select(&mut self, slot: i32) {
        self.current = usize::try_from(slot).ok().filter(|&s| s < self.slots.len());
    }

    fn with_current(&mut self, f: impl FnOnce(&mut Contact)) {
        if let Some(s) = self.current {
            f(&mut self.slots[s].contact);
        }
    }

    fn set_id(&mut self, id: i32) {
        if let Some(s) = self.current {
            let slot = &mut self.slots[s];
            // The kernel filters repeats, but a device may resend its id: only a change is a
            // new finger.
            if id != NO_CONTACT && id != slot.contact.id {
                slot.fresh = true;
            }
            slot.contact.id = id;
        }
    }

    fn end_frame(&mut self, t_ms: u64, out: &mut Vec<TouchEvent>) {
        let mut emit = |kind, (x, y)| out.push(TouchEvent { t_ms, kind, x, y });
        if let Some((s, id)) = self.follow {
            let c = self.slots[s].contact;
            if c.id == id {
                let p = self.map.map(c.x, c.y);
                if p != self.last {
                    self.last = p;
                    emit(TouchKind::Move, p);
                }
            } else {
                // Lifted: where the slot last was (a last move may share the lift's frame).
                // Replaced by another finger in the same frame: where this one was seen.
                let p = if c.id == NO_CONTACT { self.map.map(c.x, c.y) } else { self.last };
                self.follow = None;
                emit(TouchKind::Up, p);
            }
        }
        if self.follow.is_none() {
            if let Some(s) = self.slots.iter().position(|s| s.fresh && s.contact.id != NO_CONTACT) {
                let c = self.slots[s].contact;
                self.follow = Some((s, c.id));
                self.last = self.map.map(c.x, c.y);
                emit(TouchKind::Down, self.last);
            }
        }
        for s in &mut self.slots {
            s.fresh = false;
        }
    }
}

#[cfg(test)]
pub(super) mod tests {
    use super::super::map::Rotation;
    use super::*;
    use evdev::EventType;

    pub(crate) fn abs(code: AbsoluteAxisCode, v: i32) -> InputEvent {
        InputEvent::new(EventType::ABSOLUTE.0, code.0, v)
    }
    pub(crate) fn key(code: KeyCode, v: i32) -> InputEvent {
        InputEvent::new(EventType::KEY.0, code.0, v)
    }
    pub(crate) fn syn(code: SynchronizationCode) -> InputEvent {
        InputEvent::new(EventType::SYNCHRONIZATION.0, code.0, 0)
    }
    pub(crate) fn report() -> InputEvent {
        syn(SynchronizationCode::SYN_REPORT)
    }
    pub(crate) fn slot(s: i32) -> InputEvent {
        abs(AbsoluteAxisCode::ABS_MT_SLOT, s)
    }
    pub(crate) fn id(id: i32) -> InputEvent {
        abs(AbsoluteAxisCode::ABS_MT_TRACKING_ID, id)
    }
    pub(crate) fn mx(x: i32) -> InputEvent {
        abs(AbsoluteAxisCode::ABS_MT_POSITION_X, x)
    }
    pub(crate) fn my(y: i32) -> InputEvent {
        abs(AbsoluteAxisCode::ABS_MT_POSITION_Y, y)
    }
    use AbsoluteAxisCode as A;

    /// A multi-touch panel with raw 0..=1000 on both axes, a 101x11 screen (ten raw units a
    /// pixel in x, a hundred in y).
    fn mt(slots: usize) -> Decoder {
        let axes = DeviceAxes {
            protocol: Protocol::MultiTouch { slots },
            x: AbsRange { min: 0, max: 1000 },
            y: AbsRange { min: 0, max: 1000 },
        };
        let map = Mapping::new("t", axes.x, axes.y, (101, 11), Rotation::R0).unwrap();
        Decoder::new(axes, map, &Snapshot::empty(slots))
    }

    fn run(d: &mut Decoder, events: &[InputEvent]) -> Vec<(TouchKind, i32, i32)> {
        let mut out = Vec::new();
        for e in events {
            assert_eq!(d.feed(e, 7, &mut out), Feed::More);
        }
        out.iter().map(|e| (e.kind, e.x, e.y)).collect()
    }

    use TouchKind::{Down, Move, Up};

    #[test]
    fn mt_down_move_up_at_report_boundaries() {
        let mut d = mt(10);
        let frame1 = [slot(0), id(5), mx(100)];
        // Nothing until SYN_REPORT closes the frame.
        assert_eq!(run(&mut d, &frame1), []);
        assert_eq!(run(&mut d, &[my(300), report()]), [(Down, 10, 3)]);
        assert_eq!(run(&mut d, &[mx(200), report()]), [(Move, 20, 3)]);
        // A raw change inside the same pixel is not a move.
        assert_eq!(run(&mut d, &[mx(203), report()]), []);
        assert_eq!(run(&mut d, &[id(-1), report()]), [(Up, 20, 3)]);
        // The next touch is followed again, in any slot.
        let next = [slot(3), id(6), mx(1000), report()];
        assert_eq!(run(&mut d, &next), [(Down, 100, 0)]);
    }

    #[test]
    fn mt_second_finger_ignored_and_slot_switching_tracks_the_first() {
        let mut d = mt(10);
        let one = [id(1), mx(100), my(100), report()];
        assert_eq!(run(&mut d, &one), [(Down, 10, 1)]);
        // A second finger lands in slot 1 and moves: ignored.
        let two = [slot(1), id(2), mx(900), my(900), report()];
        assert_eq!(run(&mut d, &two), []);
        assert_eq!(run(&mut d, &[mx(800), report()]), []);
        // Both move in one frame, switching slots: only slot 0 reports.
        let both = [mx(700), slot(0), my(500), report()];
        assert_eq!(run(&mut d, &both), [(Move, 10, 5)]);
        // The first lifts while the second stays: up, and the second is still not followed.
        assert_eq!(run(&mut d, &[id(-1), report()]), [(Up, 10, 5)]);
        let still = [slot(1), mx(600), report()];
        assert_eq!(run(&mut d, &still), []);
        // Once it lifts and lands again it is a new touch.
        assert_eq!(run(&mut d, &[id(-1), report()]), []);
        assert_eq!(run(&mut d, &[id(3), report()]), [(Down, 60, 9)]);
    }

    #[test]
    fn mt_two_new_fingers_in_one_frame_follow_the_lowest_slot() {
        let mut d = mt(4);
        let ev = [
            slot(2), id(8), mx(500),
            slot(1), id(9), mx(300),
            report(),
        ];
        assert_eq!(run(&mut d, &ev), [(Down, 30, 0)]);
    }

    #[test]
    fn mt_lift_and_new_finger_in_one_frame_is_up_then_down() {
        let mut d = mt(4);
        run(&mut d, &[id(1), mx(100), report()]);
        // Same slot, new id, new place.
        let ev = [id(2), mx(900), report()];
        assert_eq!(run(&mut d, &ev), [(Up, 10, 0), (Down, 90, 0)]);
    }

    #[test]
    fn mt_slots_beyond_those_kept_are_ignored() {
        let mut d = mt(2);
        let ev = [slot(5), id(1), slot(-3), id(2), report()];
        assert_eq!(run(&mut d, &ev), []);
        assert_eq!(DeviceAxes { protocol: Protocol::MultiTouch { slots: 1 << 20 }, ..d.axes }.slots(), MAX_SLOTS);
    }

    #[test]
    fn mt_ignores_single_touch_emulation_and_other_events() {
        let mut d = mt(2);
        let ev = [key(KeyCode::BTN_TOUCH, 1), abs(A::ABS_X, 500), abs(A::ABS_PRESSURE, 9), report()];
        assert_eq!(run(&mut d, &ev), []);
    }

    #[test]
    fn fingers_down_at_open_are_not_followed() {
        let axes = DeviceAxes {
            protocol: Protocol::MultiTouch { slots: 2 },
            x: AbsRange { min: 0, max: 1000 },
            y: AbsRange { min: 0, max: 1000 },
        };
        let map = Mapping::new("t", axes.x, axes.y, (101, 11), Rotation::R0).unwrap();
        let state = Snapshot { slot: 1, contacts: vec![Contact { id: 4, x: 10, y: 10 }, Contact::EMPTY] };
        let mut d = Decoder::new(axes, map, &state);
        // The resting finger moves: nothing. The slot selected at open was 1.
        assert_eq!(run(&mut d, &[slot(0), mx(300), report()]), []);
        let new = [slot(1), id(5), mx(400), report()];
        assert_eq!(run(&mut d, &new), [(Down, 40, 0)]);
    }

    fn single(button: KeyCode) -> Decoder {
        // A non-zero minimum: -500..=500 in x, 1000..=2000 in y, onto 11x11.
        let axes = DeviceAxes {
            protocol: Protocol::SingleTouch { button },
            x: AbsRange { min: -500, max: 500 },
            y: AbsRange { min: 1000, max: 2000 },
        };
        let map = Mapping::new("t", axes.x, axes.y, (11, 11), Rotation::R0).unwrap();
        Decoder::new(axes, map, &Snapshot::empty(1))
    }

    #[test]
    fn single_touch_with_btn_touch() {
        let mut d = single(KeyCode::BTN_TOUCH);
        // Hovering moves without the button: nothing.
        assert_eq!(run(&mut d, &[abs(A::ABS_X, 0), abs(A::ABS_Y, 1500), report()]), []);
        assert_eq!(run(&mut d, &[key(KeyCode::BTN_TOUCH, 1), report()]), [(Down, 5, 5)]);
        assert_eq!(run(&mut d, &[abs(A::ABS_X, 500), report()]), [(Move, 10, 5)]);
        // A final position in the release's frame is where it lifts.
        assert_eq!(run(&mut d, &[abs(A::ABS_Y, 2000), key(KeyCode::BTN_TOUCH, 0), report()]), [(Up, 10, 10)]);
        // Another button (a stylus's) is not the touch.
        assert_eq!(run(&mut d, &[key(KeyCode::BTN_LEFT, 1), report()]), []);
    }

    #[test]
    fn single_touch_with_btn_left_as_qemus_tablet() {
        let mut d = single(KeyCode::BTN_LEFT);
        let down = [abs(A::ABS_X, -500), abs(A::ABS_Y, 1000), key(KeyCode::BTN_LEFT, 1), report()];
        assert_eq!(run(&mut d, &down), [(Down, 0, 0)]);
        assert_eq!(run(&mut d, &[key(KeyCode::BTN_LEFT, 0), report()]), [(Up, 0, 0)]);
        assert_eq!(run(&mut d, &[key(KeyCode::BTN_TOUCH, 1), report()]), []);
    }

    #[test]
    fn syn_dropped_discards_to_the_report_then_resyncs_from_the_state() {
        let mut d = mt(3);
        run(&mut d, &[id(1), mx(100), report()]);
        let mut out = Vec::new();
        // The dropped frame's events would lift the finger: they must not count.
        for e in [syn(SynchronizationCode::SYN_DROPPED), id(-1)] {
            assert_eq!(d.feed(&e, 9, &mut out), Feed::More);
        }
        assert_eq!(d.feed(&report(), 9, &mut out), Feed::Resync);
        assert!(out.is_empty());
        // The device says: the finger is still down, moved; a finger new to us in slot 2.
        let state = Snapshot {
            slot: 2,
            contacts: vec![Contact { id: 1, x: 500, y: 0 }, Contact::EMPTY, Contact { id: 7, x: 900, y: 900 }],
        };
        d.resync(&state, 9, &mut out);
        assert_eq!(out, [TouchEvent { t_ms: 9, kind: Move, x: 50, y: 0 }]);
        // Later the followed finger turns out gone: up at its last place, and the finger that
        // landed during the drop is followed.
        out.clear();
        let state = Snapshot {
            slot: 2,
            contacts: vec![Contact { id: NO_CONTACT, x: 600, y: 0 }, Contact::EMPTY, Contact { id: 8, x: 900, y: 900 }],
        };
        d.resync(&state, 12, &mut out);
        let got: Vec<_> = out.iter().map(|e| (e.t_ms, e.kind, e.x, e.y)).collect();
        assert_eq!(got, [(12, Up, 60, 0), (12, Down, 90, 9)]);
        // Decoding goes on from the state: slot 2 was selected.
        assert_eq!(run(&mut d, &[mx(1000), report()]), [(Move, 100, 9)]);
    }

    #[test]
    fn frames_are_stamped_at_their_report() {
        let mut d = single(KeyCode::BTN_TOUCH);
        let mut out = Vec::new();
        let _ = d.feed(&key(KeyCode::BTN_TOUCH, 1), 3, &mut out);
        let _ = d.feed(&report(), 5, &mut out);
        assert_eq!(out, [TouchEvent { t_ms: 5, kind: Down, x: 5, y: 0 }]);
    }
}

#[cfg(test)]
mod proptests {
    use super::super::map::Rotation;
    use super::tests::{abs, id, key, mx, my, report, slot, syn};
    use super::*;
    use proptest::prelude::*;

    fn event() -> impl Strategy<Value = InputEvent> {
        prop_oneof![
            2 => (-2..12i32).prop_map(slot),
            3 => (-1..4i32).prop_map(id),
            4 => (-3000..3000i32).prop_map(mx),
            4 => (-3000..3000i32).prop_map(my),
            4 => Just(report()),
            1 => Just(syn(SynchronizationCode::SYN_DROPPED)),
            1 => (0..3i32).prop_map(|v| key(KeyCode::BTN_TOUCH, v)),
            1 => (-3000..3000i32).prop_map(|v| abs(AbsoluteAxisCode::ABS_X, v)),
        ]
    }

    fn snapshot(slots: usize) -> impl Strategy<Value = Snapshot> {
        let contact = (-1..4i32, -3000..3000i32, -3000..3000i32).prop_map(|(id, x, y)| Contact { id, x, y });
        (-1..12i32, proptest::collection::vec(contact, slots))
            .prop_map(|(slot, contacts)| Snapshot { slot, contacts })
    }

    proptest! {
        /// Whatever a device sends, the output is a well-formed touch: down, moves to new
        /// pixels, up, again; every point on the screen; times as fed.
        #[test]
        fn any_event_stream_decodes_to_well_formed_touches(
            single in any::<bool>(),
            events in proptest::collection::vec(event(), 0..200),
            states in proptest::collection::vec(snapshot(4), 1..4),
            rotate in proptest::sample::select(Rotation::ALL.to_vec()),
        ) {
            let protocol = if single {
                Protocol::SingleTouch { button: KeyCode::BTN_TOUCH }
            } else {
                Protocol::MultiTouch { slots: 4 }
            };
            let axes = DeviceAxes {
                protocol,
                x: AbsRange { min: -1000, max: 2000 },
                y: AbsRange { min: 5, max: 900 },
            };
            let map = Mapping::new("p", axes.x, axes.y, (37, 23), rotate).unwrap();
            let mut d = Decoder::new(axes, map, &states[0]);
            let mut out = Vec::new();
            for (i, e) in events.iter().enumerate() {
                if d.feed(e, i as u64, &mut out) == Feed::Resync {
                    d.resync(&states[i % states.len()], i as u64, &mut out);
                }
            }
            let mut down: Option<(i32, i32)> = None;
            let mut t = 0;
            for e in &out {
                prop_assert!((0..37).contains(&e.x) && (0..23).contains(&e.y), "{e:?}");
                prop_assert!(e.t_ms >= t);
                t = e.t_ms;
                match (e.kind, down) {
                    (TouchKind::Down, None) => down = Some((e.x, e.y)),
                    (TouchKind::Move, Some(p)) => {
                        prop_assert_ne!(p, (e.x, e.y));
                        down = Some((e.x, e.y));
                    }
                    (TouchKind::Up, Some(_)) => down = None,
                    _ => prop_assert!(false, "{:?} out of order in {out:?}", e.kind),
                }
            }
        }
    }
}
