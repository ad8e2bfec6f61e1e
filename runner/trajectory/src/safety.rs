//! Checks a whole trajectory before any motion; the first broken rule refuses it.

use crate::config::{SafetyConfig, TrajectoryConfig};
use crate::refusal::{Frame, Refusal, Rule};
use hairloop_api::{FaceLine, Landmarks, Observation, Phase, Pose, Stroke, Trajectory, Vec2, Vec3};

fn phase_name(p: Phase) -> &'static str {
    match p {
        Phase::Approach => "approach",
        Phase::Contact => "contact",
        Phase::Retreat => "retreat",
    }
}

fn outside_box(p: &Vec3, min: &[f64; 3], max: &[f64; 3]) -> Option<String> {
    for i in 0..3 {
        if p[i] < min[i] || p[i] > max[i] {
            return Some(format!(
                "{} = {:.4} m is outside [{}, {}]",
                ["x", "y", "z"][i],
                p[i],
                min[i],
                max[i]
            ));
        }
    }
    None
}

/// Checks every pose of `trajectory` against `safety`; the trajectory is refused whole at the
/// first pose that breaks a rule, naming the pose, where it is and the rule.
pub fn check(
    trajectory: &Trajectory,
    obs: &Observation,
    safety: &SafetyConfig,
) -> Result<(), Refusal> {
    let index = trajectory.stroke;
    let refuse = |rule, detail: String| Refusal::new(index, rule, detail);
    if !trajectory.speed.is_finite() || trajectory.speed <= 0.0 {
        return Err(refuse(
            Rule::Speed,
            format!("speed {} m/s is not a positive number", trajectory.speed),
        ));
    }
    if trajectory.speed > safety.speed_cap() {
        return Err(refuse(
            Rule::Speed,
            format!(
                "speed {} m/s exceeds {}",
                trajectory.speed,
                safety.speed_cap_rule()
            ),
        ));
    }
    if trajectory.waypoints.is_empty() {
        return Err(refuse(
            Rule::Stroke,
            "the trajectory has no waypoints".into(),
        ));
    }
    let face = if safety.face_keep_out {
        match obs
            .landmarks
            .as_ref()
            .and_then(|lm| lm.face_line(safety.face_margin_px))
        {
            Some(line) => Some(line),
            None => {
                return Err(refuse(
                    Rule::Face,
                    "no brow or eye landmarks in the observation to place the face keep-out zone; \
                     set `face_keep_out = false` in [safety] only if the comb cannot reach the face"
                        .into(),
                ))
            }
        }
    } else {
        None
    };
    let max_tilt_cos = safety.max_tilt_deg.to_radians().cos();
    let mut prev: Option<(Phase, Vec3)> = None;
    let mut prev_flange: Option<Vec3> = None;
    for (i, wp) in trajectory.waypoints.iter().enumerate() {
        let flange = wp.base.translation.vector;
        let tip_cam = wp.camera.translation.vector;
        // the comb's tine tips in the base frame: base ∘ tool offset = camera→base ∘ camera
        let finite = flange.iter().chain(tip_cam.iter()).all(|v| v.is_finite())
            && wp.base.rotation.coords.iter().all(|v| v.is_finite())
            && wp.camera.rotation.coords.iter().all(|v| v.is_finite());
        if !finite {
            return Err(Refusal {
                pose: Some(i),
                ..refuse(
                    Rule::NonFinite,
                    "the pose has a NaN or infinite value".into(),
                )
            });
        }
        let phase = phase_name(wp.phase);
        if let Err((rule, why)) = flange_rules(&flange, safety) {
            return Err(refuse(rule, format!("{phase} pose: {why}")).at(i, Frame::Base, flange));
        }
        // the straight move from the previous pose: a keep-out box can lie between two poses
        // (the pose itself passed above)
        if let Some(from) = prev_flange {
            if let Some((p, why)) = entered_keep_out(&from, &flange, safety) {
                let along = (p - from).norm() * 1000.0;
                return Err(refuse(
                    Rule::KeepOut,
                    format!("the move to the {phase} pose, {along:.0} mm along it: {why}"),
                )
                .at(i, Frame::Base, p));
            }
        }
        prev_flange = Some(flange);
        if tip_cam.z <= 0.0 {
            return Err(refuse(
                Rule::Tilt,
                format!("{phase} pose: the comb is behind the camera"),
            )
            .at(i, Frame::Camera, tip_cam));
        }
        if let Some(line) = &face {
            if let Some((why, p)) = in_face(&wp.camera, line, obs, safety) {
                return Err(refuse(Rule::Face, format!("{phase} pose: {why}")).at(
                    i,
                    Frame::Camera,
                    p,
                ));
            }
        }
        let tool_z = wp.camera.rotation * Vec3::z();
        if tool_z.z < max_tilt_cos {
            return Err(refuse(
                Rule::Tilt,
                format!(
                    "{phase} pose: the comb's z axis is {:.1}° from the optical axis, more than max_tilt_deg = {}",
                    tool_z.z.clamp(-1.0, 1.0).acos().to_degrees(),
                    safety.max_tilt_deg
                ),
            )
            .at(i, Frame::Camera, tip_cam));
        }
        if let Some((prev_phase, p)) = prev {
            let step = (tip_cam - p).norm();
            let contact_to_contact = prev_phase == Phase::Contact && wp.phase == Phase::Contact;
            let limit = if contact_to_contact {
                safety.max_step_m
            } else {
                safety.max_approach_m
            };
            if step > limit {
                return Err(refuse(
                    Rule::Step,
                    format!(
                        "{phase} pose: {:.1} mm from the previous pose, more than {} = {} m",
                        step * 1000.0,
                        if contact_to_contact {
                            "max_step_m"
                        } else {
                            "max_approach_m"
                        },
                        limit
                    ),
                )
                .at(i, Frame::Camera, tip_cam));
            }
        }
        prev = Some((wp.phase, tip_cam));
    }
    Ok(())
}

