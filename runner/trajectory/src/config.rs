//! The experiment's `[trajectory]` and `[safety]` tables.

use hairloop_api::options::{above, decode, ordered_corners, within, Accepts};
use hairloop_api::{Pose, StageError};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid transform written either as `xyz` (metres) + `rpy` (degrees; roll about x, then
/// pitch about y, then yaw about z, all about fixed axes: R = Rz·Ry·Rx), or as a row-major
/// 4×4 `matrix` (translation in metres in the last column).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Transform {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub xyz: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rpy: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub matrix: Option<[[f64; 4]; 4]>,
}

/// The keys of [`Transform`]'s table, as written.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TransformKeys {
    #[serde(default)]
    xyz: Option<[f64; 3]>,
    #[serde(default)]
    rpy: Option<[f64; 3]>,
    #[serde(default)]
    matrix: Option<[[f64; 4]; 4]>,
}

/// A table only: a bare 4×4 array, the form people try first, would otherwise meet the table's
/// fields as a sequence and be told "invalid length 4, expected fewer elements".
impl<'de> Deserialize<'de> for Transform {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Table;
        impl<'de> serde::de::Visitor<'de> for Table {
            type Value = Transform;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str(
                    "a table, `{ xyz = [m], rpy = [degrees] }` or `{ matrix = [[…], …] }` \
                     (a 4×4 array goes inside `matrix`)",
                )
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<Transform, A::Error> {
                let k =
                    TransformKeys::deserialize(serde::de::value::MapAccessDeserializer::new(map))?;
                Ok(Transform {
                    xyz: k.xyz,
                    rpy: k.rpy,
                    matrix: k.matrix,
                })
            }
        }
        d.deserialize_map(Table)
    }
}

/// What a transform with only one of `xyz` and `rpy` is told.
const MISSING_HALF: &str = "missing: give `xyz` and `rpy` together (`rpy = [0, 0, 0]` for no \
     rotation), or `matrix`; setting one of them does not keep the default's other";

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
        // both or neither: a `--set` of one of them on a default transform must not leave
        // the other at zero in silence (the default camera_to_base is rotated 90° twice)
        let (xyz, rpy) = match (self.xyz, self.rpy) {
            (Some(xyz), Some(rpy)) => (xyz, rpy),
            (Some(_), None) => return Err(("rpy", MISSING_HALF.into())),
            (None, Some(_)) => return Err(("xyz", MISSING_HALF.into())),
            (None, None) => {
                return Err(("xyz", "give `xyz` and `rpy`, or `matrix`".into()));
            }
        };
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

hairloop_api::options! {
    /// The `[trajectory]` table: how a 2D stroke becomes comb poses.
    ///
    /// Default camera → base transform: the robot base sits 0.13 m below the optical axis and
    /// 0.15 m in front of the camera (out of its view), its x axis along the camera's +z
    /// (towards the head), y along the camera's −x and z up (the camera's −y):
    /// `xyz = [-0.15, 0, 0.13]`, `rpy = [-90, 0, -90]`. A head whose front is 0.33–0.38 m ahead
    /// of the camera then has its fringe 0.18–0.23 m in front of the base and 0.13–0.25 m above
    /// it; with the default 6 cm comb the flange stays within ~0.2 m of the myCobot 280's
    /// shoulder.
    pub struct TrajectoryConfig {
        /// a stroke pixel without depth takes the mean of the readings within this radius; none there refuses the stroke
        hole_fill_radius_px: usize = 4, within(0.0, 50.0);
        /// half-width of the band around the stroke whose depth points feed RANSAC (paper eq. 8), pixels
        ransac_band_px: f64 = 15.0, within(1.0, 200.0);
        /// RANSAC inlier distance to the plane, metres
        ransac_threshold_m: f64 = 0.002, within(1e-5, 0.05);
        /// RANSAC 3-point samples (seeded per iteration and stroke)
        ransac_iterations: usize = 200, within(1.0, 100_000.0);
        /// fewest inliers, as a fraction of the band's points, for the plane to be used
        ransac_min_inlier_fraction: f64 = 0.3, within(0.0, 1.0);
        /// stroke points whose depth is farther than this from the plane (a depth outlier, or the stroke leaving the head) are taken on the plane, metres
        max_surface_offset_m: f64 = 0.015, above(0.0, 1.0);
        /// distance between consecutive contact poses, metres
        sample_spacing_m: f64 = 0.003, within(1e-4, 0.05);
        /// shorter strokes (in 3D) are refused, metres
        min_length_m: f64 = 0.005, within(0.0, 1.0);
        /// how far the comb presses past the measured surface, along tool +z, metres
        press_depth_m: f64 = 0.003, within(0.0, 0.02);
        /// lift of the approach and retreat poses above the first and last contact, along tool -z, metres
        approach_height_m: f64 = 0.03, within(0.005, 0.2);
        /// largest orientation change between consecutive poses (slerp spreads larger turns, so the comb does not flick), degrees
        max_rotation_step_deg: f64 = 10.0, within(0.1, 90.0);
        /// tool speed along the path, m/s
        speed_m_s: f64 = 0.02, above(0.0, 10.0);
        /// pose of the camera in the robot base frame (p_base = T · p_camera): `{ xyz = [m], rpy = [degrees] }`, both (R = Rz·Ry·Rx), or `{ matrix = [[…], …] }`, row-major 4×4
        camera_to_base: Transform = Transform::from_xyz_rpy([-0.15, 0.0, 0.13], [-90.0, 0.0, -90.0]), TRANSFORM;
        /// pose of the comb's tine-tip frame in the flange frame (same forms)
        tool_offset: Transform = Transform::from_xyz_rpy([0.0, 0.0, 0.06], [0.0, 0.0, 0.0]), TRANSFORM;
    }
}

