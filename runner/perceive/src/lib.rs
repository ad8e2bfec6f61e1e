//! `hairloop-perceive`: the perception step of the closed loop (paper §III-B): align the target
//! to the current face, segment and erode both hair masks, extract both orientation maps, and
//! score their difference — the paper's metric, with the rules of docs/design.md §2
//! (`scoring.rs`). The segmenter, aligner and orientation extractor are plugins; everything
//! else here is the same for every method.

mod perceive;
mod scoring;

pub use perceive::{perceive, Perceived, PerceptionStages, Target};
pub use scoring::{ground_truth_scores, gt_score, TruthScores, GAP_FILL_SIGMA, REGION_CLOSE};

use hairloop_api::options::{odd, within};
use hairloop_api::MismatchRule;

hairloop_api::options! {
    /// The experiment file's `[perception]` table: the runner's own perception steps.
    pub struct PerceptionConfig {
        /// side of the square structuring element eroding both hair masks (paper eq. 2); 1 = none
        erosion: u32 = 15, odd(1, 255);
        /// current-hair pixels where the aligned target has no hair: `"max"` scores them the maximum distance (π/2 undirected, π directed), `"ignore"` leaves them out of the mean. Pixels where the target has hair but the erosion removed it are never scored: the target is neither known nor absent there
        mismatch: MismatchRule = MismatchRule::default();
        /// `true`: both orientation maps come from the world's ground truth (undirected; `truth_directed` keeps the direction; world `sim` only) instead of the orientation extractor — perfect orientation perception, to tell the planner's share of a result from the extractor's; masks and alignment stay as perceived, gaps between strands inside them take the neighbouring strands' orientation, so the score then equals `gt_view_score`
        truth_orientation: bool = false;
        /// `true`: perfect orientation perception as `truth_orientation` gives it, with the truth's root → tip direction kept (differences in [0, π], the scale of a directed extractor such as strand_net, where `truth_orientation` alone folds it to an axis: [0, π/2], the Gabor bank's)
        truth_directed: bool = false;
        /// `true`: the orientation extractor's field keeps its axes and takes the world's true root → tip sign (world `sim` and a directed extractor such as `onnx` only): how much of perception's error is the sign alone. Both maps, the current and the aligned target; gaps between strands go by their neighbours' truth
        truth_sign: bool = false;
        /// fewest pixels, as a fraction of the image, a score may be the mean over: an iteration whose scored region is smaller (an image too small for the erosion, no hair found in it or in the target) stops the run with an error naming the cause; nothing is ever scored 0 for want of pixels
        min_scored_fraction: f64 = 0.01, within(0.0, 1.0);
    }
}
