//! Touch input in screen pixels. The capture loop reads events through [`Touch`]; every event
//! it uses is logged to `SESSION/touch.log` (`<t_ms> <down|move|up> <x> <y>`, one a line),
//! which `--touch replay:FILE` reads back, so a replayed capture is deterministic.

/// What a touch event says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TouchKind {
    /// A finger landed.
    Down,
    /// The finger moved while down.
    Move,
    /// The finger lifted.
    Up,
}

/// One touch event, in screen pixels after rotation, on the capture's clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TouchEvent {
    /// Milliseconds since the capture started.
    pub t_ms: u64,
    /// Down, move or up.
    pub kind: TouchKind,
    /// Screen column (0 = left).
    pub x: i32,
    /// Screen row (0 = top).
    pub y: i32,
}

/// A source of touch events: a real touchscreen, a replayed log, or none.
pub trait Touch {
    /// Every event up to `now_ms` on the capture clock, without blocking. A live device
    /// returns what it has pending (stamped as it is read); a replayed log returns the logged
    /// events with `t_ms <= now_ms`.
    fn poll(&mut self, now_ms: u64) -> Result<Vec<TouchEvent>, TouchError>;
    /// The next event, waiting at most `timeout_ms` for a live device. A replayed log returns
    /// its next event at once, whatever its time (its `t_ms` advances the clock); `None` when
    /// the wait timed out or the log ended.
    fn wait(&mut self, timeout_ms: u64) -> Result<Option<TouchEvent>, TouchError>;
}

/// Errors of touch input.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TouchError {}
