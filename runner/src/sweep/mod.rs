//! `hairloop sweep`: one experiment over many settings and seeds. Every point is validated
//! before the first trial runs; each becomes an ordinary run folder inside the sweep folder
//! (`record::sweep::SweepFolder`), runs as `hairloop run` would run it, and records its state
//! in its own status file, so a failed point never stops the others and `--resume` picks up
//! exactly the points that are not finished.

pub mod points;
pub mod slurm;

use crate::config::{self, Override};
use crate::record::provenance::{self, Provenance};
use crate::record::sweep::{
    PointDefinition, PointState, PointStatus, SweepDefinition, SweepFolder,
};
use crate::registry::Registry;
use crate::run::{self, NoteSink, RunError, RunOptions};
use points::Point;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Instant, SystemTime};

#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// Bad input: the file, an override, a point's settings, the command (exit 2).
    #[error("{0}")]
    Usage(String),
    /// The sweep could not go on (its folder cannot be written) (exit 1).
    #[error("{0}")]
    Failed(String),
}

/// A sweep whose every point loaded and built its stages.
pub struct Planned {
    pub experiment: String,
    pub source_text: String,
    pub definition: SweepDefinition,
    /// Each point's configuration, as its run folder's `config.toml` will hold it.
    pub configs: Vec<String>,
    /// The experiment's `[output] dir`.
    pub output_dir: PathBuf,
}

/// Expands the sweep of `file` (its `[sweep]` and the `--over` axes) and prepares every point
/// as `hairloop check` would; every problem of every point is reported, each under its point.
pub fn plan(
    file: &Path,
    sets: &[String],
    overs: &[String],
    registry: &Registry,
) -> Result<Planned, SweepError> {
    let parse = |texts: &[String]| Override::parse_all(texts).map_err(SweepError::Usage);
    let base_sets = parse(sets)?;
    let axes = overs
        .iter()
        .map(|o| points::parse_over(o).map_err(SweepError::Usage))
        .collect::<Result<Vec<_>, _>>()?;
    // a second --over of a setting would replace the first in silence
    for (i, a) in axes.iter().enumerate() {
        if axes[..i].iter().any(|b| points::same_key(&a.key, &b.key)) {
            return Err(SweepError::Usage(format!(
                "`--over {}` is given twice: list all its values in one --over",
                a.key
            )));
        }
    }
    // the file as a whole first: a problem every point shares is reported once
    let base =
        config::load(file, &base_sets, registry).map_err(|e| SweepError::Usage(e.to_string()))?;
    if base.sweep.is_none() && axes.is_empty() {
        return Err(SweepError::Usage(format!(
            "{} declares no [sweep] and no --over was given: nothing to sweep",
            file.display()
        )));
    }
    let spec = points::combine(base.sweep.as_ref(), &axes);
    let varied: Vec<&str> = spec
        .axes
        .iter()
        .map(|a| a.key.as_str())
        .chain(
            spec.variants
                .iter()
                .flat_map(|v| v.set.iter().map(|(k, _)| k.as_str())),
        )
        .collect();
    if let Some(o) = base_sets.iter().find(|o| {
        varied
            .iter()
            .any(|k| points::same_key(k, &o.key.to_string()))
    }) {
        return Err(SweepError::Usage(format!(
            "`--set {}` sets a setting the sweep varies: drop it, or sweep it with --over",
            o.text
        )));
    }
    let points = points::expand(&spec).map_err(SweepError::Usage)?;
    // a point's setting is placed where it was written: its variant, an `--over`, the [sweep]
    let origin = |p: &points::Point, o: &Override| -> String {
        let key = o.key.to_string();
        let variant = p
            .settings
            .iter()
            .find(|(axis, _)| axis == points::VARIANT_AXIS)
            .and_then(|(_, name)| spec.variants.iter().find(|v| v.name == *name))
            .filter(|v| v.set.iter().any(|(k, _)| points::same_key(k, &key)));
        match variant {
            Some(v) => format!("[[sweep.variants]] `{}`", v.name),
            None if axes.iter().any(|a| points::same_key(&a.key, &key)) => {
                format!("`--over {key}`")
            }
            None => format!("[sweep] `{key}`"),
        }
    };
    // (message, the points that have it): a variant's mistake is said once, not per seed
    let mut problems: Vec<(String, Vec<&points::Point>)> = Vec::new();
    let mut configs = Vec::new();
    for p in &points {
        let mut overrides = base_sets.clone();
        for o in parse(&p.overrides)? {
            let at = origin(p, &o);
            overrides.push(o.written_in(at));
        }
        match run::prepare(file, &overrides, registry) {
            Ok(exp) => configs.push(exp.effective_toml),
            Err(e) => {
                let message = e.to_string();
                match problems.iter_mut().find(|(m, _)| *m == message) {
                    Some((_, with)) => with.push(p),
                    None => problems.push((message, vec![p])),
                }
            }
        }
    }
    if !problems.is_empty() {
        let failing: usize = problems.iter().map(|(_, with)| with.len()).sum();
        let said: Vec<String> = problems
            .iter()
            .map(|(message, with)| {
                let which = match with.as_slice() {
                    [one] => format!("point `{}` ({})", one.name, one.overrides.join(", ")),
                    many => {
                        let names: Vec<String> =
                            many.iter().map(|p| format!("`{}`", p.name)).collect();
                        format!("{} points, {}", many.len(), names.join(", "))
                    }
                };
                format!("{which}:\n  {}", message.replace('\n', "\n  "))
            })
            .collect();
        return Err(SweepError::Usage(format!(
            "{failing} of {} points cannot run; nothing was started:\n{}",
            points.len(),
            said.join("\n")
        )));
    }
    let mut axis_names: Vec<String> = Vec::new();
    if !spec.variants.is_empty() {
        axis_names.push(points::VARIANT_AXIS.into());
    }
    axis_names.extend(spec.axes.iter().map(|a| a.key.clone()));
    Ok(Planned {
        experiment: base.file.experiment.name.clone(),
        source_text: base.source_text().to_string(),
        definition: SweepDefinition {
            experiment: base.file.experiment.name.clone(),
            source: file.display().to_string(),
            sets: sets.to_vec(),
            overs: overs.to_vec(),
            axes: axis_names,
            replicate_axis: spec
                .axes
                .iter()
                .find(|a| a.is_seed())
                .map(|a| a.key.clone()),
            points: points
                .into_iter()
                .map(
                    |Point {
                         name,
                         settings,
                         overrides,
                     }| PointDefinition {
                        name,
                        settings,
                        overrides,
                    },
                )
                .collect(),
        },
        configs,
        output_dir: base.file.output.dir.clone(),
    })
}

