//! Reading a run folder back for the report: its stored tables, configuration, provenance and
//! panels. Nothing is recomputed from the journal here.

use crate::record::folder::RunFolder;
use crate::record::panels::{self, PanelRecord};
use crate::record::tables;
use polars::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One run folder, as the report sees it.
#[derive(Clone, Debug)]
pub struct Run {
    pub dir: PathBuf,
    pub experiment: String,
    pub description: String,
    pub config_text: String,
    /// `config_text` parsed.
    pub config: toml::Table,
    pub started_utc: Option<String>,
    pub git_commit: Option<String>,
    /// The experiment seed the run used (from provenance; the file may have left the default).
    pub seed: Option<u64>,
    pub trials: u32,
    pub iterations: u32,
    /// `[experiment] open_loop`: the arm moved nothing the world shows.
    pub open_loop: bool,
    /// `provenance.json` is missing or unreadable (its facts are not shown).
    pub provenance_missing: bool,
    /// The files its options named, by option key: their fingerprints (provenance `inputs`;
    /// empty for runs recorded before).
    pub inputs: BTreeMap<String, String>,
    pub methods: Vec<Method>,
    pub comparisons: Vec<Comparison>,
    /// Empty for a world without ground truth, and for runs written before the table existed.
    pub validity: Vec<Validity>,
}

/// One method of a run: its summary row, per-trial finals and its convergence.
#[derive(Clone, Debug)]
pub struct Method {
    pub name: String,
    pub trials: u32,
    pub final_mean: f64,
    pub final_std: f64,
    pub final_median: f64,
    pub final_q1: f64,
    pub final_q3: f64,
    pub initial_mean: f64,
    pub gt_mean: Option<f64>,
    pub gt_std: Option<f64>,
    /// Final difference of every trial, in trial order.
    pub finals: Vec<f64>,
    /// The same by the world's ground truth, and over the perceived masks (`gt_view`), when
    /// every trial has one.
    pub gt_finals: Option<Vec<f64>>,
    pub gt_view_finals: Option<Vec<f64>>,
    /// Every trial's mean difference over its iterations (the convergence curve's area);
    /// `None` for runs written before that column existed.
    pub curve_means: Option<Vec<f64>>,
    /// Every trial's final hair-mask mismatch (1 − IoU, ground truth), iterations to reach
    /// (`[report] reach`), perceived and on `gt_view`; `None` for runs written before
    /// those columns existed (and the ground truth's without one).
    pub hair_mismatch_finals: Option<Vec<f64>>,
    /// Every trial's final ground truth over both heads' hair regions (`gt_region_score`);
    /// `None` for runs written before the column existed.
    pub gt_region_finals: Option<Vec<f64>>,
    pub reach: Option<Vec<f64>>,
    pub gt_view_reach: Option<Vec<f64>>,
    /// What those iteration counts depend on: the run's `[report] reach` (the trials table's
    /// `reach_goal`) and its number of iterations (a trial that never gets there counts one
    /// more); `None` for runs written before the column existed.
    pub reach_rule: Option<(f64, u32)>,
    /// Strokes executed and refused over all its trials; `None` for runs written before
    /// those columns existed.
    pub strokes: Option<(u64, u64)>,
    /// Whether its perception gave directed fields (differences in [0, π]) or undirected ones
    /// ([0, π/2]), when every iteration says the same.
    pub directed: Option<bool>,
    /// The difference over trials, by iteration.
    pub curve: Vec<CurvePoint>,
    /// Fig. 5 panels of trial 0, with the folder their pictures are in.
    pub panels: Vec<PanelRecord>,
    pub panels_dir: PathBuf,
}

/// One iteration of a convergence curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    pub iteration: u32,
    pub mean: f64,
    pub std: f64,
    pub trials: usize,
}

