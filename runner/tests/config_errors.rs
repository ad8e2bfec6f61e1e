//! Bad experiment files, data-driven: each file in tests/data/bad-config starts with
//! `# expect: LINE:COL KEY | TEXT` (`-` for "no line/column" or "no key"), and loading it must
//! fail with a problem at exactly that place whose message contains TEXT.

use hairloop::config::{self, Location, Override};
use hairloop::registry::Registry;
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/bad-config")
}

struct Expect {
    location: Option<(usize, usize)>,
    key: String,
    text: String,
}

fn expectation(text: &str, file: &Path) -> Expect {
    let line = text.lines().next().unwrap_or_default();
    let spec = line
        .strip_prefix("# expect: ")
        .unwrap_or_else(|| panic!("{}: no `# expect:` line", file.display()));
    let (head, text) = spec.split_once(" | ").expect("`LOC KEY | TEXT`");
    let (loc, key) = head.split_once(' ').expect("`LOC KEY`");
    let location = (loc != "-").then(|| {
        let (l, c) = loc.split_once(':').unwrap();
        (l.parse().unwrap(), c.parse().unwrap())
    });
    Expect {
        location,
        key: if key == "-" {
            String::new()
        } else {
            key.to_string()
        },
        text: text.to_string(),
    }
}

#[test]
fn every_bad_file_fails_at_the_named_place() {
    let registry = Registry::builtin();
    let mut files: Vec<PathBuf> = std::fs::read_dir(data_dir())
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(
        files.len() >= 10,
        "at least ten bad files, found {}",
        files.len()
    );
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        let want = expectation(&text, &file);
        let err = match config::load(&file, &[], &registry) {
            Ok(_) => panic!("{} loaded but should fail", file.display()),
            Err(e) => e,
        };
        let found = err.problems.iter().any(|p| {
            let at = match p.location {
                Location::File { line, col } => Some((line, col)),
                _ => None,
            };
            at == want.location && p.key.to_string() == want.key && p.message.contains(&want.text)
        });
        assert!(
            found,
            "{}: wanted {:?} `{}` containing {:?}; got:\n{err}",
            file.display(),
            want.location,
            want.key,
            want.text
        );
        // the rendered message starts with file:line:col
        if let Some((l, c)) = want.location {
            assert!(
                err.to_string()
                    .contains(&format!("{}:{l}:{c}: ", file.display())),
                "{err}"
            );
        }
    }
}

#[test]
fn every_shipped_experiment_is_valid() {
    let registry = Registry::builtin();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|e| e == "toml") {
            config::load(&p, &[], &registry).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

fn quickstart() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/quickstart.toml")
}

fn sets(s: &[&str]) -> Vec<Override> {
    s.iter().map(|s| Override::parse(s).unwrap()).collect()
}

#[test]
fn overrides_change_values_and_are_blamed_for_their_errors() {
    let registry = Registry::builtin();
    let exp = config::load(
        &quickstart(),
        &sets(&[
            "experiment.trials=7",
            "method[1].name=baseline",
            "world.target=part-7-3",
        ]),
        &registry,
    )
    .unwrap();
    assert_eq!(exp.file.experiment.trials, 7);
    assert_eq!(exp.file.methods[1].name, "baseline");
    assert_eq!(
        exp.file
            .world
            .options
            .get("target")
            .and_then(|v| v.as_str()),
        Some("part-7-3")
    );
    // the saved configuration is the file with the overrides applied
    assert!(exp.effective_toml.contains("trials = 7"));

    let err = config::load(&quickstart(), &sets(&["experiment.trials=0"]), &registry).unwrap_err();
    assert_eq!(
        err.problems[0].location,
        Location::Override("experiment.trials=0".into())
    );
    assert!(
        err.to_string().contains("in `--set experiment.trials=0`"),
        "{err}"
    );

    let err = config::load(&quickstart(), &sets(&["method[5].name=x"]), &registry).unwrap_err();
    assert!(err.to_string().contains("index 5 is out of range"), "{err}");

    let err = config::load(&quickstart(), &sets(&["experiment.trails=3"]), &registry).unwrap_err();
    assert!(err.to_string().contains("unknown field `trails`"), "{err}");

    assert!(Override::parse("no-equals-sign").is_err());
}

#[test]
fn several_problems_are_reported_together() {
    let registry = Registry::builtin();
    let err = config::load(
        &quickstart(),
        &sets(&[
            "experiment.trials=0",
            "experiment.iterations=0",
            "perception.erosion=4",
        ]),
        &registry,
    )
    .unwrap_err();
    assert_eq!(err.problems.len(), 3, "{err}");
}
