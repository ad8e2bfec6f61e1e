//! Bad experiment files, data-driven: each file in tests/data/bad-config starts with
//! `# expect: LINE:COL KEY | TEXT` (`-` for "no line/column" or "no key"), and loading it must
//! fail with a problem at exactly that place whose message contains TEXT.

use hairloop::config::{self, Location, Override};
use hairloop::registry::Registry;
use hairloop::run;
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
        // `check`'s strictness: the stages are built too (models, cascades, ports)
        let err = match run::prepare(&file, &[], &registry) {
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
        Location::Override("`--set experiment.trials=0`".into())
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

/// Every `--set KEY=VALUE` the READMEs show, in the order written.
fn documented_overrides() -> Vec<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut found = Vec::new();
    for doc in ["README.md", "experiments/README.md"] {
        let text = std::fs::read_to_string(root.join(doc)).unwrap();
        for (i, _) in text.match_indices("--set ") {
            let rest = text[i + "--set ".len()..].trim_start_matches('\'');
            let end = rest
                .find(|c: char| c.is_whitespace() || matches!(c, '\'' | '`' | ')' | ','))
                .unwrap_or(rest.len());
            let example = &rest[..end];
            // placeholders, not examples
            if example.contains('=') && !example.contains("KEY") && !example.contains('…') {
                found.push(example.to_string());
            }
        }
    }
    found
}

#[test]
fn every_documented_override_works_on_the_shipped_files() {
    let examples = documented_overrides();
    for wanted in [
        "method[0].selector.eps=0.4",
        "world.target=part-7-3",
        "experiment.trials=3",
    ] {
        assert!(
            examples.iter().any(|e| e == wanted),
            "{wanted} not found in {examples:?}"
        );
    }
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments");
    let files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|f| f.extension().is_some_and(|e| e == "toml"))
        .collect();
    // one thread per file: every stage of every file is built once per example
    std::thread::scope(|scope| {
        for file in &files {
            let examples = &examples;
            scope.spawn(move || every_override_on(file, examples));
        }
    });
}

/// Each documented override, one at a time, on one shipped experiment file, as `check` takes it.
fn every_override_on(file: &Path, examples: &[String]) {
    let registry = Registry::builtin();
    // the READMEs' `world.` examples are world `sim`'s options
    let text = std::fs::read_to_string(file).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let kind = |stage: &str| {
        table
            .get(stage)
            .and_then(|w| w.get("kind"))
            .and_then(|k| k.as_str())
            .unwrap_or("sim")
            .to_string()
    };
    // a file naming a serial device is checked against the emulator
    let emulator = (kind("arm") == "mycobot").then(|| {
        hairloop_mycobot::Emulator::spawn(hairloop_mycobot::EmulatorConfig::default()).unwrap()
    });
    let port = emulator
        .as_ref()
        .map(|e| Override::parse(&format!("arm.port={}", e.path().display())).unwrap());
    for example in examples {
        if kind("world") != "sim" && example.starts_with("world.") {
            continue;
        }
        let o = Override::parse(example).unwrap();
        // as `check` takes it: the stages are built too
        let overrides: Vec<Override> = port.iter().cloned().chain([o]).collect();
        run::prepare(file, &overrides, &registry)
            .unwrap_or_else(|e| panic!("--set {example} on {}: {e}", file.display()));
    }
}

