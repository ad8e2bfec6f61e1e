//! Strand selectors `predictive` and `oracle`: both draw a pool of candidate target paths
//! ([`pool`]), have the pipeline build each into the stroke it would comb
//! ([`hairloop_api::StrokeLab`]), and choose strokes greedily — the best candidate, then the
//! best given that one, up to the strokes wanted — skipping any the trajectory's checks refuse.
//! They differ in how a candidate is judged:
//!
//! - `predictive` predicts the perceived difference after the stroke with a fitted model of a
//!   comb stroke's effect ([`effect`]) from what a real robot has (the perceived fields and
//!   masks, what it combed the iteration before), and updates its predicted field after each
//!   choice; by default it ranks the candidates by a learned ranker ([`rank`]) of the
//!   ground truth's change on that model's terms and a few features of the stroke;
//! - `oracle` rehearses the strokes on a copy of the simulator's true state and measures the
//!   ground-truth difference: simulator only (declared by `Capabilities::rehearsal`, refused
//!   with any other world at `check`), an upper bound on what a planner choosing among the same
//!   candidates could reach.

pub mod effect;
pub mod pool;
pub mod rank;

use effect::{EffectParams, Pixels, Touch};
use hairloop_api::options::{group, within};
use hairloop_api::orientation::angular_distance;
use hairloop_api::{
    Capabilities, Factory, Plugin, PluginInfo, Selection, SelectionInput, StageError, StageKind,
    Strand, StrandSelector, Stroke, StrokeLab, Vec2,
};
use pool::PoolOptions;
use rank::{Features, Ranker};

hairloop_api::options! {
    /// Options of selector `predictive`.
    pub struct PredictiveOptions {
        /// the candidate pool
        candidates: PoolOptions = PoolOptions::default(), group::<PoolOptions>();
        /// the stroke-effect model (defaults: the committed fit, plugins/predictive/model/)
        effect: EffectParams = EffectParams::default(), group::<EffectParams>();
        /// rank candidates by the learned ranker of the ground truth's change (model/stroke_ranker.json) on the effect model's terms and the stroke's features (fitted at the default effect options); false: by the effect model's predicted change of the perceived score
        learned: bool = true;
        /// threads working out the candidates' footprints; 0 = all cores, shared with the trials running at once (the choice is the same)
        threads: usize = 0, within(0.0, 256.0);
    }
}

hairloop_api::options! {
    /// Options of selector `oracle`.
    pub struct OracleOptions {
        /// the candidate pool
        candidates: PoolOptions = PoolOptions::default(), group::<PoolOptions>();
    }
}

/// The registrations of `predictive` and `oracle`.
pub fn plugins() -> Vec<Plugin> {
    let version = env!("CARGO_PKG_VERSION");
    let predictive = Plugin::new::<PredictiveOptions, dyn StrandSelector>(
        PluginInfo::new(
            "predictive",
            StageKind::Selector,
            "candidate strokes (root variations, random target strands) chosen greedily by a \
             learned ranker on a fitted model of a stroke's effect on the perceived field",
            version,
        ),
        Factory::Selector,
        |o, _ctx| Ok(Box::new(Predictive::new(o))),
    );
    let oracle = Plugin::new::<OracleOptions, dyn StrandSelector>(
        PluginInfo::new(
            "oracle",
            StageKind::Selector,
            "SIMULATOR ONLY: predictive's candidates chosen by rehearsing each on a copy of the \
             true state and measuring the ground truth (an upper bound, not a planner)",
            version,
        ),
        Factory::Selector,
        |o, _ctx| Ok(Box::new(Oracle { options: o })),
    )
    .with_capabilities(Capabilities::default().rehearsing());
    vec![predictive, oracle]
}

/// Selector `predictive`. One lives for one trial and remembers the strokes it chose when last
/// asked, in an earlier iteration (the ranker's `repeat` feature): a real robot knows what it
/// set out to comb. In a simulator a resumed trial replays from its start, so the memory is the
/// same as without the interruption; a resumed physical trial starts with none.
#[derive(Clone, Debug)]
pub struct Predictive {
    pub options: PredictiveOptions,
    pub memory: Memory,
}

impl Predictive {
    pub fn new(options: PredictiveOptions) -> Predictive {
        Predictive {
            options,
            memory: Memory::default(),
        }
    }
}

/// The strokes chosen when the selector was last asked in an earlier iteration (the planner
/// does not ask in an iteration without significant regions). An iteration is known by its
/// seed: the planner may ask again within one (for spares), and those answers replace each other.
#[derive(Clone, Debug, Default)]
pub struct Memory {
    seed: Option<u64>,
    this: Vec<Stroke>,
    previous: Vec<Stroke>,
}

impl Memory {
    /// The strokes of the iteration before the one of `seed`.
    pub fn previous(&mut self, seed: u64) -> &[Stroke] {
        if self.seed != Some(seed) {
            self.previous = std::mem::take(&mut self.this);
            self.seed = Some(seed);
        }
        &self.previous
    }

