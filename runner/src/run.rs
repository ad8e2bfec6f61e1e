//! `hairloop run`: a run folder, every (method, trial) of the experiment — in parallel when
//! asked — a journal line per finished iteration, and the tables at the end.

use crate::config::{self, ConfigError, Experiment, Override};
use crate::record::folder::{LockError, RunFolder, RunLock};
use crate::record::journal::{self, Entry, Journal, JournalError};
use crate::record::provenance::{self, Provenance};
use crate::record::{tables, IterationRecord};
use crate::registry::Registry;
use crate::supervise::{Session, Supervisor};
use crate::trial::{run_trial, trial_seed, TrialEnv, TrialError, TrialJob};
use hairloop_api::{Capabilities, StageKind};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::SystemTime;

/// How to run.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub overrides: Vec<Override>,
    /// Parent folder of run folders (default: the experiment's `[output] dir`).
    pub out: Option<PathBuf>,
    /// Continue this run folder instead of starting a new one.
    pub resume: Option<PathBuf>,
    /// Start the run in exactly this folder (created; it must hold no journal yet) instead of
    /// a new timestamped one under `out` (a sweep names its points' folders).
    pub into: Option<PathBuf>,
    /// At most this many trials at once, whatever `[experiment] threads` says (a sweep running
    /// several points at once shares the cores out).
    pub max_threads: Option<usize>,
    pub quiet: bool,
    /// Asked before each iteration's strokes move the arm (`--confirm`); trials then run one
    /// at a time and the progress bar is hidden.
    pub supervisor: Option<Arc<dyn Supervisor>>,
    /// Where the run's notes go, before its trials start (default: stderr, as `note: …`).
    pub notes: NoteSink,
}

/// Where messages for the user go as they arise (a sweep's name the point they come from).
#[derive(Clone)]
pub struct NoteSink(Arc<dyn Fn(&str) + Send + Sync>);

impl NoteSink {
    pub fn new(tell: impl Fn(&str) + Send + Sync + 'static) -> Self {
        NoteSink(Arc::new(tell))
    }

    pub fn tell(&self, what: &str) {
        (self.0)(what)
    }
}

impl Default for NoteSink {
    fn default() -> Self {
        use std::io::Write;
        // not eprintln!: a terminal closed meanwhile must not make a note a panic
        NoteSink::new(|n| {
            let _ = writeln!(std::io::stderr(), "note: {n}");
        })
    }
}

impl std::fmt::Debug for NoteSink {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("NoteSink")
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error("{0}")]
    Config(#[from] ConfigError),
    /// The command cannot be carried out as asked (exit 2).
    #[error("{0}")]
    Usage(String),
    /// The run started and failed; what was finished is in the journal.
    #[error("{message}")]
    Failed {
        message: String,
        run_dir: Option<PathBuf>,
        /// Whether `--resume` can get further: false when the failure comes from the input
        /// (the same iteration would fail the same way again).
        resumable: bool,
    },
    /// Stopped by a signal, by the operator or by a session cap (`reason`, when not a signal).
    #[error("{}", reason.as_deref().unwrap_or("interrupted"))]
    Interrupted {
        run_dir: PathBuf,
        reason: Option<String>,
    },
    /// Another process holds the run folder (exit 2).
    #[error("{0}")]
    Busy(String),
}

/// A finished run.
#[derive(Debug)]
pub struct RunOutcome {
    pub run_dir: PathBuf,
    pub experiment: Experiment,
    pub records: Vec<IterationRecord>,
    /// Things the user should know (a dropped journal line, trials run one at a time), told
    /// to [`RunOptions::notes`] before the trials start.
    pub notes: Vec<String>,
}

/// A stable hash of the effective configuration, to tell runs apart (FNV-1a, hex).
fn config_hash(text: &str) -> String {
    format!("{:016x}", hairloop_api::derive_seed(0, text))
}

