//! What an interrupted process leaves behind: nothing it had not finished.
//!
//! A [`Pending`] is a path the process is making (a temporary file, an import's session) that
//! must not outlive an interruption. Pendings live in one registry; [`install`] starts a
//! thread that waits for SIGINT or SIGTERM (through `signal-hook`'s self-pipe: the handler
//! itself only writes a byte, no unsafe work happens inside it), then removes every live
//! pending path, newest first (so files go before the folders that hold them), and exits
//! with 128 + the signal number (130, 143), as a shell reports a process killed by it.
//!
//! The thread removes under the registry's lock and exits still holding it, and a path is
//! created or renamed under the same lock ([`Pending::create_file`],
//! [`Pending::create_folder`], [`Pending::rename_to`]): so at the moment of a signal every
//! path is either registered and removed, or not made yet and never made, or already in its
//! final place and no longer pending. Nothing can be made after the cleanup has run.
//!
//! Dropping a `Pending` removes its path (the error and panic paths clean up by themselves);
//! [`Pending::keep`] is how work says it finished.
//!
//! Some steps must not be cut in two: a frame written but not yet listed in the index, an
//! image renamed into place but the index still naming the old one. [`uninterrupted`] runs
//! such a step whole: a signal that comes during it is acted on when it ends.

use std::fs::{self, File, OpenOptions};
use std::io;
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex, MutexGuard, OnceLock};

/// What a pending path is, which says how it is removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// Removed with `unlink`.
    File,
    /// Removed with `rmdir`: only when empty, so a folder never takes anything else with it.
    Folder,
}

/// The live pending paths, oldest first.
struct Registry {
    next: u64,
    live: Vec<(u64, PathBuf, Kind)>,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry { next: 0, live: Vec::new() });

/// The registry, even after a panic elsewhere poisoned it (its data stays consistent: every
/// change is one push or one remove).
fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

impl Registry {
    fn add(&mut self, path: &Path, kind: Kind) -> Pending {
        let id = self.next;
        self.next += 1;
        self.live.push((id, path.to_owned(), kind));
        Pending { id }
    }

    fn take(&mut self, id: u64) -> Option<(PathBuf, Kind)> {
        let i = self.live.iter().position(|e| e.0 == id)?;
        let (_, path, kind) = self.live.remove(i);
        Some((path, kind))
    }
}

fn remove(path: &Path, kind: Kind) {
    // Best effort: the path may not exist yet (registered before it is made) or any more.
    let _ = match kind {
        Kind::File => fs::remove_file(path),
        Kind::Folder => fs::remove_dir(path),
    };
}

/// A path that is removed when dropped or when the process is interrupted, unless kept.
#[derive(Debug)]
#[must_use = "dropping a Pending removes its path at once"]
pub struct Pending {
    id: u64,
}

impl Pending {
    /// Registers `path`, a file that may not exist yet (made later, by a rename into place).
    pub fn file(path: &Path) -> Pending {
        registry().add(path, Kind::File)
    }

    /// Creates `path` exclusively (`O_CREAT | O_EXCL | O_NOFOLLOW`: never an existing file,
    /// never through a symbolic link), write-only, and registers it in the same step.
    pub fn create_file(path: &Path) -> io::Result<(Pending, File)> {
        let mut reg = registry();
        let file = OpenOptions::new().write(true).create_new(true).custom_flags(libc::O_NOFOLLOW).open(path)?;
        Ok((reg.add(path, Kind::File), file))
    }

    /// Creates the folder `path` (its parent must exist) and registers it in the same step.
    pub fn create_folder(path: &Path) -> io::Result<Pending> {
        let mut reg = registry();
        fs::create_dir(path)?;
        Ok(reg.add(path, Kind::Folder))
    }

    /// Renames the file to `to` (replacing what is there, atomically) and stops tracking it.
    /// On failure the file is removed.
    pub fn rename_to(self, to: &Path) -> io::Result<()> {
        let mut reg = registry();
        let Some((path, kind)) = reg.take(self.id) else { return Err(io::Error::other("pending file vanished")) };
        match fs::rename(&path, to) {
            Ok(()) => {
                drop(reg);
                std::mem::forget(self);
                Ok(())
            }
            Err(e) => {
                reg.live.push((self.id, path, kind));
                Err(e)
            }
        }
    }

    /// The work is done: the path stays, and is no longer removed on interruption.
    pub fn keep(self) {
        registry().take(self.id);
        std::mem::forget(self);
    }
}

impl Drop for Pending {
    fn drop(&mut self) {
        let mut reg = registry();
        if let Some((path, kind)) = reg.take(self.id) {
            remove(&path, kind);
        }
    }
}

/// Steps running now, and whether a signal is waiting for them to end.
struct Steps {
    running: usize,
    stopping: bool,
}

static STEPS: Mutex<Steps> = Mutex::new(Steps { running: 0, stopping: false });
static STEP_ENDED: Condvar = Condvar::new();

