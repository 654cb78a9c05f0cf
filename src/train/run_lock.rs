//! One training process per run folder: an advisory lock on `<run>/train.lock`, held for the
//! whole run. The operating system drops it when the process ends, however it ends, so a killed
//! run never leaves the folder locked.
//!
//! A lock that another thread of this process has just released can stay held for a moment:
//! a child that a third thread is spawning holds a copy of every descriptor from its fork until
//! its exec closes them (the lock file is close-on-exec). So a held lock is tried again for
//! [`RELEASE_GRACE`] before the run is refused; a real second training holds it far longer.

use std::fs::{File, OpenOptions, TryLockError};
use std::path::Path;
use std::time::{Duration, Instant};

use crate::error::{PccnError, Result};

/// The lock file's name inside the run folder.
pub const LOCK_FILE: &str = "train.lock";

/// How long a held lock is tried again before the run folder is called taken.
const RELEASE_GRACE: Duration = Duration::from_millis(500);

/// The pause between two tries of a held lock.
const RETRY_PAUSE: Duration = Duration::from_millis(10);

/// The held lock; released when dropped.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
}

impl RunLock {
    /// Takes the lock of `run_dir` (created if missing).
    ///
    /// # Errors
    /// Another process holds it for longer than half a second (naming the folder), or the
    /// file cannot be created.
    pub fn acquire(run_dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(run_dir).map_err(|e| PccnError::io(run_dir, e))?;
        let path = run_dir.join(LOCK_FILE);
        let file = OpenOptions::new().create(true).truncate(false).write(true).open(&path).map_err(|e| PccnError::io(&path, e))?;
        let started = Instant::now();
        loop {
            match file.try_lock() {
                Ok(()) => return Ok(RunLock { _file: file }),
                Err(TryLockError::WouldBlock) if started.elapsed() < RELEASE_GRACE => std::thread::sleep(RETRY_PAUSE),
                Err(TryLockError::WouldBlock) => {
                    return Err(PccnError::format(
                        run_dir,
                        "another pccn-train is training in this run folder (it holds train.lock); wait for it, stop it, or pass --output to train elsewhere",
                    ));
                }
                Err(TryLockError::Error(e)) => return Err(PccnError::io(&path, e)),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_on_the_same_folder_is_refused_until_the_first_is_dropped() {
        let dir = std::env::temp_dir().join(format!("pccn-run-lock-{}", std::process::id()));
        let first = RunLock::acquire(&dir).unwrap();
        let error = RunLock::acquire(&dir).unwrap_err().to_string();
        assert!(error.contains("another pccn-train") && error.contains(&dir.display().to_string()), "{error}");
        drop(first);
        RunLock::acquire(&dir).unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn a_lock_released_within_the_grace_is_taken() {
        let dir = std::env::temp_dir().join(format!("pccn-run-lock-grace-{}", std::process::id()));
        let first = RunLock::acquire(&dir).unwrap();
        // Released a moment after the second process starts waiting, as when a spawning child
        // still holds a copy of the descriptor.
        let releaser = std::thread::spawn(move || {
            std::thread::sleep(RELEASE_GRACE / 5);
            drop(first);
        });
        RunLock::acquire(&dir).unwrap();
        releaser.join().unwrap();
        std::fs::remove_dir_all(&dir).ok();
    }
}
