//! `hairloop calibrate` end to end against the emulator: `collect` drives arm `mycobot` over
//! the serial protocol to `mycobot-sim-emulator`, whose `board` request renders the chessboard
//! on its flange where its hand–eye truth puts it; `hand-eye` recovers that truth from the
//! pairs within 1 mm and 0.5°; an experiment includes the fragment. Safety refuses a pose set
//! before the first motion; `camera` recovers the intrinsics of rendered views.

use hairloop::registry::Registry;
use hairloop_api::{Intrinsics, Pose};
use hairloop_calibrate::Board;
use nalgebra::{Translation3, UnitQuaternion};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

const EMULATOR: &str = env!("CARGO_BIN_EXE_mycobot-sim-emulator");
const HAIRLOOP: &str = env!("CARGO_BIN_EXE_hairloop");

/// The emulator's truth: the default `camera_to_base` moved by a few mm and degrees.
const TRUTH: [f64; 6] = [-0.142, 0.011, 0.137, -87.0, 2.0, -93.5];
/// The board on the flange (metres, degrees).
const IN_FLANGE: [f64; 6] = [-0.06, -0.0375, 0.01, 0.0, 0.0, 0.0];

fn board() -> Board {
    Board::new(9, 6, 0.015).unwrap()
}

fn pose(v: [f64; 6]) -> Pose {
    hairloop_calibrate::pose_from_xyz_rpy([v[0], v[1], v[2]], [v[3], v[4], v[5]])
}

struct Served(Child);

impl Drop for Served {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

const CHESSBOARD: [&str; 4] = ["--board", "9x6", "--square-mm", "15"];
const CHARUCO: [&str; 6] = ["--charuco", "9x7", "--square-mm", "16", "--marker-mm", "12"];

/// A serving emulator with a board (`target`: its flags) mounted; its pty and socket.
fn serve(dir: &Path, target: &[&str]) -> (Served, String, PathBuf) {
    let socket = dir.join("sim.sock");
    let csv = |v: [f64; 6]| v.map(|x| x.to_string()).join(",");
    let mut child = Command::new(EMULATOR)
        .args(["serve", "--time-scale", "200", "--socket"])
        .arg(&socket)
        .args(["--camera-to-base", &csv(TRUTH)])
        .args(target)
        .args(["--board-in-flange", &csv(IN_FLANGE)])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap()).lines();
    let pty = lines.next().unwrap().unwrap();
    lines.next().unwrap().unwrap();
    (Served(child), pty, socket)
}

/// An experiment for the emulated setup: world `camera` viewing through the emulator's `board`
/// request, arm `mycobot` on its pty; `extra` appended.
fn experiment(dir: &Path, pty: &str, socket: &Path, extra: &str) -> PathBuf {
    let board = format!(
        "[\"{EMULATOR}\", \"board\", \"--socket\", \"{}\", \"--out\", \"{{dir}}\"]",
        socket.display()
    );
    let text = format!(
        "[experiment]\nname = \"calibration\"\n\n[world]\nkind = \"camera\"\ncapture = {board}\n\
         target_capture = {board}\n\n[arm]\nkind = \"mycobot\"\nport = \"{pty}\"\n\n\
         [[method]]\nname = \"root-centric\"\nselector = \"root-centric\"\n{extra}"
    );
    let path = dir.join(format!("calibration-{}.toml", extra.len()));
    std::fs::write(&path, text).unwrap();
    path
}

