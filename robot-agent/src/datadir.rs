//! The agent's data directory: where each durable thing lives, and the lock that keeps two agents
//! from sharing it.
//!
//! ```text
//! <data>/agent.lock              held (flock) while an agent runs
//! <data>/plan.json               last good plan, its ETag and when it was fetched
//! <data>/state.json              last server contact, last error, rejected count (for `status`)
//! <data>/journal/<id>.jsonl      the session in progress, one synced line per step
//! <data>/outbox/<id>.json        finished session logs waiting for the server's acknowledgement
//! <data>/rejected/<id>.json      logs the server refused (4xx), kept for a person to look at,
//! <data>/rejected/<id>.error.json  with the server's answer beside each
//! ```
use std::fs::{self, File, OpenOptions};
use std::path::{Path, PathBuf};

use crate::error::{AgentError, Result};

/// Paths inside the data directory.
#[derive(Debug, Clone)]
pub struct DataDir {
    root: PathBuf,
}

/// The held lock; released when dropped (or when the process dies, so a crash never leaves a
/// stale lock behind).
#[derive(Debug)]
pub struct DirLock {
    _file: File,
}

impl DataDir {
    /// Use `root` without creating or checking anything (for read-only `status`).
    pub fn at(root: impl Into<PathBuf>) -> Self {
        DataDir { root: root.into() }
    }

    /// Create the directory tree if needed and check that it is writable.
    pub fn open(root: impl Into<PathBuf>) -> Result<Self> {
        let dir = DataDir::at(root);
        for d in [
            dir.root.clone(),
            dir.journal_dir(),
            dir.outbox_dir(),
            dir.rejected_dir(),
        ] {
            fs::create_dir_all(&d).map_err(|e| AgentError::data_dir(&d, e))?;
            fs::read_dir(&d).map_err(|e| AgentError::data_dir(&d, e))?;
        }
        // A read-only mount or wrong owner shows up here, not halfway through a session.
        let probe = dir.root.join(".write-probe");
        crate::durable::atomic_write(&probe, b"ok")
            .map_err(|e| AgentError::data_dir(&dir.root, e))?;
        let _ = fs::remove_file(&probe);
        Ok(dir)
    }

    /// Take the exclusive lock, or fail if another agent holds it.
    pub fn lock(&self) -> Result<DirLock> {
        let path = self.root.join("agent.lock");
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(|e| AgentError::data_dir(&path, e))?;
        match file.try_lock() {
            Ok(()) => Ok(DirLock { _file: file }),
            Err(fs::TryLockError::WouldBlock) => Err(AgentError::DataDirLocked(self.root.clone())),
            Err(fs::TryLockError::Error(e)) => Err(AgentError::data_dir(&path, e)),
        }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }
    /// Cached plan file.
    pub fn plan_file(&self) -> PathBuf {
        self.root.join("plan.json")
    }
    /// Agent state file.
    pub fn state_file(&self) -> PathBuf {
        self.root.join("state.json")
    }
    /// Journals of sessions in progress.
    pub fn journal_dir(&self) -> PathBuf {
        self.root.join("journal")
    }
    /// Finished logs awaiting upload.
    pub fn outbox_dir(&self) -> PathBuf {
        self.root.join("outbox")
    }
    /// Logs the server refused.
    pub fn rejected_dir(&self) -> PathBuf {
        self.root.join("rejected")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn open_creates_the_tree() {
        let tmp = tempfile::tempdir().unwrap();
        let d = DataDir::open(tmp.path().join("data")).unwrap();
        assert!(d.outbox_dir().is_dir() && d.journal_dir().is_dir() && d.rejected_dir().is_dir());
    }

    #[test]
    fn a_second_lock_on_the_same_directory_is_refused() {
        let tmp = tempfile::tempdir().unwrap();
        let d = DataDir::open(tmp.path()).unwrap();
        let _held = d.lock().unwrap();
        assert!(matches!(d.lock(), Err(AgentError::DataDirLocked(_))));
    }

    #[test]
    fn a_path_under_a_file_is_a_data_dir_error() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        fs::write(&file, "x").unwrap();
        let err = DataDir::open(file.join("data")).unwrap_err();
        assert_eq!(err.exit(), crate::error::Exit::DataDir);
    }
}
