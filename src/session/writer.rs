//! The crash-safe writer.
//!
//! Order of writes: `session.json` (no frames, incomplete), `frames/`, the detail image;
//! then per frame its PNG, then `session.json` again listing it. Each file is complete under
//! its final name before anything refers to it, so whatever the moment of a crash, the index
//! names only whole files; and the index comes first, so anything a killed writer leaves in
//! a folder is recognisably a session of ours (a folder holding a `detail.png` or `frames/`
//! and no index is a user's, and is never touched).
//!
//! The folder is claimed before anything is written:
//! - it is made, or it exists and is empty (a user's empty folder, made for the purpose);
//! - it is locked (`flock`, released by the kernel when the process ends, so a killed
//!   writer leaves no stale lock): a second writer into the same folder fails at once, and
//!   two imports into one new `--out` never mix;
//! - a folder holding files and no session is a user's: refused. A complete session is
//!   refused. A capture that stopped before the end is refused too and kept: a take cannot
//!   be made again. An import that stopped (killed, or its machine lost power) is cleared
//!   and made again by an import: its sources still exist, and it must not block the retry;
//!   a capture is refused there (the stopped import still renders, and is salvaged by
//!   `check --repair`). A session that stopped before it had a frame (listed or on disk) is
//!   cleared for either: a detail still alone renders nothing.
//!
//! An import ([`Mode::Import`]) removes everything it wrote when it fails or is interrupted
//! (every file is [`Pending`] until [`SessionWriter::finish`]); a capture does the same
//! until its first frame, then keeps every frame it finished, whatever stops it. A frame is
//! written and listed in one step that a signal does not cut ([`fsio::uninterrupted`]).
//!
//! A capture records with [`Storage::Raw`]: binary PPM, a header and the pixels, because a
//! PNG costs about 45 M ARM instructions for a 640x366 frame (deflate, filters, checksums),
//! three frame times of the device, where a PPM costs a copy. The loader reads both, so a
//! raw session is an ordinary one; [`compact`] turns it into PNGs afterwards, one file at a
//! time, each step leaving a loadable session.

use std::fs::{self, File};
use std::io;
use std::os::fd::AsRawFd;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use super::{format, Checker, DetailEntry, FrameEntry, Mode, Session, SessionError, SessionFile, FORMAT_NAME, INDEX, TOUCH_LOG, VERSION};
use crate::fsio::{self, Pending};
use crate::raster::{io as rio, Rgb};

/// Where an imported image came from: its file name, and how it was turned to be upright.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Source {
    /// The file name.
    pub file: String,
    /// Its EXIF orientation in words ([`rio::Header::turned`]), when it was turned.
    pub turned: Option<String>,
}

/// How a writer stores images.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// PNG: small files, slow to write.
    Png,
    /// Binary PPM: large files, written at the cost of a copy (capture).
    Raw,
}

impl Storage {
    fn extension(self) -> &'static str {
        match self {
            Storage::Png => "png",
            Storage::Raw => "ppm",
        }
    }
}

/// Writes `img` to `path` in `storage`'s format, atomically.
fn store(img: &Rgb, path: &Path, storage: Storage) -> Result<(), SessionError> {
    match storage {
        Storage::Png => Ok(rio::save(img, path)?),
        Storage::Raw => fsio::write_atomic(path, &rio::encode_ppm(img)).map_err(|source| SessionError::Io { path: path.to_owned(), source }),
    }
}

/// Writes a session frame by frame.
#[derive(Debug)]
pub struct SessionWriter {
    dir: PathBuf,
    meta: SessionFile,
    frame_size: Option<(usize, usize)>,
    storage: Storage,
    /// An import's files and folders, oldest first, removed newest first unless finished.
    undo: Vec<Pending>,
    /// The folder, locked while the session is written.
    _lock: File,
}

impl SessionWriter {
    /// Starts a session in `dir` (made if missing; its parent must exist) with its detail
    /// image. An existing `dir` is used only when it is empty, holds only our temporary
    /// files, a session that stopped before its first frame, or (for an import) an import
    /// that stopped (each cleared first); it is refused when another writer holds it (see
    /// the module docs). Images are stored as PNG.
    pub fn create(dir: &Path, mode: Mode, device: Map<String, Value>, detail: &Rgb, detail_source: Option<Source>) -> Result<Self, SessionError> {
        Self::create_stored(dir, mode, device, detail, detail_source, Storage::Png)
    }