/// The flange poses that show the board at views tilted about different axes: the chain
/// `flange = camera_to_base · board_in_camera · board_in_flange⁻¹` solved with the truth, as
/// an operator jogging the arm would find them; written as the arm's coordinates.
fn poses_file(dir: &Path, centre: nalgebra::Vector3<f64>) -> PathBuf {
    let views = [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.36]),
        ([20.0, 0.0, 5.0], [0.01, -0.01, 0.37]),
        ([-20.0, 5.0, -5.0], [-0.01, 0.01, 0.38]),
        ([0.0, 25.0, 10.0], [0.015, 0.0, 0.36]),
        ([5.0, -25.0, -10.0], [-0.015, 0.01, 0.35]),
        ([15.0, 15.0, 20.0], [0.0, 0.01, 0.40]),
        ([-15.0, -15.0, -20.0], [0.005, -0.01, 0.39]),
        ([10.0, -20.0, 30.0], [-0.005, 0.0, 0.36]),
    ];
    let mut text = String::from("# flange poses (mm, degrees) that show the board to the camera\n");
    for (rpy, at) in views {
        let r = rpy.map(|d: f64| d.to_radians());
        let in_camera = Pose::from_parts(
            Translation3::new(at[0], at[1], at[2]),
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        ) * Pose::from_parts((-centre).into(), UnitQuaternion::identity());
        let flange = pose(TRUTH) * in_camera * pose(IN_FLANGE).inverse();
        let c = hairloop_mycobot::pose_to_coords(&flange);
        text.push_str(&format!("[[pose]]\ncoords = {:?}\n", c));
    }
    let path = dir.join("poses.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn hairloop(args: &[&str]) -> Output {
    Command::new(HAIRLOOP).args(args).output().unwrap()
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn path(p: &Path) -> String {
    p.to_str().unwrap().to_string()
}

/// A served emulator with `target` on its flange, `calibrate collect` run against it into
/// `dir/pairs`: the emulator (kept alive), its pty and socket, and the pairs folder.
fn collected(
    dir: &Path,
    target: &[&str],
    centre: nalgebra::Vector3<f64>,
) -> (Served, String, PathBuf, PathBuf) {
    let (served, pty, socket) = serve(dir, target);
    let exp = experiment(dir, &pty, &socket, "");
    let poses = poses_file(dir, centre);
    let pairs = dir.join("pairs");
    let out = hairloop(&[
        "calibrate",
        "collect",
        &path(&exp),
        "--poses",
        &path(&poses),
        "--out",
        &path(&pairs),
        "--settle-s",
        "0",
    ]);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("8 pairs in"), "{}", text(&out));
    (served, pty, socket, pairs)
}

/// `calibrate hand-eye PAIRS <target> --out OUT`.
fn hand_eye(pairs: &Path, target: &[&str], out: &Path) -> Output {
    let (pairs, out) = (path(pairs), path(out));
    let mut args = vec!["calibrate", "hand-eye", pairs.as_str()];
    args.extend(target);
    args.extend(["--out", out.as_str()]);
    hairloop(&args)
}