/// Loads an experiment and builds every stage its run would build (`hairloop check`): what
/// passes here does not fail for its configuration once running.
pub fn prepare(
    file: &Path,
    overrides: &[Override],
    registry: &Registry,
) -> Result<Experiment, ConfigError> {
    let exp = config::load(file, overrides, registry)?;
    let problems = crate::trial::probe_stages(&exp);
    if problems.is_empty() {
        Ok(exp)
    } else {
        Err(exp.problems(problems))
    }
}

/// Trials that may run at once: as configured (0 = one per core), never more than there are
/// trials to run, and one when a stage owns a device that trials cannot share.
fn worker_threads(exp: &Experiment, jobs: usize) -> (usize, Option<String>) {
    if let Some(stage) = exclusive_stage(exp) {
        let note = (exp.file.experiment.threads != 1 && jobs > 1)
            .then(|| format!("{stage} owns one device: its trials run one at a time"));
        return (1, note);
    }
    let configured = hairloop_api::parallel::threads(exp.file.experiment.threads);
    (configured.min(jobs).max(1), None)
}

/// The world or arm that acts on a real head (`Capabilities::PHYSICAL_SCENE`), whose trials
/// cannot be replayed.
pub fn physical_stage(exp: &Experiment) -> Option<String> {
    stage_that(exp, |c| {
        c.scene.as_deref() == Some(Capabilities::PHYSICAL_SCENE)
    })
}

/// The stage that owns a device no two trials (or runs) may share, e.g. `arm `mycobot``.
pub fn exclusive_stage(exp: &Experiment) -> Option<String> {
    stage_that(exp, |c| c.exclusive_device)
}

/// The world or arm whose capabilities pass `test`, named as messages name it.
fn stage_that(exp: &Experiment, test: impl Fn(&Capabilities) -> bool) -> Option<String> {
    [StageKind::World, StageKind::Arm]
        .into_iter()
        .find_map(|kind| {
            let spec = exp.stages_for(&exp.file.methods[0]).get(kind);
            exp.registry
                .get(kind, &spec.kind)
                .filter(|p| test(&p.capabilities_of(&spec.options)))
                .map(|_| format!("{kind} `{}`", spec.kind))
        })
}