/// Where the comb at `comb` (its tine tips' pose in the camera frame) is in the face zone below
/// `line`: why (which part, at which pixel), and that point.
fn in_face(
    comb: &Pose,
    line: &FaceLine,
    obs: &Observation,
    safety: &SafetyConfig,
) -> Option<(String, Vec3)> {
    let tip = comb.translation.vector;
    let half = comb.rotation * Vec3::x() * safety.comb_half_width_m;
    [
        ("centre", tip),
        ("one end", tip - half),
        ("the other end", tip + half),
    ]
    .into_iter()
    .filter(|(_, p)| p.z > 0.0)
    .find_map(|(part, p)| {
        let px = obs.intrinsics.project(&p);
        line.contains(&px).then(|| {
            let why = format!(
                "the comb's {part} at pixel ({:.1}, {:.1}) is below the brow line (y {:.1} \
                 there, face_margin_px = {})",
                px.x,
                px.y,
                line.y_at(px.x),
                safety.face_margin_px
            );
            (why, p)
        })
    })
}

/// The rules on where the flange may be: the workspace box, the reach sphere, the keep-out
/// boxes.
fn flange_rules(flange: &Vec3, safety: &SafetyConfig) -> Result<(), (Rule, String)> {
    if let Some(why) = outside_box(flange, &safety.workspace_min_m, &safety.workspace_max_m) {
        return Err((Rule::Workspace, format!("flange {why} (workspace box)")));
    }
    let r = (flange - Vec3::from(safety.reach_center_m)).norm();
    if r > safety.reach_radius_m {
        return Err((
            Rule::Reach,
            format!(
                "flange {:.4} m from the reach centre, beyond reach_radius_m = {}",
                r, safety.reach_radius_m
            ),
        ));
    }
    for b in &safety.keep_out {
        if b.contains(flange) {
            return Err((
                Rule::KeepOut,
                format!("flange inside keep-out box `{}`", b.name),
            ));
        }
    }
    Ok(())
}

/// The first point of the straight move `from` → `to` where the flange breaks a rule, and the
/// rule; `from` itself is taken as checked. The workspace box and the reach sphere are convex,
/// so a move between two poses inside them stays inside: only its end is checked against them.
/// A keep-out box is met exactly, however thin, where the line enters it.
fn crossed(from: &Vec3, to: &Vec3, safety: &SafetyConfig) -> Option<(Vec3, (Rule, String))> {
    match entered_keep_out(from, to, safety) {
        Some((p, why)) => Some((p, (Rule::KeepOut, why))),
        None => flange_rules(to, safety).err().map(|e| (*to, e)),
    }
}

