//! The experiment's `[trajectory]` and `[safety]` tables.

use hairloop_api::{Pose, StageError};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform written either as `xyz` (metres) + `rpy` (degrees; roll about x, then
/// pitch about y, then yaw about z, all about fixed axes: R = Rz·Ry·Rx), or as a row-major
/// 4×4 `matrix` (translation in metres in the last column).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transform {
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub xyz: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rpy: Option<[f64; 3]>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub matrix: Option<[[f64; 4]; 4]>,
}

impl Transform {
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy_deg: [f64; 3]) -> Self {
        Transform {
            xyz: Some(xyz),
            rpy: Some(rpy_deg),
            matrix: None,
        }
    }

    /// The rigid pose this describes; `Err((sub_key, message))` when it is not one.
    pub fn to_pose(&self) -> Result<Pose, (&'static str, String)> {
        if let Some(m) = &self.matrix {
            if self.xyz.is_some() || self.rpy.is_some() {
                return Err((
                    "matrix",
                    "give either `matrix` or `xyz`/`rpy`, not both".into(),
                ));
            }
            if m.iter().flatten().any(|v| !v.is_finite()) {
                return Err(("matrix", "all entries must be finite".into()));
            }
            let last = m[3];
            if last[0].abs() > 1e-9
                || last[1].abs() > 1e-9
                || last[2].abs() > 1e-9
                || (last[3] - 1.0).abs() > 1e-9
            {
                return Err(("matrix", "the last row must be [0, 0, 0, 1]".into()));
            }
            let r = Matrix3::new(
                m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
            );
            let err = (r.transpose() * r - Matrix3::identity()).abs().max();
            if err > 1e-3 || r.determinant() < 0.0 {
                return Err((
                    "matrix",
                    format!(
                        "the upper-left 3×3 block must be a rotation (orthonormal, det +1); \
                         RᵀR differs from I by {err:.2e}"
                    ),
                ));
            }
            // re-orthonormalise the tolerated small error away
            let rot = UnitQuaternion::from_matrix(&r);
            return Ok(Pose::from_parts(
                Translation3::new(m[0][3], m[1][3], m[2][3]),
                rot,
            ));
        }
        let xyz = self.xyz.unwrap_or([0.0; 3]);
        let rpy = self.rpy.unwrap_or([0.0; 3]);
        if xyz.iter().any(|v| !v.is_finite()) {
            return Err(("xyz", "must be finite".into()));
        }
        if rpy.iter().any(|v| !v.is_finite()) {
            return Err(("rpy", "must be finite".into()));
        }
        let r = Rotation3::from_euler_angles(
            rpy[0].to_radians(),
            rpy[1].to_radians(),
            rpy[2].to_radians(),
        );
        Ok(Pose::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_rotation_matrix(&r),
        ))
    }
}

