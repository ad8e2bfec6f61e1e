//! The operations behind `camera`, `hand-eye` and `collect`, on files,
//! the experiment's arm and its world. The mathematics is `hairloop_calibrate`'s.
//!
//! A collection folder holds one pair per sub-folder `NNN/`: the view (`rgb.png` and the
//! capture's `intrinsics.json`, the frame layout's files) and `flange.json`, the flange's pose
//! in the base frame as the arm read it back (`xyz_m`, `rpy_deg` as `[trajectory]` writes
//! transforms, and the arm's own `coords`).

use hairloop::config::Experiment;
use hairloop_api::{Options, Phase, Pose, StageContext, StageKind, Trajectory, Waypoint};
use hairloop_calibrate::{CameraCalibration, CameraModel, HandEye, Pair, Target};
use hairloop_camera::frame;
use hairloop_mycobot::MyCobotOptions;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// A view whose corners fit the pinhole model worse than this (RMS, pixels) is not used: the
/// board size, the square or the intrinsics are wrong, or the image is blurred.
pub const MAX_VIEW_RMS_PX: f64 = 1.0;

pub const FLANGE: &str = "flange.json";

/// What `calibrate camera` found and which images it used.
pub struct CameraOutcome {
    pub calibration: CameraCalibration,
    pub used: Vec<PathBuf>,
    /// Images without the board, and why.
    pub skipped: Vec<(PathBuf, String)>,
}

/// The file `calibrate camera` writes: the frame layout's `intrinsics.json` keys, the
/// distortion, and how well it fits.
#[derive(Serialize)]
struct CameraFile<'a> {
    #[serde(flatten)]
    model: &'a CameraModel,
    rms_px: f64,
    board: &'a Target,
    views: Vec<ViewFit>,
    skipped: Vec<ViewFit>,
}

#[derive(Serialize)]
struct ViewFit {
    image: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    rms_px: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    reason: Option<String>,
}

/// Intrinsics and distortion from `images` of `board`, written to `out` (JSON).
pub fn camera(images: &[PathBuf], board: &Target, out: &Path) -> Result<CameraOutcome, String> {
    let mut size = None;
    let (mut views, mut used, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for path in images {
        let img = frame::read_rgb(path).map_err(|e| e.to_string())?;
        let this = (img.width(), img.height());
        match size {
            None => size = Some(this),
            Some(s) if s != this => {
                return Err(format!(
                    "{} is {}×{}, the first image {}×{}: every view must come from the same \
                     camera at the same resolution",
                    path.display(),
                    this.0,
                    this.1,
                    s.0,
                    s.1
                ))
            }
            _ => {}
        }
        match board.detect(&img) {
            Ok(c) => {
                views.push(c);
                used.push(path.clone());
            }
            Err(why) => skipped.push((path.clone(), why)),
        }
    }
    let (w, h) = size.ok_or("no images given")?;
    let calibration = hairloop_calibrate::calibrate_camera(&views, w, h).map_err(|e| {
        let mut m = e;
        for (p, why) in &skipped {
            m.push_str(&format!("\n  {}: {why}", p.display()));
        }
        m
    })?;
    let name = |p: &Path| p.display().to_string();
    let file = CameraFile {
        model: &calibration.model,
        rms_px: calibration.rms_px,
        board,
        views: used
            .iter()
            .zip(&calibration.view_rms_px)
            .map(|(p, rms)| ViewFit {
                image: name(p),
                rms_px: Some(*rms),
                reason: None,
            })
            .collect(),
        skipped: skipped
            .iter()
            .map(|(p, why)| ViewFit {
                image: name(p),
                rms_px: None,
                reason: Some(why.clone()),
            })
            .collect(),
    };
    write_new(out, &pretty_json(&file))?;
    Ok(CameraOutcome {
        calibration,
        used,
        skipped,
    })
}

/// The flange's pose as a collection records it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FlangeRecord {
    pub xyz_m: [f64; 3],
    pub rpy_deg: [f64; 3],
    /// The arm's own reading (myCobot: x, y, z in mm, rx, ry, rz in degrees), for the record.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub coords: Option<[f64; 6]>,
}

