//! The built binary, end to end: exit codes, `list`, `check`, and a real run killed with
//! SIGKILL mid-way and resumed, whose final tables equal an uninterrupted run's.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hairloop"))
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn run(args: &[&str]) -> Output {
    bin().args(args).current_dir(repo()).output().unwrap()
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exited, not killed")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn exit_codes() {
    let bad = run(&["check", "tests/data/bad-config/trials-zero.toml"]);
    assert_eq!(code(&bad), 2);
    assert!(
        stderr(&bad).contains("trials-zero.toml:4:1: `experiment.trials`"),
        "{}",
        stderr(&bad)
    );

    let missing = run(&["run", "no/such/experiment.toml"]);
    assert_eq!(code(&missing), 2);
    assert!(
        stderr(&missing).contains("cannot read the experiment file"),
        "{}",
        stderr(&missing)
    );

    assert_eq!(
        code(&run(&["frobnicate"])),
        2,
        "unknown subcommand is a usage error"
    );
    assert_eq!(
        code(&run(&[
            "run",
            "experiments/quickstart.toml",
            "--set",
            "nonsense"
        ])),
        2
    );

    let ok = run(&[
        "check",
        "experiments/quickstart.toml",
        "experiments/paper-table1.toml",
    ]);
    assert_eq!(code(&ok), 0, "{}", stderr(&ok));

    // a run that cannot create its folder is a runtime failure
    let blocked = tempfile::tempdir().unwrap();
    let file = blocked.path().join("file");
    std::fs::write(&file, "").unwrap();
    let o = run(&[
        "run",
        "experiments/quickstart.toml",
        "--quiet",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(stderr(&o).starts_with("error: "), "{}", stderr(&o));

    let o = run(&["report", "no/such/run"]);
    assert_eq!(code(&o), 1);
}

#[test]
fn list_shows_every_stage_kind() {
    let o = run(&["list"]);
    assert_eq!(code(&o), 0);
    let text = String::from_utf8_lossy(&o.stdout);
    for kind in [
        "world:",
        "segmenter:",
        "aligner:",
        "orientation:",
        "selector:",
        "arm:",
    ] {
        assert!(text.contains(kind), "{text}");
    }
    for name in ["root-centric", "random", "gabor", "landmarks"] {
        assert!(text.contains(name), "{text}");
    }
}

/// A small, quick experiment on the simulated mannequin.
const SMALL: &[&str] = &[
    "--set",
    "experiment.trials=2",
    "--set",
    "experiment.iterations=6",
    "--set",
    "experiment.threads=2",
    "--quiet",
];

fn only_run_dir(parent: &Path) -> PathBuf {
    let exp = parent.join("quickstart");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&exp)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.pop().unwrap()
}

/// A CSV table without its timing columns.
fn table_without_timing(run_dir: &Path, name: &str) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(run_dir.join("tables").join(format!("{name}.csv"))).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !header[i].starts_with("t_"))
        .collect();
    std::iter::once(header.join(","))
        .chain(lines.map(str::to_string))
        .map(|l| {
            let cells: Vec<String> = l.split(',').map(str::to_string).collect();
            keep.iter().map(|&i| cells[i].clone()).collect()
        })
        .collect()
}

