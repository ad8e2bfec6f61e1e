//! `hairloop-plan`: one planning step of the closed loop (paper §III-C, docs/design.md §1, §3).
//!
//! [`plan`] finds the significant-difference regions, traces current strands through them
//! (their roots are the `p_root` of the paper), asks the strand selector plugin for target
//! paths, and turns each path into a comb [`Stroke`] (comb-length root shift, Bezier
//! smoothing, even resampling). [`draw_overlay`] draws what it did.

mod config;
mod overlay;
mod regions;
pub mod stroke;

pub use config::PlanningConfig;
pub use overlay::draw_overlay;
pub use regions::{significant_regions, Region};

use hairloop_api::{
    derive_seed, CurrentAndTarget, CurrentStrand, HairView, Landmarks, Mask, Selection,
    SelectionInput, StageError, Strand, StrandSelector, Stroke, StrokeLab, StrokeOrigin,
    StrokeTrials, Unchecked, Vec2,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What one planning step works on, all in the current camera frame.
#[derive(Clone, Copy, Debug)]
pub struct PlanInput<'a> {
    /// The current hair and the aligned target. Strands are traced within the masks (and the
    /// comb's lead-in kept on them): the eroded masks M' of the paper, or the masks before
    /// erosion for longer strands whose roots lie nearer the scalp.
    pub hair: CurrentAndTarget<'a>,
    /// This iteration's seed.
    pub seed: u64,
}

/// The result of one planning step.
#[derive(Clone, Debug, Default)]
pub struct Plan {
    /// Significant regions, most significant first.
    pub regions: Vec<Region>,
    /// Current strands traced through them (root first), region by region.
    pub candidates: Vec<CurrentStrand>,
    /// What the selector chose and the planner tried, in order: one per stroke, plus those
    /// whose stroke was dropped.
    pub selections: Vec<Selection>,
    /// The comb strokes, in execution order, each with its [`StrokeOrigin`].
    pub strokes: Vec<Stroke>,
    /// Selections that gave no stroke: a path without length, or a stroke shorter than
    /// `min_stroke_length_px` (after any cut at the keep-out zone).
    pub dropped: usize,
}

impl Plan {
    /// How many selections fell back (no DBSCAN cluster: nearest target strand).
    pub fn fallbacks(&self) -> usize {
        self.selections.iter().filter(|s| s.fallback).count()
    }
}

/// One planning step. No significant region means nothing to comb: an empty plan, and the
/// selector is not asked. Errors: bad `cfg` values (`StageError::Options`), grids of different
/// sizes (`StageError::Input`), the selector's own errors, or a selection with non-finite points.
pub fn plan(
    input: &PlanInput<'_>,
    selector: &mut dyn StrandSelector,
    cfg: &PlanningConfig,
) -> Result<Plan, StageError> {
    plan_avoiding(input, None, selector, cfg)
}

/// [`plan`] with a keep-out zone: pixels the comb must not enter (e.g. [`face_keep_out`]).
/// A stroke is cut where it first would enter it, its lead-in stops short of it, and a stroke
/// left shorter than `min_stroke_length_px` is dropped (counted in [`Plan::dropped`]).
pub fn plan_avoiding(
    input: &PlanInput<'_>,
    keep_out: Option<&Mask>,
    selector: &mut dyn StrandSelector,
    cfg: &PlanningConfig,
) -> Result<Plan, StageError> {
    plan_with(input, keep_out, &Unchecked, selector, cfg)
}