/// Writes a new sweep folder, `<out>/<experiment>/sweep-<UTC time>`: the definition, the
/// file as read, provenance and every point's configuration. Nothing has run yet.
pub fn create(
    planned: &Planned,
    out: Option<&Path>,
    registry: &Registry,
) -> Result<SweepFolder, SweepError> {
    let parent = out
        .map(Path::to_path_buf)
        .unwrap_or_else(|| planned.output_dir.clone())
        .join(&planned.experiment);
    let failed = |e: String| SweepError::Failed(e);
    let root = crate::record::folder::new_timestamped(&parent, "sweep-").map_err(failed)?;
    let sweep = SweepFolder::at(&root);
    let write = |path: PathBuf, text: &str| {
        std::fs::create_dir_all(path.parent().expect("inside the sweep"))
            .and_then(|_| std::fs::write(&path, text))
            .map_err(|e| failed(format!("writing {}: {e}", path.display())))
    };
    write(sweep.experiment(), &planned.source_text)?;
    for (p, text) in planned.definition.points.iter().zip(&planned.configs) {
        write(sweep.point_config(&p.name), text)?;
    }
    write_provenance(&sweep, registry, false)?;
    // the definition last: a folder without one is no sweep, so a crash above leaves none
    write(
        sweep.definition(),
        &serde_json::to_string_pretty(&planned.definition).expect("serializable"),
    )?;
    Ok(sweep)
}

fn write_provenance(
    sweep: &SweepFolder,
    registry: &Registry,
    resumed: bool,
) -> Result<(), SweepError> {
    let prov = Provenance::collect(registry, 0, resumed, BTreeMap::new());
    let path = if resumed {
        sweep.resume_provenance(&provenance::folder_timestamp(SystemTime::now()))
    } else {
        sweep.provenance()
    };
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&prov).expect("serializable"),
    )
    .map_err(|e| SweepError::Failed(format!("writing {}: {e}", path.display())))
}

/// Which points a run of the sweep takes on.
#[derive(Clone, Debug, PartialEq)]
pub enum Selection {
    /// Every point not finished.
    NotFinished,
    /// Points that failed.
    OnlyFailed,
    /// Points never started or cut short (not the failed ones).
    OnlyUnfinished,
    /// One point, by index or name, whatever its state (a Slurm array task); a finished one
    /// is left as it is.
    Point(String),
}

/// How to run a sweep's points.
#[derive(Clone, Debug)]
pub struct SweepRunOptions {
    /// Points at once; the cores are shared out among them.
    pub jobs: usize,
    /// At most this many trials at once per point (default: the cores / `jobs`).
    pub threads: Option<usize>,
    pub quiet: bool,
}

