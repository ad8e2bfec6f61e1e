//! The append-only journal: one JSON line per finished iteration, flushed as it is written,
//! so a crash (even `kill -9`) loses at most the iterations in flight.

use super::IterationRecord;
use serde::{Deserialize, Serialize};
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

pub const FILE_NAME: &str = "journal.jsonl";

/// A journal line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "kebab-case")]
pub enum Entry {
    /// First line: which experiment this folder belongs to.
    Run {
        experiment: String,
        config_hash: String,
    },
    Iteration(IterationRecord),
}

pub struct Journal {
    file: File,
    path: PathBuf,
}

impl Journal {
    /// Starts a new journal in `dir`.
    pub fn create(dir: &Path, experiment: &str, config_hash: &str) -> std::io::Result<Journal> {
        let path = dir.join(FILE_NAME);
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

    /// Opens an existing journal for appending, after cutting off a torn last line (a write
    /// interrupted by a crash); returns the entries that were complete.
    pub fn reopen(dir: &Path) -> Result<(Journal, Vec<Entry>), String> {
        let path = dir.join(FILE_NAME);
        let (entries, good_len) = read_entries(&path)?;
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        file.set_len(good_len)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        file.seek(SeekFrom::End(0))
            .map_err(|e| format!("{}: {e}", path.display()))?;
        Ok((Journal { file, path }, entries))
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

/// Reads a journal: its complete entries and the byte length they end at. A last line without
/// its newline is a torn write and is left out; a bad line elsewhere is an error.
pub fn read_entries(path: &Path) -> Result<(Vec<Entry>, u64), String> {
    let file = File::open(path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    let mut reader = BufReader::new(file);
    let mut entries = Vec::new();
    let mut good_len = 0u64;
    let mut line = String::new();
    let mut number = 0;
    loop {
        line.clear();
        let n = reader
            .read_line(&mut line)
            .map_err(|e| format!("{}: {e}", path.display()))?;
        if n == 0 {
            break;
        }
        number += 1;
        if !line.ends_with('\n') {
            break; // torn tail
        }
        let entry: Entry = serde_json::from_str(line.trim_end())
            .map_err(|e| format!("{}:{number}: not a journal entry: {e}", path.display()))?;
        entries.push(entry);
        good_len += n as u64;
    }
    Ok((entries, good_len))
}

/// The iteration records of a journal's entries.
pub fn iterations(entries: &[Entry]) -> Vec<IterationRecord> {
    entries
        .iter()
        .filter_map(|e| match e {
            Entry::Iteration(r) => Some(r.clone()),
            Entry::Run { .. } => None,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_torn_last_line_is_cut_and_appending_continues() {
        let dir = tempfile::tempdir().unwrap();
        let mut j = Journal::create(dir.path(), "x", "h").unwrap();
        let rec = IterationRecord {
            method: "m".into(),
            score: 0.5,
            ..Default::default()
        };
        j.append(&Entry::Iteration(rec.clone())).unwrap();
        drop(j);
        // simulate a crash in the middle of a write
        let mut f = OpenOptions::new()
            .append(true)
            .open(dir.path().join(FILE_NAME))
            .unwrap();
        f.write_all(b"{\"type\":\"iteration\",\"meth").unwrap();
        drop(f);
        let (mut j, entries) = Journal::reopen(dir.path()).unwrap();
        assert_eq!(iterations(&entries), vec![rec.clone()]);
        let rec2 = IterationRecord {
            iteration: 1,
            ..rec.clone()
        };
        j.append(&Entry::Iteration(rec2.clone())).unwrap();
        let (entries, _) = read_entries(&dir.path().join(FILE_NAME)).unwrap();
        assert_eq!(iterations(&entries), vec![rec, rec2]);
    }
}