    /// [`SessionWriter::create`], storing the detail and every frame as `storage` says.
    pub fn create_stored(dir: &Path, mode: Mode, device: Map<String, Value>, detail: &Rgb, detail_source: Option<Source>, storage: Storage) -> Result<Self, SessionError> {
        let mut undo = Vec::new();
        let lock = claim(dir, mode, &mut undo)?;
        let file = format!("detail.{}", storage.extension());
        let meta = SessionFile {
            format: FORMAT_NAME.to_owned(),
            version: VERSION,
            mode,
            device,
            detail: DetailEntry { file: file.clone(), width: detail.width(), height: detail.height(), turned: detail_source.as_ref().and_then(|s| s.turned.clone()), source: detail_source.map(|s| s.file) },
            frames: Vec::new(),
            complete: false,
        };
        let mut w = SessionWriter { dir: dir.to_owned(), meta, frame_size: None, storage, undo, _lock: lock };
        w.track(INDEX);
        w.write_index()?;
        let frames = dir.join("frames");
        let made = if w.discards() { Pending::create_folder(&frames).map(|p| w.undo.push(p)) } else { fs::create_dir(&frames) };
        made.map_err(|source| SessionError::Io { path: frames.clone(), source })?;
        w.track(&file);
        store(detail, &dir.join(&file), storage)?;
        fsio::sync_dir(dir).map_err(|source| SessionError::Io { path: dir.to_owned(), source })?;
        Ok(w)
    }

    /// An import's writer removes what it made unless finished; a capture's, until its first
    /// frame (a detail still alone renders nothing, and would block the retry's folder).
    fn discards(&self) -> bool {
        self.meta.mode == Mode::Import || self.meta.frames.is_empty()
    }

    /// Notes a file about to be written, so an import that stops removes it.
    fn track(&mut self, rel: &str) {
        if self.discards() {
            self.undo.push(Pending::file(&self.dir.join(rel)));
        }
    }

    /// The path of `name`, a file of the session's folder that the caller writes beside the
    /// writer's own (a capture's touch log): removed with them while the session is not kept.
    pub fn beside(&mut self, name: &str) -> PathBuf {
        self.track(name);
        self.dir.join(name)
    }

    /// Adds a frame (its `file` is set here) and rewrites the index; returns its 0-based index.
    /// Every frame must have the size of the first.
    pub fn add_frame(&mut self, img: &Rgb, mut entry: FrameEntry) -> Result<usize, SessionError> {
        let i = self.meta.frames.len();
        entry.file = format!("frames/{:04}.{}", i + 1, self.storage.extension());
        let size = (img.width(), img.height());
        if let Some(want) = self.frame_size {
            let check = Checker { dir: &self.dir, index: self.dir.join(INDEX) };
            let file = entry.source.as_deref().unwrap_or(&entry.file);
            check.size(&format!("frame {}", i + 1), file, size, want, "the size of frame 1")?;
        }
        self.track(&entry.file);
        // Written and listed, or neither: a signal waits for the index.
        fsio::uninterrupted(|| {
            store(img, &self.dir.join(&entry.file), self.storage)?;
            self.frame_size = Some(size);
            self.meta.frames.push(entry);
            if let Err(e) = self.write_index() {
                // Not listed, so not taken: the count says what a reader finds (the file
                // stays, for `aperture check --repair` to salvage; a capture's first frame
                // goes with the rest of the take, which is then nothing).
                self.meta.frames.pop();
                return Err(e);
            }
            if self.meta.mode != Mode::Import {
                // A capture is kept from its first listed frame on.
                self.undo.drain(..).for_each(Pending::keep);
            }
            Ok(i)
        })
    }

    /// Number of frames written.
    pub fn len(&self) -> usize {
        self.meta.frames.len()
    }

    /// True before the first frame.
    pub fn is_empty(&self) -> bool {
        self.meta.frames.is_empty()
    }

    /// Marks the session complete and opens it for reading.
    pub fn finish(mut self) -> Result<Session, SessionError> {
        self.complete()
    }

    /// [`SessionWriter::finish`], keeping the writer: the folder stays locked until it is
    /// dropped, so work that still changes the session (a capture's [`compact`]) cannot meet
    /// a repair.
    pub fn complete(&mut self) -> Result<Session, SessionError> {
        if self.is_empty() {
            // Left to the drop, which removes what was made.
            return Err(SessionError::NoFrames { path: self.dir.join(INDEX), complete: false });
        }
        self.meta.complete = true;
        self.write_index()?;
        self.undo.drain(..).for_each(Pending::keep);
        Session::load(&self.dir)
    }

    fn write_index(&self) -> Result<(), SessionError> {
        write_index(&self.dir, &self.meta)
    }
}

