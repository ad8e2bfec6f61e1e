//! Pinhole camera intrinsics and named face landmarks.

use crate::{Vec2, Vec3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Pinhole intrinsics in pixels (no distortion: frames are expected undistorted).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: usize,
    pub height: usize,
}

impl Intrinsics {
    /// Pixel position of a camera-frame point (z > 0 in front of the camera).
    pub fn project(&self, p: &Vec3) -> Vec2 {
        Vec2::new(self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy)
    }

    /// The camera-frame point seen at pixel `px` at depth `z` (metres along the optical axis).
    pub fn unproject(&self, px: &Vec2, z: f64) -> Vec3 {
        Vec3::new(
            (px.x - self.cx) * z / self.fx,
            (px.y - self.cy) * z / self.fy,
            z,
        )
    }
}

/// Face landmarks by name, in image pixels. Left and right are as seen in the image
/// (`left_eye` has the smaller x). Names used by built-in worlds and aligners:
/// `left_eye`, `right_eye`, `nose_tip`, `mouth_left`, `mouth_right`, `left_brow`, `right_brow`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Landmarks {
    pub points: BTreeMap<String, [f64; 2]>,
}

impl Landmarks {
    pub const LEFT_EYE: &'static str = "left_eye";
    pub const RIGHT_EYE: &'static str = "right_eye";
    pub const NOSE_TIP: &'static str = "nose_tip";
    pub const MOUTH_LEFT: &'static str = "mouth_left";
    pub const MOUTH_RIGHT: &'static str = "mouth_right";
    pub const LEFT_BROW: &'static str = "left_brow";
    pub const RIGHT_BROW: &'static str = "right_brow";

    pub fn get(&self, name: &str) -> Option<Vec2> {
        self.points.get(name).map(|p| Vec2::new(p[0], p[1]))
    }

    pub fn insert(&mut self, name: &str, p: Vec2) {
        self.points.insert(name.to_string(), [p.x, p.y]);
    }

    /// Landmarks present in both sets, as pairs (self, other), in name order.
    pub fn correspondences(&self, other: &Landmarks) -> Vec<(String, Vec2, Vec2)> {
        self.points
            .iter()
            .filter_map(|(k, a)| {
                other
                    .points
                    .get(k)
                    .map(|b| (k.clone(), Vec2::new(a[0], a[1]), Vec2::new(b[0], b[1])))
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_inverts_unproject() {
        let k = Intrinsics {
            fx: 500.0,
            fy: 510.0,
            cx: 256.0,
            cy: 250.0,
            width: 512,
            height: 512,
        };
        let px = Vec2::new(100.25, 400.5);
        let p = k.unproject(&px, 0.4);
        assert!((k.project(&p) - px).norm() < 1e-9);
        assert!((p.z - 0.4).abs() < 1e-12);
    }
}
