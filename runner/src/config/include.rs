//! `include = ["calibration/hand-eye.toml"]`: fragments merged into the experiment file before
//! the overrides, so that what a calibration measured is written once and included by every
//! experiment on that setup. A fragment adds sections and keys; a key (`section.key`) the
//! experiment sets too is refused rather than silently chosen. The run folder's `config.toml`
//! holds the merged result, so a run can be repeated without its fragments.

use super::KeyPath;
use std::path::Path;
use toml_edit::{DocumentMut, Item};

pub const KEY: &str = "include";

/// Takes `include` out of `doc` and merges the files it names (relative to `file_dir`);
/// every problem found, each naming its file.
pub fn merge_includes(doc: &mut DocumentMut, file_dir: &Path) -> Vec<(KeyPath, String)> {
    let Some(item) = doc.remove(KEY) else {
        return Vec::new();
    };
    let at = KeyPath::root().key(KEY);
    let paths: Vec<String> = match item.as_value() {
        Some(toml_edit::Value::String(s)) => vec![s.value().clone()],
        Some(toml_edit::Value::Array(a)) if a.iter().all(|v| v.is_str()) => a
            .iter()
            .filter_map(|v| v.as_str().map(str::to_string))
            .collect(),
        _ => {
            return vec![(
                at,
                "must be a file name or a list of them (TOML fragments, relative to the \
                 experiment file)"
                    .into(),
            )]
        }
    };
    let mut problems = Vec::new();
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
        for (section, item) in fragment.iter() {
            merge_section(doc, section, item, &name, &mut problems);
        }
    }
    problems
}

fn merge_section(
    doc: &mut DocumentMut,
    section: &str,
    item: &Item,
    name: &str,
    problems: &mut Vec<(KeyPath, String)>,
) {
    let both = |key: &KeyPath| {
        (
            key.clone(),
            format!("is set both in the experiment file and in included `{name}`: remove one"),
        )
    };
    let at = KeyPath::root().key(section);
    let Some(existing) = doc.get_mut(section) else {
        doc.insert(section, item.clone());
        return;
    };
    match (existing.as_table_like_mut(), item.as_table_like()) {
        (Some(into), Some(from)) => {
            for (key, value) in from.iter() {
                if into.contains_key(key) {
                    problems.push(both(&at.clone().key(key)));
                } else {
                    into.insert(key, value.clone());
                }
            }
        }
        _ => problems.push(both(&at)),
    }
}
