//! `include = ["calibration/hand-eye.toml"]`: fragments merged into the experiment file before
//! the overrides, so that what a calibration measured is written once and included by every
//! experiment on that setup. A fragment adds sections and keys; a key (`section.key`) the
//! experiment sets too is refused rather than silently chosen. The run folder's `config.toml`
//! holds the merged result, so a run can be repeated without its fragments.

use super::KeyPath;
use std::path::Path;
use toml_edit::{DocumentMut, Item};

pub const KEY: &str = "include";

/// What merging the fragments did: every problem found, each naming its file, and per
/// fragment what it set (a fragment may set any section, `[safety]` and `[arm]` included, so a
/// run says so rather than take them in silence).
#[derive(Default)]
pub struct Merged {
    pub problems: Vec<(KeyPath, String)>,
    /// "included `calibration/hand-eye.toml` sets trajectory.camera_to_base"
    pub notes: Vec<String>,
}

/// Takes `include` out of `doc` and merges the files it names (relative to `file_dir`).
pub fn merge_includes(doc: &mut DocumentMut, file_dir: &Path) -> Merged {
    let Some(item) = doc.remove(KEY) else {
        return Merged::default();
    };
    let at = KeyPath::root().key(KEY);
    let paths: Vec<String> = match item.as_value() {
        Some(toml_edit::Value::String(s)) => vec![s.value().clone()],
        Some(toml_edit::Value::Array(a)) if a.iter().all(|v| v.is_str()) => a
            .iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect(),
        _ => {
            return Merged {
                problems: vec![(
                    at,
                    "must be a file name or a list of them (TOML fragments, relative to the \
                     experiment file)"
                        .into(),
                )],
                notes: Vec::new(),
            }
        }
    };
    let mut problems = Vec::new();
    let mut notes = Vec::new();
    for name in paths {
        let path = file_dir.join(&name);
        let fragment = match std::fs::read_to_string(&path) {
            Ok(text) => text,
            Err(e) => {
                problems.push((
                    at.clone(),
                    format!("cannot read `{name}` ({}): {e}", path.display()),
                ));
                continue;
            }
        };
        let fragment: DocumentMut = match fragment.parse() {
            Ok(d) => d,
            Err(e) => {
                let e: toml_edit::TomlError = e;
                problems.push((
                    at.clone(),
                    format!("`{name}` is not valid TOML: {}", e.message().trim()),
                ));
                continue;
            }
        };
        if fragment.contains_key(KEY) {
            problems.push((
                at.clone(),
                format!("`{name}` includes files itself; only the experiment file may"),
            ));
            continue;
        }
        let mut set = Vec::new();
        for (section, item) in fragment.iter() {
            merge_section(doc, section, item, &name, &mut problems, &mut set);
        }
        if !set.is_empty() {
            notes.push(format!("included `{name}` sets {}", set.join(", ")));
        }
    }
    Merged { problems, notes }
}

fn merge_section(
    doc: &mut DocumentMut,
    section: &str,
    item: &Item,
    name: &str,
    problems: &mut Vec<(KeyPath, String)>,
    set: &mut Vec<String>,
) {
    let both = |key: &KeyPath| {
        (
            key.clone(),
            format!("is set both in the experiment file and in included `{name}`: remove one"),
        )
    };
    let at = KeyPath::root().key(section);
    let keys = |table: &dyn toml_edit::TableLike| -> Vec<String> {
        table
            .iter()
            .map(|(k, _)| format!("{section}.{k}"))
            .collect()
    };
    let Some(existing) = doc.get_mut(section) else {
        set.extend(item.as_table_like().map_or(vec![section.to_string()], keys));
        doc.insert(section, item.clone());
        return;
    };
    match (existing.as_table_like_mut(), item.as_table_like()) {
        (Some(into), Some(from)) => {
            for (key, value) in from.iter() {
                if into.contains_key(key) {
                    problems.push(both(&at.clone().key(key)));
                } else {
                    set.push(format!("{section}.{key}"));
                    into.insert(key, value.clone());
                }
            }
        }
        _ => problems.push(both(&at)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn what_a_fragment_sets_is_told_section_by_key() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join("setup.toml"),
            "[trajectory.camera_to_base]\nxyz = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]\n\n\
             [safety]\nmax_speed_m_s = 0.04\n",
        )
        .unwrap();
        let mut doc: DocumentMut = "include = \"setup.toml\"\n[trajectory]\nspeed_m_s = 0.01\n"
            .parse()
            .unwrap();
        let merged = merge_includes(&mut doc, dir.path());
        assert!(merged.problems.is_empty(), "{:?}", merged.problems);
        assert_eq!(
            merged.notes,
            ["included `setup.toml` sets trajectory.camera_to_base, safety.max_speed_m_s"]
        );
    }
}
