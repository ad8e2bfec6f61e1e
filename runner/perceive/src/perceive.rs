//! Perception (paper §III-B): align the target to the current face, segment and erode both
//! masks, extract both orientation maps, and compare them.

use crate::scoring::{check_scored, scored_region, GAP_FILL_SIGMA};
use crate::PerceptionConfig;
use hairloop_api::orientation::wrap;
use hairloop_api::{
    angular_distance, Aligner, CurrentAndTarget, DifferenceMap, GroundTruth, HairView, Mask,
    Observation, OrientationExtractor, OrientationField, RgbImage, RootHint, Segmenter, Similarity,
    StageError, TargetTruth,
};

/// The three swappable perception stages of one method.
pub struct PerceptionStages {
    pub segmenter: Box<dyn Segmenter>,
    pub aligner: Box<dyn Aligner>,
    pub orientation: Box<dyn OrientationExtractor>,
}

/// What perception found in one iteration.
pub struct Perceived {
    /// Eroded hair mask of the current image (M'_current).
    pub current_mask: Mask,
    /// The pixels of `current_mask` the difference map scores: all but those where the
    /// target has hair whose orientation the erosion removed (see `scored_region`).
    pub scored_mask: Mask,
    pub current_field: OrientationField,
    /// The target warped onto the current face (I_aligned) and its eroded mask.
    pub aligned_rgb: RgbImage,
    pub target_mask: Mask,
    pub target_field: OrientationField,
    /// Where the target's strands have their roots, in the current frame (the target's own
    /// hint carried through the alignment).
    pub target_root_hint: RootHint,
    pub difference: DifferenceMap,
    pub alignment: Similarity,
}

impl Perceived {
    /// The current hair, with the root hint of the world it was captured from, and the
    /// aligned target, as planning and strand selection see them.
    pub fn hair<'a>(&'a self, current_root_hint: &'a RootHint) -> CurrentAndTarget<'a> {
        CurrentAndTarget {
            current: HairView::new(&self.current_field, &self.current_mask, current_root_hint),
            target: HairView::new(
                &self.target_field,
                &self.target_mask,
                &self.target_root_hint,
            ),
            difference: &self.difference,
        }
    }
}

/// The target and the work on it that does not change while the face stays put.
pub struct Target {
    pub observation: Observation,
    /// Segmentation of the target in its own frame (before warping and erosion).
    raw_mask: Mask,
    /// The last alignment and what it produced, reused while the alignment is unchanged.
    cached: Option<Aligned>,
}

impl Target {
    pub fn new(
        observation: Observation,
        segmenter: &mut dyn Segmenter,
    ) -> Result<Target, StageError> {
        let raw_mask = segmenter.segment(&observation)?;
        check_size("segmenter (target)", &raw_mask, &observation.rgb)?;
        Ok(Target {
            observation,
            raw_mask,
            cached: None,
        })
    }
}

/// The target carried into the current frame by one alignment.
#[derive(Clone)]
struct Aligned {
    alignment: Similarity,
    rgb: RgbImage,
    /// Eroded.
    mask: Mask,
    /// Not eroded: where the aligned target has hair at all.
    hair: Mask,
    field: OrientationField,
    root_hint: RootHint,
}

fn check_size<T, U>(
    what: &str,
    got: &hairloop_api::Grid<T>,
    want: &hairloop_api::Grid<U>,
) -> Result<(), StageError> {
    if got.same_size(want) {
        Ok(())
    } else {
        // the stage would answer the same again: not worth resuming
        Err(StageError::input(format!(
            "{what} returned a {}×{} result for a {}×{} image",
            got.width(),
            got.height(),
            want.width(),
            want.height()
        )))
    }
}