#[test]
fn collected_pairs_give_back_the_emulators_camera_pose_and_an_experiment_includes_it() {
    let dir = tempfile::tempdir().unwrap();
    let (_served, pty, socket, pairs) = collected(dir.path(), &CHESSBOARD, board().centre());
    // each pair: the view and the flange as the arm read it back
    let first: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(pairs.join("000/flange.json")).unwrap())
            .unwrap();
    assert_eq!(first["coords"].as_array().map(Vec::len), Some(6), "{first}");
    assert_eq!(first["xyz_m"].as_array().map(Vec::len), Some(3), "{first}");
    assert!(pairs.join("000/rgb.png").is_file() && pairs.join("007/intrinsics.json").is_file());

    let fragment = dir.path().join("hand-eye.toml");
    let out = hand_eye(&pairs, &CHESSBOARD, &fragment);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("pair 007: residual"), "{}", text(&out));
    // never over an existing calibration
    let again = hand_eye(&pairs, &CHESSBOARD, &fragment);
    assert!(!again.status.success() && text(&again).contains("never overwritten"));

    // two pairs cannot fix the transform: refused with the reason, nothing written
    let few = dir.path().join("few");
    for k in ["000", "001"] {
        let to = few.join(k);
        std::fs::create_dir_all(&to).unwrap();
        for f in ["rgb.png", "flange.json", "intrinsics.json"] {
            std::fs::copy(pairs.join(k).join(f), to.join(f)).unwrap();
        }
    }
    let refused = dir.path().join("refused.toml");
    let out = hand_eye(&few, &CHESSBOARD, &refused);
    assert!(
        !out.status.success() && text(&out).contains("2 pair(s)"),
        "{}",
        text(&out)
    );
    assert!(!refused.exists());
    // the wrong board: every pair is skipped, each with its reason — a 7×4 patch found inside
    // the 9×6 board fits no view of a 7×4 board and is caught by the reprojection check
    let out = hand_eye(&pairs, &["--board", "7x4", "--square-mm", "15"], &refused);
    assert!(
        !out.status.success()
            && text(&out).contains("pair 000 not used: no 7×4 chessboard")
            && text(&out).contains("fit a view of the board only to"),
        "{}",
        text(&out)
    );

    // an experiment takes it by `include`, and its camera_to_base is the emulator's truth
    let name = fragment.file_name().unwrap().to_str().unwrap();
    let with = experiment(dir.path(), &pty, &socket, "");
    let body = std::fs::read_to_string(&with).unwrap();
    std::fs::write(&with, format!("include = [\"{name}\"]\n{body}")).unwrap();
    let loaded = hairloop::config::load(&with, &[], &Registry::builtin()).unwrap();
    assert_eq!(
        loaded.included,
        [format!("included `{name}` sets trajectory.camera_to_base")]
    );
    let (camera_to_base, _) = loaded.settings.trajectory.poses().unwrap();
    let off = pose(TRUTH).inverse() * camera_to_base;
    let (mm, deg) = (
        off.translation.vector.norm() * 1000.0,
        off.rotation.angle().to_degrees(),
    );
    assert!(
        mm < 1.0 && deg < 0.5,
        "calibrated camera off by {mm:.3} mm, {deg:.3}°"
    );
    let effective: toml::Table = toml::from_str(&loaded.effective_toml).unwrap();
    assert!(
        effective["trajectory"].get("camera_to_base").is_some()
            && !effective.contains_key("include"),
        "the run's config holds the included values, not the include:\n{}",
        loaded.effective_toml
    );
    eprintln!("calibrated camera off by {mm:.3} mm, {deg:.3}°");
    // a key set both in the file and in the fragment is refused, naming both
    std::fs::write(
        &with,
        format!(
            "include = [\"{name}\"]\n{body}\n[trajectory.camera_to_base]\nxyz = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]\n"
        ),
    )
    .unwrap();
    let e = hairloop::config::load(&with, &[], &Registry::builtin())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("trajectory.camera_to_base") && e.contains(name),
        "{e}"
    );
}

