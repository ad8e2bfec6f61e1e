//! The rules of the score (docs/design.md §2): which pixels are scored, how few are too few,
//! and the ground-truth scores beside the perceived one.

use crate::perceive::Perceived;
use crate::PerceptionConfig;
use hairloop_api::{
    morphology, DifferenceMap, GroundTruth, Mask, Observation, OrientationField, StageError,
    TargetTruth,
};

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
    // enough pixels may be scored, all of them current hair where the target has none: the
    // shortfall to say is then the target's
    let short = if scored >= least {
        format!(
            "the aligned target has {target_px} px of hair to score against, fewer than \
             perception.min_scored_fraction = {} of the {w}×{h} image ({least} px)",
            cfg.min_scored_fraction
        )
    } else {
        format!(
            "{scored} px would be scored, fewer than perception.min_scored_fraction = {} of the \
             {w}×{h} image ({least} px)",
            cfg.min_scored_fraction
        )
    };
    Err(StageError::input(format!(
        "nothing to score: {short}; {why}"
    )))
}

/// Reach of the filling that gives the gaps between strands inside a perceived mask (no true
/// orientation: the renderer's truth has angle 0 there) their neighbours' orientation, pixels.
/// The `sim` segmenter's closing by 9 px leaves gaps up to 8 px wide, within 3 sigma.
pub const GAP_FILL_SIGMA: f64 = 3.0;

/// The closing (a square, px) that turns the world's strand masks into hair regions for
/// `gt_region_score`: the renders' gaps between strands are up to 8 px wide, as the `sim`
/// segmenter's `close = 9` of the experiments assumes.
pub const REGION_CLOSE: usize = 9;

/// What the simulator's ground truth says about one iteration, beside the perceived score.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TruthScores {
    /// The remaining difference over the world's own hair masks (no alignment, no perception).
    pub gt_score: Option<f64>,
    /// The same over the world's hair *regions*: both strand masks closed by
    /// [`REGION_CLOSE`] (the gaps between strands filled, as a region segmenter — the paper's
    /// — sees hair) and the true fields filled there. Against another head, `gt_score` counts
    /// every current strand pixel that falls between the other head's strands as the mismatch
    /// maximum (most of its floor); this one counts the mismatch maximum only where the other
    /// head's hair region is not: the style, not the strands' registration.
    pub gt_region_score: Option<f64>,
    /// The difference over the masks perception used: the score perfect orientation
    /// perception would give.
    pub gt_view_score: Option<f64>,
    /// The share of the two heads' hair (the union of the world's current and target hair
    /// masks, in the current frame) where only one of them has hair: 1 − IoU. Hair left where
    /// the target has none, or missing where it has some — what the eroded, orientation-only
    /// metric cannot see.
    pub hair_mismatch: Option<f64>,
    /// Mean angular error of the perceived current orientation field against the truth over
    /// the scored pixels, degrees, on the scale perception compared on: why the perceived
    /// score leaves `gt_view_score`.
    pub orientation_error_deg: Option<f64>,
    /// The same error of the axis alone (undirected): for a directed field, what is left when
    /// root → tip flips are not counted.
    pub axis_error_deg: Option<f64>,
}

