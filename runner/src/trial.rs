//! One trial of one method: the closed loop of docs/design.md §1, iteration after iteration.

use crate::config::{Experiment, KeyPath, MethodConfig};
use crate::pipeline::act;
use crate::record::folder::RunFolder;
use crate::record::panels::{self, PanelRecord};
use crate::record::{IterationRecord, StrokeRecord, Timing};
use crate::registry::Registry;
use crate::supervise::{Decision, Review, Session};
use hairloop_api::{
    derive_seed, Arm, Observation, StageContext, StageError, StageKind, StrandSelector, Trajectory,
    World,
};
use hairloop_perceive::{ground_truth_scores, perceive, PerceptionStages, Target};
use hairloop_trajectory::ArmAt;
use std::any::Any;
use std::fmt;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

/// Which trial to run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TrialJob {
    pub method: usize,
    pub trial: u32,
    /// The first iteration to run. 0 replays what the journal holds (the loop is deterministic
    /// in a simulator); a resumed trial with a real head or arm goes on from the state the head
    /// is in instead, so no stroke is combed twice.
    pub from: u32,
}

/// The seed of a (method, trial): from the experiment seed, the method's name and the trial.
pub fn trial_seed(experiment_seed: u64, method: &str, trial: u32) -> u64 {
    derive_seed(experiment_seed, &format!("{method}/{trial}"))
}

/// The world's seed depends on the trial only, so every method of trial k starts from the same
/// hair and target (a paired comparison); execution noise and choices differ per method.
pub fn world_seed(experiment_seed: u64, trial: u32) -> u64 {
    derive_seed(experiment_seed, &format!("world/{trial}"))
}

/// Where and why a trial failed.
#[derive(Debug)]
pub struct TrialError {
    pub method: String,
    pub trial: u32,
    pub iteration: Option<u32>,
    pub stage: &'static str,
    pub error: StageError,
}

impl fmt::Display for TrialError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "method `{}`, trial {}", self.method, self.trial)?;
        if let Some(i) = self.iteration {
            write!(f, ", iteration {i}")?;
        }
        write!(f, ", {}: {}", self.stage, self.error)
    }
}

impl TrialError {
    pub fn interrupted(&self) -> bool {
        self.error == StageError::Interrupted
    }

    /// Whether running the trial again can get further: not when its input or options are at
    /// fault, since the loop is deterministic and would fail at the same place.
    pub fn resumable(&self) -> bool {
        !matches!(
            self.error,
            StageError::Input(_) | StageError::Options { .. }
        )
    }
}

/// What a trial needs from the run.
pub struct TrialEnv<'a> {
    pub experiment: &'a Experiment,
    pub registry: &'a Registry,
    /// The run folder; `None` writes nothing but records (tests).
    pub run_dir: Option<RunFolder>,
    pub cancel: Arc<AtomicBool>,
    /// The session's caps and who is asked before the arm moves.
    pub session: Session,
}

struct Stages {
    world: Box<dyn World>,
    perception: PerceptionStages,
    selector: Box<dyn StrandSelector>,
    arm: Box<dyn Arm>,
}

/// How far the arm may stand, and turn, from where an iteration's moves were checked from once
/// the operator (`--confirm`) has said yes (two readings of the standing arm): a reading's
/// noise, not a move by hand.
const MOVED_WHILE_DECIDING_M: f64 = 0.005;
const TURNED_WHILE_DECIDING_DEG: f64 = 3.0;