/// What became of the points a run took on.
#[derive(Debug, Default)]
pub struct SweepOutcome {
    pub ran: Vec<String>,
    pub failed: Vec<(String, String)>,
    /// Points skipped because another process holds their run folder.
    pub busy: Vec<String>,
    pub interrupted: bool,
}

/// The indices of the points `selection` takes on, with their current states.
pub fn select(
    sweep: &SweepFolder,
    def: &SweepDefinition,
    selection: &Selection,
) -> Result<Vec<usize>, SweepError> {
    if let Selection::Point(which) = selection {
        let (i, _) = def.point(which).ok_or_else(|| {
            SweepError::Usage(format!(
                "{} has no point `{which}` (points 0–{}, or their names)",
                sweep.root().display(),
                def.points.len().saturating_sub(1)
            ))
        })?;
        return Ok(vec![i]);
    }
    let mut out = Vec::new();
    for (i, p) in def.points.iter().enumerate() {
        let status = sweep.read_status(&p.name).map_err(SweepError::Failed)?;
        let finished = sweep.is_finished(&p.name, &status);
        let failed = status.state == PointState::Failed;
        let take = match selection {
            Selection::NotFinished => !finished,
            Selection::OnlyFailed => failed,
            Selection::OnlyUnfinished => !failed && !finished,
            Selection::Point(_) => unreachable!(),
        };
        if take {
            out.push(i);
        }
    }
    Ok(out)
}

/// The stage of one of the selected points that owns a device no two points may share (e.g.
/// arm `mycobot`'s serial port), named as messages name it.
pub fn exclusive_stage(
    sweep: &SweepFolder,
    def: &SweepDefinition,
    indices: &[usize],
    registry: &Registry,
) -> Result<Option<String>, SweepError> {
    for &i in indices {
        let path = sweep.point_config(&def.points[i].name);
        let exp =
            config::load(&path, &[], registry).map_err(|e| SweepError::Usage(e.to_string()))?;
        if let Some(stage) = run::exclusive_stage(&exp) {
            return Ok(Some(stage));
        }
    }
    Ok(None)
}

/// Runs the selected points of a sweep folder; a point that fails is recorded and the others
/// go on. Stops starting points once `cancel` is set.
pub fn run(
    sweep: &SweepFolder,
    def: &SweepDefinition,
    indices: &[usize],
    opts: &SweepRunOptions,
    registry: &Registry,
    cancel: Arc<AtomicBool>,
) -> Result<SweepOutcome, SweepError> {
    let cores = hairloop_api::parallel::threads(0);
    let mut jobs = opts.jobs.clamp(1, indices.len().max(1));
    if jobs > cores {
        if !opts.quiet {
            eprintln!("note: --jobs {jobs} on {cores} cores: {cores} points at a time");
        }
        jobs = cores;
    }
    if jobs > 1 {
        // two points must never share a device (one serial port, one camera)
        if let Some(stage) = exclusive_stage(sweep, def, indices, registry)? {
            if !opts.quiet {
                eprintln!("note: {stage} owns one device: the points run one at a time");
            }
            jobs = 1;
        }
    }
    let threads = opts.threads.unwrap_or((cores / jobs).max(1));
    if jobs * threads > cores && !opts.quiet {
        eprintln!("note: {jobs} points × {threads} trials at once on {cores} cores share them");
    }
    let next = AtomicUsize::new(0);
    let outcome = Mutex::new(SweepOutcome::default());
    let fatal = Mutex::new(None);
    let total = def.points.len();
    let started = Instant::now();
    let finished = AtomicUsize::new(0);
    // the rest's duration from the points finished so far, as points run `jobs` at a time
    let eta = |done: usize| -> String {
        let left = indices.len().saturating_sub(done);
        if done == 0 || left == 0 {
            return String::new();
        }
        let per = started.elapsed().as_secs_f64() / done as f64;
        let secs = (per * left as f64) as u64;
        format!(
            "; {left} to go, about {}h{:02}m",
            secs / 3600,
            secs % 3600 / 60
        )
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                if cancel.load(Ordering::Relaxed) {
                    return;
                }
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some(&i) = indices.get(k) else { return };
                let p = &def.points[i];
                let say = NoteSink::new({
                    let (name, quiet) = (p.name.clone(), opts.quiet);
                    move |what: &str| {
                        if !quiet {
                            // as a run's own notes: a closed terminal is no panic
                            let line = format!("sweep [{}/{total}] {name}: {what}\n", i + 1);
                            let _ =
                                std::io::Write::write_all(&mut std::io::stderr(), line.as_bytes());
                        }
                    }
                });
                let quiet = opts.quiet || jobs > 1; // several progress bars would garble
                let result = run_point(sweep, p, registry, quiet, threads, cancel.clone(), &say);
                if matches!(result, Ok(PointResult::Finished | PointResult::Failed(_))) {
                    let done = finished.fetch_add(1, Ordering::Relaxed) + 1;
                    if !opts.quiet && done < indices.len() {
                        eprintln!(
                            "sweep: {done} of {} points done{}",
                            indices.len(),
                            eta(done)
                        );
                    }
                }
                match result {
                    Ok(PointResult::Finished) => outcome.lock().unwrap().ran.push(p.name.clone()),
                    Ok(PointResult::Failed(m)) => {
                        outcome.lock().unwrap().failed.push((p.name.clone(), m))
                    }
                    Ok(PointResult::Busy) => outcome.lock().unwrap().busy.push(p.name.clone()),
                    Ok(PointResult::Interrupted) => outcome.lock().unwrap().interrupted = true,
                    Err(e) => {
                        *fatal.lock().unwrap() = Some(e);
                        cancel.store(true, Ordering::Relaxed);
                    }
                }
            });
        }
    });
    if let Some(e) = fatal.into_inner().unwrap() {
        return Err(e);
    }
    let mut outcome = outcome.into_inner().unwrap();
    outcome.interrupted |= cancel.load(Ordering::Relaxed);
    Ok(outcome)
}