    /// This iteration's answer.
    pub fn chose(&mut self, strokes: Vec<Stroke>) {
        self.this = strokes;
    }
}

/// Selector `oracle`.
#[derive(Clone, Debug)]
pub struct Oracle {
    pub options: OracleOptions,
}

/// How a candidate stroke is judged: the score expected after it (lower is better), given the
/// strokes already chosen this iteration. `candidate` numbers the pool's candidates: the same
/// number is always the same selection and stroke (a judge may keep what it worked out).
pub trait Judge {
    fn after(
        &mut self,
        chosen: &[Stroke],
        candidate: usize,
        selection: &Selection,
        stroke: &Stroke,
    ) -> Result<f64, StageError>;
    /// Candidate `candidate` (`stroke`, for `selection`) was chosen.
    fn chosen(&mut self, candidate: usize, selection: &Selection, stroke: &Stroke);
    /// The candidates of this step, numbered by their place, before any is judged: a judge
    /// may work out what it will need all at once.
    fn prepare(&mut self, _candidates: &[(Selection, Stroke)]) {}
}

/// The model's prediction of the change of the perceived score, on a field turned (and hair
/// the target lacks cleared) by every stroke chosen so far.
pub struct Prediction<'a> {
    input: &'a SelectionInput<'a>,
    params: EffectParams,
    current: Vec<f32>,
    /// Pixels whose difference is scored and compares two orientations.
    scored: Vec<bool>,
    /// Scored pixels where only the current hair is (the mismatch rule's maximum).
    mismatched: Vec<bool>,
    scored_px: f64,
    /// The predicted difference per pixel (the perceived map, updated by the chosen strokes).
    difference: Vec<f32>,
    /// Pixels the previous iteration's strokes swept (their weight at least half its peak).
    previous: Vec<bool>,
    ranker: Option<&'static Ranker>,
    footprints: Footprints,
    /// Each candidate's footprint, once worked out; and each combed root's strand's.
    touches: Vec<Option<Vec<Touch>>>,
    lays: Vec<(Vec2, Vec<Touch>)>,
    threads: usize,
}

impl<'a> Prediction<'a> {
    /// Judged by `ranker` when given, else by the effect model's predicted change; `previous`:
    /// the strokes combed in the iteration before.
    pub fn new(
        input: &'a SelectionInput<'a>,
        params: EffectParams,
        ranker: Option<&'static Ranker>,
        previous: &[Stroke],
        threads: usize,
    ) -> Prediction<'a> {
        let hair = &input.hair;
        let values = hair.difference.values.data();
        let target_mask = hair.target.mask.data();
        let on = |want_target: bool| -> Vec<bool> {
            values
                .iter()
                .zip(target_mask)
                .map(|(v, &t)| v.is_finite() && t == want_target)
                .collect()
        };
        let (scored, mismatched) = (on(true), on(false));
        let (w, h) = (
            hair.difference.values.width(),
            hair.difference.values.height(),
        );
        let finite: Vec<bool> = values.iter().map(|v| v.is_finite()).collect();
        let scored_px = finite.iter().filter(|&&f| f).count() as f64;
        // the effect model counts the turning only where the target has hair; the ranker's
        // features also count the other scored pixels and the previous stroke's band
        let footprints = Footprints {
            swept: Pixels::of(if ranker.is_some() { &finite } else { &scored }, w, h),
            leavable: Pixels::of(&mismatched, w, h),
            reach: params.reach_px(),
            tail_reach: params.tail_reach_px(),
        };
        let mut swept_before = vec![false; w * h];
        // only the ranker reads the previous strokes' band
        let band = if ranker.is_some() { previous } else { &[] };
        for t in band.iter().flat_map(|stroke| footprints.of_stroke(stroke)) {
            // the band where the stroke's weight is at least half its peak
            swept_before[t.pixel as usize] |= params.weight(&t) >= 0.5 * params.amplitude as f32;
        }
        Prediction {
            input,
            params,
            footprints,
            current: hair.current.field.angle.data().to_vec(),
            scored,
            mismatched,
            scored_px,
            difference: values.to_vec(),
            previous: swept_before,
            ranker,
            touches: Vec::new(),
            lays: Vec::new(),
            threads: hairloop_api::parallel::threads(threads),
        }
    }

    /// Works out (once) the pixels `stroke`, candidate `candidate`, turns.
    fn find_touches(&mut self, candidate: usize, stroke: &Stroke) {
        if self.touches.len() <= candidate {
            self.touches.resize(candidate + 1, None);
        }
        if self.touches[candidate].is_none() {
            self.touches[candidate] = Some(self.footprints.of_stroke(stroke));
        }
    }

    /// Where in `lays` the pixels are that hair can leave where the strand a comb engaging at
    /// `root` combs lay (worked out once per root).
    fn find_lay(&mut self, root: Vec2) -> usize {
        let known = self.lays.iter().position(|(r, _)| *r == root);
        known.unwrap_or_else(|| {
            let lay = self.footprints.of_lay(self.combed_path(root).as_ref());
            self.lays.push((root, lay));
            self.lays.len() - 1
        })
    }

    /// The path of the strand a comb engaging at `root` combs, when its lay can matter.
    fn combed_path(&self, root: Vec2) -> Option<Stroke> {
        if self.params.vacate <= 0.0 {
            return None;
        }
        let strand = combed_strand(self.input, root)?;
        Some(Stroke {
            path: strand.points,
            ..Stroke::default()
        })
    }
}

