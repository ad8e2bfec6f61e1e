//! The real robot path closed without hardware: `experiments/robot-emulated.toml` — world
//! `camera` whose capture command asks `mycobot-sim-emulator` for a frame, arm `mycobot` over
//! the serial protocol to the same emulator, whose motions, taken back through the hand–eye
//! chain, comb the simulated mannequin. Its first iteration is a sim run's (perceived score and
//! first stroke alike); a wrong hand–eye transform shows as hair that does not move.

use hairloop::config::Override;
use hairloop::record::IterationRecord;
use hairloop::registry::Registry;
use hairloop::run::{run, RunOptions};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

const EMULATOR: &str = env!("CARGO_BIN_EXE_mycobot-sim-emulator");

fn experiment() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/robot-emulated.toml")
}

/// A serving emulator (killed when dropped) and its pty.
struct Served {
    child: Child,
    pty: String,
    socket: PathBuf,
}

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn serve(dir: &Path, extra: &[&str]) -> Served {
    let socket = dir.join("sim.sock");
    let mut child = Command::new(EMULATOR)
        .args(["serve", "--time-scale", "100", "--socket"])
        .arg(&socket)
        .arg("--experiment")
        .arg(experiment())
        .args(extra)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let pty = lines.next().unwrap().unwrap();
    assert_eq!(Path::new(&lines.next().unwrap().unwrap()), socket);
    Served { child, pty, socket }
}

/// What each capture's reply said (the capture command's output, kept beside its frame):
/// (strokes, contact substeps, ground-truth difference).
fn replies(run_dir: &Path) -> Vec<(u32, u64, f64)> {
    let frames = run_dir.join("trials/root-centric/000/frames");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&frames)
        .unwrap()
        .map(|e| e.unwrap().path())
        // one folder per capture, numbered (beside them `target/`)
        .filter(|p| {
            p.is_dir()
                && p.file_name()
                    .unwrap()
                    .to_str()
                    .unwrap()
                    .parse::<u32>()
                    .is_ok()
        })
        .collect();
    dirs.sort();
    dirs.iter()
        .map(|d| {
            assert!(d.join("rgb.png").exists() && d.join("depth.png").exists());
            let log = std::fs::read_to_string(d.join("capture.log")).unwrap();
            let field = |name: &str| -> String {
                let at = log
                    .find(&format!("{name}="))
                    .unwrap_or_else(|| panic!("{log}"));
                log[at + name.len() + 1..]
                    .split_whitespace()
                    .next()
                    .unwrap()
                    .to_string()
            };
            (
                field("strokes").parse().unwrap(),
                field("contact_substeps").parse().unwrap(),
                field("gt").parse().unwrap(),
            )
        })
        .collect()
}

