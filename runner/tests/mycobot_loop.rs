//! The whole loop through the real serial path: world `sim`, arm `mycobot` against the
//! firmware emulator on a pseudo-terminal — and every way the process can be told to end
//! stops the arm.

use hairloop::registry::Registry;
use hairloop::run::{run, RunOptions};
use hairloop_mycobot::{Emulator, EmulatorConfig};
use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// An experiment driving the emulated robot. World `sim` does not see what a real arm does,
/// so the experiment declares its loop open.
fn experiment(dir: &Path, port: &str, trials: u32, iterations: u32) -> std::path::PathBuf {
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
    let opts = RunOptions {
        overrides: Vec::new(),
        out: Some(out.path().to_path_buf()),
        resume: None,
        quiet: true,
    };
    let outcome = run(
        &file,
        &opts,
        &Registry::builtin(),
        Arc::new(AtomicBool::new(false)),
    )
    .unwrap_or_else(|e| panic!("{e}"));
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
fn every_catchable_signal_stops_the_arm_and_keeps_the_journal() {
    for signal in ["INT", "TERM", "HUP"] {
        // real time: a stroke takes seconds, so the signal arrives during a motion
        let mut emulator = Emulator::spawn(EmulatorConfig {
            time_scale: 1.0,
            ..Default::default()
        })
        .unwrap();
        let tmp = tempfile::tempdir().unwrap();
        let file = experiment(tmp.path(), &emulator.path().display().to_string(), 1, 3);
        let child = Command::new(env!("CARGO_BIN_EXE_hairloop"))
            .args(["run", file.to_str().unwrap(), "--quiet", "--out"])
            .arg(tmp.path().join("out"))
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while emulator.snapshot().moves_received == 0 {
            assert!(
                start.elapsed() < Duration::from_secs(120),
                "SIG{signal}: the arm never moved"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            emulator.snapshot().moving,
            "SIG{signal}: sent during a motion"
        );
        let sent = Command::new("kill")
            .args(["-s", signal, &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let o = child.wait_with_output().unwrap();
        std::thread::sleep(Duration::from_millis(100));
        let s = emulator.snapshot();
        emulator.shutdown();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "SIG{signal}: {stderr}");
        assert!(s.stops >= 1, "SIG{signal}: no STOP reached the robot");
        assert_eq!(s.moves_after_stop, 0, "SIG{signal}: moved after STOP");
        assert!(!s.moving, "SIG{signal}: still moving");
        assert!(
            stderr.contains("interrupted; the arm was stopped") && stderr.contains("--resume"),
            "SIG{signal}: {stderr}"
        );
        let journal = std::fs::read_dir(tmp.path().join("out/serial"))
            .unwrap()
            .next()
            .unwrap()
            .unwrap()
            .path()
            .join("journal.jsonl");
        assert!(
            std::fs::read_to_string(&journal)
                .unwrap()
                .starts_with("{\"type\":\"run\""),
            "SIG{signal}: the journal is kept"
        );
    }
}
