//! The rules of the score (docs/design.md §2): which pixels are scored, how few are too few,
//! and the ground-truth scores beside the perceived one.

use crate::perceive::Perceived;
use crate::PerceptionConfig;
use hairloop_api::{DifferenceMap, Mask, Observation, StageError};

/// The current-mask pixels a difference is scored at. Where the target has hair but the
/// erosion took its orientation away (a band along the target's outline, about half the
/// erosion element wide) the target is neither known nor absent: counting those pixels as
/// "target has no hair" (the mismatch rule) put some 7 % of every score at π/2 and drew
/// planning regions along the outline where both images have hair.
pub(crate) fn scored_region(current: &Mask, target_hair: &Mask, target_eroded: &Mask) -> Mask {
    let (mut scored, hair, eroded) = (current.clone(), target_hair.data(), target_eroded.data());
    for (i, s) in scored.data_mut().iter_mut().enumerate() {
        *s &= eroded[i] || !hair[i];
    }
    scored
}

/// A score must be a mean over enough pixels to mean something: fewer than
/// `min_scored_fraction` of the image is an error naming the likely cause, never a score.
pub(crate) fn check_scored(
    difference: &DifferenceMap,
    current_hair: &Mask,
    current_mask: &Mask,
    target_hair: &Mask,
    target_mask: &Mask,
    cfg: &PerceptionConfig,
) -> Result<(), StageError> {
    let (w, h) = (current_mask.width(), current_mask.height());
    let least = (cfg.min_scored_fraction * (w * h) as f64).ceil().max(1.0) as usize;
    let scored = difference
        .values
        .data()
        .iter()
        .filter(|v| !v.is_nan())
        .count();
    let target_px = target_mask.count();
    if scored >= least && target_px >= least {
        return Ok(());
    }
    let e = cfg.erosion;
    if target_px >= least && current_mask.count() >= least {
        // both have hair; they barely meet (a failed alignment, or `mismatch = "ignore"`)
        return Err(StageError::input(format!(
            "nothing to score: {scored} px would be scored, fewer than \
             perception.min_scored_fraction = {} of the {w}×{h} image ({least} px): the current \
             hair ({} px after the {e}×{e} erosion) and the aligned target's ({target_px} px) \
             hardly overlap — is the alignment right?",
            cfg.min_scored_fraction,
            current_mask.count()
        )));
    }
    let hair = |what: &str, raw: usize, eroded: usize| {
        let cause = if raw < least {
            "no hair was found"
        } else {
            "the erosion removed nearly all of it — the image is too small for the erosion, or \
             the mask is sparse (gaps between strands; a closing of the segmentation, e.g. \
             `[segmenter] close = 9`, fills them)"
        };
        format!(
            "{what} hair mask has {eroded} px after the {e}×{e} erosion ({raw} before): {cause}"
        )
    };
    let why = if target_px < least {
        hair("the aligned target's", target_hair.count(), target_px)
    } else {
        hair("the current", current_hair.count(), current_mask.count())
    };
    Err(StageError::input(format!(
        "nothing to score: {scored} px would be scored, fewer than perception.min_scored_fraction \
         = {} of the {w}×{h} image ({least} px); {why}",
        cfg.min_scored_fraction
    )))
}

/// Reach of the filling that gives the gaps between strands inside a perceived mask (no true
/// orientation: the renderer's truth has angle 0 there) their neighbours' orientation, pixels.
/// The `sim` segmenter's closing by 9 px leaves gaps up to 8 px wide, within 3 sigma.
pub const GAP_FILL_SIGMA: f64 = 3.0;

/// The remaining difference by the simulator's ground truth, compared the way perception
/// compares (undirected unless perception was directed), twice: over the world's own hair
/// masks (no alignment, no perception: `gt_score`) and over the masks perception used
/// (`seen`: the score perfect orientation perception would give, `gt_view_score`). The
/// perceived masks include gaps between strands (10–22 % of the scored pixels on the renders)
/// where the truth has no orientation; a perfect extractor reports the surrounding strands'
/// direction there, so the truth is [`filled`](hairloop_api::OrientationField::filled) over
/// each mask first. The world's target truth is in the current camera frame, as the aligned
/// target is. `None`s without ground truth.
pub fn ground_truth_scores(
    current: &Observation,
    seen: &Perceived,
    cfg: &PerceptionConfig,
) -> (Option<f64>, Option<f64>) {
    let Some(gt) = current.ground_truth.as_ref() else {
        return (None, None);
    };
    let Some(target) = gt.target.as_ref() else {
        return (None, None);
    };
    let (a, b) = if seen.difference.directed {
        (gt.orientation.clone(), target.orientation.clone())
    } else {
        (gt.orientation.undirected(), target.orientation.undirected())
    };
    let raw = DifferenceMap::compute(&a, &gt.hair_mask, &b, &target.hair_mask, cfg.mismatch);
    let in_view = (a.angle.same_size(&seen.current_mask) && b.angle.same_size(&seen.target_mask))
        .then(|| {
            let a = a.filled(&seen.current_mask, GAP_FILL_SIGMA);
            let b = b.filled(&seen.target_mask, GAP_FILL_SIGMA);
            DifferenceMap::compute(&a, &seen.scored_mask, &b, &seen.target_mask, cfg.mismatch).score
        });
    (Some(raw.score), in_view)
}
