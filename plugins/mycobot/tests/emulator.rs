//! The arm backend against the emulator, through a real pseudo-terminal and `serialport`.

use hairloop_api::nalgebra::{Translation3, UnitQuaternion};
use hairloop_api::{
    parse_options, Arm, Factory, Phase, Pose, StageContext, StageError, Trajectory, Waypoint,
};
use hairloop_mycobot::protocol::cmd;
use hairloop_mycobot::{open, plugins, Emulator, EmulatorConfig, MyCobotOptions};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A comb stroke 40 mm long in the base frame, flange pointing forward.
fn trajectory(points: usize) -> Trajectory {
    let rot = UnitQuaternion::from_euler_angles(-90f64.to_radians(), 0.0, -90f64.to_radians());
    let waypoints = (0..points)
        .map(|i| {
            let y = -0.02 + 0.04 * i as f64 / (points - 1) as f64;
            let base = Pose::from_parts(Translation3::new(0.16, y, 0.2), rot);
            let phase = match i {
                0 => Phase::Approach,
                i if i + 1 == points => Phase::Retreat,
                _ => Phase::Contact,
            };
            Waypoint {
                camera: base,
                base,
                phase,
            }
        })
        .collect();
    Trajectory {
        waypoints,
        speed: 0.02,
        stroke: 0,
    }
}

fn emulator(faults: &[&str], echo: bool) -> Emulator {
    Emulator::spawn(EmulatorConfig {
        time_scale: 20.0,
        echo,
        delay: Duration::from_millis(2500),
        faults: faults.iter().map(|f| f.parse().unwrap()).collect(),
        ..EmulatorConfig::default()
    })
    .unwrap()
}

fn options(emu: &Emulator) -> MyCobotOptions {
    MyCobotOptions {
        port: emu.path().to_string_lossy().into_owned(),
        reply_timeout_ms: 1000,
        poll_interval_ms: 5,
        move_timeout_s: 10.0,
        stall_timeout_s: 0.5,
        ..MyCobotOptions::default()
    }
}

#[test]
fn a_full_trajectory_runs_through_the_pty() {
    let emu = emulator(&[], true);
    let mut arm = open(options(&emu), Arc::new(AtomicBool::new(false))).unwrap();
    let t = trajectory(6);
    let done = arm.execute(&t).unwrap();
    assert_eq!(done.waypoints_done, 6);
    let s = emu.snapshot();
    assert_eq!(s.moves_received, 6);
    assert_eq!(s.moves_completed, 6);
    assert_eq!(s.stops, 0);
    let sent: Vec<_> = s
        .received
        .iter()
        .filter(|f| f.cmd == cmd::SEND_COORDS)
        .collect();
    // linear mode; speed 20 mm/s of 200 mm/s full speed = 10 %
    assert!(sent
        .iter()
        .all(|f| f.payload[13] == 1 && f.payload[12] == 10));
    assert!(
        (s.coords[1] - 20.0).abs() < 0.2,
        "ends at y = 20 mm: {:?}",
        s.coords
    );
    assert!((s.coords[0] - 160.0).abs() < 0.2 && (s.coords[2] - 200.0).abs() < 0.2);
    // the first request is the power check
    assert_eq!(s.received[0].cmd, cmd::IS_POWER_ON);
    arm.stop().unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(emu.snapshot().stops, 1);
}

#[test]
fn noise_before_a_reply_is_skipped() {
    let emu = emulator(&["noise@1", "noise@3"], false);
    let mut arm = open(options(&emu), Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(arm.execute(&trajectory(4)).unwrap().waypoints_done, 4);
    assert_eq!(emu.snapshot().stops, 0);
}

#[test]
fn each_fault_ends_in_stop_and_a_clear_error_with_nothing_executed_after_it() {
    for (fault, says) in [
        ("drop@2", "no reply to"),
        ("garbage@2", "no reply to"),
        ("delay@2", "no reply to"),
        ("no-reply@2", "no reply to"),
        ("power-off@2", "lost power"),
        ("stall@2", "stood still"),
    ] {
        let emu = emulator(&[fault], false);
        let mut arm = open(options(&emu), Arc::new(AtomicBool::new(false))).unwrap();
        let err = arm.execute(&trajectory(5)).unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, StageError::Runtime(_)), "{fault}: {err:?}");
        assert!(msg.contains(says), "{fault}: {msg}");
        assert!(msg.contains("waypoint 1 of 5"), "{fault}: {msg}");
        assert!(msg.contains("STOP sent after 1 waypoint"), "{fault}: {msg}");
        std::thread::sleep(Duration::from_millis(50));
        let s = emu.snapshot();
        assert_eq!(
            s.moves_received, 2,
            "{fault}: no motion command after the fault"
        );
        assert_eq!(s.moves_after_stop, 0, "{fault}");
        assert_eq!(s.stops, 1, "{fault}: STOP received");
        assert_eq!(
            s.received.last().unwrap().cmd,
            cmd::STOP,
            "{fault}: STOP is the last word"
        );
        assert!(!s.moving, "{fault}: stopped");
    }
}

