//! Write to a temporary file beside the target, then rename over it.
//!
//! The process keeps a ledger of what it is writing and has written, so
//! that a command that fails half-way, or is interrupted, can take back
//! every file it made ([`rollback`]): a command's outputs appear all
//! together or not at all.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Temporaries being written, and outputs written, by this process.
static LEDGER: Mutex<Ledger> = Mutex::new(Ledger {
    pending: Vec::new(),
    written: Vec::new(),
});

struct Ledger {
    pending: Vec<PathBuf>,
    written: Vec<PathBuf>,
}

fn ledger() -> std::sync::MutexGuard<'static, Ledger> {
    // A panic elsewhere while holding it leaves the paths intact.
    LEDGER.lock().unwrap_or_else(|e| e.into_inner())
}

/// The outputs this process has written so far, in order.
pub fn written() -> Vec<PathBuf> {
    ledger().written.clone()
}

/// Removes every temporary still being written and every output written
/// so far, and forgets them. Safe to call from a signal handler's thread.
pub fn rollback() {
    let mut l = ledger();
    let Ledger { pending, written } = &mut *l;
    for p in pending.drain(..).chain(written.drain(..)) {
        let _ = std::fs::remove_file(p);
    }
}

/// The temporary name used while `path` is being written.
pub fn temporary_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.tmp", std::process::id()))
}

/// Runs `fill` on a buffered temporary file and renames it to `path` once
/// it has succeeded and is flushed. On failure the temporary is removed
/// and `path` is untouched.
pub fn write_atomic(path: &Path, fill: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) -> io::Result<()> {
    let tmp = temporary_path(path);
    ledger().pending.push(tmp.clone());
    let result = (|| {
        let mut w = BufWriter::new(File::create(&tmp)?);
        fill(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    let mut l = ledger();
    l.pending.retain(|p| p != &tmp);
    match &result {
        Ok(()) => l.written.push(path.to_path_buf()),
        Err(_) => {
            let _ = std::fs::remove_file(&tmp);
        }
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_leaves_nothing_behind() {
        let dir = std::env::temp_dir().join(format!("pelt-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("out.bin");
        let r = write_atomic(&target, |w| {
            w.write_all(b"half")?;
            Err(io::Error::other("boom"))
        });
        assert!(r.is_err());
        assert!(!target.exists());
        assert!(!temporary_path(&target).exists());
        write_atomic(&target, |w| w.write_all(b"whole")).unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"whole");
        // The ledger knows it (rollback is tested per process, in the CLI's
        // tests: other tests here write files at the same time).
        assert!(written().contains(&target));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