#[test]
fn a_stage_table_or_option_defaults_its_kind_and_a_bare_name_takes_options() {
    let registry = Registry::builtin();
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("bare.toml");
    // no [world], no [orientation]; selectors written as bare names
    std::fs::write(
        &file,
        "[experiment]\nname = \"bare\"\n\n[[method]]\nname = \"a\"\nselector = \"root-centric\"\n",
    )
    .unwrap();
    let exp = config::load(
        &file,
        &sets(&[
            "world.target=part-7-3",
            "orientation.sigma=2.0",
            "method[0].selector.eps=0.4",
        ]),
        &registry,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(exp.file.world.kind, "sim");
    assert_eq!(exp.file.orientation.kind, "gabor");
    let selector = &exp.file.methods[0].selector;
    assert_eq!(selector.kind, "root-centric");
    assert_eq!(
        selector.options.get("eps").and_then(|v| v.as_float()),
        Some(0.4)
    );
    // an option the implementation does not have is still an error, at the override
    let err = config::load(&file, &sets(&["method[0].selector.epz=0.4"]), &registry).unwrap_err();
    assert!(err.to_string().contains("unknown field `epz`"), "{err}");
}

#[test]
fn counts_are_bounded_with_the_range_in_the_error() {
    let registry = Registry::builtin();
    for (set, says) in [
        ("experiment.threads=1000000", "must be within [0, 256]"),
        ("experiment.trials=1000000", "must be within [1, 100000]"),
        ("experiment.iterations=100000", "must be within [1, 10000]"),
        ("world.width=100000", "must be within [64, 4096]"),
        ("world.hair.strands=10000000", "must be within [1, 20000]"),
    ] {
        let err = config::load(&quickstart(), &sets(&[set]), &registry).unwrap_err();
        assert!(err.to_string().contains(says), "{set}: {err}");
    }
}

#[test]
fn an_arm_that_cannot_act_on_the_world_is_refused_unless_the_loop_is_declared_open() {
    let registry = Registry::builtin();
    let err = config::load(&quickstart(), &sets(&["arm.kind=dry-run"]), &registry).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("arm `dry-run` moves nothing") && text.contains("open_loop = true"),
        "{text}"
    );
    let exp = config::load(
        &quickstart(),
        &sets(&["arm.kind=dry-run", "experiment.open_loop=true"]),
        &registry,
    )
    .unwrap_or_else(|e| panic!("{e}"));
    assert!(exp.file.experiment.open_loop);
}

#[test]
fn the_effective_configuration_records_where_relative_paths_resolve() {
    let registry = Registry::builtin();
    let exp = config::load(&quickstart(), &[], &registry).unwrap();
    let dir = std::fs::canonicalize(quickstart().parent().unwrap()).unwrap();
    assert_eq!(exp.base_dir, dir);
    assert!(
        exp.effective_toml
            .contains(&format!("base_dir = {:?}", dir.to_str().unwrap())),
        "{}",
        exp.effective_toml
    );
    // the effective configuration, saved elsewhere, loads to the same experiment
    let tmp = tempfile::tempdir().unwrap();
    let copy = tmp.path().join("config.toml");
    std::fs::write(&copy, &exp.effective_toml).unwrap();
    let again = config::load(&copy, &[], &registry).unwrap();
    assert_eq!(again.base_dir, dir);
    assert_eq!(again.effective_toml, exp.effective_toml);
}

#[test]
fn the_oracle_needs_a_world_that_rehearses_and_a_name_that_says_oracle() {
    // a world that cannot rehearse (like a camera's): declared so, never built by `load`
    let mut registry = Registry::builtin();
    let still = hairloop_api::Plugin::new::<hairloop_api::NoOptions, dyn hairloop_api::World>(
        hairloop_api::PluginInfo::new("still", hairloop_api::StageKind::World, "frames", "0"),
        hairloop_api::Factory::World,
        |_, _| Err(hairloop_api::StageError::runtime("not built in this test")),
    )
    .with_capabilities(hairloop_api::Capabilities::scene(
        hairloop_api::Capabilities::PHYSICAL_SCENE,
    ));
    registry.add(still).unwrap();
    let oracle = |name: &str| format!("method[0].name={name}");
    let on = |world: &str, name: &str| {
        config::load(
            &quickstart(),
            &sets(&[
                &format!("world.kind={world}"),
                "method[0].selector=oracle",
                &oracle(name),
                "arm.kind=dry-run",
                "experiment.open_loop=true",
            ]),
            &registry,
        )
    };
    let text = on("still", "oracle").unwrap_err().to_string();
    assert!(
        text.contains("method[0].selector") && text.contains("world `still` cannot do"),
        "{text}"
    );
    let text = on("sim", "best").unwrap_err().to_string();
    assert!(
        text.contains("method[0].name") && text.contains("containing `oracle`"),
        "{text}"
    );
    // on the simulator, named as what it is: accepted (the loop closed by arm sim)
    let exp = config::load(
        &quickstart(),
        &sets(&["method[0].selector=oracle", &oracle("oracle-sim")]),
        &registry,
    );
    exp.unwrap_or_else(|e| panic!("{e}"));
}
