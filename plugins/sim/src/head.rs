//! The mannequin head: an ellipsoid in its own local frame, its pose in the camera frame, the
//! scalp's hairline and the face's landmark positions.
//!
//! Local frame: origin at the head's centre, x to the head's image-right, y down, z from the face
//! towards the back of the head (so an unrotated head faces the camera, which looks along +z).

use hairloop_api::Vec3;
use nalgebra::{Rotation3, Vector3};

/// Semi-axes of the head ellipsoid in metres: half width, half height (crown to chin), half depth.
pub const RADII: [f64; 3] = [0.075, 0.115, 0.095];

/// Camera-frame position of the head centre before any configured shift.
pub const CENTRE: [f64; 3] = [0.0, 0.015, 0.44];

/// Azimuth limit of the front hair roots (radians; 0 = the middle of the forehead).
pub const ROOT_AZIMUTH_MAX: f64 = 1.35;
/// Highest elevation of a front hair root (radians; the crown is π/2).
pub const ROOT_ELEVATION_MAX: f64 = 1.45;

/// Elevation of the hairline at azimuth `phi` (radians): highest mid-forehead, lower at the temples.
pub fn hairline(phi: f64) -> f64 {
    let t = (phi / ROOT_AZIMUTH_MAX).clamp(-1.0, 1.0);
    0.50 - 0.14 * t * t
}

fn radii() -> Vector3<f64> {
    Vector3::new(RADII[0], RADII[1], RADII[2])
}

/// Surface point at azimuth `phi` (positive towards image-right) and elevation `lambda`
/// (positive upwards), local frame.
pub fn surface_point(phi: f64, lambda: f64) -> Vec3 {
    Vec3::new(
        RADII[0] * phi.sin() * lambda.cos(),
        -RADII[1] * lambda.sin(),
        -RADII[2] * phi.cos() * lambda.cos(),
    )
}

/// Azimuth and elevation of the surface point radially below `p`.
pub fn coords(p: &Vec3) -> (f64, f64) {
    let q = p.component_div(&radii());
    let n = q.norm().max(1e-12);
    let lambda = (-q.y / n).clamp(-1.0, 1.0).asin();
    let phi = q.x.atan2(-q.z);
    (phi, lambda)
}

/// Outward unit normal of the ellipsoid at (or radially below) `p`.
pub fn normal(p: &Vec3) -> Vec3 {
    let r = radii();
    let g = Vec3::new(p.x / (r.x * r.x), p.y / (r.y * r.y), p.z / (r.z * r.z));
    g.normalize()
}

/// Unit tangents at surface coordinates: towards increasing azimuth ("side", image-right on the
/// face) and towards decreasing elevation ("down" the head).
pub fn tangents(phi: f64, lambda: f64) -> (Vec3, Vec3) {
    let side = Vec3::new(
        RADII[0] * phi.cos() * lambda.cos(),
        0.0,
        RADII[2] * phi.sin() * lambda.cos(),
    );
    let down = Vec3::new(
        RADII[0] * phi.sin() * lambda.sin(),
        RADII[1] * lambda.cos(),
        -RADII[2] * phi.cos() * lambda.sin(),
    );
    let side = if side.norm() > 1e-12 {
        side.normalize()
    } else {
        Vec3::x()
    };
    (side, down.normalize())
}

/// Approximate signed distance of `p` from the scalp (positive outside), measured radially.
#[inline]
pub fn height(p: &Vec3) -> f64 {
    let f = level(p);
    let n = p.norm();
    n - n / f.max(1e-12)
}

/// `|p ⊘ R|`: below 1 inside the head, 1 on the scalp.
#[inline]
pub fn level(p: &Vec3) -> f64 {
    let (a, b, c) = (p.x / RADII[0], p.y / RADII[1], p.z / RADII[2]);
    (a * a + b * b + c * c).sqrt()
}

/// `p` moved radially out so that it lies at least `clearance` above the scalp.
#[inline]
pub fn push_out(p: &Vec3, clearance: f64) -> Vec3 {
    let n = p.norm();
    if n < 1e-9 {
        return Vec3::new(0.0, 0.0, -RADII[2] - clearance);
    }
    let surface = n / level(p).max(1e-12);
    if n - surface >= clearance {
        *p
    } else {
        p * ((surface + clearance) / n)
    }
}

/// `p` moved radially in so that it lies at most `height` above the scalp.
#[inline]
pub fn pull_in(p: &Vec3, height: f64) -> Vec3 {
    let n = p.norm();
    if n < 1e-9 {
        return *p;
    }
    let surface = n / level(p).max(1e-12);
    if n - surface <= height {
        *p
    } else {
        p * ((surface + height) / n)
    }
}

/// Where the head is in the camera frame: camera point = centre + scale · rotation · local.
#[derive(Clone, Debug, PartialEq)]
pub struct HeadPose {
    pub rotation: Rotation3<f64>,
    pub centre: Vec3,
    pub scale: f64,
}

