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

    /// The line the face begins below, raised by `margin_px` (the face keep-out zone's edge,
    /// docs/design.md §7): through the brows, or without brows the eye line lifted by a third
    /// of the eye distance. `None` when the landmarks do not place it (no brows and no eyes, or
    /// the two points less than a pixel apart across).
    pub fn face_line(&self, margin_px: f64) -> Option<FaceLine> {
        let (a, b) = match (self.get(Self::LEFT_BROW), self.get(Self::RIGHT_BROW)) {
            (Some(a), Some(b)) => (a, b),
            _ => {
                let a = self.get(Self::LEFT_EYE)?;
                let b = self.get(Self::RIGHT_EYE)?;
                let lift = Vec2::new(0.0, (b - a).norm() / 3.0);
                (a - lift, b - lift)
            }
        };
        if (b.x - a.x).abs() < 1.0 || !margin_px.is_finite() {
            return None;
        }
        Some(FaceLine { a, b, margin_px })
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

/// The edge of the face zone in image pixels ([`Landmarks::face_line`]): points below it
/// (larger y) are face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FaceLine {
    a: Vec2,
    b: Vec2,
    margin_px: f64,
}

impl FaceLine {
    /// The edge's height at column `x` (the line extended beyond the two points).
    pub fn y_at(&self, x: f64) -> f64 {
        let slope = (self.b.y - self.a.y) / (self.b.x - self.a.x);
        self.a.y + slope * (x - self.a.x) - self.margin_px
    }

    /// Whether the pixel is in the face zone.
    pub fn contains(&self, px: &Vec2) -> bool {
        px.y > self.y_at(px.x)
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

    #[test]
    fn the_face_line_runs_through_the_brows_else_above_the_eyes() {
        let mut lm = Landmarks::default();
        lm.insert(Landmarks::LEFT_EYE, Vec2::new(100.0, 200.0));
        lm.insert(Landmarks::RIGHT_EYE, Vec2::new(160.0, 200.0));
        // eyes only: 60 px apart, so 20 px above them, then the margin
        let line = lm.face_line(5.0).unwrap();
        assert!((line.y_at(130.0) - 175.0).abs() < 1e-12);
        assert!(line.contains(&Vec2::new(130.0, 176.0)));
        assert!(!line.contains(&Vec2::new(130.0, 174.0)));
        lm.insert(Landmarks::LEFT_BROW, Vec2::new(100.0, 180.0));
        lm.insert(Landmarks::RIGHT_BROW, Vec2::new(160.0, 190.0));
        let line = lm.face_line(0.0).unwrap();
        assert!(
            (line.y_at(130.0) - 185.0).abs() < 1e-12,
            "through the brows"
        );
        assert!(
            (line.y_at(220.0) - 200.0).abs() < 1e-12,
            "extended beyond them"
        );
        assert!(Landmarks::default().face_line(0.0).is_none());
    }
}
