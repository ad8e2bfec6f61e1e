//! The data of selector `predictive`'s two models, from the simulator (one example for both:
//! every example is one more binary for the test build to link). Run from the repository root:
//!
//!     cargo run --release -p hairloop --example fit_predictive -- effect
//!     cargo run --release -p hairloop --example fit_predictive -- ranker-data OUT.csv TRIALS SEED effect|ranker RANDOM_SHARE
//!
//! `effect` fits the stroke-effect model (plugins/predictive/src/effect.rs) and measures it on
//! held-out trials; it writes the parameters and the figures to
//! plugins/predictive/model/stroke_effect.json. `ranker-data` writes the data the learned
//! ranker (plugins/predictive/src/rank.rs) is fitted on by plugins/predictive/model/train_ranker.py.
//!
//! The effect model's data: paper-table1's setting (world `sim` natural → part-5-5, perception by strand_net)
//! with experiment seed 1000 — trials the experiments never run — where each iteration combs
//! one candidate drawn at random from `predictive`'s own pool (so the model is fitted on the
//! strokes it must rank). Per stroke: the pixels near it (their perceived current and target
//! orientation, as the planner sees them) and the observed change of the perceived score over
//! that iteration. Trials 0–15 fit (a grid search minimising the squared error of the predicted
//! change of the score), trials 16–23 are held out.

use hairloop::config;
use hairloop::record::IterationRecord;
use hairloop::registry::Registry;
use hairloop::stats;
use hairloop::trial::{run_trial, TrialEnv, TrialJob};
use hairloop_api::{
    derive_seed, Factory, NoOptions, Plugin, PluginInfo, Selection, SelectionInput, StageError,
    StageKind, StrandSelector, Stroke,
};
use hairloop_predictive::effect::{self, EffectParams, Pixels, Touch};
use hairloop_predictive::pool::{self, PoolOptions};
use hairloop_predictive::rank::{self, Ranker, FEATURES};
use hairloop_predictive::{Judge, Memory, Prediction};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

const TRIALS: u32 = 24;
const FIT_TRIALS: u32 = 16;
const SEED: u64 = 1000;
/// The grid's widest reach, so one footprint serves every parameter set.
const MAX_WIDTH: f64 = 16.0;
const MAX_TAIL: f64 = 60.0;

/// What one combed stroke left to fit on.
struct Sample {
    touches: Vec<Touch>,
    current: Vec<f32>,
    target: Vec<f32>,
    scored: Vec<bool>,
    /// Scored pixels of the whole map: the score is their mean.
    scored_px: f64,
    score: f64,
    directed: bool,
    /// The scored pixels near the combed strand's old place where the target has no hair:
    /// (distance, difference there).
    lay: Vec<(Touch, f32)>,
}

impl Sample {
    fn predicted(&self, p: &EffectParams) -> f64 {
        let (mut sum, n) = (0.0, self.touches.len());
        for k in 0..n {
            if !self.scored[k] {
                continue;
            }
            let t = &self.touches[k];
            // what the plugin's footprint at these parameters would not visit
            if t.distance as f64 > p.reach_px() || t.beyond as f64 > p.tail_reach_px() {
                continue;
            }
            let before =
                hairloop_api::angular_distance(self.current[k], self.target[k], self.directed);
            let after = hairloop_api::angular_distance(
                effect::turned(self.current[k], t.heading, p.weight(t), self.directed),
                self.target[k],
                self.directed,
            );
            sum += (after - before) as f64;
        }
        let vacated: f64 = self
            .lay
            .iter()
            .filter(|(t, _)| t.distance as f64 <= p.reach_px())
            .map(|(t, v)| -(p.vacated(t) as f64) * (*v as f64 - self.score))
            .sum();
        (sum + vacated) / self.scored_px
    }
}

/// Selector `effect-probe`: a random candidate of `predictive`'s pool, its neighbourhood kept.
struct Probe {
    samples: Arc<Mutex<Vec<Sample>>>,
}