/// Runs one trial from its start, handing each finished iteration to `emit` in order. The loop
/// is deterministic, so `--resume` re-runs an unfinished trial and drops the iterations its
/// journal already holds.
pub fn run_trial(
    env: &TrialEnv<'_>,
    job: &TrialJob,
    emit: &mut dyn FnMut(IterationRecord) -> Result<(), String>,
) -> Result<(), TrialError> {
    let exp = env.experiment;
    let method: &MethodConfig = &exp.file.methods[job.method];
    let seed = trial_seed(exp.file.experiment.seed, &method.name, job.trial);
    let fail = |iteration: Option<u32>, stage: &'static str| {
        move |error: StageError| TrialError {
            method: method.name.clone(),
            trial: job.trial,
            iteration,
            stage,
            error,
        }
    };
    let output_dir = env
        .run_dir
        .as_ref()
        .map(|run| run.trial(&method.name, job.trial));
    if let Some(dir) = &output_dir {
        std::fs::create_dir_all(dir).map_err(|e| {
            fail(None, "output")(StageError::runtime(format!("{}: {e}", dir.display())))
        })?;
    }
    let mut stages = build_stages(env, method, job.trial, seed, output_dir.clone())
        .map_err(|(kind, e)| fail(None, kind.name())(e))?;
    // A panic in a stage is an error like any other: the arm must still be stopped.
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        run_iterations(env, method, job, seed, &mut stages, output_dir, emit)
    }))
    .unwrap_or_else(|panic| {
        let what = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic".into());
        Err(fail(None, "trial loop")(StageError::runtime(format!(
            "panicked: {what} (a bug: please report it)"
        ))))
    });
    match result {
        Ok(()) => Ok(()),
        // Whatever went wrong, the arm stops before the error travels on; if it cannot be
        // stopped, that is what the user must hear first.
        Err(first) => match stages.arm.stop() {
            Ok(()) => Err(first),
            Err(e) => Err(fail(first.iteration, "arm (STOP)")(StageError::runtime(
                format!("STOP failed ({e}) after: {first} — the arm may still be moving"),
            ))),
        },
    }
}

/// Builds every stage a run builds — each method's, as its trial 0 would — and drops them:
/// models are loaded, files opened, devices found; nothing is written and nothing moves. What
/// fails is returned at the key path of the stage's table. The world is the experiment's, the
/// same for every method, so it is built once (world `sim` settles its hair when built).
pub fn probe_stages(exp: &Experiment) -> Vec<(KeyPath, StageError)> {
    let env = TrialEnv {
        experiment: exp,
        registry: &exp.registry,
        run_dir: None,
        cancel: Arc::new(AtomicBool::new(false)),
        session: Session::new(&exp.settings.safety, None),
    };
    if exp.file.methods.is_empty() {
        return Vec::new();
    }
    let mut world = match build_world(&env, 0, None) {
        Ok(world) => world,
        Err(e) => return vec![(exp.stage_key(0, StageKind::World), e)],
    };
    let mut problems: Vec<(KeyPath, StageError)> = Vec::new();
    // a trial captures once per iteration and once more at the end
    let needed = exp.file.experiment.iterations as usize + 1;
    let shown = show_world(world.as_mut(), needed);
    if let Err(e) = &shown {
        problems.push((exp.stage_key(0, StageKind::World), e.clone()));
    }
    if let Some(n) = world.captures().filter(|&n| n < needed) {
        problems.push((
            exp.stage_key(0, StageKind::World),
            StageError::input(format!(
                "the world can give a trial {n} captures (a recorded session's frames), and a \
                 trial of {} iterations takes {needed}: record more frames or run fewer \
                 iterations",
                exp.file.experiment.iterations
            )),
        ));
    }
    for (i, method) in exp.file.methods.iter().enumerate() {
        let seed = trial_seed(exp.file.experiment.seed, &method.name, 0);
        // each method's stages are dropped before the next are built: an arm may own a device
        let found = build_method_stages(&env, method, seed, None, world.shared_state()).and_then(
            |(mut perception, _, _)| match &shown {
                Ok(shown) => shown.perceived_by(&mut perception),
                Err(_) => Ok(()),
            },
        );
        if let Err((kind, e)) = found {
            let key = exp.stage_key(i, kind);
            if !problems.iter().any(|(k, _)| *k == key) {
                problems.push((key, e));
            }
        }
    }
    problems
}

/// What `check` can look at without acting on anything: the target when the world holds it
/// (`World::target_is_stored`), and a recorded session's frames, every one a trial reads.
struct Shown {
    target: Option<Observation>,
    first_frame: Option<Observation>,
}

/// Reads what the world holds (see [`Shown`]), at most `captures` frames; an unreadable frame
/// is the world's problem.
fn show_world(world: &mut dyn World, captures: usize) -> Result<Shown, StageError> {
    let target = match world.target_is_stored() {
        true => Some(world.target(None).map_err(|e| in_what("the target", e))?),
        false => None,
    };
    let mut first_frame = None;
    for _ in 0..world.captures().map_or(0, |n| n.min(captures)) {
        // the world's own error names the capture and its file
        let frame = world.capture()?;
        first_frame.get_or_insert(frame);
    }
    Ok(Shown {
        target,
        first_frame,
    })
}

