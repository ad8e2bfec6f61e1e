//! Scripted strokes: comb trajectories built from the simulator's own knowledge of a hairstyle,
//! for tests, benchmarks and tools (the closed loop builds its trajectories from images instead).
//!
//! They follow the waypoint convention of the trajectory crate: camera-frame tool poses with
//! origin at the centre of the tine tips, z into the head, y along the stroke, x = y × z;
//! contact poses on the hair pressed `press` inwards, approach and retreat lifted `lift` off it.

use crate::hair::Hair;
use crate::head::{self, HeadPose};
use hairloop_api::{Phase, Pose, Trajectory, Vec3, Waypoint};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion};

/// A comb trajectory along `path` (camera-frame points on the hair surface, in stroke order),
/// with `inward[k]` the unit direction into the head at `path[k]`.
pub fn trajectory_along(
    path: &[Vec3],
    inward: &[Vec3],
    press: f64,
    lift: f64,
    stroke: usize,
) -> Trajectory {
    let mut waypoints = Vec::new();
    let n = path.len();
    let pose_at = |k: usize, depth: f64| -> Pose {
        let z = inward[k].normalize();
        let ahead = if k + 1 < n {
            path[k + 1] - path[k]
        } else {
            path[k] - path[k - 1]
        };
        let y = (ahead - z * ahead.dot(&z)).normalize();
        let x = y.cross(&z);
        let r = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Pose::from_parts(
            Translation3::from(path[k] + z * depth),
            UnitQuaternion::from_rotation_matrix(&r),
        )
    };
    if n < 2 {
        return Trajectory {
            waypoints,
            speed: 0.02,
            stroke,
        };
    }
    let wp = |camera: Pose, phase| Waypoint {
        base: camera,
        camera,
        phase,
    };
    waypoints.push(wp(pose_at(0, -lift), Phase::Approach));
    for k in 0..n {
        waypoints.push(wp(pose_at(k, press), Phase::Contact));
    }
    waypoints.push(wp(pose_at(n - 1, -lift), Phase::Retreat));
    Trajectory {
        waypoints,
        speed: 0.02,
        stroke,
    }
}

/// The path of strand `i` of `hair` in the camera frame, starting `lead` metres before its
/// root (against its first segment, as the paper's comb-length shift), with inward normals.
pub fn strand_path(hair: &Hair, i: usize, pose: &HeadPose, lead: f64) -> (Vec<Vec3>, Vec<Vec3>) {
    let s = hair.strand(i);
    let mut local = Vec::with_capacity(s.len() + 1);
    let back = (s[0] - s[1]).normalize();
    let start = head::push_out(&(s[1] + back * (lead + (s[1] - s[0]).norm())), 0.002);
    local.push(start);
    local.extend_from_slice(&s[1..]);
    let path = local.iter().map(|p| pose.to_camera(p)).collect();
    let inward = local
        .iter()
        .map(|p| -pose.dir_to_camera(&head::normal(p)))
        .collect();
    (path, inward)
}

/// `count` strands of `hair` whose roots are spread evenly over the scalp (farthest-point
/// sampling from strand 0), in the order picked.
pub fn spread_strands(hair: &Hair, count: usize) -> Vec<usize> {
    let roots: Vec<Vec3> = (0..hair.strands).map(|i| hair.strand(i)[0]).collect();
    let mut picked = Vec::new();
    let mut nearest = vec![f64::INFINITY; roots.len()];
    let mut next = 0usize;
    for _ in 0..count.min(roots.len()) {
        picked.push(next);
        for (d, r) in nearest.iter_mut().zip(&roots) {
            *d = d.min((r - roots[next]).norm());
        }
        next = (0..roots.len())
            .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]))
            .unwrap_or(0);
    }
    picked
}

/// Strokes that comb along `count` evenly spread strands of `target` (a hair laid out in the
/// target style): from `lead` before each root along the strand, pressed `press` in.
pub fn target_strokes(
    target: &Hair,
    pose: &HeadPose,
    count: usize,
    lead: f64,
    press: f64,
) -> Vec<Trajectory> {
    spread_strands(target, count)
        .into_iter()
        .enumerate()
        .map(|(k, i)| {
            let (path, inward) = strand_path(target, i, pose, lead);
            trajectory_along(&path, &inward, press, 0.025, k)
        })
        .collect()
}