/// `predictive`'s pool for this step, each candidate built into its stroke, those the
/// trajectory's checks pass.
fn checked_pool(input: &SelectionInput<'_>) -> Vec<(Selection, Stroke)> {
    let lab = input.lab.expect("the pipeline offers its lab");
    pool::candidates(input, &PoolOptions::default())
        .into_iter()
        .filter_map(|c| lab.stroke(&c.selection).map(|s| (c.selection, s)))
        .filter(|(_, s)| lab.check(s).is_ok())
        .collect()
}

impl StrandSelector for Probe {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(input.seed, "effect-probe"));
        let mut built = checked_pool(input);
        if built.is_empty() {
            return Ok(Vec::new());
        }
        let (selection, stroke) = built.swap_remove(rng.gen_range(0..built.len()));
        let hair = &input.hair;
        let (w, h) = (
            hair.difference.values.width(),
            hair.difference.values.height(),
        );
        let widest = EffectParams {
            amplitude: 1.0,
            width_px: MAX_WIDTH,
            tail_px: MAX_TAIL,
            vacate: 1.0,
        };
        let values = hair.difference.values.data();
        // only pixels whose difference is scored can count
        let finite: Vec<bool> = values.iter().map(|v| v.is_finite()).collect();
        let finite = Pixels::of(&finite, w, h);
        let touches =
            effect::footprint(&stroke, &finite, widest.reach_px(), widest.tail_reach_px());
        let target_mask = hair.target.mask.data();
        let lay = match hairloop_predictive::combed_strand(input, selection.root) {
            Some(s) => effect::footprint(
                &hairloop_api::Stroke {
                    path: s.points,
                    ..Default::default()
                },
                &finite,
                widest.reach_px(),
                0.0,
            ),
            None => Vec::new(),
        };
        let lay = lay
            .into_iter()
            .filter(|t| {
                let i = t.pixel as usize;
                values[i].is_finite() && !target_mask[i]
            })
            .map(|t| (t, values[t.pixel as usize]))
            .collect();
        let at = |g: &[f32]| touches.iter().map(|t| g[t.pixel as usize]).collect();
        let sample = Sample {
            current: at(hair.current.field.angle.data()),
            target: at(hair.target.field.angle.data()),
            scored: touches
                .iter()
                .map(|t| {
                    let i = t.pixel as usize;
                    values[i].is_finite() && target_mask[i]
                })
                .collect(),
            scored_px: values.iter().filter(|v| v.is_finite()).count() as f64,
            score: hair.difference.score,
            directed: hair.difference.directed,
            lay,
            touches,
        };
        self.samples.lock().unwrap().push(sample);
        Ok(vec![selection])
    }
}

/// The stroke's sample and the observed change of the score over its iteration.
fn trial_data(
    exp: &config::Experiment,
    samples: &Arc<Mutex<Vec<Sample>>>,
    trial: u32,
) -> Vec<(Sample, f64)> {
    let records = run_probe_trial(exp, trial);
    let mut mine: Vec<Sample> = std::mem::take(&mut *samples.lock().unwrap());
    mine.reverse();
    let mut out = Vec::new();
    for w in records.windows(2) {
        if w[0].regions == 0 || w[0].strokes_planned == 0 {
            continue; // the selector was not asked, or found nothing
        }
        let sample = mine.pop().expect("one sample per stroke planned");
        if w[0].strokes_executed == 1 {
            out.push((sample, w[1].score - w[0].score));
        }
    }
    out
}

#[derive(serde::Serialize)]
struct Figures {
    strokes: usize,
    pearson_r: f64,
    spearman_rho: f64,
    mae: f64,
    rmse: f64,
    /// RMSE of predicting every stroke's change as the fit trials' mean change.
    rmse_of_the_mean: f64,
    mean_observed: f64,
    mean_predicted: f64,
}

