//! Comb poses and trajectories.

use serde::{Deserialize, Serialize};

/// A rigid pose in metres. The tool frame of the comb: z presses into the head, y is the
/// stroke direction, x = y × z (paper eq. 9).
pub type Pose = nalgebra::Isometry3<f64>;

/// What a waypoint is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phase {
    /// Above the first contact point, comb lifted.
    Approach,
    /// Comb on the scalp, moving along the stroke.
    Contact,
    /// Above the last contact point, comb lifted.
    Retreat,
}

/// One pose of a trajectory, in both frames the system uses.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// Tool pose in the camera frame (what the simulated comb uses).
    pub camera: Pose,
    /// Tool-flange pose in the robot base frame (hand–eye transform and tool offset applied).
    pub base: Pose,
    pub phase: Phase,
}

/// A checked trajectory for one stroke.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trajectory {
    pub waypoints: Vec<Waypoint>,
    /// Tool speed along the path, metres per second (already capped by the safety limits).
    pub speed: f64,
    /// Index of the stroke within its iteration.
    pub stroke: usize,
}

impl Trajectory {
    /// How far the flange travels, metres (straight between waypoints).
    pub fn flange_path_m(&self) -> f64 {
        self.waypoints
            .windows(2)
            .map(|w| (w[1].base.translation.vector - w[0].base.translation.vector).norm())
            .sum()
    }

    /// How long the motion takes at its speed, seconds (what a session's time cap counts).
    pub fn motion_s(&self) -> f64 {
        self.flange_path_m() / self.speed
    }
}
