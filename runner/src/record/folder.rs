//! The run folder: its layout, the names that become folders in it, and the lock that keeps
//! one process writing into it.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::SystemTime;

pub use hairloop_api::options::MAX_NAME_LEN;

/// One run folder and every path inside it; nothing else spells the layout out:
///
/// ```text
/// config.toml           the experiment as run (overrides applied); re-runs it from anywhere
/// resolved.toml         every runner setting, defaults included
/// provenance.json       build, plugins, seed (provenance.resume-<time>.json for each resume)
/// journal.jsonl         every finished iteration, appended as it finishes
/// run.lock              held by the process writing into the folder
/// tables/<table>.parquet, .csv
/// trials/<method>/<NNN>/panels/panels.json and its pictures
/// ```
///
/// The report (`report.html`, `report.md`, `plots/`) is written here too, but may as well go
/// to any other folder (`crate::report`). A run folder is a path and nothing more, so a sweep
/// can hold run folders inside its own.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RunFolder {
    root: PathBuf,
}

impl RunFolder {
    pub const CONFIG: &str = "config.toml";
    pub const RESOLVED: &str = "resolved.toml";
    pub const PROVENANCE: &str = "provenance.json";
    pub const JOURNAL: &str = "journal.jsonl";
    pub const LOCK: &str = "run.lock";
    pub const TABLES: &str = "tables";
    pub const TRIALS: &str = "trials";
    pub const PANELS: &str = "panels";

    /// The run folder at `root` (which need not exist yet).
    pub fn at(root: impl Into<PathBuf>) -> RunFolder {
        RunFolder { root: root.into() }
    }

    /// A new, empty run folder `parent/<UTC timestamp>`, with a numeric suffix when runs start
    /// in the same second.
    pub fn create_in(parent: &Path) -> Result<RunFolder, String> {
        new_timestamped(parent, "").map(|root| RunFolder { root })
    }

    /// A new run folder at exactly `root` (a sweep's point): created with its parents; an
    /// existing folder is taken only while it holds no journal (a start cut short before
    /// its first iteration).
    pub fn create_at(root: &Path) -> Result<RunFolder, String> {
        std::fs::create_dir_all(root)
            .map_err(|e| format!("cannot create {}: {e}", root.display()))?;
        let folder = RunFolder::at(root);
        if folder.journal().exists() {
            return Err(format!(
                "{} already holds a run (its {}): resume it instead",
                root.display(),
                Self::JOURNAL
            ));
        }
        Ok(folder)
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn config(&self) -> PathBuf {
        self.root.join(Self::CONFIG)
    }

    pub fn resolved(&self) -> PathBuf {
        self.root.join(Self::RESOLVED)
    }

    pub fn provenance(&self) -> PathBuf {
        self.root.join(Self::PROVENANCE)
    }

    /// The provenance of a resume begun at `stamp` (the first run's stays as it was).
    pub fn resume_provenance(&self, stamp: &str) -> PathBuf {
        self.root.join(format!("provenance.resume-{stamp}.json"))
    }

    pub fn journal(&self) -> PathBuf {
        self.root.join(Self::JOURNAL)
    }

    pub fn tables(&self) -> PathBuf {
        self.root.join(Self::TABLES)
    }

    /// `trials/<method>/<NNN>`: what one trial writes besides the journal.
    pub fn trial(&self, method: &str, trial: u32) -> PathBuf {
        self.root
            .join(Self::TRIALS)
            .join(method)
            .join(format!("{trial:03}"))
    }

    /// The Fig. 5 panels of one trial.
    pub fn panels(&self, method: &str, trial: u32) -> PathBuf {
        self.trial(method, trial).join(Self::PANELS)
    }

    /// Takes the folder's lock, or says which process holds it.
    pub fn lock(&self) -> Result<RunLock, LockError> {
        RunLock::acquire(&self.root)
    }
}

/// A name that becomes one folder of a run (`reports/<experiment>/…`,
/// `trials/<method>/…`): one safe path component (`hairloop_api::options::check_file_name`).
pub fn check_name(name: &str) -> Result<(), String> {
    hairloop_api::options::check_file_name(name)
}

/// An exclusive lock on a run folder, held while a process writes into it; released when
/// dropped or when the process ends in any way (the operating system drops the lock of a
/// killed process, so a crash never leaves a folder locked).
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    path: PathBuf,
}

impl RunLock {
    fn acquire(run_dir: &Path) -> Result<RunLock, LockError> {
        Self::acquire_file(run_dir.join(RunFolder::LOCK), run_dir)
    }