fn figures(data: &[(Sample, f64)], p: &EffectParams, mean_change: f64) -> Figures {
    let pred: Vec<f64> = data.iter().map(|(s, _)| s.predicted(p)).collect();
    let obs: Vec<f64> = data.iter().map(|(_, o)| *o).collect();
    let n = obs.len() as f64;
    let err = |f: &dyn Fn(usize) -> f64| (0..obs.len()).map(f).sum::<f64>() / n;
    Figures {
        strokes: obs.len(),
        pearson_r: stats::pearson(&pred, &obs).unwrap_or(f64::NAN),
        spearman_rho: stats::spearman(&pred, &obs).unwrap_or(f64::NAN),
        mae: err(&|i| (pred[i] - obs[i]).abs()),
        rmse: err(&|i| (pred[i] - obs[i]).powi(2)).sqrt(),
        rmse_of_the_mean: err(&|i| (mean_change - obs[i]).powi(2)).sqrt(),
        mean_observed: obs.iter().sum::<f64>() / n,
        mean_predicted: pred.iter().sum::<f64>() / n,
    }
}

/// The built-in plugins and one more selector, `name`, made by `make`: the probe.
fn with_probe(
    name: &str,
    doc: &str,
    make: impl Fn() -> Box<dyn StrandSelector> + Send + Sync + 'static,
) -> Registry {
    let mut registry = Registry::builtin();
    registry
        .add(Plugin::new::<NoOptions, dyn StrandSelector>(
            PluginInfo::new(name, StageKind::Selector, doc, "0"),
            Factory::Selector,
            move |_, _| Ok(make()),
        ))
        .expect("a name no built-in plugin has");
    registry
}

/// paper-table1's setting with experiment seed `seed` and one method combed by `registry`'s
/// probe `selector`.
fn probe_experiment(seed: u64, selector: &str, registry: &Registry) -> config::Experiment {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../experiments/paper-table1.toml");
    let text = std::fs::read_to_string(&file).expect("experiments/paper-table1.toml");
    let methods = text.find("[[method]]").expect("paper-table1 has methods");
    let text = format!(
        "{}[[method]]\nname = \"probe\"\nselector = \"{selector}\"\n",
        text[..methods]
            .replace("seed = 1\n", &format!("seed = {seed}\n"))
            .replace("baseline = \"random\"", "")
    );
    config::load_str(&file, &text, &[], registry).unwrap_or_else(|e| panic!("{e}"))
}

/// Trial `trial` of `exp`'s one method, run to the end: its iterations' records.
fn run_probe_trial(exp: &config::Experiment, trial: u32) -> Vec<IterationRecord> {
    let env = TrialEnv {
        experiment: exp,
        registry: &exp.registry,
        run_dir: None,
        cancel: Arc::new(AtomicBool::new(false)),
        session: hairloop::supervise::Session::new(&exp.settings.safety, None),
    };
    let job = TrialJob {
        method: 0,
        trial,
        from: 0,
    };
    let mut records = Vec::new();
    run_trial(&env, &job, &mut |r| {
        records.push(r);
        Ok(())
    })
    .unwrap_or_else(|e| panic!("{e}"));
    eprintln!("trial {trial}");
    records
}

/// The built-in plugins and `effect-probe`, recording into `samples`.
fn effect_registry(samples: &Arc<Mutex<Vec<Sample>>>) -> Registry {
    let samples = samples.clone();
    with_probe(
        "effect-probe",
        "a random candidate of predictive's pool, its neighbourhood recorded",
        move || {
            Box::new(Probe {
                samples: samples.clone(),
            })
        },
    )
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("effect") if args.len() == 1 => fit_effect(),
        Some("ranker-data") if args.len() == 6 => ranker_data(&args[1..]),
        _ => {
            eprintln!(
                "usage: fit_predictive effect\n       fit_predictive ranker-data OUT.csv TRIALS SEED effect|ranker RANDOM_SHARE"
            );
            std::process::exit(2);
        }
    }
}