/// The `[trajectory]` table: how a 2D stroke becomes comb poses.
///
/// Default camera → base transform: the robot base sits 0.13 m below the optical axis and
/// 0.15 m in front of the camera (out of its view), its x axis along the camera's +z (towards
/// the head), y along the camera's −x and z up (the camera's −y):
/// `xyz = [-0.15, 0, 0.13]`, `rpy = [-90, 0, -90]`. A head whose front is 0.33–0.38 m ahead of
/// the camera then has its fringe 0.18–0.23 m in front of the base and 0.13–0.25 m above it;
/// with the default 6 cm comb the flange stays within ~0.2 m of the myCobot 280's shoulder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrajectoryConfig {
    /// A stroke pixel without a depth reading takes the mean of valid readings within this
    /// radius (pixels); if there are none the stroke is refused.
    pub hole_fill_radius_px: usize,
    /// Half-width (pixels) of the band around the stroke whose depth points feed RANSAC.
    pub ransac_band_px: f64,
    /// RANSAC inlier distance to the plane (metres).
    pub ransac_threshold_m: f64,
    /// RANSAC iterations (random 3-point samples).
    pub ransac_iterations: usize,
    /// Fewest inliers (as a fraction of the band's points) for the plane to be trusted.
    pub ransac_min_inlier_fraction: f64,
    /// A contact point whose depth lies farther than this from the plane (a depth outlier,
    /// or the stroke leaving the head) is taken on the plane instead (metres).
    pub max_surface_offset_m: f64,
    /// Distance between consecutive contact poses along the stroke (metres).
    pub sample_spacing_m: f64,
    /// Strokes shorter than this in 3D are refused (metres).
    pub min_length_m: f64,
    /// How far the comb is pushed into the hair past the measured surface, along tool +z (metres).
    pub press_depth_m: f64,
    /// Height of the approach and retreat poses above the first and last contact points (metres).
    pub approach_height_m: f64,
    /// Largest change of orientation between consecutive poses (degrees); larger turns are
    /// spread over the following poses (slerp), so the comb does not flick.
    pub max_rotation_step_deg: f64,
    /// Tool speed along the path (metres per second).
    pub speed_m_s: f64,
    /// Pose of the camera in the robot base frame: p_base = T · p_camera.
    pub camera_to_base: Transform,
    /// Pose of the comb's tine-tip frame in the flange frame.
    pub tool_offset: Transform,
}

impl Default for TrajectoryConfig {
    fn default() -> Self {
        TrajectoryConfig {
            hole_fill_radius_px: 4,
            ransac_band_px: 15.0,
            ransac_threshold_m: 0.002,
            ransac_iterations: 200,
            ransac_min_inlier_fraction: 0.3,
            max_surface_offset_m: 0.015,
            sample_spacing_m: 0.003,
            min_length_m: 0.005,
            press_depth_m: 0.003,
            approach_height_m: 0.03,
            max_rotation_step_deg: 10.0,
            speed_m_s: 0.02,
            camera_to_base: Transform::from_xyz_rpy([-0.15, 0.0, 0.13], [-90.0, 0.0, -90.0]),
            tool_offset: Transform::from_xyz_rpy([0.0, 0.0, 0.06], [0.0, 0.0, 0.0]),
        }
    }
}

fn positive(key: &str, v: f64) -> Result<(), StageError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(StageError::option(key, format!("must be > 0, got {v}")))
    }
}

fn in_range(key: &str, v: f64, lo: f64, hi: f64) -> Result<(), StageError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(StageError::option(
            key,
            format!("must be within [{lo}, {hi}], got {v}"),
        ))
    }
}

fn transform(key: &str, t: &Transform) -> Result<Pose, StageError> {
    t.to_pose()
        .map_err(|(sub, msg)| StageError::option(format!("{key}.{sub}"), msg))
}

impl TrajectoryConfig {
    /// Checks every value; errors name the key inside `[trajectory]`.
    pub fn validate(&self) -> Result<(), StageError> {
        if self.hole_fill_radius_px > 50 {
            return Err(StageError::option(
                "hole_fill_radius_px",
                format!("must be at most 50, got {}", self.hole_fill_radius_px),
            ));
        }
        in_range("ransac_band_px", self.ransac_band_px, 1.0, 200.0)?;
        in_range("ransac_threshold_m", self.ransac_threshold_m, 1e-5, 0.05)?;
        if !(1..=100_000).contains(&self.ransac_iterations) {
            return Err(StageError::option(
                "ransac_iterations",
                format!("must be within [1, 100000], got {}", self.ransac_iterations),
            ));
        }
        in_range(
            "ransac_min_inlier_fraction",
            self.ransac_min_inlier_fraction,
            0.0,
            1.0,
        )?;
        positive("max_surface_offset_m", self.max_surface_offset_m)?;
        in_range("sample_spacing_m", self.sample_spacing_m, 1e-4, 0.05)?;
        in_range("min_length_m", self.min_length_m, 0.0, 1.0)?;
        in_range("press_depth_m", self.press_depth_m, 0.0, 0.02)?;
        in_range("approach_height_m", self.approach_height_m, 0.005, 0.2)?;
        in_range(
            "max_rotation_step_deg",
            self.max_rotation_step_deg,
            0.1,
            90.0,
        )?;
        positive("speed_m_s", self.speed_m_s)?;
        transform("camera_to_base", &self.camera_to_base)?;
        transform("tool_offset", &self.tool_offset)?;
        Ok(())
    }