/// A method against the run's baseline (the `comparison` table).
#[derive(Clone, Debug)]
pub struct Comparison {
    pub method: String,
    pub baseline: String,
    pub difference: f64,
    pub reduction_pct: f64,
    pub ci: Option<(f64, f64)>,
    pub u: Option<f64>,
    pub p: Option<f64>,
    pub p_method: Option<String>,
    /// By the world's ground truth: reduction in % and p-value.
    pub gt: Option<(f64, f64)>,
    /// The same over the masks perception used (`gt_view_score`); `None` also for runs
    /// written before that column existed.
    pub gt_view: Option<(f64, f64)>,
    /// The same for the mean over iterations (how fast, not only how close).
    pub curve: Option<(f64, f64)>,
    /// The same for the final hair-mask mismatch, and the iterations to reach (perceived, on
    /// `gt_view`); `None` also for runs written before those columns existed.
    pub hair_mismatch: Option<(f64, f64)>,
    /// The same for the ground truth over both heads' hair regions.
    pub gt_region: Option<(f64, f64)>,
    pub reach: Option<(f64, f64)>,
    pub gt_view_reach: Option<(f64, f64)>,
}

/// One iteration of the `validity` table (`record::tables::validity`).
#[derive(Clone, Debug, PartialEq)]
pub struct Validity {
    pub iteration: u32,
    pub perception_fidelity: Option<f64>,
    pub metric_reach: Option<f64>,
    pub perceived_vs_truth: Option<f64>,
    pub sign_agreement: Option<f64>,
    /// The perceived current field's mean error against the truth, degrees, and of its axis.
    pub orientation_error_deg: Option<f64>,
    pub axis_error_deg: Option<f64>,
}

fn column_err(dir: &Path, table: &str, e: impl std::fmt::Display) -> String {
    let file = match table.contains('/') {
        true => String::new(),
        false => format!(" (tables/{table}.parquet)"),
    };
    format!(
        "{}: table `{table}`{file} is not what this version writes: {e}",
        dir.display()
    )
}

fn f64s(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<f64>>> {
    Ok(df.column(name)?.f64()?.into_iter().collect())
}

fn u32s(df: &DataFrame, name: &str) -> PolarsResult<Vec<u32>> {
    Ok(df
        .column(name)?
        .u32()?
        .into_iter()
        .map(|v| v.unwrap_or(0))
        .collect())
}

fn bools(df: &DataFrame, name: &str) -> PolarsResult<Vec<Option<bool>>> {
    Ok(df.column(name)?.bool()?.into_iter().collect())
}

fn strs(df: &DataFrame, name: &str) -> PolarsResult<Vec<String>> {
    Ok(df
        .column(name)?
        .str()?
        .into_iter()
        .map(|v| v.unwrap_or_default().to_string())
        .collect())
}

/// A run folder's four tables, as read.
struct Tables<'a> {
    summary: &'a DataFrame,
    trials: &'a DataFrame,
    iterations: &'a DataFrame,
    comparison: &'a DataFrame,
}

impl Tables<'_> {
    /// What shows the tables are not of a run of these methods, trials and iterations (tables
    /// copied in from another run, or a config edited since): a method the config does not name
    /// or one it names missing, a trial twice or beyond the count, an iteration beyond it.
    fn not_of(
        &self,
        methods: &[String],
        trials: u32,
        iterations: u32,
    ) -> PolarsResult<Option<String>> {
        let known = |m: &String| methods.contains(m);
        let summary = strs(self.summary, "method")?;
        if let Some(m) = summary.iter().find(|m| !known(m)) {
            return Ok(Some(format!("the summary table has method `{m}`")));
        }
        if let Some(m) = methods.iter().find(|m| !summary.contains(m)) {
            return Ok(Some(format!("the summary table lacks method `{m}`")));
        }
        let (method, trial) = (strs(self.trials, "method")?, u32s(self.trials, "trial")?);
        let mut seen = std::collections::BTreeSet::new();
        for (m, t) in method.iter().zip(&trial) {
            if !known(m) || *t >= trials || !seen.insert((m, t)) {
                return Ok(Some(format!(
                    "the trials table has a row of method `{m}`, trial {t}"
                )));
            }
        }
        if seen.len() != methods.len() * trials as usize {
            return Ok(Some(format!(
                "the trials table has {} trials in all",
                seen.len()
            )));
        }
        let (method, trial, iteration) = (
            strs(self.iterations, "method")?,
            u32s(self.iterations, "trial")?,
            u32s(self.iterations, "iteration")?,
        );
        for ((m, t), i) in method.iter().zip(&trial).zip(&iteration) {
            if !known(m) || *t >= trials || *i > iterations {
                return Ok(Some(format!(
                    "the iterations table has a row of method `{m}`, trial {t}, iteration {i}"
                )));
            }
        }
        let pairs = strs(self.comparison, "method")?
            .into_iter()
            .zip(strs(self.comparison, "baseline")?);
        for (m, b) in pairs {
            if !known(&m) || !known(&b) {
                return Ok(Some(format!(
                    "the comparison table compares `{m}` with `{b}`"
                )));
            }
        }
        Ok(None)
    }
}