/// The speed byte never exceeds the trajectory's speed (which may be a person's cap): 3 mm/s
/// of 200 is 1 %, not 2; below 1 % the arm cannot go, and nothing is sent. A second opener
/// of the port is refused while the first holds it.
#[test]
fn the_speed_is_rounded_down_and_a_speed_below_the_slowest_is_refused() {
    let emu = emulator(&[], false);
    let mut arm = open(options(&emu), Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(arm.speed_byte(0.003).unwrap(), 1);
    assert_eq!(arm.speed_byte(0.02).unwrap(), 10);
    assert_eq!(arm.speed_byte(0.5).unwrap(), 30, "capped by `speed`");
    let mut t = trajectory(3);
    t.speed = 0.001;
    let msg = arm.execute(&t).unwrap_err().to_string();
    assert!(msg.contains("below the arm's slowest"), "{msg}");
    std::thread::sleep(Duration::from_millis(50));
    assert!(emu.snapshot().received.is_empty(), "nothing was sent");
    let second = open(options(&emu), Arc::new(AtomicBool::new(false)));
    let msg = second.err().expect("the port is held").to_string();
    assert!(msg.contains("another process"), "{msg}");
}

#[test]
fn a_pose_beyond_the_robots_limits_is_refused_before_the_first_byte() {
    let emu = emulator(&[], false);
    let mut arm = open(options(&emu), Arc::new(AtomicBool::new(false))).unwrap();
    let mut t = trajectory(5);
    t.waypoints[3].base.translation.vector.x = 0.35;
    let err = arm.execute(&t).unwrap_err();
    let msg = err.to_string();
    assert!(
        msg.contains("waypoint 3") && msg.contains("x = 350.0 mm"),
        "{msg}"
    );
    std::thread::sleep(Duration::from_millis(50));
    assert!(emu.snapshot().received.is_empty(), "nothing was sent");
}

#[test]
fn cancel_stops_the_arm_mid_trajectory() {
    let emu = Emulator::spawn(EmulatorConfig {
        time_scale: 1.0,
        ..EmulatorConfig::default()
    })
    .unwrap();
    let cancel = Arc::new(AtomicBool::new(false));
    let mut arm = open(options(&emu), cancel.clone()).unwrap();
    let flag = cancel.clone();
    let ctrl_c = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        flag.store(true, Ordering::Relaxed);
    });
    // 40 mm at 20 mm/s takes 2 s in real time
    let mut t = trajectory(2);
    t.waypoints[0].base.translation.vector.y = -0.1;
    let err = arm.execute(&t).unwrap_err();
    ctrl_c.join().unwrap();
    assert_eq!(err, StageError::Interrupted);
    std::thread::sleep(Duration::from_millis(50));
    let s = emu.snapshot();
    assert_eq!(s.stops, 1);
    assert!(!s.moving);
    assert_eq!(s.moves_after_stop, 0);
}

#[test]
fn cancel_does_not_wait_out_a_reply() {
    // the robot stops answering once it moves; a long reply timeout must not hold the STOP
    let emu = Emulator::spawn(EmulatorConfig {
        time_scale: 1.0,
        faults: vec!["no-reply@1".parse().unwrap()],
        ..EmulatorConfig::default()
    })
    .unwrap();
    let cancel = Arc::new(AtomicBool::new(false));
    let patient = MyCobotOptions {
        reply_timeout_ms: 30_000,
        ..options(&emu)
    };
    let mut arm = open(patient, cancel.clone()).unwrap();
    let flag = cancel.clone();
    let ctrl_c = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        flag.store(true, Ordering::Relaxed);
    });
    // waiting out the reply would end in its timeout's error, not the interrupt
    let err = arm.execute(&trajectory(2)).unwrap_err();
    ctrl_c.join().unwrap();
    assert_eq!(err, StageError::Interrupted);
    std::thread::sleep(Duration::from_millis(50));
    assert_eq!(emu.snapshot().stops, 1, "STOP sent");
}