/// How footprints are worked out: the pixels a stroke sweeps that can matter (scored ones where
/// the target has hair, where the effect model's turning counts; with the ranker every scored
/// one) and those hair can leave (mismatched ones), which footprints visit only, and the
/// model's reach.
struct Footprints {
    swept: Pixels,
    leavable: Pixels,
    reach: f64,
    tail_reach: f64,
}

impl Footprints {
    /// The pixels a candidate's stroke sweeps.
    fn of_stroke(&self, stroke: &Stroke) -> Vec<Touch> {
        effect::footprint(stroke, &self.swept, self.reach, self.tail_reach)
    }

    /// The pixels hair can leave where a combed strand lay (none without one).
    fn of_lay(&self, combed: Option<&Stroke>) -> Vec<Touch> {
        combed.map_or_else(Vec::new, |s| {
            effect::footprint(s, &self.leavable, self.reach, 0.0)
        })
    }
}

impl Judge for Prediction<'_> {
    /// Every candidate's footprint and every combed strand's lay, on all the threads: they are
    /// most of a step's work, and each is its own.
    fn prepare(&mut self, candidates: &[(Selection, Stroke)]) {
        let mut roots: Vec<Vec2> = Vec::new();
        for (selection, _) in candidates {
            if !roots.contains(&selection.root) {
                roots.push(selection.root);
            }
        }
        let combed: Vec<Option<Stroke>> = roots.iter().map(|&r| self.combed_path(r)).collect();
        // one list of jobs, candidates' strokes then strands' lays, sharing the threads
        enum Job<'s> {
            Stroke(&'s Stroke),
            Lay(Option<&'s Stroke>),
        }
        let jobs: Vec<Job> = candidates
            .iter()
            .map(|(_, stroke)| Job::Stroke(stroke))
            .chain(combed.iter().map(|c| Job::Lay(c.as_ref())))
            .collect();
        let footprints = &self.footprints;
        let mut done = hairloop_api::parallel::map(&jobs, self.threads, |job| match job {
            Job::Stroke(stroke) => footprints.of_stroke(stroke),
            Job::Lay(combed) => footprints.of_lay(*combed),
        });
        let lays = done.split_off(candidates.len());
        self.touches = done.into_iter().map(Some).collect();
        self.lays = roots.into_iter().zip(lays).collect();
    }

    fn after(
        &mut self,
        _: &[Stroke],
        candidate: usize,
        selection: &Selection,
        stroke: &Stroke,
    ) -> Result<f64, StageError> {
        let features = self.features(candidate, selection, stroke);
        Ok(rank::judged(self.ranker, &features))
    }

    fn chosen(&mut self, candidate: usize, selection: &Selection, stroke: &Stroke) {
        let directed = self.input.hair.difference.directed;
        self.find_touches(candidate, stroke);
        let lay = self.find_lay(selection.root);
        let touches = self.touches[candidate].as_deref().unwrap_or_default();
        let target = self.input.hair.target.field.angle.data();
        // the predicted field (as effect::apply turns it) and difference after the stroke
        for t in touches {
            let k = t.pixel as usize;
            let now = effect::turned(self.current[k], t.heading, self.params.weight(t), directed);
            if self.scored[k] {
                self.difference[k] += angular_distance(now, target[k], directed)
                    - angular_distance(self.current[k], target[k], directed);
            }
            self.current[k] = now;
        }
        for t in &self.lays[lay].1 {
            // mostly cleared: no longer counted as hair the target lacks
            if self.params.vacated(t) >= 0.5 {
                self.mismatched[t.pixel as usize] = false;
            }
        }
    }
}

impl Prediction<'_> {
    /// Candidate `candidate`'s features for the ranker given the strokes chosen so far; the
    /// first two (the effect model's turning and vacating terms) sum to its predicted change of
    /// the perceived score.
    pub fn features(
        &mut self,
        candidate: usize,
        selection: &Selection,
        stroke: &Stroke,
    ) -> Features {
        let hair = &self.input.hair;
        let directed = hair.difference.directed;
        self.find_touches(candidate, stroke);
        let lay = self.find_lay(selection.root);
        let touches = self.touches[candidate].as_deref().unwrap_or_default();
        let lay = &self.lays[lay].1;
        let target = hair.target.field.angle.data();
        let turned = effect::predicted_change(
            &self.params,
            touches,
            &self.current,
            target,
            &self.scored,
            directed,
        ) / self.scored_px.max(1.0);
        let vacated = effect::predicted_vacated(
            &self.params,
            lay,
            hair.difference.values.data(),
            &self.mismatched,
            hair.difference.score,
            self.scored_px,
        );
        let frame = rank::Frame {
            params: &self.params,
            width: hair.difference.values.width(),
            height: hair.difference.values.height(),
            current: &self.current,
            target,
            difference: &self.difference,
            scored: &self.scored,
            mismatched: &self.mismatched,
            hair: hair.current.mask.data(),
            previous: &self.previous,
            scored_px: self.scored_px,
            directed,
        };
        rank::features(&frame, turned, vacated, touches, stroke)
    }
}

