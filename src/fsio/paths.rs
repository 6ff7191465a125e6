//! The check every command runs on its paths before any work: outputs never alias inputs or
//! each other, and every output can be written.
//!
//! Two paths are the same file when they resolve to the same canonical path (symbolic links,
//! `..`, a second spelling) or, for files that exist, to the same `(device, inode)` (hard
//! links, bind mounts). A new file's canonical path is its folder's canonical path joined
//! with its name. Outputs may only share a character device (two reports into `/dev/null`);
//! standard output (`-`) is one output at most.
//!
//! An output file must be a new file, a regular file (replaced atomically), or a device or
//! FIFO (written straight); its folder must exist and be writable and its name fit the file
//! system. An output folder (a new session) must be new or an existing folder, and no input
//! may lie inside it. A reserved path (a session's frames folder, its detail image's other
//! name), existing or not, is what an input's owner reads on its own: no output may be it or
//! lie inside it. All of this is known before a long render starts, so it fails then,
//! not after it.

use std::ffi::CString;
use std::fs;
use std::io;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{FileTypeExt, MetadataExt};
use std::path::{Path, PathBuf};

use super::{name_max, parent_of, FsError};

/// How a command uses a path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// An input file.
    Read,
    /// An output file.
    Write,
    /// An output folder, made or filled (a session).
    Folder,
    /// A file or folder an input's owner reads on its own, whether it exists or not: no
    /// output may be it or lie inside it.
    Reserved,
    /// A folder new files are added to, never over one there (a `png:` screen's numbered
    /// pictures; made when missing): only a reserved place, or an output folder that would
    /// hold it, is refused.
    Fill,
}

/// A path a command reads or writes, and the name the user knows it by.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathUse {
    /// The option or the thing (`--out`, `the session's detail image`).
    pub role: String,
    /// The path as given.
    pub path: PathBuf,
    /// Read, write or fill.
    pub access: Access,
    /// An output that replaces only a JSON document (a report: an earlier one), never a
    /// file of other content, such as a photo named by mistake.
    pub json: bool,
}

impl PathUse {
    /// An input file.
    pub fn read(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        PathUse { role: role.into(), path: path.into(), access: Access::Read, json: false }
    }

    /// An output file.
    pub fn write(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        PathUse { role: role.into(), path: path.into(), access: Access::Write, json: false }
    }

    /// A JSON report: an output file that replaces only a JSON document.
    pub fn report(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        PathUse { json: true, ..PathUse::write(role, path) }
    }

    /// A reserved name or folder.
    pub fn reserved(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        PathUse { role: role.into(), path: path.into(), access: Access::Reserved, json: false }
    }

    /// A folder that new files are added to.
    pub fn fill(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        PathUse { role: role.into(), path: path.into(), access: Access::Fill, json: false }
    }

    /// An output folder.
    pub fn folder(role: impl Into<String>, path: impl Into<PathBuf>) -> Self {
        PathUse { role: role.into(), path: path.into(), access: Access::Folder, json: false }
    }
}

/// Where a path leads.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Identity {
    canonical: PathBuf,
    /// `(device, inode)` of an existing file.
    inode: Option<(u64, u64)>,
    /// An existing character device (outputs may share one).
    char_device: bool,
}

impl Identity {
    fn same(&self, other: &Identity) -> bool {
        self.canonical == other.canonical || (self.inode.is_some() && self.inode == other.inode)
    }
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> FsError + '_ {
    move |source| FsError::Io { path: path.to_owned(), source }
}

/// Where `path` leads: an existing file's resolved path and inode, or a new file's folder
/// resolved and its name. `None` for standard output.
fn identify(path: &Path) -> Result<Option<Identity>, FsError> {
    if path == Path::new("-") {
        return Ok(None);
    }
    match fs::metadata(path) {
        Ok(m) => Ok(Some(Identity { canonical: path.canonicalize().map_err(io_err(path))?, inode: Some((m.dev(), m.ino())), char_device: m.file_type().is_char_device() })),
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            let dir = parent_of(path).canonicalize().map_err(io_err(path))?;
            Ok(Some(Identity { canonical: dir.join(path.file_name().unwrap_or_default()), inode: None, char_device: false }))
        }
        Err(e) => Err(io_err(path)(e)),
    }
}