    /// The camera → base and tool offset poses (validated).
    pub fn poses(&self) -> Result<(Pose, Pose), StageError> {
        Ok((
            transform("camera_to_base", &self.camera_to_base)?,
            transform("tool_offset", &self.tool_offset)?,
        ))
    }
}

/// A box no pose may enter, in the robot base frame (metres).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeepOutBox {
    /// Named in refusals.
    pub name: String,
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

impl KeepOutBox {
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min_m[i] && p[i] <= self.max_m[i])
    }
}

/// The `[safety]` table: rules every pose must pass before any motion.
///
/// Defaults: the workspace box and reach of the myCobot 280 (pymycobot's limits: x, y within
/// ±281.45 mm, z −70..412.67 mm; reach 280 mm around the shoulder, 131.56 mm above the base),
/// 50 mm/s at most, and the face below the brows kept out of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SafetyConfig {
    /// Lower corner of the workspace box, base frame (metres); checked for the flange.
    pub workspace_min_m: [f64; 3],
    /// Upper corner of the workspace box, base frame (metres).
    pub workspace_max_m: [f64; 3],
    /// Centre of the reach sphere, base frame (metres).
    pub reach_center_m: [f64; 3],
    /// Radius of the reach sphere (metres); checked for the flange.
    pub reach_radius_m: f64,
    /// Highest tool speed accepted (metres per second).
    pub max_speed_m_s: f64,
    /// Longest move between consecutive contact poses (metres).
    pub max_step_m: f64,
    /// Longest move between an approach or retreat pose and its contact pose (metres).
    pub max_approach_m: f64,
    /// Largest angle between the tool's z axis and the camera's optical axis (degrees):
    /// the comb must press into the head, not towards the camera.
    pub max_tilt_deg: f64,
    /// Keep the comb out of the face below the brow line (from the observation's landmarks;
    /// without brow or eye landmarks every stroke is refused while this is on).
    pub face_keep_out: bool,
    /// How far above the brow line the face zone starts (pixels).
    pub face_margin_px: f64,
    /// Half the width of the comb's row of tines (metres): both ends of the row, not only its
    /// centre, must stay out of the face zone.
    pub comb_half_width_m: f64,
    /// More boxes no pose may enter, base frame.
    pub keep_out: Vec<KeepOutBox>,
}

impl Default for SafetyConfig {
    fn default() -> Self {
        SafetyConfig {
            workspace_min_m: [-0.28145, -0.28145, -0.07],
            workspace_max_m: [0.28145, 0.28145, 0.41267],
            reach_center_m: [0.0, 0.0, 0.13156],
            reach_radius_m: 0.28,
            max_speed_m_s: 0.05,
            max_step_m: 0.02,
            max_approach_m: 0.1,
            max_tilt_deg: 80.0,
            face_keep_out: true,
            face_margin_px: 5.0,
            comb_half_width_m: 0.02,
            keep_out: Vec::new(),
        }
    }
}

fn finite3(key: &str, v: &[f64; 3]) -> Result<(), StageError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(StageError::option(key, "all three values must be finite"))
    }
}

fn ordered_box(
    min_key: &str,
    min: &[f64; 3],
    max_key: &str,
    max: &[f64; 3],
) -> Result<(), StageError> {
    finite3(min_key, min)?;
    finite3(max_key, max)?;
    for i in 0..3 {
        if min[i] >= max[i] {
            return Err(StageError::option(
                max_key,
                format!(
                    "must exceed `{min_key}` on every axis; axis {} has {} ≤ {}",
                    ["x", "y", "z"][i],
                    max[i],
                    min[i]
                ),
            ));
        }
    }
    Ok(())
}

