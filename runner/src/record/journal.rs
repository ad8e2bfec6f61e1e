//! The append-only journal: one JSON line per finished iteration, flushed as it is written,
//! so a crash (even `kill -9`) loses at most the iterations in flight.
//!
//! A journal is verified, not trusted, when it is read back: every line must belong to this
//! experiment (its header's configuration, its methods, trials, iterations and seeds); an exact
//! repeat of a line is ignored, two different results for one iteration are refused, and a
//! malformed last line — a write cut short by a crash — is dropped with a warning.

use super::IterationRecord;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// A journal line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Entry {
    /// First line: which experiment this folder belongs to.
    Run {
        experiment: String,
        config_hash: String,
    },
    /// Boxed: a record is several times the header's size.
    Iteration(Box<IterationRecord>),
}

pub struct Journal {
    file: File,
    path: PathBuf,
}

/// What a journal must hold to belong to a run.
pub struct Expected<'a> {
    pub experiment: &'a str,
    pub config_hash: &'a str,
    pub methods: &'a [String],
    pub trials: u32,
    pub iterations: u32,
    /// The seed of a (method, trial).
    pub seed: &'a dyn Fn(&str, u32) -> u64,
}

/// A journal's verified content.
#[derive(Debug, Default)]
pub struct Verified {
    /// One record per (method, trial, iteration), in journal order.
    pub records: Vec<IterationRecord>,
    /// What was dropped or ignored, to tell the user.
    pub warnings: Vec<String>,
    /// Bytes of the journal up to its last good line (a dropped tail is cut on reopening).
    good_len: u64,
}

/// Why a journal cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// Reading or writing failed (the journal may be fine).
    #[error("{0}")]
    Io(String),
    /// The journal's content is not this run's: resuming would mix results.
    #[error("{0}")]
    Refused(String),
}

impl Journal {
    /// Starts a new journal at `path` (`RunFolder::journal`).
    pub fn create(path: &Path, experiment: &str, config_hash: &str) -> std::io::Result<Journal> {
        let path = path.to_path_buf();
        let file = OpenOptions::new()
            .create_new(true)
            .write(true)
            .open(&path)?;
        let mut j = Journal { file, path };
        j.append(&Entry::Run {
            experiment: experiment.into(),
            config_hash: config_hash.into(),
        })?;
        Ok(j)
    }

    /// Opens an existing journal for appending after verifying it; a dropped last line is cut
    /// off so that appending continues after the last good one.
    pub fn reopen(
        path: &Path,
        expected: &Expected<'_>,
    ) -> Result<(Journal, Verified), JournalError> {
        let path = path.to_path_buf();
        let verified = load(&path, expected)?;
        let io = |e: std::io::Error| JournalError::Io(format!("{}: {e}", path.display()));
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(io)?;
        file.set_len(verified.good_len).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        Ok((Journal { file, path }, verified))
    }

