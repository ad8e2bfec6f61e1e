//! Calibration of the camera and of the camera–robot transform, from images of a chessboard:
//!
//! - [`calibrate_camera`]: pinhole intrinsics and lens distortion from views of the board
//!   (`hairloop calibrate camera`);
//! - [`hand_eye::solve`]: eye-to-hand — the board on the flange, the camera fixed — the camera's
//!   pose in the robot base frame (`[trajectory] camera_to_base`) from pairs of a flange pose
//!   and a view (`hairloop calibrate hand-eye`);
//! - [`Board::render`]: synthetic views of the board at known poses, what the tests and the
//!   emulator's calibration scene use.
//!
//! Files, arms and cameras are the runner's business (`hairloop::calibrate`); this crate
//! works on images, corners and poses.

pub mod board;
pub mod camera;
pub mod charuco;
pub mod detect;
pub mod hand_eye;

pub use board::Board;
pub use camera::{board_pose, calibrate_camera, CameraCalibration, CameraModel};
pub use charuco::Charuco;
pub use detect::find_corners;
pub use hand_eye::{HandEye, Pair};

use hairloop_api::{Pose, RgbImage, Vec3};
use serde::{Deserialize, Serialize};

/// The corners a view shows: pixel positions and the board-frame points they are.
#[derive(Clone, Debug, PartialEq)]
pub struct Detection {
    pub image: Vec<[f64; 2]>,
    pub object: Vec<Vec3>,
}

/// A calibration target: a chessboard (the whole board must be in view) or a ChArUco board
/// (any part of it will do).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Target {
    Chessboard(Board),
    Charuco(Charuco),
}

impl Target {
    /// The corners `image` shows, or why none were found.
    pub fn detect(&self, image: &RgbImage) -> Result<Detection, String> {
        match self {
            Target::Chessboard(b) => Ok(Detection {
                image: find_corners(image, b)?,
                object: b.corners(),
            }),
            Target::Charuco(c) => c.detect(image),
        }
    }

    /// The target as a camera with `intrinsics` sees it at `board_in_camera`: synthetic views
    /// for tests and the emulator (image, depth).
    pub fn render(
        &self,
        board_in_camera: &Pose,
        intrinsics: &hairloop_api::Intrinsics,
    ) -> Result<(RgbImage, hairloop_api::Grid<f32>), String> {
        match self {
            Target::Chessboard(b) => Ok(b.render(board_in_camera, intrinsics)),
            Target::Charuco(c) => c.render(board_in_camera, intrinsics),
        }
    }

    /// "9×6 chessboard of 25 mm squares", for what a calibration says it came from.
    pub fn describe(&self) -> String {
        match self {
            Target::Chessboard(b) => format!(
                "{}×{} chessboard (inner corners) of {} mm squares",
                b.cols,
                b.rows,
                b.square_m * 1000.0
            ),
            Target::Charuco(c) => format!(
                "{}×{} ChArUco board of {} mm squares, {} mm {} markers",
                c.squares_x,
                c.squares_y,
                c.square_m * 1000.0,
                c.marker_m * 1000.0,
                c.dictionary
            ),
        }
    }
}

fn cv(what: &str) -> impl Fn(opencv::Error) -> String + '_ {
    move |e| format!("OpenCV failed to {what}: {e}")
}

/// A pose as the experiment file writes a transform: `xyz` in metres and `rpy` in degrees
/// (R = Rz·Ry·Rx, as `[trajectory]` reads it).
pub fn xyz_rpy(p: &Pose) -> ([f64; 3], [f64; 3]) {
    let t = p.translation.vector;
    let (r, pi, y) = p.rotation.euler_angles();
    (
        [t.x, t.y, t.z],
        [r.to_degrees(), pi.to_degrees(), y.to_degrees()],
    )
}

/// The pose [`xyz_rpy`] describes.
pub fn pose_from_xyz_rpy(xyz: [f64; 3], rpy_deg: [f64; 3]) -> Pose {
    let r = rpy_deg.map(f64::to_radians);
    Pose::from_parts(
        xyz.into(),
        nalgebra::UnitQuaternion::from_euler_angles(r[0], r[1], r[2]),
    )
}

/// The TOML fragment `hairloop calibrate hand-eye` writes: `[trajectory] camera_to_base`,
/// with `comments` (what it came from, the residuals) above it.
pub fn hand_eye_fragment(result: &HandEye, comments: &[String]) -> String {
    let (xyz, rpy) = xyz_rpy(&result.camera_to_base);
    let mut out = String::new();
    for c in comments {
        out.push_str(&format!("# {c}\n"));
    }
    out.push_str(&format!(
        "[trajectory.camera_to_base]\nxyz = [{:.7}, {:.7}, {:.7}]\nrpy = [{:.6}, {:.6}, {:.6}]\n",
        xyz[0], xyz[1], xyz[2], rpy[0], rpy[1], rpy[2]
    ));
    out
}

#[cfg(test)]
mod tests;