/// [`plan_avoiding`], the selector able to ask `trials` about candidate strokes (the
/// trajectory's checks, a rehearsal in the world) through [`SelectionInput::lab`].
pub fn plan_with(
    input: &PlanInput<'_>,
    keep_out: Option<&Mask>,
    trials: &dyn StrokeTrials,
    selector: &mut dyn StrandSelector,
    cfg: &PlanningConfig,
) -> Result<Plan, StageError> {
    hairloop_api::Options::validate(cfg)?;
    check_sizes(input, keep_out)?;
    let hair = &input.hair;
    let regions = significant_regions(
        hair.difference,
        cfg.threshold,
        cfg.min_region_area,
        cfg.max_regions,
    );
    if regions.is_empty() {
        return Ok(Plan::default());
    }
    // a noisy per-pixel field ends traces within a few steps (low confidence, sharp turns);
    // averaged fields let strands run to their roots
    let smoothed = (cfg.trace_smoothing > 0.0).then(|| {
        let smooth = |side: &HairView<'_>| side.field.smoothed(side.mask, cfg.trace_smoothing);
        (smooth(&hair.current), smooth(&hair.target))
    });
    let traced = match &smoothed {
        Some((current, target)) => hair.with_fields(current, target),
        None => *hair,
    };
    let candidates = trace_candidates(&traced, input.seed, &regions, cfg);
    let values = &hair.difference.values;
    let mut region_mask = Mask::new(values.width(), values.height(), false);
    for i in regions.iter().flat_map(|r| &r.pixels) {
        region_mask.data_mut()[*i] = true;
    }
    let builder = StrokeBuilder {
        hair,
        keep_out,
        cfg,
    };
    let build = |s: &Selection| builder.stroke(s).ok();
    // the selector is asked for the strokes first, and for the spares only when a stroke is
    // dropped: most iterations need none and a root-centric selection costs milliseconds.
    // Selectors answer a larger count with the same first selections, so the second answer
    // continues the first.
    let mut selection_input = SelectionInput {
        hair: traced,
        regions: &region_mask,
        candidates: &candidates,
        count: cfg.strokes_per_iteration,
        seed: derive_seed(input.seed, "plan/select"),
        trace: &cfg.trace,
        lab: Some(StrokeLab::new(&build, trials)),
    };
    let mut selections = selector.select(&selection_input)?;
    let mut strokes = Vec::with_capacity(cfg.strokes_per_iteration);
    let mut dropped = 0;
    let mut tried = 0;
    let mut asked_for_spares = false;
    while strokes.len() < cfg.strokes_per_iteration {
        if tried == selections.len() {
            if asked_for_spares || cfg.spare_selections == 0 {
                break;
            }
            asked_for_spares = true;
            selection_input.count = cfg.strokes_per_iteration + cfg.spare_selections;
            let more = selector.select(&selection_input)?;
            selections.extend(more.into_iter().skip(tried));
            continue;
        }
        let i = tried;
        tried += 1;
        match builder.stroke(&selections[i]) {
            Ok(stroke) => strokes.push(stroke),
            Err(Unusable::NonFinite) => {
                return Err(StageError::runtime(format!(
                    "strand selector returned a non-finite point in selection {i}"
                )))
            }
            Err(Unusable::Dropped) => dropped += 1,
        }
    }
    selections.truncate(tried);
    Ok(Plan {
        regions,
        candidates,
        selections,
        strokes,
        dropped,
    })
}

/// Why a selection gives no stroke.
enum Unusable {
    /// A non-finite point: the selector's bug.
    NonFinite,
    /// A path without length, or a stroke shorter than `min_stroke_length_px` after the cut at
    /// the keep-out zone.
    Dropped,
}

/// Turns a selection into the stroke the comb travels: the one rule for executed strokes and
/// for the candidates a selector asks about ([`StrokeLab::stroke`]).
struct StrokeBuilder<'a> {
    hair: &'a CurrentAndTarget<'a>,
    keep_out: Option<&'a Mask>,
    cfg: &'a PlanningConfig,
}