/// The nearest of `path` and its ancestors that exists (a link to nothing counts), and the
/// names below it, nearest last: what making the missing folders would make.
fn nearest_existing(path: &Path) -> (&Path, Vec<&std::ffi::OsStr>) {
    let mut base = path;
    let mut rest = Vec::new();
    while fs::symlink_metadata(base).is_err() {
        let Some(name) = base.file_name() else { break };
        rest.push(name);
        base = parent_of(base);
    }
    (base, rest)
}

/// Where `path` leads once its missing folders are made: its nearest existing ancestor
/// resolved, and the rest of it.
fn identify_made(path: &Path) -> Result<Option<Identity>, FsError> {
    let (base, rest) = nearest_existing(path);
    let mut id = identify(base)?;
    if let Some(id) = id.as_mut().filter(|_| !rest.is_empty()) {
        id.canonical.extend(rest.iter().rev());
        (id.inode, id.char_device) = (None, false);
    }
    Ok(id)
}

/// Can this process create files in `dir` (permission, read-only mounts)?
fn writable(dir: &Path) -> io::Result<()> {
    let c = CString::new(dir.as_os_str().as_bytes()).map_err(|_| io::Error::from(io::ErrorKind::InvalidInput))?;
    // SAFETY: `c` is a valid NUL-terminated string that outlives the call; access only reads it.
    if unsafe { libc::access(c.as_ptr(), libc::W_OK | libc::X_OK) } == 0 { Ok(()) } else { Err(io::Error::last_os_error()) }
}

/// How the existing file at `path` starts, when that is not as a JSON document does (`{`
/// or `[` after any white space; an empty file may become one): `None` when it may be one.
fn not_json(path: &Path) -> Option<String> {
    use std::io::Read;
    let mut head = [0u8; 64];
    let n = fs::File::open(path).and_then(|mut f| f.read(&mut head)).ok()?;
    let start = head[..n].iter().position(|b| !b.is_ascii_whitespace())?;
    if matches!(head[start], b'{' | b'[') {
        return None;
    }
    Some(head[start..n].iter().take(8).map(|&b| if b.is_ascii_graphic() || b == b' ' { b as char } else { '.' }).collect())
}

/// An output file or folder's own checks: its folder, its name, what is there now.
fn check_output(u: &PathUse) -> Result<(), FsError> {
    let (role, path) = (&u.role, &u.path);
    if path == Path::new("-") && u.access == Access::Write {
        return Ok(());
    }
    match fs::metadata(path) {
        Ok(m) if m.is_dir() && u.access == Access::Write => return Err(FsError::IsAFolder { role: role.clone(), path: path.clone() }),
        Ok(m) if m.is_dir() => return writable(path).map_err(|source| FsError::NotWritable { role: role.clone(), path: path.clone(), folder: path.clone(), source }),
        Ok(m) if !m.is_file() && u.access == Access::Write => return Ok(()), // a device or FIFO: written straight
        // As `rm` asks before removing one, even for root: the user's own protection.
        Ok(m) if m.permissions().readonly() && u.access == Access::Write => return Err(FsError::WriteProtected { role: role.clone(), path: path.clone(), mode: m.mode() & 0o7777 }),
        Ok(_) if u.access == Access::Folder => return Err(FsError::NoFolder { role: role.clone(), path: path.clone(), folder: path.clone() }),
        _ => {}
    }
    let Some(name) = path.file_name() else { return Err(FsError::IsAFolder { role: role.clone(), path: path.clone() }) };
    let folder = parent_of(path);
    if !folder.is_dir() {
        return Err(FsError::NoFolder { role: role.clone(), path: path.clone(), folder: folder.to_owned() });
    }
    writable(folder).map_err(|source| FsError::NotWritable { role: role.clone(), path: path.clone(), folder: folder.to_owned(), source })?;
    let max = name_max(folder);
    if name.len() > max {
        return Err(FsError::NameTooLong { role: role.clone(), path: path.clone(), len: name.len(), max });
    }
    Ok(())
}

