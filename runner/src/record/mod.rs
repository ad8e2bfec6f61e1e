//! What a run leaves behind: the journal of finished iterations, provenance, and tables.

pub mod folder;
pub mod journal;
pub mod panels;
pub mod provenance;
pub mod sweep;
pub mod tables;

use serde::{Deserialize, Serialize};

/// Milliseconds spent in each stage of one iteration.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    pub capture_ms: f64,
    pub perceive_ms: f64,
    pub plan_ms: f64,
    pub trajectory_ms: f64,
    pub execute_ms: f64,
}

/// One stroke of an iteration: what chose it and what became of it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StrokeRecord {
    pub region: Option<usize>,
    pub root: Option<[f64; 2]>,
    pub cluster_size: usize,
    pub fallback: bool,
    pub points: usize,
    /// Why the stroke was not executed (trajectory or safety refusal), if it was not.
    pub refused: Option<String>,
    /// The rule that refused it (`hairloop_trajectory::Rule::name`), to count refusals by.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refused_by: Option<String>,
}

/// One finished iteration of one trial. Iteration `iterations` (the last) only measures the
/// final state: it plans and executes nothing.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    pub method: String,
    pub trial: u32,
    pub iteration: u32,
    /// The (method, trial) seed.
    pub seed: u64,
    /// Mean orientation difference over the current mask, radians (the paper's metric).
    pub score: f64,
    /// The same metric from the simulator's ground truth, when the world has one.
    pub gt_score: Option<f64>,
    /// The ground truth's angles over the perceived (eroded, aligned) masks: what the score
    /// would be with perfect orientation perception. `score − gt_view_score` is what
    /// orientation perception adds; `gt_view_score − gt_score` what the masks' view changes.
    #[serde(default)]
    pub gt_view_score: Option<f64>,
    /// The ground truth over both heads' hair regions (strand masks closed, fields filled):
    /// the style without the strands' pixel registration between two heads.
    #[serde(default)]
    pub gt_region_score: Option<f64>,
    /// The world's current and target hair masks: the share of their union where only one
    /// has hair (1 − IoU), what the orientation metric cannot see.
    #[serde(default)]
    pub gt_hair_mismatch: Option<f64>,
    /// Mean error of the perceived current orientation against the truth over the scored
    /// pixels, degrees.
    #[serde(default)]
    pub orientation_error_deg: Option<f64>,
    /// The same of the axis alone (root → tip flips not counted).
    #[serde(default)]
    pub orientation_axis_error_deg: Option<f64>,
    /// Whether the directed (2π) distance was used.
    pub directed: bool,
    pub mask_px: u64,
    pub mismatched_px: u64,
    pub regions: u32,
    pub candidates: u32,
    pub strokes_planned: u32,
    pub strokes_executed: u32,
    pub strokes_refused: u32,
    pub fallbacks: u32,
    pub strokes: Vec<StrokeRecord>,
    pub timing: Timing,
}

impl IterationRecord {
    /// Equal apart from timing: what must hold between a resumed and an uninterrupted run.
    pub fn same_result(&self, other: &IterationRecord) -> bool {
        let mut a = self.clone();
        a.timing = other.timing.clone();
        a == *other
    }
}
