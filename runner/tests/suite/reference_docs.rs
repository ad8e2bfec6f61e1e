//! experiments/README.md carries the reference of every option, generated from the
//! declarations in the code: it must equal what the code says now, and every documented default
//! must be a value the option accepts.

use hairloop::config::reference_markdown;
use hairloop::registry::Registry;
use hairloop_api::OptionDoc;
use std::path::Path;

#[test]
fn experiments_readme_documents_every_option() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/README.md");
    let text = std::fs::read_to_string(&path).unwrap();
    let (begin, end) = ("<!-- reference:begin -->\n", "<!-- reference:end -->");
    let start = text.find(begin).expect("begin marker") + begin.len();
    let stop = text.find(end).expect("end marker");
    let expected = reference_markdown(&Registry::builtin());
    if text[start..stop] != expected {
        if std::env::var_os("HAIRLOOP_BLESS").is_some() {
            let fixed = format!("{}{expected}{}", &text[..start], &text[stop..]);
            std::fs::write(&path, fixed).unwrap();
            return;
        }
        panic!("experiments/README.md is out of date with the code: run `HAIRLOOP_BLESS=1 cargo test -p hairloop --test suite reference_docs`");
    }
}

/// The table the docs describe: every documented default at its (dotted) key.
fn documented_table(docs: &[OptionDoc]) -> toml::Table {
    let mut table = toml::Table::new();
    for d in docs.iter().filter(|d| d.default != "(required)") {
        let value: toml::Value = toml::from_str::<toml::Table>(&format!("v = {}", d.default))
            .unwrap_or_else(|e| panic!("`{}`: default `{}` is not TOML: {e}", d.key, d.default))
            .remove("v")
            .unwrap();
        let mut keys: Vec<&str> = d.key.split('.').collect();
        let last = keys.pop().unwrap();
        let mut t = &mut table;
        for k in keys {
            t = t
                .entry(k)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .unwrap();
        }
        t.insert(last.to_string(), value);
    }
    table
}

#[test]
fn every_documented_default_is_accepted() {
    let mut registry = Registry::builtin();
    for p in hairloop_example::plugins() {
        registry.add(p).unwrap();
    }
    for p in registry.plugins() {
        let table = documented_table(&p.info.options);
        let required: Vec<&str> = p
            .info
            .options
            .iter()
            .filter(|d| d.default == "(required)")
            .map(|d| d.key.as_str())
            .collect();
        match (p.validate)(&table) {
            Ok(()) => {}
            Err(hairloop_api::StageError::Options { key, .. })
                if required.contains(&key.as_str()) => {}
            Err(e) => panic!(
                "{} `{}`: its documented defaults fail: {e}",
                p.info.kind, p.info.name
            ),
        }
    }
}
