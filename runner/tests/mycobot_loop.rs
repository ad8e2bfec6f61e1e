//! The whole loop through the real serial path: world `sim`, arm `mycobot` against the
//! firmware emulator on a pseudo-terminal.

use hairloop::registry::Registry;
use hairloop::run::{run, RunOptions};
use hairloop_mycobot::{Emulator, EmulatorConfig};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

#[test]
fn a_run_drives_the_emulated_robot() {
    let mut emulator = Emulator::spawn(EmulatorConfig {
        time_scale: 50.0,
        echo: true,
        ..Default::default()
    })
    .unwrap();
    let port = emulator.path().display().to_string();
    let out = tempfile::tempdir().unwrap();
    let file = out.path().join("serial.toml");
    std::fs::write(
        &file,
        format!(
            "[experiment]\nname = \"serial\"\ntrials = 1\niterations = 2\n\n\
             [arm]\nkind = \"mycobot\"\nport = \"{port}\"\n\n\
             [[method]]\nname = \"root-centric\"\nselector = \"root-centric\"\n"
        ),
    )
    .unwrap();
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
    .unwrap();
    let executed: u32 = outcome.records.iter().map(|r| r.strokes_executed).sum();
    let snapshot = emulator.snapshot();
    emulator.shutdown();
    assert!(
        executed >= 1,
        "no stroke was executed: {:?}",
        outcome.records
    );
    // every executed stroke arrived as SEND_COORDS frames (command 0x25)
    let sends = snapshot.received.iter().filter(|f| f.cmd == 0x25).count();
    assert!(
        sends >= executed as usize * 3,
        "{sends} SEND_COORDS for {executed} strokes"
    );
}
