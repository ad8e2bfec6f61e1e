//! Supervised execution: `hairloop run --confirm` on a pseudo-terminal in front of the myCobot
//! firmware emulator — y moves the arm, n skips the iteration's strokes, q stops the arm and
//! keeps the journal; without a terminal the run is refused. And the session's caps
//! (`[safety] max_strokes`, `max_motion_s`) stop a run before the iteration that would pass
//! them.

use crate::mycobot_loop::experiment;
use hairloop::config::Override;
use hairloop::record::IterationRecord;
use hairloop::registry::Registry;
use hairloop::run::{run, RunError, RunOptions};
use hairloop_mycobot::{Emulator, EmulatorConfig};
use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const SEND_COORDS: u8 = 0x25;
const STOP: u8 = 0x29;

/// The master side of a pseudo-terminal, everything written to it kept.
struct Terminal {
    master: Arc<OwnedFd>,
    seen: Arc<Mutex<String>>,
}

impl Terminal {
    /// A terminal and its slave side, for the child's stdin, stdout and stderr.
    fn open() -> (Terminal, OwnedFd) {
        let pty = nix::pty::openpty(None, None).unwrap();
        let master = Arc::new(pty.master);
        let seen = Arc::new(Mutex::new(String::new()));
        let (m, s) = (master.clone(), seen.clone());
        std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            loop {
                let mut fds = [PollFd::new(m.as_fd(), PollFlags::POLLIN)];
                match poll(&mut fds, PollTimeout::from(100u16)) {
                    Ok(0) => continue,
                    Ok(_) => {}
                    Err(_) => return,
                }
                match nix::unistd::read(std::os::fd::AsRawFd::as_raw_fd(&*m), &mut buf) {
                    Ok(0) | Err(_) => return, // EIO: every slave is closed
                    Ok(n) => s
                        .lock()
                        .unwrap()
                        .push_str(&String::from_utf8_lossy(&buf[..n])),
                }
            }
        });
        (Terminal { master, seen }, pty.slave)
    }

    /// Waits for the `n`-th (0-based) occurrence of `text`; what was shown before it.
    fn wait_for(&self, text: &str, n: usize, child: &mut Child) -> String {
        let start = Instant::now();
        loop {
            let seen = self.seen.lock().unwrap().clone();
            if let Some((at, _)) = seen.match_indices(text).nth(n) {
                return seen[..at].to_string();
            }
            if let Ok(Some(status)) = child.try_wait() {
                std::thread::sleep(Duration::from_millis(200));
                panic!(
                    "exited ({status}) before `{text}` #{n}:\n{}",
                    self.seen.lock().unwrap()
                );
            }
            assert!(
                start.elapsed() < Duration::from_secs(300),
                "no `{text}` #{n} in:\n{seen}"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn answer(&self, line: &str) {
        nix::unistd::write(self.master.as_fd(), format!("{line}\n").as_bytes()).unwrap();
    }

    fn text(&self) -> String {
        self.seen.lock().unwrap().clone()
    }
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The iteration records of the one run folder under `out`.
fn journal(out: &Path) -> Vec<IterationRecord> {
    let runs: Vec<PathBuf> = std::fs::read_dir(out.join("serial"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(runs.len(), 1, "{runs:?}");
    records_in(&runs[0])
}

fn records_in(run_dir: &Path) -> Vec<IterationRecord> {
    std::fs::read_to_string(run_dir.join("journal.jsonl"))
        .unwrap()
        .lines()
        .filter(|l| l.contains("\"type\":\"iteration\""))
        .map(|l| {
            let mut v: serde_json::Value = serde_json::from_str(l).unwrap();
            v.as_object_mut().unwrap().remove("type");
            serde_json::from_value(v).unwrap()
        })
        .collect()
}

/// The iteration of the last plan shown (`..., iteration N: K stroke(s) planned`).
fn last_iteration(shown: &str) -> u32 {
    let (at, _) = shown.match_indices(", iteration ").last().unwrap();
    let rest = &shown[at + ", iteration ".len()..];
    rest.split(':').next().unwrap().parse().unwrap()
}

/// The firmware emulator, its motions 50 times faster than the arm's.
fn fast_emulator() -> Emulator {
    Emulator::spawn(EmulatorConfig {
        time_scale: 50.0,
        echo: true,
        ..Default::default()
    })
    .unwrap()
}

fn sends(emulator: &Emulator) -> usize {
    let s = emulator.snapshot();
    s.received.iter().filter(|f| f.cmd == SEND_COORDS).count()
}

/// `hairloop run FILE --confirm --out OUT` on a terminal of its own.
fn confirming(file: &Path, out: &Path) -> (Terminal, Child) {
    let (terminal, slave) = Terminal::open();
    let child = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .arg("run")
        .arg(file)
        .arg("--confirm")
        .arg("--out")
        .arg(out)
        .current_dir(repo())
        .stdin(Stdio::from(slave.try_clone().unwrap()))
        .stdout(Stdio::from(slave.try_clone().unwrap()))
        .stderr(Stdio::from(slave))
        .spawn()
        .unwrap();
    (terminal, child)
}

#[test]
fn confirm_asks_before_every_motion_y_moves_n_skips_q_stops_and_keeps_the_journal() {
    let mut emulator = fast_emulator();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let file = experiment(dir.path(), &emulator.path().display().to_string(), 1, 6);
    let (terminal, mut child) = confirming(&file, &out);
    let prompt = "execute these strokes?";

    let shown = terminal.wait_for(prompt, 0, &mut child);
    let yes = last_iteration(&shown);
    assert_eq!(sends(&emulator), 0, "nothing moves before the answer");
    // the plan as shown: the strokes' poses and the overlay written before asking
    assert!(shown.contains("flange x "), "{shown}");
    let overlay = shown
        .lines()
        .find_map(|l| l.trim().strip_prefix("overlay: "))
        .unwrap_or_else(|| panic!("{shown}"));
    assert!(Path::new(overlay.trim()).is_file(), "{overlay}");
    assert!(overlay.trim().ends_with("-plan.png"), "{overlay}");
    // a double `y` (typed ahead of the next prompt) answers this one only
    terminal.answer("y\ny");

    let no = last_iteration(&terminal.wait_for(prompt, 1, &mut child));
    let after_yes = sends(&emulator);
    assert!(after_yes >= 3, "y moved the arm: {after_yes} SEND_COORDS");
    std::thread::sleep(Duration::from_millis(700));
    assert_eq!(
        sends(&emulator),
        after_yes,
        "the typed-ahead y moved nothing"
    );
    assert_eq!(terminal.text().matches(prompt).count(), 2, "still asking");
    terminal.answer("maybe"); // asked again
    terminal.wait_for("answer y, n or q", 0, &mut child);
    terminal.answer("n");

    // (the prompt after `maybe` was the third)
    let before_q = terminal.wait_for(prompt, 3, &mut child);
    assert_eq!(sends(&emulator), after_yes, "n moved nothing");
    let stopped_before = emulator
        .snapshot()
        .received
        .iter()
        .filter(|f| f.cmd == STOP)
        .count();
    terminal.answer("q");
    let status = child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let text = terminal.text();
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(text.contains("stopped by the operator"), "{text}");
    assert!(text.contains("the arm was stopped"), "{text}");
    let snapshot = emulator.snapshot();
    emulator.shutdown();
    assert_eq!(
        snapshot
            .received
            .iter()
            .filter(|f| f.cmd == SEND_COORDS)
            .count(),
        after_yes,
        "q moved nothing"
    );
    let stops = snapshot.received.iter().filter(|f| f.cmd == STOP).count();
    assert!(stops > stopped_before, "q sent STOP");

    // the journal keeps every iteration finished before q, the skipped strokes marked
    let records = journal(&out);
    let quit = last_iteration(&before_q);
    assert_eq!(records.len() as u32, quit, "{records:?}");
    let yes = &records[yes as usize];
    assert!(yes.strokes_executed > 0, "{yes:?}");
    let no = &records[no as usize];
    assert_eq!(no.strokes_executed, 0, "{no:?}");
    assert!(no
        .strokes
        .iter()
        .any(|s| s.refused_by.as_deref() == Some("operator")));
}

#[test]
fn an_arm_moved_by_hand_while_the_operator_decides_is_not_sent_on() {
    let mut emulator = fast_emulator();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let file = experiment(dir.path(), &emulator.path().display().to_string(), 1, 2);
    let (terminal, mut child) = confirming(&file, &out);
    terminal.wait_for("execute these strokes?", 0, &mut child);
    // the moves were checked from where the arm stood; it is jogged 10 cm aside meanwhile
    let mut jogged = emulator.snapshot().coords;
    jogged[1] += 100.0;
    emulator.move_by_hand(jogged);
    terminal.answer("y");
    let status = child.wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let text = terminal.text();
    emulator.shutdown();
    assert_eq!(status.code(), Some(1), "{text}");
    assert!(
        text.contains("the arm was moved while the operator decided: it stands 100 mm"),
        "{text}"
    );
    assert_eq!(sends(&emulator), 0, "nothing was sent");
}

#[test]
fn confirm_without_a_terminal_is_refused_before_anything_starts() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let file = experiment(dir.path(), "/dev/null", 1, 1);
    let o = Command::new(env!("CARGO_BIN_EXE_hairloop"))
        .arg("run")
        .arg(&file)
        .arg("--confirm")
        .arg("--out")
        .arg(&out)
        .current_dir(repo())
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("stdin is not a terminal") && err.contains("rather than assume yes"),
        "{err}"
    );
    assert!(!out.exists(), "no run folder");
}

/// A closed sim loop with `[safety]` caps, run until they stop it.
fn capped(sets: &[&str]) -> (Vec<IterationRecord>, String) {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("capped.toml");
    std::fs::write(
        &file,
        "[experiment]\nname = \"capped\"\ntrials = 1\niterations = 4\n\n\
         [segmenter]\nkind = \"sim\"\nclose = 9\n\n\
         [report]\npanels = false\n\n\
         [[method]]\nname = \"root-centric\"\nselector = \"root-centric\"\n",
    )
    .unwrap();
    let opts = RunOptions {
        overrides: sets.iter().map(|s| Override::parse(s).unwrap()).collect(),
        out: Some(dir.path().join("out")),
        quiet: true,
        ..Default::default()
    };
    match run(
        &file,
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    ) {
        Err(RunError::Interrupted {
            run_dir,
            reason: Some(reason),
        }) => (records_in(&run_dir), reason),
        other => panic!("the caps should have stopped it: {other:?}"),
    }
}

#[test]
fn the_session_caps_stop_a_run_before_the_iteration_that_would_pass_them() {
    let (records, reason) = capped(&["safety.max_strokes=2"]);
    let executed: u32 = records.iter().map(|r| r.strokes_executed).sum();
    assert!(
        (1..=2).contains(&executed),
        "{executed} strokes: {records:?}"
    );
    assert!(records.len() < 4, "stopped early: {records:?}");
    assert!(
        reason.contains("max_strokes = 2")
            && reason.contains(&format!("iteration {}", records.len())),
        "{reason}"
    );
    // a second of motion is less than any stroke takes at 2 cm/s: nothing moves at all
    let (records, reason) = capped(&["safety.max_motion_s=1"]);
    assert!(records.is_empty(), "{records:?}");
    assert!(
        reason.contains("max_motion_s = 1") && reason.contains("iteration 0"),
        "{reason}"
    );
}

#[test]
fn a_resumed_session_on_a_real_arm_goes_on_and_combs_nothing_twice() {
    let mut emulator = fast_emulator();
    let dir = tempfile::tempdir().unwrap();
    let file = experiment(dir.path(), &emulator.path().display().to_string(), 1, 3);
    // one stroke per session: the cap stops each session after one iteration's strokes
    let opts = |resume: Option<PathBuf>| RunOptions {
        overrides: vec![Override::parse("safety.max_strokes=1").unwrap()],
        out: Some(dir.path().join("out")),
        resume,
        quiet: true,
        ..Default::default()
    };
    let session = |resume: Option<PathBuf>| -> (PathBuf, String) {
        match run(
            &file,
            &opts(resume),
            &Registry::builtin(),
            Arc::new(AtomicBool::new(false)),
        ) {
            Err(RunError::Interrupted {
                run_dir,
                reason: Some(reason),
            }) => (run_dir, reason),
            other => panic!("the cap should have stopped it: {other:?}"),
        }
    };
    let (run_dir, reason) = session(None);
    let first = records_in(&run_dir);
    let sent_first = sends(&emulator);
    assert!(reason.contains("max_strokes = 1"), "{reason}");
    assert!(sent_first >= 3, "{sent_first} SEND_COORDS");
    let n = first.len();
    assert!(n >= 1 && first.iter().map(|r| r.strokes_executed).sum::<u32>() == 1);

    // the resumed session starts at the next iteration: its one stroke is a new one
    let (again, reason) = session(Some(run_dir.clone()));
    assert_eq!(again, run_dir);
    assert!(reason.contains("max_strokes = 1"), "{reason}");
    let second = records_in(&run_dir);
    emulator.shutdown();
    assert!(
        second.len() > n,
        "the resumed session got further: {second:?}"
    );
    assert_eq!(
        second[..n],
        first[..],
        "the journaled iterations stay as they were"
    );
    let combed: u32 = second.iter().map(|r| r.strokes_executed).sum();
    assert_eq!(
        combed, 2,
        "one stroke per session, none repeated: {second:?}"
    );
}
