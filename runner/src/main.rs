//! The `hairloop` command: each subcommand is a thin wrapper over a library operation.
//! Exit codes: 0 success, 1 runtime failure (or interrupt), 2 bad configuration or usage.

use clap::{Parser, Subcommand};
use hairloop::calibrate::CalibrateCommand;
use hairloop::config::{self, Override};
use hairloop::photo;
use hairloop::record::folder::{same_file, LockError, RunFolder};
use hairloop::registry::Registry;
use hairloop::run::{self, RunError, RunOptions};
use hairloop::sweep;
use hairloop::Failure;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

#[derive(Parser)]
#[command(
    name = "hairloop",
    version,
    about = "Closed-loop front-hair styling experiments"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run an experiment: every method × trial × iteration, then tables and a report.
    Run {
        file: PathBuf,
        /// Override a setting: KEY.PATH=VALUE (TOML value; bare words are strings). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Parent folder for the run folder (default: the experiment's [output] dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue an interrupted run in this run folder.
        #[arg(long, value_name = "RUN_DIR", conflicts_with = "out")]
        resume: Option<PathBuf>,
        /// No progress bar.
        #[arg(long, short)]
        quiet: bool,
        /// Before each iteration's strokes move the arm, show them (an overlay PNG, the poses
        /// summarised) and wait for y (execute), n (skip) or q (stop) on the terminal; refused
        /// without one. Trials run one at a time.
        #[arg(long)]
        confirm: bool,
    },
    /// Run an experiment over many settings and seeds (its [sweep] table and --over axes):
    /// every point is validated first, then each runs into its own run folder inside one
    /// sweep folder, which gets a pooled report.
    Sweep {
        /// The experiment file (not with --resume).
        #[arg(required_unless_present = "resume")]
        file: Option<PathBuf>,
        /// Override a setting on every point: KEY.PATH=VALUE. Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Sweep a setting: KEY.PATH=V1,V2,… (values as --set takes them; `A..B` is every whole
        /// number from A to B). Repeatable: the points are the product, with the file's [sweep].
        #[arg(long = "over", value_name = "KEY=V1,V2")]
        over: Vec<String>,
        /// Parent folder for the sweep folder (default: the experiment's [output] dir).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Continue the sweep in this folder: every point not finished runs (or resumes from
        /// its journal); finished points are left as they are.
        #[arg(long, value_name = "SWEEP_DIR", conflicts_with_all = ["file", "set", "over", "out"])]
        resume: Option<PathBuf>,
        /// With --resume: only the points that failed.
        #[arg(long, requires = "resume")]
        only_failed: bool,
        /// With --resume: only the points never started or cut short.
        #[arg(long, requires = "resume", conflicts_with = "only_failed")]
        only_unfinished: bool,
        /// With --resume: only this point (its index or name), what a Slurm array task runs.
        #[arg(long, requires = "resume", conflicts_with_all = ["only_failed", "only_unfinished"])]
        point: Option<String>,
        /// Points at once; the cores are shared out among them.
        #[arg(long, default_value_t = 1)]
        jobs: usize,
        /// Trials at once within a point (default: the cores / --jobs).
        #[arg(long)]
        threads: Option<usize>,
        /// Do not write the sweep report at the end (Slurm tasks: the report job writes it).
        #[arg(long)]
        no_report: bool,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
        /// Write a Slurm job array (one task per point) and a report job that waits for it,
        /// instead of running here.
        #[arg(long)]
        slurm: bool,
        /// With --slurm: submit both (sbatch).
        #[arg(long, requires = "slurm")]
        submit: bool,
        /// With --slurm: the partition.
        #[arg(long, requires = "slurm")]
        partition: Option<String>,
        /// With --slurm: each task's time limit (Slurm's format, e.g. 2:00:00).
        #[arg(long, requires = "slurm")]
        time: Option<String>,
        /// With --slurm: CPUs per task (its trials run on as many threads).
        #[arg(long, requires = "slurm", default_value_t = 1)]
        cpus_per_task: u32,
        /// With --slurm: at most this many tasks at once (`--array=…%K`; 0 = no cap).
        #[arg(long, requires = "slurm", default_value_t = 0)]
        max_running: u32,
        /// With --slurm: an extra #SBATCH line, e.g. `--sbatch=--mem=4G`. Repeatable.
        #[arg(long = "sbatch", requires = "slurm", value_name = "OPTION")]
        sbatch: Vec<String>,
        /// With --slurm: the hairloop binary as the nodes see it (default: this one).
        #[arg(long, requires = "slurm")]
        hairloop: Option<PathBuf>,
    },
    /// Validate experiment files without running anything.
    Check {
        #[arg(required = true)]
        files: Vec<PathBuf>,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// List the registered implementations of every stage, with their options.
    List {
        /// Print the reference of experiments/README.md (markdown) instead.
        #[arg(long)]
        markdown: bool,
        /// List only what this plugin library provides (after loading and checking it as a
        /// run would). Repeatable.
        #[arg(long = "plugin", value_name = "PATH")]
        plugins: Vec<PathBuf>,
    },
    /// Write the comparison report (report.html, report.md, plots) of finished runs.
    Report {
        /// Run folders; several are compared in one report.
        #[arg(required = true)]
        run_dirs: Vec<PathBuf>,
        /// Where the report goes (default: the run folder itself; for several runs,
        /// `reports/compare/<timestamp>`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also compare every method with this one, across runs: a label as the report
        /// prints it (`RUN/METHOD`), `N/METHOD` (N = the run folder's position here), or a
        /// method name only one run has.
        #[arg(long, value_name = "METHOD")]
        baseline: Option<String>,
    },
    /// The simulated mannequin.
    #[command(subcommand)]
    Sim(SimCommand),
    /// Calibrate the camera and the camera–robot transform from chessboard views.
    #[command(subcommand)]
    Calibrate(CalibrateCommand),
    /// Orientation map of a photo: a colour-wheel picture and the raw field (`.npy`).
    Orient {
        image: PathBuf,
        /// The picture to write (PNG); the raw field goes beside it with extension `.npy`.
        #[arg(long)]
        out: PathBuf,
        /// Hair mask (grey PNG, non-zero = hair) instead of segmenting.
        #[arg(long)]
        mask: Option<PathBuf>,
        #[command(flatten)]
        stages: PhotoArgs,
    },
    /// Compare a photo with a target photo: align, print the score, write the heat-map.
    Diff {
        current: PathBuf,
        target: PathBuf,
        /// The heat-map to write (PNG).
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        current_mask: Option<PathBuf>,
        #[arg(long)]
        target_mask: Option<PathBuf>,
        /// Aligner: `auto` (`landmarks` when both photos have a landmarks JSON beside them,
        /// else `haar`, which finds the face itself), `landmarks`, `haar` or `none`.
        #[arg(long, default_value = "auto")]
        aligner: String,
        #[command(flatten)]
        stages: PhotoArgs,
    },
}