pub fn run(
    file: &Path,
    opts: &RunOptions,
    registry: &Registry,
    cancel: Arc<AtomicBool>,
) -> Result<RunOutcome, RunError> {
    let exp = prepare(file, &opts.overrides, registry)?;
    if exp.sweep.is_some() {
        return Err(RunError::Usage(format!(
            "{} declares a [sweep]: run it with `hairloop sweep {}` (or remove the table to run \
             its base setting once)",
            file.display(),
            file.display()
        )));
    }
    let registry = &exp.registry.clone(); // with the experiment's `[plugins]`
    let hash = config_hash(&exp.effective_toml);
    let failed = |message: String, run_dir: Option<&Path>| RunError::Failed {
        message,
        run_dir: run_dir.map(Path::to_path_buf),
        resumable: true,
    };
    let methods: Vec<String> = exp.file.methods.iter().map(|m| m.name.clone()).collect();
    let e = &exp.file.experiment;
    let seed_of = |m: &str, t: u32| trial_seed(e.seed, m, t);
    let expected = journal::Expected {
        experiment: &e.name,
        config_hash: &hash,
        methods: &methods,
        trials: e.trials,
        iterations: e.iterations,
        seed: &seed_of,
    };
    // a new run folder that could not be set up holds nothing to resume: it goes, and so does
    // the advice to resume it (a half-written config.toml would refuse every resume)
    let unmade = |message: String, dir: &Path| {
        let _ = std::fs::remove_dir_all(dir);
        RunError::Failed {
            message: format!(
                "{message}; nothing had run, so the new run folder {} was removed",
                dir.display()
            ),
            run_dir: None,
            resumable: false,
        }
    };
    let journal_failure = |err: JournalError, dir: &Path| match err {
        JournalError::Refused(m) => RunError::Usage(m),
        JournalError::Io(m) => failed(m, Some(dir)),
    };
    let mut notes = exp.included.clone();
    // read once: a recorded session's every frame is in it
    let inputs = input_files(&exp);

    let (folder, _lock, mut journal, existing) = match &opts.resume {
        Some(dir) => {
            let folder = RunFolder::at(dir);
            let saved = std::fs::read_to_string(folder.config()).map_err(|e| {
                RunError::Usage(format!(
                    "{} is not a run folder (cannot read {}: {e})",
                    dir.display(),
                    RunFolder::CONFIG
                ))
            })?;
            if saved != exp.effective_toml {
                let with = match opts.overrides.is_empty() {
                    true => "",
                    false => " with these --set overrides",
                };
                return Err(RunError::Usage(format!(
                    "{} was started with a different configuration than {}{with} gives ({}); \
                     resume with the same file and overrides, or run {} itself",
                    dir.display(),
                    file.display(),
                    first_difference(&saved, &exp.effective_toml),
                    folder.config().display()
                )));
            }
            // a model or photo replaced under the same name would mix two experiments
            if let Ok(original) = std::fs::read_to_string(folder.provenance()) {
                let changed = provenance::inputs_changed(&original, &inputs);
                if !changed.is_empty() {
                    return Err(RunError::Usage(format!(
                        "{} was started with other files than those its options name now: {}; \
                         put the files back, or start a new run",
                        dir.display(),
                        changed.join("; ")
                    )));
                }
            }
            let lock = lock(&folder)?;
            let (journal, verified) = Journal::reopen(&folder.journal(), &expected)
                .map_err(|e| journal_failure(e, dir))?;
            notes.extend(verified.warnings);
            (folder, lock, journal, verified.records)
        }
        None => {
            let folder = match &opts.into {
                Some(dir) => RunFolder::create_at(dir),
                None => RunFolder::create_in(
                    &opts
                        .out
                        .clone()
                        .unwrap_or_else(|| exp.file.output.dir.clone())
                        .join(&exp.file.experiment.name),
                ),
            }
            .map_err(|e| failed(e, None))?;
            let lock = lock(&folder)?;
            let dir = folder.root();
            let write = |path: PathBuf, text: &str| {
                std::fs::write(&path, text)
                    .map_err(|e| unmade(format!("{}: {e}", path.display()), dir))
            };
            write(folder.config(), &exp.effective_toml)?;
            write(folder.resolved(), &resolved_toml(&exp))?;
            let journal = Journal::create(&folder.journal(), &exp.file.experiment.name, &hash)
                .map_err(|e| {
                    unmade(
                        format!(
                            "cannot create the journal {}: {e}",
                            folder.journal().display()
                        ),
                        dir,
                    )
                })?;
            (folder, lock, journal, Vec::new())
        }
    };
    let run_dir = folder.root().to_path_buf();

    let mut prov = Provenance::collect(registry, e.seed, opts.resume.is_some(), inputs);
    let prov_path = if opts.resume.is_some() {
        let original = std::fs::read_to_string(folder.provenance())
            .ok()
            .filter(|t| serde_json::from_str::<serde_json::Value>(t).is_ok());
        match original {
            Some(text) => {
                notes.extend(provenance::build_differs(&text, &prov));
                notes.extend(provenance::dispatch_differs(&text, &prov.dispatch));
            }
            None => notes.push(format!(
                "{} is missing or unreadable: the first start's build and processor are not \
                 known, so whether this machine computes as that one did cannot be checked",
                folder.provenance().display()
            )),
        }
        folder.resume_provenance(&provenance::folder_timestamp(SystemTime::now()))
    } else {
        folder.provenance()
    };
    std::fs::write(
        &prov_path,
        serde_json::to_string_pretty(&prov).expect("serializable"),
    )
    .map_err(|e| {
        let message = format!("writing {}: {e}", prov_path.display());
        match opts.resume {
            Some(_) => failed(message, Some(&run_dir)),
            None => unmade(message, &run_dir),
        }
    })?;

    // What is done already, by (method, trial).
    let mut done: BTreeMap<(String, u32), BTreeMap<u32, IterationRecord>> = BTreeMap::new();
    for r in existing {
        done.entry((r.method.clone(), r.trial))
            .or_default()
            .insert(r.iteration, r);
    }
    let per_trial = e.iterations as usize + 1;
    let physical = physical_stage(&exp);
    let journaled = |m: usize, trial: u32| {
        done.get(&(methods[m].clone(), trial)).map_or(0, |d| {
            (0..).take_while(|i| d.contains_key(i)).count() as u32
        })
    };
    let jobs: Vec<TrialJob> = (0..methods.len())
        .flat_map(|m| (0..e.trials).map(move |trial| (m, trial)))
        .map(|(method, trial)| TrialJob {
            method,
            trial,
            from: if physical.is_some() {
                journaled(method, trial)
            } else {
                0
            },
        })
        .filter(|j| {
            done.get(&(methods[j.method].clone(), j.trial))
                .map_or(0, |d| d.len())
                < per_trial
        })
        .collect();
    // A trial replayed from its start writes its folder again (arm `dry-run` appends the poses
    // it is sent): what the interrupted start left there goes first, or those strokes would be
    // recorded twice. A trial on a real head keeps its folder: it goes on, nothing is replayed.
    if physical.is_none() {
        for j in jobs.iter().filter(|j| j.from == 0) {
            let dir = folder.trial(&methods[j.method], j.trial);
            if dir.exists() {
                std::fs::remove_dir_all(&dir).map_err(|e| {
                    failed(
                        format!("clearing {} for its replay: {e}", dir.display()),
                        Some(&run_dir),
                    )
                })?;
            }
        }
    }
    if let Some(stage) = physical.filter(|_| jobs.iter().any(|j| j.from > 0)) {
        notes.push(format!(
            "{stage} acts on a real head: resumed trials go on from the iteration after the \
             last journaled one, from the state the head is in (nothing is combed twice)"
        ));
    }

    let most = match opts.supervisor {
        Some(_) => 1, // one operator answers one trial at a time
        None => opts.max_threads.unwrap_or(usize::MAX),
    };
    let (threads, note) = worker_threads(&exp, jobs.len().min(most));
    notes.extend(note);
    // told before the trials, not after them: a run that then fails or is interrupted (or a
    // long one) must not hide that its trials were, say, begun on another processor
    for n in &notes {
        opts.notes.tell(n);
    }

    let total = (methods.len() * e.trials as usize * per_trial) as u64;
    let already: u64 = done.values().map(|d| d.len() as u64).sum();
    // the operator's prompts and a progress bar would share one terminal
    let bar = progress_bar(total, opts.quiet || opts.supervisor.is_some());
    bar.set_position(already);

    // the trials' own flag: a failing trial sets it to stop the others, and that must not
    // reach the caller's (a sweep goes on after a failed point); a signal on the caller's
    // flag is passed on to it
    let stop = Arc::new(AtomicBool::new(cancel.load(Ordering::Relaxed)));
    let env = TrialEnv {
        experiment: &exp,
        registry,
        run_dir: Some(folder.clone()),
        cancel: stop.clone(),
        session: Session::new(&exp.settings.safety, opts.supervisor.clone()),
    };
    let (errors, journal_error, differs) = passing_on(&cancel, &stop, || {
        execute(&env, &jobs, threads, &mut done, &mut journal, &bar)
    });
    bar.finish_and_clear();
    if let Some(first) = differs.first() {
        // told whatever the terminal, and kept in this start's provenance
        opts.notes.tell(&format!(
            "warning: {} replayed iteration(s) differ from their journal entries (the first: \
             {first}); the journal's results were kept, and those trials went on from the \
             replayed state: this build or processor computes otherwise than the one that began \
             the run (listed in {})",
            differs.len(),
            prov_path.display()
        ));
        prov.replay_differs = differs;
        let text = serde_json::to_string_pretty(&prov).expect("serializable");
        if let Err(e) = crate::record::folder::replace_file(&prov_path, text.as_bytes()) {
            opts.notes.tell(&format!(
                "warning: the list could not be added to {} ({e}); it holds this start's \
                 provenance without it",
                prov_path.display()
            ));
        }
    }

    if let Some(e) = journal_error {
        return Err(failed(
            format!("writing the journal {}: {e}", journal.path().display()),
            Some(&run_dir),
        ));
    }
    if let Some(first) = errors.iter().find(|e| !e.interrupted()) {
        let more = errors.iter().filter(|e| !e.interrupted()).count() - 1;
        let tail = if more > 0 {
            format!(" (and {more} more failed trials)")
        } else {
            String::new()
        };
        return Err(RunError::Failed {
            message: format!("{first}{tail}"),
            run_dir: Some(run_dir),
            resumable: first.resumable(),
        });
    }
    if !errors.is_empty() || cancel.load(Ordering::Relaxed) {
        return Err(RunError::Interrupted {
            run_dir,
            reason: env.session.stopped(),
        });
    }

    // Tables come from what the journal holds, not from memory.
    let records = journal::load(journal.path(), &expected)
        .map_err(|e| journal_failure(e, &run_dir))?
        .records;
    let with = tables::CompareWith {
        pairs: exp.file.report.pairs(&methods),
        bootstrap: exp.file.report.bootstrap,
        seed: e.seed,
        reach: exp.file.report.reach,
    };
    tables::write_all(&folder, &records, &methods, &with).map_err(|e| failed(e, Some(&run_dir)))?;
    crate::report::write(std::slice::from_ref(&run_dir), &run_dir, None)
        .map_err(|e| failed(format!("report: {e}"), Some(&run_dir)))?;
    Ok(RunOutcome {
        run_dir,
        experiment: exp,
        records: tables::sorted(&records, &methods),
        notes,
    })
}