/// Runs perception on the current observation against the target.
pub fn perceive(
    current: &Observation,
    target: &mut Target,
    stages: &mut PerceptionStages,
    cfg: &PerceptionConfig,
) -> Result<Perceived, StageError> {
    let (w, h) = (current.rgb.width(), current.rgb.height());
    let current_hair = stages.segmenter.segment(current)?;
    check_size("segmenter", &current_hair, &current.rgb)?;
    let current_mask = current_hair.erode(cfg.erosion as usize);
    let (current_field, truth_target_field) = if cfg.truth_orientation || cfg.truth_directed {
        let (current_field, target_field) = truth_fields(current, cfg.truth_directed)?;
        (current_field, Some(target_field))
    } else {
        let mut field = stages.orientation.extract(&current.rgb, &current_mask)?;
        check_size("orientation extractor", &field.angle, &current.rgb)?;
        check_size("orientation extractor", &field.confidence, &current.rgb)?;
        if cfg.truth_sign {
            let (truth, _) = world_truth(current, "truth_sign")?;
            take_true_signs(&mut field, &truth.orientation, &current_mask)?;
        }
        (field, None)
    };

    let alignment = stages.aligner.align(&target.observation, current)?;
    let reuse = matches!(&target.cached, Some(c) if c.alignment == alignment && c.rgb.width() == w && c.rgb.height() == h);
    if !reuse {
        let aligned_rgb = target
            .observation
            .rgb
            .warp(&alignment, w, h, [0, 0, 0], |img, x, y| {
                img.bilinear_rgb(x, y)
            });
        let aligned_hair = target.raw_mask.warp(&alignment, w, h, false, |m, x, y| {
            m.at(hairloop_api::Vec2::new(x, y)).copied()
        });
        let aligned_mask = aligned_hair.erode(cfg.erosion as usize);
        let mut field = stages.orientation.extract(&aligned_rgb, &aligned_mask)?;
        check_size("orientation extractor (target)", &field.angle, &aligned_rgb)?;
        if cfg.truth_sign {
            // the world's target truth is already in the current frame
            let (_, truth) = world_truth(current, "truth_sign")?;
            take_true_signs(&mut field, &truth.orientation, &aligned_mask)?;
        }
        let root_hint = aligned_root_hint(&target.observation.root_hint, &alignment, w, h);
        target.cached = Some(Aligned {
            alignment,
            rgb: aligned_rgb,
            mask: aligned_mask,
            hair: aligned_hair,
            field,
            root_hint,
        });
    }
    let mut aligned = target.cached.clone().expect("filled above");
    let current_field = match truth_target_field {
        Some(field) => {
            // the world's target truth is already in the current frame; the gaps between
            // strands get their neighbours' orientation, as gt_view_score's truth does
            aligned.field = field.filled(&aligned.mask, GAP_FILL_SIGMA);
            current_field.filled(&current_mask, GAP_FILL_SIGMA)
        }
        None => current_field,
    };
    let scored_mask = scored_region(&current_mask, &aligned.hair, &aligned.mask);
    let difference = DifferenceMap::compute(
        &current_field,
        &scored_mask,
        &aligned.field,
        &aligned.mask,
        cfg.mismatch,
    );
    check_scored(
        &difference,
        &current_hair,
        &current_mask,
        &aligned.hair,
        &aligned.mask,
        cfg,
    )?;
    Ok(Perceived {
        current_mask,
        scored_mask,
        current_field,
        aligned_rgb: aligned.rgb,
        target_mask: aligned.mask,
        target_field: aligned.field,
        target_root_hint: aligned.root_hint,
        difference,
        alignment,
    })
}

/// The world's true orientation of the current hair and of the target style in the current
/// frame (`perception.truth_orientation`): undirected, as the Gabor bank's field is, unless
/// `directed` (`perception.truth_directed`), as a strand map is.
fn truth_fields(
    current: &Observation,
    directed: bool,
) -> Result<(OrientationField, OrientationField), StageError> {
    let key = if directed {
        "truth_directed"
    } else {
        "truth_orientation"
    };
    let (gt, target) = world_truth(current, key)?;
    Ok(if directed {
        (gt.orientation.clone(), target.orientation.clone())
    } else {
        (gt.orientation.undirected(), target.orientation.undirected())
    })
}

/// The world's ground truth of the current hair and of the target in the current frame, which
/// the option `perception.{key}` needs.
fn world_truth<'a>(
    current: &'a Observation,
    key: &str,
) -> Result<(&'a GroundTruth, &'a TargetTruth), StageError> {
    let refused = |what: &str| {
        StageError::input(format!(
            "perception.{key}: the world gives no {what} (world `sim` does)"
        ))
    };
    let gt = current
        .ground_truth
        .as_ref()
        .ok_or_else(|| refused("ground truth"))?;
    let target = gt
        .target
        .as_ref()
        .ok_or_else(|| refused("target ground truth"))?;
    Ok((gt, target))
}

/// `perception.truth_sign`: `field` keeps its axes and takes the true root → tip sign on
/// `mask` — a direction more than π/2 from the truth's turns by π — so that a run tells how
/// much of perception's error is the sign alone. Pixels where the truth has no orientation
/// (gaps between strands) go by their neighbours' truth, as `gt_view_score`'s do.
fn take_true_signs(
    field: &mut OrientationField,
    truth: &OrientationField,
    mask: &Mask,
) -> Result<(), StageError> {
    if !field.directed {
        return Err(StageError::input(
            "perception.truth_sign: the orientation extractor gives an undirected field (an \
             axis has no root → tip sign to correct); use a directed one such as `onnx`",
        ));
    }
    let truth = truth.filled(mask, GAP_FILL_SIGMA);
    let half_turn = std::f32::consts::PI;
    for i in 0..mask.len() {
        // NaN confidence counts as none
        let known = truth.confidence.data()[i] > 0.0;
        let angle = field.angle.data()[i];
        if mask.data()[i]
            && known
            && angular_distance(angle, truth.angle.data()[i], true) > half_turn / 2.0
        {
            field.angle.data_mut()[i] = wrap(angle + half_turn, 2.0 * half_turn);
        }
    }
    Ok(())
}