#[derive(clap::Args)]
struct PhotoArgs {
    /// Hair segmenter: `face-grabcut` (GrabCut seeded from the face the Haar cascade finds;
    /// the default), `color` (colour thresholds: for images without a face), or a plugin's.
    /// Not with mask files for every photo, which replace it.
    #[arg(long)]
    segmenter: Option<String>,
    #[arg(long, default_value = "gabor")]
    orientation: String,
    /// Erosion of the hair mask (odd).
    #[arg(long, default_value_t = 15)]
    erosion: u32,
    /// Stage options: segmenter.KEY=VALUE, aligner.KEY=VALUE, orientation.KEY=VALUE.
    #[arg(long = "set", value_name = "STAGE.KEY=VALUE")]
    set: Vec<String>,
    /// A plugin library whose stages may be named here (PLUGINS.md). Repeatable.
    #[arg(long = "plugin", value_name = "PATH")]
    plugins: Vec<PathBuf>,
}

#[derive(Subcommand)]
enum SimCommand {
    /// Render one frame of the simulated mannequin: rgb, depth, mask, orientation, landmarks, intrinsics.
    Render {
        /// natural, part-5-5, part-7-3, part-<left>-<right>, swept-left, swept-right
        #[arg(long)]
        style: String,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// World option: KEY=VALUE (as in an experiment's [world] table). Repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

fn parse_overrides(set: &[String]) -> Result<Vec<Override>, Failure> {
    Override::parse_all(set).map_err(Failure::usage)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    Failure::exit(dispatch(cli.command))
}

fn dispatch(command: Command) -> Result<(), Failure> {
    let registry = Registry::builtin();
    match command {
        Command::Run {
            file,
            set,
            out,
            resume,
            quiet,
            confirm,
        } => {
            let cancel = hairloop::signals::install();
            let supervisor = match confirm {
                true => Some(Arc::new(
                    hairloop::supervise::Terminal::open(cancel.clone()).map_err(Failure::usage)?,
                )
                    as Arc<dyn hairloop::supervise::Supervisor>),
                false => None,
            };
            let opts = RunOptions {
                overrides: parse_overrides(&set)?,
                out,
                resume,
                quiet,
                supervisor,
                ..Default::default()
            };
            match run::run(&file, &opts, &registry, cancel) {
                Ok(outcome) => {
                    // the summary even with --quiet (which hides the progress bar only)
                    let text = hairloop::report::summary_text(&outcome.run_dir)
                        .map_err(Failure::runtime)?;
                    // not println!: a terminal closed at the end must not make this a panic
                    let _ = writeln!(
                        std::io::stdout(),
                        "{text}\nrun folder: {}\nreport: {}",
                        outcome.run_dir.display(),
                        outcome.run_dir.join(hairloop::report::HTML_FILE).display()
                    );
                    Ok(())
                }
                Err(e) => Err(run_failure(&file, &opts, e)),
            }
        }
        Command::Check { files, set } => {
            let overrides = parse_overrides(&set)?;
            let mut messages = Vec::new();
            for f in &files {
                if declares_sweep(f) {
                    match hairloop::sweep::plan(f, &set, &[], &registry) {
                        Ok(planned) => println!(
                            "{}: ok (a sweep of {}, every one checked)",
                            f.display(),
                            counted(planned.definition.points.len(), "point")
                        ),
                        Err(e) => messages.push(e.to_string()),
                    }
                    continue;
                }
                match run::prepare(f, &overrides, &registry) {
                    Ok(exp) => {
                        println!(
                            "{}: ok ({} × {} × {})",
                            f.display(),
                            counted(exp.file.methods.len(), "method"),
                            counted(exp.file.experiment.trials as usize, "trial"),
                            counted(exp.file.experiment.iterations as usize, "iteration")
                        );
                        for note in &exp.included {
                            println!("  note: {note}");
                        }
                    }
                    Err(e) => messages.push(e.to_string()),
                }
            }
            if messages.is_empty() {
                Ok(())
            } else {
                Err(Failure::usage(messages.join("\n")))
            }
        }
        Command::List { markdown, plugins } if !plugins.is_empty() => {
            let mut all = registry;
            let mut only = Registry::empty();
            for path in &plugins {
                let before = all.plugins().len();
                hairloop::dynamic::add_to(&mut all, path).map_err(Failure::usage)?;
                for p in &all.plugins()[before..] {
                    only.add(p.clone()).map_err(Failure::usage)?;
                }
            }
            if markdown {
                print!("{}", only.markdown());
            } else {
                print!("{}", only.describe());
            }
            Ok(())
        }
        Command::List { markdown, .. } => {
            if markdown {
                print!("{}", hairloop::config::reference_markdown(&registry));
            } else {
                print!("{}", registry.describe());
            }
            Ok(())
        }
        Command::Report {
            run_dirs,
            out,
            baseline,
        } => {
            if let [one] = run_dirs.as_slice() {
                if hairloop::record::sweep::SweepFolder::is_sweep(one) {
                    if out.is_some() || baseline.is_some() {
                        return Err(Failure::usage(
                            "a sweep's report goes into its folder and compares each point's \
                             methods as the point does: --out and --baseline are for run folders",
                        ));
                    }
                    let written = hairloop::report::sweep::write(one).map_err(Failure::runtime)?;
                    println!("report: {}", written.html.display());
                    println!("        {}", written.markdown.display());
                    return Ok(());
                }
            }
            // a path that is no run folder at all is the caller's mistake, as for --resume
            if let Some(dir) = run_dirs
                .iter()
                .find(|d| !RunFolder::at(d).config().is_file())
            {
                return Err(Failure::usage(format!(
                    "{} is not a run folder (no {} in it)",
                    dir.display(),
                    RunFolder::CONFIG
                )));
            }
            // one folder twice would be compared with itself, as two runs
            for (i, a) in run_dirs.iter().enumerate() {
                if let Some(b) = run_dirs[..i].iter().find(|b| same_file(a, b)) {
                    return Err(Failure::usage(format!(
                        "{} and {} are the same run folder: give each run once",
                        b.display(),
                        a.display()
                    )));
                }
            }
            let (out, made) = match (out, run_dirs.as_slice()) {
                (Some(o), _) => (o, false),
                (None, [one]) => (one.clone(), false),
                (None, _) => (
                    hairloop::record::folder::new_timestamped(
                        &PathBuf::from("reports").join("compare"),
                        "",
                    )
                    .map_err(Failure::runtime)?,
                    true,
                ),
            };
            // into a run folder only its own report (another's would be replaced), and only
            // while no run writes there
            let folder = RunFolder::at(&out);
            let own = matches!(run_dirs.as_slice(), [one] if same_file(one, &out));
            if folder.config().exists() && !own {
                return Err(Failure::usage(format!(
                    "--out {} is a run folder: its report is that run's own (`hairloop report {}`); \
                     write this one elsewhere",
                    out.display(),
                    out.display()
                )));
            }
            if hairloop::record::sweep::SweepFolder::is_sweep(&out) {
                return Err(Failure::usage(format!(
                    "--out {} is a sweep folder: its report is the sweep's own (`hairloop \
                     report {}`); write this one elsewhere",
                    out.display(),
                    out.display()
                )));
            }
            let _lock = if folder.config().exists() {
                Some(folder.lock().map_err(|e| match e {
                    LockError::Held { .. } => Failure::usage(e.to_string()),
                    LockError::Io(m) => Failure::runtime(m),
                })?)
            } else {
                None
            };
            let written = hairloop::report::write(&run_dirs, &out, baseline.as_deref()).map_err(
                |e| match e {
                    hairloop::report::WriteError::Baseline(m) => {
                        // the folder made for this report, still empty: not left behind
                        if made {
                            let _ = std::fs::remove_dir(&out);
                        }
                        Failure::usage(m)
                    }
                    hairloop::report::WriteError::Failed(m) => Failure::runtime(m),
                },
            )?;
            for dir in &run_dirs {
                let text = hairloop::report::summary_text(dir).map_err(Failure::runtime)?;
                println!("{}\n{text}", dir.display());
            }
            println!("report: {}", written.html.display());
            println!("        {}", written.markdown.display());
            Ok(())
        }
        Command::Sweep {
            file,
            set,
            over,
            out,
            resume,
            only_failed,
            only_unfinished,
            point,
            jobs,
            threads,
            no_report,
            quiet,
            slurm,
            submit,
            partition,
            time,
            cpus_per_task,
            max_running,
            sbatch,
            hairloop,
        } => {
            // clap's `requires = "resume"` on these is not enforced while the file (which
            // conflicts with --resume) is given, so it is checked here
            if resume.is_none() && (only_failed || only_unfinished || point.is_some()) {
                return Err(Failure::usage(
                    "--only-failed, --only-unfinished and --point choose among the points of a \
                     sweep being resumed: give --resume SWEEP_DIR (and no experiment file)",
                ));
            }
            // each goes on one `#SBATCH` line of a script: a line break would start a command
            let one_line = [&partition, &time]
                .into_iter()
                .flatten()
                .chain(&sbatch)
                .find(|v| v.contains(['\n', '\r']));
            if let Some(v) = one_line {
                return Err(Failure::usage(format!(
                    "{v:?}: a Slurm option is one line of the job script; this one breaks it"
                )));
            }
            if let Some(t) = &time {
                sweep::slurm::check_time(t).map_err(Failure::usage)?;
            }
            let slurm = slurm.then(|| -> Result<sweep::slurm::SlurmOptions, Failure> {
                Ok(sweep::slurm::SlurmOptions {
                    hairloop: match hairloop {
                        Some(h) => h,
                        None => std::env::current_exe().map_err(|e| {
                            Failure::runtime(format!("cannot tell where this binary is: {e}"))
                        })?,
                    },
                    partition,
                    time,
                    cpus_per_task,
                    max_running,
                    extra: sbatch,
                })
            });
            let slurm = slurm.transpose()?;
            let selection = match (point, only_failed, only_unfinished) {
                (Some(p), _, _) => sweep::Selection::Point(p),
                (None, true, _) => sweep::Selection::OnlyFailed,
                (None, _, true) => sweep::Selection::OnlyUnfinished,
                _ => sweep::Selection::NotFinished,
            };
            let folder = match (&resume, &file) {
                (Some(dir), _) => {
                    let folder = hairloop::record::sweep::SweepFolder::at(dir);
                    folder.read_definition().map_err(Failure::usage)?;
                    if !matches!(selection, sweep::Selection::Point(_)) {
                        sweep::note_resume(&folder, &registry).map_err(sweep_failure)?;
                    }
                    folder
                }
                (None, Some(file)) => {
                    let planned =
                        sweep::plan(file, &set, &over, &registry).map_err(sweep_failure)?;
                    if slurm.is_some() {
                        // before the folder is made: a refused path leaves none behind
                        let parent = out.clone().unwrap_or_else(|| planned.output_dir.clone());
                        sweep::slurm::check_folder(&parent.join(&planned.experiment))
                            .map_err(Failure::usage)?;
                    }
                    let folder = sweep::create(&planned, out.as_deref(), &registry)
                        .map_err(sweep_failure)?;
                    eprintln!(
                        "sweep folder: {} ({} points, all checked)",
                        folder.root().display(),
                        planned.definition.points.len()
                    );
                    folder
                }
                (None, None) => return Err(Failure::usage("give an experiment file or --resume")),
            };
            let def = folder.read_definition().map_err(Failure::runtime)?;
            let indices = sweep::select(&folder, &def, &selection).map_err(sweep_failure)?;
            if let Some(mut opts) = slurm {
                // an array task per point would drive one device from several jobs at once
                let exclusive = sweep::exclusive_stage(&folder, &def, &indices, &registry)
                    .map_err(sweep_failure)?;
                if let Some(stage) = exclusive.filter(|_| opts.max_running != 1) {
                    eprintln!(
                        "note: {stage} owns one device: the array runs one task at a time (%1)"
                    );
                    opts.max_running = 1;
                }
                if indices.is_empty() {
                    return Err(Failure::usage(format!(
                        "{}: no point to submit (every selected point is finished)",
                        folder.root().display()
                    )));
                }
                let scripts =
                    sweep::slurm::write_scripts(&folder, &def.experiment, &indices, &opts)
                        .map_err(Failure::runtime)?;
                println!(
                    "job array: {} (--array={})",
                    scripts.array.display(),
                    scripts.array_spec
                );
                println!("report job: {}", scripts.report.display());
                if submit {
                    let (array, report) =
                        sweep::slurm::submit(&scripts).map_err(Failure::runtime)?;
                    println!("submitted: array job {array}, report job {report} (after the array)");
                } else {
                    println!(
                        "submit with: jid=$(sbatch --parsable {}) && sbatch --dependency=afterany:$jid {}",
                        sweep::slurm::quote(&scripts.array.display().to_string()),
                        sweep::slurm::quote(&scripts.report.display().to_string())
                    );
                }
                println!("sweep folder: {}", folder.root().display());
                return Ok(());
            }
            let cancel = hairloop::signals::install();
            let opts = sweep::SweepRunOptions {
                jobs,
                threads,
                quiet,
            };
            let outcome = sweep::run(&folder, &def, &indices, &opts, &registry, cancel)
                .map_err(sweep_failure)?;
            if !no_report {
                // the outcome below matters more than the report: a report error is a warning
                match hairloop::report::sweep::write(folder.root()) {
                    Ok(written) => println!("report: {}", written.html.display()),
                    Err(e) => eprintln!(
                        "warning: the sweep report was not written: {e}\n(write it with: hairloop report {})",
                        folder.root().display()
                    ),
                }
            }
            println!("sweep folder: {}", folder.root().display());
            for b in &outcome.busy {
                eprintln!("note: point `{b}` is being run by another process; left to it");
            }
            let again =
                |flag: &str| format!("hairloop sweep --resume {}{flag}", folder.root().display());
            if outcome.interrupted {
                return Err(Failure::runtime(format!(
                    "interrupted; finished points and iterations are kept; continue with: {}",
                    again("")
                )));
            }
            if !outcome.failed.is_empty() {
                let list: Vec<String> = outcome
                    .failed
                    .iter()
                    .map(|(n, m)| format!("  {n}: {}", m.lines().next().unwrap_or("")))
                    .collect();
                return Err(Failure::runtime(format!(
                    "{} of {} points failed (the others ran; the report marks them):\n{}\nrun them again with: {}",
                    outcome.failed.len(),
                    indices.len(),
                    list.join("\n"),
                    again(" --only-failed")
                )));
            }
            Ok(())
        }
        // its own executable, so that this one links no OpenCV
        Command::Calibrate(_) => Err(hairloop::calibrate::run_beside()),
        Command::Sim(SimCommand::Render {
            style,
            seed,
            out,
            set,
        }) => {
            let mut options = toml::Table::new();
            for o in parse_overrides(&set)? {
                // what an experiment's loop starts from and aims at; one render draws --style
                let first = o.key.to_string();
                let first = first.split(['.', '[']).next().unwrap_or_default();
                if ["initial", "target", "compare", "target_view"].contains(&first) {
                    return Err(Failure::usage(format!(
                        "`--set {}`: `{first}` chooses an experiment's states; `sim render` \
                         draws the one --style names",
                        o.text
                    )));
                }
                let value = o.toml_value().map_err(Failure::usage)?;
                insert_path(&mut options, &o.key, value).map_err(Failure::usage)?;
            }
            std::fs::create_dir_all(&out)
                .map_err(|e| Failure::runtime(format!("cannot create {}: {e}", out.display())))?;
            let files =
                hairloop_sim::render_to_dir(&style, seed, &options, &out).map_err(|e| match e {
                    hairloop_api::StageError::Options { key, message } => {
                        Failure::usage(format!("`{key}`: {message}"))
                    }
                    other => Failure::runtime(other.to_string()),
                })?;
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Orient {
            image,
            out,
            mask,
            stages,
        } => {
            let inputs: Vec<&Path> = [Some(image.as_path()), mask.as_deref()]
                .into_iter()
                .flatten()
                .collect();
            photo::check_out(&out, &inputs, true).map_err(Failure::usage)?;
            let registry = with_plugins(registry, &stages.plugins)?;
            let photo_stages = stages.build(&registry, "none", mask.is_some())?;
            let files = photo::orient(
                &image,
                mask.as_deref(),
                &photo_stages,
                stages.erosion as usize,
                &out,
            )
            .map_err(Failure::runtime)?;
            for f in files {
                println!("{}", f.display());
            }
            Ok(())
        }
        Command::Diff {
            current,
            target,
            out,
            current_mask,
            target_mask,
            aligner,
            stages,
        } => {
            let inputs: Vec<&Path> = [
                Some(current.as_path()),
                Some(target.as_path()),
                current_mask.as_deref(),
                target_mask.as_deref(),
            ]
            .into_iter()
            .flatten()
            .collect();
            photo::check_out(&out, &inputs, false).map_err(Failure::usage)?;
            let registry = with_plugins(registry, &stages.plugins)?;
            let aligner = match aligner.as_str() {
                "auto" if photo::has_landmarks(&current) && photo::has_landmarks(&target) => {
                    "landmarks".to_string()
                }
                "auto" => "haar".to_string(),
                _ => aligner,
            };
            let masked = current_mask.is_some() && target_mask.is_some();
            let photo_stages = stages.build(&registry, &aligner, masked)?;
            let cfg = hairloop::config::PerceptionConfig {
                erosion: stages.erosion,
                ..Default::default()
            };
            let score = photo::diff(
                &current,
                &target,
                (current_mask.as_deref(), target_mask.as_deref()),
                &photo_stages,
                &cfg,
                &out,
            )
            .map_err(Failure::runtime)?;
            println!("{score:.4} rad  (heat-map: {})", out.display());
            Ok(())
        }
    }
}

impl PhotoArgs {
    /// The stages of a photo command, after checking the arguments.
    /// `masked`: every photo has a mask file, so no segmenter runs.
    fn build<'a>(
        &'a self,
        registry: &'a Registry,
        aligner: &'a str,
        masked: bool,
    ) -> Result<photo::PhotoStages<'a>, Failure> {
        let options = photo::stage_options(&parse_overrides(&self.set)?).map_err(Failure::usage)?;
        if masked && (self.segmenter.is_some() || options.contains_key("segmenter")) {
            return Err(Failure::usage(
                "--segmenter and `--set segmenter.*` have no effect when every photo has its \
                 mask file: drop them, or the mask files",
            ));
        }
        if self.erosion.is_multiple_of(2) || self.erosion > 255 {
            return Err(Failure::usage(format!(
                "--erosion must be odd and at most 255 (got {})",
                self.erosion
            )));
        }
        let stages = photo::PhotoStages {
            registry,
            segmenter: self.segmenter.as_deref().unwrap_or("face-grabcut"),
            aligner,
            orientation: &self.orientation,
            options,
        };
        // names and options are usage, as in an experiment file; what fails later is the data
        stages.check().map_err(Failure::usage)?;
        Ok(stages)
    }
}

fn sweep_failure(e: sweep::SweepError) -> Failure {
    match e {
        sweep::SweepError::Usage(m) => Failure::usage(m),
        sweep::SweepError::Failed(m) => Failure::runtime(m),
    }
}

/// Whether an experiment file has a `[sweep]` table (a file that cannot be read or parsed
/// is checked, and reported, as a plain experiment).
fn declares_sweep(file: &std::path::Path) -> bool {
    std::fs::read_to_string(file)
        .ok()
        .and_then(|t| t.parse::<toml::Table>().ok())
        .is_some_and(|t| t.contains_key("sweep"))
}

/// The registry with the plugins of these libraries added.
fn with_plugins(mut registry: Registry, paths: &[PathBuf]) -> Result<Registry, Failure> {
    for path in paths {
        hairloop::dynamic::add_to(&mut registry, path).map_err(Failure::usage)?;
    }
    Ok(registry)
}

/// Puts `value` at a dotted path in a table, creating tables on the way.
fn insert_path(
    table: &mut toml::Table,
    key: &config::KeyPath,
    value: toml::Value,
) -> Result<(), String> {
    let keys: Vec<&str> = key
        .0
        .iter()
        .map(|s| match s {
            config::Seg::Key(k) => Ok(k.as_str()),
            config::Seg::Index(_) => Err(format!("`{key}`: indices are not supported here")),
        })
        .collect::<Result<_, _>>()?;
    let (last, parents) = keys.split_last().expect("non-empty");
    let mut t = table;
    for k in parents {
        t = t
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| format!("`{key}`: `{k}` is not a table"))?;
    }
    t.insert(last.to_string(), value);
    Ok(())
}

