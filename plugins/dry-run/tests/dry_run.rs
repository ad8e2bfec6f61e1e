//! The dry-run arm writes what it would do, and refuses what it must not.

use hairloop_api::nalgebra::{Translation3, UnitQuaternion};
use hairloop_api::{
    parse_options, Arm, Factory, Phase, Pose, StageContext, StageError, Trajectory, Waypoint,
};
use hairloop_dry_run::{plugins, DryRunOptions, Record};
use std::path::PathBuf;

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hairloop-dry-run-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn trajectory(stroke: usize, x: f64) -> Trajectory {
    let rot = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
    let waypoints = [
        Phase::Approach,
        Phase::Contact,
        Phase::Contact,
        Phase::Retreat,
    ]
    .iter()
    .enumerate()
    .map(|(i, phase)| {
        let base = Pose::from_parts(Translation3::new(x, 0.01 * i as f64, 0.2), rot);
        Waypoint {
            camera: base,
            base,
            phase: *phase,
        }
    })
    .collect();
    Trajectory {
        waypoints,
        speed: 0.01,
        stroke,
    }
}

fn build(table: &str, ctx: &StageContext) -> Result<Box<dyn Arm>, StageError> {
    let p = plugins().remove(0);
    let Factory::Arm(make) = &p.factory else {
        panic!("an arm")
    };
    make(&toml::from_str(table).unwrap(), ctx)
}

#[test]
fn records_json_and_csv_and_continues_a_resumed_folder() {
    let dir = temp_dir("record");
    let ctx = StageContext {
        output_dir: Some(dir.clone()),
        ..StageContext::detached(1)
    };
    let mut arm = build("", &ctx).unwrap();
    let done = arm.execute(&trajectory(0, 0.15)).unwrap();
    assert_eq!(done.waypoints_done, 4);
    // 3 steps of 1 cm at 1 cm/s
    assert!((done.seconds - 3.0).abs() < 1e-9);
    arm.execute(&trajectory(1, 0.16)).unwrap();
    drop(arm);
    // a new arm on the same folder (a resumed run) appends
    let mut arm = build("", &ctx).unwrap();
    arm.execute(&trajectory(0, 0.17)).unwrap();

    let record: Record =
        serde_json::from_str(&std::fs::read_to_string(dir.join("poses.json")).unwrap()).unwrap();
    assert_eq!(record.trajectories.len(), 3);
    assert_eq!(
        record
            .trajectories
            .iter()
            .map(|t| t.index)
            .collect::<Vec<_>>(),
        [0, 1, 2]
    );
    assert_eq!(
        record.trajectories[1].waypoints,
        trajectory(1, 0.16).waypoints
    );
    let csv = std::fs::read_to_string(dir.join("poses.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 1 + 12, "one header, one row per waypoint");
    assert!(lines[0].starts_with("index,stroke,waypoint,phase"));
    let row: Vec<&str> = lines[5].split(',').collect();
    assert_eq!(&row[..4], ["1", "1", "0", "approach"]);
    assert_eq!(row.len(), lines[0].split(',').count());
    assert!((row[12].parse::<f64>().unwrap() - 0.16).abs() < 1e-12);
    // roll, pitch, yaw back in degrees
    assert!((row[15].parse::<f64>().unwrap() - 0.1f64.to_degrees()).abs() < 1e-9);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn refuses_bad_poses_without_recording_them() {
    let dir = temp_dir("refuse");
    let ctx = StageContext {
        output_dir: Some(dir.clone()),
        ..StageContext::detached(1)
    };
    let mut arm = build("", &ctx).unwrap();
    let err = arm.execute(&trajectory(2, 0.4)).unwrap_err();
    assert!(
        err.to_string()
            .contains("stroke 2 waypoint 0: flange x = 0.4000 m"),
        "{err}"
    );
    let mut nan = trajectory(0, 0.1);
    nan.waypoints[2].camera.translation.vector.y = f64::NAN;
    assert!(arm
        .execute(&nan)
        .unwrap_err()
        .to_string()
        .contains("not finite"));
    assert!(!dir.join("poses.json").exists(), "nothing recorded");
    // limits can be switched off
    let mut arm = build("check_limits = false", &ctx).unwrap();
    arm.execute(&trajectory(2, 0.4)).unwrap();
    // cancel
    ctx.cancel.store(true, std::sync::atomic::Ordering::Relaxed);
    assert_eq!(
        arm.execute(&trajectory(0, 0.1)).unwrap_err(),
        StageError::Interrupted
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn without_an_output_folder_it_writes_nothing_and_options_are_checked() {
    // as `hairloop check` builds it: no folder to write into, so the poses stay in memory
    let cwd_before: Vec<_> = std::fs::read_dir(".")
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let mut arm = build("", &StageContext::detached(1)).unwrap();
    let t = trajectory(2, 0.1);
    assert_eq!(arm.execute(&t).unwrap().waypoints_done, t.waypoints.len());
    let cwd_after: Vec<_> = std::fs::read_dir(".")
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(cwd_before, cwd_after, "no file written");
    let p = plugins().remove(0);
    assert_eq!(p.info.name, "dry-run");
    let bad: toml::Table = toml::from_str("file_stem = \"../x\"").unwrap();
    match (p.validate)(&bad) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "file_stem"),
        other => panic!("{other:?}"),
    }
    let unknown: toml::Table = toml::from_str("stem = \"x\"").unwrap();
    assert!((p.validate)(&unknown).is_err());
    let doc: String = p
        .info
        .options
        .iter()
        .map(|o| format!("{} = {}\n", o.key, o.default))
        .collect();
    let parsed: DryRunOptions = parse_options(&toml::from_str(&doc).unwrap()).unwrap();
    assert_eq!(parsed, DryRunOptions::default());
}