/// The remaining difference by the simulator's ground truth, compared the way perception
/// compares (undirected unless perception was directed), twice: over the world's own hair
/// masks (`gt_score`) and over the masks perception used (`seen`: `gt_view_score`); and the
/// hair masks' mismatch and the perceived field's error. The perceived masks include gaps
/// between strands (10–22 % of the scored pixels on the renders) where the truth has no
/// orientation; a perfect extractor reports the surrounding strands' direction there, so the
/// truth is [`filled`](hairloop_api::OrientationField::filled) over each mask first. The world's
/// target truth is in the current camera frame, as the aligned target is. All `None` without
/// ground truth.
pub fn ground_truth_scores(
    current: &Observation,
    seen: &Perceived,
    cfg: &PerceptionConfig,
) -> TruthScores {
    let Some(gt) = current.ground_truth.as_ref() else {
        return TruthScores::default();
    };
    let Some(target) = gt.target.as_ref() else {
        return TruthScores::default();
    };
    let directed = seen.difference.directed;
    let (a, b) = compared_truth(gt, target, directed);
    // the truths on the compared scale, made once for every score below
    let mut scores = TruthScores {
        gt_score: Some(strand_score(gt, target, &a, &b, cfg)),
        gt_region_score: region_score(gt, target, &a, &b, cfg),
        hair_mismatch: hair_mismatch(&gt.hair_mask, &target.hair_mask),
        ..TruthScores::default()
    };
    if a.angle.same_size(&seen.current_mask) && b.angle.same_size(&seen.target_mask) {
        let a = a.filled(&seen.current_mask, GAP_FILL_SIGMA);
        let b = b.filled(&seen.target_mask, GAP_FILL_SIGMA);
        let view =
            DifferenceMap::compute(&a, &seen.scored_mask, &b, &seen.target_mask, cfg.mismatch);
        scores.gt_view_score = Some(view.score);
        let error = |directed| {
            seen.current_field
                .mean_error(&a, &seen.scored_mask, directed)
                .map(f64::to_degrees)
        };
        scores.orientation_error_deg = error(directed);
        scores.axis_error_deg = error(false);
    }
    scores
}

/// The ground-truth score of a frame's truth (e.g. one a world rehearsed), compared as
/// perception compares (`directed` as its difference map was): `gt_score` of
/// [`ground_truth_scores`]. `None` without the target's truth.
pub fn gt_score(truth: &GroundTruth, directed: bool, cfg: &PerceptionConfig) -> Option<f64> {
    let target = truth.target.as_ref()?;
    let (a, b) = compared_truth(truth, target, directed);
    Some(strand_score(truth, target, &a, &b, cfg))
}

/// The difference of the compared truths `a` (current) and `b` (target) over the world's own
/// strand masks.
fn strand_score(
    truth: &GroundTruth,
    target: &TargetTruth,
    a: &OrientationField,
    b: &OrientationField,
    cfg: &PerceptionConfig,
) -> f64 {
    DifferenceMap::compute(a, &truth.hair_mask, b, &target.hair_mask, cfg.mismatch).score
}

/// `gt_region_score` of [`ground_truth_scores`]: the difference of the compared truths `a` and
/// `b` over both strand masks closed into regions, the fields filled there (not eroded). `None`
/// without current hair.
fn region_score(
    truth: &GroundTruth,
    target: &TargetTruth,
    a: &OrientationField,
    b: &OrientationField,
    cfg: &PerceptionConfig,
) -> Option<f64> {
    let current = morphology::close(&truth.hair_mask, REGION_CLOSE);
    let wanted = morphology::close(&target.hair_mask, REGION_CLOSE);
    let (a, b) = (
        a.filled(&current, GAP_FILL_SIGMA),
        b.filled(&wanted, GAP_FILL_SIGMA),
    );
    // no pixel to score (no current hair) is no score, not a NaN in the tables
    Some(DifferenceMap::compute(&a, &current, &b, &wanted, cfg.mismatch).score)
        .filter(|s| s.is_finite())
}

/// Both truths' fields on the scale perception compared on.
fn compared_truth(
    gt: &GroundTruth,
    target: &TargetTruth,
    directed: bool,
) -> (OrientationField, OrientationField) {
    if directed {
        (gt.orientation.clone(), target.orientation.clone())
    } else {
        (gt.orientation.undirected(), target.orientation.undirected())
    }
}