/// A [`Transform`] that is a rigid pose.
const TRANSFORM: Accepts = Accepts::Rule {
    check: |v| {
        let t: Transform = decode(v)?;
        t.to_pose()
            .map(|_| ())
            .map_err(|(sub, m)| format!("`{sub}`: {m}"))
    },
    describe: "a rigid transform",
};

fn transform(key: &str, t: &Transform) -> Result<Pose, StageError> {
    t.to_pose()
        .map_err(|(sub, msg)| StageError::option(key, format!("`{sub}`: {msg}")))
}

impl TrajectoryConfig {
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

impl SafetyConfig {
    /// The fastest a trajectory may be: `max_speed_m_s`, and `person_max_speed_m_s` too with a
    /// person under the comb.
    pub fn speed_cap(&self) -> f64 {
        if self.person {
            self.max_speed_m_s.min(self.person_max_speed_m_s)
        } else {
            self.max_speed_m_s
        }
    }

    /// The cap's name and value, as refusals and configuration errors quote it.
    pub fn speed_cap_rule(&self) -> String {
        if self.person && self.person_max_speed_m_s < self.max_speed_m_s {
            format!(
                "person_max_speed_m_s = {} (person = true)",
                self.person_max_speed_m_s
            )
        } else {
            format!("max_speed_m_s = {}", self.max_speed_m_s)
        }
    }
}

impl KeepOutBox {
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        (0..3).all(|i| p[i] >= self.min_m[i] && p[i] <= self.max_m[i])
    }
}

hairloop_api::options! {
    /// The `[safety]` table: rules every pose must pass before any motion.
    ///
    /// Defaults: the workspace box and reach of the myCobot 280 (pymycobot's limits: x, y
    /// within ±281.45 mm, z −70..412.67 mm; reach 280 mm around the shoulder, 131.56 mm above
    /// the base), 50 mm/s at most, and the face below the brows kept out of.
    pub struct SafetyConfig {
        /// lower corner of the workspace box for the flange, base frame (myCobot 280 limits), metres
        workspace_min_m: [f64; 3] = [-0.28145, -0.28145, -0.07], within(-10.0, 10.0);
        /// upper corner of the workspace box, metres
        workspace_max_m: [f64; 3] = [0.28145, 0.28145, 0.41267], within(-10.0, 10.0);
        /// centre of the reach sphere (the myCobot 280's shoulder), base frame, metres
        reach_center_m: [f64; 3] = [0.0, 0.0, 0.13156], within(-10.0, 10.0);
        /// radius of the reach sphere the flange must stay in, metres
        reach_radius_m: f64 = 0.28, above(0.0, 10.0);
        /// faster trajectories are refused, m/s
        max_speed_m_s: f64 = 0.05, above(0.0, 10.0);
        /// a person sits under the comb: the slower cap `person_max_speed_m_s` applies too
        person: bool = false;
        /// the speed cap while `person = true`, m/s (at most the 0.05 m/s of `max_speed_m_s`'s default, whatever else a file or fragment sets)
        person_max_speed_m_s: f64 = 0.01, above(0.0, 0.05);
        /// at most this many strokes move the arm in one session (a `hairloop run`, or one resume of it); 0 = no cap
        max_strokes: usize = 0, within(0.0, 1e9);
        /// at most this much motion in one session, seconds: a stroke whose estimated time (path length / speed) would pass it does not start; 0 = no cap
        max_motion_s: f64 = 0.0, within(0.0, 1e9);
        /// longest move between consecutive contact poses, metres
        max_step_m: f64 = 0.02, above(0.0, 10.0);
        /// longest move between an approach/retreat pose and its contact pose, metres
        max_approach_m: f64 = 0.1, above(0.0, 10.0);
        /// largest angle between the comb's z axis and the optical axis (the comb must press into the head, not towards the camera), degrees
        max_tilt_deg: f64 = 80.0, within(0.0, 90.0);
        /// keep the comb out of the face below the brows (needs brow or eye landmarks; without them every stroke is refused while this is on)
        face_keep_out: bool = true;
        /// how far above the brow line the face zone starts, pixels
        face_margin_px: f64 = 5.0, within(-1000.0, 1000.0);
        /// half the width of the row of tines: both ends must stay out of the face, metres
        comb_half_width_m: f64 = 0.02, within(0.0, 0.2);
        /// more boxes no flange pose may enter: [[safety.keep_out]] name, min_m, max_m (base frame)
        keep_out: Vec<KeepOutBox> = Vec::new(), KEEP_OUT;
    }
    check_together = |s: &SafetyConfig| {
        ordered_corners("workspace_min_m", &s.workspace_min_m, "workspace_max_m", &s.workspace_max_m)
            .map_err(|m| StageError::option("workspace_max_m", m))?;
        if s.person && !s.face_keep_out {
            return Err(StageError::option(
                "face_keep_out",
                "stays on while `person = true`: the comb is kept out of a person's face and eyes",
            ));
        }
        Ok(())
    };
}

