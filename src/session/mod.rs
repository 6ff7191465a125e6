//! The on-disk session (DESIGN.md "Session on disk"): `session.json` beside `detail.png` and
//! `frames/NNNN.png`.
//!
//! [`Session::load`] checks everything before any pixel is read: the index is a regular file
//! of at most [`MAX_INDEX`] bytes (a FIFO or `/dev/zero` is refused at once), the JSON, the
//! format name and version, every required field by name, that there are frames, that every
//! path stays inside the session folder, that each file exists and is a regular file, and
//! that the image headers have the sizes the session needs. Errors say which entry and file.
//! [`Session::open`] is the commands' door: an incomplete session (its capture or import
//! stopped) only when asked for, with [`Session::incomplete_warning`] to show.
//!
//! [`SessionWriter`] is crash-safe: every file goes through [`crate::fsio::write_atomic`] and
//! `session.json` is rewritten after each frame, so a killed capture leaves a loadable
//! session holding every finished frame, marked incomplete. It claims its folder first and
//! never writes into a user's folder; an import undoes itself when it fails (writer docs).
//!
//! [`check`] says everything that is wrong with a session (every image decoded whole, the
//! frame files the index does not list), [`repair`] salvages what is whole (check docs).

mod check;
mod format;
mod import;
mod salvage;
mod writer;

pub use check::{check, in_one_line, repair, Fault, Problem, Repaired, Report};
pub use format::{DetailEntry, FrameEntry, Mode, SessionFile, FORMAT_NAME, MAX_INDEX, VERSION};
pub use import::{import, ImportEvent, ImportOptions, MIN_FRAME_WIDTH};
pub use writer::{compact, SessionWriter, Source, Storage};

use std::path::{Component, Path, PathBuf};

use crate::fsio::{self, PathUse};
use crate::raster::{io as rio, RasterError, Rgb};

/// Name of the session's index file.
pub const INDEX: &str = "session.json";

/// A capture's touch log, beside its index.
pub const TOUCH_LOG: &str = "touch.log";