fn fit_effect() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let exp = probe_experiment(
        SEED,
        "effect-probe",
        &effect_registry(&Arc::new(Mutex::new(Vec::new()))),
    );
    // one trial at a time per thread: each collects its own samples
    let data: Vec<(u32, Vec<(Sample, f64)>)> = (0..TRIALS)
        .into_par_iter()
        .map(|t| {
            let own = Arc::new(Mutex::new(Vec::new()));
            let mut exp = exp.clone();
            exp.registry = effect_registry(&own);
            (t, trial_data(&exp, &own, t))
        })
        .collect();
    let (mut fit, mut held) = (Vec::new(), Vec::new());
    for (t, d) in data {
        if t < FIT_TRIALS {
            fit.extend(d)
        } else {
            held.extend(d)
        }
    }
    let mean_change = fit.iter().map(|(_, o)| o).sum::<f64>() / fit.len() as f64;
    let mut grid = Vec::new();
    for a in (1..=10).map(|k| k as f64 * 0.1) {
        for w in [2.0, 4.0, 6.0, 8.0, 12.0, 16.0] {
            for tail in [0.0, 10.0, 30.0, 60.0] {
                for vacate in [0.0, 0.25, 0.5, 0.75, 1.0] {
                    grid.push(EffectParams {
                        amplitude: a,
                        width_px: w,
                        tail_px: tail,
                        vacate,
                    });
                }
            }
        }
    }
    let sse =
        |p: &EffectParams| -> f64 { fit.iter().map(|(s, o)| (s.predicted(p) - o).powi(2)).sum() };
    let best = grid
        .par_iter()
        .map(|p| (sse(p), p.clone()))
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let (_, p) = best.expect("a grid");
    let out = serde_json::json!({
        "amplitude": p.amplitude,
        "width_px": p.width_px,
        "tail_px": p.tail_px,
        "vacate": p.vacate,
        "fitted_by": "runner/examples/fit_predictive.rs effect",
        "data": format!("paper-table1 setting, experiment seed {SEED}, trials 0-{} fit, {FIT_TRIALS}-{} held out; one random candidate of predictive's pool combed per iteration", FIT_TRIALS - 1, TRIALS - 1),
        "fit": figures(&fit, &p, mean_change),
        "held_out": figures(&held, &p, mean_change),
    });
    let text = serde_json::to_string_pretty(&out).expect("json") + "\n";
    let path = root.join("plugins/predictive/model/stroke_effect.json");
    std::fs::write(&path, &text).expect("write the model");
    println!("{text}");
}

/// Selector `ranker-probe`: records every candidate of `predictive`'s pool that the checks pass
/// — its features as the planner sees them, the ground truth before and after rehearsing it
/// alone (the oracle's judgement) — and combs a random candidate in a share of the iterations,
/// the judge's choice (the effect model's or the committed ranker's) in the others: the data
/// holds the states a planner meets and the strokes it ranks.
struct RankerProbe {
    trial: u32,
    by_ranker: bool,
    /// The share of iterations combing a random candidate instead of the judge's choice.
    random_share: f64,
    iteration: usize,
    /// What it chose before (the `repeat` feature's), kept as `predictive` keeps it.
    memory: Memory,
    rows: Arc<Mutex<String>>,
}