    pub fn append(&mut self, entry: &Entry) -> std::io::Result<()> {
        let mut line = serde_json::to_string(entry).expect("journal entries serialize");
        line.push('\n');
        self.file.write_all(line.as_bytes())?;
        self.file.sync_data()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Reads and verifies the journal at `path`.
pub fn load(path: &Path, expected: &Expected<'_>) -> Result<Verified, JournalError> {
    let Lines {
        entries: lines,
        good_len,
        mut warnings,
    } = read_lines(path)?;
    let at = |n: usize| format!("{}:{n}", path.display());
    let refuse = |n: usize, what: String| {
        JournalError::Refused(format!(
            "{}: {what}; this journal cannot be resumed — start a new run",
            at(n)
        ))
    };
    let mut lines = lines.into_iter();
    match lines.next() {
        Some((
            _,
            Entry::Run {
                experiment,
                config_hash,
            },
        )) if experiment == expected.experiment && config_hash == expected.config_hash => {}
        Some((n, Entry::Run { experiment, .. })) => {
            return Err(refuse(
                n,
                format!(
                    "the journal belongs to another configuration (experiment `{experiment}`); \
                     resume with the file and overrides the run was started with"
                ),
            ))
        }
        Some((n, Entry::Iteration(_))) => {
            return Err(refuse(n, "the journal has no header line".into()))
        }
        None => return Err(refuse(1, "the journal is empty".into())),
    }
    let mut seen: BTreeMap<(String, u32, u32), (usize, usize)> = BTreeMap::new();
    let mut records: Vec<IterationRecord> = Vec::new();
    let mut repeats = 0;
    for (n, entry) in lines {
        let r = match entry {
            Entry::Run { experiment, .. } => {
                return Err(refuse(
                    n,
                    format!("a second header (of experiment `{experiment}`): two journals joined"),
                ))
            }
            Entry::Iteration(r) => *r,
        };
        if !expected.methods.contains(&r.method)
            || r.trial >= expected.trials
            || r.iteration > expected.iterations
        {
            return Err(refuse(
                n,
                format!(
                    "method `{}`, trial {}, iteration {} is not part of this experiment ({} \
                     trials × {} iterations of {})",
                    r.method,
                    r.trial,
                    r.iteration,
                    expected.trials,
                    expected.iterations,
                    expected.methods.join(", ")
                ),
            ));
        }
        let seed = (expected.seed)(&r.method, r.trial);
        if r.seed != seed {
            return Err(refuse(
                n,
                format!(
                    "method `{}`, trial {} has seed {}, but this experiment's is {seed}: an \
                     entry from another experiment or seed",
                    r.method, r.trial, r.seed
                ),
            ));
        }
        let key = (r.method.clone(), r.trial, r.iteration);
        match seen.get(&key) {
            Some(&(first, index)) => {
                if !records[index].same_result(&r) {
                    return Err(refuse(
                        n,
                        format!(
                            "method `{}`, trial {}, iteration {} differs from line {first}, \
                             which records the same iteration",
                            r.method, r.trial, r.iteration
                        ),
                    ));
                }
                repeats += 1;
            }
            None => {
                seen.insert(key, (n, records.len()));
                records.push(r);
            }
        }
    }
    if repeats > 0 {
        warnings.push(format!(
            "{}: {repeats} repeated line(s) ignored (each equals an earlier one)",
            path.display()
        ));
    }
    Ok(Verified {
        records,
        warnings,
        good_len,
    })
}

/// A journal's parsed lines.
struct Lines {
    /// Each good line with its (1-based) number.
    entries: Vec<(usize, Entry)>,
    /// The byte length the good lines end at.
    good_len: u64,
    /// A note for a dropped last line.
    warnings: Vec<String>,
}

/// Reads a journal's lines. A last line without its newline is a write a crash cut short
/// (each entry is written with its newline in one call) and is dropped; a line with its
/// newline that is not an entry was written or edited by something else: an error, the last
/// line too, and the file stays as it is.
fn read_lines(path: &Path) -> Result<Lines, JournalError> {
    let io = |e: std::io::Error| JournalError::Io(format!("cannot read {}: {e}", path.display()));
    let file = match File::open(path) {
        Ok(f) => f,
        // no journal is nothing to resume, however often one tries
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(JournalError::Refused(format!(
                "{} does not exist: this folder has no journal to resume — start a new run",
                path.display()
            )))
        }
        Err(e) => return Err(io(e)),
    };
    let mut reader = BufReader::new(file);
    let mut raw: Vec<(usize, Vec<u8>)> = Vec::new();
    let mut buf = Vec::new();
    let mut number = 0;
    loop {
        buf.clear();
        if reader.read_until(b'\n', &mut buf).map_err(io)? == 0 {
            break;
        }
        number += 1;
        raw.push((number, buf.clone()));
    }
    let mut lines = Vec::new();
    let mut good_len = 0u64;
    let mut warnings = Vec::new();
    for (n, bytes) in raw {
        // only the last line can lack its newline
        if !bytes.ends_with(b"\n") {
            warnings.push(format!(
                "{}:{n}: the last line is incomplete (a write cut short) and is dropped; \
                 its iteration runs again",
                path.display()
            ));
            break;
        }
        let parsed = std::str::from_utf8(&bytes)
            .map_err(|e| e.to_string())
            .and_then(|t| serde_json::from_str::<Entry>(t.trim_end()).map_err(|e| e.to_string()));
        match parsed {
            Ok(entry) => {
                good_len += bytes.len() as u64;
                lines.push((n, entry));
            }
            Err(e) => {
                return Err(JournalError::Refused(format!(
                    "{}:{n}: not a journal entry ({e}); this journal cannot be resumed — start \
                     a new run",
                    path.display()
                )))
            }
        }
    }
    Ok(Lines {
        entries: lines,
        good_len,
        warnings,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seed(method: &str, trial: u32) -> u64 {
        method.len() as u64 * 100 + trial as u64
    }

    fn methods() -> Vec<String> {
        vec!["m".into(), "other".into()]
    }

    fn expected(methods: &[String]) -> Expected<'_> {
        Expected {
            experiment: "x",
            config_hash: "h",
            methods,
            trials: 2,
            iterations: 3,
            seed: &seed,
        }
    }

    fn rec(trial: u32, iteration: u32, score: f64) -> IterationRecord {
        IterationRecord {
            method: "m".into(),
            trial,
            iteration,
            seed: seed("m", trial),
            score,
            ..Default::default()
        }
    }

    /// A journal with these records after its header, and extra raw text at the end.
    fn journal(records: &[IterationRecord], tail: &str) -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let mut j = Journal::create(&journal_of(&dir), "x", "h").unwrap();
        for r in records {
            j.append(&Entry::Iteration(Box::new(r.clone()))).unwrap();
        }
        drop(j);
        let mut f = OpenOptions::new()
            .append(true)
            .open(journal_of(&dir))
            .unwrap();
        f.write_all(tail.as_bytes()).unwrap();
        dir
    }

    fn journal_of(dir: &tempfile::TempDir) -> PathBuf {
        crate::record::folder::RunFolder::at(dir.path()).journal()
    }

    fn refused(dir: &tempfile::TempDir) -> String {
        let m = methods();
        match Journal::reopen(&journal_of(dir), &expected(&m)) {
            Err(JournalError::Refused(msg)) => msg,
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("accepted"),
        }
    }

    #[test]
    fn a_torn_last_line_is_dropped_and_appending_continues() {
        for tail in ["{\"type\":\"iteration\",\"meth", "{\"type\":\"itera}"] {
            let dir = journal(&[rec(0, 0, 0.5)], tail);
            let m = methods();
            let (mut j, v) = Journal::reopen(&journal_of(&dir), &expected(&m)).unwrap();
            assert_eq!(v.records, vec![rec(0, 0, 0.5)]);
            assert!(
                v.warnings[0].contains(":3: the last line is incomplete"),
                "{v:?}"
            );
            j.append(&Entry::Iteration(Box::new(rec(0, 1, 0.4))))
                .unwrap();
            let again = load(&journal_of(&dir), &expected(&m)).unwrap();
            assert_eq!(again.records, vec![rec(0, 0, 0.5), rec(0, 1, 0.4)]);
            assert!(again.warnings.is_empty(), "{:?}", again.warnings);
        }
    }

    /// A whole last line (its newline written) that is not an entry is no torn write:
    /// refused like any other line, and the file is left alone.
    #[test]
    fn a_malformed_complete_last_line_is_refused_not_dropped() {
        let tail = "{\"type\":\"itera}\n";
        let dir = journal(&[rec(0, 0, 0.5)], tail);
        let before = std::fs::read(journal_of(&dir)).unwrap();
        let msg = refused(&dir);
        assert!(msg.contains(":3: not a journal entry"), "{msg}");
        assert_eq!(std::fs::read(journal_of(&dir)).unwrap(), before);
    }

    #[test]
    fn a_repeated_line_is_ignored_and_a_conflicting_one_refused() {
        let mut timed = rec(0, 1, 0.4);
        timed.timing.plan_ms = 9.0; // timing aside, the same result
        let dir = journal(&[rec(0, 0, 0.5), rec(0, 1, 0.4), timed], "");
        let m = methods();
        let v = load(&journal_of(&dir), &expected(&m)).unwrap();
        assert_eq!(v.records, vec![rec(0, 0, 0.5), rec(0, 1, 0.4)]);
        assert!(
            v.warnings[0].contains("1 repeated line"),
            "{:?}",
            v.warnings
        );

        let dir = journal(&[rec(0, 0, 0.5), rec(0, 1, 0.4), rec(0, 1, 0.3)], "");
        let msg = refused(&dir);
        assert!(
            msg.contains(":4: method `m`, trial 0, iteration 1 differs from line 3"),
            "{msg}"
        );
    }

    #[test]
    fn foreign_entries_are_refused_with_their_line() {
        let mut other_seed = rec(1, 0, 0.5);
        other_seed.seed = 7;
        let msg = refused(&journal(&[rec(0, 0, 0.5), other_seed], ""));
        assert!(msg.contains(":3: method `m`, trial 1 has seed 7"), "{msg}");

        let mut other_method = rec(0, 0, 0.5);
        other_method.method = "nope".into();
        let msg = refused(&journal(&[other_method], ""));
        assert!(
            msg.contains(":2: method `nope`, trial 0, iteration 0 is not part"),
            "{msg}"
        );

        let msg = refused(&journal(&[rec(5, 0, 0.5)], ""));
        assert!(msg.contains("trial 5"), "{msg}");

        let header = "{\"type\":\"run\",\"experiment\":\"y\",\"config_hash\":\"z\"}\n";
        let msg = refused(&journal(&[rec(0, 0, 0.5)], &format!("{header}{header}")));
        assert!(msg.contains(":3: a second header"), "{msg}");

        let msg = refused(&journal(&[], "garbage\n{\"type\":\"run\"}\n"));
        assert!(msg.contains(":2: not a journal entry"), "{msg}");
    }

    #[test]
    fn another_configurations_journal_is_refused() {
        let dir = journal(&[], "");
        let m = methods();
        let mut other = expected(&m);
        other.config_hash = "different";
        match Journal::reopen(&journal_of(&dir), &other) {
            Err(JournalError::Refused(msg)) => {
                assert!(
                    msg.contains(":1: the journal belongs to another configuration"),
                    "{msg}"
                )
            }
            _ => panic!("accepted"),
        }
    }
}