/// Errors of the session subsystem; each names the file and the entry it is about.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// A file or folder could not be read or written.
    #[error("{path}: {}", crate::fsio::said(source))]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// `session.json` is not valid JSON or does not have the session's shape.
    #[error("{path}: invalid session file: {source}")]
    Json {
        /// The index file.
        path: PathBuf,
        /// Where and what (serde_json gives line and column).
        #[source]
        source: serde_json::Error,
    },
    /// The JSON is not a painted-aperture session.
    #[error("{path}: not a painted-aperture session (\"format\" is {found}, expected \"{FORMAT_NAME}\")")]
    NotASession {
        /// The index file.
        path: PathBuf,
        /// What the format field held.
        found: String,
    },
    /// A session version this build cannot read.
    #[error("{path}: unsupported session version {found} (this build reads version {VERSION})")]
    Version {
        /// The index file.
        path: PathBuf,
        /// The version field.
        found: String,
    },
    /// A field of the index is missing or of the wrong kind.
    #[error("{path}: {field} {problem}")]
    Field {
        /// The index file.
        path: PathBuf,
        /// The field (`"complete"`, `frame 3`).
        field: String,
        /// What is wrong with it.
        problem: String,
    },
    /// The session lists no frames.
    #[error("{path}: the session has no frames{}", if *.complete { "" } else { " (it stopped before its first frame)" })]
    NoFrames {
        /// The index file.
        path: PathBuf,
        /// Whether the session was marked complete.
        complete: bool,
    },
    /// A path in the index is not a plain relative one (absolute, or with `..`): it may leave
    /// the session folder, so it is not followed.
    #[error("{path}: {entry}: path {file:?} is not a plain path inside the session folder (absolute, through .., or from ./)")]
    PathEscapes {
        /// The index file.
        path: PathBuf,
        /// Which entry (`detail`, `frame 3`).
        entry: String,
        /// The path as written.
        file: String,
    },
    /// The index lists a frame's file a second time: the frame would count twice.
    #[error("{path}: {entry}: {file:?} is listed again (it is frame {first}): aperture check --repair lists it once")]
    ListedAgain {
        /// The index file.
        path: PathBuf,
        /// Which entry (`frame 3`).
        entry: String,
        /// The path as written.
        file: String,
        /// The frame (1-based) that lists it first.
        first: usize,
    },
    /// A file the index names does not exist.
    #[error("{path}: {entry}: file {file:?} is missing")]
    Missing {
        /// The index file.
        path: PathBuf,
        /// Which entry.
        entry: String,
        /// The path as written.
        file: String,
    },
    /// A file the index names is a folder, a FIFO or a device.
    #[error("{path}: {entry}: {file:?} is {kind}, not an image file")]
    NotAFile {
        /// The index file.
        path: PathBuf,
        /// Which entry.
        entry: String,
        /// The path as written.
        file: String,
        /// What it is ([`crate::fsio::kind_name`]).
        kind: &'static str,
    },
    /// A file the index names cannot be looked at (a folder on its path denies access).
    #[error("{path}: {entry}: {file:?} cannot be read: {source}")]
    Unreadable {
        /// The index file.
        path: PathBuf,
        /// Which entry.
        entry: String,
        /// The path as written.
        file: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// An image has a size other than the one the session needs.
    #[error("{path}: {entry}: {file:?} is {found_w}x{found_h}, expected {want_w}x{want_h} ({why})")]
    Size {
        /// The index file.
        path: PathBuf,
        /// Which entry.
        entry: String,
        /// The path as written.
        file: String,
        /// Width found.
        found_w: usize,
        /// Height found.
        found_h: usize,
        /// Width expected.
        want_w: usize,
        /// Height expected.
        want_h: usize,
        /// Where the expectation comes from.
        why: &'static str,
    },
    /// An image the index names could not be read.
    #[error("{path}: {entry}: {source}")]
    BadImage {
        /// The index file.
        path: PathBuf,
        /// Which entry.
        entry: String,
        /// What the decoder said (it names the image file).
        #[source]
        source: RasterError,
    },
    /// An image file could not be read or written.
    #[error(transparent)]
    Image(#[from] RasterError),
    /// A file of the session could not be read ([`crate::fsio::read_bounded`]).
    #[error(transparent)]
    File(#[from] crate::fsio::FsError),
    /// The output folder could not be made.
    #[error("{path}: cannot make the session folder: {}", fsio::said(source))]
    MakeFolder {
        /// The folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The output folder already holds a session.
    #[error("{path}: a session already exists there (remove it or choose another --out)")]
    Exists {
        /// The folder.
        path: PathBuf,
    },
    /// The output folder holds a capture that stopped before the end: it is never replaced,
    /// since a take cannot be made again.
    #[error("{path}: holds an incomplete capture ({frames} frames), which is kept: choose another --out")]
    KeptCapture {
        /// The folder.
        path: PathBuf,
        /// Frames it lists.
        frames: usize,
    },
    /// The output folder holds an import that stopped, and the writer is not an import (which
    /// would redo it): the import still renders, and is salvaged by `check --repair`.
    #[error("{path}: holds an import that stopped ({frames} frames), which is kept: import again into it to redo it, or choose another --out")]
    KeptImport {
        /// The folder.
        path: PathBuf,
        /// Frames it lists.
        frames: usize,
    },
    /// The output folder holds a session that stopped, and files beside it that are not ours.
    #[error("{path}: holds a session that stopped and other files ({example}), which are kept: choose another --out")]
    Beside {
        /// The folder.
        path: PathBuf,
        /// One of the other names.
        example: String,
    },
    /// The output folder holds files that are not a session of ours.
    #[error("{path}: the folder holds other files ({example}) and no session: choose a new folder, which is then made")]
    NotOurs {
        /// The folder.
        path: PathBuf,
        /// One of the files, for the message.
        example: String,
    },
    /// A benchmark's cache folder holds something a benchmark did not make.
    #[error("{path}: holds files a benchmark did not make, which it never replaces: choose another --session")]
    NotACache {
        /// The folder.
        path: PathBuf,
    },
    /// Another process is writing a session into the folder.
    #[error("{path}: another aperture is writing a session there")]
    Busy {
        /// The folder.
        path: PathBuf,
    },
    /// The session's capture or import stopped before the end, and the caller wants a whole one.
    #[error("{path}: the session is incomplete (it stopped after {frames} frames): add --allow-incomplete to use the frames it has")]
    Incomplete {
        /// The folder.
        path: PathBuf,
        /// Frames it holds.
        frames: usize,
    },
    /// `aperture check` was given a folder that holds no session.
    #[error("{path}: not a session folder (no session.json, and no detail image with frames)")]
    NotASessionFolder {
        /// The folder.
        path: PathBuf,
    },
    /// `aperture check` found problems (listed before this line).
    #[error("{path}: {problems} problem{} found{advice}", if *.problems == 1 { "" } else { "s" })]
    CheckFailed {
        /// The folder.
        path: PathBuf,
        /// How many, as said in lines ([`Report::lines`]: many unlisted files are one).
        problems: usize,
        /// What `--repair` would do, for the user (` (...)`), or nothing.
        advice: &'static str,
    },
    /// A repair found no detail image that decodes whole.
    #[error("{}: a session needs its detail image, so it cannot be repaired (nothing was changed)", .problem.as_ref().map_or_else(|| format!("{}: no detail image", .path.display()), |p| p.to_string()))]
    NoDetail {
        /// The session folder.
        path: PathBuf,
        /// What is wrong with the detail.
        problem: Option<Box<Problem>>,
    },
    /// A repair met a file it cannot read: not damage, so it is not left out either.
    #[error("{path}: cannot be read: {}; a repair would leave it out, so make it readable, then repair (nothing was changed)", fsio::said(source))]
    RepairUnreadable {
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A repair found a detail of another shape than the index records: a crop or another
    /// picture, on which the frames' geometry would be wrong (a size alone is adopted).
    #[error("{}: a repair keeps the detail the frames were taken with, and this one is not of its shape: put it back, then repair (nothing was changed)", .problem)]
    DetailReshaped {
        /// What is wrong with the detail.
        problem: Box<Problem>,
    },
    /// The index a writer would write is larger than a loader reads ([`MAX_INDEX`]): the
    /// session holds as many frames as it can.
    #[error("{path}: {frames} frames would make the index {}, more than the {} a session index can be: a session holds fewer frames", fsio::bytes_text(*.size), fsio::bytes_text(MAX_INDEX))]
    IndexFull {
        /// The index file.
        path: PathBuf,
        /// The frames it would list.
        frames: usize,
        /// The bytes it would have.
        size: u64,
    },
    /// A repair found no frame that decodes whole.
    #[error("{path}: no frame decodes whole: nothing to salvage (nothing was changed)")]
    NothingToSalvage {
        /// The session folder.
        path: PathBuf,
    },
    /// An import folder has too few images, or an image that does not fit the others.
    #[error("{path}: {reason}")]
    Import {
        /// The folder or file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// An import's `--frame-width` under [`MIN_FRAME_WIDTH`].
    #[error("--frame-width {0}: at least {MIN_FRAME_WIDTH}, so that a focus region can have {px} frame pixels a side", px = crate::register::MIN_REGION_FRAME_PX)]
    FrameWidth(usize),
}

/// The file an index entry names, however its path is written (`frames//0001.png` and
/// `frames/./0001.png` are `frames/0001.png`): what "listed twice" compares.
pub(super) fn listed_as(file: &str) -> PathBuf {
    Path::new(file).components().collect()
}

/// A session on disk, checked.
#[derive(Debug, Clone)]
pub struct Session {
    dir: PathBuf,
    meta: SessionFile,
    frame_size: (usize, usize),
}

impl Session {
    /// Opens and checks the session in folder `dir` (or at `dir` = its `session.json`).
    pub fn load(dir: &Path) -> Result<Session, SessionError> {
        let dir = folder_of(dir);
        let index = dir.join(INDEX);
        let bytes = fsio::read_bounded(&index, MAX_INDEX, "a session index")?;
        let meta = format::parse(&bytes, &index)?;
        if meta.frames.is_empty() {
            return Err(SessionError::NoFrames { path: index, complete: meta.complete });
        }
        let check = Checker { dir: &dir, index: index.clone() };
        let detail = &meta.detail;
        let found = check.image("detail", &detail.file)?;
        check.size("detail", &detail.file, found, (detail.width, detail.height), "the size session.json gives")?;
        let mut frame_size = None;
        // Each file once, however its path is written (`frames//0001.png` is `frames/0001.png`).
        let mut listed: std::collections::HashMap<PathBuf, usize> = std::collections::HashMap::new();
        for (i, f) in meta.frames.iter().enumerate() {
            let entry = format!("frame {}", i + 1);
            let found = check.image(&entry, &f.file)?;
            if let Some(first) = listed.insert(listed_as(&f.file), i + 1) {
                return Err(SessionError::ListedAgain { path: index, entry, file: f.file.clone(), first });
            }
            match frame_size {
                None => frame_size = Some(found),
                Some(want) => check.size(&entry, &f.file, found, want, "the size of frame 1")?,
            }
        }
        let frame_size = frame_size.expect("at least one frame");
        Ok(Session { dir, meta, frame_size })
    }

    /// [`Session::load`] for a command that uses the frames: an incomplete session (its
    /// capture or import stopped) is refused unless `allow_incomplete`; then
    /// [`Session::incomplete_warning`] is the line to show.
    pub fn open(dir: &Path, allow_incomplete: bool) -> Result<Session, SessionError> {
        let s = Session::load(dir)?;
        // Still being written (an import, a capture or its compaction running) is not
        // "stopped", nor settled to read. Only a held lock counts: a file system without
        // locks reads as free.
        if let Ok(folder) = writer::open_folder(&s.dir) {
            if let Err(e @ SessionError::Busy { .. }) = writer::lock_folder(&s.dir, &folder, writer::Lock::Shared) {
                return Err(e);
            }
        }
        if !s.is_complete() && !allow_incomplete {
            return Err(SessionError::Incomplete { path: s.dir.clone(), frames: s.len() });
        }
        Ok(s)
    }

    /// For an incomplete session, the one line that says so.
    pub fn incomplete_warning(&self) -> Option<String> {
        (!self.is_complete()).then(|| format!("{}: the session is incomplete (it stopped after {} frames); using the frames it has", self.dir.display(), self.len()))
    }

    /// Every file of the session, as inputs for [`fsio::check_paths`]: no output may be one.
    /// Nor may an output go where `aperture check --repair` would take it for a frame or the
    /// detail image.
    pub fn paths(&self) -> Vec<PathUse> {
        let mut v = vec![PathUse::read("the session's index", self.dir.join(INDEX)), PathUse::read("the session's detail image", self.detail_path())];
        v.extend((0..self.len()).map(|i| PathUse::read(format!("frame {} of the session", i + 1), self.frame_path(i))));
        v.push(PathUse::read("the session's touch log", self.dir.join(TOUCH_LOG)));
        // The old indexes a repair kept (session.json.bad, .bad.1, ...), never replaced.
        let bad = format!("{INDEX}.bad");
        let kept = std::fs::read_dir(&self.dir).into_iter().flatten().flatten().map(|e| e.file_name()).filter(|n| n.to_str().is_some_and(|n| n.starts_with(&bad)));
        v.extend(kept.map(|n| PathUse::read("an old index a repair kept", self.dir.join(n))));
        v.push(PathUse::reserved("the session's frames folder, whose files a repair takes for frames", self.dir.join("frames")));
        v.extend(check::DETAIL_NAMES.iter().map(|n| PathUse::reserved("a name of the session's detail image, which a repair takes for it", self.dir.join(n))));
        v
    }

    /// The session folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Everything `session.json` says.
    pub fn meta(&self) -> &SessionFile {
        &self.meta
    }

    /// The frame entries, in capture order.
    pub fn frames(&self) -> &[FrameEntry] {
        &self.meta.frames
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.meta.frames.len()
    }

    /// Always false: a loaded session has frames.
    pub fn is_empty(&self) -> bool {
        self.meta.frames.is_empty()
    }

    /// False when the capture that wrote it did not finish (a crash or a kill).
    pub fn is_complete(&self) -> bool {
        self.meta.complete
    }

    /// Detail image width and height.
    pub fn detail_size(&self) -> (usize, usize) {
        (self.meta.detail.width, self.meta.detail.height)
    }

    /// Width and height shared by all frames.
    pub fn frame_size(&self) -> (usize, usize) {
        self.frame_size
    }

    /// Path of the detail image.
    pub fn detail_path(&self) -> PathBuf {
        self.dir.join(&self.meta.detail.file)
    }

    /// Path of frame `i` (0-based).
    ///
    /// # Panics
    /// When `i >= len()`.
    pub fn frame_path(&self, i: usize) -> PathBuf {
        self.dir.join(&self.meta.frames[i].file)
    }

    /// Decodes the detail image.
    pub fn load_detail(&self) -> Result<Rgb, SessionError> {
        let check = self.checker();
        let img = rio::load_rgb(&self.detail_path()).map_err(|e| check.bad_image("detail", e))?;
        check.size("detail", &self.meta.detail.file, (img.width(), img.height()), self.detail_size(), "the size session.json gives")?;
        Ok(img)
    }

    /// Decodes frame `i` (0-based), checking it still has the session's frame size.
    ///
    /// # Panics
    /// When `i >= len()`.
    pub fn load_frame(&self, i: usize) -> Result<Rgb, SessionError> {
        let entry = format!("frame {}", i + 1);
        let check = self.checker();
        let img = rio::load_rgb(&self.frame_path(i)).map_err(|e| check.bad_image(&entry, e))?;
        check.size(&entry, &self.meta.frames[i].file, (img.width(), img.height()), self.frame_size, "the size of frame 1")?;
        Ok(img)
    }

    fn checker(&self) -> Checker<'_> {
        Checker { dir: &self.dir, index: self.dir.join(INDEX) }
    }
}

/// Whether two images are of one shape: aspect ratios within 1%, what a scaled copy
/// rounded to whole pixels keeps.
fn same_shape(a: (usize, usize), b: (usize, usize)) -> bool {
    let aspect = |(w, h): (usize, usize)| w as f64 / h.max(1) as f64;
    (aspect(a) / aspect(b) - 1.0).abs() <= 0.01
}

/// The session folder `dir` names: `dir` itself, or its folder when it is the index file.
fn folder_of(dir: &Path) -> PathBuf {
    if dir.file_name().is_some_and(|n| n == INDEX) && dir.is_file() {
        dir.parent().unwrap_or(Path::new(".")).to_owned()
    } else {
        dir.to_owned()
    }
}

/// Checks of entries against the folder, with the index file named in every error.
struct Checker<'a> {
    dir: &'a Path,
    index: PathBuf,
}

impl Checker<'_> {
    /// Resolves an entry's path inside the folder and reads its image header.
    fn image(&self, entry: &str, file: &str) -> Result<(usize, usize), SessionError> {
        let escapes = || SessionError::PathEscapes { path: self.index.clone(), entry: entry.to_owned(), file: file.to_owned() };
        let rel = Path::new(file);
        if file.is_empty() || !rel.components().all(|c| matches!(c, Component::Normal(_))) {
            return Err(escapes());
        }
        let full = self.dir.join(rel);
        match std::fs::metadata(&full) {
            Ok(m) if m.is_file() => {}
            Ok(m) => return Err(SessionError::NotAFile { path: self.index.clone(), entry: entry.to_owned(), file: file.to_owned(), kind: fsio::kind_name(m.file_type()) }),
            // Also under a file where a folder should be (`frames` replaced by a file).
            Err(e) if fsio::is_missing(&e) => return Err(SessionError::Missing { path: self.index.clone(), entry: entry.to_owned(), file: file.to_owned() }),
            Err(source) => return Err(SessionError::Unreadable { path: self.index.clone(), entry: entry.to_owned(), file: file.to_owned(), source }),
        }
        // A symbolic link may still point outside: compare the resolved paths.
        let real = |p: &Path| p.canonicalize().map_err(|source| SessionError::Io { path: p.to_owned(), source });
        if !real(&full)?.starts_with(real(self.dir)?) {
            return Err(escapes());
        }
        rio::dimensions(&full).map_err(|source| self.bad_image(entry, source))
    }

    fn bad_image(&self, entry: &str, source: RasterError) -> SessionError {
        SessionError::BadImage { path: self.index.clone(), entry: entry.to_owned(), source }
    }

    fn size(&self, entry: &str, file: &str, found: (usize, usize), want: (usize, usize), why: &'static str) -> Result<(), SessionError> {
        if found == want {
            return Ok(());
        }
        Err(SessionError::Size {
            path: self.index.clone(),
            entry: entry.to_owned(),
            file: file.to_owned(),
            found_w: found.0,
            found_h: found.1,
            want_w: want.0,
            want_h: want.1,
            why,
        })
    }
}

#[cfg(test)]
mod tests;
