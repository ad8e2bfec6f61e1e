//! The closed loop with test doubles: determinism (serial = parallel, one trial alone =
//! the same trial in a run), failures that keep the journal, and a loop that converges.

use crate::doubles;
use hairloop::config;
use hairloop::record::folder::RunFolder;
use hairloop::record::journal;
use hairloop::run::{run, RunError, RunOptions};
use hairloop::trial::{run_trial, TrialEnv, TrialJob};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

const EXPERIMENT: &str = r#"
[experiment]
name = "doubles"
trials = 3
iterations = 4
seed = 7

[world]
kind = "double"
initial = 1.5
target = 0.5

[segmenter]
kind = "double"
[aligner]
kind = "double"
[orientation]
kind = "double"

[perception]
erosion = 1

[arm]
kind = "double"

[[method]]
name = "straight"
selector = "double"

[[method]]
name = "gentle"
[method.selector]
kind = "double"
"#;

fn write_experiment(dir: &Path, extra: &str) -> PathBuf {
    let path = dir.join("doubles.toml");
    std::fs::write(&path, format!("{EXPERIMENT}\n{extra}")).unwrap();
    path
}

fn opts(out: &Path, sets: &[&str]) -> RunOptions {
    RunOptions {
        overrides: sets
            .iter()
            .map(|s| config::Override::parse(s).unwrap())
            .collect(),
        out: Some(out.to_path_buf()),
        quiet: true,
        ..Default::default()
    }
}

fn no_cancel() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}

#[test]
fn parallel_equals_serial_and_the_loop_converges() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_experiment(dir.path(), "");
    let registry = doubles::registry();
    let serial = run(
        &file,
        &opts(dir.path(), &["experiment.threads=1"]),
        &registry,
        no_cancel(),
    )
    .unwrap();
    let parallel = run(
        &file,
        &opts(dir.path(), &["experiment.threads=3"]),
        &registry,
        no_cancel(),
    )
    .unwrap();
    assert_eq!(serial.records.len(), 2 * 3 * 5);
    assert_eq!(serial.records.len(), parallel.records.len());
    for (a, b) in serial.records.iter().zip(&parallel.records) {
        assert!(a.same_result(b), "serial {a:?}\nparallel {b:?}");
    }
    // the double arm combs toward the target: every trial ends closer than it started
    for t in 0..3 {
        let rs: Vec<_> = serial
            .records
            .iter()
            .filter(|r| r.method == "straight" && r.trial == t)
            .collect();
        let (first, last) = (rs.first().unwrap(), rs.last().unwrap());
        assert!(first.score > 0.9, "initial difference {}", first.score);
        assert!(
            last.score < first.score * 0.9,
            "{} → {}",
            first.score,
            last.score
        );
        assert_eq!(last.strokes_planned, 0, "the final iteration only measures");
        assert!(first.gt_score.is_some());
    }
    // tables were written, in both formats
    for name in ["iterations", "trials", "summary"] {
        for ext in ["parquet", "csv"] {
            assert!(serial
                .run_dir
                .join("tables")
                .join(format!("{name}.{ext}"))
                .exists());
        }
    }
}

#[test]
fn one_trial_alone_replays_the_same_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_experiment(dir.path(), "");
    let registry = doubles::registry();
    let whole = run(&file, &opts(dir.path(), &[]), &registry, no_cancel()).unwrap();
    let exp = config::load(&file, &[], &registry).unwrap();
    let env = TrialEnv {
        experiment: &exp,
        registry: &registry,
        run_dir: None,
        cancel: no_cancel(),
        session: hairloop::supervise::Session::new(&exp.settings.safety, None),
    };
    let mut alone = Vec::new();
    run_trial(
        &env,
        &TrialJob {
            method: 1,
            trial: 2,
            from: 0,
        },
        &mut |r| {
            alone.push(r);
            Ok(())
        },
    )
    .unwrap();
    let within: Vec<_> = whole
        .records
        .iter()
        .filter(|r| r.method == "gentle" && r.trial == 2)
        .collect();
    assert_eq!(alone.len(), within.len());
    for (a, b) in alone.iter().zip(within) {
        assert!(a.same_result(b), "alone {a:?}\nwithin {b:?}");
    }
    // and trials differ from each other (seeded jitter)
    let t0: Vec<f64> = whole
        .records
        .iter()
        .filter(|r| r.method == "gentle" && r.trial == 0)
        .map(|r| r.score)
        .collect();
    let t2: Vec<f64> = alone.iter().map(|r| r.score).collect();
    assert_ne!(t0, t2);
}

#[test]
fn a_failing_stage_keeps_the_journal_and_names_the_place() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_experiment(dir.path(), "");
    let registry = doubles::registry();
    let o = opts(
        dir.path(),
        &["world.fail_at_capture=3", "experiment.threads=1"],
    );
    match run(&file, &o, &registry, no_cancel()) {
        Err(RunError::Failed {
            message,
            run_dir: Some(run_dir),
            ..
        }) => {
            assert!(
                message.contains("iteration 3") && message.contains("world"),
                "{message}"
            );
            assert!(message.contains("fails at capture 3"), "{message}");
            let text = std::fs::read_to_string(RunFolder::at(&run_dir).journal()).unwrap();
            let records: Vec<journal::Entry> = text
                .lines()
                .map(|l| serde_json::from_str(l).unwrap())
                .filter(|e| matches!(e, journal::Entry::Iteration(_)))
                .collect();
            assert_eq!(records.len(), 3, "the three finished iterations are kept");
            assert!(!run_dir.join("tables").exists());
        }
        other => panic!("expected a failure, got {other:?}"),
    }
}

#[test]
fn resume_refuses_a_different_configuration() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_experiment(dir.path(), "");
    let registry = doubles::registry();
    let first = run(&file, &opts(dir.path(), &[]), &registry, no_cancel()).unwrap();
    let mut o = opts(dir.path(), &["experiment.trials=4"]);
    o.resume = Some(first.run_dir.clone());
    match run(&file, &o, &registry, no_cancel()) {
        // the message shows where: the saved line and what the file gives now
        Err(RunError::Usage(m)) => assert!(
            m.contains("different configuration")
                && m.contains("of its config.toml is `trials = ")
                && m.contains("now `trials = 4`")
                && m.contains("with these --set overrides"),
            "{m}"
        ),
        other => panic!("{other:?}"),
    }
    // resuming a complete run with the same file runs nothing and rewrites equal tables
    let mut o = opts(dir.path(), &[]);
    o.resume = Some(first.run_dir.clone());
    let again = run(&file, &o, &registry, no_cancel()).unwrap();
    assert_eq!(again.records, first.records);
}

#[test]
fn save_images_writes_the_pictures_of_every_iteration() {
    let dir = tempfile::tempdir().unwrap();
    let file = write_experiment(dir.path(), "");
    let registry = doubles::registry();
    let o = opts(
        dir.path(),
        &["output.save_images=true", "experiment.trials=1"],
    );
    let outcome = run(&file, &o, &registry, no_cancel()).unwrap();
    let trial = outcome.run_dir.join("trials").join("straight").join("000");
    for i in 0..=4 {
        for what in ["current", "target-aligned", "difference"] {
            assert!(
                trial.join(format!("iter-{i:03}-{what}.png")).exists(),
                "{i} {what}"
            );
        }
    }
    // the plan overlay exists for iterations that planned (not the final measurement)
    assert!(trial.join("iter-000-plan.png").exists());
    assert!(!trial.join("iter-004-plan.png").exists());
}
