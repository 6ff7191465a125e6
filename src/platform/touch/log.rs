//! `touch.log`: every touch event a capture used, one a line, `<t_ms> <down|move|up> <x> <y>`
//! in screen pixels after rotation. [`TouchLog`] writes it as the capture goes (one write a
//! line, so a crash loses at most the line being written; fsync at the end); [`ReplayTouch`]
//! plays it back on the same clock for `--touch replay:FILE`.
//!
//! Reading is strict, since a replay must mean what the capture saw: each line has exactly
//! four fields, times never go back, and points lie on the screen the replay draws on.
//! Only regular files up to [`MAX_LOG_BYTES`] are read (a FIFO or a device would block or
//! never end).

use std::collections::VecDeque;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use super::{Touch, TouchError, TouchEvent, TouchKind};
use crate::fsio;

/// The largest touch log read: 16 MiB, over half a million lines, hours of touching.
pub const MAX_LOG_BYTES: u64 = 16 << 20;

/// Writes a capture's `touch.log`.
#[derive(Debug)]
pub struct TouchLog {
    file: File,
    path: PathBuf,
}

impl TouchLog {
    /// Starts the log at `path`, empty (a log left there before is replaced).
    ///
    /// # Errors
    /// [`TouchError::LogWrite`] when the file cannot be created.
    pub fn create(path: &Path) -> Result<TouchLog, TouchError> {
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .open(path)
            .map_err(|source| TouchError::LogWrite { path: path.to_owned(), source })?;
        Ok(TouchLog { file, path: path.to_owned() })
    }

    /// Appends one event as one line, in one write: it is in the kernel's hands when this
    /// returns, so a crash of the program loses nothing written (a power cut may lose what
    /// [`TouchLog::finish`] has not synced).
    ///
    /// # Errors
    /// [`TouchError::LogWrite`] (disk full, for one).
    pub fn append(&mut self, e: &TouchEvent) -> Result<(), TouchError> {
        let line = format!("{} {} {} {}\n", e.t_ms, e.kind, e.x, e.y);
        self.file
            .write_all(line.as_bytes())
            .map_err(|source| TouchError::LogWrite { path: self.path.clone(), source })
    }

    /// Syncs the log and its folder entry to the disk.
    ///
    /// # Errors
    /// [`TouchError::LogWrite`] when the sync fails.
    pub fn finish(self) -> Result<(), TouchError> {
        let err = |source| TouchError::LogWrite { path: self.path.clone(), source };
        self.file.sync_all().map_err(err)?;
        let dir = self.path.parent().filter(|p| !p.as_os_str().is_empty());
        fsio::sync_dir(dir.unwrap_or(Path::new("."))).map_err(err)
    }

    /// Where the log is written.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// What is wrong with one line of a touch log.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum LogFault {
    /// The line is not UTF-8 text.
    NotText,
    /// Not four fields.
    Fields {
        /// How many there were.
        found: usize,
    },
    /// The time is not a whole number of milliseconds.
    Time {
        /// The field.
        text: String,
    },
    /// The kind is not `down`, `move` or `up`.
    Kind {
        /// The field.
        text: String,
    },
    /// A coordinate is not a whole number.
    Coord {
        /// The field.
        text: String,
    },
    /// The time is before the previous line's.
    Backwards {
        /// This line's time.
        t_ms: u64,
        /// The previous line's.
        prev_ms: u64,
    },
    /// The point is off the screen.
    Outside {
        /// Column.
        x: i32,
        /// Row.
        y: i32,
        /// Screen width.
        width: usize,
        /// Screen height.
        height: usize,
    },
}

/// Digits alone, after a `+` (or a `-`, when `signed`): a whole number, whatever its size.
fn whole(text: &str, signed: bool) -> bool {
    let digits = text.strip_prefix('+').or_else(|| text.strip_prefix('-').filter(|_| signed)).unwrap_or(text);
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
}