/// The run folder's lock; a folder another process writes into is refused.
fn lock(folder: &RunFolder) -> Result<RunLock, RunError> {
    folder.lock().map_err(|e| match e {
        LockError::Held { .. } => RunError::Busy(e.to_string()),
        LockError::Io(m) => RunError::Failed {
            message: m,
            run_dir: Some(folder.root().to_path_buf()),
            resumable: true,
        },
    })
}

/// Where two configurations' texts first differ, as a message says it: the line of the run's
/// `config.toml` and what the file gives there now (byte for byte: comments count too).
fn first_difference(saved: &str, now: &str) -> String {
    let (mut a, mut b) = (saved.lines(), now.lines());
    for n in 1.. {
        match (a.next(), b.next()) {
            (Some(x), Some(y)) if x == y => continue,
            (Some(x), Some(y)) => {
                return format!("line {n} of its config.toml is `{x}`, now `{y}`")
            }
            (Some(x), None) => return format!("its config.toml goes on at line {n} with `{x}`"),
            (None, Some(y)) => return format!("line {n}, `{y}`, is new"),
            (None, None) => break,
        }
    }
    "the same lines, other line endings".into()
}

/// Runs `work` while a watcher sets `to` whenever `from` is set.
fn passing_on<T>(from: &AtomicBool, to: &AtomicBool, work: impl FnOnce() -> T) -> T {
    let finished = AtomicBool::new(false);
    std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Ordering::Relaxed) {
                if from.load(Ordering::Relaxed) {
                    to.store(true, Ordering::Relaxed);
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        });
        let result = work();
        finished.store(true, Ordering::Relaxed);
        result
    })
}

