//! The file system as the user's files meet it: writes that never tear or clobber, reads that
//! never hang or swallow memory, and the checks that run before any work.
//!
//! - [`write_atomic`]: a regular (or new) file is written to an exclusive temporary file
//!   beside it (`O_EXCL | O_NOFOLLOW`, a random name, so neither a planted file nor a symbolic
//!   link can redirect it), fsynced, renamed over the target and the folder fsynced: after a
//!   crash the target holds its old or its new contents, never a mix. A target that is not a
//!   regular file (a device, a FIFO, `-` for standard output) is written straight to: renaming
//!   over it would replace the device node with a plain file. The temporary file is
//!   [`Pending`], so SIGINT and SIGTERM remove it ([`interrupt`]).
//! - [`read_bounded`] and [`open_regular`]: regular files only (a FIFO would block, a device
//!   such as `/dev/zero` never ends), at most a stated size. The file is opened with
//!   `O_NONBLOCK` and checked on the open descriptor, so a FIFO swapped in after a check
//!   cannot hang the open.
//! - [`write_new`]: a file made only where nothing is (`O_EXCL | O_NOFOLLOW`), fsynced.
//! - [`check_paths`]: before any work, outputs are checked against inputs and each other.

pub mod interrupt;
mod paths;

pub use interrupt::{install, uninterrupted, Pending};
pub use paths::{check_paths, Access, PathUse};

use std::ffi::OsStr;
use std::fs::{self, File, OpenOptions};
use std::io::{self, Read, Write};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// An OS error in the user's words where the OS's are not theirs: a full disk says so (a
/// camera fills a card), the rest as the OS puts it.
pub fn said(e: &io::Error) -> String {
    match e.kind() {
        io::ErrorKind::StorageFull => "the disk is full (no space left on device)".to_owned(),
        _ => e.to_string(),
    }
}

/// Errors of file access and of the checks before work; each names the path and, for a
/// command's own paths, the option it came from.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FsError {
    /// The OS refused.
    #[error("{path}: {}", said(source))]
    Io {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: io::Error,
    },
    /// A file to read is a folder, a FIFO, a device or a socket.
    #[error("{path}: is {kind}, not a regular file")]
    NotRegular {
        /// The file.
        path: PathBuf,
        /// What it is ([`kind_name`]).
        kind: &'static str,
    },
    /// A file to read is larger than what it holds can need.
    #[error("{path}: {}, more than the {} {what} can be", bytes_text(*.size), bytes_text(*.max))]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size in bytes.
        size: u64,
        /// The limit in bytes.
        max: u64,
        /// What the file is meant to be (`a session index`).
        what: &'static str,
    },
    /// An output is an input, or another output (the same name, a link or the same inode).
    #[error("{role} {path} is the same file as {other}: {advice}")]
    Alias {
        /// The output's option (`--out`).
        role: String,
        /// The path given.
        path: PathBuf,
        /// What else it is (`the session's detail image`, `--blend-out`).
        other: String,
        /// What to do.
        advice: &'static str,
    },
    /// An input lies inside a folder an output replaces or fills.
    #[error("{role} {path} holds {other} ({inner}): choose a new folder")]
    Inside {
        /// The output folder's option.
        role: String,
        /// The folder.
        path: PathBuf,
        /// What input it holds.
        other: String,
        /// The input's path.
        inner: PathBuf,
    },
    /// An output is a name or lies in a folder that an input's owner reads on its own (a
    /// session's frames folder, whose files a repair takes for frames).
    #[error("{role} {path}: {place} is {other}: choose another name")]
    Reserved {
        /// The output's option.
        role: String,
        /// The path given.
        path: PathBuf,
        /// What the reserved place is.
        other: String,
        /// The reserved path.
        place: PathBuf,
    },
    /// An output's folder does not exist or is not a folder.
    #[error("{role} {path}: {folder} is not an existing folder")]
    NoFolder {
        /// The option.
        role: String,
        /// The path given.
        path: PathBuf,
        /// Its folder.
        folder: PathBuf,
    },
    /// An output's folder cannot be written.
    #[error("{role} {path}: cannot write into {folder}: {source}")]
    NotWritable {
        /// The option.
        role: String,
        /// The path given.
        path: PathBuf,
        /// Its folder.
        folder: PathBuf,
        /// Why (permission denied, read-only file system).
        #[source]
        source: io::Error,
    },
    /// An output would replace a write-protected file (no write permission for anyone), which
    /// the rename that writes outputs would otherwise replace even so.
    #[error("{role} {path}: is write-protected (mode {mode:04o}): make it writable or choose another name")]
    WriteProtected {
        /// The option.
        role: String,
        /// The path given.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// An output file name is longer than its file system allows.
    #[error("{role} {path}: the file name is {len} bytes, more than the {max} its file system allows")]
    NameTooLong {
        /// The option.
        role: String,
        /// The path given.
        path: PathBuf,
        /// The name's length in bytes.
        len: usize,
        /// The file system's limit.
        max: usize,
    },
    /// A report's path holds a file that is not a JSON document: a report never replaces it.
    #[error("{role} {path}: holds something other than a JSON report (it starts \"{start}\"), which a report would replace: choose another name")]
    NotJson {
        /// The option.
        role: String,
        /// The path.
        path: PathBuf,
        /// Its first bytes, printable.
        start: String,
    },
    /// An output file is an existing folder, or has no file name (`..`).
    #[error("{role} {path}: is a folder, not a file name")]
    IsAFolder {
        /// The option.
        role: String,
        /// The path given.
        path: PathBuf,
    },
}

