//! ARM instructions of a stretch of the program, counted by qemu/count's plugin
//! (qemu/insn.c) when the program runs under `qemu/count --marks FILE`: the stretch is
//! bracketed by two calls of a system call no kernel has ([`MARK`]), which the plugin sees
//! (it sees every system call) and answers by writing the instructions executed between them
//! to FILE, where [`Counter::count`] reads them back. The count is deterministic where time
//! is not, and it holds only what lies between the marks: the bench puts them around the
//! registration passes, so PNG decoding, the reference and the scoring are left out.

use std::path::PathBuf;

/// The environment variable naming the marks' file (qemu/count sets it with `--marks`).
pub const ENV: &str = "APERTURE_INSN_MARKS";

/// The mark's system call number, qemu/insn.c's `MARK`: above every Linux system call, so
/// that outside the plugin the call does nothing but fail with ENOSYS.
const MARK: libc::c_long = 0x7a11;

/// Reads instruction counts of marked stretches from the plugin.
#[derive(Debug)]
pub struct Counter {
    file: PathBuf,
}

impl Counter {
    /// The counter the environment asks for ([`ENV`]), checked by counting an empty
    /// stretch: `Ok(None)` when not asked for, an error when asked for but nothing counts
    /// (the program is not running under the plugin).
    pub fn from_env() -> Result<Option<Counter>, String> {
        let Some(file) = std::env::var_os(ENV).map(PathBuf::from) else { return Ok(None) };
        let c = Counter { file };
        match c.count(|| ()).1 {
            Some(_) => Ok(Some(c)),
            None => Err(format!("{ENV}={}: no instruction count arrived (run the program under qemu/count --marks FILE)", c.file.display())),
        }
    }

    /// Runs `f`; its result and the guest instructions it took, `None` when the count does
    /// not arrive.
    pub fn count<T>(&self, f: impl FnOnce() -> T) -> (T, Option<u64>) {
        // A count left from another run must not pass for this one.
        let _ = std::fs::remove_file(&self.file);
        mark(0);
        let out = f();
        mark(1);
        let n = std::fs::read_to_string(&self.file).ok().and_then(|s| s.trim().parse().ok());
        (out, n)
    }

    /// Like [`Counter::count`], without a counter: `f` alone.
    pub fn maybe<T>(counter: Option<&Counter>, f: impl FnOnce() -> T) -> (T, Option<u64>) {
        match counter {
            Some(c) => c.count(f),
            None => (f(), None),
        }
    }
}

/// A table's column of ARM instructions, `width` wide: its head, empty where the table has no
/// counts (`shown` false).
pub fn head(shown: bool, width: usize) -> String {
    if shown { format!(" {:>width$}", "M insns") } else { String::new() }
}

/// A cell of that column: M instructions a frame, `-` for a row without a count.
pub fn cell(shown: bool, v: Option<f64>, width: usize) -> String {
    match (shown, v) {
        (false, _) => String::new(),
        (true, Some(v)) => format!(" {:>width$.2}", v / 1e6),
        (true, None) => format!(" {:>width$}", "-"),
    }
}

fn mark(phase: libc::c_long) {
    // SAFETY: a system call with one integer argument and no memory passed; outside the
    // plugin it returns ENOSYS and changes nothing.
    unsafe {
        libc::syscall(MARK, phase);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outside_the_plugin_a_mark_is_harmless_and_nothing_counts() {
        let dir = tempfile::tempdir().unwrap();
        let c = Counter { file: dir.path().join("marks") };
        assert_eq!(c.count(|| 7), (7, None));
        assert_eq!(Counter::maybe(None, || 8), (8, None));
    }
}
