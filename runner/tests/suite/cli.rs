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
    // a board's options are checked before any image is read: ChArUco options on a
    // chessboard, and a side no printed board has
    for (board, says) in [
        (
            &["--board", "9x6", "--dictionary", "5x5_100"][..],
            "describe a ChArUco board",
        ),
        (&["--board", "4294967295x4294967294"], "no printed board"),
        (
            &["--charuco", "500x5", "--marker-mm", "10"],
            "no printed board",
        ),
    ] {
        let mut args = vec!["calibrate", "camera", "none.png", "--square-mm", "25"];
        args.extend_from_slice(board);
        args.extend(["--out", "never-written.json"]);
        let o = run(&args);
        assert_eq!(code(&o), 2, "{board:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{board:?}: {}", stderr(&o));
    }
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
    assert!(
        stdout(&ok).contains("quickstart.toml: ok (2 methods × 3 trials × 5 iterations)"),
        "{}",
        stdout(&ok)
    );
    let one = run(&[
        "check",
        "experiments/quickstart.toml",
        "--set",
        "experiment.trials=1",
        "--set",
        "experiment.iterations=1",
    ]);
    assert!(
        stdout(&one).contains("ok (2 methods × 1 trial × 1 iteration)"),
        "{}",
        stdout(&one)
    );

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

    // a path that is no run folder is a usage error, as for `run --resume`
    let o = run(&["report", "no/such/run"]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("no/such/run is not a run folder"),
        "{}",
        stderr(&o)
    );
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
    // the same machine: no word about instruction sets
    assert!(
        !stderr(&o).contains("began on a processor"),
        "{}",
        stderr(&o)
    );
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
            "panels-01-random.png",
            "validity-00.png",
            "validity-00.svg"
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
    // a world option that only an experiment's loop reads would be ignored: refused
    let ignored = run(&[
        "sim",
        "render",
        "--style",
        "natural",
        "--set",
        "initial=part-7-3",
        "--out",
        dir("y").to_str().unwrap(),
    ]);
    assert_eq!(code(&ignored), 2, "{}", stderr(&ignored));
    assert!(stderr(&ignored).contains("draws the one --style names"));

    let natural = dir("natural").join("rgb.png");
    let part = dir("part").join("rgb.png");
    let picture = dir("orient.png");
    let orient = |out: &Path| {
        run(&[
            "orient",
            natural.to_str().unwrap(),
            "--mask",
            dir("natural").join("mask.png").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    let o = orient(&picture);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let npy = std::fs::read(picture.with_extension("npy")).unwrap();
    assert!(npy.starts_with(b"\x93NUMPY"));
    assert!(String::from_utf8_lossy(&npy[..128]).contains("(512, 512, 2)"));
    // the data: (angle, confidence) per pixel after the header, angles in [0, π) for the
    // bank's undirected field, confidences in [0, 1], hair found inside the eroded mask
    let start = 10 + u16::from_le_bytes([npy[8], npy[9]]) as usize;
    assert_eq!(npy.len() - start, 512 * 512 * 8);
    let values: Vec<f32> = npy[start..]
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    let (angles, confidences): (Vec<f32>, Vec<f32>) =
        values.chunks_exact(2).map(|p| (p[0], p[1])).unzip();
    assert!(angles
        .iter()
        .all(|a| (0.0..std::f32::consts::PI).contains(a)));
    assert!(confidences.iter().all(|c| (0.0..=1.0).contains(c)));
    let some = |t: f32| confidences.iter().filter(|&&c| c > t).count();
    assert!(
        some(0.2) > 1_000,
        "{} {} {}",
        some(0.0),
        some(0.1),
        some(0.2)
    );

    // --out names a picture, checked before any work: another format is a usage error that
    // writes nothing and leaves the field of an earlier run with that name alone
    let earlier = std::fs::read(picture.with_extension("npy")).unwrap();
    for out in ["field.npy", "field.txt", "orient.bmp"] {
        let o = orient(&dir(out));
        assert_eq!(code(&o), 2, "{out}: {}", stderr(&o));
        assert!(
            stderr(&o).contains(&format!("{out}: the picture is written as PNG or JPEG")),
            "{out}: {}",
            stderr(&o)
        );
        assert!(!dir(out).exists() && !dir("field.npy").exists(), "{out}");
    }
    assert_eq!(
        std::fs::read(picture.with_extension("npy")).unwrap(),
        earlier
    );
    // nor may it overwrite an input (the mask, here) with the picture
    let mask = dir("natural").join("mask.png");
    let before = std::fs::read(&mask).unwrap();
    let o = orient(&mask);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("is an input of this command"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read(&mask).unwrap(), before);
    // a segmenter beside the mask file that replaces it would be ignored: refused
    let o = run(&[
        "orient",
        natural.to_str().unwrap(),
        "--mask",
        mask.to_str().unwrap(),
        "--segmenter",
        "color",
        "--out",
        dir("ignored.png").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(stderr(&o).contains("have no effect"), "{}", stderr(&o));
    // a mask without hair is an error, not a field of zeros
    let size = hairloop::image_io::read_mask(&mask).unwrap();
    let black = hairloop_api::Grid::new(size.width(), size.height(), 0u8);
    hairloop::image_io::write_gray(&dir("black.png"), &black).unwrap();
    let o = run(&[
        "orient",
        natural.to_str().unwrap(),
        "--mask",
        dir("black.png").to_str().unwrap(),
        "--out",
        dir("empty.png").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    assert!(stderr(&o).contains("0 px after the"), "{}", stderr(&o));
    assert!(!dir("empty.png").exists() && !dir("empty.npy").exists());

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

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

#[test]
fn nothing_to_score_is_an_error_not_a_difference_of_zero() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // a 64×64 image is too small for the 15×15 erosion: once `final_mean 0.0`, `mask_px 0`
    let o = run(&[
        "run",
        "experiments/quickstart.toml",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "world.width=64",
        "--set",
        "world.height=64",
        "--set",
        "experiment.trials=2",
        "--set",
        "experiment.iterations=2",
    ]);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("nothing to score") && e.contains("too small for the erosion"),
        "{e}"
    );
    // deterministic: resuming would fail the same way, so it is not advised
    assert!(!e.contains("--resume"), "{e}");
    assert!(!stdout(&o).contains("0.0"), "{}", stdout(&o));

    // a photo compared with an erosion that leaves nothing: once `0.0000 rad`
    let frame = tmp.path().join("frame");
    let r = run(&[
        "sim",
        "render",
        "--style",
        "natural",
        "--out",
        frame.to_str().unwrap(),
    ]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    let rgb = frame.join("rgb.png");
    let o = run(&[
        "diff",
        rgb.to_str().unwrap(),
        rgb.to_str().unwrap(),
        "--current-mask",
        frame.join("mask.png").to_str().unwrap(),
        "--target-mask",
        frame.join("mask.png").to_str().unwrap(),
        "--erosion",
        "255",
        "--out",
        tmp.path().join("d.png").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 1, "{}", stdout(&o));
    assert!(stderr(&o).contains("nothing to score"), "{}", stderr(&o));
    assert!(stdout(&o).is_empty(), "no score printed: {}", stdout(&o));
}

#[test]
fn check_is_as_strict_as_run_and_a_refused_run_leaves_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    let long = format!("method[0].name={}", "m".repeat(300));
    for set in [
        "method[0].name=..",
        "method[0].name=.",
        long.as_str(),
        "orientation={ kind = \"onnx\", model = \"no-such.onnx\" }",
        "aligner={ kind = \"haar\", face_cascade = \"no-such.xml\" }",
        "arm={ kind = \"mycobot\", port = \"/dev/no-such-port\" }",
        "arm.kind=dry-run",
        "experiment.threads=1000000",
    ] {
        let mut sets = vec!["--set", set];
        if set.starts_with("arm={") {
            sets.extend(["--set", "experiment.open_loop=true"]);
        }
        let mut check = vec!["check", "experiments/quickstart.toml"];
        check.extend(&sets);
        let c = run(&check);
        assert_eq!(code(&c), 2, "check --set {set}: {}", stderr(&c));
        let mut args = vec!["run", "experiments/quickstart.toml", "--quiet", "--out"];
        args.push(out.to_str().unwrap());
        args.extend(&sets);
        let r = run(&args);
        assert_eq!(code(&r), 2, "run --set {set}: {}", stderr(&r));
        assert_eq!(
            stderr(&c).lines().next(),
            stderr(&r).lines().next(),
            "check and run refuse alike"
        );
        assert!(!out.exists(), "run --set {set} left {out:?} behind");
    }
}

/// A finished tiny run into `out`, returning its folder.
fn tiny_run(out: &Path) -> PathBuf {
    let o = run(&[
        "run",
        "experiments/quickstart.toml",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        "experiment.trials=1",
        "--set",
        "experiment.iterations=1",
        "--set",
        "report.panels=false",
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    only_run_dir(out)
}

fn resume(run_dir: &Path) -> Output {
    run(&[
        "run",
        "experiments/quickstart.toml",
        "--quiet",
        "--resume",
        run_dir.to_str().unwrap(),
        "--set",
        "experiment.trials=1",
        "--set",
        "experiment.iterations=1",
        "--set",
        "report.panels=false",
    ])
}

#[test]
fn the_journal_is_verified_on_resume_and_a_folder_has_one_writer() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tiny_run(&tmp.path().join("out"));
    let journal = dir.join("journal.jsonl");
    let text = std::fs::read_to_string(&journal).unwrap();
    let lines: Vec<&str> = text.lines().collect();

    // a resumed run stays in its folder: an --out beside --resume is refused, not ignored
    let o = run(&[
        "run",
        "experiments/quickstart.toml",
        "--resume",
        dir.to_str().unwrap(),
        "--out",
        tmp.path().join("elsewhere").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(stderr(&o).contains("cannot be used with"), "{}", stderr(&o));

    // a repeated line is ignored, with a note
    std::fs::write(&journal, format!("{text}{}\n", lines[1])).unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 repeated line(s) ignored"),
        "{}",
        stderr(&o)
    );
    let iterations = table_without_timing(&dir, "iterations");
    assert_eq!(iterations.len(), 1 + 2 * 2, "no row twice: {iterations:?}");

    // a line of another seed is refused with its line number, and no resume is advised
    let at = lines[1].find("\"seed\":").unwrap() + "\"seed\":".len();
    let digits = lines[1][at..].find(|c: char| !c.is_ascii_digit()).unwrap();
    let foreign = format!("{}7{}", &lines[1][..at], &lines[1][at + digits..]);
    std::fs::write(&journal, format!("{text}{foreign}\n")).unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains(&format!("journal.jsonl:{}:", lines.len() + 1)),
        "{e}"
    );
    assert!(e.contains("another experiment or seed"), "{e}");
    assert!(!e.contains("continue with"), "{e}");

    // a whole last line that is no entry is refused, the journal left as it is
    let edited = format!("{text}{{\"type\":\"iter\n");
    std::fs::write(&journal, &edited).unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!(
            "journal.jsonl:{}: not a journal entry",
            lines.len() + 1
        )),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(&journal).unwrap(), edited);

    // a last line without its newline (a crash mid-write) is dropped, and the run completes;
    // a lost provenance.json is said, not passed over
    std::fs::write(&journal, format!("{text}{{\"type\":\"iter")).unwrap();
    std::fs::remove_file(dir.join("provenance.json")).unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("the last line is incomplete")
            && stderr(&o).contains("provenance.json is missing or unreadable"),
        "{}",
        stderr(&o)
    );
    assert_eq!(std::fs::read_to_string(&journal).unwrap(), text);

    // a folder another process holds is refused, naming the holder
    let held = hairloop::record::folder::RunFolder::at(&dir)
        .lock()
        .unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!(
            "in use by another hairloop process (pid {}",
            std::process::id()
        )),
        "{}",
        stderr(&o)
    );
    drop(held);
    assert_eq!(code(&resume(&dir)), 0);

    // a replayed iteration that differs from its journal entry (another build or processor
    // computes otherwise; here an edited score) is said whatever the terminal, and recorded
    let text = std::fs::read_to_string(&journal).unwrap();
    let entries: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let method = entries.iter().find(|v| v["type"] == "iteration").unwrap()["method"].clone();
    let of_it = |v: &serde_json::Value, i: u64| {
        v["type"] == "iteration" && v["method"] == method && v["iteration"] == i
    };
    let cut: Vec<String> = entries
        .iter()
        .filter(|v| !of_it(v, 1))
        .map(|v| {
            let mut v = v.clone();
            if of_it(&v, 0) {
                v["score"] = serde_json::json!(0.123);
            }
            serde_json::to_string(&v).unwrap()
        })
        .collect();
    std::fs::write(&journal, cut.join("\n") + "\n").unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let said = format!("method {method}, trial 0, iteration 0").replace('"', "`");
    assert!(
        stderr(&o).contains("1 replayed iteration(s) differ from their journal entries")
            && stderr(&o).contains(&said),
        "{}",
        stderr(&o)
    );
    let recorded: String = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().contains("provenance.resume-"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    assert!(
        recorded.contains("replay_differs") && recorded.contains(&said),
        "{recorded}"
    );
}

#[test]
fn a_replayed_trial_records_its_dry_run_poses_once() {
    let tmp = tempfile::tempdir().unwrap();
    let dry = |extra: &[&str]| {
        let mut args = vec![
            "run",
            "experiments/quickstart.toml",
            "--quiet",
            "--set",
            "experiment.trials=1",
            "--set",
            "experiment.iterations=2",
            "--set",
            "report.panels=false",
            "--set",
            "arm.kind=\"dry-run\"",
            // a recorder does not move the simulator's hair
            "--set",
            "experiment.open_loop=true",
        ];
        args.extend_from_slice(extra);
        run(&args)
    };
    let out = tmp.path().join("out");
    let o = dry(&["--out", out.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let dir = only_run_dir(&out);
    let poses = dir.join("trials/root-centric/000/poses.csv");
    let whole = std::fs::read_to_string(&poses).unwrap();
    assert!(whole.lines().count() > 1, "{whole}");
    // the trial's last iteration lost: the resume replays it from its start
    let journal = dir.join("journal.jsonl");
    let kept: Vec<String> = std::fs::read_to_string(&journal)
        .unwrap()
        .lines()
        .filter(|l| !(l.contains("\"method\":\"root-centric\"") && l.contains("\"iteration\":2")))
        .map(str::to_string)
        .collect();
    std::fs::write(&journal, kept.join("\n") + "\n").unwrap();
    let o = dry(&["--resume", dir.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&poses).unwrap(),
        whole,
        "each stroke once"
    );
}

#[test]
fn provenance_names_the_build_not_the_working_directory_and_stays_small() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    // run from a folder that is no git repository at all
    let quickstart = |folder: [&str; 2]| {
        bin()
            .args([
                "run",
                repo().join("experiments/quickstart.toml").to_str().unwrap(),
                "--quiet",
                folder[0],
                folder[1],
                "--set",
                "experiment.trials=1",
                "--set",
                "experiment.iterations=1",
                "--set",
                "report.panels=false",
            ])
            .current_dir(tmp.path())
            .output()
            .unwrap()
    };
    let o = quickstart(["--out", out.to_str().unwrap()]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let dir = only_run_dir(&out);
    let text = std::fs::read_to_string(dir.join("provenance.json")).unwrap();
    let p: serde_json::Value = serde_json::from_str(&text).unwrap();
    let head = Command::new("git")
        .args(["-C", repo().to_str().unwrap(), "rev-parse", "HEAD"])
        .output()
        .unwrap();
    let head = String::from_utf8_lossy(&head.stdout).trim().to_string();
    assert_eq!(p["git_commit"].as_str(), Some(head.as_str()), "{text}");
    assert!(p.get("trial_seeds").is_none(), "{text}");
    // the processor, whose instruction sets choose the kernels a field's last digits follow
    assert!(!p["cpu"].as_str().unwrap().is_empty(), "{text}");
    let sets = p["instruction_sets"].as_array().unwrap();
    assert!(sets.iter().all(|s| s.is_string()), "{text}");
    #[cfg(target_arch = "x86_64")]
    assert_eq!(
        sets.iter().any(|s| s == "avx2"),
        std::arch::is_x86_feature_detected!("avx2"),
        "{text}"
    );
    assert!(text.len() < 4000, "{} bytes", text.len());

    // resumed on a processor with other instruction sets (as the record would say), the run
    // tells its user that its trials may not repeat the first machine's
    let mut other = p.clone();
    other["instruction_sets"] = serde_json::json!(["sse4.1"]);
    std::fs::write(dir.join("provenance.json"), other.to_string()).unwrap();
    let r = quickstart(["--resume", dir.to_str().unwrap()]);
    assert_eq!(code(&r), 0, "{}", stderr(&r));
    assert!(
        stderr(&r).contains("note: this run began on a processor with sse4.1;"),
        "{}",
        stderr(&r)
    );

    // and the saved configuration re-runs from anywhere
    let c = bin()
        .args(["check", dir.join("config.toml").to_str().unwrap()])
        .current_dir(tmp.path())
        .output()
        .unwrap();
    assert_eq!(code(&c), 0, "{}", stderr(&c));
}

/// A small file system of its own, unmounted when dropped.
struct Tmpfs(PathBuf);

impl Tmpfs {
    /// `None` when this process may not mount (not root).
    fn mount(at: &Path, size: &str) -> Option<Tmpfs> {
        std::fs::create_dir_all(at).unwrap();
        let status = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(at)
            .stderr(Stdio::null())
            .status()
            .ok()?;
        status.success().then(|| Tmpfs(at.to_path_buf()))
    }

    /// Writes a file until the file system is full.
    fn fill(&self, name: &str) {
        use std::io::Write;
        let mut f = std::fs::File::create(self.0.join(name)).unwrap();
        let chunk = vec![0u8; 4096];
        while f.write_all(&chunk).is_ok() {}
        let _ = f.sync_all();
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_names_the_file_keeps_the_journal_and_resumes_once_space_is_back() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(disk) = Tmpfs::mount(&tmp.path().join("small"), "16m") else {
        let root = Command::new("id").arg("-u").output().unwrap().stdout == b"0\n";
        assert!(!root, "as root, mounting a tmpfs must work");
        eprintln!("skipped: mounting a small file system needs root (CI runs as root)");
        return;
    };
    let out = disk.0.join("out");
    let sets = [
        "--set",
        "experiment.trials=2",
        "--set",
        "experiment.iterations=6",
        "--set",
        "experiment.threads=1",
        "--set",
        "report.panels=false",
    ];
    let mut args = vec!["run", "experiments/quickstart.toml", "--quiet", "--out"];
    args.push(out.to_str().unwrap());
    args.extend(sets);
    let child = bin()
        .args(&args)
        .current_dir(repo())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let run_dir = loop {
        let dir = std::fs::read_dir(out.join("quickstart"))
            .ok()
            .and_then(|mut d| d.next())
            .map(|e| e.unwrap().path());
        if let Some(d) = dir.filter(|d| journal_iterations(d) >= 2) {
            break d;
        }
        assert!(start.elapsed() < Duration::from_secs(300), "no progress");
        std::thread::sleep(Duration::from_millis(10));
    };
    disk.fill("filler");
    let o = child.wait_with_output().unwrap();
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("journal.jsonl") && e.contains("No space left on device"),
        "{e}"
    );
    assert!(e.contains("--resume"), "a full disk is worth resuming: {e}");
    let kept = journal_iterations(&run_dir);
    assert!((2..28).contains(&kept), "{kept} iterations kept");

    std::fs::remove_file(disk.0.join("filler")).unwrap();
    let mut again = vec!["run", "experiments/quickstart.toml", "--quiet", "--resume"];
    again.push(run_dir.to_str().unwrap());
    again.extend(sets);
    let o = run(&again);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(journal_iterations(&run_dir), 2 * 2 * 7);
    let tables = table_without_timing(&run_dir, "iterations");

    // the tables, with one page to spare: the Parquet writer's failure names the file
    std::fs::remove_dir_all(run_dir.join("tables")).unwrap();
    std::fs::write(disk.0.join("spare"), vec![0u8; 4096]).unwrap();
    disk.fill("filler");
    std::fs::remove_file(disk.0.join("spare")).unwrap();
    let o = run(&again);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("No space left on device") && e.contains("tables/"),
        "the failing table is named: {e}"
    );
    assert!(!e.contains("thrift"), "{e}");
    let temporaries: Vec<_> = std::fs::read_dir(run_dir.join("tables"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp"))
        .collect();
    assert!(temporaries.is_empty(), "left behind: {temporaries:?}");
    assert_eq!(
        journal_iterations(&run_dir),
        2 * 2 * 7,
        "the journal is intact"
    );
    std::fs::remove_file(disk.0.join("filler")).unwrap();
    let o = run(&again);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    assert_eq!(table_without_timing(&run_dir, "iterations"), tables);

    // a new run whose folder cannot be set up (a page to spare) leaves no half-written folder
    // to resume, and does not advise it
    std::fs::write(disk.0.join("spare"), vec![0u8; 4096]).unwrap();
    disk.fill("filler");
    std::fs::remove_file(disk.0.join("spare")).unwrap();
    let fresh = disk.0.join("fresh");
    let mut args = vec!["run", "experiments/quickstart.toml", "--quiet", "--out"];
    args.push(fresh.to_str().unwrap());
    args.extend(sets);
    let o = run(&args);
    assert_eq!(code(&o), 1, "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("No space left on device") && !e.contains("--resume"),
        "{e}"
    );
    let left: Vec<_> = std::fs::read_dir(fresh.join("quickstart"))
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "{left:?}: {e}");
}

/// The shared objects a command loads, as the dynamic loader reports them.
fn loaded_objects(args: &[&str]) -> String {
    let o = bin()
        .args(args)
        .current_dir(repo())
        .env("LD_DEBUG", "files")
        .output()
        .unwrap();
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    stderr(&o)
        .lines()
        .filter(|l| l.contains("file="))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn opencv_is_loaded_only_by_a_command_that_builds_an_opencv_stage() {
    // hairloop links no OpenCV (~11 ms of loading at every start); `hairloop calibrate` is an
    // executable of its own that does
    let needed = |exe: &str| {
        let o = Command::new("readelf").args(["-d", exe]).output().unwrap();
        String::from_utf8_lossy(&o.stdout).into_owned()
    };
    assert!(!needed(env!("CARGO_BIN_EXE_hairloop")).contains("libopencv"));
    assert!(needed(env!("CARGO_BIN_EXE_hairloop-calibrate")).contains("libopencv_calib3d"));
    let tmp = tempfile::tempdir().unwrap();
    let photo = repo().join("plugins/opencv/tests/data/astronaut_face.png");
    let (w, h) = image::image_dimensions(&photo).unwrap();
    let mask = tmp.path().join("mask.png");
    image::GrayImage::from_pixel(w, h, image::Luma([255]))
        .save(&mask)
        .unwrap();
    let out = tmp.path().join("o.png");
    let (photo, mask, out) = (
        photo.to_str().unwrap(),
        mask.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    // a mask given: no OpenCV stage, no OpenCV library
    let plain = loaded_objects(&["orient", photo, "--mask", mask, "--out", out]);
    assert!(!plain.contains("opencv"), "{plain}");
    // segmenter `color` is built from the OpenCV stages' library, which brings OpenCV
    let color = loaded_objects(&["orient", photo, "--segmenter", "color", "--out", out]);
    assert!(
        color.contains("libhairloop_opencv") && color.contains("libopencv_imgproc"),
        "{color}"
    );
}

#[test]
fn the_runner_library_builds_without_its_opencv_feature() {
    // scripts/main.sh builds `hairloop --no-default-features`: the crates of feature `opencv`
    // are the binaries' (src/bin/), so nothing else may name them. The tests build with the
    // feature, so only this reading of the sources keeps the lean build compiling.
    fn sources(dir: &Path, skip: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() && path != skip {
                sources(&path, skip, out);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    let src = repo().join("runner/src");
    let mut files = Vec::new();
    sources(&src, &src.join("bin"), &mut files);
    assert!(files.len() > 20, "{files:?}");
    // each crate's name as a whole word (`hairloop_opencv_options` is another crate), outside
    // a string (the library's file name is `"hairloop_opencv"`)
    let ident = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        for name in [
            "hairloop_opencv",
            "hairloop_calibrate",
            "hairloop_mycobot_sim",
        ] {
            for (at, _) in text.match_indices(name) {
                let before = text[..at].chars().next_back();
                let after = text[at + name.len()..].chars().next();
                let word = !ident(before) && !ident(after);
                let quoted = before == Some('"') && after == Some('"');
                assert!(
                    !word || quoted,
                    "{} names `{name}`, a crate of the runner's feature `opencv`",
                    file.display()
                );
            }
        }
    }
    let manifest = std::fs::read_to_string(repo().join("runner/Cargo.toml")).unwrap();
    assert!(manifest.contains(
        r#"opencv = ["dep:hairloop-opencv", "dep:hairloop-calibrate", "dep:hairloop-mycobot-sim"]"#
    ));
}

#[test]
fn photo_commands_work_with_their_defaults_and_usage_errors_exit_2() {
    let tmp = tempfile::tempdir().unwrap();
    // a portrait with no landmarks file beside it: `diff` finds the face itself (haar)
    let photo = repo().join("plugins/opencv/tests/data/astronaut_face.png");
    let copy = tmp.path().join("portrait.png");
    std::fs::copy(&photo, &copy).unwrap();
    let heat = tmp.path().join("diff.png");
    let o = run(&[
        "diff",
        copy.to_str().unwrap(),
        copy.to_str().unwrap(),
        "--out",
        heat.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let score: f64 = stdout(&o)
        .split_whitespace()
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(score < 0.05, "a photo against itself scores {score}");
    assert!(heat.exists());
    let o = run(&[
        "orient",
        copy.to_str().unwrap(),
        "--out",
        tmp.path().join("o.png").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));

    // usage errors exit 2, as everywhere else
    for args in [
        vec!["--set", "segmenter.nope=1"],
        vec!["--segmenter", "nonesuch"],
        vec!["--aligner", "nonesuch"],
        vec!["--set", "orientation.orientations=1"],
        vec!["--erosion", "4"],
    ] {
        let mut full = vec![
            "diff",
            copy.to_str().unwrap(),
            copy.to_str().unwrap(),
            "--out",
            heat.to_str().unwrap(),
        ];
        full.extend(&args);
        let o = run(&full);
        assert_eq!(code(&o), 2, "{args:?}: {}", stderr(&o));
    }
}

/// A portrait against a turned, scaled, shifted copy of itself, with the photo commands'
/// defaults (segmenter `face-grabcut`): aligned by `haar` the difference is small; unaligned
/// it is large. (`color` picked a patch of the suit, not the hair, and scored 0.88 aligned.)
#[test]
fn diff_of_a_portrait_and_its_moved_copy_is_small_once_aligned() {
    use hairloop_api::nalgebra::Vector2;
    let tmp = tempfile::tempdir().unwrap();
    let photo = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../plugins/opencv/tests/data/astronaut_face.png");
    let img = hairloop::image_io::read_rgb(&photo).unwrap();
    let truth = hairloop_api::Similarity::new(Vector2::new(-18.0, 12.0), 12f64.to_radians(), 1.12);
    let moved = img.warp(&truth, 256, 256, [200, 200, 200], |g, x, y| {
        g.bilinear_rgb(x, y)
    });
    let copy = tmp.path().join("moved.png");
    hairloop::image_io::write_rgb(&copy, &moved).unwrap();
    let score = |aligner: &str| {
        let o = run(&[
            "diff",
            photo.to_str().unwrap(),
            copy.to_str().unwrap(),
            "--aligner",
            aligner,
            "--out",
            tmp.path().join("d.png").to_str().unwrap(),
        ]);
        assert_eq!(code(&o), 0, "{}", stderr(&o));
        stdout(&o)
            .split_whitespace()
            .next()
            .unwrap()
            .parse::<f64>()
            .unwrap()
    };
    let (aligned, unaligned) = (score("haar"), score("none"));
    assert!(aligned < 0.3, "aligned {aligned}");
    assert!(unaligned > 0.8, "unaligned {unaligned}");
}

#[test]
fn a_run_records_the_files_its_options_name_and_resume_refuses_one_that_changed() {
    let tmp = tempfile::tempdir().unwrap();
    let model = tmp.path().join("m.onnx");
    std::fs::copy(repo().join("plugins/onnx/model/strands.onnx"), &model).unwrap();
    let file = tmp.path().join("exp.toml");
    std::fs::copy(repo().join("experiments/quickstart.toml"), &file).unwrap();
    let out = tmp.path().join("out");
    // the same file and overrides, starting in `out` or resuming a folder
    let run_in = |place: &str, path: &Path| {
        run(&[
            "run",
            file.to_str().unwrap(),
            place,
            path.to_str().unwrap(),
            "-q",
            "--set",
            "experiment.trials=2",
            "--set",
            "experiment.iterations=1",
            "--set",
            r#"orientation={kind = "onnx", model = "m.onnx", input_width = 0, input_height = 0}"#,
        ])
    };
    let o = run_in("--out", &out);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let dir = std::fs::read_dir(out.join("quickstart"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("provenance.json")).unwrap())
            .unwrap();
    let bytes = std::fs::metadata(&model).unwrap().len();
    assert_eq!(
        prov["inputs"]["orientation.model"]["bytes"], bytes,
        "{prov}"
    );
    let resume = |dir: &Path| run_in("--resume", dir);
    // the same model with a doc string appended (a valid protobuf field): another file
    let original = std::fs::read(&model).unwrap();
    let mut edited = original.clone();
    edited.extend_from_slice(b"\x32\x01x");
    std::fs::write(&model, &edited).unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 2, "{}", stderr(&o));
    assert!(
        stderr(&o).contains("other files") && stderr(&o).contains("`orientation.model`"),
        "{}",
        stderr(&o)
    );
    // a new run with the edited model: a report of both says the file differs
    let edited_out = tmp.path().join("edited");
    let o = run_in("--out", &edited_out);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let edited_dir = std::fs::read_dir(edited_out.join("quickstart"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let both = tmp.path().join("both");
    let o = run(&[
        "report",
        dir.to_str().unwrap(),
        edited_dir.to_str().unwrap(),
        "--out",
        both.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
    let page = std::fs::read_to_string(both.join("report.md")).unwrap();
    assert!(
        page.contains("SETTINGS DIFFER") && page.contains("the file of `orientation.model`"),
        "{page}"
    );
    std::fs::write(&model, &original).unwrap();
    let o = resume(&dir);
    assert_eq!(code(&o), 0, "{}", stderr(&o));
}