/// `hint` (in the target's frame) carried into the current frame by `alignment`: a root map is
/// warped (nearest value: values of neighbouring strands must not blend), a point moved; "up"
/// stays up (alignments are close to upright).
fn aligned_root_hint(hint: &RootHint, alignment: &Similarity, w: usize, h: usize) -> RootHint {
    match hint {
        RootHint::Up => RootHint::Up,
        RootHint::Toward(c) => {
            let p = alignment.transform_point(&hairloop_api::nalgebra::Point2::from(*c));
            RootHint::Toward(p.coords)
        }
        RootHint::Map(map) => RootHint::Map(map.warp(alignment, w, h, f32::NAN, |m, x, y| {
            m.at(hairloop_api::Vec2::new(x, y)).copied()
        })),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{nalgebra, Grid, Vec2};

    #[test]
    fn the_targets_root_hint_follows_the_alignment() {
        let shift = Similarity::new(nalgebra::Vector2::new(3.0, 1.0), 0.0, 1.0);
        // a root map with one known value moves with the target image; nothing is blended
        let map = Grid::from_fn(8, 8, |x, y| if (x, y) == (2, 3) { 5.0 } else { 1.0 });
        let RootHint::Map(moved) = aligned_root_hint(&RootHint::Map(map), &shift, 8, 8) else {
            panic!("a map stays a map");
        };
        assert_eq!(moved[(5, 4)], 5.0);
        assert_eq!(moved[(4, 3)], 1.0);
        assert!(moved[(0, 0)].is_nan(), "outside the target image: unknown");
        assert!(moved
            .data()
            .iter()
            .all(|v| v.is_nan() || *v == 1.0 || *v == 5.0));
        // a point moves; up stays up
        let RootHint::Toward(c) =
            aligned_root_hint(&RootHint::Toward(Vec2::new(1.0, 2.0)), &shift, 8, 8)
        else {
            panic!("a point stays a point");
        };
        assert_eq!(c, Vec2::new(4.0, 3.0));
        assert!(matches!(
            aligned_root_hint(&RootHint::Up, &shift, 8, 8),
            RootHint::Up
        ));
    }

    /// A first capture of world `sim` with its default options, seed 1.
    fn sim_capture() -> Observation {
        let options =
            <hairloop_sim::WorldOptions as hairloop_api::Options>::parse(&toml::Table::new())
                .unwrap();
        let mut world = hairloop_sim::SimWorld::new(options, 1).unwrap();
        hairloop_api::World::capture(&mut world).unwrap()
    }

    #[test]
    fn truth_orientation_needs_the_worlds_ground_truth() {
        let mut obs = sim_capture();
        let (current, target) = truth_fields(&obs, false).unwrap();
        assert!(!current.directed && !target.directed);
        assert!(current.angle.same_size(&obs.rgb));
        // directed: the world's root -> tip angles themselves; undirected: their axes
        let (directed, _) = truth_fields(&obs, true).unwrap();
        let truth = &obs.ground_truth.as_ref().unwrap().orientation;
        assert!(directed.directed);
        assert_eq!(directed.angle.data(), truth.angle.data());
        assert_eq!(current.angle.data(), truth.undirected().angle.data());
        assert!(truth.angle.data().iter().any(|&a| a > std::f32::consts::PI));
        obs.ground_truth.as_mut().unwrap().target = None;
        let message = |e: StageError| e.to_string();
        let e = message(truth_fields(&obs, false).unwrap_err());
        assert!(e.contains("perception.truth_orientation") && e.contains("target ground truth"));
        let e = message(truth_fields(&obs, true).unwrap_err());
        assert!(e.contains("perception.truth_directed"), "{e}");
        obs.ground_truth = None;
        let e = message(truth_fields(&obs, false).unwrap_err());
        assert!(
            e.contains("perception.truth_orientation") && e.contains("no ground truth"),
            "{e}"
        );
    }

    /// Hands out fixed masks in order: the target's (segmented first), then the current's.
    struct GivenMasks(Vec<Mask>);

    impl Segmenter for GivenMasks {
        fn segment(&mut self, _: &Observation) -> Result<Mask, StageError> {
            Ok(self.0.remove(0))
        }
    }

    /// The same orientation everywhere, so only the masks decide the score.
    struct Uniform {
        angle: f32,
        directed: bool,
    }

    const AXIS: Uniform = Uniform {
        angle: 0.5,
        directed: false,
    };

    impl OrientationExtractor for Uniform {
        fn extract(&mut self, rgb: &RgbImage, _: &Mask) -> Result<OrientationField, StageError> {
            Ok(OrientationField {
                angle: Grid::new(rgb.width(), rgb.height(), self.angle),
                confidence: Grid::new(rgb.width(), rgb.height(), 1.0),
                directed: self.directed,
            })
        }
    }

    #[test]
    fn truth_sign_turns_the_extractors_directions_the_truths_way() {
        let obs = sim_capture();
        let gt = obs.ground_truth.clone().unwrap();
        let target_truth = gt.target.clone().unwrap();
        let cfg = PerceptionConfig {
            erosion: 1,
            truth_sign: true,
            ..PerceptionConfig::default()
        };
        let perceived = |directed: bool| {
            let mut stages = PerceptionStages {
                segmenter: Box::new(GivenMasks(vec![
                    target_truth.hair_mask.clone(),
                    gt.hair_mask.clone(),
                ])),
                aligner: Box::new(hairloop_align::IdentityAligner),
                // right and a little down, or its reverse
                orientation: Box::new(Uniform {
                    angle: 0.3,
                    directed,
                }),
            };
            let mut target = Target::new(obs.clone(), stages.segmenter.as_mut()).unwrap();
            perceive(&obs, &mut target, &mut stages, &cfg)
        };
        let seen = perceived(true).unwrap();
        let pi = std::f32::consts::PI;
        for (field, truth, mask) in [
            (&seen.current_field, &gt.orientation, &seen.current_mask),
            (
                &seen.target_field,
                &target_truth.orientation,
                &seen.target_mask,
            ),
        ] {
            let truth = truth.filled(mask, GAP_FILL_SIGMA);
            let (mut kept, mut turned) = (0, 0);
            for i in 0..mask.len() {
                let a = field.angle.data()[i];
                // NaN confidence counts as none
                let known = truth.confidence.data()[i] > 0.0;
                if !mask.data()[i] || !known {
                    assert_eq!(a, 0.3, "no truth to go by: as extracted");
                    continue;
                }
                // the axis stays the extractor's; the direction is the truth's side of it
                assert!(a == 0.3 || (a - (0.3 + pi)).abs() < 1e-6, "{a}");
                assert!(angular_distance(a, truth.angle.data()[i], true) <= pi / 2.0);
                if a == 0.3 {
                    kept += 1;
                } else {
                    turned += 1;
                }
            }
            assert!(kept > 1000 && turned > 1000, "{kept} kept, {turned} turned");
        }
        // an axis has no sign to correct
        let e = perceived(false).err().unwrap().to_string();
        assert!(
            e.contains("perception.truth_sign") && e.contains("undirected"),
            "{e}"
        );
    }

    #[test]
    fn target_hair_whose_orientation_was_eroded_is_not_scored_as_missing() {
        let obs = sim_capture();
        let (w, h) = (obs.rgb.width(), obs.rgb.height());
        let rows = |top: usize, bottom: usize| {
            Grid::from_fn(w, h, |x, y| {
                (100..200).contains(&x) && (top..bottom).contains(&y)
            })
        };
        // the current hair reaches 6 rows further down than the target's
        let (target_hair, current_hair) = (rows(100, 194), rows(100, 200));
        let mut stages = PerceptionStages {
            segmenter: Box::new(GivenMasks(vec![target_hair, current_hair])),
            aligner: Box::new(hairloop_align::IdentityAligner),
            orientation: Box::new(AXIS),
        };
        let mut target = Target::new(obs.clone(), stages.segmenter.as_mut()).unwrap();
        let cfg = PerceptionConfig {
            erosion: 9,
            ..PerceptionConfig::default()
        };
        let seen = perceive(&obs, &mut target, &mut stages, &cfg).unwrap();
        // eroded by 4 px: current rows 104..196, target rows 104..190 with hair to row 194
        let scored_rows: Vec<usize> = (0..h).filter(|&y| seen.scored_mask[(150, y)]).collect();
        let expected: Vec<usize> = (104..190).chain(194..196).collect();
        assert_eq!(scored_rows, expected);
        for y in 190..194 {
            assert!(seen.current_mask[(150, y)], "row {y} is current hair");
            assert!(seen.difference.values[(150, y)].is_nan(), "row {y}");
        }
        // only the two rows past the target's hair count as missing target hair
        let columns = 92;
        assert_eq!(seen.difference.mismatched, 2 * columns);
        let expected_score = 2.0 / (86.0 + 2.0) * std::f64::consts::FRAC_PI_2;
        assert!(
            (seen.difference.score - expected_score).abs() < 1e-6,
            "{} vs {expected_score}",
            seen.difference.score
        );
    }
}