impl StrokeBuilder<'_> {
    fn stroke(&self, s: &Selection) -> Result<Stroke, Unusable> {
        let cfg = self.cfg;
        let finite = |p: &Vec2| p.x.is_finite() && p.y.is_finite();
        if !finite(&s.root) || !s.path.points.iter().all(finite) {
            return Err(Unusable::NonFinite);
        }
        let in_mask = |m: Option<&Mask>, p: Vec2| matches!(m.and_then(|m| m.at(p)), Some(true));
        let outside_keep_out = |p: Vec2| !in_mask(self.keep_out, p);
        // the comb may start only on hair (either style's) and outside the keep-out zone
        let lead_in_allowed = |p: Vec2| {
            outside_keep_out(p)
                && (in_mask(Some(self.hair.current.mask), p)
                    || in_mask(Some(self.hair.target.mask), p))
        };
        let raw = stroke::raw_stroke(
            s.root,
            &s.path,
            cfg.comb_length_px,
            cfg.stroke_spacing_px,
            &lead_in_allowed,
        )
        .ok_or(Unusable::Dropped)?;
        let curve = stroke::smooth(&raw, cfg.bezier_degree, cfg.stroke_spacing_px);
        let path = stroke::cut_at_first_forbidden(&curve, &outside_keep_out);
        if path.len() < 2 || Strand::new(path.clone()).length() < cfg.min_stroke_length_px {
            return Err(Unusable::Dropped);
        }
        Ok(Stroke {
            path,
            origin: StrokeOrigin {
                region: s.region,
                root: Some(s.root),
                cluster_size: s.cluster_size,
                fallback: s.fallback,
            },
        })
    }
}

/// The face below the brow line, raised by `margin_px`, as a keep-out mask (`true` = keep
/// out): the line through the `left_brow` and `right_brow` landmarks, extended across the
/// image, or without brows the eye line lifted by a third of the eye distance. `None` when
/// the landmarks do not place it. The trajectory's safety check refuses strokes entering the
/// face; cutting them here keeps the rest of the stroke.
pub fn face_keep_out(
    landmarks: &Landmarks,
    width: usize,
    height: usize,
    margin_px: f64,
) -> Option<Mask> {
    let line = landmarks.face_line(margin_px)?;
    Some(Mask::from_fn(width, height, |x, y| {
        line.contains(&Vec2::new(x as f64, y as f64))
    }))
}

fn check_sizes(input: &PlanInput<'_>, keep_out: Option<&Mask>) -> Result<(), StageError> {
    if let Some(wrong) = input.hair.size_mismatch() {
        return Err(StageError::input(format!("planning: {wrong}")));
    }
    let values = &input.hair.difference.values;
    match keep_out {
        Some(m) if !m.same_size(values) => Err(StageError::input(format!(
            "planning: the keep-out mask is {}×{} where the difference map is {}×{}",
            m.width(),
            m.height(),
            values.width(),
            values.height()
        ))),
        _ => Ok(()),
    }
}