impl FlangeRecord {
    pub fn new(pose: &Pose, coords: Option<[f64; 6]>) -> FlangeRecord {
        let (xyz_m, rpy_deg) = hairloop_calibrate::xyz_rpy(pose);
        FlangeRecord {
            xyz_m,
            rpy_deg,
            coords,
        }
    }

    pub fn pose(&self) -> Pose {
        hairloop_calibrate::pose_from_xyz_rpy(self.xyz_m, self.rpy_deg)
    }
}

/// What `calibrate hand-eye` found and which pairs it used.
pub struct HandEyeOutcome {
    pub result: HandEye,
    pub used: Vec<String>,
    pub skipped: Vec<(String, String)>,
    pub fragment: String,
}

/// The camera's pose in the base frame from the pairs in `pairs_dir`, written to `out` as a
/// TOML fragment (`[trajectory.camera_to_base]`) an experiment includes. `camera` is a
/// `calibrate camera` file; without it each pair's own `intrinsics.json` (no distortion).
pub fn hand_eye(
    pairs_dir: &Path,
    board: &Target,
    camera: Option<&Path>,
    out: &Path,
) -> Result<HandEyeOutcome, String> {
    let model: Option<CameraModel> = match camera {
        Some(p) => Some(frame::read_json(p).map_err(|e| e.to_string())?),
        None => None,
    };
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(pairs_dir)
        .map_err(|e| format!("cannot read the pairs folder {}: {e}", pairs_dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join(FLANGE).is_file())
        .collect();
    dirs.sort();
    let (mut pairs, mut used, mut skipped) = (Vec::new(), Vec::new(), Vec::new());
    for dir in &dirs {
        let name = dir
            .file_name()
            .unwrap_or_default()
            .to_string_lossy()
            .to_string();
        let flange: FlangeRecord =
            frame::read_json(&dir.join(FLANGE)).map_err(|e| e.to_string())?;
        let img = frame::read_rgb(&dir.join(frame::RGB)).map_err(|e| e.to_string())?;
        let cam = match &model {
            Some(m) => m.clone(),
            None => {
                let k = frame::read_intrinsics(&dir.join(frame::INTRINSICS))
                    .map_err(|e| e.to_string())?;
                CameraModel::pinhole(k)
            }
        };
        if (cam.intrinsics.width, cam.intrinsics.height) != (img.width(), img.height()) {
            return Err(format!(
                "{}: the image is {}×{}, the camera's intrinsics are for {}×{}",
                dir.display(),
                img.width(),
                img.height(),
                cam.intrinsics.width,
                cam.intrinsics.height
            ));
        }
        let seen = board
            .detect(&img)
            .and_then(|c| hairloop_calibrate::board_pose(&c, &cam));
        match seen {
            Ok((_, rms)) if rms > MAX_VIEW_RMS_PX => skipped.push((
                name,
                format!(
                    "the corners fit a view of the board only to {rms:.2} px (RMS, more than \
                     {MAX_VIEW_RMS_PX}): wrong board size, square or intrinsics, or a blurred image"
                ),
            )),
            Ok((board_in_camera, _)) => {
                pairs.push(Pair {
                    flange_in_base: flange.pose(),
                    board_in_camera,
                });
                used.push(name);
            }
            Err(why) => skipped.push((name, why)),
        }
    }
    if dirs.is_empty() {
        return Err(format!(
            "{} holds no pairs (sub-folders with {FLANGE} and {}): run `hairloop calibrate \
             collect` first",
            pairs_dir.display(),
            frame::RGB
        ));
    }
    let result = hairloop_calibrate::hand_eye::solve(&pairs).map_err(|e| {
        let mut m = e;
        for (p, why) in &skipped {
            m.push_str(&format!("\n  pair {p} not used: {why}"));
        }
        m
    })?;
    let (mean_mm, mean_deg, worst_mm, worst_deg, worst) = result.summary();
    let mut comments = vec![
        format!(
            "hairloop calibrate hand-eye: eye-to-hand, {} pairs from {}, {}",
            pairs.len(),
            pairs_dir.display(),
            board.describe()
        ),
        format!(
            "residuals (the board's pose predicted vs seen): mean {mean_mm:.2} mm / {mean_deg:.2}°, \
             worst {worst_mm:.2} mm / {worst_deg:.2}° (pair {})",
            used[worst]
        ),
        "the camera's pose in the robot base frame, p_base = T · p_camera; an experiment takes \
         it with `include = [\"<this file>\"]`"
            .to_string(),
    ];
    if !skipped.is_empty() {
        comments.push(format!(
            "not used: {}",
            skipped
                .iter()
                .map(|(p, _)| p.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let fragment = hairloop_calibrate::hand_eye_fragment(&result, &comments);
    write_new(out, &fragment)?;
    Ok(HandEyeOutcome {
        result,
        used,
        skipped,
        fragment,
    })
}

/// Writes `text` to `path`, never over an existing file (a calibration is not lost to the next).
fn write_new(path: &Path, text: &str) -> Result<(), String> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
        .map_err(|e| match e.kind() {
            std::io::ErrorKind::AlreadyExists => format!(
                "{} exists: a calibration is never overwritten; move it away or choose another --out",
                path.display()
            ),
            _ => format!("cannot create {}: {e}", path.display()),
        })?;
    f.write_all(text.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", path.display()))
}

/// The poses file of `calibrate collect`: `[[pose]] coords = [x, y, z, rx, ry, rz]`, the
/// arm's coordinates (myCobot: mm and degrees, as its GET_COORDS reads them).
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PosesFile {
    pose: Vec<PoseEntry>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PoseEntry {
    coords: [f64; 6],
}

/// What `calibrate collect` is given besides the experiment.
pub struct CollectOptions {
    pub poses: PathBuf,
    pub out: PathBuf,
    /// Wait after the arm reports a pose reached before the view is taken.
    pub settle: Duration,
}

/// Drives the experiment's arm (`mycobot`) through the poses of `opts.poses`, every pose and
/// every straight move between them checked by the experiment's `[safety]` rules before the
/// first motion; at each, reads the flange's pose back and takes a view with the
/// experiment's world, writing one pair into `opts.out`. `progress` hears of each pair. On
/// any error or interrupt the arm is sent STOP; the pairs written stay.
pub fn collect(
    exp: &Experiment,
    opts: &CollectOptions,
    cancel: Arc<AtomicBool>,
    progress: &mut dyn FnMut(usize, usize, &FlangeRecord),
) -> Result<usize, String> {
    let file = exp.source_path();
    let arm_spec = &exp.file.arm;
    if arm_spec.kind != "mycobot" {
        return Err(format!(
            "{}: calibrate collect drives a real arm and reads its pose back: [arm] kind must \
             be `mycobot`, not `{}`",
            file.display(),
            arm_spec.kind
        ));
    }
    // each pose is paired with a view of the world: a world that shows nothing the arm moves
    // (a camera replaying recorded frames) would pair poses with unrelated views, whatever
    // `open_loop` (a run's notion) says
    let can = |kind, spec: &hairloop::config::StageSpec| {
        exp.registry
            .get(kind, &spec.kind)
            .map(|p| p.capabilities_of(&spec.options))
            .unwrap_or_default()
    };
    let (world_can, arm_can) = (
        can(StageKind::World, &exp.file.world),
        can(StageKind::Arm, arm_spec),
    );
    if world_can.scene.is_none() || world_can.scene != arm_can.scene {
        return Err(format!(
            "{}: calibrate collect pairs each pose of the arm with a view of the world, and \
             world `{}` shows no scene the arm moves (recorded frames replayed show the same \
             views whatever it does): capture live views; nothing was moved",
            file.display(),
            exp.file.world.kind
        ));
    }
    let safety = &exp.settings.safety;
    if safety.person {
        return Err(format!(
            "{}: [safety] person = true: calibration carries a board, not a comb, in large \
             moves; no one may sit in front of the arm while it runs",
            file.display()
        ));
    }
    let text = std::fs::read_to_string(&opts.poses)
        .map_err(|e| format!("cannot read {}: {e}", opts.poses.display()))?;
    let poses: PosesFile = toml::from_str(&text).map_err(|e| {
        format!(
            "{}: {} (expected [[pose]] coords = [x, y, z, rx, ry, rz], mm and degrees)",
            opts.poses.display(),
            e.message()
        )
    })?;
    let speed = exp.settings.trajectory.speed_m_s;
    let coords: Vec<[f64; 6]> = poses.pose.iter().map(|p| p.coords).collect();
    for (i, c) in coords.iter().enumerate() {
        hairloop_mycobot::arm::check_limits(c).map_err(|m| {
            format!(
                "{}: pose {}: {m}; nothing was moved",
                opts.poses.display(),
                i + 1
            )
        })?;
    }
    let targets: Vec<Pose> = coords
        .iter()
        .map(hairloop_mycobot::coords_to_pose)
        .collect();
    let refused = |r: hairloop_trajectory::Refusal| {
        format!(
            "{}: {} ({}); nothing was moved",
            opts.poses.display(),
            r.detail,
            r.rule.name()
        )
    };
    hairloop_trajectory::check_moves(&targets, speed, safety).map_err(refused)?;
    if std::fs::read_dir(&opts.out).is_ok_and(|mut d| d.next().is_some()) {
        return Err(format!(
            "{} is not empty: a collection is never mixed with another; choose a new --out",
            opts.out.display()
        ));
    }
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| format!("cannot create {}: {e}", opts.out.display()))?;

    let ctx = StageContext {
        seed: hairloop::trial::world_seed(exp.file.experiment.seed, 0),
        base_dir: exp.base_dir.clone(),
        output_dir: None,
        cancel: cancel.clone(),
        world_state: None,
    };
    let mut world = exp
        .registry
        .world(&exp.file.world.kind, &exp.file.world.options, &ctx)
        .map_err(|e| format!("[world]: {e}"))?;
    let mut arm_opts: MyCobotOptions =
        hairloop_api::parse_options(&arm_spec.options).map_err(|e| format!("[arm]: {e}"))?;
    arm_opts.validate().map_err(|e| format!("[arm]: {e}"))?;
    arm_opts.resolve_port(&exp.base_dir);
    let mut arm = hairloop_mycobot::open(arm_opts, cancel.clone()).map_err(|e| e.to_string())?;
    // a third signal quits only once this is dropped, after the STOP below
    let _arm_in_use = hairloop::signals::ArmInUse::start();
    // the first move starts wherever the arm stands: that line is checked too
    let start = arm.get_coords().map_err(|e| e.to_string())?;
    let mut path = vec![hairloop_mycobot::coords_to_pose(&start)];
    path.extend(targets.iter().cloned());
    hairloop_trajectory::check_moves(&path, speed, safety).map_err(|r| {
        refused(hairloop_trajectory::Refusal {
            detail: format!("from where the arm stands: {}", r.detail),
            ..r
        })
    })?;
    let result = (|| -> Result<usize, String> {
        for (i, target) in targets.iter().enumerate() {
            use hairloop_api::Arm;
            if cancel.load(Ordering::Relaxed) {
                return Err("interrupted".into());
            }
            let trajectory = Trajectory {
                // a free move: the camera-frame pose is the comb's and means nothing here
                waypoints: vec![Waypoint {
                    camera: Pose::identity(),
                    base: *target,
                    phase: Phase::Approach,
                }],
                speed,
                stroke: i,
            };
            // poses are counted from 1, as the progress lines count them
            let n = i + 1;
            arm.execute(&trajectory)
                .map_err(|e| format!("pose {n}: {e}"))?;
            std::thread::sleep(opts.settle);
            let read = arm.get_coords().map_err(|e| format!("pose {n}: {e}"))?;
            let obs = world
                .capture()
                .map_err(|e| format!("pose {n}: the view: {e}"))?;
            let dir = opts.out.join(format!("{i:03}"));
            std::fs::create_dir_all(&dir)
                .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
            hairloop::image_io::write_rgb(&dir.join(frame::RGB), &obs.rgb)?;
            let record = FlangeRecord::new(&hairloop_mycobot::coords_to_pose(&read), Some(read));
            write_new(&dir.join(frame::INTRINSICS), &pretty_json(&obs.intrinsics))?;
            write_new(&dir.join(FLANGE), &pretty_json(&record))?;
            progress(i, targets.len(), &record);
        }
        Ok(targets.len())
    })();
    if result.is_err() {
        use hairloop_api::Arm;
        let _ = arm.stop();
    }
    result
}

fn pretty_json<T: Serialize>(v: &T) -> String {
    serde_json::to_string_pretty(v).expect("plain data") + "\n"
}
