//! `hairloop-api`: the data that crosses stage boundaries and one trait per stage kind.
//!
//! Every plugin depends on this crate only; the runner depends on it and on the built-in
//! plugins it registers. Nothing here depends on another hairloop crate.
//!
//! Conventions used throughout:
//! - image coordinates: x to the right, y down, in pixels, origin at the top-left pixel's centre;
//! - an orientation angle θ means the image direction (cos θ, sin θ) (so θ = π/2 points down);
//!   undirected fields hold θ in [0, π), directed fields (root → tip) hold θ in [0, 2π);
//! - 3D points and poses are in metres; the camera frame is x right, y down, z forward.

pub mod abi;
pub mod camera;
pub mod compare;
pub mod grid;
pub mod lab;
pub mod morphology;
pub mod observation;
pub mod options;
pub mod orientation;
pub mod parallel;
pub mod seed;
pub mod similarity;
pub mod stage;
pub mod strand;
pub mod trace;
pub mod trajectory;

pub use camera::{FaceLine, Intrinsics, Landmarks};
pub use compare::{CurrentAndTarget, HairView};
pub use grid::{DepthMap, Grid, Mask, RgbImage};
pub use lab::{StrokeLab, StrokeTrials, Unchecked};
pub use nalgebra;
pub use observation::{GroundTruth, Observation, RootHint, TargetTruth};
pub use options::{parse_options, NoOptions, OptionDoc, Options, StageError};
pub use orientation::{angular_distance, DifferenceMap, MismatchRule, OrientationField};
pub use seed::derive_seed;
pub use stage::{
    Aligner, Arm, Capabilities, CurrentStrand, Execution, Factory, OrientationExtractor, Plugin,
    PluginInfo, Segmenter, Selection, SelectionInput, StageContext, StageKind, StrandSelector,
    World,
};
pub use strand::{polyline_length, Strand, Stroke, StrokeOrigin};
pub use trace::TraceParams;
pub use trajectory::{Phase, Pose, Trajectory, Waypoint};

/// A 2D point or vector in image pixels.
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 3D point or vector in metres.
pub type Vec3 = nalgebra::Vector3<f64>;
/// A similarity transform of the image plane (scale, rotation, translation).
pub type Similarity = nalgebra::Similarity2<f64>;