impl SafetyConfig {
    /// Checks every value; errors name the key inside `[safety]`.
    pub fn validate(&self) -> Result<(), StageError> {
        ordered_box(
            "workspace_min_m",
            &self.workspace_min_m,
            "workspace_max_m",
            &self.workspace_max_m,
        )?;
        finite3("reach_center_m", &self.reach_center_m)?;
        positive("reach_radius_m", self.reach_radius_m)?;
        positive("max_speed_m_s", self.max_speed_m_s)?;
        positive("max_step_m", self.max_step_m)?;
        positive("max_approach_m", self.max_approach_m)?;
        in_range("max_tilt_deg", self.max_tilt_deg, 0.0, 90.0)?;
        in_range("face_margin_px", self.face_margin_px, -1000.0, 1000.0)?;
        in_range("comb_half_width_m", self.comb_half_width_m, 0.0, 0.2)?;
        for (i, b) in self.keep_out.iter().enumerate() {
            if b.name.trim().is_empty() {
                return Err(StageError::option(
                    format!("keep_out[{i}].name"),
                    "must not be empty",
                ));
            }
            ordered_box(
                &format!("keep_out[{i}].min_m"),
                &b.min_m,
                &format!("keep_out[{i}].max_m"),
                &b.max_m,
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate() {
        TrajectoryConfig::default().validate().unwrap();
        SafetyConfig::default().validate().unwrap();
    }

    #[test]
    fn default_camera_to_base_is_the_documented_permutation() {
        let (t, _) = TrajectoryConfig::default().poses().unwrap();
        // camera +z (towards the head) is base +x; camera −y (up) is base +z
        let fwd = t.rotation * Vector3::z();
        assert!((fwd - Vector3::x()).norm() < 1e-12);
        let up = t.rotation * -Vector3::y();
        assert!((up - Vector3::z()).norm() < 1e-12);
        // a fringe point 0.34 m ahead, 5 cm above the axis
        let p = t * nalgebra::Point3::new(0.0, -0.05, 0.34);
        assert!((p.coords - Vector3::new(0.19, 0.0, 0.18)).norm() < 1e-12);
    }

    #[test]
    fn matrix_and_xyz_rpy_agree() {
        let a = Transform::from_xyz_rpy([0.1, -0.2, 0.3], [10.0, 20.0, 30.0])
            .to_pose()
            .unwrap();
        let m = a.to_homogeneous();
        let rows = [0, 1, 2, 3].map(|r| [0, 1, 2, 3].map(|c| m[(r, c)]));
        let b = Transform {
            matrix: Some(rows),
            ..Default::default()
        }
        .to_pose()
        .unwrap();
        assert!((a.to_homogeneous() - b.to_homogeneous()).abs().max() < 1e-9);
    }

    #[test]
    fn bad_values_name_their_key() {
        let t: TrajectoryConfig = toml::from_str(
            "speed_m_s = -1.0\n[camera_to_base]\nxyz = [0.0, 0.0, 0.0]\nrpy = [0.0, 0.0, 0.0]",
        )
        .unwrap();
        match t.validate() {
            Err(StageError::Options { key, message }) => {
                assert_eq!(key, "speed_m_s");
                assert!(message.contains("> 0"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        let t: TrajectoryConfig =
            toml::from_str("[camera_to_base]\nmatrix = [[1,0,0,0],[0,2,0,0],[0,0,1,0],[0,0,0,1]]")
                .unwrap();
        match t.validate() {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "camera_to_base.matrix"),
            other => panic!("{other:?}"),
        }
        let s: SafetyConfig = toml::from_str(
            "[[keep_out]]\nname = \"base\"\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [0.1, -0.1, 0.1]",
        )
        .unwrap();
        match s.validate() {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "keep_out[0].max_m"),
            other => panic!("{other:?}"),
        }
        assert!(toml::from_str::<SafetyConfig>("max_sped = 1.0").is_err());
    }
}