    /// The lock of the lock file `path`, which guards the folder `run_dir` (for messages).
    pub(crate) fn acquire_file(path: PathBuf, run_dir: &Path) -> Result<RunLock, LockError> {
        use std::os::unix::fs::OpenOptionsExt;
        let io = |e: std::io::Error| LockError::Io(format!("{}: {e}", path.display()));
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            // a lock file that is a symbolic link is refused (ELOOP), never written through: the
            // holder's pid would overwrite whatever it points at
            .custom_flags(nix::libc::O_NOFOLLOW)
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
        "{} is in use by another hairloop process ({holder}, holding {}): wait for it \
         to finish, or stop it, before using this folder",
        run_dir.display(),
        RunFolder::LOCK
    )]
    Held { run_dir: PathBuf, holder: String },
    #[error("cannot lock the run folder: {0}")]
    Io(String),
}

/// Whether two paths name one existing file or folder.
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// A new, empty folder `parent/<prefix><UTC timestamp>` (parents created), with a numeric
/// suffix when another was made there in the same second: made, not just named, so two
/// commands started at once never share one.
pub fn new_timestamped(parent: &Path, prefix: &str) -> Result<PathBuf, String> {
    std::fs::create_dir_all(parent)
        .map_err(|e| format!("cannot create {}: {e}", parent.display()))?;
    let stamp = super::provenance::folder_timestamp(SystemTime::now());
    for n in 0..1000 {
        let root = match n {
            0 => parent.join(format!("{prefix}{stamp}")),
            n => parent.join(format!("{prefix}{stamp}-{n}")),
        };
        match std::fs::create_dir(&root) {
            Ok(()) => return Ok(root),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(format!("cannot create {}: {e}", root.display())),
        }
    }
    Err(format!(
        "too many folders made in {} this second",
        parent.display()
    ))
}

/// Writes `bytes` as `path` through a temporary file of this process beside it, renamed into
/// place (and flushed to the disk first): a reader never sees half a file, two processes never
/// share a temporary (its name holds the pid), and a failure (a full disk) leaves the old file
/// and no temporary.
pub fn replace_file(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let name = path
        .file_name()
        .map_or("file".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let written = File::create(&tmp)
        .and_then(|mut f| f.write_all(bytes).and_then(|()| f.sync_all()))
        .and_then(|()| std::fs::rename(&tmp, path));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Folders made one after another within a second are each new (the second gets `-1`).
    #[test]
    fn timestamped_folders_are_made_not_shared() {
        let dir = tempfile::tempdir().unwrap();
        let made: Vec<PathBuf> = (0..3)
            .map(|_| new_timestamped(&dir.path().join("compare"), "x-").unwrap())
            .collect();
        assert!(made.iter().all(|p| p.is_dir()));
        assert!(made[0] != made[1] && made[1] != made[2] && made[0] != made[2]);
        let names: Vec<String> = made
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| n.starts_with("x-")), "{names:?}");
    }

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
    fn runs_started_in_the_same_second_get_their_own_folders() {
        let parent = tempfile::tempdir().unwrap();
        let a = RunFolder::create_in(parent.path()).unwrap();
        let b = RunFolder::create_in(parent.path()).unwrap();
        assert_ne!(a, b);
        assert!(a.root().is_dir() && b.root().is_dir());
        assert_eq!(
            a.panels("random", 7),
            a.root().join("trials/random/007/panels")
        );
    }

    #[test]
    fn a_second_lock_on_a_folder_is_refused_with_the_holder() {
        let dir = tempfile::tempdir().unwrap();
        let folder = RunFolder::at(dir.path());
        let first = folder.lock().unwrap();
        match folder.lock() {
            Err(LockError::Held { holder, .. }) => {
                assert_eq!(holder, format!("pid {}", std::process::id()))
            }
            other => panic!("{other:?}"),
        }
        drop(first);
        folder.lock().unwrap();
    }

    #[test]
    fn a_lock_file_that_is_a_link_is_refused_not_written_through() {
        let dir = tempfile::tempdir().unwrap();
        let precious = dir.path().join("precious.txt");
        std::fs::write(&precious, "results").unwrap();
        let run = dir.path().join("run");
        std::fs::create_dir(&run).unwrap();
        std::os::unix::fs::symlink(&precious, run.join(RunFolder::LOCK)).unwrap();
        match RunFolder::at(&run).lock() {
            Err(LockError::Io(m)) => assert!(m.contains("run.lock"), "{m}"),
            other => panic!("{other:?}"),
        }
        assert_eq!(std::fs::read_to_string(&precious).unwrap(), "results");
    }
}