/// Writes `meta` as `dir`'s index, atomically ([`fsio::write_atomic`]).
pub(super) fn write_index(dir: &Path, meta: &SessionFile) -> Result<(), SessionError> {
    let path = dir.join(INDEX);
    let mut text = serde_json::to_string_pretty(meta).expect("session metadata serializes");
    text.push('\n');
    // Never one the loader would refuse: the session would be lost with it.
    if text.len() as u64 > super::MAX_INDEX {
        return Err(SessionError::IndexFull { path, frames: meta.frames.len(), size: text.len() as u64 });
    }
    fsio::write_atomic(&path, text.as_bytes()).map_err(|source| SessionError::Io { path, source })
}

/// Rewrites every raw (PPM) image of `session` as PNG: per file, the PNG is written, the
/// index is rewritten to name it, then the PPM is removed, so a crash at any point leaves a
/// loadable session (at worst an unlisted PPM beside its PNG). Returns the session reloaded.
pub fn compact(session: &Session) -> Result<Session, SessionError> {
    let dir = session.dir();
    let mut meta = session.meta().clone();
    for which in std::iter::once(None).chain((0..meta.frames.len()).map(Some)) {
        let file = entry_file(&mut meta, which);
        let Some(stem) = file.strip_suffix(".ppm") else { continue };
        let png = format!("{stem}.png");
        let old = dir.join(&*file);
        let img = rio::load_rgb(&old)?;
        // The PNG, the index naming it and the PPM gone, whole: a signal waits for the step.
        fsio::uninterrupted(|| {
            rio::save(&img, &dir.join(&png))?;
            *entry_file(&mut meta, which) = png;
            write_index(dir, &meta)?;
            fs::remove_file(&old).map_err(|source| SessionError::Io { path: old, source })
        })?;
    }
    Session::load(dir)
}

/// The file name of the detail (`None`) or of frame `i`.
fn entry_file(meta: &mut SessionFile, which: Option<usize>) -> &mut String {
    match which {
        None => &mut meta.detail.file,
        Some(i) => &mut meta.frames[i].file,
    }
}

impl Drop for SessionWriter {
    fn drop(&mut self) {
        // Newest first: the frames, the detail and `frames/` before the index, the folder last.
        while let Some(p) = self.undo.pop() {
            drop(p);
        }
    }
}

/// Makes or adopts `dir` for a writer of `mode` and locks it (see the module docs). A folder
/// made here is pushed onto `undo`.
fn claim(dir: &Path, mode: Mode, undo: &mut Vec<Pending>) -> Result<File, SessionError> {
    let made = match Pending::create_folder(dir) {
        Ok(p) => Some(p),
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => None,
        Err(source) => return Err(SessionError::MakeFolder { path: dir.to_owned(), source }),
    };
    let lock = open_folder(dir)?;
    if let Err(e) = lock_folder(dir, &lock, Lock::Exclusive) {
        // A folder made here is another writer's now (it locked first): leave it to it.
        if let Some(p) = made {
            p.keep();
        }
        return Err(e);
    }
    match made {
        Some(p) => undo.push(p),
        None => adopt(dir, mode)?,
    }
    Ok(lock)
}

/// How a folder is locked: a writer (or a repair) alone, or beside other readers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Lock {
    /// `LOCK_EX`: writers and repairs.
    Exclusive,
    /// `LOCK_SH`: a check, which reads while no writer writes.
    Shared,
}

/// Opens folder `dir` for [`lock_folder`].
pub(super) fn open_folder(dir: &Path) -> Result<File, SessionError> {
    let io = |source| SessionError::Io { path: dir.to_owned(), source };
    let folder = File::open(dir).map_err(io)?;
    if !folder.metadata().map_err(io)?.is_dir() {
        return Err(io(io::Error::from(io::ErrorKind::NotADirectory)));
    }
    Ok(folder)
}

/// Locks `folder` (opened from `dir`) with `flock`, never waiting: held until the file is
/// closed, released by the kernel when the process ends. [`SessionError::Busy`] when another
/// process holds it, or when `dir` is no longer the folder that was locked (a failed writer
/// removed it and another made it again).
pub(super) fn lock_folder(dir: &Path, folder: &File, how: Lock) -> Result<(), SessionError> {
    let io = |source| SessionError::Io { path: dir.to_owned(), source };
    let op = match how {
        Lock::Exclusive => libc::LOCK_EX,
        Lock::Shared => libc::LOCK_SH,
    };
    // SAFETY: the descriptor is open for the duration of the call; flock only reads it.
    if unsafe { libc::flock(folder.as_raw_fd(), op | libc::LOCK_NB) } != 0 {
        let e = io::Error::last_os_error();
        return Err(if e.kind() == io::ErrorKind::WouldBlock { SessionError::Busy { path: dir.to_owned() } } else { io(e) });
    }
    let (now, locked) = (fs::metadata(dir).map_err(io)?, folder.metadata().map_err(io)?);
    if (now.dev(), now.ino()) != (locked.dev(), locked.ino()) {
        return Err(SessionError::Busy { path: dir.to_owned() });
    }
    Ok(())
}