/// A size for people: bytes up to 10 kB, then MB.
pub fn bytes_text(n: u64) -> String {
    if n < 10_000 { format!("{n} bytes") } else { format!("{:.1} MB", n as f64 / 1e6) }
}

/// What a file system object is, in words (`a folder`, `a named pipe (FIFO)`).
pub fn kind_name(t: fs::FileType) -> &'static str {
    if t.is_dir() {
        "a folder"
    } else if t.is_fifo() {
        "a named pipe (FIFO)"
    } else if t.is_char_device() {
        "a character device"
    } else if t.is_block_device() {
        "a block device"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_symlink() {
        "a symbolic link"
    } else {
        "a regular file"
    }
}

/// Opens `path` for reading if it is a regular file (symbolic links followed) of at most
/// `max` bytes; `what` names it in the error (`a session index`). Returns the file and its
/// size.
pub fn open_regular(path: &Path, max: u64, what: &'static str) -> Result<(File, u64), FsError> {
    let io = |source| FsError::Io { path: path.to_owned(), source };
    // O_NONBLOCK: opening a FIFO for reading returns at once instead of waiting for a writer.
    let file = OpenOptions::new().read(true).custom_flags(libc::O_NONBLOCK).open(path).map_err(io)?;
    let meta = file.metadata().map_err(io)?;
    if !meta.is_file() {
        return Err(FsError::NotRegular { path: path.to_owned(), kind: kind_name(meta.file_type()) });
    }
    if meta.len() > max {
        return Err(FsError::TooLarge { path: path.to_owned(), size: meta.len(), max, what });
    }
    Ok((file, meta.len()))
}

/// Reads a regular file of at most `max` bytes whole ([`open_regular`]); a file that grows
/// past `max` while it is read is refused too.
pub fn read_bounded(path: &Path, max: u64, what: &'static str) -> Result<Vec<u8>, FsError> {
    let (file, len) = open_regular(path, max, what)?;
    let mut bytes = Vec::with_capacity(len as usize);
    file.take(max + 1).read_to_end(&mut bytes).map_err(|source| FsError::Io { path: path.to_owned(), source })?;
    if bytes.len() as u64 > max {
        return Err(FsError::TooLarge { path: path.to_owned(), size: bytes.len() as u64, max, what });
    }
    Ok(bytes)
}

/// `path`'s folder (`.` for a bare name).
pub fn parent_of(path: &Path) -> &Path {
    path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."))
}

/// The longest file name the file system under `dir` takes (255 where it does not say).
pub fn name_max(dir: &Path) -> usize {
    let Ok(c) = std::ffi::CString::new(dir.as_os_str().as_bytes()) else { return 255 };
    // SAFETY: `c` is a valid NUL-terminated string that outlives the call; pathconf only reads it.
    let n = unsafe { libc::pathconf(c.as_ptr(), libc::_PC_NAME_MAX) };
    if n > 0 { n as usize } else { 255 }
}

/// Bytes a temporary name adds around the target's: `.`, `.`, 16 hex digits, `.tmp`.
const TEMP_EXTRA: usize = 22;

/// A fresh temporary name for `name`: `.NAME.<16 random hex digits>.tmp`, hidden, and never
/// longer than 255 bytes (a long target name is cut), so any name that fits fits its
/// temporary too.
fn temp_name(name: &OsStr) -> std::ffi::OsString {
    let bytes = name.as_bytes();
    let keep = &bytes[..bytes.len().min(255 - TEMP_EXTRA)];
    let mut out = b".".to_vec();
    out.extend_from_slice(keep);
    out.extend_from_slice(format!(".{:016x}.tmp", rand::random::<u64>()).as_bytes());
    std::os::unix::ffi::OsStringExt::from_vec(out)
}

/// True for a name [`write_atomic`] gives its temporary files (what a killed writer leaves).
pub fn is_temp_name(name: &OsStr) -> bool {
    temp_target(name).is_some()
}