/// Where the straight move `from` → `to` first enters a keep-out box, and which.
fn entered_keep_out(from: &Vec3, to: &Vec3, safety: &SafetyConfig) -> Option<(Vec3, String)> {
    safety
        .keep_out
        .iter()
        .filter_map(|b| Some((entry(from, to, &b.min_m, &b.max_m)?, b)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(t, b)| {
            let why = format!("flange inside keep-out box `{}`", b.name);
            (from + (to - from) * t, why)
        })
}

/// Where along the segment `from` → `to` (0 to 1) it first enters the box, if it does (the
/// slab method: the overlap of the intervals in which each coordinate is within the box).
fn entry(from: &Vec3, to: &Vec3, min: &[f64; 3], max: &[f64; 3]) -> Option<f64> {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for i in 0..3 {
        let d = to[i] - from[i];
        if d.abs() < 1e-15 {
            if from[i] < min[i] || from[i] > max[i] {
                return None;
            }
        } else {
            let (a, b) = ((min[i] - from[i]) / d, (max[i] - from[i]) / d);
            t0 = t0.max(a.min(b));
            t1 = t1.min(a.max(b));
            if t0 > t1 {
                return None;
            }
        }
    }
    Some(t0)
}

/// Where a move to a stroke starts: where the arm stands (read back from it) or the last pose
/// of the stroke it was sent before (within the iteration).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ArmAt {
    Standing(Pose),
    AfterStroke(Pose),
}

impl ArmAt {
    /// The flange's pose in the base frame.
    pub fn pose(&self) -> &Pose {
        match self {
            ArmAt::Standing(p) | ArmAt::AfterStroke(p) => p,
        }
    }

    fn said(&self) -> &'static str {
        match self {
            ArmAt::Standing(_) => "from where the arm stands",
            ArmAt::AfterStroke(_) => "from the previous stroke's last pose",
        }
    }
}

/// How finely [`check_transit`] follows the comb along a move, metres of the flange's path.
const TRANSIT_STEP_M: f64 = 0.005;

/// The move from `from` to the first pose of `trajectory`, checked as [`check`] checks the
/// moves between its poses (the keep-out boxes, exactly), and the comb along it held to the
/// face rule: the flange goes straight while the wrist turns from one orientation to the other,
/// so the comb's tines are followed every 5 mm (orientation interpolated, `cfg`'s transforms
/// placing them in the camera frame) from the start itself — an arm standing with its comb in
/// front of the face would cross it on its way up. The refusal names the stroke.
pub fn check_transit(
    from: &ArmAt,
    trajectory: &Trajectory,
    obs: &Observation,
    cfg: &TrajectoryConfig,
    safety: &SafetyConfig,
) -> Result<(), Refusal> {
    let Some(first) = trajectory.waypoints.first() else {
        return Ok(());
    };
    let refuse = |rule, detail: String| Refusal::new(trajectory.stroke, rule, detail);
    let start = from.pose();
    let (a, b) = (start.translation.vector, first.base.translation.vector);
    let line = match safety.face_keep_out {
        true => obs
            .landmarks
            .as_ref()
            .and_then(|lm| lm.face_line(safety.face_margin_px)),
        false => None,
    };
    if let Some(line) = line {
        let (camera_to_base, tool_offset) = cfg
            .poses()
            .map_err(|e| refuse(Rule::NonFinite, e.to_string()))?;
        let base_to_camera = camera_to_base.inverse();
        let steps = ((b - a).norm() / TRANSIT_STEP_M).ceil().max(1.0) as usize;
        for k in 0..=steps {
            let t = k as f64 / steps as f64;
            let flange = Pose::from_parts(
                (a + (b - a) * t).into(),
                start.rotation.slerp(&first.base.rotation, t),
            );
            let comb = base_to_camera * flange * tool_offset;
            if let Some((why, p)) = in_face(&comb, &line, obs, safety) {
                let along = (b - a).norm() * t * 1000.0;
                return Err(refuse(
                    Rule::Face,
                    format!(
                        "the move to this stroke's first pose {}, {along:.0} mm along it: {why}",
                        from.said()
                    ),
                )
                .at(0, Frame::Camera, p));
            }
        }
    }
    match crossed(&a, &b, safety) {
        None => Ok(()),
        Some((p, (rule, why))) => Err(refuse(
            rule,
            format!(
                "the move to this stroke's first pose {}, {:.0} mm along it: {why}",
                from.said(),
                (p - a).norm() * 1000.0
            ),
        )
        .at(0, Frame::Base, p)),
    }
}

