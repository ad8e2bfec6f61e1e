//! What a selector may ask the pipeline about a candidate before choosing it: the stroke the
//! pipeline would comb for a selection, whether that stroke passes the trajectory's checks, and
//! — in a world that can rehearse (the simulator) — the ground truth it would leave.
//!
//! A selector that only returns strands (root-centric, random) never asks; one that chooses
//! among candidate strokes by their effect (predictive, oracle) scores exactly what will be
//! executed, since the pipeline builds the chosen selection's stroke with the same code.

use crate::options::StageError;
use crate::stage::Selection;
use crate::strand::Stroke;

/// What happens to a stroke after planning, asked before anything moves.
pub trait StrokeTrials {
    /// Lifted to comb poses and safety-checked as the executed stroke will be: `Err` is the
    /// reason it would be refused.
    fn check(&self, stroke: &Stroke) -> Result<(), String>;
    /// The ground-truth remaining difference (the run's `gt_score`) after `strokes`, executed in
    /// order on a copy of the world's true state (a refused stroke is skipped, as the loop
    /// skips it). The world itself never changes. `None` when the world cannot rehearse.
    fn rehearse(&self, strokes: &[Stroke]) -> Option<Result<f64, StageError>>;
}

/// Accepts every stroke and cannot rehearse: planning without a trajectory stage (tests, tools).
#[derive(Clone, Copy, Debug, Default)]
pub struct Unchecked;

impl StrokeTrials for Unchecked {
    fn check(&self, _: &Stroke) -> Result<(), String> {
        Ok(())
    }
    fn rehearse(&self, _: &[Stroke]) -> Option<Result<f64, StageError>> {
        None
    }
}

/// The pipeline's stroke tools for one planning step.
#[derive(Clone, Copy)]
pub struct StrokeLab<'a> {
    build: &'a dyn Fn(&Selection) -> Option<Stroke>,
    trials: &'a dyn StrokeTrials,
}

impl std::fmt::Debug for StrokeLab<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("StrokeLab")
    }
}

impl<'a> StrokeLab<'a> {
    pub fn new(
        build: &'a dyn Fn(&Selection) -> Option<Stroke>,
        trials: &'a dyn StrokeTrials,
    ) -> Self {
        StrokeLab { build, trials }
    }

    /// The stroke the pipeline combs for `selection` (comb-length lead-in, Bezier smoothing,
    /// the keep-out cut), or `None` when it would drop it (no length, too short).
    pub fn stroke(&self, selection: &Selection) -> Option<Stroke> {
        (self.build)(selection)
    }

    /// See [`StrokeTrials::check`].
    pub fn check(&self, stroke: &Stroke) -> Result<(), String> {
        self.trials.check(stroke)
    }

    /// See [`StrokeTrials::rehearse`].
    pub fn rehearse(&self, strokes: &[Stroke]) -> Option<Result<f64, StageError>> {
        self.trials.rehearse(strokes)
    }
}