impl Shown {
    /// The segmenter and aligner on what was shown, as a trial's first perception uses them.
    fn perceived_by(&self, stages: &mut PerceptionStages) -> Result<(), (StageKind, StageError)> {
        let segment = |stages: &mut PerceptionStages, what: &str, obs: &Observation| {
            Target::new(obs.clone(), stages.segmenter.as_mut())
                .map(|_| ())
                .map_err(|e| (StageKind::Segmenter, in_what(what, e)))
        };
        if let Some(target) = &self.target {
            segment(stages, "the target", target)?;
            // with no frame to hand, the target against itself: what it must carry is checked
            let current = self.first_frame.as_ref().unwrap_or(target);
            let what = match &self.first_frame {
                Some(_) => "the target against the first recorded frame",
                None => "the target",
            };
            stages
                .aligner
                .align(target, current)
                .map_err(|e| (StageKind::Aligner, in_what(what, e)))?;
        }
        if let Some(frame) = &self.first_frame {
            segment(stages, "the first recorded frame", frame)?;
        }
        Ok(())
    }
}

/// `e`, said to be about `what` ("the target"), its kind kept.
fn in_what(what: &str, e: StageError) -> StageError {
    match e {
        StageError::Input(m) => StageError::Input(format!("{what}: {m}")),
        StageError::Runtime(m) => StageError::Runtime(format!("{what}: {m}")),
        other => other,
    }
}

fn build_stages(
    env: &TrialEnv<'_>,
    method: &MethodConfig,
    trial: u32,
    seed: u64,
    output_dir: Option<PathBuf>,
) -> Result<Stages, (StageKind, StageError)> {
    let world = build_world(env, trial, output_dir.clone()).map_err(|e| (StageKind::World, e))?;
    let (perception, selector, arm) =
        build_method_stages(env, method, seed, output_dir, world.shared_state())?;
    Ok(Stages {
        world,
        perception,
        selector,
        arm,
    })
}

/// What a stage is built with, `seed` its own.
fn stage_context(
    env: &TrialEnv<'_>,
    seed: u64,
    output_dir: &Option<PathBuf>,
    world_state: Option<Arc<dyn Any + Send + Sync>>,
) -> StageContext {
    StageContext {
        seed,
        base_dir: env.experiment.base_dir.clone(),
        output_dir: output_dir.clone(),
        cancel: env.cancel.clone(),
        world_state,
    }
}

/// The experiment's world in trial `trial`: every method's trial `trial` sees the same one.
fn build_world(
    env: &TrialEnv<'_>,
    trial: u32,
    output_dir: Option<PathBuf>,
) -> Result<Box<dyn World>, StageError> {
    let exp = env.experiment;
    let spec = &exp.file.world;
    let seed = world_seed(exp.file.experiment.seed, trial);
    let ctx = stage_context(env, seed, &output_dir, None);
    env.registry.world(&spec.kind, &spec.options, &ctx)
}

/// A method's stages but the world: perception, selector, arm.
type OnWorld = (PerceptionStages, Box<dyn StrandSelector>, Box<dyn Arm>);

/// A method's stages but the world, on the world's shared state (the simulator's arm moves
/// the simulator's hair).
fn build_method_stages(
    env: &TrialEnv<'_>,
    method: &MethodConfig,
    seed: u64,
    output_dir: Option<PathBuf>,
    world_state: Option<Arc<dyn Any + Send + Sync>>,
) -> Result<OnWorld, (StageKind, StageError)> {
    let specs = env.experiment.stages_for(method);
    let c = |kind: StageKind| {
        let own = derive_seed(seed, kind.name());
        stage_context(env, own, &output_dir, world_state.clone())
    };
    let r = env.registry;
    let (seg, ali, ori, sel, arm) = (
        specs.segmenter,
        specs.aligner,
        specs.orientation,
        specs.selector,
        specs.arm,
    );
    let segmenter = r
        .segmenter(&seg.kind, &seg.options, &c(StageKind::Segmenter))
        .map_err(|e| (StageKind::Segmenter, e))?;
    let aligner = r
        .aligner(&ali.kind, &ali.options, &c(StageKind::Aligner))
        .map_err(|e| (StageKind::Aligner, e))?;
    let orientation = r
        .orientation(&ori.kind, &ori.options, &c(StageKind::Orientation))
        .map_err(|e| (StageKind::Orientation, e))?;
    let selector = r
        .selector(&sel.kind, &sel.options, &c(StageKind::Selector))
        .map_err(|e| (StageKind::Selector, e))?;
    let arm = r
        .arm(&arm.kind, &arm.options, &c(StageKind::Arm))
        .map_err(|e| (StageKind::Arm, e))?;
    let perception = PerceptionStages {
        segmenter,
        aligner,
        orientation,
    };
    Ok((perception, selector, arm))
}