fn run_emulated(dir: &Path, served: &Served, iterations: u32) -> (PathBuf, Vec<IterationRecord>) {
    let socket = served.socket.display();
    let sets = [
        "experiment.trials=1".to_string(),
        format!("experiment.iterations={iterations}"),
        "report.panels=false".into(),
        format!("world.start=[\"{EMULATOR}\", \"reset\", \"--socket\", \"{socket}\", \"--seed\", \"{{seed}}\"]"),
        format!("world.capture=[\"{EMULATOR}\", \"capture\", \"--socket\", \"{socket}\", \"--out\", \"{{dir}}\"]"),
        // the trial's target, rendered as world `sim` renders it
        format!("world.target_capture=[\"{EMULATOR}\", \"target\", \"--socket\", \"{socket}\", \"--out\", \"{{dir}}\", \"--seed\", \"{{seed}}\"]"),
        format!("arm.port=\"{}\"", served.pty),
    ];
    let opts = RunOptions {
        overrides: sets.iter().map(|s| Override::parse(s).unwrap()).collect(),
        out: Some(dir.join("out")),
        quiet: true,
        ..Default::default()
    };
    let outcome = run(
        &experiment(),
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    (outcome.run_dir, outcome.records)
}

/// The same experiment with world `sim` itself in front of arm `sim`, without the simulator's
/// root map (the upward rule world `camera` gets): one iteration's records.
fn run_in_sim(dir: &Path) -> Vec<IterationRecord> {
    let text = std::fs::read_to_string(experiment()).unwrap();
    let mut file: toml::Table = toml::from_str(&text).unwrap();
    let table = |t: &str| toml::from_str::<toml::Table>(t).unwrap();
    file.insert(
        "world".into(),
        table("kind = \"sim\"\nroot_map = false").into(),
    );
    file.insert(
        "segmenter".into(),
        table("kind = \"sim\"\nclose = 9").into(),
    );
    file.insert("arm".into(), table("kind = \"sim\"").into());
    let model = experiment()
        .parent()
        .unwrap()
        .join("../plugins/onnx/model/strand_net/strand_net.onnx");
    file["orientation"]["model"] = model.display().to_string().into();
    let path = dir.join("in-sim.toml");
    std::fs::write(&path, toml::to_string(&file).unwrap()).unwrap();
    let opts = RunOptions {
        overrides: [
            "experiment.trials=1",
            "experiment.iterations=1",
            "report.panels=false",
        ]
        .iter()
        .map(|s| Override::parse(s).unwrap())
        .collect(),
        out: Some(dir.join("out-sim")),
        quiet: true,
        ..Default::default()
    };
    run(
        &path,
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    )
    .unwrap_or_else(|e| panic!("{e}"))
    .records
}

#[test]
fn the_emulated_robot_combs_the_mannequin_and_the_true_difference_falls() {
    let dir = tempfile::tempdir().unwrap();
    let served = serve(dir.path(), &[]);
    let (run_dir, records) = run_emulated(dir.path(), &served, 4);
    let perceived: Vec<f64> = records.iter().map(|r| r.score).collect();
    let replies = replies(&run_dir);
    assert_eq!(
        replies.len(),
        5,
        "one frame per iteration and the last: {replies:?}"
    );
    assert_eq!(perceived.len(), 5);
    // every stroke went over the serial line and its comb met hair
    assert_eq!(replies[0].0, 0);
    assert_eq!(replies[4].0, 4, "{replies:?}");
    for w in replies.windows(2) {
        assert!(w[1].1 > w[0].1, "each stroke touched hair: {replies:?}");
    }
    // through frame files, the protocol and the hand-eye chain, the first iteration is a sim
    // run's (without the root map no camera has): the same score and the same first stroke
    let sim = run_in_sim(dir.path());
    assert!(
        (records[0].score - sim[0].score).abs() < 1e-9,
        "{} vs {}",
        records[0].score,
        sim[0].score
    );
    let root = |r: &IterationRecord| r.strokes[0].root.unwrap();
    let (a, b) = (root(&records[0]), root(&sim[0]));
    assert!(
        (a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6,
        "first stroke's root {a:?} vs the sim run's {b:?}"
    );
    // the hair moved toward the target: the ground truth falls
    let (first, last) = (replies[0].2, replies[4].2);
    assert!(
        last < first - 0.02,
        "ground-truth difference {first:.4} -> {last:.4} ({replies:?}; perceived {perceived:?})"
    );
}

#[test]
fn with_a_wrong_hand_eye_transform_the_comb_misses_and_the_hair_does_not_move() {
    let dir = tempfile::tempdir().unwrap();
    // the camera mirrored through the base (the experiment's is -0.15, 0, 0.13, -90, 0, -90)
    let served = serve(dir.path(), &["--camera-to-base", "0.15,0,0.13,-90,0,90"]);
    let (run_dir, _) = run_emulated(dir.path(), &served, 2);
    let replies = replies(&run_dir);
    assert_eq!(
        replies.last().unwrap().0,
        2,
        "the strokes were sent: {replies:?}"
    );
    assert!(replies.iter().all(|r| r.1 == 0), "no contact: {replies:?}");
    let moved = (replies[0].2 - replies.last().unwrap().2).abs();
    assert!(moved < 0.01, "the truth barely changes: {replies:?}");
}
