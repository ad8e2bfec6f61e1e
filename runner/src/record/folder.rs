//! Names used as folder names, and the lock that keeps one process per run folder.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

pub use hairloop_api::options::MAX_NAME_LEN;

/// A name that becomes one folder of a run (`reports/<experiment>/…`,
/// `trials/<method>/…`): one safe path component (`hairloop_api::options::check_file_name`).
pub fn check_name(name: &str) -> Result<(), String> {
    hairloop_api::options::check_file_name(name)
}

pub const LOCK_FILE: &str = "run.lock";

/// An exclusive lock on a run folder, held while a process writes into it; released when
/// dropped or when the process ends in any way (the operating system drops the lock of a
/// killed process, so a crash never leaves a folder locked).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    path: PathBuf,
}

impl RunLock {
    /// Takes the lock of `run_dir`, or says which process holds it.
    pub fn acquire(run_dir: &Path) -> Result<RunLock, LockError> {
        let path = run_dir.join(LOCK_FILE);
        let io = |e: std::io::Error| LockError::Io(format!("{}: {e}", path.display()));
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(std::fs::TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = match holder.trim() {
                    // the holder is between taking the lock and writing its pid
                    "" => "pid not yet written".to_string(),
                    h => h.to_string(),
                };
                return Err(LockError::Held {
                    run_dir: run_dir.to_path_buf(),
                    holder,
                });
            }
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).map_err(io)?;
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        writeln!(file, "pid {}", std::process::id()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(RunLock { _file: file, path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "{} is in use by another hairloop process ({holder}, holding {LOCK_FILE}): wait for it \
         to finish, or stop it, before resuming this folder",
        run_dir.display()
    )]
    Held { run_dir: PathBuf, holder: String },
    #[error("cannot lock the run folder: {0}")]
    Io(String),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_single_safe_path_components() {
        for ok in ["paper-table1", "root-centric", "a.b_c", "x"] {
            assert_eq!(check_name(ok), Ok(()), "{ok}");
        }
        for bad in ["", ".", "..", ".hidden", "a/b", "a b", "é", "a\\b"] {
            assert!(check_name(bad).is_err(), "{bad:?}");
        }
        assert!(check_name(&"m".repeat(MAX_NAME_LEN)).is_ok());
        let long = check_name(&"m".repeat(300)).unwrap_err();
        assert!(long.contains("300 characters"), "{long}");
    }

    #[test]
    fn a_second_lock_on_a_folder_is_refused_with_the_holder() {
        let dir = tempfile::tempdir().unwrap();
        let first = RunLock::acquire(dir.path()).unwrap();
        match RunLock::acquire(dir.path()) {
            Err(LockError::Held { holder, .. }) => {
                assert_eq!(holder, format!("pid {}", std::process::id()))
            }
            other => panic!("{other:?}"),
        }
        drop(first);
        RunLock::acquire(dir.path()).unwrap();
    }
}