/// A folder files are added to: it, or its nearest existing ancestor (where the missing ones
/// are made), must be a folder this process can add to.
fn check_fill(u: &PathUse) -> Result<(), FsError> {
    let (role, path) = (&u.role, &u.path);
    let (base, _) = nearest_existing(path);
    match fs::metadata(base) {
        Ok(m) if m.is_dir() => writable(base).map_err(|source| FsError::NotWritable { role: role.clone(), path: path.clone(), folder: base.to_owned(), source }),
        // A file, or a link to nothing, where a folder is to be made.
        Ok(_) => Err(FsError::NoFolder { role: role.clone(), path: path.clone(), folder: base.to_owned() }),
        Err(e) if super::is_missing(&e) => Err(FsError::NoFolder { role: role.clone(), path: path.clone(), folder: base.to_owned() }),
        Err(source) => Err(FsError::Io { path: base.to_owned(), source }),
    }
}

/// Checks a command's paths before any work: every output can be written where it is asked
/// to go, no output is an input or another output, and no input lies inside an output
/// folder. Inputs that do not exist are left to their loaders to report.
pub fn check_paths(uses: &[PathUse]) -> Result<(), FsError> {
    let output = |a: Access| matches!(a, Access::Write | Access::Folder | Access::Fill);
    let mut seen: Vec<(&PathUse, Option<Identity>)> = Vec::new();
    for u in uses {
        match u.access {
            Access::Write | Access::Folder => check_output(u)?,
            Access::Fill => check_fill(u)?,
            Access::Read | Access::Reserved => {}
        }
        let resolved = if u.access == Access::Fill { identify_made(&u.path) } else { identify(&u.path) };
        let id = match (output(u.access), resolved) {
            (false, Err(_)) => continue,
            (_, r) => r?,
        };
        for (v, v_id) in &seen {
            // The error names the output first: the later path, unless that is the input.
            match (output(u.access), output(v.access)) {
                (false, false) => {}
                (false, true) => conflict(v, v_id, u, &id)?,
                (true, _) => conflict(u, &id, v, v_id)?,
            }
        }
        seen.push((u, id));
    }
    // Last, so that a report on an input or another output is said to be that.
    for u in uses.iter().filter(|u| u.json && u.path != Path::new("-") && fs::metadata(&u.path).is_ok_and(|m| m.is_file())) {
        if let Some(start) = not_json(&u.path) {
            return Err(FsError::NotJson { role: u.role.clone(), path: u.path.clone(), start });
        }
    }
    Ok(())
}