/// `a`, `b` and `c`, quoted.
fn listed(names: &[String]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match quoted.as_slice() {
        [] => "none".into(),
        [one] => one.clone(),
        [rest @ .., last] => format!("{} and {last}", rest.join(", ")),
    }
}

/// Loads a finished run folder (one whose tables are written).
pub fn load(dir: &Path) -> Result<Run, String> {
    let folder = RunFolder::at(dir);
    let config_text = std::fs::read_to_string(folder.config()).map_err(|e| {
        format!(
            "{} is not a run folder (cannot read {}: {e})",
            dir.display(),
            RunFolder::CONFIG
        )
    })?;
    let config: toml::Table = config_text
        .parse()
        .map_err(|e| format!("{}: {e}", folder.config().display()))?;
    let section = config.get("experiment").and_then(|v| v.as_table());
    let text = |k: &str| {
        section
            .and_then(|s| s.get(k))
            .and_then(|v| v.as_str())
            .unwrap_or_default()
            .to_string()
    };
    let int = |k: &str| section.and_then(|s| s.get(k)).and_then(|v| v.as_integer());
    let provenance: Option<serde_json::Value> = std::fs::read_to_string(folder.provenance())
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let provenance_missing = provenance.is_none();
    let provenance = provenance.unwrap_or_default();

    let read = |name: &str| {
        tables::read(&folder, name)
            .map_err(|e| format!("{e} (is the run finished? `hairloop run --resume` completes it)"))
    };
    let summary = read("summary")?;
    let trials = read("trials")?;
    let iterations = read("iterations")?;
    let comparison = read("comparison")?;

    // a column missing or of another type is said with its table's name
    let of = |table: &'static str| move |e: PolarsError| (table, e);
    let methods = (|| -> Result<Vec<Method>, (&'static str, PolarsError)> {
        let names = strs(&summary, "method").map_err(of("summary"))?;
        let n = u32s(&summary, "trials").map_err(of("summary"))?;
        let get = |c: &str| f64s(&summary, c).map_err(of("summary"));
        let (mean, std, median, q1, q3, initial, gt_mean, gt_std) = (
            get("final_mean")?,
            get("final_std")?,
            get("final_median")?,
            get("final_q1")?,
            get("final_q3")?,
            get("initial_mean")?,
            get("final_gt_mean")?,
            get("final_gt_std")?,
        );
        let trial_method = strs(&trials, "method").map_err(of("trials"))?;
        let trial_final = f64s(&trials, "final_score").map_err(of("trials"))?;
        let trial_gt = f64s(&trials, "final_gt_score").map_err(of("trials"))?;
        let trial_optional =
            |name: &str| f64s(&trials, name).unwrap_or_else(|_| vec![None; trial_method.len()]);
        let trial_gt_view = trial_optional("final_gt_view_score");
        let trial_curve = trial_optional("mean_over_iterations");
        let trial_mismatch = trial_optional("final_gt_hair_mismatch");
        let trial_region = trial_optional("final_gt_region_score");
        // counts, stored as u32: as f64 for the statistics
        let trial_count = |name: &str| -> Vec<Option<f64>> {
            let column = trials.column(name).ok().and_then(|c| c.u32().ok().cloned());
            match column {
                Some(c) => c.into_iter().map(|v| v.map(f64::from)).collect(),
                None => vec![None; trial_method.len()],
            }
        };
        let (trial_reach, trial_gt_view_reach) = (
            trial_count("iterations_to_reach"),
            trial_count("gt_view_iterations_to_reach"),
        );
        let (trial_goal, trial_length) = (trial_optional("reach_goal"), trial_count("iterations"));
        let (trial_executed, trial_refused) = (
            trial_count("strokes_executed"),
            trial_count("strokes_refused"),
        );
        // every trial's value of a column, or none when a trial lacks it
        let of_method = |name: &str, column: &[Option<f64>]| -> Option<Vec<f64>> {
            let v: Option<Vec<f64>> = trial_method
                .iter()
                .zip(column)
                .filter(|(m, _)| *m == name)
                .map(|(_, v)| *v)
                .collect();
            v.filter(|v| !v.is_empty())
        };
        let it_method = strs(&iterations, "method").map_err(of("iterations"))?;
        let it_iteration = u32s(&iterations, "iteration").map_err(of("iterations"))?;
        let it_score = f64s(&iterations, "score").map_err(of("iterations"))?;
        let it_directed = bools(&iterations, "directed").map_err(of("iterations"))?;
        Ok(names
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let finals = trial_method
                    .iter()
                    .zip(&trial_final)
                    .filter(|(m, _)| *m == name)
                    .filter_map(|(_, s)| *s)
                    .collect();
                let mut by_iteration: BTreeMap<u32, Vec<f64>> = BTreeMap::new();
                for ((m, it), s) in it_method.iter().zip(&it_iteration).zip(&it_score) {
                    if m == name {
                        if let Some(s) = s {
                            by_iteration.entry(*it).or_default().push(*s);
                        }
                    }
                }
                let curve = by_iteration
                    .into_iter()
                    .map(|(iteration, v)| CurvePoint {
                        iteration,
                        mean: crate::stats::mean(&v),
                        std: crate::stats::std_dev(&v),
                        trials: v.len(),
                    })
                    .collect();
                let mut kinds = it_method
                    .iter()
                    .zip(&it_directed)
                    .filter(|(m, _)| *m == name)
                    .map(|(_, d)| *d);
                let first = kinds.next().flatten();
                let directed = first.filter(|d| kinds.all(|k| k == Some(*d)));
                let panels_dir = folder.panels(name, 0);
                Method {
                    name: name.clone(),
                    trials: n[i],
                    final_mean: mean[i].unwrap_or(f64::NAN),
                    final_std: std[i].unwrap_or(f64::NAN),
                    final_median: median[i].unwrap_or(f64::NAN),
                    final_q1: q1[i].unwrap_or(f64::NAN),
                    final_q3: q3[i].unwrap_or(f64::NAN),
                    initial_mean: initial[i].unwrap_or(f64::NAN),
                    gt_mean: gt_mean[i],
                    gt_std: gt_std[i],
                    finals,
                    gt_finals: of_method(name, &trial_gt),
                    gt_view_finals: of_method(name, &trial_gt_view),
                    curve_means: of_method(name, &trial_curve),
                    hair_mismatch_finals: of_method(name, &trial_mismatch),
                    gt_region_finals: of_method(name, &trial_region),
                    reach: of_method(name, &trial_reach),
                    gt_view_reach: of_method(name, &trial_gt_view_reach),
                    reach_rule: of_method(name, &trial_goal)
                        .zip(of_method(name, &trial_length))
                        .and_then(|(g, n)| Some((*g.first()?, *n.first()? as u32))),
                    strokes: of_method(name, &trial_executed)
                        .zip(of_method(name, &trial_refused))
                        .map(|(e, r)| (e.iter().sum::<f64>() as u64, r.iter().sum::<f64>() as u64)),
                    directed,
                    curve,
                    panels: Vec::new(),
                    panels_dir,
                }
            })
            .collect())
    })()
    .map_err(|(table, e)| column_err(dir, table, e))?;
    let mut methods = methods;
    for m in &mut methods {
        m.panels = panels::read(&m.panels_dir)?;
    }

    let comparisons = (|| -> PolarsResult<Vec<Comparison>> {
        let method = strs(&comparison, "method")?;
        let baseline = strs(&comparison, "baseline")?;
        let diff = f64s(&comparison, "difference")?;
        let red = f64s(&comparison, "reduction_pct")?;
        let lo = f64s(&comparison, "difference_ci95_low")?;
        let hi = f64s(&comparison, "difference_ci95_high")?;
        let u = f64s(&comparison, "mann_whitney_u")?;
        let p = f64s(&comparison, "p_value")?;
        let pm: Vec<Option<String>> = comparison
            .column("p_method")?
            .str()?
            .into_iter()
            .map(|v| v.map(str::to_string))
            .collect();
        let gt_red = f64s(&comparison, "gt_reduction_pct")?;
        let gt_p = f64s(&comparison, "gt_p_value")?;
        let optional =
            |name: &str| f64s(&comparison, name).unwrap_or_else(|_| vec![None; method.len()]);
        let (gt_view_red, gt_view_p) = (
            optional("gt_view_reduction_pct"),
            optional("gt_view_p_value"),
        );
        let (curve_red, curve_p) = (optional("curve_reduction_pct"), optional("curve_p_value"));
        let pair = |name: &str| -> Vec<Option<(f64, f64)>> {
            let (red, p) = (
                optional(&format!("{name}_reduction_pct")),
                optional(&format!("{name}_p_value")),
            );
            red.into_iter().zip(p).map(|(r, p)| r.zip(p)).collect()
        };
        let (mismatch, region, reach, gt_view_reach) = (
            pair("hair_mismatch"),
            pair("gt_region"),
            pair("reach"),
            pair("gt_view_reach"),
        );
        Ok((0..method.len())
            .map(|i| Comparison {
                method: method[i].clone(),
                baseline: baseline[i].clone(),
                difference: diff[i].unwrap_or(f64::NAN),
                reduction_pct: red[i].unwrap_or(f64::NAN),
                ci: lo[i].zip(hi[i]),
                u: u[i],
                p: p[i],
                p_method: pm[i].clone(),
                gt: gt_red[i].zip(gt_p[i]),
                gt_view: gt_view_red[i].zip(gt_view_p[i]),
                curve: curve_red[i].zip(curve_p[i]),
                hair_mismatch: mismatch[i],
                gt_region: region[i],
                reach: reach[i],
                gt_view_reach: gt_view_reach[i],
            })
            .collect())
    })()
    .map_err(|e| column_err(dir, "comparison", e))?;

    // runs written before the table existed have none: nothing to show
    let validity = match folder.tables().join("validity.parquet").exists() {
        false => Vec::new(),
        true => {
            let df = read("validity")?;
            (|| -> PolarsResult<Vec<Validity>> {
                let iteration = u32s(&df, "iteration")?;
                let (fidelity, reach, truth, sign) = (
                    f64s(&df, "perception_fidelity")?,
                    f64s(&df, "metric_reach")?,
                    f64s(&df, "perceived_vs_truth")?,
                    f64s(&df, "sign_agreement")?,
                );
                let optional =
                    |name: &str| f64s(&df, name).unwrap_or_else(|_| vec![None; iteration.len()]);
                let error = optional("orientation_error_deg");
                let axis_error = optional("orientation_axis_error_deg");
                Ok((0..iteration.len())
                    .map(|i| Validity {
                        iteration: iteration[i],
                        perception_fidelity: fidelity[i],
                        metric_reach: reach[i],
                        perceived_vs_truth: truth[i],
                        sign_agreement: sign[i],
                        orientation_error_deg: error[i],
                        axis_error_deg: axis_error[i],
                    })
                    .collect())
            })()
            .map_err(|e| column_err(dir, "validity", e))?
        }
    };

    // a finished run's tables hold every trial of every method its config names
    let configured_trials = int("trials").filter(|&t| t > 0).ok_or_else(|| {
        format!(
            "{}: `experiment.trials` is not a positive whole number",
            folder.config().display()
        )
    })? as u32;
    if let Some(m) = methods.iter().find(|m| m.trials != configured_trials) {
        return Err(format!(
            "{}: the tables give method `{}` {} trials, {} gives {configured_trials}: these tables are \
             not this run's",
            dir.display(),
            m.name,
            m.trials,
            RunFolder::CONFIG
        ));
    }
    let configured_iterations = int("iterations").unwrap_or(0).max(0) as u32;
    let configured_methods: Vec<String> = config
        .get("method")
        .and_then(|m| m.as_array())
        .map(|a| {
            a.iter()
                .filter_map(|m| Some(m.get("name")?.as_str()?.to_string()))
                .collect()
        })
        .unwrap_or_default();
    let tables = Tables {
        summary: &summary,
        trials: &trials,
        iterations: &iterations,
        comparison: &comparison,
    };
    if let Some(problem) = tables
        .not_of(
            &configured_methods,
            configured_trials,
            configured_iterations,
        )
        .map_err(|e| column_err(dir, "summary/trials/iterations/comparison", e))?
    {
        return Err(format!(
            "{}: {problem}, but {} names methods {} ({configured_trials} trials, \
             {configured_iterations} iterations): these tables are not this run's",
            dir.display(),
            RunFolder::CONFIG,
            listed(&configured_methods)
        ));
    }
    let open_loop = section
        .and_then(|s| s.get("open_loop"))
        .and_then(|v| v.as_bool())
        .unwrap_or(false);
    let (experiment, description) = (text("name"), text("description"));
    let iterations = int("iterations").unwrap_or(0) as u32;
    let seed = provenance["experiment_seed"]
        .as_u64()
        .or(int("seed").map(|s| s as u64));
    Ok(Run {
        dir: dir.to_path_buf(),
        experiment,
        description,
        config_text,
        config,
        started_utc: provenance["started_utc"].as_str().map(str::to_string),
        git_commit: provenance["git_commit"].as_str().map(str::to_string),
        seed,
        trials: configured_trials,
        iterations,
        provenance_missing,
        inputs: provenance["inputs"]
            .as_object()
            .map(|o| {
                o.iter()
                    .filter_map(|(k, v)| Some((k.clone(), v["fnv1a64"].as_str()?.to_string())))
                    .collect()
            })
            .unwrap_or_default(),
        open_loop,
        methods,
        comparisons,
        validity,
    })
}

