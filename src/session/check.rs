//! `aperture check`: what is wrong with a session, one [`Problem`] a line; and `--repair`,
//! which salvages it.
//!
//! [`check`] goes further than the loader: every image is decoded whole
//! ([`crate::raster::io::verify`]), not only its header read, and `frames/` is searched for
//! frame files the index does not list. It only reads, and reads the way the loader does
//! (bounded, regular files only, paths kept inside the folder), holding a shared lock on the
//! folder so that no writer starts meanwhile, and refusing a folder a writer holds.
//!
//! [`repair`] takes the folder's lock as a writer does ([`super::SessionWriter`]: `flock`,
//! exclusive), so it never races a capture, then writes a new `session.json` from what is
//! whole: the detail (without it there is no session, and nothing is changed), every listed
//! frame that decodes whole at the frames' size, in the index's order, then the frame files
//! the index did not list, in name order. Each keeps what the old index says of it, as far as
//! that is readable ([`super::salvage`]), as do the mode and the device facts. The repaired
//! session is marked complete: the user asked for what is left. Frame files are never
//! rewritten or removed: one left out stays on disk, unlisted. The old index is kept first,
//! byte for byte, as `session.json.bad` (or `.bad.1` ..., never over an earlier one), then the
//! new one replaces it atomically, so a crash at any point leaves the old index or the new.
//!
//! The frames' size is the one most of them have (the earliest on a tie): a frame the user
//! replaced by another picture should not make every other frame wrong. A frame file beside a
//! listed one with the same number (`0003.ppm` beside `0003.png`: what an interrupted
//! [`super::compact`] leaves) is the same frame: it is never listed twice, and stands in for
//! the listed one only when that one is not whole.

use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs::File;
use std::path::{Path, PathBuf};

use super::salvage::{salvage, Salvaged};
use super::writer::{self, Lock};
use super::{format, Checker, DetailEntry, FrameEntry, Mode, Session, SessionError, SessionFile, FORMAT_NAME, INDEX, MAX_INDEX, VERSION};
use crate::fsio::{self, FsError};
use crate::raster::{io as rio, RasterError};