enum PointResult {
    Finished,
    Failed(String),
    Interrupted,
    Busy,
}

fn run_point(
    sweep: &SweepFolder,
    p: &PointDefinition,
    registry: &Registry,
    quiet: bool,
    threads: usize,
    cancel: Arc<AtomicBool>,
    say: &NoteSink,
) -> Result<PointResult, SweepError> {
    let folder = sweep.run(&p.name);
    // a point another process runs (another array task, a sweep not yet killed) is its own
    let Some(_point_lock) = sweep.lock_point(&p.name).map_err(SweepError::Failed)? else {
        say.tell("being run by another process; left to it");
        return Ok(PointResult::Busy);
    };
    // read under the lock: the other process may have finished it a moment ago
    let before = sweep.read_status(&p.name).map_err(SweepError::Failed)?;
    if sweep.is_finished(&p.name, &before) {
        say.tell("finished already; left as it is");
        return Ok(PointResult::Finished);
    }
    let now = || provenance::utc_timestamp(SystemTime::now());
    let mut status = PointStatus {
        state: PointState::Running,
        message: None,
        started_utc: Some(now()),
        ended_utc: None,
        host: Some(provenance::host_name()),
        pid: Some(std::process::id()),
        run_dir: Some(SweepFolder::run_dir(&p.name)),
        slurm_task: slurm::task_id(),
    };
    sweep
        .write_status(&p.name, &status)
        .map_err(SweepError::Failed)?;
    let resuming = folder.journal().is_file();
    say.tell(if resuming { "resuming" } else { "started" });
    let started = Instant::now();
    let opts = RunOptions {
        overrides: Vec::new(),
        out: None,
        resume: resuming.then(|| folder.root().to_path_buf()),
        into: (!resuming).then(|| folder.root().to_path_buf()),
        max_threads: Some(threads),
        quiet,
        supervisor: None,
        notes: {
            let say = say.clone();
            NoteSink::new(move |n| say.tell(&format!("note: {n}")))
        },
    };
    let result = run::run(&sweep.point_config(&p.name), &opts, registry, cancel);
    let (state, message, outcome) = match result {
        Err(RunError::Busy(m)) => {
            // its run folder is another process's (`hairloop run --resume` on it): leave it be
            sweep
                .write_status(&p.name, &before)
                .map_err(SweepError::Failed)?;
            say.tell(&format!("left to another process: {m}"));
            return Ok(PointResult::Busy);
        }
        Ok(_) => (PointState::Finished, None, PointResult::Finished),
        Err(RunError::Interrupted { .. }) => (
            PointState::Interrupted,
            Some("interrupted".to_string()),
            PointResult::Interrupted,
        ),
        Err(e) => {
            let m = e.to_string();
            (PointState::Failed, Some(m.clone()), PointResult::Failed(m))
        }
    };
    status.state = state;
    status.message = message;
    status.ended_utc = Some(now());
    sweep
        .write_status(&p.name, &status)
        .map_err(SweepError::Failed)?;
    let secs = started.elapsed().as_secs();
    match &outcome {
        PointResult::Finished => say.tell(&format!("finished in {}m{:02}s", secs / 60, secs % 60)),
        PointResult::Failed(m) => say.tell(&format!("FAILED: {m}")),
        _ => say.tell("interrupted"),
    }
    Ok(outcome)
}

/// Records a resume in the sweep's provenance.
pub fn note_resume(sweep: &SweepFolder, registry: &Registry) -> Result<(), SweepError> {
    write_provenance(sweep, registry, true)
}