fn ms(since: Instant) -> f64 {
    since.elapsed().as_secs_f64() * 1000.0
}

fn run_iterations(
    env: &TrialEnv<'_>,
    method: &MethodConfig,
    job: &TrialJob,
    seed: u64,
    stages: &mut Stages,
    output_dir: Option<PathBuf>,
    emit: &mut dyn FnMut(IterationRecord) -> Result<(), String>,
) -> Result<(), TrialError> {
    let exp = env.experiment;
    let iterations = exp.file.experiment.iterations;
    let save_images = exp.file.output.save_images && output_dir.is_some();
    let fail = |iteration: Option<u32>, stage: &'static str| {
        move |error: StageError| TrialError {
            method: method.name.clone(),
            trial: job.trial,
            iteration,
            stage,
            error,
        }
    };
    let target_obs = stages
        .world
        .target(None)
        .map_err(fail(None, "world (target)"))?;
    let mut target = Target::new(target_obs, stages.perception.segmenter.as_mut())
        .map_err(fail(None, "segmenter (target)"))?;
    let cancelled = || env.cancel.load(std::sync::atomic::Ordering::Relaxed);
    let mut panels = match &env.run_dir {
        // a trial going on from a journaled iteration has no initial state to show
        Some(run) if exp.file.report.panels && job.trial == 0 && job.from == 0 => Some(
            Panels::new(run.panels(&method.name, job.trial), stages)
                .map_err(|(stage, e)| fail(None, stage)(e))?,
        ),
        _ => None,
    };

    // the last pose the arm was sent to in this trial: where an iteration's first move starts
    // when the arm cannot tell where it stands
    let mut sent_to: Option<hairloop_api::Pose> = None;
    for i in job.from..=iterations {
        let fail = |stage| fail(Some(i), stage);
        if cancelled() {
            return Err(fail("interrupt")(StageError::Interrupted));
        }
        let mut timing = Timing::default();
        let t = Instant::now();
        let current = stages.world.capture().map_err(fail("world"))?;
        timing.capture_ms = ms(t);

        let t = Instant::now();
        let seen = perceive(
            &current,
            &mut target,
            &mut stages.perception,
            &exp.file.perception,
        )
        .map_err(fail("perception"))?;
        timing.perceive_ms = ms(t);
        let truth = ground_truth_scores(&current, &seen, &exp.file.perception);
        let mut record = IterationRecord {
            method: method.name.clone(),
            trial: job.trial,
            iteration: i,
            seed,
            score: seen.difference.score,
            gt_score: truth.gt_score,
            gt_view_score: truth.gt_view_score,
            gt_region_score: truth.gt_region_score,
            gt_hair_mismatch: truth.hair_mismatch,
            orientation_error_deg: truth.orientation_error_deg,
            orientation_axis_error_deg: truth.axis_error_deg,
            directed: seen.difference.directed,
            mask_px: seen.current_mask.count() as u64,
            mismatched_px: seen.difference.mismatched as u64,
            ..Default::default()
        };

        let last = i == iterations;
        if let Some(p) = panels.as_mut().filter(|_| i == 0 || last) {
            let state = if i == 0 { "initial" } else { "final" };
            p.add(state, i, &current, stages, exp)
                .map_err(|(stage, e)| fail(stage)(e))?;
        }
        let mut pictures = None;
        if !last {
            if cancelled() {
                return Err(fail("interrupt")(StageError::Interrupted));
            }
            let t = Instant::now();
            let iteration_seed = derive_seed(seed, &format!("iteration/{i}"));
            let plan = act::plan(
                &current,
                &seen,
                stages.selector.as_mut(),
                stages.world.as_ref(),
                &exp.settings,
                &exp.file.perception,
                iteration_seed,
            )
            .map_err(fail("planning"))?;
            timing.plan_ms = ms(t);
            record.regions = plan.regions.len() as u32;
            record.candidates = plan.candidates.len() as u32;
            record.strokes_planned = plan.strokes.len() as u32;
            record.fallbacks = plan.fallbacks() as u32;

            // Every stroke is planned and checked before the arm moves at all, the first move
            // from where the arm stands (read back, when it can tell) or was last sent.
            let t = Instant::now();
            let standing = match plan.strokes.is_empty() {
                true => None,
                false => stages.arm.standing().map_err(fail("arm"))?,
            };
            let start = standing
                .map(ArmAt::Standing)
                .or(sent_to.map(ArmAt::AfterStroke));
            let act::Checked {
                outcomes: checked,
                stranded,
            } = act::trajectories(
                &plan.strokes,
                &current,
                &exp.settings,
                iteration_seed,
                start,
                stages.arm.as_ref(),
            );
            timing.trajectory_ms = ms(t);
            if let Some(refusal) = stranded {
                return Err(fail("arm")(StageError::runtime(format!(
                    "no stroke of this iteration can be reached from where the arm stands \
                     ({refusal}); nothing was sent: move the arm clear, then --resume"
                ))));
            }

            // then the operator (--confirm) and the session's caps: all or none of them moves
            let stop = |reason: String| {
                env.session.stop(reason);
                env.cancel.store(true, std::sync::atomic::Ordering::Relaxed);
                fail("session")(StageError::Interrupted)
            };
            let decision = if env.session.supervised() {
                let overlay = match &output_dir {
                    Some(dir) => {
                        let path = dir.join(format!("confirm-iter-{i:03}-plan.png"));
                        let picture =
                            hairloop_plan::draw_overlay(&current.rgb, &plan, &seen.difference);
                        crate::image_io::write_rgb(&path, &picture)
                            .map_err(|e| fail("output")(StageError::runtime(e)))?;
                        Some(path)
                    }
                    None => None,
                };
                let review = Review {
                    method: &method.name,
                    trial: job.trial,
                    iteration: i,
                    overlay: overlay.as_deref(),
                    strokes: &checked,
                    session: env.session.totals(),
                };
                env.session.review(&review).unwrap_or_else(|e| {
                    env.session.stop(format!("no decision: {e}"));
                    Decision::Stop
                })
            } else {
                Decision::Execute
            };
            if decision == Decision::Stop {
                return Err(stop(format!(
                    "stopped by the operator before method `{}`, trial {}, iteration {i} moved",
                    method.name, job.trial
                )));
            }
            if decision == Decision::Execute && env.session.supervised() {
                // the operator's wait is long enough to move the arm by hand (free mode,
                // jogging): where it stands is read again, and a move since the check stops
                let now = match standing {
                    Some(_) => stages.arm.standing().map_err(fail("arm"))?,
                    None => None,
                };
                if let (Some(then), Some(now)) = (standing, now) {
                    let moved = (now.translation.vector - then.translation.vector).norm();
                    let turned = then.rotation.angle_to(&now.rotation).to_degrees();
                    if moved > MOVED_WHILE_DECIDING_M || turned > TURNED_WHILE_DECIDING_DEG {
                        return Err(stop(format!(
                            "the arm was moved while the operator decided: it stands {:.0} mm \
                             and {turned:.0}° from where method `{}`, trial {}, iteration {i}'s \
                             moves were checked from, and nothing was sent (--resume checks them \
                             again from where it stands)",
                            moved * 1000.0,
                            method.name,
                            job.trial
                        )));
                    }
                }
            }
            if decision == Decision::Execute {
                let moving: Vec<&Trajectory> = checked.iter().flatten().collect();
                if let Err(cap) = env.session.admit(&moving) {
                    return Err(stop(format!(
                        "the session's cap is reached before method `{}`, trial {}, iteration \
                         {i}: {cap}",
                        method.name, job.trial
                    )));
                }
            }

            let t = Instant::now();
            for (stroke, outcome) in plan.strokes.iter().zip(&checked) {
                let mut rec = StrokeRecord {
                    region: stroke.origin.region,
                    root: stroke.origin.root.map(|p| [p.x, p.y]),
                    cluster_size: stroke.origin.cluster_size,
                    fallback: stroke.origin.fallback,
                    points: stroke.path.len(),
                    refused: None,
                    refused_by: None,
                };
                match outcome {
                    Ok(_) if decision == Decision::Skip => {
                        rec.refused = Some("skipped by the operator (--confirm)".into());
                        rec.refused_by = Some("operator".into());
                        record.strokes_refused += 1;
                    }
                    Ok(trajectory) => {
                        if cancelled() {
                            return Err(fail("interrupt")(StageError::Interrupted));
                        }
                        stages.arm.execute(trajectory).map_err(fail("arm"))?;
                        sent_to = act::last_pose(trajectory).or(sent_to);
                        record.strokes_executed += 1;
                    }
                    Err(refusal) => {
                        rec.refused = Some(refusal.to_string());
                        rec.refused_by = Some(refusal.rule.name().to_string());
                        record.strokes_refused += 1;
                    }
                }
                record.strokes.push(rec);
            }
            timing.execute_ms = ms(t);
            pictures = Some(plan);
        }
        record.timing = timing;

        if save_images {
            let dir = output_dir.as_ref().expect("checked by save_images");
            act::save_pictures(dir, i, &current, &seen, pictures.as_ref())
                .map_err(|e| fail("output")(StageError::runtime(e)))?;
        }
        if last {
            if let Some(p) = &panels {
                p.finish()
                    .map_err(|e| fail("output")(StageError::runtime(e)))?;
            }
        }
        emit(record).map_err(|e| fail("journal")(StageError::runtime(e)))?;
    }
    Ok(())
}