enum Msg {
    Record(IterationRecord),
    Done(Result<(), TrialError>),
}

/// Runs the jobs on `threads` workers; this thread owns the journal and the progress bar.
fn execute(
    env: &TrialEnv<'_>,
    jobs: &[TrialJob],
    threads: usize,
    done: &mut BTreeMap<(String, u32), BTreeMap<u32, IterationRecord>>,
    journal: &mut Journal,
    bar: &ProgressBar,
) -> (Vec<TrialError>, Option<std::io::Error>, Vec<String>) {
    let (tx, rx) = mpsc::channel::<Msg>();
    let mut errors = Vec::new();
    let mut journal_error = None;
    let mut differs = Vec::new();
    // a simulator's arm or a recorder has nothing for a quitting signal to wait for
    let real_arm =
        physical_stage(env.experiment).is_some() || exclusive_stage(env.experiment).is_some();
    std::thread::scope(|scope| {
        scope.spawn(move || {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads.max(1))
                .build();
            let work = |job: &TrialJob| {
                let tx = tx.clone();
                if env.cancel.load(Ordering::Relaxed) {
                    return;
                }
                // a third signal quits only once this is dropped: run_trial has stopped the arm
                let _arm_in_use = real_arm.then(crate::signals::ArmInUse::start);
                let result = run_trial(env, job, &mut |r| {
                    tx.send(Msg::Record(r)).map_err(|e| e.to_string())
                });
                if matches!(&result, Err(e) if !e.interrupted()) {
                    // one failure stops the rest: the run must be looked at anyway
                    env.cancel.store(true, Ordering::Relaxed);
                }
                let _ = tx.send(Msg::Done(result));
            };
            match pool {
                Ok(pool) => pool.install(|| jobs.par_iter().for_each(work)),
                Err(_) => jobs.iter().for_each(work),
            }
        });
        for msg in rx {
            match msg {
                Msg::Record(r) => {
                    let slot = done.entry((r.method.clone(), r.trial)).or_default();
                    match slot.get(&r.iteration) {
                        Some(old) => {
                            if !old.same_result(&r) {
                                differs.push(format!(
                                    "method `{}`, trial {}, iteration {}",
                                    r.method, r.trial, r.iteration
                                ));
                            }
                        }
                        None => {
                            if journal_error.is_none() {
                                match journal.append(&Entry::Iteration(Box::new(r.clone()))) {
                                    Ok(()) => {
                                        bar.inc(1);
                                        bar.set_message(format!(
                                            "{} trial {} iteration {}",
                                            r.method, r.trial, r.iteration
                                        ));
                                        slot.insert(r.iteration, r);
                                    }
                                    Err(e) => {
                                        journal_error = Some(e);
                                        env.cancel.store(true, Ordering::Relaxed);
                                    }
                                }
                            }
                        }
                    }
                }
                Msg::Done(Err(e)) => errors.push(e),
                Msg::Done(Ok(())) => {}
            }
        }
    });
    (errors, journal_error, differs)
}