impl StrandSelector for RankerProbe {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let iteration = self.iteration;
        self.iteration += 1;
        let lab = input.lab.expect("the pipeline offers its lab");
        let previous = self.memory.previous(input.seed);
        let built = checked_pool(input);
        if built.is_empty() {
            self.memory.chose(Vec::new());
            return Ok(Vec::new());
        }
        let no_rehearsal = || StageError::runtime("world `sim` rehearses");
        let before = lab.rehearse(&[]).ok_or_else(no_rehearsal)??;
        // with the ranker the judge works out every feature in full; the probe judges itself
        let ranker = Some(Ranker::committed());
        let mut judge = Prediction::new(input, EffectParams::default(), ranker, previous, 1);
        judge.prepare(&built);
        let mut rows = String::new();
        let mut best = (f64::INFINITY, 0);
        for (i, (selection, stroke)) in built.iter().enumerate() {
            let features = judge.features(i, selection, stroke);
            let judged = rank::judged(self.by_ranker.then(Ranker::committed), &features);
            if judged < best.0 {
                best = (judged, i);
            }
            let after = lab
                .rehearse(std::slice::from_ref(stroke))
                .ok_or_else(no_rehearsal)??;
            write!(rows, "{},{iteration},{i}", self.trial).unwrap();
            for f in features {
                // every digit: the trees split some features at 1e-6
                write!(rows, ",{f:e}").unwrap();
            }
            writeln!(rows, ",{before:.7},{after:.7}").unwrap();
        }
        self.rows.lock().unwrap().push_str(&rows);
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(input.seed, "ranker-probe"));
        let pick = if rng.gen_bool(1.0 - self.random_share) {
            best.1
        } else {
            rng.gen_range(0..built.len())
        };
        self.memory.chose(vec![built[pick].1.clone()]);
        Ok(vec![built[pick].0.clone()])
    }
}

/// The built-in plugins and `ranker-probe`, recording trial `trial` into `rows`.
fn ranker_registry(
    rows: &Arc<Mutex<String>>,
    trial: u32,
    by_ranker: bool,
    random_share: f64,
) -> Registry {
    let rows = rows.clone();
    with_probe(
        "ranker-probe",
        "every candidate of predictive's pool recorded with its rehearsed ground truth",
        move || {
            Box::new(RankerProbe {
                trial,
                by_ranker,
                random_share,
                iteration: 0,
                memory: Memory::default(),
                rows: rows.clone(),
            })
        },
    )
}

/// `ranker-data OUT.csv TRIALS SEED effect|ranker RANDOM_SHARE`: paper-table1's setting with
/// experiment seed SEED (1000, 1001 and 1002 for the committed ranker's three rounds: heads no
/// experiment runs), one CSV row per candidate and iteration (24 trials: ~6 min on 2 cores,
/// ~22 000 rows).
fn ranker_data(args: &[String]) {
    let (out, trials, seed) = (&args[0], &args[1], &args[2]);
    let trials: u32 = trials.parse().expect("TRIALS: a number");
    let seed: u64 = seed.parse().expect("SEED: a number");
    let by_ranker = match args[3].as_str() {
        "effect" => false,
        "ranker" => true,
        other => panic!("the judge combing: `effect` or `ranker`, not `{other}`"),
    };
    let random_share: f64 = args[4]
        .parse()
        .ok()
        .filter(|s| (0.0..=1.0).contains(s))
        .expect("RANDOM_SHARE: a number in [0, 1]");
    let registry = ranker_registry(
        &Arc::new(Mutex::new(String::new())),
        0,
        by_ranker,
        random_share,
    );
    let exp = probe_experiment(seed, "ranker-probe", &registry);
    // one trial per job, each with its own probe
    let per_trial: Vec<String> = (0..trials)
        .into_par_iter()
        .map(|t| {
            let rows = Arc::new(Mutex::new(String::new()));
            let mut exp = exp.clone();
            exp.registry = ranker_registry(&rows, t, by_ranker, random_share);
            run_probe_trial(&exp, t);
            let rows = rows.lock().unwrap();
            rows.clone()
        })
        .collect();
    let mut text = format!(
        "trial,iteration,candidate,{},gt_before,gt_after\n",
        FEATURES.join(",")
    );
    text.extend(per_trial);
    std::fs::write(out, text).unwrap_or_else(|e| panic!("{out}: {e}"));
}