/// Current strands through each region, traced on the current field of `hair`: seeded at the
/// region's strongest pixel, then at random pixels of it; within a region, the strand crossing
/// the most difference first.
fn trace_candidates(
    hair: &CurrentAndTarget<'_>,
    plan_seed: u64,
    regions: &[Region],
    cfg: &PlanningConfig,
) -> Vec<CurrentStrand> {
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(plan_seed, "plan/current-seeds"));
    let current = &hair.current;
    let values = &hair.difference.values;
    let w = values.width();
    let mut out = Vec::new();
    for region in regions {
        let strongest = *region
            .pixels
            .iter()
            .max_by(|&&a, &&b| {
                values.data()[a]
                    .total_cmp(&values.data()[b])
                    .then(b.cmp(&a))
            })
            .expect("regions are never empty");
        let mut found: Vec<(f64, CurrentStrand)> = Vec::new();
        for k in 0..cfg.seeds_per_region {
            let i = if k == 0 {
                strongest
            } else {
                region.pixels[rng.gen_range(0..region.pixels.len())]
            };
            let seed = Vec2::new((i % w) as f64, (i / w) as f64);
            let Some(strand) =
                current
                    .field
                    .trace(seed, current.mask, &cfg.trace, current.root_hint)
            else {
                continue;
            };
            let crossed: f64 = strand
                .points
                .iter()
                .filter_map(|p| values.at(*p))
                .filter(|v| v.is_finite())
                .map(|&v| v as f64)
                .sum();
            found.push((
                crossed,
                CurrentStrand {
                    strand,
                    region: region.rank,
                    region_score: region.score,
                },
            ));
        }
        // stable: equal scores keep seeding order
        found.sort_by(|a, b| b.0.total_cmp(&a.0));
        out.extend(found.into_iter().map(|(_, c)| c));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{
        DifferenceMap, Grid, MismatchRule, Options, OrientationField, RootHint, Strand,
    };
    use std::f32::consts::PI;

    /// Combs each candidate straight down from its root (a known answer for the strokes).
    struct Down;
    impl StrandSelector for Down {
        fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
            Ok(input
                .candidates
                .iter()
                .take(input.count)
                .map(|c| {
                    let root = c.strand.points[0];
                    Selection {
                        root,
                        path: Strand::new(
                            (0..30)
                                .map(|i| root + Vec2::new(0.0, 2.0 * i as f64))
                                .collect(),
                        ),
                        region: Some(c.region),
                        cluster_size: 7,
                        ..Selection::default()
                    }
                })
                .collect())
        }
    }

    struct Frame {
        current: OrientationField,
        target: OrientationField,
        mask: Mask,
        difference: DifferenceMap,
        hint: RootHint,
    }

    /// Current hair horizontal, target vertical in a block; the same elsewhere.
    fn frame() -> Frame {
        let (w, h) = (120, 100);
        let block = |x: usize, y: usize| (30..70).contains(&x) && (20..60).contains(&y);
        let current = OrientationField {
            angle: Grid::from_fn(w, h, |x, y| if block(x, y) { 0.0 } else { PI / 2.0 }),
            confidence: Grid::new(w, h, 1.0),
            directed: false,
        };
        let target = OrientationField {
            angle: Grid::new(w, h, PI / 2.0),
            ..current.clone()
        };
        let mask = Grid::new(w, h, true);
        let difference = DifferenceMap::compute(&current, &mask, &target, &mask, MismatchRule::Max);
        Frame {
            current,
            target,
            mask,
            difference,
            hint: RootHint::Toward(Vec2::new(0.0, 40.0)),
        }
    }

    fn input(f: &Frame) -> PlanInput<'_> {
        let view = |field| HairView {
            field,
            mask: &f.mask,
            root_hint: &f.hint,
        };
        PlanInput {
            hair: CurrentAndTarget {
                current: view(&f.current),
                target: view(&f.target),
                difference: &f.difference,
            },
            seed: 3,
        }
    }

    #[test]
    fn plan_traces_through_the_region_and_builds_strokes() {
        let f = frame();
        let cfg = PlanningConfig {
            strokes_per_iteration: 2,
            ..PlanningConfig::default()
        };
        let p = plan(&input(&f), &mut Down, &cfg).unwrap();
        assert_eq!(p.regions.len(), 1);
        assert_eq!(p.regions[0].area, 40 * 40);
        assert_eq!(p.candidates.len(), 4);
        for c in &p.candidates {
            // horizontal strands across the block, rooted toward the hint on the left
            let (root, tip) = (c.strand.root().unwrap(), c.strand.tip().unwrap());
            assert!(root.x < 31.0 && tip.x > 68.0, "root {root} tip {tip}");
        }
        assert_eq!(p.strokes.len(), 2);
        for (s, sel) in p.strokes.iter().zip(&p.selections) {
            // comb_length (20 px) before the root, against the path (which runs down)
            let start = s.path[0];
            assert!(
                (start - (sel.root - Vec2::new(0.0, 20.0))).norm() < 1e-6,
                "start {start}"
            );
            assert_eq!(s.origin.root, Some(sel.root));
            assert_eq!(s.origin.region, Some(0));
            assert_eq!(s.origin.cluster_size, 7);
            assert!((s.path.last().unwrap() - (sel.root + Vec2::new(0.0, 58.0))).norm() < 1e-6);
        }
        assert_eq!(p.fallbacks(), 0);
        // replayable
        let again = plan(&input(&f), &mut Down, &cfg).unwrap();
        assert_eq!(again.strokes, p.strokes);
    }

    /// Straight-down paths from fixed roots, in order; records how many were asked for.
    struct Listed {
        roots: Vec<Vec2>,
        asked: usize,
    }
    impl StrandSelector for Listed {
        fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
            self.asked = input.count;
            Ok(self
                .roots
                .iter()
                .take(input.count)
                .map(|&root| Selection {
                    root,
                    path: Strand::new(
                        (0..20)
                            .map(|i| root + Vec2::new(0.0, 2.0 * i as f64))
                            .collect(),
                    ),
                    ..Selection::default()
                })
                .collect())
        }
    }

    #[test]
    fn a_dropped_stroke_is_replaced_by_the_next_selection() {
        let f = frame();
        // the first root lies in the keep-out zone (below y = 60): its stroke is cut to nothing
        let keep_out: Mask = Grid::from_fn(120, 100, |_, y| y > 60);
        let roots = vec![
            Vec2::new(50.0, 80.0),
            Vec2::new(40.0, 70.0),
            Vec2::new(45.0, 25.0),
            Vec2::new(55.0, 30.0),
        ];
        let mut selector = Listed {
            roots: roots.clone(),
            asked: 0,
        };
        let p = plan_avoiding(
            &input(&f),
            Some(&keep_out),
            &mut selector,
            &PlanningConfig::default(),
        )
        .unwrap();
        assert_eq!(
            selector.asked,
            1 + 8,
            "strokes_per_iteration + spare_selections"
        );
        assert_eq!(p.strokes.len(), 1);
        assert_eq!(p.strokes[0].origin.root, Some(roots[2]));
        assert_eq!(p.dropped, 2);
        // the selections tried, in order, end with the one that was combed
        let tried: Vec<Vec2> = p.selections.iter().map(|s| s.root).collect();
        assert_eq!(tried, roots[..3]);

        // when the first selection can be combed, the spares are never asked for
        let mut combable = Listed {
            roots: roots[2..].to_vec(),
            asked: 0,
        };
        let p = plan_avoiding(
            &input(&f),
            Some(&keep_out),
            &mut combable,
            &PlanningConfig::default(),
        )
        .unwrap();
        assert_eq!(combable.asked, 1);
        assert_eq!((p.strokes.len(), p.dropped, p.selections.len()), (1, 0, 1));

        // without spares the iteration combs nothing
        let cfg = PlanningConfig {
            spare_selections: 0,
            ..PlanningConfig::default()
        };
        let p = plan_avoiding(&input(&f), Some(&keep_out), &mut selector, &cfg).unwrap();
        assert_eq!(selector.asked, 1);
        assert!(p.strokes.is_empty());
        assert_eq!((p.dropped, p.selections.len()), (1, 1));
    }

    #[test]
    fn keep_out_cuts_strokes_and_face_keep_out_follows_the_brows() {
        let f = frame();
        // keep out below y = 60: strokes run down from roots near y = 20..60
        let keep_out: Mask = Grid::from_fn(120, 100, |_, y| y > 60);
        let p = plan_avoiding(
            &input(&f),
            Some(&keep_out),
            &mut Down,
            &PlanningConfig::default(),
        )
        .unwrap();
        for s in &p.strokes {
            assert!(s.path.iter().all(|q| q.y <= 60.5), "{:?}", s.path.last());
        }
        assert_eq!(p.strokes.len() + p.dropped, p.selections.len());
        let small: Mask = Grid::new(3, 3, false);
        assert!(matches!(
            plan_avoiding(&input(&f), Some(&small), &mut Down, &PlanningConfig::default()),
            Err(StageError::Input(m)) if m.contains("keep-out")
        ));

        let mut lm = Landmarks::default();
        lm.insert(Landmarks::LEFT_BROW, Vec2::new(20.0, 50.0));
        lm.insert(Landmarks::RIGHT_BROW, Vec2::new(80.0, 56.0));
        let face = face_keep_out(&lm, 100, 100, 5.0).unwrap();
        assert!(!face[(20, 45)] && face[(20, 46)]);
        assert!(!face[(80, 51)] && face[(80, 52)]);
        // without brows: the eye line lifted by a third of the eye distance
        let mut eyes = Landmarks::default();
        eyes.insert(Landmarks::LEFT_EYE, Vec2::new(20.0, 70.0));
        eyes.insert(Landmarks::RIGHT_EYE, Vec2::new(80.0, 70.0));
        let face = face_keep_out(&eyes, 100, 100, 0.0).unwrap();
        assert!(!face[(50, 50)] && face[(50, 51)]);
        assert!(face_keep_out(&Landmarks::default(), 100, 100, 5.0).is_none());
    }

    /// A selector that keeps what it was shown: the target field's angles and the candidates.
    #[derive(Default)]
    struct Seen {
        target_angles: Vec<f32>,
        candidates: Vec<CurrentStrand>,
    }
    impl StrandSelector for Seen {
        fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
            self.target_angles = input.hair.target.field.angle.data().to_vec();
            self.candidates = input.candidates.to_vec();
            Ok(Vec::new())
        }
    }

    #[test]
    fn trace_smoothing_lets_strands_cross_a_noisy_field_and_leaves_the_difference_alone() {
        let mut f = frame();
        // the block's horizontal hair with ±0.4 rad alternating in 4 × 4 pixel cells: crossing
        // into the next cell turns by more than max_turn_rad (0.6), so raw traces end there
        let noisy = |x: usize, y: usize, a: f32| {
            a + if (x / 4 + y / 4).is_multiple_of(2) {
                0.4
            } else {
                -0.4
            }
        };
        let block = |x: usize, y: usize| (30..70).contains(&x) && (20..60).contains(&y);
        f.current.angle = Grid::from_fn(120, 100, |x, y| {
            noisy(x, y, if block(x, y) { 0.0 } else { PI / 2.0 })
        });
        f.target.angle = Grid::from_fn(120, 100, |x, y| noisy(x, y, PI / 2.0));
        f.difference =
            DifferenceMap::compute(&f.current, &f.mask, &f.target, &f.mask, MismatchRule::Max);
        let longest =
            |c: &[CurrentStrand]| c.iter().map(|c| c.strand.length()).fold(0.0f64, f64::max);
        let mut raw = Seen::default();
        let p_raw = plan(&input(&f), &mut raw, &PlanningConfig::default()).unwrap();
        let cfg = PlanningConfig {
            trace_smoothing: 4.0,
            ..PlanningConfig::default()
        };
        let mut smooth = Seen::default();
        let p_smooth = plan(&input(&f), &mut smooth, &cfg).unwrap();
        // the regions come from the perceived difference map either way
        assert_eq!(p_raw.regions, p_smooth.regions);
        assert_eq!(p_smooth.regions.len(), 1);
        assert!(
            longest(&raw.candidates) < 12.0,
            "{}",
            longest(&raw.candidates)
        );
        // averaged, the block is horizontal again and strands run across it (40 px)
        assert!(
            longest(&smooth.candidates) > 36.0,
            "{}",
            longest(&smooth.candidates)
        );
        // the selector traces target strands on the averaged target field too
        let spread = |a: &[f32]| {
            a.iter()
                .map(|v| (v - PI / 2.0).abs())
                .fold(0.0f32, f32::max)
        };
        assert!(spread(&raw.target_angles) > 0.39);
        assert!(
            spread(&smooth.target_angles) < 0.15,
            "{}",
            spread(&smooth.target_angles)
        );
    }

    #[test]
    fn no_significant_difference_plans_nothing() {
        let mut f = frame();
        f.difference =
            DifferenceMap::compute(&f.target, &f.mask, &f.target, &f.mask, MismatchRule::Max);
        let p = plan(&input(&f), &mut Down, &PlanningConfig::default()).unwrap();
        assert!(p.regions.is_empty() && p.strokes.is_empty() && p.selections.is_empty());
    }

    #[test]
    fn mismatched_sizes_are_an_input_error() {
        let f = frame();
        let small: Mask = Grid::new(10, 10, true);
        let mut i = input(&f);
        i.hair.target.mask = &small;
        match plan(&i, &mut Down, &PlanningConfig::default()) {
            Err(StageError::Input(m)) => assert!(m.contains("target mask"), "{m}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_selector_returning_nan_is_an_error_not_a_stroke() {
        struct Nan;
        impl StrandSelector for Nan {
            fn select(&mut self, _: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
                Ok(vec![Selection {
                    root: Vec2::new(f64::NAN, 0.0),
                    path: Strand::new(vec![Vec2::zeros(), Vec2::new(0.0, 5.0)]),
                    ..Selection::default()
                }])
            }
        }
        let f = frame();
        assert!(matches!(
            plan(&input(&f), &mut Nan, &PlanningConfig::default()),
            Err(StageError::Runtime(_))
        ));
    }

    #[test]
    fn config_is_strict_with_defaults_and_named_range_errors() {
        let t: toml::Table =
            toml::from_str("strokes_per_iteration = 3\n[trace]\nstep_px = 1.0").unwrap();
        let c: PlanningConfig = hairloop_api::parse_options(&t).unwrap();
        assert_eq!(c.strokes_per_iteration, 3);
        assert_eq!(c.trace.step_px, 1.0);
        assert_eq!(c.comb_length_px, 20.0);
        assert!(c.validate().is_ok());
        let t: toml::Table = toml::from_str("[trace]\nstep = 1.0").unwrap();
        assert!(matches!(
            hairloop_api::parse_options::<PlanningConfig>(&t),
            Err(StageError::Options { .. })
        ));
        let cases = [
            ("threshold = 0.0", "threshold"),
            ("min_region_area = 0", "min_region_area"),
            ("strokes_per_iteration = 0", "strokes_per_iteration"),
            ("comb_length_px = -1.0", "comb_length_px"),
            ("bezier_degree = 40", "bezier_degree"),
            ("trace_smoothing = -1.0", "trace_smoothing"),
            ("[trace]\nmin_confidence = 2.0", "trace.min_confidence"),
        ];
        for (text, want) in cases {
            let c: PlanningConfig =
                hairloop_api::parse_options(&toml::from_str(text).unwrap()).unwrap();
            match c.validate() {
                Err(StageError::Options { key, .. }) => assert_eq!(key, want, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        // every documented default parses to the real default
        for doc in PlanningConfig::docs() {
            let text = match doc.key.split_once('.') {
                Some((table, key)) => format!("[{table}]\n{key} = {}", doc.default),
                None => format!("{} = {}", doc.key, doc.default),
            };
            let c: PlanningConfig =
                hairloop_api::parse_options(&toml::from_str(&text).unwrap()).unwrap();
            assert_eq!(c, PlanningConfig::default(), "{}", doc.key);
        }
    }

    /// [`Down`]'s selections, having asked the lab for each one's stroke first.
    struct AsksTheLab {
        asked: Vec<Option<Stroke>>,
    }
    impl StrandSelector for AsksTheLab {
        fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
            let chosen = Down.select(input)?;
            let lab = input.lab.expect("plan offers its lab");
            self.asked = chosen.iter().map(|s| lab.stroke(s)).collect();
            assert!(lab.rehearse(&[]).is_none(), "no world to rehearse in");
            Ok(chosen)
        }
    }

    #[test]
    fn the_lab_builds_exactly_the_stroke_the_plan_combs() {
        let f = frame();
        let cfg = PlanningConfig {
            strokes_per_iteration: 2,
            ..PlanningConfig::default()
        };
        // a keep-out zone cutting the strokes, so the cut is part of what must agree
        let keep_out = Mask::from_fn(120, 100, |_, y| y > 70);
        let mut selector = AsksTheLab { asked: Vec::new() };
        let p = plan_avoiding(&input(&f), Some(&keep_out), &mut selector, &cfg).unwrap();
        assert_eq!(p.strokes.len(), 2);
        let asked: Vec<Stroke> = selector.asked.into_iter().map(Option::unwrap).collect();
        assert_eq!(asked, p.strokes);
        assert!(p.strokes.iter().all(|s| s.path.iter().all(|q| q.y <= 70.0)));
    }
}
