//! One writer per study output directory: an advisory lock (`flock`) on `<out>/.lock`, held
//! by whoever appends records or writes the board (`gfsclik bench`, `python -m gfsclik.bench`,
//! the Python `StudyCore`). The kernel releases it when the holder exits, however it exits
//! (kill -9 included), so a stale lock file never blocks the next run: the file stays, the
//! lock does not. The file holds the holder's process id, for the refusal message.

use crate::error::{Result, StudyError};
use std::fs::File;
use std::io::{Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside an output directory.
pub const LOCK_NAME: &str = ".lock";

/// The held lock of one output directory; dropping it releases the lock.
#[derive(Debug)]
pub struct StudyLock {
    _file: File,
    path: PathBuf,
}

impl StudyLock {
    /// Takes the lock of the existing directory `dir` without waiting.
    ///
    /// # Errors
    /// [`StudyError::Invalid`] naming the directory (and the holder's process id when it is
    /// known) when another writer holds it, in this process or another; [`StudyError::Io`]
    /// when the lock file cannot be opened.
    pub fn acquire(dir: &Path) -> Result<Self> {
        let path = dir.join(LOCK_NAME);
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| StudyError::io("open the lock file", &path, e))?;
        if !try_lock(&file).map_err(|e| StudyError::io("lock", &path, e))? {
            let holder = std::fs::read_to_string(&path)
                .ok()
                .and_then(|s| s.trim().parse::<u32>().ok())
                .map_or(String::new(), |pid| format!(" (process {pid})"));
            return Err(StudyError::invalid(format!(
                "another writer{holder} is using the study output directory `{}`: one study \
                 process per output directory (wait for it, or give this one another --out)",
                dir.display()
            )));
        }
        // Best effort: the pid is only for the message of a refused writer.
        let _ = file
            .set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| writeln!(file, "{}", std::process::id()));
        Ok(Self { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[cfg(unix)]
fn try_lock(file: &File) -> std::io::Result<bool> {
    use rustix::fs::{flock, FlockOperation};
    match flock(file, FlockOperation::NonBlockingLockExclusive) {
        Ok(()) => Ok(true),
        Err(e) if e == rustix::io::Errno::WOULDBLOCK => Ok(false),
        Err(e) => Err(e.into()),
    }
}

#[cfg(not(unix))]
fn try_lock(file: &File) -> std::io::Result<bool> {
    match file.try_lock() {
        Ok(()) => Ok(true),
        Err(std::fs::TryLockError::WouldBlock) => Ok(false),
        Err(std::fs::TryLockError::Error(e)) => Err(e),
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// Class "single writer": a second writer is refused while the first holds the lock, and
    /// the lock comes back once it is dropped.
    #[test]
    fn single_writer_per_output_directory() {
        let dir = tempfile::tempdir().unwrap();
        let first = StudyLock::acquire(dir.path()).unwrap();
        let e = StudyLock::acquire(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("another writer") && e.contains(&std::process::id().to_string()),
            "{e}"
        );
        drop(first);
        let again = StudyLock::acquire(dir.path()).unwrap();
        assert!(again.path().ends_with(LOCK_NAME));
    }
}