fn journal_iterations(run_dir: &Path) -> usize {
    std::fs::read_to_string(run_dir.join("journal.jsonl"))
        .map(|t| {
            t.lines()
                .filter(|l| l.contains("\"type\":\"iteration\""))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn killed_run_resumes_to_the_same_tables() {
    let tmp = tempfile::tempdir().unwrap();
    let killed_out = tmp.path().join("killed");
    let whole_out = tmp.path().join("whole");

    let mut args = vec![
        "run",
        "experiments/quickstart.toml",
        "--out",
        killed_out.to_str().unwrap(),
    ];
    args.extend_from_slice(SMALL);
    let mut child = bin()
        .args(&args)
        .current_dir(repo())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // wait until some iterations are journaled, then SIGKILL
    let start = Instant::now();
    loop {
        let journaled = std::fs::read_dir(killed_out.join("quickstart"))
            .ok()
            .and_then(|mut d| d.next())
            .map(|e| journal_iterations(&e.unwrap().path()))
            .unwrap_or(0);
        if journaled >= 5 {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the run ended ({status}) before it could be killed");
        }
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "the run made no progress"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    let run_dir = only_run_dir(&killed_out);
    let before = journal_iterations(&run_dir);
    assert!(
        before < 2 * 2 * 7,
        "killed before the end ({before} iterations)"
    );
    assert!(!run_dir.join("tables").join("summary.csv").exists());

    let mut resume = vec![
        "run",
        "experiments/quickstart.toml",
        "--resume",
        run_dir.to_str().unwrap(),
    ];
    resume.extend_from_slice(SMALL);
    let o = run(&resume);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        journal_iterations(&run_dir),
        2 * 2 * 7,
        "every iteration journaled once"
    );

    let mut whole = vec![
        "run",
        "experiments/quickstart.toml",
        "--out",
        whole_out.to_str().unwrap(),
    ];
    whole.extend_from_slice(SMALL);
    let o = run(&whole);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let whole_dir = only_run_dir(&whole_out);

    for name in ["iterations", "trials", "summary", "comparison"] {
        assert_eq!(
            table_without_timing(&run_dir, name),
            table_without_timing(&whole_dir, name),
            "table {name}"
        );
    }
    // the run folder is complete and self-describing
    for f in [
        "config.toml",
        "resolved.toml",
        "provenance.json",
        "journal.jsonl",
        "tables/iterations.parquet",
    ] {
        assert!(run_dir.join(f).exists(), "{f}");
    }
    assert!(std::fs::read_dir(&run_dir).unwrap().any(|e| e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with("provenance.resume-")));
    // the resumed run's report is complete: the same as the uninterrupted run's, but for the
    // lines naming the folder and the start time
    let report_lines = |dir: &Path| -> Vec<String> {
        std::fs::read_to_string(dir.join("report.md"))
            .unwrap()
            .lines()
            .filter(|l| !l.starts_with("- folder:") && !l.starts_with("- started"))
            .map(str::to_string)
            .collect()
    };
    let resumed_md = report_lines(&run_dir);
    assert_eq!(resumed_md, report_lines(&whole_dir));
    let md = resumed_md.join("\n");
    for needle in [
        "| root-centric | 2 |",
        "| random | 2 |",
        "Mann–Whitney",
        "plots/boxplot.png",
    ] {
        assert!(md.contains(needle), "{needle} missing from\n{md}");
    }
    let plots = |dir: &Path| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir.join("plots"))
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect();
        v.sort();
        v
    };
    let resumed_plots = plots(&run_dir);
    let names: Vec<&str> = resumed_plots.iter().map(|p| p.0.as_str()).collect();
    assert_eq!(
        names,
        [
            "boxplot.png",
            "boxplot.svg",
            "convergence.png",
            "convergence.svg",
            "panels-00-root-centric.png",
            "panels-01-random.png"
        ]
    );
    assert!(resumed_plots == plots(&whole_dir), "plots differ");
    assert!(run_dir.join("report.html").exists());

    let report = run(&["report", run_dir.to_str().unwrap()]);
    assert_eq!(code(&report), 0);
    assert!(String::from_utf8_lossy(&report.stdout).contains("root-centric"));
}

#[test]
fn sim_render_then_orient_and_diff_photos() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = |name: &str| tmp.path().join(name);
    for (style, out) in [("natural", "natural"), ("part-5-5", "part")] {
        let o = run(&[
            "sim",
            "render",
            "--style",
            style,
            "--seed",
            "2",
            "--out",
            dir(out).to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        for f in [
            "rgb.png",
            "depth.png",
            "mask.png",
            "orientation.png",
            "landmarks.json",
            "intrinsics.json",
        ] {
            assert!(dir(out).join(f).exists(), "{f}");
        }
    }
    let bad = run(&[
        "sim",
        "render",
        "--style",
        "mohawk",
        "--out",
        dir("x").to_str().unwrap(),
    ]);
    assert_eq!(
        code(&bad),
        2,
        "an unknown style is a usage error: {}",
        stderr(&bad)
    );

    let natural = dir("natural").join("rgb.png");
    let part = dir("part").join("rgb.png");
    let picture = dir("orient.png");
    let o = run(&[
        "orient",
        natural.to_str().unwrap(),
        "--mask",
        dir("natural").join("mask.png").to_str().unwrap(),
        "--out",
        picture.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let npy = std::fs::read(picture.with_extension("npy")).unwrap();
    assert!(npy.starts_with(b"\x93NUMPY"));
    assert!(String::from_utf8_lossy(&npy[..128]).contains("(512, 512, 2)"));

    // a style compared with itself scores less than with another style
    let score = |target: &Path, mask: &Path| {
        let o = run(&[
            "diff",
            natural.to_str().unwrap(),
            target.to_str().unwrap(),
            "--current-mask",
            dir("natural").join("mask.png").to_str().unwrap(),
            "--target-mask",
            mask.to_str().unwrap(),
            "--erosion",
            "5",
            "--out",
            dir("diff.png").to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        text.split_whitespace()
            .next()
            .unwrap()
            .parse::<f64>()
            .unwrap()
    };
    let same = score(&natural, &dir("natural").join("mask.png"));
    let other = score(&part, &dir("part").join("mask.png"));
    assert!(same < 0.05, "identical photos score {same}");
    assert!(
        other > same + 0.2,
        "natural vs part-5-5 {other} vs itself {same}"
    );
    assert!(dir("diff.png").exists());

    let missing = run(&[
        "diff",
        "no/such.png",
        part.to_str().unwrap(),
        "--out",
        dir("d.png").to_str().unwrap(),
    ]);
    assert_eq!(code(&missing), 1);
    assert!(
        stderr(&missing).contains("no/such.png"),
        "{}",
        stderr(&missing)
    );
}