/// The world's rehearsal: the ground-truth score after the chosen strokes and the candidate.
pub struct Rehearsal<'a> {
    lab: StrokeLab<'a>,
}

impl Judge for Rehearsal<'_> {
    fn after(
        &mut self,
        chosen: &[Stroke],
        _: usize,
        _: &Selection,
        candidate: &Stroke,
    ) -> Result<f64, StageError> {
        let mut strokes = chosen.to_vec();
        strokes.push(candidate.clone());
        self.lab.rehearse(&strokes).unwrap_or_else(|| {
            Err(StageError::input(
                "selector `oracle` needs a world that can rehearse strokes (world `sim`)",
            ))
        })
    }

    fn chosen(&mut self, _: usize, _: &Selection, _: &Stroke) {}
}

/// Where the strand a comb engaging at `root` combs lies now: the current strand traced
/// tipward from there.
pub fn combed_strand(input: &SelectionInput<'_>, root: Vec2) -> Option<Strand> {
    let current = &input.hair.current;
    current
        .field
        .trace_tipward(root, current.mask, input.trace, current.root_hint)
}

fn lab<'a>(input: &SelectionInput<'a>, who: &str) -> Result<StrokeLab<'a>, StageError> {
    input.lab.ok_or_else(|| {
        StageError::runtime(format!(
            "selector `{who}` builds candidate strokes through the pipeline, which this caller \
             does not offer (a plugin library's selector cannot use it)"
        ))
    })
}

/// Greedy choice: up to `input.count` selections with their strokes, each the candidate the
/// judge expects to leave the lowest score given those before it, among those whose stroke the
/// pipeline can build and the trajectory's checks pass. Ties go to the earlier candidate, so
/// the answer to a larger count begins with the answer to a smaller one.
pub fn choose(
    input: &SelectionInput<'_>,
    lab: &StrokeLab<'_>,
    pool: Vec<Selection>,
    judge: &mut dyn Judge,
) -> Result<Vec<(Selection, Stroke)>, StageError> {
    let built: Vec<(Selection, Stroke)> = pool
        .into_iter()
        .filter_map(|s| lab.stroke(&s).map(|stroke| (s, stroke)))
        .collect();
    if input.count > 0 {
        judge.prepare(&built);
    }
    // candidates neither chosen nor refused by the checks
    let mut open: Vec<usize> = (0..built.len()).collect();
    let mut chosen: Vec<Stroke> = Vec::new();
    let mut out = Vec::new();
    while out.len() < input.count && !open.is_empty() {
        let mut ranked = Vec::with_capacity(open.len());
        for &i in &open {
            let (selection, stroke) = &built[i];
            ranked.push((judge.after(&chosen, i, selection, stroke)?, i));
        }
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        // the best the checks pass; those ranked above it are refused and leave too
        let passed = ranked
            .iter()
            .position(|&(_, i)| lab.check(&built[i].1).is_ok());
        let leaving = &ranked[..passed.map_or(ranked.len(), |p| p + 1)];
        open.retain(|i| !leaving.iter().any(|&(_, l)| l == *i));
        let Some(pick) = passed.map(|p| ranked[p].1) else {
            break; // every remaining candidate is refused
        };
        let (selection, stroke) = &built[pick];
        judge.chosen(pick, selection, stroke);
        chosen.push(stroke.clone());
        out.push((selection.clone(), stroke.clone()));
    }
    Ok(out)
}

fn selections(pool: Vec<pool::Candidate>) -> Vec<Selection> {
    pool.into_iter().map(|c| c.selection).collect()
}

impl StrandSelector for Predictive {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let lab = lab(input, "predictive")?;
        let pool = selections(pool::candidates(input, &self.options.candidates));
        let ranker = self.options.learned.then(Ranker::committed);
        let mut judge = Prediction::new(
            input,
            self.options.effect.clone(),
            ranker,
            self.memory.previous(input.seed),
            self.options.threads,
        );
        let (chosen, strokes) = choose(input, &lab, pool, &mut judge)?.into_iter().unzip();
        self.memory.chose(strokes);
        Ok(chosen)
    }
}