#[test]
fn an_unpowered_robot_is_powered_on_or_refused() {
    let emu = Emulator::spawn(EmulatorConfig {
        powered: false,
        time_scale: 20.0,
        ..EmulatorConfig::default()
    })
    .unwrap();
    let refuse = MyCobotOptions {
        power_on: false,
        ..options(&emu)
    };
    let mut arm = open(refuse, Arc::new(AtomicBool::new(false))).unwrap();
    let err = arm.execute(&trajectory(3)).unwrap_err();
    assert!(err.to_string().contains("powered off"), "{err}");
    drop(arm);
    let mut arm = open(options(&emu), Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(arm.execute(&trajectory(3)).unwrap().waypoints_done, 3);
    assert!(emu
        .snapshot()
        .received
        .iter()
        .any(|f| f.cmd == cmd::POWER_ON));
}

#[test]
fn the_plugin_validates_and_builds_without_opening_the_port() {
    let p = plugins().remove(0);
    assert_eq!(p.info.name, "mycobot");
    let table: toml::Table = toml::from_str("port = \"/dev/no-such-port\"\nspeed = 40").unwrap();
    (p.validate)(&table).unwrap();
    let bad: toml::Table = toml::from_str("speed = 0").unwrap();
    match (p.validate)(&bad) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "speed"),
        other => panic!("{other:?}"),
    }
    let unknown: toml::Table = toml::from_str("sped = 10").unwrap();
    assert!(matches!(
        (p.validate)(&unknown),
        Err(StageError::Options { .. })
    ));
    let Factory::Arm(make) = &p.factory else {
        panic!("an arm")
    };
    // building the stage (what `hairloop check` does) refuses a device that does not exist,
    // at the `port` option
    match make(&table, &StageContext::detached(1)) {
        Err(StageError::Options { key, message }) => {
            assert_eq!(key, "port");
            assert!(message.contains("/dev/no-such-port"), "{message}");
        }
        Err(e) => panic!("{e:?}"),
        Ok(_) => panic!("built an arm on a port that does not exist"),
    }
    // and sends nothing to one that exists: the port is opened at the first motion
    let emu = emulator(&[], false);
    let at_emulator: toml::Table =
        toml::from_str(&format!("port = {:?}\npoll_interval_ms = 5", emu.path())).unwrap();
    let mut arm = make(&at_emulator, &StageContext::detached(1)).unwrap();
    arm.stop().unwrap();
    // the robot's limits are checked for every stroke of an iteration before any moves,
    // without the port
    let mut beyond = trajectory(5);
    beyond.waypoints[3].base.translation.vector.x = 0.35;
    let e = arm.check(&beyond).unwrap_err().to_string();
    assert!(
        e.contains("waypoint 3") && e.contains("x = 350.0 mm"),
        "{e}"
    );
    arm.check(&trajectory(3)).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert!(
        emu.snapshot().received.is_empty(),
        "built, checked and stopped: nothing sent"
    );
    assert_eq!(arm.execute(&trajectory(3)).unwrap().waypoints_done, 3);
    assert_eq!(emu.snapshot().moves_completed, 3);
    // every documented option parses with its documented default
    let doc: String = p
        .info
        .options
        .iter()
        .map(|o| format!("{} = {}\n", o.key, o.default))
        .collect();
    let parsed: MyCobotOptions = parse_options(&toml::from_str(&doc).unwrap()).unwrap();
    assert_eq!(parsed, MyCobotOptions::default());
    // and every option is documented: the Debug form lists the fields
    let fields = format!("{:?}", MyCobotOptions::default());
    assert_eq!(
        fields.matches(": ").count(),
        p.info.options.len(),
        "{fields}"
    );
}

#[test]
fn the_emulator_binary_prints_its_pty_and_serves_it() {
    use std::io::BufRead;
    /// Ends the emulator process however the test ends.
    struct Running(std::process::Child);
    impl Drop for Running {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let mut child = Running(
        std::process::Command::new(env!("CARGO_BIN_EXE_mycobot-emulator"))
            .args(["--time-scale", "20", "--echo", "--fault", "noise@1"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut line = String::new();
    std::io::BufReader::new(child.0.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let path = line.trim().to_string();
    assert!(path.starts_with("/dev/pts/"), "first line: {path:?}");
    let opts = MyCobotOptions {
        port: path.clone(),
        reply_timeout_ms: 1000,
        poll_interval_ms: 5,
        ..MyCobotOptions::default()
    };
    let mut arm = open(opts, Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(arm.execute(&trajectory(4)).unwrap().waypoints_done, 4);
    drop(child);

    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_mycobot-emulator"))
        .args(["--fault", "melt"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown fault `melt`"));
}
