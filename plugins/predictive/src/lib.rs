//! Strand selectors `predictive` and `oracle`: both draw a pool of candidate target paths
//! ([`pool`]), have the pipeline build each into the stroke it would comb
//! ([`hairloop_api::StrokeLab`]), and choose strokes greedily — the best candidate, then the
//! best given that one, up to the strokes wanted — skipping any the trajectory's checks refuse.
//! They differ in how a candidate is judged:
//!
//! - `predictive` predicts the perceived difference after the stroke with a fitted model of a
//!   comb stroke's effect ([`effect`]) from what a real robot has (the perceived fields and
//!   masks), and updates its predicted field after each choice;
//! - `oracle` rehearses the strokes on a copy of the simulator's true state and measures the
//!   ground-truth difference: simulator only (declared by `Capabilities::rehearsal`, refused
//!   with any other world at `check`), an upper bound on what a planner choosing among the same
//!   candidates could reach.

pub mod effect;
pub mod pool;

use effect::{EffectParams, Scratch};
use hairloop_api::options::group;
use hairloop_api::{
    Capabilities, Factory, Plugin, PluginInfo, Selection, SelectionInput, StageError, StageKind,
    StrandSelector, Stroke, StrokeLab,
};
use pool::PoolOptions;

hairloop_api::options! {
    /// Options of selector `predictive`.
    pub struct PredictiveOptions {
        /// the candidate pool
        candidates: PoolOptions = PoolOptions::default(), group::<PoolOptions>();
        /// the stroke-effect model (defaults: the committed fit, plugins/predictive/model/)
        effect: EffectParams = EffectParams::default(), group::<EffectParams>();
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
             fitted model of a stroke's effect on the perceived field",
            version,
        ),
        Factory::Selector,
        |o, _ctx| Ok(Box::new(Predictive { options: o })),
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

/// Selector `predictive`.
#[derive(Clone, Debug)]
pub struct Predictive {
    pub options: PredictiveOptions,
}

/// Selector `oracle`.
#[derive(Clone, Debug)]
pub struct Oracle {
    pub options: OracleOptions,
}

/// How a candidate stroke is judged: the score expected after it (lower is better), given the
/// strokes already chosen this iteration.
pub trait Judge {
    fn after(&mut self, chosen: &[Stroke], candidate: &Stroke) -> Result<f64, StageError>;
    /// `stroke` was chosen.
    fn chosen(&mut self, stroke: &Stroke);
}

/// The model's prediction: the perceived difference summed over the scored pixels, on a field
/// turned by every stroke chosen so far.
pub struct Prediction {
    params: EffectParams,
    current: Vec<f32>,
    target: Vec<f32>,
    /// Pixels whose difference is scored and compares two orientations (not a hair mismatch).
    scored: Vec<bool>,
    directed: bool,
    width: usize,
    height: usize,
    scratch: Scratch,
}

impl Prediction {
    pub fn new(input: &SelectionInput<'_>, params: EffectParams) -> Prediction {
        let hair = &input.hair;
        let values = hair.difference.values.data();
        let target_mask = hair.target.mask.data();
        Prediction {
            params,
            current: hair.current.field.angle.data().to_vec(),
            target: hair.target.field.angle.data().to_vec(),
            scored: values
                .iter()
                .zip(target_mask)
                .map(|(v, &t)| v.is_finite() && t)
                .collect(),
            directed: hair.difference.directed,
            width: hair.difference.values.width(),
            height: hair.difference.values.height(),
            scratch: Scratch::default(),
        }
    }

    fn touches(&mut self, stroke: &Stroke) -> Vec<effect::Touch> {
        let p = &self.params;
        effect::footprint(
            stroke,
            self.width,
            self.height,
            p.reach_px(),
            p.tail_reach_px(),
            &mut self.scratch,
        )
    }
}

impl Judge for Prediction {
    fn after(&mut self, _: &[Stroke], candidate: &Stroke) -> Result<f64, StageError> {
        let touches = self.touches(candidate);
        Ok(effect::predicted_change(
            &self.params,
            &touches,
            &self.current,
            &self.target,
            &self.scored,
            self.directed,
        ))
    }

    fn chosen(&mut self, stroke: &Stroke) {
        let touches = self.touches(stroke);
        effect::apply(&self.params, &touches, &mut self.current, self.directed);
    }
}

/// The world's rehearsal: the ground-truth score after the chosen strokes and the candidate.
pub struct Rehearsal<'a> {
    lab: StrokeLab<'a>,
}

impl Judge for Rehearsal<'_> {
    fn after(&mut self, chosen: &[Stroke], candidate: &Stroke) -> Result<f64, StageError> {
        let mut strokes = chosen.to_vec();
        strokes.push(candidate.clone());
        self.lab.rehearse(&strokes).unwrap_or_else(|| {
            Err(StageError::input(
                "selector `oracle` needs a world that can rehearse strokes (world `sim`)",
            ))
        })
    }

    fn chosen(&mut self, _: &Stroke) {}
}

fn lab<'a>(input: &SelectionInput<'a>, who: &str) -> Result<StrokeLab<'a>, StageError> {
    input.lab.ok_or_else(|| {
        StageError::runtime(format!(
            "selector `{who}` builds candidate strokes through the pipeline, which this caller \
             does not offer (a plugin library's selector cannot use it)"
        ))
    })
}

/// Greedy choice: up to `input.count` selections, each the candidate the judge expects to leave
/// the lowest score given those before it, among those whose stroke the pipeline can build and
/// the trajectory's checks pass. Ties go to the earlier candidate, so the answer to a larger
/// count begins with the answer to a smaller one.
pub fn choose(
    input: &SelectionInput<'_>,
    lab: &StrokeLab<'_>,
    pool: Vec<Selection>,
    judge: &mut dyn Judge,
) -> Result<Vec<Selection>, StageError> {
    let mut built: Vec<(Selection, Stroke)> = pool
        .into_iter()
        .filter_map(|s| lab.stroke(&s).map(|stroke| (s, stroke)))
        .collect();
    let mut chosen: Vec<Stroke> = Vec::new();
    let mut out = Vec::new();
    while out.len() < input.count && !built.is_empty() {
        let mut ranked = Vec::with_capacity(built.len());
        for (i, (_, stroke)) in built.iter().enumerate() {
            ranked.push((judge.after(&chosen, stroke)?, i));
        }
        ranked.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let mut leaving = Vec::new();
        let mut pick = None;
        for &(_, i) in &ranked {
            leaving.push(i);
            if lab.check(&built[i].1).is_ok() {
                pick = Some(i);
                break;
            }
        }
        leaving.sort_unstable_by(|a, b| b.cmp(a));
        let mut picked = None;
        for i in leaving {
            let candidate = built.remove(i);
            if Some(i) == pick {
                picked = Some(candidate);
            }
        }
        let Some((selection, stroke)) = picked else {
            break; // every remaining candidate is refused
        };
        judge.chosen(&stroke);
        chosen.push(stroke);
        out.push(selection);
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
        let mut judge = Prediction::new(input, self.options.effect.clone());
        choose(input, &lab, pool, &mut judge)
    }
}

impl StrandSelector for Oracle {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let lab = lab(input, "oracle")?;
        let pool = selections(pool::candidates(input, &self.options.candidates));
        choose(input, &lab, pool, &mut Rehearsal { lab })
    }
}