impl fmt::Display for LogFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            LogFault::NotText => write!(f, "not UTF-8 text"),
            LogFault::Fields { found } => {
                write!(f, "expected 4 fields `<t_ms> <down|move|up> <x> <y>`, found {found}")
            }
            LogFault::Time { text } if whole(text, false) => write!(f, "time `{text}` is past the largest a log holds ({} ms)", u64::MAX),
            LogFault::Time { text } => {
                write!(f, "time `{text}` is not a whole number of milliseconds")
            }
            LogFault::Kind { text } => write!(f, "kind `{text}` is not down, move or up"),
            LogFault::Coord { text } if whole(text, true) => write!(f, "coordinate `{text}` is past any screen's ({} to {})", i32::MIN, i32::MAX),
            LogFault::Coord { text } => write!(f, "coordinate `{text}` is not a whole number"),
            LogFault::Backwards { t_ms, prev_ms } => {
                write!(f, "time {t_ms} is before the previous line's {prev_ms}")
            }
            LogFault::Outside { x, y, width, height } => {
                write!(f, "point ({x}, {y}) is off the {width}x{height} screen")
            }
        }
    }
}

/// Parses a touch log's `bytes` (read from `path`, which errors name) for a screen of
/// `screen` (width, height) pixels.
///
/// # Errors
/// [`TouchError::BadLog`] naming the first bad line.
pub fn parse_log(
    path: &Path,
    bytes: &[u8],
    screen: (usize, usize),
) -> Result<Vec<TouchEvent>, TouchError> {
    let mut events = Vec::new();
    // A final newline ends the last line; it does not start another.
    let body = bytes.strip_suffix(b"\n").unwrap_or(bytes);
    if body.is_empty() {
        return Ok(events);
    }
    let mut prev_ms = 0;
    for (i, raw) in body.split(|&b| b == b'\n').enumerate() {
        let bad = |fault| TouchError::BadLog { path: path.to_owned(), line: i + 1, fault };
        let e = parse_line(raw, screen).map_err(bad)?;
        if e.t_ms < prev_ms {
            return Err(bad(LogFault::Backwards { t_ms: e.t_ms, prev_ms }));
        }
        prev_ms = e.t_ms;
        events.push(e);
    }
    Ok(events)
}

fn parse_line(raw: &[u8], (width, height): (usize, usize)) -> Result<TouchEvent, LogFault> {
    let text = std::str::from_utf8(raw).map_err(|_| LogFault::NotText)?;
    let fields: Vec<&str> = text.split_ascii_whitespace().collect();
    let [t, kind, x, y] = fields[..] else {
        return Err(LogFault::Fields { found: fields.len() });
    };
    let t_ms = t.parse().map_err(|_| LogFault::Time { text: t.to_owned() })?;
    let kind = match kind {
        "down" => TouchKind::Down,
        "move" => TouchKind::Move,
        "up" => TouchKind::Up,
        _ => return Err(LogFault::Kind { text: kind.to_owned() }),
    };
    let coord = |s: &str| s.parse::<i32>().map_err(|_| LogFault::Coord { text: s.to_owned() });
    let (x, y) = (coord(x)?, coord(y)?);
    let on = |v: i32, n: usize| usize::try_from(v).is_ok_and(|v| v < n);
    if !(on(x, width) && on(y, height)) {
        return Err(LogFault::Outside { x, y, width, height });
    }
    Ok(TouchEvent { t_ms, kind, x, y })
}

/// Reads and parses the touch log at `path` for a screen of `screen` pixels.
///
/// # Errors
/// Not a regular file, larger than [`MAX_LOG_BYTES`], unreadable, or a bad line.
pub fn read_log(path: &Path, screen: (usize, usize)) -> Result<Vec<TouchEvent>, TouchError> {
    let read_err = |source| TouchError::LogRead { path: path.to_owned(), source };
    // Checked before opening: opening a FIFO for reading blocks until a writer comes.
    if !fs::metadata(path).map_err(read_err)?.is_file() {
        return Err(TouchError::LogNotFile { path: path.to_owned() });
    }
    let mut bytes = Vec::new();
    // One byte past the limit tells a file at the limit from a larger one (or one growing).
    File::open(path)
        .and_then(|f| f.take(MAX_LOG_BYTES + 1).read_to_end(&mut bytes))
        .map_err(read_err)?;
    if bytes.len() as u64 > MAX_LOG_BYTES {
        return Err(TouchError::LogTooBig { path: path.to_owned(), max: MAX_LOG_BYTES });
    }
    parse_log(path, &bytes, screen)
}

/// A touch log played back: the logged events on their logged clock.
#[derive(Debug, Clone)]
pub struct ReplayTouch {
    events: VecDeque<TouchEvent>,
    path: PathBuf,
    total: usize,
}

