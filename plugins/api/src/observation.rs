//! What a world returns from one capture.

use crate::camera::{Intrinsics, Landmarks};
use crate::grid::{DepthMap, Grid, Mask, RgbImage};
use crate::orientation::OrientationField;
use crate::Vec2;

/// One RGB-D capture of the head, plus whatever the world knows beyond the pixels.
#[derive(Clone, Debug)]
pub struct Observation {
    pub rgb: RgbImage,
    /// Metres along the optical axis, same size as `rgb`; 0 = no reading.
    pub depth: DepthMap,
    pub intrinsics: Intrinsics,
    /// Face landmarks when the world knows them (the simulator, or a JSON file beside a photo).
    pub landmarks: Option<Landmarks>,
    /// A hair mask that came with the frame — a capture script's own segmentation (e.g.
    /// MediaPipe's, as the paper used), `mask.png` in a frame folder — for segmenter
    /// `supplied`; `None` otherwise.
    pub supplied_mask: Option<Mask>,
    /// Simulator ground truth; `None` for real cameras and photos.
    pub ground_truth: Option<GroundTruth>,
    /// Which end of a traced strand is its root.
    pub root_hint: RootHint,
}

/// What the simulator knows exactly about a frame.
#[derive(Clone, Debug)]
pub struct GroundTruth {
    /// Pixels where hair is the visible surface.
    pub hair_mask: Mask,
    /// Directed (root → tip) orientation of the visible strand at each hair pixel.
    pub orientation: OrientationField,
    /// The experiment's target style as it would look from this very camera and head pose,
    /// so the runner can score the true remaining difference without alignment or perception.
    pub target: Option<TargetTruth>,
}

/// Ground truth of the target style rendered in the current frame.
#[derive(Clone, Debug)]
pub struct TargetTruth {
    pub hair_mask: Mask,
    pub orientation: OrientationField,
}

/// How to tell a traced strand's root from its tip.
#[derive(Clone, Debug, Default)]
pub enum RootHint {
    /// The upper end (smaller y) is the root: front hair hangs from the hairline.
    #[default]
    Up,
    /// The end nearer this image point (e.g. the crown) is the root.
    Toward(Vec2),
    /// A per-pixel map whose smaller value is nearer the root (e.g. arc length from the
    /// root of the visible strand, from a simulator); non-finite where unknown.
    Map(Grid<f32>),
}

impl RootHint {
    /// True when `a` is closer to the root than `b` under this hint.
    pub fn is_rootward(&self, a: &Vec2, b: &Vec2) -> bool {
        match self {
            RootHint::Up => a.y < b.y,
            RootHint::Toward(c) => (a - c).norm() < (b - c).norm(),
            RootHint::Map(m) => match (m.at(*a), m.at(*b)) {
                (Some(va), Some(vb)) if va.is_finite() && vb.is_finite() => va < vb,
                _ => a.y < b.y,
            },
        }
    }
}
