//! `hairloop-trajectory`: 2D comb strokes to checked 3D comb trajectories (paper §III-D).
//!
//! Per stroke, [`plan_trajectory`]:
//! 1. lifts the stroke's pixels to camera-frame points with the depth image and the intrinsics
//!    (a pixel without a reading takes the mean of the readings within `hole_fill_radius_px`;
//!    with none there the stroke is refused);
//! 2. fits a plane (paper eq. 8) by seeded RANSAC to the depth points within `ransac_band_px`
//!    of the stroke, refined by least squares on its inliers; its normal, turned away from the
//!    camera (into the head), is the tool's z axis;
//! 3. samples contact poses every `sample_spacing_m` along the stroke on the measured surface
//!    (depth outliers farther than `max_surface_offset_m` from the plane are taken on the plane),
//!    y along the path projected onto the plane, x = y × z (eq. 9), the orientation turning at
//!    most `max_rotation_step_deg` per pose, each pushed `press_depth_m` along +z;
//! 4. adds an approach pose above the first and a retreat pose above the last contact point,
//!    lifted `approach_height_m` along −z.
//!
//! `Waypoint.camera` is the pose of the comb (origin at the centre of the row of tine tips) in
//! the camera frame; `Waypoint.base` is the flange pose in the robot base frame:
//! camera→base ∘ camera pose ∘ tool offset⁻¹.
//!
//! [`check`] then applies the `[safety]` rules to every pose (workspace box, reach, keep-out
//! boxes, the face below the brows, tilt, step length, speed); the runner checks all strokes of
//! an iteration before it executes any, and never executes a refused one.

pub mod config;
pub mod plan;
pub mod plane;
pub mod refusal;
pub mod safety;

pub use config::{KeepOutBox, SafetyConfig, TrajectoryConfig, Transform};
pub use plan::plan_trajectory;
pub use plane::{Plane, PlaneFit};
pub use refusal::{Frame, Refusal, Rule};
pub use safety::{
    check, check_moves, check_transit, planning_face_margin_px, trim_above_face, ArmAt,
};

use hairloop_api::{Observation, Stroke, Trajectory};

/// [`plan_trajectory`] then [`check`]: a trajectory that may be executed, or why not.
pub fn plan_and_check(
    stroke: &Stroke,
    obs: &Observation,
    trajectory: &TrajectoryConfig,
    safety: &SafetyConfig,
    seed: u64,
    index: usize,
) -> Result<Trajectory, Refusal> {
    let t = plan_trajectory(stroke, obs, trajectory, seed, index)?;
    check(&t, obs, safety)?;
    Ok(t)
}
