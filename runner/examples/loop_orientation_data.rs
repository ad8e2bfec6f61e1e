//! Training and held-out frames for the strand-map network (`plugins/onnx/model/strand_net/`)
//! from the states a closed loop leaves: each loop is one trial of paper-table1's pipeline
//! (segmenter `sim` closed 9, landmarks, trace smoothing 3, arm `sim`) on its own mannequin and
//! look (`hairloop_sim::variety`, the same draws as the simulator's `orientation_data`, with a
//! target on another head, 15 % on its own), a selector drawn from root-centric, random, random-at-root,
//! random-in-region and predictive, and perception drawn from the world's true orientation, the
//! Gabor bank (paper-table1-gabor's) and strand_net (paper-table1's); a few of its iterations'
//! captures are kept with their ground truth. Scripted combing (`orientation_data combed`) does
//! not leave what a loop leaves: a quarter of the loop's hair is crossing strands from its first
//! iterations, and 5–7 % of strand_net's pixels have the wrong root → tip sign there
//! (`plugins/onnx/model/strand_net/README.md`).
//!
//!     cargo run --release -p hairloop --example loop_orientation_data -- SPLIT LOOPS DIR
//!
//! SPLIT is `train` (training styles, layout seeds ≥ 1000 for both heads) or `held-out`
//! (held-out styles, layout seeds 3–999). Writes the files `orientation_data` writes
//! (`hairloop_sim::variety::FrameWriter`); a loop whose trial fails keeps the captures it made
//! and is listed in `meta.json`'s `failed_loops`.

use hairloop::config;
use hairloop::registry::Registry;
use hairloop::trial::{run_trial, TrialEnv, TrialJob};
use hairloop_api::{
    Capabilities, Factory, GroundTruth, Observation, Plugin, PluginInfo, StageError, StageKind,
    World,
};
use hairloop_sim::{variety, SimWorld, WorldOptions};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::any::Any;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

/// Captures kept per loop (drawn among its iterations ≥ 1).
const KEPT: usize = 4;

/// Kept captures: (index, rgb, the truth without its target), index k being the state after k
/// iterations' strokes (capture 0: before any).
type Captures = Arc<Mutex<Vec<(usize, hairloop_api::RgbImage, GroundTruth)>>>;

/// World `sim` that keeps the captures whose index is in `kept`.
struct Recorded {
    world: SimWorld,
    kept: BTreeSet<usize>,
    made: usize,
    captures: Captures,
}

impl World for Recorded {
    fn capture(&mut self) -> Result<Observation, StageError> {
        let obs = self.world.capture()?;
        if self.kept.contains(&self.made) {
            let truth = obs
                .ground_truth
                .as_ref()
                .expect("world `sim` gives ground truth");
            let truth = GroundTruth {
                hair_mask: truth.hair_mask.clone(),
                orientation: truth.orientation.clone(),
                target: None,
            };
            let kept = (self.made, obs.rgb.clone(), truth);
            self.captures.lock().unwrap().push(kept);
        }
        self.made += 1;
        Ok(obs)
    }
    fn target(&mut self, name: Option<&str>) -> Result<Observation, StageError> {
        self.world.target(name)
    }
    fn target_names(&self) -> Vec<String> {
        self.world.target_names()
    }
    fn shared_state(&self) -> Option<Arc<dyn Any + Send + Sync>> {
        self.world.shared_state()
    }
}

/// The built-in plugins and world `sim-recorded`, keeping the captures `kept` in `captures`.
fn recording_registry(captures: &Captures, kept: &[usize]) -> Registry {
    let mut registry = Registry::builtin();
    let shared = captures.clone();
    let kept: BTreeSet<usize> = kept.iter().copied().collect();
    registry
        .add(
            Plugin::new(
                PluginInfo::new(
                    "sim-recorded",
                    StageKind::World,
                    "world `sim`, its captures kept",
                    "0",
                ),
                Factory::World,
                move |o: WorldOptions, ctx| {
                    Ok(Box::new(Recorded {
                        world: SimWorld::new(o, ctx.seed)?,
                        kept: kept.clone(),
                        made: 0,
                        captures: shared.clone(),
                    }) as Box<dyn World>)
                },
            )
            .with_capabilities(Capabilities::scene(Capabilities::SIM_SCENE)),
        )
        .expect("a name no built-in plugin has");
    registry
}

/// One loop's setting, drawn before any loop runs (so the data do not depend on the threads).
struct Loop {
    world: WorldOptions,
    selector: &'static str,
    perception: &'static str,
    iterations: u32,
    /// The experiment's seed (the world's is derived from it, as for any trial 0).
    seed: u64,
    kept: Vec<usize>,
}

fn draw(rng: &mut ChaCha8Rng, held_out: bool) -> Loop {
    let mut world = variety::world(rng, held_out);
    let seeds = if held_out {
        variety::HELD_OUT_HEADS
    } else {
        variety::layout_seeds(false)
    };
    world.hair.layout_seed = rng.gen_range(seeds.clone());
    variety::another_head(rng, &mut world, seeds, 0.15);
    let selector = [
        "root-centric",
        "root-centric",
        "random",
        "random-at-root",
        "random-in-region",
        "predictive",
    ][rng.gen_range(0..6)];
    let perception = ["truth", "truth", "gabor", "strand_net"][rng.gen_range(0..4)];
    let iterations = rng.gen_range(6..=30);
    let mut kept: Vec<usize> = (1..=iterations as usize).collect();
    kept.shuffle(rng);
    kept.truncate(KEPT);
    kept.sort_unstable();
    Loop {
        world,
        selector,
        perception,
        iterations,
        // below 2^62: a TOML integer
        seed: rng.gen_range(0..u64::MAX / 2) % (1 << 62),
        kept,
    }
}

