//! Why a stroke was not turned into motion.

use hairloop_api::{StageError, Vec3};
use serde::Serialize;
use std::fmt;

/// The rule a stroke or trajectory broke.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Rule {
    /// The stroke itself is unusable (too few points, outside the image, too short).
    Stroke,
    /// No depth reading near a stroke pixel, even after hole filling.
    Depth,
    /// No trustworthy plane around the stroke.
    Plane,
    /// A value is NaN or infinite.
    NonFinite,
    /// Faster than the safety limit.
    Speed,
    /// Outside the workspace box.
    Workspace,
    /// Beyond the arm's reach.
    Reach,
    /// Inside a configured keep-out box.
    KeepOut,
    /// In the face below the brows (or no landmarks to tell where that is).
    Face,
    /// The comb does not press into the head.
    Tilt,
    /// Consecutive poses too far apart.
    Step,
    /// Refused by the arm itself (a pose beyond the robot's own limits).
    Robot,
}

impl Rule {
    pub fn name(self) -> &'static str {
        match self {
            Rule::Stroke => "stroke",
            Rule::Depth => "depth",
            Rule::Plane => "plane",
            Rule::NonFinite => "non-finite",
            Rule::Speed => "speed",
            Rule::Workspace => "workspace",
            Rule::Reach => "reach",
            Rule::KeepOut => "keep-out",
            Rule::Face => "face-keep-out",
            Rule::Tilt => "tilt",
            Rule::Step => "step",
            Rule::Robot => "robot",
        }
    }
}

/// Which frame a refusal's position is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Frame {
    /// Image pixels (x, y; the third value is 0).
    Image,
    /// Camera frame, metres (the comb's tine tips).
    Camera,
    /// Robot base frame, metres (the flange, or the comb where the detail says so).
    Base,
}

/// A stroke that is not executed, and exactly why.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Refusal {
    /// Index of the stroke within its iteration.
    pub stroke: usize,
    /// Index of the failing waypoint (or stroke sample, for planning refusals), if one failed.
    pub pose: Option<usize>,
    /// Where the failing pose or pixel is, in `frame`.
    pub position: Option<[f64; 3]>,
    pub frame: Option<Frame>,
    pub rule: Rule,
    pub detail: String,
}

impl Refusal {
    pub fn new(stroke: usize, rule: Rule, detail: impl Into<String>) -> Self {
        Refusal {
            stroke,
            pose: None,
            position: None,
            frame: None,
            rule,
            detail: detail.into(),
        }
    }

    pub(crate) fn at(mut self, pose: usize, frame: Frame, p: Vec3) -> Self {
        self.pose = Some(pose);
        self.frame = Some(frame);
        self.position = Some([p.x, p.y, p.z]);
        self
    }
}

impl fmt::Display for Refusal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "stroke {} refused", self.stroke)?;
        if let Some(i) = self.pose {
            write!(f, " at pose {i}")?;
        }
        if let (Some(p), Some(frame)) = (self.position, self.frame) {
            match frame {
                Frame::Image => write!(f, " (pixel {:.1}, {:.1})", p[0], p[1])?,
                Frame::Camera => write!(f, " (camera {:.4}, {:.4}, {:.4} m)", p[0], p[1], p[2])?,
                Frame::Base => write!(f, " (base {:.4}, {:.4}, {:.4} m)", p[0], p[1], p[2])?,
            }
        }
        write!(f, " by rule `{}`: {}", self.rule.name(), self.detail)
    }
}

impl std::error::Error for Refusal {}

impl From<Refusal> for StageError {
    fn from(r: Refusal) -> Self {
        StageError::Input(r.to_string())
    }
}