impl HeadPose {
    /// The default head placement moved by `shift` (metres), turned by `rotation_deg` = [roll
    /// (about the optical axis), yaw (about the vertical), pitch (about the horizontal)] and
    /// scaled about its centre.
    pub fn new(shift: [f64; 3], rotation_deg: [f64; 3], scale: f64) -> Self {
        let [roll, yaw, pitch] = rotation_deg.map(f64::to_radians);
        let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), roll)
            * Rotation3::from_axis_angle(&Vector3::y_axis(), yaw)
            * Rotation3::from_axis_angle(&Vector3::x_axis(), pitch);
        HeadPose {
            rotation,
            centre: Vec3::new(CENTRE[0], CENTRE[1], CENTRE[2]) + Vec3::from(shift),
            scale,
        }
    }

    #[inline]
    pub fn to_camera(&self, local: &Vec3) -> Vec3 {
        self.centre + self.rotation * local * self.scale
    }

    #[inline]
    pub fn to_local(&self, camera: &Vec3) -> Vec3 {
        self.rotation.inverse() * (camera - self.centre) / self.scale
    }

    pub fn dir_to_local(&self, camera_dir: &Vec3) -> Vec3 {
        self.rotation.inverse() * camera_dir
    }

    pub fn dir_to_camera(&self, local_dir: &Vec3) -> Vec3 {
        self.rotation * local_dir
    }
}

/// A face landmark and its surface coordinates (azimuth, elevation), radians.
pub struct FaceFeature {
    pub name: &'static str,
    pub phi: f64,
    pub lambda: f64,
}

/// Eye azimuth (±) and elevation.
pub const EYE: (f64, f64) = (0.40, 0.05);
/// Brow azimuth (±) and elevation.
pub const BROW: (f64, f64) = (0.41, 0.165);
/// Nose tip elevation (azimuth 0).
pub const NOSE_TIP_ELEVATION: f64 = -0.19;
/// Mouth corner azimuth (±) and elevation.
pub const MOUTH: (f64, f64) = (0.30, -0.46);
/// How far the nose tip stands out of the ellipsoid, metres.
pub const NOSE_HEIGHT: f64 = 0.018;

/// The landmarks the world reports. "left" and "right" are as seen in the image (left = smaller x),
/// which for an unrotated head is negative azimuth.
pub fn face_features() -> [FaceFeature; 7] {
    use hairloop_api::Landmarks as L;
    [
        FaceFeature {
            name: L::LEFT_EYE,
            phi: -EYE.0,
            lambda: EYE.1,
        },
        FaceFeature {
            name: L::RIGHT_EYE,
            phi: EYE.0,
            lambda: EYE.1,
        },
        FaceFeature {
            name: L::LEFT_BROW,
            phi: -BROW.0,
            lambda: BROW.1,
        },
        FaceFeature {
            name: L::RIGHT_BROW,
            phi: BROW.0,
            lambda: BROW.1,
        },
        FaceFeature {
            name: L::NOSE_TIP,
            phi: 0.0,
            lambda: NOSE_TIP_ELEVATION,
        },
        FaceFeature {
            name: L::MOUTH_LEFT,
            phi: -MOUTH.0,
            lambda: MOUTH.1,
        },
        FaceFeature {
            name: L::MOUTH_RIGHT,
            phi: MOUTH.0,
            lambda: MOUTH.1,
        },
    ]
}

/// The local-frame point of a landmark (the nose tip stands out of the ellipsoid).
pub fn feature_point(f: &FaceFeature) -> Vec3 {
    let p = surface_point(f.phi, f.lambda);
    if f.name == hairloop_api::Landmarks::NOSE_TIP {
        p + normal(&p) * NOSE_HEIGHT
    } else {
        p
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coords_invert_surface_point_and_level_is_one_on_the_scalp() {
        for &(phi, lambda) in &[(0.0, 0.0), (0.7, 0.4), (-1.2, 1.1), (0.3, -0.5)] {
            let p = surface_point(phi, lambda);
            let (a, b) = coords(&p);
            assert!((a - phi).abs() < 1e-9 && (b - lambda).abs() < 1e-9);
            assert!((level(&p) - 1.0).abs() < 1e-12);
            assert!(height(&p).abs() < 1e-12);
        }
    }

    #[test]
    fn push_out_reaches_the_clearance() {
        let p = Vec3::new(0.01, -0.02, -0.05);
        let q = push_out(&p, 0.001);
        assert!((height(&q) - 0.001).abs() < 1e-9);
        let far = Vec3::new(0.0, 0.0, -0.2);
        assert_eq!(push_out(&far, 0.001), far);
    }

    #[test]
    fn pose_round_trips() {
        let pose = HeadPose::new([0.01, -0.02, 0.03], [5.0, -7.0, 3.0], 0.9);
        let p = Vec3::new(0.02, 0.03, -0.08);
        assert!((pose.to_local(&pose.to_camera(&p)) - p).norm() < 1e-12);
    }
}
