//! The whole loop through the real serial path: world `sim`, arm `mycobot` against the
//! firmware emulator on a pseudo-terminal — and every way the process can be told to end
//! stops the arm.

use hairloop::registry::Registry;
use hairloop::run::{run, RunError, RunOptions};
use hairloop_mycobot::{Emulator, EmulatorConfig};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// An experiment driving the emulated robot. World `sim` does not see what a real arm does,
/// so the experiment declares its loop open.
pub(crate) fn experiment(
    dir: &Path,
    port: &str,
    trials: u32,
    iterations: u32,
) -> std::path::PathBuf {
    let file = dir.join("serial.toml");
    std::fs::write(
        &file,
        format!(
            "[experiment]\nname = \"serial\"\ntrials = {trials}\niterations = {iterations}\n\
             open_loop = true\n\n\
             [segmenter]\nkind = \"sim\"\nclose = 9\n\n\
             [arm]\nkind = \"mycobot\"\nport = \"{port}\"\n\n\
             [report]\npanels = false\n\n\
             [[method]]\nname = \"root-centric\"\nselector = \"root-centric\"\n"
        ),
    )
    .unwrap();
    file
}

/// `file` run in this process, its run folder under `out`.
fn run_quietly(file: &Path, out: &Path) -> hairloop::run::RunOutcome {
    let opts = RunOptions {
        out: Some(out.to_path_buf()),
        quiet: true,
        ..Default::default()
    };
    run(
        file,
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_run_drives_the_emulated_robot_one_trial_at_a_time() {
    let mut emulator = Emulator::spawn(EmulatorConfig {
        time_scale: 50.0,
        echo: true,
        ..Default::default()
    })
    .unwrap();
    let port = emulator.path().display().to_string();
    let out = tempfile::tempdir().unwrap();
    // two trials with the default `threads = 0`: the one serial port is never shared
    let file = experiment(out.path(), &port, 2, 2);
    let outcome = run_quietly(&file, out.path());
    let executed: u32 = outcome.records.iter().map(|r| r.strokes_executed).sum();
    let snapshot = emulator.snapshot();
    emulator.shutdown();
    assert!(
        executed >= 2,
        "strokes in both trials: {:?}",
        outcome.records
    );
    assert!(
        outcome
            .notes
            .iter()
            .any(|n| n.contains("arm `mycobot` owns one device: its trials run one at a time")),
        "{:?}",
        outcome.notes
    );
    // every executed stroke arrived as SEND_COORDS frames (command 0x25)
    let sends = snapshot.received.iter().filter(|f| f.cmd == 0x25).count();
    assert!(
        sends >= executed as usize * 3,
        "{sends} SEND_COORDS for {executed} strokes"
    );
}

#[test]
fn the_first_move_from_where_the_robot_stands_is_checked() {
    // the robot stands 0.2 m above the strokes (which lie 0.26–0.30 m up: below it, it would
    // stand in front of the face); a keep-out box between them is crossed only by the first
    // move, from where it stands: every stroke is refused, and since none will be reachable
    // while it stands there, the trial stops (resumable once it is moved) rather than record
    // iterations that comb nothing
    let mut emulator = Emulator::spawn(EmulatorConfig {
        time_scale: 50.0,
        start_coords: [212.0, -7.0, 500.0, -180.0, 0.0, -90.0],
        ..Default::default()
    })
    .unwrap();
    let port = emulator.path().display().to_string();
    let out = tempfile::tempdir().unwrap();
    let file = experiment(out.path(), &port, 1, 2);
    let mut text = std::fs::read_to_string(&file).unwrap();
    text += "\n[[safety.keep_out]]\nname = \"above\"\nmin_m = [0.0, -0.2, 0.40]\n\
             max_m = [0.4, 0.2, 0.42]\n";
    std::fs::write(&file, text).unwrap();
    let opts = RunOptions {
        out: Some(out.path().to_path_buf()),
        quiet: true,
        ..Default::default()
    };
    let outcome = run(
        &file,
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    );
    let snapshot = emulator.snapshot();
    emulator.shutdown();
    match outcome {
        Err(RunError::Failed {
            message, resumable, ..
        }) => {
            assert!(resumable, "{message}");
            assert!(
                message.contains(
                    "no stroke of this iteration can be reached from where the arm stands"
                ) && message.contains("first pose from where the arm stands")
                    && message.contains("keep-out box `above`"),
                "{message}"
            );
        }
        other => panic!("{other:?}"),
    }
    let sent = |cmd| snapshot.received.iter().filter(|f| f.cmd == cmd).count();
    assert!(sent(0x23) >= 1, "GET_COORDS asked where it stands");
    assert_eq!(sent(0x25), 0, "no SEND_COORDS: the robot never moved");
}

fn journaled_iterations(journal: &Path) -> usize {
    std::fs::read_to_string(journal)
        .map(|t| {
            t.lines()
                .filter(|l| l.contains("\"type\":\"iteration\""))
                .count()
        })
        .unwrap_or(0)
}

#[test]
fn every_catchable_signal_stops_the_arm_and_keeps_the_journal() {
    // a closed terminal can send SIGHUP twice: the second must not cut the stop short. Each
    // case has its own emulator and run, near real time (mostly waiting), so they run at once.
    // Three quit at once, but not before the arm has stopped (three kinds: a signal sent again
    // before it was taken would merge with the pending one). SIGUSR1, a scheduler's warning,
    // would end the process without STOP by its default action.
    let cases: [&[&str]; 6] = [
        &["INT"],
        &["TERM"],
        &["HUP", "HUP"],
        &["QUIT"],
        &["USR1"],
        &["HUP", "INT", "TERM"],
    ];
    std::thread::scope(|scope| {
        for signals in cases {
            scope.spawn(move || signal_stops_the_arm(signals));
        }
    });
}

/// One case of the test above: `signals` sent during a motion after a finished iteration.
fn signal_stops_the_arm(signals: &[&str]) {
    let name = signals.join("+");
    // 4 × real time: a stroke's moves still take about a second each, so the signal (sent
    // within ~20 ms of seeing the arm move) arrives during a motion
    let mut emulator = Emulator::spawn(EmulatorConfig {
        time_scale: 4.0,
        ..Default::default()
    })
    .unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let file = experiment(tmp.path(), &emulator.path().display().to_string(), 1, 3);
    let out = tmp.path().join("out");
    let hairloop = || Command::new(env!("CARGO_BIN_EXE_hairloop"));
    let child = hairloop()
        .args(["run", file.to_str().unwrap(), "--quiet", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // wait for a finished iteration in the journal and the arm moving again
    let start = Instant::now();
    let journal = loop {
        let journal = std::fs::read_dir(out.join("serial"))
            .ok()
            .and_then(|mut d| d.next())
            .map(|e| e.unwrap().path().join("journal.jsonl"));
        if let Some(j) = journal.filter(|j| journaled_iterations(j) >= 1) {
            if emulator.snapshot().moving {
                break j;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "SIG{name}: no motion after a finished iteration"
        );
        std::thread::sleep(Duration::from_millis(10));
    };
    let at_once = signals.len() >= 3;
    for signal in signals {
        if at_once {
            // back to back, well within the arm's polling interval
            let signal: nix::sys::signal::Signal = format!("SIG{signal}").parse().unwrap();
            let pid = nix::unistd::Pid::from_raw(child.id() as i32);
            nix::sys::signal::kill(pid, signal).unwrap();
            continue;
        }
        let sent = Command::new("kill")
            .args(["-s", signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        std::thread::sleep(Duration::from_millis(5));
    }
    let o = child.wait_with_output().unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let s = emulator.snapshot();
    let stderr = String::from_utf8_lossy(&o.stderr);
    // three at once: 130 when the third ends it, 1 when the orderly stop is quicker
    let codes: &[i32] = if at_once { &[1, 130] } else { &[1] };
    assert!(
        o.status.code().is_some_and(|c| codes.contains(&c)),
        "SIG{name}: {:?} {stderr}",
        o.status
    );
    assert!(
        s.stops >= 1,
        "SIG{name}: no STOP reached the robot: {stderr}"
    );
    assert!(
        s.moves_completed < s.moves_received,
        "SIG{name}: the signal came between motions, not during one"
    );
    assert_eq!(s.moves_after_stop, 0, "SIG{name}: moved after STOP");
    assert!(!s.moving, "SIG{name}: still moving");
    assert!(
        at_once
            || stderr.contains("interrupted; the arm was stopped") && stderr.contains("--resume"),
        "SIG{name}: {stderr}"
    );
    let kept = journaled_iterations(&journal);
    assert!(kept >= 1, "SIG{name}: the finished iterations are kept");
    if signals == ["TERM"] {
        // and the advice works: the run completes from where it stopped
        let run_dir = journal.parent().unwrap();
        let o = hairloop()
            .args(["run", file.to_str().unwrap(), "--quiet", "--resume"])
            .arg(run_dir)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert_eq!(
            journaled_iterations(&journal),
            4,
            "iterations 0 to 2 and the final"
        );
    }
    emulator.shutdown();
}