/// Checks free moves of the flange (no comb on the head: e.g. a calibration board carried
/// between poses) before any motion: the speed cap, and every pose and the straight line to
/// it from the one before (linear moves) against the workspace box, the
/// reach sphere and the keep-out boxes. `poses[0]` is where the arm starts. The rules about
/// the comb on the head (tilt, face, steps) do not apply to free moves.
pub fn check_moves(poses: &[Pose], speed: f64, safety: &SafetyConfig) -> Result<(), Refusal> {
    let refuse = |rule, detail: String| Refusal::new(0, rule, detail);
    if !speed.is_finite() || speed <= 0.0 {
        return Err(refuse(
            Rule::Speed,
            format!("speed {speed} m/s is not a positive number"),
        ));
    }
    if speed > safety.speed_cap() {
        return Err(refuse(
            Rule::Speed,
            format!("speed {speed} m/s exceeds {}", safety.speed_cap_rule()),
        ));
    }
    for (i, pose) in poses.iter().enumerate() {
        let to = pose.translation.vector;
        if !to
            .iter()
            .chain(pose.rotation.coords.iter())
            .all(|v| v.is_finite())
        {
            return Err(Refusal {
                pose: Some(i),
                ..refuse(
                    Rule::NonFinite,
                    "the pose has a NaN or infinite value".into(),
                )
            });
        }
        let hit = match i {
            0 => flange_rules(&to, safety).err().map(|e| (to, e)),
            _ => crossed(&poses[i - 1].translation.vector, &to, safety),
        };
        if let Some((p, (rule, why))) = hit {
            let at = if p == to {
                format!("pose {i}")
            } else {
                let from = poses[i - 1].translation.vector;
                format!(
                    "the move to pose {i}, {:.0} mm along it",
                    (p - from).norm() * 1000.0
                )
            };
            return Err(refuse(rule, format!("{at}: {why}")).at(i, Frame::Base, p));
        }
    }
    Ok(())
}

/// The leading part of `stroke` that stays above the face zone, raised `extra_margin_px`
/// further (room for the comb's press and lift, and for the ends of its row of tines, which
/// hang `comb_half_width_m` below the centre when it combs sideways), ending where it first
/// crosses into it.
/// `None` when the stroke starts inside or keeps fewer than two points. With the face zone
/// off, or no landmarks to place it, the stroke is returned whole (and [`check`] decides).
/// For planners that would rather comb a shorter stroke than have it refused.
pub fn trim_above_face(
    stroke: &Stroke,
    obs: &Observation,
    safety: &SafetyConfig,
    extra_margin_px: f64,
) -> Option<Stroke> {
    let line = safety
        .face_keep_out
        .then(|| {
            obs.landmarks
                .as_ref()
                .and_then(|lm| lm.face_line(safety.face_margin_px + extra_margin_px))
        })
        .flatten();
    let Some(line) = line else {
        return Some(stroke.clone());
    };
    let mut path: Vec<Vec2> = Vec::with_capacity(stroke.path.len());
    for p in &stroke.path {
        if line.contains(p) {
            if let Some(prev) = path.last().copied() {
                // where the segment meets the line: the zone edge is linear in x
                let edge = |q: &Vec2| q.y - line.y_at(q.x);
                let (a, b) = (edge(&prev), edge(p));
                let t = if (b - a).abs() > 1e-12 {
                    -a / (b - a)
                } else {
                    0.0
                };
                let cut = prev + (p - prev) * t.clamp(0.0, 1.0);
                if (cut - prev).norm() > 1e-9 {
                    path.push(cut);
                }
            }
            break;
        }
        path.push(*p);
    }
    (path.len() >= 2).then(|| Stroke {
        path,
        origin: stroke.origin.clone(),
    })
}

/// A margin (pixels above the brow line) for a planner's own face keep-out that leaves room
/// for the whole comb: `face_margin_px` plus `comb_half_width_m` seen at the brows' depth (a
/// comb combing sideways has its row of tines upright, its lower end that far below the
/// centre). Strokes kept above it are not refused by the face rule for the comb's width.
/// Falls back to a 0.35 m depth where the brows have no depth reading.
pub fn planning_face_margin_px(obs: &Observation, safety: &SafetyConfig) -> f64 {
    let depths: Vec<f64> = obs
        .landmarks
        .iter()
        .flat_map(|lm| [lm.get(Landmarks::LEFT_BROW), lm.get(Landmarks::RIGHT_BROW)])
        .flatten()
        .filter_map(|p| obs.depth.at(p).copied())
        .filter(|d| d.is_finite() && *d > 0.0)
        .map(|d| d as f64)
        .collect();
    let depth = if depths.is_empty() {
        0.35
    } else {
        depths.iter().sum::<f64>() / depths.len() as f64
    };
    safety.face_margin_px + safety.comb_half_width_m * obs.intrinsics.fy / depth
}