fn steps() -> MutexGuard<'static, Steps> {
    STEPS.lock().unwrap_or_else(|e| e.into_inner())
}

std::thread_local! {
    static DEPTH: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Ends a step, also when it panics.
struct StepGuard;

impl Drop for StepGuard {
    fn drop(&mut self) {
        DEPTH.with(|d| d.set(d.get() - 1));
        if DEPTH.with(|d| d.get()) == 0 {
            steps().running -= 1;
            STEP_ENDED.notify_all();
        }
    }
}

/// Runs `step` whole: a SIGINT or SIGTERM during it takes effect when it returns. A step
/// that would start after a signal came waits for the exit instead (the process is ending).
/// Steps may nest on one thread; a step must not wait for another thread's step, nor for
/// anything that can block for good (a FIFO without a reader): the signal would wait too.
pub fn uninterrupted<T>(step: impl FnOnce() -> T) -> T {
    if DEPTH.with(|d| d.get()) == 0 {
        let mut s = steps();
        while s.stopping {
            s = STEP_ENDED.wait(s).unwrap_or_else(|e| e.into_inner());
        }
        s.running += 1;
    }
    DEPTH.with(|d| d.set(d.get() + 1));
    let _end = StepGuard;
    step()
}

/// Waits for the running steps to end, and lets no new one start.
fn stop_steps() {
    let mut s = steps();
    s.stopping = true;
    while s.running > 0 {
        s = STEP_ENDED.wait(s).unwrap_or_else(|e| e.into_inner());
    }
}

/// Starts the thread that cleans up on SIGINT and SIGTERM (once; later calls do nothing).
/// A program calls it first thing, before it makes any pending path. Without it, pendings
/// are still removed when dropped, and a signal kills the process the default way.
pub fn install() -> io::Result<()> {
    static INSTALLED: OnceLock<()> = OnceLock::new();
    if INSTALLED.get().is_some() {
        return Ok(());
    }
    let mut signals = signal_hook::iterator::Signals::new([signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM])?;
    std::thread::Builder::new().name("interrupt-cleanup".into()).spawn(move || {
        if let Some(signal) = signals.forever().next() {
            stop_steps();
            let reg = registry();
            for (_, path, kind) in reg.live.iter().rev() {
                remove(path, *kind);
            }
            // Exit holding the lock: nothing else can be made or renamed from here on.
            std::process::exit(128 + signal);
        }
    })?;
    let _ = INSTALLED.set(());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_pendings_are_removed_kept_ones_stay() {
        let dir = tempfile::tempdir().unwrap();
        let folder = Pending::create_folder(&dir.path().join("f")).unwrap();
        let (tmp, _) = Pending::create_file(&dir.path().join("f/a")).unwrap();
        let (kept, _) = Pending::create_file(&dir.path().join("k")).unwrap();
        kept.keep();
        // A folder that is not empty is not removed.
        drop(folder);
        assert!(dir.path().join("f/a").exists());
        drop(tmp);
        assert!(!dir.path().join("f/a").exists() && dir.path().join("k").exists());
        let folder = Pending::create_folder(&dir.path().join("g")).unwrap();
        drop(folder);
        assert!(!dir.path().join("g").exists());
    }

    #[test]
    fn create_file_is_exclusive_and_never_follows_links() {
        let dir = tempfile::tempdir().unwrap();
        let victim = super::super::tests::planted_link(dir.path(), "link");
        assert_eq!(Pending::create_file(&dir.path().join("link")).unwrap_err().kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(Pending::create_file(&victim).unwrap_err().kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(fs::read(&victim).unwrap(), b"precious");
    }

    #[test]
    fn a_stop_waits_for_the_running_step() {
        let (started_tx, started) = std::sync::mpsc::channel();
        let worker = std::thread::spawn(move || {
            uninterrupted(|| {
                uninterrupted(|| started_tx.send(()).unwrap());
                std::thread::sleep(std::time::Duration::from_millis(50));
                7
            })
        });
        started.recv().unwrap();
        // Whatever happens below, the other tests of this process may take steps again.
        struct Resume;
        impl Drop for Resume {
            fn drop(&mut self) {
                steps().stopping = false;
                STEP_ENDED.notify_all();
            }
        }
        let _resume = Resume;
        let stopper = std::thread::spawn(stop_steps);
        // The stop returns only once the step has ended.
        stopper.join().unwrap();
        assert_eq!(steps().running, 0);
        assert_eq!(worker.join().unwrap(), 7);
    }

    #[test]
    fn rename_moves_and_stops_tracking() {
        let dir = tempfile::tempdir().unwrap();
        let (p, _) = Pending::create_file(&dir.path().join("t")).unwrap();
        p.rename_to(&dir.path().join("final")).unwrap();
        assert!(dir.path().join("final").exists());
        let (p, _) = Pending::create_file(&dir.path().join("u")).unwrap();
        assert!(p.rename_to(&dir.path().join("no/such/folder")).is_err());
        // The failed rename removed it.
        assert!(!dir.path().join("u").exists());
    }
}