/// Every keep-out box named and ordered.
const KEEP_OUT: Accepts = Accepts::Rule {
    check: |v| {
        let boxes: Vec<KeepOutBox> = decode(v)?;
        for (i, b) in boxes.iter().enumerate() {
            if b.name.trim().is_empty() {
                return Err(format!("box {i}: `name` must not be empty"));
            }
            ordered_corners("min_m", &b.min_m, "max_m", &b.max_m)
                .map_err(|m| format!("box {i} (`{}`): {m}", b.name))?;
        }
        Ok(())
    },
    describe: "",
};

#[cfg(test)]
mod tests {
    use super::*;

    use hairloop_api::Options;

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

    /// `--set trajectory.camera_to_base.xyz=…` on the default leaves a table with `xyz` only:
    /// refused, not read as no rotation (the default's rotation is two quarter turns)
    #[test]
    fn half_a_transform_is_refused_not_completed_with_zeros() {
        for (text, sub) in [
            ("[camera_to_base]\nxyz = [-0.15, 0.0, 0.14]", "`rpy`"),
            ("[tool_offset]\nrpy = [0.0, 0.0, 90.0]", "`xyz`"),
            ("camera_to_base = {}", "`xyz`"),
        ] {
            let t: TrajectoryConfig = toml::from_str(text).unwrap();
            match t.validate() {
                Err(StageError::Options { key, message }) => {
                    assert!(
                        ["camera_to_base", "tool_offset"].contains(&key.as_str()),
                        "{key}"
                    );
                    assert!(message.starts_with(sub), "{text}: {message}");
                    assert!(message.contains("`xyz` and `rpy`"), "{message}");
                }
                other => panic!("{text}: {other:?}"),
            }
        }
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
                assert!(message.contains("must be within (0, 10]"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        let t: TrajectoryConfig =
            toml::from_str("[camera_to_base]\nmatrix = [[1,0,0,0],[0,2,0,0],[0,0,1,0],[0,0,0,1]]")
                .unwrap();
        match t.validate() {
            Err(StageError::Options { key, message }) => {
                assert_eq!(key, "camera_to_base");
                assert!(message.contains("`matrix`"), "{message}");
            }
            other => panic!("{other:?}"),
        }
        let s: SafetyConfig = toml::from_str(
            "[[keep_out]]\nname = \"base\"\nmin_m = [0.0, 0.0, 0.0]\nmax_m = [0.1, -0.1, 0.1]",
        )
        .unwrap();
        match s.validate() {
            Err(StageError::Options { key, message }) => {
                assert_eq!(key, "keep_out");
                assert!(
                    message.contains("box 0 (`base`): `max_m` must exceed"),
                    "{message}"
                );
            }
            other => panic!("{other:?}"),
        }
        assert!(toml::from_str::<SafetyConfig>("max_sped = 1.0").is_err());
    }
}