/// An existing folder is written into only when it holds nothing but our temporary files, a
/// session that stopped before its first frame, or (for an import) an import that stopped
/// (each cleared first).
fn adopt(dir: &Path, mode: Mode) -> Result<(), SessionError> {
    let index = dir.join(INDEX);
    if fs::symlink_metadata(&index).is_err() {
        let ours = entries(dir, |name, is_dir| !is_dir && fsio::is_temp_name(name.as_ref()))?;
        return remove_all(dir, &ours);
    }
    let bytes = fsio::read_bounded(&index, super::MAX_INDEX, "a session index")?;
    let frames = dir.join("frames");
    // A session that took nothing (it was killed before its first frame) is cleared too.
    let took_nothing = |p: &format::Peek| p.frames.is_empty() && (!frames.exists() || entries(&frames, |name, _| !is_frame_name(name)).is_ok());
    let peek = format::peek(&bytes);
    let capture = match &peek {
        Some(p) if !p.complete && took_nothing(p) => p.mode != Mode::Import,
        Some(p) if p.mode == Mode::Import && !p.complete && mode == Mode::Import => false,
        Some(p) if p.mode == Mode::Import && !p.complete => return Err(SessionError::KeptImport { path: dir.to_owned(), frames: p.frames.len() }),
        Some(p) if !p.complete => return Err(SessionError::KeptCapture { path: dir.to_owned(), frames: p.frames.len() }),
        Some(_) => return Err(SessionError::Exists { path: dir.to_owned() }),
        None => return Err(SessionError::NotOurs { path: dir.to_owned(), example: INDEX.to_owned() }),
    };
    // Only its own names, checked before anything is removed; the index goes last, so a
    // clear that is itself killed still leaves a folder recognisably ours. A name of the
    // user's beside the session keeps it all (and the refusal says there is a session).
    let beside = |inner: &'static str| {
        move |e| match e {
            SessionError::NotOurs { example, .. } => SessionError::Beside { path: dir.to_owned(), example: format!("{inner}{example}") },
            e => e,
        }
    };
    let top = entries(dir, |name, is_dir| if is_dir { name == "frames" } else { super::check::DETAIL_NAMES.contains(&name) || name == INDEX || (capture && name == TOUCH_LOG) || fsio::is_temp_name(name.as_ref()) }).map_err(beside(""))?;
    let inner = if frames.is_dir() { entries(&frames, |name, is_dir| !is_dir && (is_frame_name(name) || fsio::is_temp_name(name.as_ref()))).map_err(beside("frames/"))? } else { Vec::new() };
    remove_all(&frames, &inner)?;
    let (last, rest): (Vec<String>, Vec<String>) = top.into_iter().partition(|n| n == INDEX);
    remove_all(dir, &rest)?;
    remove_all(dir, &last)
}

/// `NNNN.png` or `NNNN.ppm`, the writer's frame names.
pub(super) fn is_frame_name(name: &str) -> bool {
    name.strip_suffix(".png").or_else(|| name.strip_suffix(".ppm")).is_some_and(|n| n.len() >= 4 && n.bytes().all(|b| b.is_ascii_digit()))
}

/// The names in `dir`, each `ours(name, is_folder)`; the first that is not refuses the folder.
fn entries(dir: &Path, ours: impl Fn(&str, bool) -> bool) -> Result<Vec<String>, SessionError> {
    let io = |source| SessionError::Io { path: dir.to_owned(), source };
    let mut names = Vec::new();
    for e in fs::read_dir(dir).map_err(io)? {
        let e = e.map_err(io)?;
        let name = e.file_name().to_string_lossy().into_owned();
        let is_dir = e.file_type().map_err(io)?.is_dir();
        if !ours(&name, is_dir) {
            return Err(SessionError::NotOurs { path: dir.to_owned(), example: name });
        }
        names.push(name);
    }
    Ok(names)
}

/// Removes the named files and (empty) folders of `dir`.
fn remove_all(dir: &Path, names: &[String]) -> Result<(), SessionError> {
    for name in names {
        let p = dir.join(name);
        let r = if p.is_dir() && !p.is_symlink() { fs::remove_dir(&p) } else { fs::remove_file(&p) };
        r.map_err(|source| SessionError::Io { path: p, source })?;
    }
    Ok(())
}