/// The name a temporary file of [`write_atomic`] was for (`0003.png` for
/// `.0003.png.<hex>.tmp`; cut, when that name was long); `None` for any other name.
pub fn temp_target(name: &OsStr) -> Option<&OsStr> {
    let b = name.as_bytes();
    let ours = b.len() > TEMP_EXTRA && b[0] == b'.' && b.ends_with(b".tmp") && {
        let hex = &b[b.len() - 20..b.len() - 4];
        b[b.len() - 21] == b'.' && hex.iter().all(u8::is_ascii_hexdigit)
    };
    ours.then(|| OsStr::from_bytes(&b[1..b.len() - 21]))
}

/// Whether `e` says a path is not there: missing, or under a file where a folder should be
/// (`ENOTDIR`), which is as missing for whoever looks for it.
pub fn is_missing(e: &io::Error) -> bool {
    e.kind() == io::ErrorKind::NotFound || e.raw_os_error() == Some(libc::ENOTDIR)
}

/// Writes `bytes` to `path`: atomically and durably for a regular or new file, straight to
/// a device, a FIFO or standard output (`-`).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut set = OutputSet::default();
    set.add(path, bytes)?;
    set.commit().map_err(|(_, e)| e)
}

/// Outputs that appear together: each is written to a temporary file as it is added, and
/// [`OutputSet::commit`] puts them all in place in one step a signal does not cut, so an
/// interrupted render leaves its earlier outputs whole and none of the new ones (never a
/// focus stack half from one render, half from another). Devices, FIFOs and standard output
/// cannot wait in a file: their bytes are held and written at the commit.
#[derive(Debug, Default)]
pub struct OutputSet {
    /// Temporary files and where each goes.
    files: Vec<(Pending, PathBuf)>,
    /// Outputs written straight, and their bytes.
    held: Vec<(PathBuf, Vec<u8>)>,
}

impl OutputSet {
    /// Writes `bytes` for `path` (to its temporary file, or held).
    pub fn add(&mut self, path: &Path, bytes: &[u8]) -> io::Result<()> {
        let straight = path == Path::new("-")
            || match fs::metadata(path) {
                Ok(m) if m.is_dir() => return Err(io::Error::new(io::ErrorKind::IsADirectory, "is a folder")),
                Ok(m) => !m.is_file(),
                Err(_) => false,
            };
        if straight {
            self.held.push((path.to_owned(), bytes.to_vec()));
            return Ok(());
        }
        let name = path.file_name().ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "no file name"))?;
        let (tmp, mut f) = loop {
            match Pending::create_file(&parent_of(path).join(temp_name(name))) {
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => continue, // 2^-64: draw again
                r => break r?,
            }
        };
        f.write_all(bytes)?;
        f.sync_all()?;
        self.files.push((tmp, path.to_owned()));
        Ok(())
    }

    /// Puts every file in place, in the order added, then writes the held outputs (outside
    /// the step: a FIFO without a reader, or a stalled pipe, must not hold a signal off);
    /// the error names the output it met.
    pub fn commit(self) -> Result<(), (PathBuf, io::Error)> {
        uninterrupted(|| {
            for (tmp, to) in self.files {
                tmp.rename_to(&to).and_then(|()| sync_dir(parent_of(&to))).map_err(|e| (to, e))?;
            }
            Ok(())
        })?;
        for (to, bytes) in self.held {
            let r = if to == Path::new("-") {
                let mut out = io::stdout().lock();
                out.write_all(&bytes).and_then(|()| out.flush())
            } else {
                OpenOptions::new().write(true).open(&to).and_then(|mut f| f.write_all(&bytes))
            };
            r.map_err(|e| (to, e))?;
        }
        Ok(())
    }
}

/// Writes `bytes` to `path`, a new file: never over anything already there (`AlreadyExists`,
/// a symbolic link included), durably. For a copy kept beside the file it stands for
/// (`session.json.bad`), written before that file changes. Not atomic: a crash can leave part
/// of it under its name (and never touches another file); an interruption removes it.
pub fn write_new(path: &Path, bytes: &[u8]) -> io::Result<()> {
    let (pending, mut f) = Pending::create_file(path)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    pending.keep();
    sync_dir(parent_of(path))
}

/// Writes `value` as pretty JSON (and a newline) with [`write_atomic`].
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), FsError> {
    write_atomic(path, &json_bytes(value)).map_err(|source| FsError::Io { path: path.to_owned(), source })
}

/// `value` as pretty JSON and a newline.
pub fn json_bytes(value: &impl serde::Serialize) -> Vec<u8> {
    (serde_json::to_string_pretty(value).expect("reports serialize") + "\n").into_bytes()
}