fn progress_bar(total: u64, quiet: bool) -> ProgressBar {
    let target = if quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(total), target);
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:30} {pos}/{len} iterations  {elapsed_precise} (eta {eta})  {msg}",
        )
        .expect("valid template"),
    );
    bar
}

/// The runner's own sections with every default filled in, for the record.
fn resolved_toml(exp: &Experiment) -> String {
    let mut out = String::from(
        "# Every runner-level setting of this run, defaults included (stage options as given).\n",
    );
    out.push_str(
        &toml::to_string(&exp.file).unwrap_or_else(|e| format!("# not serializable: {e}\n")),
    );
    out.push_str("\n# pipeline settings, defaults included\n");
    out.push_str(&exp.settings.to_toml());
    out
}

/// The files the experiment's stage options and plugin libraries name, for the provenance.
fn input_files(exp: &Experiment) -> BTreeMap<String, provenance::InputFile> {
    let f = &exp.file;
    let mut tables: Vec<(String, &toml::Table)> = [
        ("world", &f.world),
        ("segmenter", &f.segmenter),
        ("aligner", &f.aligner),
        ("orientation", &f.orientation),
        ("arm", &f.arm),
    ]
    .into_iter()
    .map(|(k, s)| (k.to_string(), &s.options))
    .collect();
    for (i, m) in f.methods.iter().enumerate() {
        let stages = [
            ("selector", Some(&m.selector)),
            ("segmenter", m.segmenter.as_ref()),
            ("aligner", m.aligner.as_ref()),
            ("orientation", m.orientation.as_ref()),
        ];
        for (k, s) in stages {
            if let Some(s) = s {
                tables.push((format!("method[{i}].{k}"), &s.options));
            }
        }
    }
    let mut inputs = provenance::input_files(&tables, &exp.base_dir);
    for (i, p) in f.plugins.paths.iter().enumerate() {
        if let Some(file) = provenance::InputFile::of(&exp.base_dir.join(p)) {
            inputs.insert(format!("plugins.paths[{i}]"), file);
        }
    }
    inputs
}