impl StrandSelector for Oracle {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let lab = lab(input, "oracle")?;
        let pool = selections(pool::candidates(input, &self.options.candidates));
        let chosen = choose(input, &lab, pool, &mut Rehearsal { lab })?;
        Ok(chosen.into_iter().map(|(selection, _)| selection).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{
        CurrentAndTarget, CurrentStrand, DifferenceMap, Grid, HairView, Mask, MismatchRule,
        OrientationField, RootHint, StrokeTrials, TraceParams,
    };
    use std::f32::consts::PI;

    /// Current hair hangs straight down everywhere; the target is combed sideways (angle 0) in
    /// the block x ∈ [60, 110), y ∈ [20, 80): the best strokes run sideways through the block.
    struct Frame {
        current: OrientationField,
        target: OrientationField,
        mask: Mask,
        target_mask: Mask,
        difference: DifferenceMap,
        regions: Mask,
        candidates: Vec<CurrentStrand>,
        hint: RootHint,
        trace: TraceParams,
    }

    const W: usize = 140;
    const H: usize = 100;

    fn in_block(p: Vec2) -> bool {
        (60.0..110.0).contains(&p.x) && (20.0..80.0).contains(&p.y)
    }

    fn frame() -> Frame {
        let field = |angle: Grid<f32>| OrientationField {
            angle,
            confidence: Grid::new(W, H, 1.0),
            directed: false,
        };
        let current = field(Grid::new(W, H, PI / 2.0));
        let target = field(Grid::from_fn(W, H, |x, y| {
            if in_block(Vec2::new(x as f64, y as f64)) {
                0.0
            } else {
                PI / 2.0
            }
        }));
        let mask = Grid::new(W, H, true);
        let difference = DifferenceMap::compute(&current, &mask, &target, &mask, MismatchRule::Max);
        let regions = Mask::from_fn(W, H, |x, y| in_block(Vec2::new(x as f64, y as f64)));
        let candidates = [70.0, 85.0, 100.0]
            .iter()
            .map(|&x| CurrentStrand {
                strand: Strand::new((0..50).map(|k| Vec2::new(x, 2.0 * k as f64)).collect()),
                region: 0,
                region_score: 1.0,
            })
            .collect();
        Frame {
            current,
            target,
            target_mask: mask.clone(),
            mask,
            difference,
            regions,
            candidates,
            hint: RootHint::Up,
            trace: TraceParams::default(),
        }
    }

    /// A stroke is the path moved to start at the root; strokes whose root is left of
    /// `refuse_left_of` are refused.
    struct Straight {
        refuse_left_of: f64,
    }
    /// Refuses nothing.
    const ANYWHERE: Straight = Straight {
        refuse_left_of: f64::NEG_INFINITY,
    };
    impl StrokeTrials for Straight {
        fn check(&self, stroke: &Stroke) -> Result<(), String> {
            match stroke.path[0].x < self.refuse_left_of {
                true => Err("in the keep-out zone".into()),
                false => Ok(()),
            }
        }
        fn rehearse(&self, _: &[Stroke]) -> Option<Result<f64, StageError>> {
            None
        }
    }

    fn build(s: &Selection) -> Option<Stroke> {
        let first = s.path.root()?;
        (s.path.length() > 5.0).then(|| Stroke {
            path: s.path.points.iter().map(|p| p - first + s.root).collect(),
            ..Stroke::default()
        })
    }

    fn input<'a>(f: &'a Frame, lab: StrokeLab<'a>, count: usize) -> SelectionInput<'a> {
        SelectionInput {
            hair: CurrentAndTarget {
                current: HairView::new(&f.current, &f.mask, &f.hint),
                target: HairView::new(&f.target, &f.target_mask, &f.hint),
                difference: &f.difference,
            },
            regions: &f.regions,
            candidates: &f.candidates,
            count,
            seed: 5,
            trace: &f.trace,
            lab: Some(lab),
        }
    }

    #[test]
    fn the_pool_holds_every_kind_of_candidate_and_is_reproducible() {
        let f = frame();
        let input = input(&f, StrokeLab::new(&build, &ANYWHERE), 1);
        let pool = pool::candidates(&input, &PoolOptions::default());
        assert!(pool.len() >= 64, "{}", pool.len());
        use pool::Kind::*;
        for kind in [RootMean, RootStrand, LaterStart, Turned, Shorter, Random] {
            assert!(pool.iter().any(|c| c.kind == kind), "{kind:?} missing");
        }
        // a root mean from the current root follows the target: sideways inside the block
        let mean = pool.iter().find(|c| c.kind == RootMean).unwrap();
        let path = &mean.selection.path;
        assert!(in_block(mean.selection.root) || mean.selection.root.y < 20.0);
        // random strands seeded in and around the region, combed from their own roots
        for c in pool.iter().filter(|c| c.kind == Random) {
            assert_eq!(c.selection.root, c.selection.path.points[0]);
        }
        assert!(path.points.len() >= 2);
        let again = pool::candidates(&input, &PoolOptions::default());
        let paths = |p: &[pool::Candidate]| -> Vec<Strand> {
            p.iter().map(|c| c.selection.path.clone()).collect()
        };
        assert_eq!(paths(&pool), paths(&again));
    }

    #[test]
    fn predictive_combs_sideways_through_the_block_where_the_target_is_sideways() {
        let f = frame();
        let lab = StrokeLab::new(&build, &ANYWHERE);
        // a narrow model leaves block hair for a second stroke: both sideways through it
        let mut options = PredictiveOptions::default();
        options.effect.width_px = 4.0;
        options.effect.tail_px = 0.0;
        options.learned = false;
        let mut selector = Predictive::new(options);
        let input = input(&f, lab, 2);
        let chosen = selector.select(&input).unwrap();
        assert_eq!(chosen.len(), 2);
        for s in &chosen {
            let stroke = build(s).unwrap();
            let inside = stroke.path.iter().filter(|p| in_block(**p)).count();
            assert!(
                inside * 10 >= stroke.path.len() * 7,
                "{inside} of {} points in the block",
                stroke.path.len()
            );
            let d = stroke.path.last().unwrap() - stroke.path[0];
            assert!(d.x.abs() > 3.0 * d.y.abs(), "sideways: {d}");
        }
        assert!(
            (chosen[0].root.y - chosen[1].root.y).abs() > 8.0,
            "the second stroke combs other hair than the first"
        );
        // footprints worked out on one thread or several (all cores by default): the same choice
        for threads in [1, 3] {
            let mut options = selector.options.clone();
            options.threads = threads;
            let again = Predictive::new(options).select(&input).unwrap();
            assert_eq!(
                format!("{again:?}"),
                format!("{chosen:?}"),
                "{threads} threads"
            );
        }
        // the committed effect model's first choice too. (Not the learned ranker's, the default:
        // it is fitted on the simulator's heads, and this frame is far from them — every pixel
        // hair, the target the same head combed in a block — so its choice here says little;
        // its tests are rank.rs's and the README's runs.)
        let mut committed = Predictive::new(PredictiveOptions::default());
        let mut effect_only = Predictive::new(PredictiveOptions {
            learned: false,
            ..PredictiveOptions::default()
        });
        let first = committed.select(&input_with_count(&input, 1)).unwrap();
        let by_effect = effect_only.select(&input_with_count(&input, 1)).unwrap();
        let stroke = build(&by_effect[0]).unwrap();
        let d = stroke.path.last().unwrap() - stroke.path[0];
        assert!(d.x.abs() > 3.0 * d.y.abs() && in_block(stroke.path[stroke.path.len() / 2]));
        // the effect model's prediction for its choice is a reduction; hanging hair combed
        // down is not
        let mut judge = Prediction::new(&input, PredictiveOptions::default().effect, None, &[], 1);
        assert!(judge.after(&[], 0, &by_effect[0], &stroke).unwrap() < 0.0);
        let down = Selection {
            root: Vec2::new(85.0, 20.0),
            path: Strand::new(
                (0..30)
                    .map(|k| Vec2::new(85.0, 20.0 + 2.0 * k as f64))
                    .collect(),
            ),
            ..Selection::default()
        };
        let down_stroke = build(&down).unwrap();
        assert!(judge.after(&[], 1, &down, &down_stroke).unwrap() >= 0.0);
        // and a larger count begins with the smaller one's answer
        let one = selector.select(&input_with_count(&input, 1)).unwrap();
        assert_eq!(one[0], chosen[0]);
        let two = committed.select(&input).unwrap();
        assert_eq!(two[0], first[0]);
        let two = effect_only.select(&input).unwrap();
        assert_eq!(two[0], by_effect[0]);
    }

    fn input_with_count<'a>(input: &SelectionInput<'a>, count: usize) -> SelectionInput<'a> {
        SelectionInput { count, ..*input }
    }

    /// Scores a candidate by its root's x (smaller is better); once one is chosen, candidates
    /// within 10 px of it are worth nothing (the hair there is combed).
    struct ByX {
        taken: Vec<f64>,
    }
    impl Judge for ByX {
        fn after(
            &mut self,
            _: &[Stroke],
            _: usize,
            s: &Selection,
            _: &Stroke,
        ) -> Result<f64, StageError> {
            let near = self.taken.iter().any(|x| (x - s.root.x).abs() < 10.0);
            Ok(if near { 1e3 } else { s.root.x })
        }
        fn chosen(&mut self, _: usize, s: &Selection, _: &Stroke) {
            self.taken.push(s.root.x);
        }
    }

    #[test]
    fn greedy_choice_takes_the_best_then_the_best_given_it_and_skips_refused_strokes() {
        let f = frame();
        let trials = Straight {
            refuse_left_of: 10.0,
        };
        let lab = StrokeLab::new(&build, &trials);
        let pool: Vec<Selection> = [40.0, 5.0, 45.0, 20.0, 80.0, 22.0, 0.0]
            .iter()
            .map(|&x| Selection {
                root: Vec2::new(x, 10.0),
                path: Strand::new(vec![Vec2::new(x, 10.0), Vec2::new(x + 20.0, 10.0)]),
                ..Selection::default()
            })
            .chain(std::iter::once(Selection {
                // no length: the pipeline would drop it, so it is never chosen
                root: Vec2::new(1.0, 1.0),
                path: Strand::new(vec![Vec2::new(1.0, 1.0); 2]),
                ..Selection::default()
            }))
            .collect();
        let choose_xs = |count| -> Vec<f64> {
            let input = input(&f, lab, count);
            choose(&input, &lab, pool.clone(), &mut ByX { taken: vec![] })
                .unwrap()
                .iter()
                .map(|(s, _)| s.root.x)
                .collect()
        };
        // 0 and 5 are refused; 20 is best, then 22 is spoilt by it, so 40, then 80 (45 too near 40)
        assert_eq!(choose_xs(3), vec![20.0, 40.0, 80.0]);
        assert_eq!(choose_xs(1), vec![20.0]);
        // the spoilt ones come last (a stroke is always combed), equal ones in pool order
        assert_eq!(choose_xs(10), vec![20.0, 40.0, 80.0, 45.0, 22.0]);
    }

    /// The ranker's features on the block frame: a sideways stroke through the block sweeps
    /// scored hair, none the target lacks, all of it on the hair; `repeat` is the share of its
    /// sweep the previous iteration's stroke swept, and nothing else depends on that.
    #[test]
    fn the_features_describe_the_stroke_and_what_the_iteration_before_combed() {
        let f = frame();
        let input = input(&f, StrokeLab::new(&build, &ANYWHERE), 1);
        let line = |y: f64| Selection {
            root: Vec2::new(62.0, y),
            path: Strand::new(
                (0..24)
                    .map(|k| Vec2::new(62.0 + 2.0 * k as f64, y))
                    .collect(),
            ),
            ..Selection::default()
        };
        let (through, below) = (line(50.0), line(95.0));
        let stroke = build(&through).unwrap();
        let effect = PredictiveOptions::default().effect;
        let ranker = Some(Ranker::committed());
        let mut fresh = Prediction::new(&input, effect.clone(), ranker, &[], 1);
        let mut again = Prediction::new(
            &input,
            effect.clone(),
            ranker,
            std::slice::from_ref(&stroke),
            1,
        );
        let first = fresh.features(0, &through, &stroke);
        let repeated = again.features(0, &through, &stroke);
        let i = |name: &str| rank::FEATURES.iter().position(|f| *f == name).unwrap();
        assert!(first[i("turned")] < 0.0 && first[i("cover")] > 0.0);
        assert_eq!((first[i("lack")], first[i("off_hair")]), (0.0, 0.0));
        assert!((first[i("length_px")] - 46.0).abs() < 1e-9);
        // the hair hangs down, the stroke goes sideways: a right angle to the current hair
        assert!((first[i("head_current")] - PI as f64 / 2.0).abs() < 0.01);
        assert_eq!(first[i("repeat")], 0.0);
        // its sweep by the heading's angle to the target and the difference: mostly along the
        // block's sideways target where the hair hangs down (difference π/2); past the block's
        // edges the target hangs down too, a right angle off the comb, and matches the hair
        let share = |a: usize, d: usize| first[i(&format!("heading{a}_diff{d}"))];
        let bins: Vec<(usize, usize)> = (0..4).flat_map(|a| (0..3).map(move |d| (a, d))).collect();
        let shares: f64 = bins.iter().map(|&(a, d)| share(a, d)).sum();
        assert!((shares - 1.0).abs() < 1e-9, "{shares}");
        let largest = bins
            .iter()
            .copied()
            .max_by(|&x, &y| share(x.0, x.1).total_cmp(&share(y.0, y.1)));
        assert_eq!(largest, Some((0, 2)));
        assert!((first[i("fix")] - share(0, 2) * PI as f64 / 2.0).abs() < 1e-6);
        assert!((first[i("high")] - (0..4).map(|a| share(a, 2)).sum::<f64>()).abs() < 1e-9);
        let off = |d: usize| share(2, d) + share(3, d);
        assert!((first[i("wrong")] - (0..3).map(off).sum::<f64>()).abs() < 1e-9);
        assert!(first[i("damage")] > 0.0 && (first[i("damage")] - off(0)).abs() < 1e-9);
        assert!(first[i("tail")] > 0.0 && first[i("tail_wrong")] <= first[i("tail")]);
        // the same stroke again: the share of its sweep within the band where the first one's
        // weight was at least a half (about two thirds of a Gaussian's weight out to 3 widths)
        assert!(repeated[i("repeat")] > 0.6, "{}", repeated[i("repeat")]);
        let others = |x: &Features| -> Vec<f64> {
            (0..x.len())
                .filter(|&k| k != i("repeat"))
                .map(|k| x[k])
                .collect()
        };
        assert_eq!(others(&first), others(&repeated));
        // a stroke 45 px below the previous one sweeps little of what it swept
        let low = build(&below).unwrap();
        let apart = again.features(1, &below, &low)[i("repeat")];
        assert!(apart < 0.2 * repeated[i("repeat")], "{apart}");
    }

    /// The effect model's terms are the same whether the footprints visit every scored pixel
    /// (as the ranker's features need) or only those where the target has hair (the effect
    /// model's own), before and after a stroke is chosen: the frame's target lacks hair at the
    /// bottom, which strokes reaching there sweep.
    #[test]
    fn the_effect_model_needs_only_the_pixels_where_the_target_has_hair() {
        let mut f = frame();
        f.target_mask = Mask::from_fn(W, H, |_, y| y < 70);
        f.difference = DifferenceMap::compute(
            &f.current,
            &f.mask,
            &f.target,
            &f.target_mask,
            MismatchRule::Max,
        );
        let input = input(&f, StrokeLab::new(&build, &ANYWHERE), 1);
        let lab = input.lab.unwrap();
        let built: Vec<(Selection, Stroke)> =
            selections(pool::candidates(&input, &PoolOptions::default()))
                .into_iter()
                .filter_map(|s| lab.stroke(&s).map(|stroke| (s, stroke)))
                .collect();
        let effect = PredictiveOptions::default().effect;
        let mut full = Prediction::new(&input, effect.clone(), Some(Ranker::committed()), &[], 1);
        let mut own = Prediction::new(&input, effect, None, &[], 1);
        own.prepare(&built);
        let i = |name: &str| rank::FEATURES.iter().position(|f| *f == name).unwrap();
        let terms = |p: &mut Prediction, k: usize| {
            let x = p.features(k, &built[k].0, &built[k].1);
            (x[i("turned")], x[i("vacated")], x[i("lack")])
        };
        let mut lacking = 0;
        for round in 0..2 {
            for k in 0..built.len() {
                let (a, b) = (terms(&mut full, k), terms(&mut own, k));
                assert_eq!((a.0, a.1), (b.0, b.1), "candidate {k}, round {round}");
                lacking += usize::from(a.2 > 0.0);
                assert_eq!(b.2, 0.0, "the effect model's footprints skip that hair");
            }
            // the effect model's choice, on both
            let scores: Vec<f64> = (0..built.len())
                .map(|k| own.after(&[], k, &built[k].0, &built[k].1).unwrap())
                .collect();
            let best = (0..built.len())
                .min_by(|&a, &b| scores[a].total_cmp(&scores[b]))
                .unwrap();
            full.chosen(best, &built[best].0, &built[best].1);
            own.chosen(best, &built[best].0, &built[best].1);
        }
        assert!(lacking > 0, "some candidates sweep hair the target lacks");
    }

    /// The memory hands over one iteration's answer when the next iteration (seed) asks; the
    /// answers within one iteration replace each other.
    #[test]
    fn predictive_remembers_the_strokes_of_the_iteration_before() {
        let stroke = |x: f64| Stroke {
            path: vec![Vec2::new(x, 0.0), Vec2::new(x, 10.0)],
            ..Stroke::default()
        };
        let mut memory = Memory::default();
        assert!(memory.previous(1).is_empty());
        memory.chose(vec![stroke(1.0)]);
        memory.chose(vec![stroke(1.0), stroke(2.0)]);
        assert!(memory.previous(1).is_empty(), "the same iteration");
        assert_eq!(memory.previous(2), &[stroke(1.0), stroke(2.0)]);
        memory.chose(vec![stroke(3.0)]);
        assert_eq!(memory.previous(2), &[stroke(1.0), stroke(2.0)]);
        assert_eq!(memory.previous(3), &[stroke(3.0)]);
        // the selector fills it with the strokes of its choice
        let f = frame();
        let input = input(&f, StrokeLab::new(&build, &ANYWHERE), 1);
        let mut selector = Predictive::new(PredictiveOptions::default());
        let chosen = selector.select(&input).unwrap();
        let next = SelectionInput { seed: 6, ..input };
        assert_eq!(
            selector.memory.previous(next.seed),
            &[build(&chosen[0]).unwrap()]
        );
    }

    #[test]
    fn without_the_pipeline_the_selectors_say_so_and_the_oracle_needs_a_rehearsing_world() {
        let f = frame();
        let mut no_lab = input(&f, StrokeLab::new(&build, &ANYWHERE), 1);
        no_lab.lab = None;
        let mut p = Predictive::new(PredictiveOptions::default());
        let e = p.select(&no_lab).unwrap_err().to_string();
        assert!(e.contains("pipeline"), "{e}");
        let mut o = Oracle {
            options: OracleOptions::default(),
        };
        let with_lab = input(&f, StrokeLab::new(&build, &ANYWHERE), 1);
        let e = o.select(&with_lab).unwrap_err().to_string();
        assert!(e.contains("rehearse"), "{e}");
        let registered = plugins();
        let caps = |name: &str| {
            registered
                .iter()
                .find(|p| p.info.name == name)
                .unwrap()
                .capabilities
                .rehearsal
        };
        assert!(caps("oracle") && !caps("predictive"));
    }
}