impl ReplayTouch {
    /// Replays the log at `path`, whose points must lie on `screen`.
    ///
    /// # Errors
    /// As [`read_log`].
    pub fn open(path: &Path, screen: (usize, usize)) -> Result<ReplayTouch, TouchError> {
        let events = read_log(path, screen)?;
        Ok(ReplayTouch { total: events.len(), events: events.into(), path: path.to_owned() })
    }
}

impl Touch for ReplayTouch {
    fn poll(&mut self, now_ms: u64) -> Result<Vec<TouchEvent>, TouchError> {
        let n = self.events.iter().take_while(|e| e.t_ms <= now_ms).count();
        Ok(self.events.drain(..n).collect())
    }

    fn wait(&mut self, _timeout_ms: u64) -> Result<Option<TouchEvent>, TouchError> {
        Ok(self.events.pop_front())
    }

    fn describe(&self) -> String {
        format!("replay of {} ({} events)", self.path.display(), self.total)
    }
}

#[cfg(test)]
mod tests {
    use super::super::{open, Rotation, TouchSpec};
    use super::*;
    use std::time::Instant;

    fn ev(t_ms: u64, kind: TouchKind, x: i32, y: i32) -> TouchEvent {
        TouchEvent { t_ms, kind, x, y }
    }

    fn sample() -> Vec<TouchEvent> {
        vec![
            ev(0, TouchKind::Down, 0, 0),
            ev(16, TouchKind::Move, 799, 479),
            ev(16, TouchKind::Move, 400, 3),
            ev(1_000_000, TouchKind::Up, 400, 3),
        ]
    }

    #[test]
    fn written_events_replay_equal_on_the_same_clock() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("touch.log");
        let mut log = TouchLog::create(&path).unwrap();
        for e in sample() {
            log.append(&e).unwrap();
        }
        log.finish().unwrap();
        assert_eq!(
            fs::read_to_string(&path).unwrap(),
            "0 down 0 0\n16 move 799 479\n16 move 400 3\n1000000 up 400 3\n"
        );
        assert_eq!(read_log(&path, (800, 480)).unwrap(), sample());

