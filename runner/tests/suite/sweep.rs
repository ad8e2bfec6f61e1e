//! Sweeps: a `[sweep]` table and `--over` axes, every point checked before anything runs, a
//! point that fails while the others go on, kill -9 then `--resume`, and the same sweep as a
//! Slurm job array on a real Slurm (munged, slurmctld, slurmd) started by the test.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn hairloop(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .args(args)
        .current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join(".."))
        .output()
        .unwrap()
}

fn code(o: &Output) -> Option<i32> {
    o.status.code()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn quickstart() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/quickstart.toml"),
    )
    .unwrap()
}

/// The quickstart, small, with `sweep` appended (a `[sweep]` table or nothing).
fn experiment(dir: &Path, name: &str, iterations: u32, sweep: &str) -> PathBuf {
    let text = quickstart()
        .replace("trials = 3", "trials = 2")
        .replace("iterations = 5", &format!("iterations = {iterations}"));
    let path = dir.join(format!("{name}.toml"));
    std::fs::write(&path, format!("{text}\n{sweep}")).unwrap();
    path
}

/// The one sweep folder under `out`.
fn sweep_dir(out: &Path) -> PathBuf {
    let parent = out.join("quickstart");
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&parent)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    dirs.pop().unwrap()
}

fn read(path: impl AsRef<Path>) -> String {
    let path = path.as_ref();
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn state(sweep: &Path, point: &str) -> String {
    let status: serde_json::Value =
        serde_json::from_str(&read(sweep.join("status").join(format!("{point}.json")))).unwrap();
    status["state"].as_str().unwrap().to_string()
}

/// The tables that do not hold timings, of every point and of the sweep.
fn result_tables(sweep: &Path) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut points: Vec<PathBuf> = std::fs::read_dir(sweep.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    points.sort();
    for p in points {
        for t in ["trials", "summary", "comparison", "validity"] {
            let name = format!("{}/{t}.csv", p.file_name().unwrap().to_string_lossy());
            out.push((name, read(p.join("tables").join(format!("{t}.csv")))));
        }
    }
    for t in ["points", "pooled"] {
        out.push((
            t.to_string(),
            read(sweep.join("tables").join(format!("{t}.csv"))),
        ));
    }
    out
}

const SWEEP: &str = "[sweep]\nseeds = [1, 2]\nworld.target = [\"part-5-5\", \"part-7-3\"]\n";

#[test]
fn a_sweep_runs_every_point_as_a_plain_run_would_and_pools_the_seeds() {
    let dir = tempfile::tempdir().unwrap();
    let file = experiment(dir.path(), "sweep", 2, SWEEP);
    let f = file.to_str().unwrap();

    let check = hairloop(&["check", f]);
    assert_eq!(code(&check), Some(0), "{}", stderr(&check));
    assert!(String::from_utf8_lossy(&check.stdout).contains("a sweep of 4 points"));
    let plain = hairloop(&["run", f, "--out", dir.path().to_str().unwrap()]);
    assert_eq!(code(&plain), Some(2));
    assert!(
        stderr(&plain).contains("hairloop sweep"),
        "{}",
        stderr(&plain)
    );

    let out = dir.path().join("out");
    let o = hairloop(&["sweep", f, "--out", out.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let sweep = sweep_dir(&out);
    let names = [
        "target-part-5-5_seed-1",
        "target-part-5-5_seed-2",
        "target-part-7-3_seed-1",
        "target-part-7-3_seed-2",
    ];
    for n in names {
        assert_eq!(state(&sweep, n), "finished");
        // a point's configuration is an ordinary experiment file: no [sweep], its settings in
        let config = read(sweep.join("runs").join(n).join("config.toml"));
        assert!(!config.contains("[sweep]"), "{config}");
        assert_eq!(config, read(sweep.join("points").join(format!("{n}.toml"))));
    }
    let points = read(sweep.join("tables/points.csv"));
    assert_eq!(points.lines().count(), 1 + 4, "{points}");
    assert!(points
        .lines()
        .nth(4)
        .unwrap()
        .starts_with("target-part-7-3_seed-2,part-7-3,2,finished,root-centric,random,"));
    let pooled = read(sweep.join("tables/pooled.csv"));
    assert_eq!(pooled.lines().count(), 1 + 2, "{pooled}");
    assert!(
        pooled.contains("world.target = part-7-3,part-7-3,2,root-centric,random,4,4,"),
        "{pooled}"
    );
    let report = read(sweep.join("report.md"));
    for needle in [
        "## Points",
        "## Pooled over seeds",
        "van Elteren",
        "reduction-00.png",
        "convergence-points.png",
    ] {
        assert!(report.contains(needle), "{needle}: {report}");
    }
    let html = read(sweep.join("report.html"));
    assert!(html.contains("data:image/png;base64,"), "self-contained");

    // the point is exactly what `hairloop run` writes for its settings
    let single = experiment(dir.path(), "single", 2, "");
    let alone = dir.path().join("alone");
    let o = hairloop(&[
        "run",
        single.to_str().unwrap(),
        "--out",
        alone.to_str().unwrap(),
        "--quiet",
        "--set",
        "world.target=part-7-3",
        "--set",
        "experiment.seed=2",
    ]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    let run_dir = sweep_dir(&alone);
    for t in ["trials", "comparison", "summary"] {
        assert_eq!(
            read(run_dir.join("tables").join(format!("{t}.csv"))),
            read(
                sweep
                    .join("runs/target-part-7-3_seed-2/tables")
                    .join(format!("{t}.csv"))
            ),
            "{t}"
        );
    }
    // and every command for run folders works on it
    let point = sweep.join("runs/target-part-5-5_seed-1");
    let o = hairloop(&["report", point.to_str().unwrap()]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));

    // the report comes again, the same, from the folder alone
    let before = read(sweep.join("report.md"));
    // a comparison of two of its points is not written over it
    let other = sweep.join("runs/target-part-7-3_seed-2");
    let o = hairloop(&[
        "report",
        point.to_str().unwrap(),
        other.to_str().unwrap(),
        "--out",
        sweep.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is a sweep folder"), "{}", stderr(&o));
    assert_eq!(read(sweep.join("report.md")), before);
    let o = hairloop(&["report", sweep.to_str().unwrap()]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert_eq!(read(sweep.join("report.md")), before);
}

#[test]
fn a_sweep_report_copied_without_its_runs_is_left_as_it_is() {
    // the shipped example is such a copy: `report` on it would rewrite it as nothing started
    let example =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../reports/examples/paper-robustness");
    let dir = tempfile::tempdir().unwrap();
    let copy = dir.path().join("paper-robustness");
    for rel in ["", "tables", "plots"] {
        std::fs::create_dir_all(copy.join(rel)).unwrap();
        for e in std::fs::read_dir(example.join(rel)).unwrap() {
            let e = e.unwrap();
            if e.file_type().unwrap().is_file() {
                std::fs::copy(e.path(), copy.join(rel).join(e.file_name())).unwrap();
            }
        }
    }
    let before = read(copy.join("tables/points.csv"));
    let o = hairloop(&["report", copy.to_str().unwrap()]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("has tables of finished points but neither runs/ nor status/"),
        "{}",
        stderr(&o)
    );
    assert_eq!(read(copy.join("tables/points.csv")), before);
}

#[test]
fn every_bad_point_is_reported_before_anything_runs() {
    let dir = tempfile::tempdir().unwrap();
    let file = experiment(
        dir.path(),
        "bad",
        1,
        "[sweep]\nperception.erosion = [15, 14]\nworld.target = [\"part-5-5\", \"nonsense\"]\n",
    );
    let out = dir.path().join("out");
    let o = hairloop(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(
        e.contains("3 of 4 points cannot run; nothing was started"),
        "{e}"
    );
    for needle in [
        "point `erosion-15_target-nonsense`",
        "point `erosion-14_target-part-5-5`",
        "point `erosion-14_target-nonsense`",
        "`perception.erosion`: must be an odd",
        "`world.target`: unknown hairstyle `nonsense`",
    ] {
        assert!(e.contains(needle), "{needle}: {e}");
    }
    // each is placed where the sweep wrote it, not at a `--set` nobody typed
    assert!(
        e.contains("in [sweep] `world.target`, `world.target=\"nonsense\"`"),
        "{e}"
    );
    assert!(!e.contains("--set"), "{e}");
    assert!(!out.exists(), "nothing written");
    // a variant's mistake is said once for all its seeds, naming the variant
    let variant = experiment(
        dir.path(),
        "variant",
        1,
        "[sweep]\nseeds = [1, 2]\n[[sweep.variants]]\nname = \"ok\"\n\
         [[sweep.variants]]\nname = \"typo\"\nset = { \"planning.treshold\" = 0.5 }\n",
    );
    let o = hairloop(&[
        "sweep",
        variant.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("2 of 4 points cannot run"), "{e}");
    assert!(e.contains("2 points, `typo_seed-1`, `typo_seed-2`:"), "{e}");
    assert_eq!(e.matches("unknown field `treshold`").count(), 1, "{e}");
    assert!(
        e.contains("in [[sweep.variants]] `typo`, `planning.treshold=0.5`"),
        "{e}"
    );
    let over = hairloop(&[
        "sweep",
        variant.to_str().unwrap(),
        "--over",
        "perception.erosion=4",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        stderr(&over).contains("in `--over perception.erosion`"),
        "{}",
        stderr(&over)
    );
    assert!(!out.exists(), "nothing written");
    let check = hairloop(&["check", file.to_str().unwrap()]);
    assert_eq!(code(&check), Some(2));
    assert!(
        stderr(&check).contains("3 of 4 points cannot run"),
        "{}",
        stderr(&check)
    );
    // a malformed [sweep] is placed in the file, and so are bad --over axes
    let file = experiment(
        dir.path(),
        "malformed",
        1,
        "[sweep]\nworld.target = \"part-5-5\"\n",
    );
    let o = hairloop(&["sweep", file.to_str().unwrap()]);
    assert_eq!(code(&o), Some(2));
    let line = read(&file)
        .lines()
        .position(|l| l.starts_with("world.target"))
        .unwrap()
        + 1;
    let at = format!("malformed.toml:{line}:7: `sweep.world.target`: a swept setting takes a list");
    assert!(stderr(&o).contains(&at), "{at}: {}", stderr(&o));
    assert_eq!(
        stderr(&o).lines().count(),
        1,
        "one problem, once: {}",
        stderr(&o)
    );
    let single = experiment(dir.path(), "single", 1, "");
    let o = hairloop(&[
        "sweep",
        single.to_str().unwrap(),
        "--over",
        "experiment.seed=3..1",
    ]);
    assert_eq!(code(&o), Some(2));
    assert!(stderr(&o).contains("no range"), "{}", stderr(&o));
    let o = hairloop(&["sweep", single.to_str().unwrap()]);
    assert_eq!(code(&o), Some(2));
    assert!(stderr(&o).contains("nothing to sweep"), "{}", stderr(&o));
    let o = hairloop(&[
        "sweep",
        single.to_str().unwrap(),
        "--over",
        "world.target=part-5-5,part-7-3",
        "--set",
        "world.target=natural",
    ]);
    assert_eq!(code(&o), Some(2));
    assert!(
        stderr(&o).contains("sets a setting the sweep varies"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_failing_point_is_recorded_and_the_others_run() {
    let dir = tempfile::tempdir().unwrap();
    let file = experiment(dir.path(), "single", 1, "");
    let out = dir.path().join("out");
    // 0.9 of the image is more hair than there is: every trial of that point fails at run time
    let o = hairloop(&[
        "sweep",
        file.to_str().unwrap(),
        "--over",
        "perception.min_scored_fraction=0.9,0.01",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("1 of 2 points failed"), "{e}");
    assert!(e.contains("--only-failed"), "{e}");
    let sweep = sweep_dir(&out);
    assert_eq!(state(&sweep, "min_scored_fraction-0.9"), "failed");
    assert_eq!(state(&sweep, "min_scored_fraction-0.01"), "finished");
    let report = read(sweep.join("report.md"));
    assert!(
        report.contains("| failed: method `"), // whichever trial failed first
        "{report}"
    );
    assert!(report.contains("1 of 2 points have no results"), "{report}");

    // running the failed ones again leaves the finished point as it was
    let journal = sweep.join("runs/min_scored_fraction-0.01/journal.jsonl");
    let (bytes, modified) = (
        read(&journal),
        std::fs::metadata(&journal).unwrap().modified().unwrap(),
    );
    let o = hairloop(&[
        "sweep",
        "--resume",
        sweep.to_str().unwrap(),
        "--only-failed",
        "--quiet",
    ]);
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("1 of 1 points failed"),
        "{}",
        stderr(&o)
    );
    assert_eq!(read(&journal), bytes);
    assert_eq!(
        std::fs::metadata(&journal).unwrap().modified().unwrap(),
        modified
    );
    // a point whose run folder another process holds is left to it, its status untouched
    let held = std::fs::File::open(sweep.join("runs/min_scored_fraction-0.9/run.lock")).unwrap();
    held.try_lock().unwrap();
    let o = hairloop(&[
        "sweep",
        "--resume",
        sweep.to_str().unwrap(),
        "--point",
        "min_scored_fraction-0.9",
    ]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("left to another process"),
        "{}",
        stderr(&o)
    );
    assert_eq!(state(&sweep, "min_scored_fraction-0.9"), "failed");
    drop(held);
    // the failed point alone as a Slurm array (written, not submitted)
    let o = hairloop(&[
        "sweep",
        "--resume",
        sweep.to_str().unwrap(),
        "--only-failed",
        "--slurm",
    ]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(read(sweep.join("slurm/sweep.sbatch")).contains("#SBATCH --array=0\n"));
    // a resume takes no new settings
    let o = hairloop(&[
        "sweep",
        "--resume",
        sweep.to_str().unwrap(),
        "--set",
        "experiment.trials=3",
    ]);
    assert_eq!(code(&o), Some(2));
    // one setting on two --over is refused (the second would replace the first)
    let o = hairloop(&[
        "sweep",
        file.to_str().unwrap(),
        "--over",
        "experiment.seed=1,2",
        "--over",
        "experiment.seed=3,4",
        "--out",
        dir.path().join("twice").to_str().unwrap(),
    ]);
    assert_eq!(code(&o), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("is given twice"), "{}", stderr(&o));
    // and the point choices are a resume's: with a file they are refused before any folder
    let fresh = dir.path().join("fresh");
    for choice in [
        &["--only-failed"][..],
        &["--only-unfinished"],
        &["--point", "0"],
    ] {
        let mut args = vec![
            "sweep",
            file.to_str().unwrap(),
            "--over",
            "experiment.seed=1,2",
        ];
        args.extend(["--out", fresh.to_str().unwrap()]);
        args.extend_from_slice(choice);
        let o = hairloop(&args);
        assert_eq!(code(&o), Some(2), "{choice:?}: {}", stderr(&o));
        assert!(
            stderr(&o).contains("give --resume SWEEP_DIR"),
            "{}",
            stderr(&o)
        );
        assert!(!fresh.exists(), "{choice:?}");
    }
}

#[test]
fn a_sweep_killed_and_resumed_equals_one_never_interrupted() {
    let dir = tempfile::tempdir().unwrap();
    let file = experiment(dir.path(), "sweep", 6, "[sweep]\nseeds = [1, 2]\n");
    let f = file.to_str().unwrap();
    let whole = dir.path().join("whole");
    let o = hairloop(&["sweep", f, "--out", whole.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));

    let cut = dir.path().join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .args([
            "sweep",
            f,
            "--out",
            cut.to_str().unwrap(),
            "--quiet",
            "--threads",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // kill it once the second point has journalled an iteration or two
    let start = Instant::now();
    let second = loop {
        let journal = std::fs::read_dir(cut.join("quickstart"))
            .ok()
            .and_then(|mut d| d.next())
            .map(|e| e.unwrap().path().join("runs/seed-2/journal.jsonl"));
        if let Some(j) = journal.filter(|j| read_or_empty(j).lines().count() >= 3) {
            break j;
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the second point never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let sweep = sweep_dir(&cut);
    assert_eq!(state(&sweep, "seed-1"), "finished");
    assert_eq!(
        state(&sweep, "seed-2"),
        "running",
        "a killed point stays as it was"
    );
    assert!(
        read_or_empty(&second).lines().count() < 1 + 2 * 2 * 7,
        "killed before the end"
    );
    let first = read(sweep.join("runs/seed-1/journal.jsonl"));
    // a write the kill cut short (whether or not this one did): the resumed point drops it
    // with a note, named by the sweep, before its trials go on
    let mut journal = std::fs::OpenOptions::new()
        .append(true)
        .open(&second)
        .unwrap();
    std::io::Write::write_all(&mut journal, b"{\"method\": \"root-cen").unwrap();
    drop(journal);

    // Ctrl-C during the resume: the running point stops as interrupted, the message says how
    // to go on
    let lines = read_or_empty(&second).lines().count();
    let child = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .args([
            "sweep",
            "--resume",
            sweep.to_str().unwrap(),
            "--threads",
            "1",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while read_or_empty(&second).lines().count() <= lines {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "the resume never ran"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let o = child.wait_with_output().unwrap();
    assert_eq!(code(&o), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("sweep [2/2] seed-2: note: ")
            && stderr(&o).contains("the last line is incomplete"),
        "{}",
        stderr(&o)
    );
    assert!(stderr(&o).contains("interrupted"), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("hairloop sweep --resume"),
        "{}",
        stderr(&o)
    );
    assert_eq!(state(&sweep, "seed-2"), "interrupted");

    let o = hairloop(&["sweep", "--resume", sweep.to_str().unwrap(), "--quiet"]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert_eq!(state(&sweep, "seed-2"), "finished");
    assert_eq!(
        read(sweep.join("runs/seed-1/journal.jsonl")),
        first,
        "finished point untouched"
    );
    assert_eq!(result_tables(&sweep), result_tables(&sweep_dir(&whole)));
    // only the seed varies: the reduction is drawn per seed
    assert!(sweep.join("plots/reduction-00.png").is_file());
}

fn read_or_empty(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}

/// munged, slurmctld and slurmd as one node, all state in a temporary folder; stopped when
/// dropped.
struct Slurm {
    dir: tempfile::TempDir,
    conf: PathBuf,
}

impl Slurm {
    fn start() -> Slurm {
        for daemon in ["munged", "slurmctld", "slurmd", "sbatch", "squeue"] {
            assert!(
                ["/usr/sbin", "/usr/bin"].iter().any(|d| Path::new(d).join(daemon).exists()),
                "`{daemon}` is missing: install Debian's slurm-wlm and munge (scripts/setup.sh does)"
            );
        }
        let dir = tempfile::Builder::new()
            .prefix("slurm")
            .tempdir_in("/tmp")
            .unwrap();
        let d = dir.path();
        for sub in ["munge", "state", "spool", "log"] {
            std::fs::create_dir(d.join(sub)).unwrap();
        }
        let key: Vec<u8> = (0..1024u32)
            .map(|i| {
                (hairloop_api::derive_seed(std::process::id() as u64, &i.to_string()) & 0xff) as u8
            })
            .collect();
        let key_file = d.join("munge/munge.key");
        std::fs::write(&key_file, key).unwrap();
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&key_file, std::fs::Permissions::from_mode(0o400)).unwrap();
        let socket = d.join("munge/socket");
        let status = Command::new("munged")
            .arg("--force")
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--key-file={}", key_file.display()))
            .arg(format!("--log-file={}", d.join("log/munged.log").display()))
            .arg(format!(
                "--pid-file={}",
                d.join("munge/munged.pid").display()
            ))
            .arg(format!("--seed-file={}", d.join("munge/seed").display()))
            .status()
            .unwrap();
        assert!(status.success(), "munged did not start");
        let host = String::from_utf8(Command::new("hostname").arg("-s").output().unwrap().stdout)
            .unwrap()
            .trim()
            .to_string();
        let mem_mb = read("/proc/meminfo")
            .lines()
            .find_map(|l| l.strip_prefix("MemTotal:"))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
            .unwrap()
            / 1024
            * 8
            / 10;
        let port = || {
            std::net::TcpListener::bind("127.0.0.1:0")
                .unwrap()
                .local_addr()
                .unwrap()
                .port()
        };
        let (ctld_port, d_port) = (port(), port());
        let conf = d.join("slurm.conf");
        let p = |s: &str| d.join(s).display().to_string();
        std::fs::write(
            &conf,
            format!(
                "ClusterName=hairloop-test\nSlurmctldHost={host}\nSlurmUser=root\nSlurmdUser=root\n\
                 AuthType=auth/munge\nAuthInfo=socket={}\nCredType=cred/munge\n\
                 ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n\
                 SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\nReturnToService=2\n\
                 MpiDefault=none\nSlurmctldPort={ctld_port}\nSlurmdPort={d_port}\n\
                 StateSaveLocation={}\nSlurmdSpoolDir={}\nSlurmctldPidFile={}\nSlurmdPidFile={}\n\
                 SlurmctldLogFile={}\nSlurmdLogFile={}\n\
                 NodeName={host} CPUs=2 RealMemory={mem_mb} State=UNKNOWN\n\
                 PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
                socket.display(),
                p("state"),
                p("spool"),
                p("slurmctld.pid"),
                p("slurmd.pid"),
                p("log/slurmctld.log"),
                p("log/slurmd.log"),
            ),
        )
        .unwrap();
        let slurm = Slurm { dir, conf };
        for daemon in ["slurmctld", "slurmd"] {
            let status = slurm
                .command(daemon)
                .arg("-f")
                .arg(&slurm.conf)
                .status()
                .unwrap();
            assert!(status.success(), "{daemon} did not start: {}", slurm.logs());
        }
        let start = Instant::now();
        loop {
            let o = slurm
                .command("sinfo")
                .args(["-h", "-o", "%T"])
                .output()
                .unwrap();
            if String::from_utf8_lossy(&o.stdout).trim() == "idle" {
                break;
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "the node never came up: {}",
                slurm.logs()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
        slurm
    }

    fn command(&self, program: &str) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        c
    }

    fn logs(&self) -> String {
        ["log/slurmctld.log", "log/slurmd.log", "log/munged.log"]
            .iter()
            .map(|l| format!("== {l}\n{}", read_or_empty(&self.dir.path().join(l))))
            .collect::<Vec<_>>()
            .join("\n")
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        // jobs of a failed test must not outlive the cluster (only this controller's: SLURM_CONF)
        let _ = self.command("scancel").args(["--user", "root"]).status();
        for pid_file in ["slurmd.pid", "slurmctld.pid", "munge/munged.pid"] {
            let Ok(pid) = read_or_empty(&self.dir.path().join(pid_file))
                .trim()
                .parse::<i32>()
            else {
                continue;
            };
            let _ = Command::new("kill").arg(pid.to_string()).status();
            let start = Instant::now();
            while Path::new(&format!("/proc/{pid}")).exists()
                && start.elapsed() < Duration::from_secs(10)
            {
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

/// Points whose world or arm owns one device run one at a time on Slurm too: the array is
/// written with `%1` whatever --max-running says (written, not submitted).
#[test]
fn a_sweep_over_one_device_is_one_array_task_at_a_time() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = hairloop(&[
        "sweep",
        "experiments/robot-emulated.toml",
        "--over",
        "experiment.seed=1..3",
        // a device that exists, so that `check` passes without the emulator
        "--set",
        "arm.port=/dev/null",
        "--slurm",
        "--max-running",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("owns one device: the array runs one task at a time"));
    // Slurm options that are refused before anything is written: the usage error's message
    let refused = |slurm_args: &[&str], folder: &str| -> String {
        let out = dir.path().join(folder);
        let mut args = vec![
            "sweep",
            "experiments/quickstart.toml",
            "--over",
            "experiment.seed=1,2",
            "--slurm",
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(slurm_args);
        let o = hairloop(&args);
        assert_eq!(code(&o), Some(2), "{}", stderr(&o));
        assert!(!out.exists());
        stderr(&o)
    };
    // a line break would add a command to the job script
    refused(&["--sbatch=--mem=4G\necho injected"], "injected");
    // a time limit in none of Slurm's formats
    let e = refused(&["--time", "2h"], "two-hours");
    assert!(e.contains("--time \"2h\": not a Slurm time limit"), "{e}");
    let sweep = std::fs::read_dir(out.join("robot-emulated"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let array = read(sweep.join("slurm/sweep.sbatch"));
    assert!(array.contains("#SBATCH --array=0-2%1\n"), "{array}");
}

#[test]
fn the_same_sweep_as_a_slurm_job_array_gives_the_same_tables() {
    // the daemons run as root (SlurmUser, SlurmdUser), as CI runs the tests
    let uid = String::from_utf8(Command::new("id").arg("-u").output().unwrap().stdout).unwrap();
    if uid.trim() != "0" {
        eprintln!("skipped: the one-node Slurm of this test needs root (CI runs it as root)");
        return;
    }
    let slurm = Slurm::start();
    let dir = tempfile::tempdir().unwrap();
    let file = experiment(dir.path(), "sweep", 2, SWEEP);
    let f = file.to_str().unwrap();
    let on_slurm = dir.path().join("slurm");
    let o = slurm
        .command(env!("CARGO_BIN_EXE_hairloop"))
        .args([
            "sweep",
            f,
            "--out",
            on_slurm.to_str().unwrap(),
            "--slurm",
            "--submit",
            "--max-running",
            "2",
        ])
        .output()
        .unwrap();
    assert_eq!(code(&o), Some(0), "{}\n{}", stderr(&o), slurm.logs());
    let stdout = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(stdout.contains("--array=0-3%2"), "{stdout}");
    let sweep = sweep_dir(&on_slurm);
    let array = read(sweep.join("slurm/sweep.sbatch"));
    assert!(array.contains("#SBATCH --array=0-3%2"), "{array}");

    // the report job runs after every array task
    let start = Instant::now();
    loop {
        let queue = slurm
            .command("squeue")
            .args(["-h", "-o", "%i"])
            .output()
            .unwrap();
        let empty = String::from_utf8_lossy(&queue.stdout).trim().is_empty();
        if empty && sweep.join("report.html").exists() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "the jobs did not finish: {}\n{}",
            String::from_utf8_lossy(&queue.stdout),
            slurm.logs()
        );
        std::thread::sleep(Duration::from_millis(250));
    }
    for n in [
        "target-part-5-5_seed-1",
        "target-part-5-5_seed-2",
        "target-part-7-3_seed-1",
        "target-part-7-3_seed-2",
    ] {
        let status: serde_json::Value =
            serde_json::from_str(&read(sweep.join("status").join(format!("{n}.json")))).unwrap();
        assert_eq!(status["state"], "finished", "{n}: {status}");
        assert!(
            status["slurm_task"]
                .as_str()
                .is_some_and(|t| t.contains('_')),
            "{status}"
        );
    }
    let local = dir.path().join("local");
    let o = hairloop(&[
        "sweep",
        f,
        "--out",
        local.to_str().unwrap(),
        "--quiet",
        "--jobs",
        "2",
    ]);
    assert_eq!(code(&o), Some(0), "{}", stderr(&o));
    assert_eq!(result_tables(&sweep), result_tables(&sweep_dir(&local)));
}