/// Fsyncs a directory, so renames and new entries in it survive a power cut.
pub fn sync_dir(dir: &Path) -> io::Result<()> {
    File::open(dir)?.sync_all()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// Makes a FIFO at `p`.
    pub(crate) fn mkfifo(p: &Path) {
        let c = std::ffi::CString::new(p.as_os_str().as_bytes()).unwrap();
        // SAFETY: `c` is a valid NUL-terminated path that outlives the call.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
    }

    /// A file `victim` in `dir` and a symbolic link `link` to it; returns the victim.
    pub(crate) fn planted_link(dir: &Path, link: &str) -> PathBuf {
        let victim = dir.join("victim");
        fs::write(&victim, b"precious").unwrap();
        std::os::unix::fs::symlink(&victim, dir.join(link)).unwrap();
        victim
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn replaces_contents_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.json");
        write_atomic(&p, b"one").unwrap();
        write_atomic(&p, b"two").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"two");
        assert_eq!(names(dir.path()), ["f.json"]);
    }

    #[test]
    fn a_planted_temporary_link_is_not_followed() {
        // The old fixed temporary name: a link there must not redirect the write.
        let dir = tempfile::tempdir().unwrap();
        let victim = planted_link(dir.path(), ".o.png.tmp");
        write_atomic(&dir.path().join("o.png"), b"new").unwrap();
        assert_eq!(fs::read(&victim).unwrap(), b"precious");
        assert_eq!(fs::read(dir.path().join("o.png")).unwrap(), b"new");
        assert_eq!(names(dir.path()), [".o.png.tmp", "o.png", "victim"]);
    }

    #[test]
    fn temporary_names_are_fresh_bounded_and_recognised() {
        let long = "x".repeat(250);
        let t = temp_name(OsStr::new(&long));
        assert_eq!(t.len(), 255);
        assert!(is_temp_name(&t));
        let (a, b) = (temp_name(OsStr::new("a.png")), temp_name(OsStr::new("a.png")));
        assert!(a != b && is_temp_name(&a));
        assert!(!is_temp_name(OsStr::new(".a.png.tmp")) && !is_temp_name(OsStr::new("detail.png")));
        assert_eq!(temp_target(OsStr::new(".0003.png.0123456789abcdef.tmp")), Some(OsStr::new("0003.png")));
        // A name 5 bytes short of the limit is written (its temporary name is cut to fit).
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join(format!("{}.json", "n".repeat(245)));
        write_atomic(&p, b"{}").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"{}");
    }

    #[test]
    fn devices_and_fifos_are_written_straight_not_replaced() {
        let dir = tempfile::tempdir().unwrap();
        write_atomic(Path::new("/dev/null"), b"gone").unwrap();
        assert!(fs::metadata("/dev/null").unwrap().file_type().is_char_device());
        let fifo = dir.path().join("pipe");
        mkfifo(&fifo);
        let reader = {
            let fifo = fifo.clone();
            std::thread::spawn(move || fs::read(fifo).unwrap())
        };
        write_atomic(&fifo, b"through").unwrap();
        assert_eq!(reader.join().unwrap(), b"through");
        assert!(fs::metadata(&fifo).unwrap().file_type().is_fifo());
        assert_eq!(write_atomic(dir.path(), b"x").unwrap_err().kind(), io::ErrorKind::IsADirectory);
        assert_eq!(names(dir.path()), ["pipe"]);
    }

    #[test]
    fn new_files_never_replace_anything() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("f.bad");
        write_new(&p, b"old index").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"old index");
        assert_eq!(write_new(&p, b"other").unwrap_err().kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(fs::read(&p).unwrap(), b"old index");
        let victim = planted_link(dir.path(), "link.bad");
        assert_eq!(write_new(&dir.path().join("link.bad"), b"x").unwrap_err().kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(fs::read(victim).unwrap(), b"precious");
    }

    #[test]
    fn reads_take_regular_files_of_bounded_size_only() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("f");
        fs::write(&f, b"12345").unwrap();
        assert_eq!(read_bounded(&f, 5, "a test file").unwrap(), b"12345");
        let e = read_bounded(&f, 4, "a test file").unwrap_err();
        assert!(matches!(e, FsError::TooLarge { size: 5, max: 4, .. }), "{e}");
        let e = read_bounded(Path::new("/dev/zero"), 1 << 20, "a test file").unwrap_err();
        assert!(matches!(e, FsError::NotRegular { kind: "a character device", .. }), "{e}");
        let fifo = dir.path().join("p");
        mkfifo(&fifo);
        // Returns at once (no writer is ever coming).
        let e = read_bounded(&fifo, 10, "a test file").unwrap_err();
        assert!(e.to_string().contains("named pipe"), "{e}");
        let e = read_bounded(dir.path(), 10, "a test file").unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
    }
}