        let spec: TouchSpec = format!("replay:{}", path.display()).parse().unwrap();
        // The rotation does not apply: the log is in screen pixels already.
        let mut t = open(&spec, (800, 480), Rotation::R90, Instant::now()).unwrap();
        assert!(t.describe().ends_with("touch.log (4 events)"), "{}", t.describe());
        assert_eq!(t.poll(15).unwrap(), sample()[..1]);
        assert_eq!(t.poll(16).unwrap(), sample()[1..3]);
        // wait gives the next at once, whatever its time; then the end.
        assert_eq!(t.wait(0).unwrap(), Some(sample()[3]));
        assert_eq!(t.wait(1000).unwrap(), None);
        assert_eq!(t.poll(u64::MAX).unwrap(), []);
    }

    #[test]
    fn a_log_is_started_afresh_and_each_event_is_on_disk_at_once() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("touch.log");
        fs::write(&path, "old contents\n").unwrap();
        let mut log = TouchLog::create(&path).unwrap();
        log.append(&sample()[0]).unwrap();
        // Before finish (as after a crash): the line is there.
        assert_eq!(fs::read_to_string(log.path()).unwrap(), "0 down 0 0\n");
    }

    fn bad(text: &[u8]) -> String {
        parse_log(Path::new("S/touch.log"), text, (800, 480)).unwrap_err().to_string()
    }

    #[test]
    fn bad_lines_are_one_line_errors_naming_file_and_line() {
        let cases: [(&[u8], &str); 12] = [
            (b"0 down 1 1\n5 tap 1 1\n", "line 2: kind `tap` is not down, move or up"),
            (b"0 down 1\n", "line 1: expected 4 fields `<t_ms> <down|move|up> <x> <y>`, found 3"),
            (b"0 down 1 1 9\n", "line 1: expected 4 fields `<t_ms> <down|move|up> <x> <y>`, found 5"),
            (b"0 down 1 1\n\n9 up 1 1\n", "line 2: expected 4 fields `<t_ms> <down|move|up> <x> <y>`, found 0"),
            (b"-1 down 1 1\n", "line 1: time `-1` is not a whole number of milliseconds"),
            (b"1.5 down 1 1\n", "line 1: time `1.5` is not a whole number of milliseconds"),
            (b"0 down 1 y\n", "line 1: coordinate `y` is not a whole number"),
            (b"0 down 99999999999 1\n", "line 1: coordinate `99999999999` is past any screen's (-2147483648 to 2147483647)"),
            (b"18446744073709551616 down 1 1\n", "line 1: time `18446744073709551616` is past the largest a log holds (18446744073709551615 ms)"),
            (b"9 down 1 1\n8 up 1 1\n", "line 2: time 8 is before the previous line's 9"),
            (b"0 down 800 0\n", "line 1: point (800, 0) is off the 800x480 screen"),
            (b"0 down 3 -1\n", "line 1: point (3, -1) is off the 800x480 screen"),
        ];
        for (text, want) in cases {
            let got = bad(text);
            assert_eq!(got, format!("touch log S/touch.log {want}"));
            assert!(!got.contains('\n'));
        }
        assert_eq!(bad(b"0 down 1 1\n\xff\xfe\n"), "touch log S/touch.log line 2: not UTF-8 text");
    }

    #[test]
    fn empty_logs_a_last_line_without_newline_and_crlf_are_read() {
        let p = Path::new("l");
        assert_eq!(parse_log(p, b"", (8, 8)).unwrap(), []);
        assert_eq!(parse_log(p, b"\n", (8, 8)).unwrap(), []);
        let one = [ev(3, TouchKind::Up, 7, 7)];
        assert_eq!(parse_log(p, b"3 up 7 7", (8, 8)).unwrap(), one);
        assert_eq!(parse_log(p, b"3 up 7 7\r\n", (8, 8)).unwrap(), one);
        assert_eq!(parse_log(p, b"  3\tup 7   7  \n", (8, 8)).unwrap(), one);
    }

    #[test]
    fn only_regular_files_up_to_the_limit_are_read() {
        let dir = tempfile::tempdir().unwrap();
        let e = read_log(dir.path(), (8, 8)).unwrap_err();
        assert_eq!(e.to_string(), format!("touch log {}: not a regular file", dir.path().display()));
        let missing = dir.path().join("missing.log");
        let e = ReplayTouch::open(&missing, (8, 8)).unwrap_err();
        assert!(matches!(e, TouchError::LogRead { .. }), "{e:?}");
        assert!(e.to_string().starts_with(&format!("touch log {}: ", missing.display())), "{e}");

        let big = dir.path().join("big.log");
        let f = File::create(&big).unwrap();
        f.set_len(MAX_LOG_BYTES + 1).unwrap();
        let e = read_log(&big, (8, 8)).unwrap_err();
        assert_eq!(
            e.to_string(),
            format!("touch log {}: larger than the {MAX_LOG_BYTES} bytes a touch log may have", big.display())
        );
    }

    #[cfg(unix)]
    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo");
        nix::unistd::mkfifo(&fifo, nix::sys::stat::Mode::S_IRWXU).unwrap();
        assert!(matches!(read_log(&fifo, (8, 8)), Err(TouchError::LogNotFile { .. })));
    }
}

#[cfg(test)]
mod proptests {
    use super::*;
    use proptest::prelude::*;

    fn events() -> impl Strategy<Value = Vec<TouchEvent>> {
        let kind = proptest::sample::select(vec![TouchKind::Down, TouchKind::Move, TouchKind::Up]);
        let one = (0..100_000u64, kind, 0..640i32, 0..480i32);
        proptest::collection::vec(one, 0..50).prop_map(|v| {
            let mut t = 0;
            v.into_iter()
                .map(|(dt, kind, x, y)| {
                    t += dt;
                    TouchEvent { t_ms: t, kind, x, y }
                })
                .collect()
        })
    }

    proptest! {
        #[test]
        fn written_logs_parse_back_equal(events in events()) {
            let dir = tempfile::tempdir().unwrap();
            let path = dir.path().join("touch.log");
            let mut log = TouchLog::create(&path).unwrap();
            for e in &events {
                log.append(e).unwrap();
            }
            log.finish().unwrap();
            prop_assert_eq!(read_log(&path, (640, 480)).unwrap(), events);
        }

        /// Arbitrary bytes are a one-line error or events that keep the log's rules, never a
        /// panic.
        #[test]
        fn any_bytes_parse_or_fail_cleanly(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
            match parse_log(Path::new("f"), &bytes, (640, 480)) {
                Ok(events) => {
                    prop_assert!(events.windows(2).all(|w| w[0].t_ms <= w[1].t_ms));
                    prop_assert!(events.iter().all(|e| (0..640).contains(&e.x) && (0..480).contains(&e.y)));
                }
                Err(e) => prop_assert!(!e.to_string().contains('\n'), "{e}"),
            }
        }
    }
}