/// The experiment of one loop: paper-table1's file with this loop's world, selector and
/// perception.
fn experiment(root: &Path, l: &Loop, registry: &Registry) -> config::Experiment {
    let read = |name: &str| -> toml::Table {
        let path = root.join("experiments").join(name);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        toml::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"))
    };
    let mut file = read("paper-table1.toml");
    let gabor = read("paper-table1-gabor.toml");
    let mut world = toml::Table::try_from(&l.world).expect("world options as TOML");
    world.insert("kind".into(), "sim-recorded".into());
    file.insert("world".into(), world.into());
    let section = |file: &toml::Table, name: &str| -> toml::Table {
        file[name].as_table().cloned().expect("a section")
    };
    let mut experiment = section(&file, "experiment");
    experiment.insert("trials".into(), 1.into());
    experiment.insert("iterations".into(), (l.iterations as i64).into());
    experiment.insert("seed".into(), (l.seed as i64).into());
    file.insert("experiment".into(), experiment.into());
    match l.perception {
        "gabor" => {
            file.insert("orientation".into(), gabor["orientation"].clone());
        }
        "truth" => {
            let mut perception = section(&file, "perception");
            perception.insert("truth_orientation".into(), true.into());
            file.insert("perception".into(), perception.into());
        }
        _ => {}
    }
    file.remove("report");
    let mut method = toml::Table::new();
    method.insert("name".into(), l.selector.into());
    method.insert("selector".into(), l.selector.into());
    file.insert("method".into(), vec![toml::Value::from(method)].into());
    let text = toml::to_string(&file).expect("the experiment as TOML");
    let path = root.join("experiments/paper-table1.toml");
    config::load_str(&path, &text, &[], registry).unwrap_or_else(|e| panic!("{e}"))
}

/// What one loop left: its kept captures, and its trial's error if it failed.
struct Outcome {
    captures: Vec<(usize, hairloop_api::RgbImage, GroundTruth)>,
    error: Option<String>,
}

fn run_loop(root: &Path, l: &Loop) -> Outcome {
    let captures: Captures = Arc::new(Mutex::new(Vec::new()));
    let registry = recording_registry(&captures, &l.kept);
    let exp = experiment(root, l, &registry);
    let env = TrialEnv {
        experiment: &exp,
        registry: &registry,
        run_dir: None,
        cancel: Arc::new(AtomicBool::new(false)),
        session: hairloop::supervise::Session::new(&exp.settings.safety, None),
    };
    let job = TrialJob {
        method: 0,
        trial: 0,
        from: 0,
    };
    let error = run_trial(&env, &job, &mut |_| Ok(())).err();
    let captures = std::mem::take(&mut *captures.lock().unwrap());
    Outcome {
        captures,
        error: error.map(|e| e.to_string()),
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: loop_orientation_data train|held-out LOOPS DIR [CUTICLE_TILT_DEG]";
    let (split, loops, dir, tilt) = match args.as_slice() {
        [s, n, d, tilt @ ..] if ["train", "held-out"].contains(&s.as_str()) && tilt.len() <= 1 => (
            s.clone(),
            n.parse::<usize>().expect(usage),
            PathBuf::from(d),
            // every loop's `hair.cuticle_tilt_deg` (0, the worlds' default, unless given)
            tilt.first().map_or(0.0, |t| t.parse::<f64>().expect(usage)),
        ),
        _ => panic!("{usage}"),
    };
    let held_out = split == "held-out";
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    // streams of their own: no loop repeats a frame of `orientation_data`'s splits
    let mut rng = ChaCha8Rng::seed_from_u64(if held_out { 12 } else { 11 });
    let mut settings: Vec<Loop> = (0..loops).map(|_| draw(&mut rng, held_out)).collect();
    for l in &mut settings {
        l.world.hair.cuticle_tilt_deg = tilt;
    }
    let done = std::sync::atomic::AtomicUsize::new(0);
    let outcomes: Vec<Outcome> = settings
        .par_iter()
        .map(|l| {
            let outcome = run_loop(&root, l);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            eprintln!(
                "{split} {n}/{loops}: {} → {}, {} with {} perception, {} iterations",
                l.world.initial, l.world.target, l.selector, l.perception, l.iterations
            );
            outcome
        })
        .collect();
    let mut out = variety::FrameWriter::create(&dir).expect("create DIR and its files");
    let mut failed = Vec::new();
    for (i, (l, outcome)) in settings.iter().zip(&outcomes).enumerate() {
        if let Some(e) = &outcome.error {
            eprintln!("loop {i} (experiment seed {}) ended early: {e}", l.seed);
            failed.push(serde_json::json!({ "loop": i, "experiment_seed": l.seed, "error": e }));
        }
        for (k, rgb, truth) in &outcome.captures {
            let head = if l.world.target_view.same_head {
                "its own head"
            } else {
                "another head"
            };
            let meta = serde_json::json!({
                "loop": i,
                "experiment_seed": l.seed,
                "layout_seed": l.world.hair.layout_seed,
                "strands": l.world.hair.strands,
                "what": format!(
                    "initial {} looped {k} of {} iterations towards {} on {head} ({}, {} perception)",
                    l.world.initial, l.iterations, l.world.target, l.selector, l.perception
                ),
            });
            out.push(rgb, truth, meta).expect("write a frame");
        }
    }
    eprintln!("{} of {loops} loops ended early", failed.len());
    out.finish(
        &format!("loop-{split}"),
        serde_json::json!({ "failed_loops": failed }),
    )
    .expect("write meta.json");
}