/// What is wrong with one file of a session.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Fault {
    /// The file does not exist.
    #[error("missing")]
    Missing,
    /// A folder, a FIFO or a device where an image should be.
    #[error("is {0}, not an image file")]
    NotAFile(&'static str),
    /// The path is not a plain relative one: absolute, through `..`, or from `./`.
    #[error("is not a plain path inside the session folder (absolute, through .., or from ./)")]
    Escapes,
    /// The file cannot be looked at (a folder on its path denies access).
    #[error("cannot be read: {0}")]
    Unreadable(#[source] std::io::Error),
    /// The file does not decode to its end: cut short, or not an image.
    #[error("does not decode whole: {}", decoder_said(.0))]
    Damaged(#[source] RasterError),
    /// The image has another size than the one the session needs.
    #[error("is {}x{}, {why} {}x{}", .found.0, .found.1, .want.0, .want.1)]
    Size {
        /// Width and height found.
        found: (usize, usize),
        /// Width and height expected.
        want: (usize, usize),
        /// Where the expectation comes from (`session.json says`).
        why: &'static str,
    },
    /// The index lists the file a second time.
    #[error("is listed again (it is frame {first})")]
    Twice {
        /// The frame (1-based) that lists it first.
        first: usize,
    },
    /// A frame file in `frames/` that the index does not list.
    #[error("is a frame file session.json does not list{}{}", .same_as.as_ref().map_or(String::new(), |f| format!(" ({f} is listed: the same frame)")), .damage.as_ref().map_or(String::new(), |d| format!(", and {d}")))]
    Unlisted {
        /// The listed file with the same frame number, if any.
        same_as: Option<String>,
        /// Why the file cannot be used either, when it cannot.
        damage: Option<Box<Fault>>,
    },
    /// Any other error of the loader's checks.
    #[error(transparent)]
    Other(Box<SessionError>),
}

/// What the decoder said, without the path the line already names.
fn decoder_said(e: &RasterError) -> String {
    match e {
        RasterError::Decode { source, .. } => crate::raster::decoder_said(source),
        RasterError::CutShort { end, .. } => format!("the file ends before {end} (cut short)"),
        other => other.to_string(),
    }
}

impl From<SessionError> for Fault {
    /// The loader's error about one entry's file, as what is wrong with the file.
    fn from(e: SessionError) -> Fault {
        match e {
            SessionError::Missing { .. } => Fault::Missing,
            SessionError::NotAFile { kind, .. } => Fault::NotAFile(kind),
            SessionError::PathEscapes { .. } => Fault::Escapes,
            SessionError::Unreadable { source, .. } | SessionError::Io { source, .. } => Fault::Unreadable(source),
            SessionError::BadImage { source, .. } => Fault::image(source),
            other => Fault::Other(Box::new(other)),
        }
    }
}

impl Fault {
    /// An image that does not decode, or that cannot be opened or read at all (permission,
    /// an I/O error): that is no damage, and a repair must not leave it out.
    fn image(e: RasterError) -> Fault {
        match e {
            RasterError::File(FsError::Io { source, .. }) | RasterError::Io { source, .. } => Fault::Unreadable(source),
            other => Fault::Damaged(other),
        }
    }
}

/// One thing wrong with a session: one line of `aperture check`, which names the file.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Problem {
    /// The folder has no `session.json`.
    #[error("{path}: missing (the session's index of its frames)")]
    NoIndex {
        /// The index file.
        path: PathBuf,
    },
    /// `session.json` cannot be read or parsed, or is not a session this build reads: what
    /// the loader says of it.
    #[error(transparent)]
    Index(SessionError),
    /// A file the index names (the detail, a frame), or a frame file it does not name.
    #[error("{path}{}: {fault}", .entry.as_ref().map_or(String::new(), |e| format!(" ({e})")))]
    File {
        /// The file.
        path: PathBuf,
        /// Its entry in the index (`detail`, `frame 3`), if it has one.
        entry: Option<String>,
        /// What is wrong with it.
        fault: Fault,
    },
    /// The index says the session's capture or import stopped before the end.
    #[error("{path}: marked incomplete: its capture or import stopped after {frames} frames")]
    Incomplete {
        /// The index file.
        path: PathBuf,
        /// Frames it lists.
        frames: usize,
    },
}

/// What [`check`] found, and what a repair would keep.
#[derive(Debug)]
pub struct Report {
    dir: PathBuf,
    problems: Vec<Problem>,
    /// The index's bytes, when it could be read.
    old: Option<Vec<u8>>,
    /// The index, when it parses as a whole.
    parsed: Option<SessionFile>,
    salvaged: Salvaged,
    /// The detail that decodes whole: its file, actual size and source.
    detail: Option<DetailEntry>,
    /// The frames that decode whole at the frames' size, in the repaired order.
    kept: Vec<FrameEntry>,
    frame_size: Option<(usize, usize)>,
    /// Problems (indices) of the frame files left out.
    left_out: Vec<usize>,
    /// Frame files the index does not list that a repair lists.
    added: Vec<String>,
}

impl Report {
    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Every problem found, in the order: index, detail, listed frames, unlisted frames,
    /// completeness.
    pub fn problems(&self) -> &[Problem] {
        &self.problems
    }

    /// The problems as lines for the user, one a problem, but with more than three whole
    /// frame files the index does not list said in one line: an index lost whole would
    /// otherwise be a line a frame.
    pub fn lines(&self) -> Vec<String> {
        fn plain(p: &Problem) -> Option<&Path> {
            match p {
                Problem::File { path, fault: Fault::Unlisted { same_as: None, damage: None }, .. } => Some(path),
                _ => None,
            }
        }
        let unlisted: Vec<&Path> = self.problems.iter().filter_map(plain).collect();
        let Some(line) = in_one_line(&unlisted, "whole frame files session.json does not list") else {
            return self.problems.iter().map(ToString::to_string).collect();
        };
        let mut line = Some(line);
        self.problems.iter().filter_map(|p| if plain(p).is_some() { line.take() } else { Some(p.to_string()) }).collect()
    }

    /// True when nothing is wrong.
    pub fn is_ok(&self) -> bool {
        self.problems.is_empty()
    }

    /// Frames that decode whole at the frames' size (all of them when the session is ok).
    pub fn whole_frames(&self) -> usize {
        self.kept.len()
    }

    /// The frames' size (the one most frames have), if any frame has a readable header.
    pub fn frame_size(&self) -> Option<(usize, usize)> {
        self.frame_size
    }

    /// The detail's size, when it decodes whole.
    pub fn detail_size(&self) -> Option<(usize, usize)> {
        self.detail.as_ref().map(|d| (d.width, d.height))
    }
}

/// What [`repair`] did.
#[derive(Debug)]
pub struct Repaired {
    /// The session as it is now.
    pub session: Session,
    /// Whether `session.json` was rewritten (not when it already listed what is whole).
    pub changed: bool,
    /// Where the old index was kept, when there was one and it was replaced.
    pub kept_as: Option<PathBuf>,
    /// The problems of the frame files left out of the index (still on disk).
    pub left_out: Vec<Problem>,
    /// Frame files the old index did not list, listed now.
    pub added: Vec<String>,
    /// The old index's mode could not be read, and `import` was recorded.
    pub mode_unknown: bool,
}

/// Checks the session in `dir` (or at `dir` = its `session.json`) and changes nothing. An
/// error, not a report, when `dir` is missing, is not a session folder, or a writer holds it.
pub fn check(dir: &Path) -> Result<Report, SessionError> {
    examine(dir, Lock::Shared).map(|(report, _lock)| report)
}

/// More than three files said in one line, `FOLDER: N WHAT, from FIRST to LAST` (the first's
/// folder); `None` for three or fewer.
pub fn in_one_line(files: &[&Path], what: &str) -> Option<String> {
    let name = |p: &Path| p.file_name().unwrap_or_default().to_string_lossy().into_owned();
    match files {
        [first, .., last] if files.len() > 3 => Some(format!("{}: {} {what}, from {} to {}", fsio::parent_of(first).display(), files.len(), name(first), name(last))),
        _ => None,
    }
}

/// Most `session.json.bad.N` names tried before a repair gives up.
const MAX_BAD: usize = 1000;

/// Salvages the session in `dir` (module docs). Fails, changing nothing, where [`check`]
/// fails, when the detail does not decode whole, when no frame does, when the index is
/// there but cannot be read to keep it (a FIFO, too large), or when it is a newer version's.
pub fn repair(dir: &Path) -> Result<Repaired, SessionError> {
    let (report, _lock) = examine(dir, Lock::Exclusive)?;
    let dir = report.dir.clone();
    if report.is_ok() {
        return Ok(Repaired { session: Session::load(&dir)?, changed: false, kept_as: None, left_out: Vec::new(), added: Vec::new(), mode_unknown: false });
    }
    let Some(meta) = report.rebuilt() else { return Err(report.refusal()) };
    let changed = report.parsed.as_ref() != Some(&meta);
    let kept_as = match &report.old {
        Some(bytes) if changed => Some(keep_old_index(&dir, bytes)?),
        _ => None,
    };
    if changed {
        writer::write_index(&dir, &meta)?;
    }
    let mode_unknown = report.salvaged.mode.is_none();
    let mut problems: Vec<Option<Problem>> = report.problems.into_iter().map(Some).collect();
    let left_out = report.left_out.iter().filter_map(|&i| problems[i].take()).collect();
    Ok(Repaired { session: Session::load(&dir)?, changed, kept_as, left_out, added: report.added, mode_unknown })
}

impl Problem {
    /// The file that cannot be read (listed or not), and why.
    fn unreadable_file(&self) -> Option<(&Path, &std::io::Error)> {
        let (path, fault) = match self {
            Problem::File { path, fault: Fault::Unlisted { damage: Some(d), .. }, .. } => (path, &**d),
            Problem::File { path, fault, .. } => (path, fault),
            _ => return None,
        };
        match fault {
            Fault::Unreadable(e) => Some((path, e)),
            _ => None,
        }
    }
}

impl Report {
    /// What [`repair`] would do: `Some(true)` rewrite `session.json`, `Some(false)` leave it
    /// (what is wrong is in files it does not list, which a repair leaves alone), `None`
    /// refuse (no whole detail or frame, an index it cannot keep or a newer version's).
    pub fn would_repair(&self) -> Option<bool> {
        if self.is_ok() {
            return Some(false);
        }
        self.rebuilt().map(|meta| self.parsed.as_ref() != Some(&meta))
    }

    /// The index a repair writes, or `None` when it refuses ([`Report::refusal`] says why).
    fn rebuilt(&self) -> Option<SessionFile> {
        let newer = self.salvaged.version.is_some_and(|v| v > VERSION as u64);
        let unreadable = self.problems.iter().any(|p| matches!(p, Problem::Index(SessionError::File(_))) || p.unreadable_file().is_some());
        if newer || unreadable || self.kept.is_empty() || self.reshaped_detail().is_some() {
            return None;
        }
        Some(SessionFile {
            format: FORMAT_NAME.to_owned(),
            version: VERSION,
            mode: self.salvaged.mode.unwrap_or(Mode::Import),
            device: self.salvaged.device.clone().unwrap_or_default(),
            detail: self.detail.clone()?,
            frames: self.kept.clone(),
            complete: true,
        })
    }

    /// The detail's problem when it is of another shape (aspect ratio, beyond rounding) than
    /// `session.json` says.
    fn reshaped_detail(&self) -> Option<&Problem> {
        self.problems.iter().find(|p| match p {
            Problem::File { entry: Some(e), fault: Fault::Size { found, want, .. }, .. } => e == "detail" && !super::same_shape(*found, *want),
            _ => false,
        })
    }

    /// Why a repair refuses, in the order a user fixes it: a newer version's index, an index
    /// that cannot be read to keep it, no whole detail, a detail of another shape, no whole
    /// frame.
    fn refusal(self) -> SessionError {
        let index = self.dir.join(INDEX);
        if let Some(v) = self.salvaged.version.filter(|&v| v > VERSION as u64) {
            return SessionError::Version { path: index, found: v.to_string() };
        }
        let mut detail_problem = None;
        let reshaped = self.reshaped_detail().is_some();
        if let Some((path, e)) = self.problems.iter().find_map(Problem::unreadable_file) {
            // The same OS error (an io::Error cannot be cloned).
            let source = e.raw_os_error().map_or_else(|| std::io::Error::new(e.kind(), e.to_string()), std::io::Error::from_raw_os_error);
            return SessionError::RepairUnreadable { path: path.to_owned(), source };
        }
        for p in self.problems {
            match p {
                Problem::Index(e @ SessionError::File(_)) => return e,
                Problem::File { entry: Some(ref e), .. } if e == "detail" && detail_problem.is_none() => detail_problem = Some(Box::new(p)),
                _ => {}
            }
        }
        if self.detail.is_none() {
            return SessionError::NoDetail { path: self.dir, problem: detail_problem };
        }
        if let Some(problem) = detail_problem.filter(|_| reshaped) {
            return SessionError::DetailReshaped { problem };
        }
        SessionError::NothingToSalvage { path: self.dir }
    }
}

/// Writes the old index's bytes to the first free `session.json.bad`, `session.json.bad.1`, ...
fn keep_old_index(dir: &Path, bytes: &[u8]) -> Result<PathBuf, SessionError> {
    for k in 0..MAX_BAD {
        let path = dir.join(if k == 0 { format!("{INDEX}.bad") } else { format!("{INDEX}.bad.{k}") });
        match fsio::write_new(&path, bytes) {
            Ok(()) => return Ok(path),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(source) => return Err(SessionError::Io { path, source }),
        }
    }
    Err(SessionError::Io { path: dir.join(format!("{INDEX}.bad.{MAX_BAD}")), source: std::io::Error::from(std::io::ErrorKind::AlreadyExists) })
}

/// An image header's width and height, or what is wrong with the file.
type Header = Result<(usize, usize), Fault>;

/// A frame file to look at: listed (with its entry) or found in `frames/`.
struct Candidate {
    /// `frame N` for a listed one.
    entry: Option<String>,
    /// What the index says of it (`file` set).
    meta: FrameEntry,
    /// Its header's size, or what is wrong with it.
    header: Header,
}

/// The frame file's place ([`FrameKey`]; `frames/0003` for `frames/0003.png`), for a writer's frame name.
fn frame_key(file: &str) -> Option<FrameKey> {
    let p: PathBuf = Path::new(file).components().collect();
    let name = p.file_name()?.to_str()?;
    (p.parent() == Some(Path::new("frames")) && writer::is_frame_name(name)).then(|| (name.len(), p.with_extension("")))
}

/// A frame file's place: its name's length, then the name without its extension, so that
/// frames past 9999 (`10000.png`) come after 9999 as they were taken.
type FrameKey = (usize, PathBuf);

/// Frame files in `frames/` by frame number, PNG before PPM (a listed file included).
fn frame_files(dir: &Path) -> BTreeMap<FrameKey, Vec<String>> {
    let mut found: BTreeMap<FrameKey, Vec<String>> = BTreeMap::new();
    // A frames/ that cannot be read shows as the listed frames' own faults.
    let Ok(entries) = std::fs::read_dir(dir.join("frames")) else { return found };
    for e in entries.flatten() {
        let Some(name) = e.file_name().to_str().map(str::to_owned) else { continue };
        let file = format!("frames/{name}");
        if let Some(key) = frame_key(&file) {
            found.entry(key).or_default().push(file);
        }
    }
    for files in found.values_mut() {
        files.sort(); // .png before .ppm
    }
    found
}

/// The detail image's names: the listed one, or either as its stand-in.
pub(super) const DETAIL_NAMES: [&str; 2] = ["detail.png", "detail.ppm"];

/// Whether `dir` holds a session's files: a `session.json` (of any kind), and a detail image
/// beside a frame file in `frames/` (what is left of a session that lost its index).
fn holds_session_files(dir: &Path) -> (bool, bool) {
    let index = std::fs::symlink_metadata(dir.join(INDEX)).is_ok();
    let detail = DETAIL_NAMES.iter().any(|n| std::fs::symlink_metadata(dir.join(n)).is_ok());
    (index, detail && !frame_files(dir).is_empty())
}

/// Looks at every file of the session in `dir`, holding the folder's lock as `how` says.
fn examine(dir: &Path, how: Lock) -> Result<(Report, File), SessionError> {
    let dir = super::folder_of(dir);
    let folder = writer::open_folder(&dir)?;
    let (has_index, has_images) = holds_session_files(&dir);
    if !has_index && !has_images {
        return Err(SessionError::NotASessionFolder { path: dir });
    }
    writer::lock_folder(&dir, &folder, how)?;
    let index = dir.join(INDEX);
    let mut problems = Vec::new();
    let old = match fsio::read_bounded(&index, MAX_INDEX, "a session index") {
        Ok(bytes) => Some(bytes),
        Err(FsError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
            problems.push(Problem::NoIndex { path: index.clone() });
            None
        }
        Err(e) => {
            problems.push(Problem::Index(e.into()));
            None
        }
    };
    let parsed = match old.as_deref().map(|b| format::parse(b, &index)) {
        Some(Ok(meta)) => Some(meta),
        Some(Err(e @ SessionError::NotASession { .. })) if !has_images => return Err(e),
        Some(Err(e)) => {
            problems.push(Problem::Index(e));
            None
        }
        None => None,
    };
    if parsed.as_ref().is_some_and(|m| m.frames.is_empty()) {
        problems.push(Problem::Index(SessionError::NoFrames { path: index.clone(), complete: parsed.as_ref().is_some_and(|m| m.complete) }));
    }
    let salvaged = old.as_deref().map(salvage).unwrap_or_default();
    let check = Checker { dir: &dir, index: index.clone() };
    let file_problem = |entry: Option<&str>, file: &str, fault: Fault| Problem::File { path: dir.join(file), entry: entry.map(str::to_owned), fault };

    // The detail: the listed file, else (or when it is not whole) detail.png or detail.ppm.
    let mut names: Vec<String> = salvaged.detail_file.iter().cloned().collect();
    for n in DETAIL_NAMES {
        if !names.iter().any(|f| f == n) && std::fs::symlink_metadata(dir.join(n)).is_ok() {
            names.push(n.to_owned());
        }
    }
    if names.is_empty() {
        names.push("detail.png".to_owned());
    }
    let mut detail = None;
    for (k, file) in names.iter().enumerate() {
        match whole(&check, "detail", file) {
            Ok(size) => {
                if let Some(want) = salvaged.detail_size.filter(|&w| w != size && k == 0) {
                    problems.push(file_problem(Some("detail"), file, Fault::Size { found: size, want, why: "session.json says" }));
                }
                detail = Some(DetailEntry { file: file.clone(), width: size.0, height: size.1, source: salvaged.detail_source.clone(), turned: salvaged.detail_turned.clone() });
                break;
            }
            Err(fault) if k == 0 => problems.push(file_problem(Some("detail"), file, fault)),
            Err(_) => {}
        }
    }

    // Frames: the listed ones, then the files in frames/ nobody lists.
    let mut on_disk = frame_files(&dir);
    let all_listed: HashSet<PathBuf> = salvaged.frames.iter().map(|(_, f)| super::listed_as(&f.file)).collect();
    let mut listed: HashMap<PathBuf, usize> = HashMap::new();
    let mut candidates: Vec<Candidate> = Vec::new();
    // Per listed candidate, the other files with its frame number (its stand-ins).
    let mut stand_ins: Vec<Vec<String>> = Vec::new();
    for (i, f) in &salvaged.frames {
        let entry = format!("frame {}", i + 1);
        let key = super::listed_as(&f.file);
        if let Some(&first) = listed.get(&key) {
            problems.push(file_problem(Some(&entry), &f.file, Fault::Twice { first }));
            continue;
        }
        listed.insert(key, i + 1);
        let others = frame_key(&f.file).and_then(|k| on_disk.remove(&k)).unwrap_or_default();
        stand_ins.push(others.into_iter().filter(|o| !all_listed.contains(&super::listed_as(o))).collect());
        candidates.push(Candidate { header: check.image(&entry, &f.file).map_err(Fault::from), entry: Some(entry), meta: f.clone() });
    }
    let header = |file: &str| check.image("frame", file).map_err(Fault::from);
    let unlisted: Vec<Vec<(String, Header)>> = on_disk
        .into_values()
        .map(|files| {
            files
                .into_iter()
                .map(|f| {
                    let h = header(&f);
                    (f, h)
                })
                .collect()
        })
        .collect();
    // Each frame votes once: a listed file, or the first file of an unlisted frame number.
    let frame_size = most_common(candidates.iter().map(|c| &c.header).chain(unlisted.iter().filter_map(|files| files.first().map(|(_, h)| h))));

    let mut kept = Vec::new();
    let mut left_out = Vec::new();
    let mut added = Vec::new();
    // A frame file whose header was read: the frames' size, then every pixel.
    let try_frame = |header: Header, file: &str| -> Result<(), Fault> {
        let found = header?;
        match frame_size {
            Some(want) if found != want => Err(Fault::Size { found, want, why: "the other frames are" }),
            _ => rio::verify(&dir.join(file)).map(|_| ()).map_err(Fault::image),
        }
    };
    for (c, others) in candidates.into_iter().zip(stand_ins) {
        let file = c.meta.file.clone();
        let listed_ok = try_frame(c.header, &file);
        let listed_whole = listed_ok.is_ok();
        if let Err(fault) = listed_ok {
            left_out.push(problems.len());
            problems.push(file_problem(c.entry.as_deref(), &file, fault));
        }
        let mut taken = listed_whole;
        for other in others {
            // The same frame under its other name: a stand-in only when the listed one is not whole.
            let damage = if taken { None } else { try_frame(header(&other), &other).err() };
            if !taken && damage.is_none() {
                taken = true;
                added.push(other.clone());
                kept.push(FrameEntry { file: other.clone(), ..c.meta.clone() });
            } else {
                left_out.push(problems.len());
            }
            problems.push(file_problem(None, &other, Fault::Unlisted { same_as: Some(file.clone()), damage: damage.map(Box::new) }));
        }
        if listed_whole {
            kept.push(c.meta);
        }
    }
    for files in unlisted {
        let mut taken = false;
        for (file, header) in files {
            let damage = if taken { None } else { try_frame(header, &file).err() };
            if !taken && damage.is_none() {
                taken = true;
                added.push(file.clone());
                kept.push(FrameEntry { file: file.clone(), ..Default::default() });
            } else {
                left_out.push(problems.len());
            }
            problems.push(file_problem(None, &file, Fault::Unlisted { same_as: None, damage: damage.map(Box::new) }));
        }
    }
    if salvaged.complete == Some(false) {
        problems.push(Problem::Incomplete { path: index.clone(), frames: salvaged.frames.len() });
    }
    if problems.is_empty() {
        // Everything the loader checks has passed; it must agree.
        if let Err(e) = Session::load(&dir) {
            problems.push(Problem::Index(e));
        }
    }
    let report = Report { dir, problems, old, parsed, salvaged, detail, kept, frame_size, left_out, added };
    Ok((report, folder))
}

/// The image file `file` of the session, checked as the loader does, then decoded whole:
/// its size, or what is wrong with it.
fn whole(check: &Checker<'_>, entry: &str, file: &str) -> Result<(usize, usize), Fault> {
    check.image(entry, file)?;
    rio::verify(&check.dir.join(file)).map_err(Fault::image)
}

/// The size most of `headers` have; the earliest on a tie.
fn most_common<'a>(headers: impl Iterator<Item = &'a Header>) -> Option<(usize, usize)> {
    let mut counts: Vec<((usize, usize), usize)> = Vec::new();
    for size in headers.filter_map(|h| h.as_ref().ok()) {
        match counts.iter_mut().find(|(s, _)| s == size) {
            Some((_, n)) => *n += 1,
            None => counts.push((*size, 1)),
        }
    }
    // max_by_key keeps the last of equal maxima: search from the end for the earliest.
    counts.into_iter().rev().max_by_key(|&(_, n)| n).map(|(s, _)| s)
}