/// Fig. 5-style panels: the initial and the final state compared with every target the world
/// can show, each saved as a scored heat-map; `panels.json` lists them for the report.
struct Panels {
    dir: PathBuf,
    targets: Vec<(String, Target)>,
    written: Vec<PanelRecord>,
}

impl Panels {
    fn new(dir: PathBuf, stages: &mut Stages) -> Result<Panels, (&'static str, StageError)> {
        std::fs::create_dir_all(&dir).map_err(|e| {
            (
                "output",
                StageError::runtime(format!("{}: {e}", dir.display())),
            )
        })?;
        let mut targets = Vec::new();
        for name in stages.world.target_names() {
            let obs = stages
                .world
                .target(Some(&name))
                .map_err(|e| ("world (panel target)", e))?;
            let target = Target::new(obs, stages.perception.segmenter.as_mut())
                .map_err(|e| ("segmenter (panel target)", e))?;
            targets.push((name, target));
        }
        Ok(Panels {
            dir,
            targets,
            written: Vec::new(),
        })
    }

    fn add(
        &mut self,
        state: &str,
        iteration: u32,
        current: &hairloop_api::Observation,
        stages: &mut Stages,
        exp: &Experiment,
    ) -> Result<(), (&'static str, StageError)> {
        for (name, target) in &mut self.targets {
            let seen = perceive(
                current,
                target,
                &mut stages.perception,
                &exp.file.perception,
            );
            // a figure is no reason to stop a trial: a target this state cannot be scored
            // against is shown as "not scored"
            let (picture, score) = match seen {
                Ok(seen) => (
                    crate::render::scored_heatmap(&current.rgb, &seen.difference),
                    Some(seen.difference.score),
                ),
                Err(StageError::Input(_)) => (crate::render::not_scored(&current.rgb), None),
                Err(e) => return Err(("perception (panel)", e)),
            };
            let file = format!("{state}-{name}.png");
            crate::image_io::write_rgb(&self.dir.join(&file), &picture)
                .map_err(|e| ("output", StageError::runtime(e)))?;
            self.written.push(PanelRecord {
                state: state.to_string(),
                iteration,
                target: name.clone(),
                score,
                file,
            });
        }
        Ok(())
    }

    fn finish(&self) -> Result<(), String> {
        panels::write(&self.dir, &self.written)
    }
}