/// A method with the label it carries in tables and plots: its name, or `run/method` when
/// several runs are reported (see [`run_ids`]).
pub struct Labelled<'a> {
    pub label: String,
    pub method: &'a Method,
}

/// How each run is named in a report of several: its experiment's name, with the run
/// folder's name added when two runs share an experiment — so two `root-centric` rows of two
/// runs are always told apart. One run needs no name.
pub fn run_ids(runs: &[Run]) -> Vec<String> {
    let named: Vec<String> = runs
        .iter()
        .map(|r| {
            let same = runs.iter().filter(|o| o.experiment == r.experiment).count();
            let folder = r.dir.file_name().map(|f| f.to_string_lossy().to_string());
            match (same > 1, folder) {
                (true, Some(f)) => format!("{}@{f}", r.experiment),
                _ => r.experiment.clone(),
            }
        })
        .collect();
    // two folders of the same name (runs started in the same second under different parents)
    // are told apart by their position on the command line
    named
        .iter()
        .enumerate()
        .map(|(i, id)| {
            if named.iter().filter(|o| *o == id).count() > 1 {
                format!("{id}#{}", i + 1)
            } else {
                id.clone()
            }
        })
        .collect()
}

/// A method's label in a report of `runs` (`id` from [`run_ids`]).
pub fn method_label(runs: &[Run], id: &str, method: &str) -> String {
    if runs.len() > 1 {
        format!("{id}/{method}")
    } else {
        method.to_string()
    }
}

pub fn label(runs: &[Run]) -> Vec<Labelled<'_>> {
    let ids = run_ids(runs);
    runs.iter()
        .zip(ids)
        .flat_map(|(run, id)| {
            run.methods.iter().map(move |method| Labelled {
                label: method_label(runs, &id, &method.name),
                method,
            })
        })
        .collect()
}