fn run_failure(file: &std::path::Path, opts: &RunOptions, e: RunError) -> Failure {
    let resume_hint = |dir: &std::path::Path| {
        let sets: String = opts
            .overrides
            .iter()
            .map(|o| format!(" --set '{}'", o.text))
            .collect();
        format!(
            "finished iterations are kept; continue with: hairloop run {}{sets} --resume {}",
            file.display(),
            dir.display()
        )
    };
    match e {
        RunError::Config(c) => Failure::usage(c.to_string()),
        RunError::Usage(m) | RunError::Busy(m) => Failure::usage(m),
        RunError::Failed {
            message,
            run_dir,
            resumable,
        } => Failure::runtime(match (run_dir, resumable) {
            (Some(d), true) => format!("{message}\n{}", resume_hint(&d)),
            (Some(d), false) => format!(
                "{message}\nfinished iterations are kept in {}; this failure comes from the \
                 experiment's input, so resuming would stop at the same place: fix the cause \
                 and start a new run",
                d.display()
            ),
            (None, _) => message,
        }),
        RunError::Interrupted { run_dir, reason } => Failure::runtime(format!(
            "{}; the arm was stopped\n{}",
            reason.unwrap_or_else(|| "interrupted".into()),
            resume_hint(&run_dir)
        )),
    }
}

/// `n` and its noun, plural unless one: "1 trial", "3 trials".
fn counted(n: usize, noun: &str) -> String {
    format!("{n} {noun}{}", if n == 1 { "" } else { "s" })
}
