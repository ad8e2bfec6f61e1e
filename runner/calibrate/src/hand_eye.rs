//! Eye-to-hand calibration: the camera stands still, the board rides on the flange. From N
//! pairs (flange pose in the base frame as the arm reports it, board pose in the camera frame
//! as a view shows it) it finds the camera's pose in the base frame — the trajectory stage's
//! `camera_to_base` — and the board's pose on the flange.
//!
//! The chain is `board_in_camera_i = camera_to_base⁻¹ · flange_i · board_in_flange` for every
//! pair. OpenCV's hand–eye solver is written for a camera on the hand; given the flange poses
//! inverted (the base seen from the flange) it solves this eye-to-hand case and its "camera to
//! gripper" answer is the camera's pose in the base frame.

use crate::camera::{pose_from_mats, pose_to_mats};
use crate::cv;
use hairloop_api::Pose;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use opencv::core::{Mat, Vector};
use serde::{Deserialize, Serialize};

/// Fewest pairs: two motions (three poses) are the least that fix the transform.
pub const MIN_PAIRS: usize = 3;
/// A motion whose flange turns by less than this says nothing about the rotation, degrees.
pub const MIN_TURN_DEG: f64 = 5.0;
/// The motions' rotation axes must differ by at least this much, degrees.
pub const MIN_AXIS_SPREAD_DEG: f64 = 10.0;

/// One calibration pair.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Pair {
    /// The flange's pose in the robot base frame (p_base = F · p_flange), as the arm reads it.
    pub flange_in_base: Pose,
    /// The board's pose in the camera frame (p_camera = T · p_board), from the view.
    pub board_in_camera: Pose,
}

/// What an eye-to-hand calibration found.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct HandEye {
    /// p_base = T · p_camera.
    pub camera_to_base: Pose,
    /// p_flange = T · p_board.
    pub board_in_flange: Pose,
    /// Per pair: how far the board's pose the solution predicts is from the one seen,
    /// millimetres and degrees.
    pub residual_mm: Vec<f64>,
    pub residual_deg: Vec<f64>,
}

impl HandEye {
    /// The mean and the worst residuals, and the worst pair's index.
    pub fn summary(&self) -> (f64, f64, f64, f64, usize) {
        let n = self.residual_mm.len() as f64;
        let worst = (0..self.residual_mm.len())
            .max_by(|&a, &b| self.residual_mm[a].total_cmp(&self.residual_mm[b]))
            .unwrap_or(0);
        (
            self.residual_mm.iter().sum::<f64>() / n,
            self.residual_deg.iter().sum::<f64>() / n,
            self.residual_mm.iter().copied().fold(0.0, f64::max),
            self.residual_deg.iter().copied().fold(0.0, f64::max),
            worst,
        )
    }
}

/// Refuses pair sets that cannot fix the transform: too few, flange rotations too small, or
/// all about one axis (the translation along that axis is then unobservable).
pub fn check_pairs(pairs: &[Pair]) -> Result<(), String> {
    if pairs.len() < MIN_PAIRS {
        return Err(format!(
            "{} pair(s); a hand–eye calibration needs at least {MIN_PAIRS} (10–20 recommended), \
             the flange turned about different axes between them",
            pairs.len()
        ));
    }
    let mut axes: Vec<Vector3<f64>> = Vec::new();
    for (i, a) in pairs.iter().enumerate() {
        for b in &pairs[i + 1..] {
            let turn = a.flange_in_base.rotation.inverse() * b.flange_in_base.rotation;
            if turn.angle().to_degrees() >= MIN_TURN_DEG {
                if let Some(axis) = turn.axis() {
                    axes.push(axis.into_inner());
                }
            }
        }
    }
    if axes.is_empty() {
        return Err(format!(
            "the flange turns by less than {MIN_TURN_DEG}° between any two poses: the \
             rotation cannot be found; turn it by 15–45° between poses"
        ));
    }
    let spread = axes
        .iter()
        .flat_map(|a| {
            axes.iter().map(move |b| {
                let d = a.angle(b).to_degrees();
                d.min(180.0 - d)
            })
        })
        .fold(0.0, f64::max);
    if spread < MIN_AXIS_SPREAD_DEG {
        return Err(format!(
            "every turn of the flange between poses is about one axis (within {spread:.1}°): \
             the position along that axis cannot be found; turn it about at least two \
             different axes"
        ));
    }
    Ok(())
}

/// Solves the eye-to-hand chain for `pairs` (checked by [`check_pairs`] first).
pub fn solve(pairs: &[Pair]) -> Result<HandEye, String> {
    check_pairs(pairs)?;
    let mut r_base_in_flange: Vector<Mat> = Vector::new();
    let mut t_base_in_flange: Vector<Mat> = Vector::new();
    let mut r_board: Vector<Mat> = Vector::new();
    let mut t_board: Vector<Mat> = Vector::new();
    for p in pairs {
        let (r, t) = pose_to_mats(&p.flange_in_base.inverse())?;
        r_base_in_flange.push(r);
        t_base_in_flange.push(t);
        let (r, t) = pose_to_mats(&p.board_in_camera)?;
        r_board.push(r);
        t_board.push(t);
    }
    let (mut r, mut t) = (Mat::default(), Mat::default());
    opencv::calib3d::calibrate_hand_eye(
        &r_base_in_flange,
        &t_base_in_flange,
        &r_board,
        &t_board,
        &mut r,
        &mut t,
        opencv::calib3d::HandEyeCalibrationMethod::CALIB_HAND_EYE_PARK,
    )
    .map_err(cv("solve the hand–eye equations"))?;
    let camera_to_base = pose_from_mats(&r, &t)?;
    if !camera_to_base
        .translation
        .vector
        .iter()
        .all(|v| v.is_finite())
    {
        return Err("the hand–eye equations have no finite solution for these pairs".into());
    }
    let board_in_flange = mean_pose(
        &pairs
            .iter()
            .map(|p| p.flange_in_base.inverse() * camera_to_base * p.board_in_camera)
            .collect::<Vec<_>>(),
    );
    let (residual_mm, residual_deg) = pairs
        .iter()
        .map(|p| {
            let predicted = camera_to_base.inverse() * p.flange_in_base * board_in_flange;
            let off = predicted.inverse() * p.board_in_camera;
            (
                off.translation.vector.norm() * 1000.0,
                off.rotation.angle().to_degrees(),
            )
        })
        .unzip();
    Ok(HandEye {
        camera_to_base,
        board_in_flange,
        residual_mm,
        residual_deg,
    })
}

/// The mean of nearby poses: translations averaged, rotations by the normalised mean
/// quaternion (signs aligned with the first).
pub fn mean_pose(poses: &[Pose]) -> Pose {
    let n = poses.len() as f64;
    let t = poses
        .iter()
        .map(|p| p.translation.vector)
        .sum::<Vector3<f64>>()
        / n;
    let first = poses[0].rotation.coords;
    let q = poses
        .iter()
        .map(|p| {
            let c = p.rotation.coords;
            if c.dot(&first) < 0.0 {
                -c
            } else {
                c
            }
        })
        .sum::<nalgebra::Vector4<f64>>();
    Pose::from_parts(
        t.into(),
        UnitQuaternion::from_quaternion(Quaternion::from_vector(q)),
    )
}