#[test]
fn a_pose_outside_the_safety_rules_refuses_the_whole_collection_before_any_motion() {
    let dir = tempfile::tempdir().unwrap();
    let (_served, pty, socket) = serve(dir.path(), &CHESSBOARD);
    let keep_out = "\n[[safety.keep_out]]\nname = \"camera\"\nmin_m = [0.05, -0.1, 0.0]\nmax_m = [0.08, 0.1, 0.3]\n";
    let exp = experiment(dir.path(), &pty, &socket, keep_out);
    let poses = dir.path().join("poses.toml");
    // the second pose is fine, but the straight move to it crosses the keep-out box
    std::fs::write(
        &poses,
        "[[pose]]\ncoords = [30.0, 0.0, 150.0, -90.0, 0.0, -90.0]\n\
         [[pose]]\ncoords = [150.0, 0.0, 150.0, -90.0, 0.0, -90.0]\n",
    )
    .unwrap();
    let pairs = dir.path().join("pairs");
    let p = |p: &Path| p.to_str().unwrap().to_string();
    let out = hairloop(&[
        "calibrate",
        "collect",
        &p(&exp),
        "--poses",
        &p(&poses),
        "--out",
        &p(&pairs),
    ]);
    assert!(!out.status.success());
    let t = text(&out);
    assert!(
        t.contains("the move to pose 1")
            && t.contains("keep-out box `camera`")
            && t.contains("nothing was moved"),
        "{t}"
    );
    assert!(
        !pairs.exists(),
        "nothing is written for a refused collection"
    );
    // a person in front of the arm: refused as well
    let exp = experiment(dir.path(), &pty, &socket, "\n[safety]\nperson = true\n");
    let out = hairloop(&[
        "calibrate",
        "collect",
        &p(&exp),
        "--poses",
        &p(&poses),
        "--out",
        &p(&pairs),
    ]);
    assert!(
        !out.status.success() && text(&out).contains("person = true"),
        "{}",
        text(&out)
    );
    // recorded frames replayed show the same views whatever the arm does: refused before any
    // motion even when the experiment declares an open loop (a run's notion)
    let session = dir.path().join("session/000");
    std::fs::create_dir_all(&session).unwrap();
    let replay = dir.path().join("replay.toml");
    std::fs::write(
        &replay,
        format!(
            "[experiment]\nname = \"replay\"\nopen_loop = true\n\n[world]\nkind = \"camera\"\n\
             frames = \"session\"\ntarget = \"session/000\"\n\n[arm]\nkind = \"mycobot\"\n\
             port = \"{pty}\"\n\n[[method]]\nname = \"a\"\nselector = \"random\"\n"
        ),
    )
    .unwrap();
    let out = hairloop(&[
        "calibrate",
        "collect",
        &p(&replay),
        "--poses",
        &p(&poses),
        "--out",
        &p(&pairs),
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out).contains("shows no scene the arm moves")
            && text(&out).contains("nothing was moved"),
        "{}",
        text(&out)
    );
    assert!(!pairs.exists());
    // an experiment file that does not load is a usage error, as for `check`
    let out = hairloop(&[
        "calibrate",
        "collect",
        "no/such.toml",
        "--poses",
        &p(&poses),
        "--out",
        &p(&pairs),
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

#[test]
fn calibrate_camera_recovers_rendered_intrinsics_and_names_images_without_the_board() {
    let dir = tempfile::tempdir().unwrap();
    let k = Intrinsics {
        fx: 520.0,
        fy: 522.0,
        cx: 322.0,
        cy: 236.0,
        width: 640,
        height: 480,
    };
    let b = Board::new(9, 6, 0.02).unwrap();
    let mut images = Vec::new();
    for (i, (rpy, z)) in [
        ([0.0, 0.0, 0.0], 0.40),
        ([25.0, 0.0, 10.0], 0.42),
        ([-25.0, 5.0, -10.0], 0.45),
        ([0.0, 30.0, 90.0], 0.40),
        ([5.0, -30.0, -20.0], 0.38),
        ([20.0, 20.0, 180.0], 0.47),
    ]
    .iter()
    .enumerate()
    {
        let r = rpy.map(|d: f64| d.to_radians());
        let at = Pose::from_parts(
            Translation3::new(0.0, 0.0, *z),
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        ) * Pose::from_parts((-b.centre()).into(), UnitQuaternion::identity());
        let (rgb, _) = b.render(&at, &k);
        let path = dir.path().join(format!("view-{i}.png"));
        hairloop::image_io::write_rgb(&path, &rgb).unwrap();
        images.push(path.to_str().unwrap().to_string());
    }
    let blank = dir.path().join("blank.png");
    hairloop::image_io::write_rgb(&blank, &hairloop_api::Grid::new(640, 480, [90u8; 3])).unwrap();
    images.push(blank.to_str().unwrap().to_string());
    let out_file = dir.path().join("camera.json");
    let mut args = vec![
        "calibrate",
        "camera",
        "--board",
        "9x6",
        "--square-mm",
        "20",
        "--out",
    ];
    args.push(out_file.to_str().unwrap());
    args.extend(images.iter().map(String::as_str));
    let out = hairloop(&args);
    assert!(out.status.success(), "{}", text(&out));
    assert!(
        text(&out).contains("blank.png not used: no 9×6 chessboard"),
        "{}",
        text(&out)
    );
    let got: hairloop_calibrate::CameraModel =
        serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    assert!((got.intrinsics.fx - k.fx).abs() < 0.01 * k.fx, "{got:?}");
    assert!((got.intrinsics.cy - k.cy).abs() < 3.0, "{got:?}");
    // an odd-by-odd board's pose is ambiguous: refused as bad usage
    let out = hairloop(&[
        "calibrate",
        "camera",
        "--board",
        "9x7",
        "--square-mm",
        "20",
        "--out",
        "x.json",
        &images[0],
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("parity"));
}

#[test]
fn calibrate_camera_takes_charuco_views_even_of_part_of_the_board() {
    let dir = tempfile::tempdir().unwrap();
    let k = Intrinsics {
        fx: 600.0,
        fy: 600.0,
        cx: 320.0,
        cy: 240.0,
        width: 640,
        height: 480,
    };
    let board = hairloop_calibrate::Charuco::new(7, 5, 0.03, 0.022, "4x4_50").unwrap();
    let centre = nalgebra::Vector3::new(0.105, 0.075, 0.0);
    let mut images = Vec::new();
    for (i, (rpy, at)) in [
        ([0.0, 0.0, 0.0], [0.0, 0.0, 0.45]),
        ([25.0, 0.0, 5.0], [0.02, -0.01, 0.47]),
        ([-25.0, 5.0, -5.0], [-0.02, 0.01, 0.50]),
        ([0.0, 30.0, 10.0], [0.03, 0.0, 0.45]),
        ([5.0, -30.0, -10.0], [-0.03, 0.02, 0.43]),
        ([20.0, 20.0, 30.0], [0.0, 0.02, 0.55]),
        // a third of the board beyond the image's edge
        ([-10.0, 15.0, 0.0], [0.15, 0.0, 0.42]),
    ]
    .iter()
    .enumerate()
    {
        let r = rpy.map(|d: f64| d.to_radians());
        let pose = Pose::from_parts(
            Translation3::new(at[0], at[1], at[2]),
            UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
        ) * Pose::from_parts((-centre).into(), UnitQuaternion::identity());
        let (rgb, _) = board.render(&pose, &k).unwrap();
        let path = dir.path().join(format!("view-{i}.png"));
        hairloop::image_io::write_rgb(&path, &rgb).unwrap();
        images.push(path.to_str().unwrap().to_string());
    }
    let out_file = dir.path().join("camera.json");
    let mut args = vec![
        "calibrate",
        "camera",
        "--charuco",
        "7x5",
        "--square-mm",
        "30",
        "--marker-mm",
        "22",
        "--out",
    ];
    args.push(out_file.to_str().unwrap());
    args.extend(images.iter().map(String::as_str));
    let out = hairloop(&args);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("7 views"), "{}", text(&out));
    let got: hairloop_calibrate::CameraModel =
        serde_json::from_str(&std::fs::read_to_string(&out_file).unwrap()).unwrap();
    assert!((got.intrinsics.fx - k.fx).abs() < 0.01 * k.fx, "{got:?}");
    // a ChArUco board needs its marker size; a chessboard and a ChArUco board at once is one too many
    let out = hairloop(&[
        "calibrate",
        "camera",
        "--charuco",
        "7x5",
        "--square-mm",
        "30",
        "--out",
        "x.json",
        &images[0],
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
    assert!(text(&out).contains("--marker-mm"), "{}", text(&out));
    let out = hairloop(&[
        "calibrate",
        "camera",
        "--board",
        "9x6",
        "--charuco",
        "7x5",
        "--square-mm",
        "30",
        "--out",
        "x.json",
        &images[0],
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out));
}

/// The camera pose a fragment gives, against the emulator's truth: (mm, degrees).
fn error_of(fragment: &Path) -> (f64, f64) {
    let table: toml::Table = toml::from_str(&std::fs::read_to_string(fragment).unwrap()).unwrap();
    let t = &table["trajectory"]["camera_to_base"];
    let v = |k: &str| -> [f64; 3] {
        let a = t[k].as_array().unwrap();
        [0, 1, 2].map(|i| a[i].as_float().unwrap())
    };
    let got = hairloop_calibrate::pose_from_xyz_rpy(v("xyz"), v("rpy"));
    let off = pose(TRUTH).inverse() * got;
    (
        off.translation.vector.norm() * 1000.0,
        off.rotation.angle().to_degrees(),
    )
}

#[test]
fn charuco_pairs_give_back_the_emulators_camera_pose_too() {
    let dir = tempfile::tempdir().unwrap();
    let centre = nalgebra::Vector3::new(0.072, 0.056, 0.0);
    let (_served, _, _, pairs) = collected(dir.path(), &CHARUCO, centre);
    let fragment = dir.path().join("hand-eye.toml");
    let out = hand_eye(&pairs, &CHARUCO, &fragment);
    assert!(out.status.success(), "{}", text(&out));
    assert!(text(&out).contains("ChArUco board"), "{}", text(&out));
    let (mm, deg) = error_of(&fragment);
    eprintln!("calibrated camera (ChArUco) off by {mm:.3} mm, {deg:.3}°");
    assert!(
        mm < 1.0 && deg < 0.5,
        "calibrated camera off by {mm:.3} mm, {deg:.3}°"
    );
}