/// 1 − IoU of two masks of one size; `None` when they differ in size or neither has a pixel.
fn hair_mismatch(current: &Mask, target: &Mask) -> Option<f64> {
    if !current.same_size(target) {
        return None;
    }
    let (mut both, mut either) = (0usize, 0usize);
    for (&c, &t) in current.data().iter().zip(target.data()) {
        both += (c && t) as usize;
        either += (c || t) as usize;
    }
    (either > 0).then(|| 1.0 - both as f64 / either as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_target_without_hair_is_the_shortfall_said_even_when_current_hair_is_scored() {
        // every current pixel scored as a mismatch (`mismatch = "max"`), the target empty
        let (w, h) = (10, 10);
        let difference = DifferenceMap {
            values: hairloop_api::Grid::new(w, h, std::f32::consts::FRAC_PI_2),
            score: std::f64::consts::FRAC_PI_2,
            directed: false,
            mismatched: w * h,
        };
        let (hair, none) = (Mask::new(w, h, true), Mask::new(w, h, false));
        let cfg = PerceptionConfig {
            min_scored_fraction: 0.0,
            ..Default::default()
        };
        let e = check_scored(&difference, &hair, &hair, &hair, &none, &cfg)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("the aligned target has 0 px of hair to score against")
                && !e.contains("would be scored"),
            "{e}"
        );
    }

    #[test]
    fn hair_mismatch_is_one_minus_the_masks_iou() {
        let mask = |cells: &[usize]| {
            let mut m = Mask::new(4, 1, false);
            for &i in cells {
                m.data_mut()[i] = true;
            }
            m
        };
        let (a, b) = (mask(&[0, 1, 2]), mask(&[1, 2, 3]));
        // both at 1, 2; either at 0–3
        assert_eq!(hair_mismatch(&a, &b), Some(0.5));
        assert_eq!(hair_mismatch(&a, &a), Some(0.0));
        assert_eq!(hair_mismatch(&mask(&[0]), &mask(&[3])), Some(1.0));
        assert_eq!(
            hair_mismatch(&mask(&[]), &mask(&[])),
            None,
            "no hair: no share"
        );
        assert_eq!(hair_mismatch(&a, &Mask::new(2, 2, false)), None);
    }

    /// Strands 2 px wide every 6 px over columns `columns`, offset by `phase` px, all at
    /// `angle`; orientation (confidence 1) on the strands only, as the world's truth.
    fn strands(
        columns: std::ops::Range<usize>,
        phase: usize,
        angle: f32,
    ) -> (Mask, OrientationField) {
        let (w, h) = (60, 40);
        let mask = Mask::from_fn(w, h, |x, y| {
            columns.contains(&x) && (5..35).contains(&y) && (x + 6 - phase) % 6 < 2
        });
        let field = OrientationField {
            angle: hairloop_api::Grid::from_fn(w, h, |x, y| if mask[(x, y)] { angle } else { 0.0 }),
            confidence: mask.map(|&m| m as u8 as f32),
            directed: true,
        };
        (mask, field)
    }

    /// `gt_region_score` of a truth, directed.
    fn gt_region_score(truth: &GroundTruth, cfg: &PerceptionConfig) -> Option<f64> {
        let target = truth.target.as_ref()?;
        let (a, b) = compared_truth(truth, target, true);
        region_score(truth, target, &a, &b, cfg)
    }

    fn truth(current: (Mask, OrientationField), target: (Mask, OrientationField)) -> GroundTruth {
        GroundTruth {
            hair_mask: current.0,
            orientation: current.1,
            target: Some(TargetTruth {
                hair_mask: target.0,
                orientation: target.1,
            }),
        }
    }

    #[test]
    fn the_region_score_sees_the_style_where_the_strand_score_sees_the_strands_registration() {
        let cfg = PerceptionConfig::default();
        let down = std::f32::consts::FRAC_PI_2;
        // the same style, the strands of the two heads between each other (the target's
        // region a little wider, so that all the current hair is inside it)
        let interleaved = truth(strands(12..48, 0, down), strands(8..52, 3, down));
        let strand_level = gt_score(&interleaved, true, &cfg).unwrap();
        let region = gt_region_score(&interleaved, &cfg).unwrap();
        assert!(
            (strand_level - std::f64::consts::PI).abs() < 1e-6,
            "every current strand pixel lies between the target's strands: {strand_level}"
        );
        assert!(region < 0.05, "one hair region, one direction: {region}");
        // another style over the same region: the region score sees it
        let across = truth(strands(12..48, 0, down), strands(8..52, 3, 0.0));
        let region = gt_region_score(&across, &cfg).unwrap();
        assert!((region - down as f64).abs() < 0.05, "{region}");
        // hair where the other head's region is not counts the maximum there
        let (mask, field) = strands(12..48, 0, down);
        let shorter = Mask::from_fn(mask.width(), mask.height(), |x, y| mask[(x, y)] && y < 20);
        let outside = truth((mask, field.clone()), (shorter, field));
        let region = gt_region_score(&outside, &cfg).unwrap();
        assert!(
            region > 1.0 && region < 2.2,
            "about half the hair has no target: {region}"
        );
    }
}