/// Whether output `out` collides with `other` (an input or an earlier output).
fn conflict(out: &PathUse, out_id: &Option<Identity>, other: &PathUse, other_id: &Option<Identity>) -> Result<(), FsError> {
    let alias = || {
        let advice = if other.access == Access::Read { "writing it would destroy an input; choose another name" } else { "give each output its own name" };
        FsError::Alias { role: out.role.clone(), path: out.path.clone(), other: other.role.clone(), advice }
    };
    let (o, i) = match (out_id, other_id) {
        (None, None) => return Err(alias()), // both standard output
        (Some(o), Some(i)) => (o, i),
        _ => return Ok(()),
    };
    let within = |inner: &Identity, folder: &Identity| inner.canonical.starts_with(&folder.canonical) && inner.canonical != folder.canonical;
    if out.access == Access::Fill && !matches!(other.access, Access::Reserved | Access::Folder) {
        // It adds files and replaces none: an input inside it, or the same, is no harm.
        return Ok(());
    }
    if out.access == Access::Folder && within(i, o) {
        return Err(FsError::Inside { role: out.role.clone(), path: out.path.clone(), other: other.role.clone(), inner: other.path.clone() });
    }
    if other.access == Access::Folder && within(o, i) {
        return Err(FsError::Inside { role: other.role.clone(), path: other.path.clone(), other: out.role.clone(), inner: out.path.clone() });
    }
    if other.access == Access::Reserved && (o.same(i) || within(o, i)) {
        return Err(FsError::Reserved { role: out.role.clone(), path: out.path.clone(), other: other.role.clone(), place: other.path.clone() });
    }
    let shared_device = other.access != Access::Read && o.char_device;
    if o.same(i) && !shared_device {
        return Err(alias());
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_never_alias_inputs_or_each_other() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        fs::write(d.join("in.png"), b"x").unwrap();
        fs::hard_link(d.join("in.png"), d.join("hard.png")).unwrap();
        std::os::unix::fs::symlink(d.join("in.png"), d.join("soft.png")).unwrap();
        fs::create_dir(d.join("sub")).unwrap();
        let input = PathUse::read("the session's detail image", d.join("in.png"));
        let check = |out: PathBuf| check_paths(&[input.clone(), PathUse::write("--out", out)]);
        for alias in [d.join("in.png"), d.join("hard.png"), d.join("soft.png"), d.join("sub/../in.png")] {
            let e = check(alias.clone()).unwrap_err();
            assert!(matches!(e, FsError::Alias { .. }) && e.to_string().contains("the session's detail image"), "{alias:?}: {e}");
        }
        check(d.join("new.png")).unwrap();
        let e = check_paths(&[PathUse::write("--out", d.join("o.png")), PathUse::write("--matte-out", d.join("sub/../o.png"))]).unwrap_err();
        assert!(e.to_string().contains("--matte-out") && e.to_string().contains("its own name"), "{e}");
        let e = check_paths(&[PathUse::write("--json", "-"), PathUse::write("--report", "-")]).unwrap_err();
        assert!(matches!(e, FsError::Alias { .. }), "{e}");
        check_paths(&[PathUse::write("--json", "/dev/null"), PathUse::write("--report", "/dev/null")]).unwrap();
        // An output folder may not hold an input.
        let e = check_paths(&[PathUse::read("an image to import", d.join("in.png")), PathUse::folder("--out", d)]).unwrap_err();
        assert!(matches!(e, FsError::Inside { .. }), "{e}");
        check_paths(&[PathUse::read("an image to import", d.join("in.png")), PathUse::folder("--out", d.join("sub"))]).unwrap();
    }

    #[test]
    fn no_output_goes_to_a_reserved_place() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        fs::create_dir(d.join("frames")).unwrap();
        let reserved = [PathUse::reserved("the frames folder", d.join("frames")), PathUse::reserved("a spare name", d.join("spare.ppm"))];
        let check = |out: PathBuf| check_paths(&[reserved[0].clone(), PathUse::write("--out", out), reserved[1].clone()]);
        for inside in [d.join("frames/0099.png"), d.join("frames/../frames/r.json"), d.join("spare.ppm")] {
            let e = check(inside.clone()).unwrap_err();
            assert!(matches!(e, FsError::Reserved { .. }) && e.to_string().contains("choose another name"), "{inside:?}: {e}");
        }
        check(d.join("frames.png")).unwrap();
        check(d.join("spare.png")).unwrap();
        // A folder that is only added to may hold inputs, and its parents may be missing, but
        // it may not be a reserved place nor lie in a new session's folder.
        fs::write(d.join("in.png"), b"x").unwrap();
        let fill = |p: PathBuf| PathUse::fill("--screen png:", p);
        check_paths(&[PathUse::read("an input", d.join("in.png")), fill(d.to_owned())]).unwrap();
        check_paths(&[reserved[0].clone(), fill(d.join("missing/screens"))]).unwrap();
        assert!(matches!(check_paths(&[reserved[0].clone(), fill(d.join("frames"))]).unwrap_err(), FsError::Reserved { .. }));
        assert!(matches!(check_paths(&[PathUse::folder("--out", d.join("s")), fill(d.join("s/screens"))]).unwrap_err(), FsError::Inside { .. }));
        assert!(matches!(check_paths(&[PathUse::folder("--out", d.join("s")), fill(d.join("s"))]).unwrap_err(), FsError::Alias { .. }));
        // A reserved place need not exist, and two of them never conflict.
        check_paths(&[PathUse::reserved("a", d.join("missing/x")), PathUse::reserved("b", d.join("frames")), PathUse::reserved("c", d.join("frames"))]).unwrap();
    }

    #[test]
    fn outputs_are_checked_before_any_work() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let out = |p: PathBuf| check_paths(&[PathUse::write("--report", p)]);
        assert!(matches!(out(d.join("missing/r.json")).unwrap_err(), FsError::NoFolder { .. }));
        assert!(matches!(out(d.to_owned()).unwrap_err(), FsError::IsAFolder { .. }));
        let e = out(d.join(format!("{}.json", "n".repeat(252)))).unwrap_err();
        assert!(matches!(e, FsError::NameTooLong { len: 257, .. }), "{e}");
        out(d.join(format!("{}.json", "n".repeat(246)))).unwrap();
        fs::write(d.join("file"), b"").unwrap();
        assert!(matches!(out(d.join("file/r.json")).unwrap_err(), FsError::NoFolder { .. }));
        assert!(matches!(check_paths(&[PathUse::folder("--out", d.join("file"))]).unwrap_err(), FsError::NoFolder { .. }));
        // A write-protected file is refused for everyone, root too; a file writable by
        // some is replaced.
        let mode = |m: u32| fs::set_permissions(d.join("file"), std::os::unix::fs::PermissionsExt::from_mode(m)).unwrap();
        mode(0o444);
        let e = out(d.join("file")).unwrap_err();
        assert!(matches!(e, FsError::WriteProtected { mode: 0o444, .. }) && e.to_string().contains("write-protected (mode 0444)"), "{e}");
        mode(0o640);
        out(d.join("file")).unwrap();
        // Permission bits do not stop root: only check read-only folders as another user.
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            let ro = d.join("ro");
            fs::create_dir(&ro).unwrap();
            fs::set_permissions(&ro, std::os::unix::fs::PermissionsExt::from_mode(0o555)).unwrap();
            assert!(matches!(out(ro.join("r.json")).unwrap_err(), FsError::NotWritable { .. }));
        }
    }

    #[test]
    fn a_folder_to_fill_must_be_one_that_can_be_made_or_added_to() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        fs::write(d.join("file"), b"x").unwrap();
        std::os::unix::fs::symlink(d.join("nowhere"), d.join("dangling")).unwrap();
        let fill = |p: PathBuf| check_paths(&[PathUse::fill("--screen png:", p)]);
        for ok in [d.to_owned(), d.join("new"), d.join("new/deeper")] {
            fill(ok).unwrap();
        }
        for (bad, blocker) in [(d.join("file"), "file"), (d.join("file/sub"), "file"), (d.join("dangling/sub"), "dangling"), (d.join("dangling"), "dangling")] {
            let e = fill(bad.clone()).unwrap_err();
            assert!(matches!(e, FsError::NoFolder { .. }) && e.to_string().starts_with("--screen png: ") && e.to_string().contains(&format!("{} is not an existing folder", d.join(blocker).display())), "{bad:?}: {e}");
        }
    }

    #[test]
    fn a_report_replaces_only_a_json_document() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let report = |name: &str, bytes: &[u8]| {
            fs::write(d.join(name), bytes).unwrap();
            check_paths(&[PathUse::report("--json", d.join(name))])
        };
        for (name, bytes) in [("old.json", &b"{\"version\": 1}"[..]), ("list.json", b"\n [1]"), ("empty.json", b"")] {
            report(name, bytes).unwrap();
        }
        check_paths(&[PathUse::report("--json", d.join("new.json"))]).unwrap();
        let e = report("photo.png", b"\x89PNG\r\n\x1a\n....").unwrap_err();
        assert!(matches!(e, FsError::NotJson { .. }), "{e}");
        assert!(e.to_string().ends_with("photo.png: holds something other than a JSON report (it starts \".PNG....\"), which a report would replace: choose another name"), "{e}");
        assert!(report("notes.txt", b"my notes").unwrap_err().to_string().contains("\"my notes\""));
        // Other outputs are not read.
        check_paths(&[PathUse::write("--out", d.join("photo.png"))]).unwrap();
    }
}
