//! The run's tables (polars): `iterations`, `trials` and `summary`, each as Parquet and CSV.

use super::folder::RunFolder;
use super::IterationRecord;
use crate::stats;
use polars::prelude::*;
use std::fs::File;
use std::path::Path;

pub const NAMES: [&str; 5] = ["iterations", "trials", "summary", "comparison", "validity"];

/// Records in table order: methods as the experiment lists them, then trial, then iteration.
pub fn sorted(records: &[IterationRecord], methods: &[String]) -> Vec<IterationRecord> {
    let rank = |m: &str| methods.iter().position(|x| x == m).unwrap_or(usize::MAX);
    let mut v = records.to_vec();
    v.sort_by(|a, b| {
        (rank(&a.method), &a.method, a.trial, a.iteration).cmp(&(
            rank(&b.method),
            &b.method,
            b.trial,
            b.iteration,
        ))
    });
    v
}

/// A column of `f` over `rows`.
pub fn col<R, X>(name: &str, rows: &[R], f: impl Fn(&R) -> X) -> Column
where
    Series: NamedFrom<Vec<X>, [X]>,
{
    Column::new(name.into(), rows.iter().map(f).collect::<Vec<X>>())
}

/// One row per iteration.
pub fn iterations(records: &[IterationRecord]) -> PolarsResult<DataFrame> {
    let r = records;
    DataFrame::new(vec![
        col("method", r, |x| x.method.clone()),
        col("trial", r, |x| x.trial),
        col("iteration", r, |x| x.iteration),
        col("seed", r, |x| x.seed),
        col("score", r, |x| x.score),
        col("gt_score", r, |x| x.gt_score),
        col("gt_view_score", r, |x| x.gt_view_score),
        col("gt_region_score", r, |x| x.gt_region_score),
        col("gt_hair_mismatch", r, |x| x.gt_hair_mismatch),
        col("orientation_error_deg", r, |x| x.orientation_error_deg),
        col("orientation_axis_error_deg", r, |x| {
            x.orientation_axis_error_deg
        }),
        col("directed", r, |x| x.directed),
        col("mask_px", r, |x| x.mask_px),
        col("mismatched_px", r, |x| x.mismatched_px),
        col("regions", r, |x| x.regions),
        col("candidates", r, |x| x.candidates),
        col("strokes_planned", r, |x| x.strokes_planned),
        col("strokes_executed", r, |x| x.strokes_executed),
        col("strokes_refused", r, |x| x.strokes_refused),
        col("fallbacks", r, |x| x.fallbacks),
        col("t_capture_ms", r, |x| x.timing.capture_ms),
        col("t_perceive_ms", r, |x| x.timing.perceive_ms),
        col("t_plan_ms", r, |x| x.timing.plan_ms),
        col("t_trajectory_ms", r, |x| x.timing.trajectory_ms),
        col("t_execute_ms", r, |x| x.timing.execute_ms),
    ])
}

/// A finished trial, summarised.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialRow {
    pub method: String,
    pub trial: u32,
    pub seed: u64,
    pub iterations: u32,
    pub initial_score: f64,
    pub final_score: f64,
    pub best_score: f64,
    /// The mean difference over iterations 0..=N: the area under the trial's convergence
    /// curve over its length, which rewards getting close early as well as ending close.
    pub mean_over_iterations: f64,
    pub initial_gt_score: Option<f64>,
    pub final_gt_score: Option<f64>,
    pub final_gt_view_score: Option<f64>,
    /// The ground truth over both heads' hair regions at the end (`gt_region_score`).
    pub final_gt_region_score: Option<f64>,
    /// The world's hair masks at the end: 1 − IoU of the current hair with the target's.
    pub final_gt_hair_mismatch: Option<f64>,
    /// How fast: the first iteration whose difference is at most `reach` × the trial's
    /// initial difference (`[report] reach`); one past the last iteration when none is.
    pub iterations_to_reach: u32,
    /// The `reach` those two count to.
    pub reach_goal: f64,
    /// The same by the true angles over the perceived masks (`gt_view_score`): the truth on
    /// the metric's own masks. Not the full ground truth: with another head as the target its
    /// floor (hair where the target has none) is most of the initial difference, so it never
    /// halves.
    pub gt_view_iterations_to_reach: Option<u32>,
    pub strokes_executed: u32,
    pub strokes_refused: u32,
    pub fallbacks: u32,
}

/// The first iteration of `scores` (iteration 0 first) at most `reach` × the first; one past
/// the last when none is, so a trial that never gets there ranks behind every one that does.
fn iterations_to_reach(scores: &[f64], reach: f64) -> u32 {
    let goal = reach * scores.first().copied().unwrap_or(f64::NAN);
    scores
        .iter()
        .position(|&s| s <= goal)
        .unwrap_or(scores.len()) as u32
}

/// Trials from sorted records (each trial's records consecutive, iteration 0 first); `reach`
/// is the fraction of the initial difference [`TrialRow::iterations_to_reach`] counts to.
pub fn trial_rows(sorted: &[IterationRecord], reach: f64) -> Vec<TrialRow> {
    sorted
        .chunk_by(|a, b| a.method == b.method && a.trial == b.trial)
        .map(|rs| {
            let (first, last) = (&rs[0], &rs[rs.len() - 1]);
            TrialRow {
                method: first.method.clone(),
                trial: first.trial,
                seed: first.seed,
                iterations: last.iteration,
                initial_score: first.score,
                final_score: last.score,
                best_score: rs.iter().map(|r| r.score).fold(f64::INFINITY, f64::min),
                mean_over_iterations: stats::mean(&rs.iter().map(|r| r.score).collect::<Vec<_>>()),
                initial_gt_score: first.gt_score,
                final_gt_score: last.gt_score,
                final_gt_view_score: last.gt_view_score,
                final_gt_region_score: last.gt_region_score,
                final_gt_hair_mismatch: last.gt_hair_mismatch,
                iterations_to_reach: iterations_to_reach(
                    &rs.iter().map(|r| r.score).collect::<Vec<_>>(),
                    reach,
                ),
                reach_goal: reach,
                gt_view_iterations_to_reach: rs
                    .iter()
                    .map(|r| r.gt_view_score)
                    .collect::<Option<Vec<f64>>>()
                    .map(|s| iterations_to_reach(&s, reach)),
                strokes_executed: rs.iter().map(|r| r.strokes_executed).sum(),
                strokes_refused: rs.iter().map(|r| r.strokes_refused).sum(),
                fallbacks: rs.iter().map(|r| r.fallbacks).sum(),
            }
        })
        .collect()
}

pub fn trials(rows: &[TrialRow]) -> PolarsResult<DataFrame> {
    DataFrame::new(vec![
        col("method", rows, |x| x.method.clone()),
        col("trial", rows, |x| x.trial),
        col("seed", rows, |x| x.seed),
        col("iterations", rows, |x| x.iterations),
        col("initial_score", rows, |x| x.initial_score),
        col("final_score", rows, |x| x.final_score),
        col("best_score", rows, |x| x.best_score),
        col("mean_over_iterations", rows, |x| x.mean_over_iterations),
        col("initial_gt_score", rows, |x| x.initial_gt_score),
        col("final_gt_score", rows, |x| x.final_gt_score),
        col("final_gt_view_score", rows, |x| x.final_gt_view_score),
        col("final_gt_region_score", rows, |x| x.final_gt_region_score),
        col("final_gt_hair_mismatch", rows, |x| x.final_gt_hair_mismatch),
        col("iterations_to_reach", rows, |x| x.iterations_to_reach),
        col("reach_goal", rows, |x| x.reach_goal),
        col("gt_view_iterations_to_reach", rows, |x| {
            x.gt_view_iterations_to_reach
        }),
        col("strokes_executed", rows, |x| x.strokes_executed),
        col("strokes_refused", rows, |x| x.strokes_refused),
        col("fallbacks", rows, |x| x.fallbacks),
    ])
}

/// One row per method: the final difference over trials.
pub fn summary(rows: &[TrialRow], methods: &[String]) -> PolarsResult<DataFrame> {
    struct S {
        method: String,
        trials: u32,
        mean: f64,
        std: f64,
        median: f64,
        q1: f64,
        q3: f64,
        initial_mean: f64,
        gt_mean: Option<f64>,
        gt_std: Option<f64>,
        gt_view_mean: Option<f64>,
    }
    let s: Vec<S> = methods
        .iter()
        .map(|m| {
            let mine: Vec<&TrialRow> = rows.iter().filter(|r| &r.method == m).collect();
            let finals: Vec<f64> = mine.iter().map(|r| r.final_score).collect();
            let initials: Vec<f64> = mine.iter().map(|r| r.initial_score).collect();
            // only when every trial has one
            let all = |f: fn(&TrialRow) -> Option<f64>| -> Option<Vec<f64>> {
                let v: Option<Vec<f64>> = mine.iter().map(|r| f(r)).collect();
                v.filter(|v| !v.is_empty())
            };
            let gts = all(|r| r.final_gt_score);
            let gt_views = all(|r| r.final_gt_view_score);
            S {
                method: m.clone(),
                trials: mine.len() as u32,
                mean: stats::mean(&finals),
                std: stats::std_dev(&finals),
                median: stats::median(&finals),
                q1: stats::quantile(&finals, 0.25),
                q3: stats::quantile(&finals, 0.75),
                initial_mean: stats::mean(&initials),
                gt_mean: gts.as_deref().map(stats::mean),
                gt_std: gts.as_deref().map(stats::std_dev),
                gt_view_mean: gt_views.as_deref().map(stats::mean),
            }
        })
        .collect();
    DataFrame::new(vec![
        col("method", &s, |x| x.method.clone()),
        col("trials", &s, |x| x.trials),
        col("final_mean", &s, |x| x.mean),
        col("final_std", &s, |x| x.std),
        col("final_median", &s, |x| x.median),
        col("final_q1", &s, |x| x.q1),
        col("final_q3", &s, |x| x.q3),
        col("final_iqr", &s, |x| x.q3 - x.q1),
        col("initial_mean", &s, |x| x.initial_mean),
        col("final_gt_mean", &s, |x| x.gt_mean),
        col("final_gt_std", &s, |x| x.gt_std),
        col("final_gt_view_mean", &s, |x| x.gt_view_mean),
    ])
}

/// How the comparison table is computed.
#[derive(Clone, Debug)]
pub struct CompareWith {
    /// (method, baseline) pairs, one row each.
    pub pairs: Vec<(String, String)>,
    pub bootstrap: u32,
    /// Seeds the bootstrap (with the pair of method names).
    pub seed: u64,
    /// The fraction of the initial difference iterations-to-reach counts to (`[report] reach`).
    pub reach: f64,
}

/// One row per (method, baseline) pair: the method's final difference against the baseline's.
pub fn comparison(rows: &[TrialRow], with: &CompareWith) -> PolarsResult<DataFrame> {
    struct C {
        method: String,
        baseline: String,
        mean: f64,
        baseline_mean: f64,
        ci: Option<(f64, f64)>,
        test: Option<stats::MannWhitney>,
        /// The same by the world's ground truth, when every trial of both has one.
        gt: Option<(f64, f64, stats::MannWhitney)>,
        /// And by the ground truth over the perceived masks (`gt_view_score`).
        gt_view: Option<(f64, f64, stats::MannWhitney)>,
        /// And by the ground truth over both heads' hair regions (`gt_region_score`).
        gt_region: Option<(f64, f64, stats::MannWhitney)>,
        /// And by the mean over iterations (the convergence curve's area).
        curve: Option<(f64, f64, stats::MannWhitney)>,
        /// And by the hair masks' mismatch at the end (1 − IoU, ground truth).
        hair_mismatch: Option<(f64, f64, stats::MannWhitney)>,
        /// And by the iterations to reach `reach` × the initial difference, perceived and by
        /// the true angles over the perceived masks.
        reach: Option<(f64, f64, stats::MannWhitney)>,
        gt_view_reach: Option<(f64, f64, stats::MannWhitney)>,
    }
    let finals = |m: &str| -> Vec<f64> {
        rows.iter()
            .filter(|r| r.method == m)
            .map(|r| r.final_score)
            .collect()
    };
    // means and the test of an optional per-trial value, when every trial of both has one
    let optional = |m: &str, base: &str, f: fn(&TrialRow) -> Option<f64>| {
        let of = |name: &str| -> Option<Vec<f64>> {
            rows.iter().filter(|r| r.method == name).map(f).collect()
        };
        let (a, b) = (of(m)?, of(base)?);
        stats::mann_whitney(&a, &b).map(|t| (stats::mean(&a), stats::mean(&b), t))
    };
    let c: Vec<C> = with
        .pairs
        .iter()
        .map(|(m, base)| {
            let (a, b) = (finals(m), finals(base));
            let seed = hairloop_api::derive_seed(with.seed, &format!("bootstrap/{m}/{base}"));
            C {
                method: m.clone(),
                baseline: base.clone(),
                mean: stats::mean(&a),
                baseline_mean: stats::mean(&b),
                ci: stats::bootstrap_mean_difference(&a, &b, with.bootstrap, 0.95, seed),
                test: stats::mann_whitney(&a, &b),
                gt: optional(m, base, |r| r.final_gt_score),
                gt_view: optional(m, base, |r| r.final_gt_view_score),
                gt_region: optional(m, base, |r| r.final_gt_region_score),
                curve: optional(m, base, |r| Some(r.mean_over_iterations)),
                hair_mismatch: optional(m, base, |r| r.final_gt_hair_mismatch),
                reach: optional(m, base, |r| Some(r.iterations_to_reach as f64)),
                gt_view_reach: optional(m, base, |r| r.gt_view_iterations_to_reach.map(f64::from)),
            }
        })
        .collect();
    let mut columns = vec![
        col("method", &c, |x| x.method.clone()),
        col("baseline", &c, |x| x.baseline.clone()),
        col("final_mean", &c, |x| x.mean),
        col("baseline_final_mean", &c, |x| x.baseline_mean),
        col("difference", &c, |x| x.mean - x.baseline_mean),
        col("reduction_pct", &c, |x| {
            crate::stats::reduction_pct(x.mean, x.baseline_mean)
        }),
        col("difference_ci95_low", &c, |x| x.ci.map(|c| c.0)),
        col("difference_ci95_high", &c, |x| x.ci.map(|c| c.1)),
        col("mann_whitney_u", &c, |x| x.test.map(|t| t.u)),
        col("p_value", &c, |x| x.test.map(|t| t.p)),
        col("p_method", &c, |x| {
            x.test.map(|t| t.method.name().to_string())
        }),
    ];
    // a metric's four column names, and its (mean, baseline mean, test) of a pair
    type Metric = (
        [&'static str; 4],
        fn(&C) -> Option<(f64, f64, stats::MannWhitney)>,
    );
    let metrics: [Metric; 7] = [
        (
            [
                "gt_final_mean",
                "gt_baseline_final_mean",
                "gt_reduction_pct",
                "gt_p_value",
            ],
            |x| x.gt,
        ),
        (
            [
                "gt_view_final_mean",
                "gt_view_baseline_final_mean",
                "gt_view_reduction_pct",
                "gt_view_p_value",
            ],
            |x| x.gt_view,
        ),
        (
            [
                "gt_region_final_mean",
                "gt_region_baseline_final_mean",
                "gt_region_reduction_pct",
                "gt_region_p_value",
            ],
            |x| x.gt_region,
        ),
        (
            [
                "curve_final_mean",
                "curve_baseline_mean",
                "curve_reduction_pct",
                "curve_p_value",
            ],
            |x| x.curve,
        ),
        (
            [
                "hair_mismatch_final_mean",
                "hair_mismatch_baseline_final_mean",
                "hair_mismatch_reduction_pct",
                "hair_mismatch_p_value",
            ],
            |x| x.hair_mismatch,
        ),
        (
            [
                "reach_mean",
                "reach_baseline_mean",
                "reach_reduction_pct",
                "reach_p_value",
            ],
            |x| x.reach,
        ),
        (
            [
                "gt_view_reach_mean",
                "gt_view_reach_baseline_mean",
                "gt_view_reach_reduction_pct",
                "gt_view_reach_p_value",
            ],
            |x| x.gt_view_reach,
        ),
    ];
    // each: the method's mean, the baseline's, the reduction in % and the Mann–Whitney p
    for ([mean, base, reduction, p], f) in metrics {
        columns.extend([
            col(mean, &c, |x| f(x).map(|g| g.0)),
            col(base, &c, |x| f(x).map(|g| g.1)),
            col(reduction, &c, |x| {
                f(x).map(|g| crate::stats::reduction_pct(g.0, g.1))
            }),
            col(p, &c, |x| f(x).map(|g| g.2.p)),
        ]);
    }
    DataFrame::new(columns)
}

/// How far the paper's metric can be trusted in this run, iteration by iteration, over every
/// trial of every method (worlds with ground truth only; no rows without one):
/// `perception_fidelity`, Spearman's ρ of the perceived difference with `gt_view` (the true
/// angles over the same masks, so only orientation perception separates them);
/// `metric_reach`, ρ of `gt_view` with the full ground truth (what the eroded masks hide);
/// `perceived_vs_truth`, ρ of the perceived difference with the full ground truth; and
/// `sign_agreement`, the share of steps into this iteration whose perceived change has the
/// sign of the `gt_view` change (steps the truth sees as no change left out); and
/// `orientation_error_deg`, the perceived current field's mean error against the truth over the
/// scored pixels, averaged over the trials (what moves the perceived score off `gt_view`), and
/// `orientation_axis_error_deg`, the same of the axis alone.
pub fn validity(sorted: &[IterationRecord]) -> PolarsResult<DataFrame> {
    struct V {
        iteration: u32,
        pairs: u32,
        fidelity: Option<f64>,
        reach: Option<f64>,
        versus_truth: Option<f64>,
        sign_agreement: Option<f64>,
        steps: u32,
        orientation_error_deg: Option<f64>,
        axis_error_deg: Option<f64>,
    }
    let last = sorted.iter().map(|r| r.iteration).max();
    let trials: Vec<&[IterationRecord]> = sorted
        .chunk_by(|a, b| a.method == b.method && a.trial == b.trial)
        .collect();
    let mut rows = Vec::new();
    for k in 0..=last.unwrap_or(0) {
        let at: Vec<(f64, f64, Option<f64>)> = sorted
            .iter()
            .filter(|r| r.iteration == k)
            .filter_map(|r| Some((r.score, r.gt_view_score?, r.gt_score)))
            .collect();
        if at.is_empty() {
            continue;
        }
        let perceived: Vec<f64> = at.iter().map(|x| x.0).collect();
        let view: Vec<f64> = at.iter().map(|x| x.1).collect();
        let truth: Option<Vec<f64>> = at.iter().map(|x| x.2).collect();
        let mean_of = |f: fn(&IterationRecord) -> Option<f64>| {
            let v: Vec<f64> = sorted
                .iter()
                .filter(|r| r.iteration == k)
                .filter_map(f)
                .collect();
            (!v.is_empty()).then(|| stats::mean(&v))
        };
        let (mut agree, mut steps) = (0u32, 0u32);
        for t in &trials {
            let step = t.windows(2).find(|w| w[1].iteration == k);
            let Some([before, after]) = step else {
                continue;
            };
            let (Some(v0), Some(v1)) = (before.gt_view_score, after.gt_view_score) else {
                continue;
            };
            let truth_change = v1 - v0;
            if truth_change == 0.0 {
                continue;
            }
            steps += 1;
            agree += ((after.score - before.score) * truth_change > 0.0) as u32;
        }
        rows.push(V {
            iteration: k,
            pairs: at.len() as u32,
            fidelity: stats::spearman(&perceived, &view),
            reach: truth.as_ref().and_then(|t| stats::spearman(&view, t)),
            versus_truth: truth.as_ref().and_then(|t| stats::spearman(&perceived, t)),
            sign_agreement: (steps > 0).then(|| agree as f64 / steps as f64),
            steps,
            orientation_error_deg: mean_of(|r| r.orientation_error_deg),
            axis_error_deg: mean_of(|r| r.orientation_axis_error_deg),
        });
    }
    DataFrame::new(vec![
        col("iteration", &rows, |x| x.iteration),
        col("pairs", &rows, |x| x.pairs),
        col("perception_fidelity", &rows, |x| x.fidelity),
        col("metric_reach", &rows, |x| x.reach),
        col("perceived_vs_truth", &rows, |x| x.versus_truth),
        col("sign_agreement", &rows, |x| x.sign_agreement),
        col("sign_steps", &rows, |x| x.steps),
        col("orientation_error_deg", &rows, |x| x.orientation_error_deg),
        col("orientation_axis_error_deg", &rows, |x| x.axis_error_deg),
    ])
}

/// Writes all the tables into the run's `tables/` as Parquet and CSV.
pub fn write_all(
    run: &RunFolder,
    records: &[IterationRecord],
    methods: &[String],
    with: &CompareWith,
) -> Result<(), String> {
    let dir = run.tables();
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let sorted = sorted(records, methods);
    let rows = trial_rows(&sorted, with.reach);
    let frames = [
        ("iterations", iterations(&sorted)),
        ("trials", trials(&rows)),
        ("summary", summary(&rows, methods)),
        ("comparison", comparison(&rows, with)),
        ("validity", validity(&sorted)),
    ];
    for (name, frame) in frames {
        let mut df = frame.map_err(|e| format!("building table {name}: {e}"))?;
        write_frame(&dir, name, &mut df)?;
    }
    Ok(())
}

/// Writes `name.parquet` and `name.csv`, each via a temporary file renamed into place, so a
/// crash never leaves a half-written table under the final name. The table is encoded in
/// memory first: a failing write is then an I/O error that says what failed ("No space left on
/// device"), not an encoder's ("Invalid thrift: transport error").
pub fn write_frame(dir: &Path, name: &str, df: &mut DataFrame) -> Result<(), String> {
    let write = |ext: &str, df: &mut DataFrame| -> Result<(), String> {
        let path = dir.join(format!("{name}.{ext}"));
        let err = |e: &dyn std::fmt::Display| format!("writing {}: {e}", path.display());
        let mut bytes = Vec::new();
        match ext {
            "csv" => CsvWriter::new(&mut bytes)
                .finish(df)
                .map_err(|e| format!("encoding table {name} as CSV: {e}"))?,
            _ => {
                ParquetWriter::new(&mut bytes)
                    .finish(df)
                    .map_err(|e| format!("encoding table {name} as Parquet: {e}"))?;
            }
        }
        super::folder::replace_file(&path, &bytes).map_err(|e| err(&e))
    };
    write("parquet", df)?;
    write("csv", df)
}

/// Reads a stored table back.
pub fn read(run: &RunFolder, name: &str) -> Result<DataFrame, String> {
    let path = run.tables().join(format!("{name}.parquet"));
    let file = File::open(&path).map_err(|e| format!("cannot open {}: {e}", path.display()))?;
    ParquetReader::new(file)
        .finish()
        .map_err(|e| format!("cannot read {}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(trial: u32, iteration: u32, score: f64, view: f64, truth: f64) -> IterationRecord {
        IterationRecord {
            method: "m".into(),
            trial,
            iteration,
            score,
            gt_view_score: Some(view),
            gt_score: Some(truth),
            ..Default::default()
        }
    }

    fn column(df: &DataFrame, name: &str) -> Vec<Option<f64>> {
        df.column(name)
            .unwrap()
            .f64()
            .unwrap()
            .into_iter()
            .collect()
    }

    #[test]
    fn validity_ranks_the_perceived_scores_against_the_truth_per_iteration() {
        // perceived = a monotone function of gt_view; the full truth ranks the other way
        let mut records = Vec::new();
        for t in 0..4 {
            for i in 0..3 {
                let view = 1.0 - 0.1 * i as f64 - 0.05 * t as f64;
                records.push(record(t, i, 2.0 * view + 0.1, view, -view));
            }
        }
        let df = validity(&records).unwrap();
        assert_eq!(df.height(), 3);
        assert_eq!(column(&df, "perception_fidelity"), vec![Some(1.0); 3]);
        assert_eq!(column(&df, "metric_reach"), vec![Some(-1.0); 3]);
        let sign = column(&df, "sign_agreement");
        assert_eq!(
            sign,
            [None, Some(1.0), Some(1.0)],
            "no step into iteration 0"
        );

        // one trial whose perceived score rises into iteration 2 while the truth falls
        let i = records
            .iter()
            .position(|r| r.trial == 3 && r.iteration == 2)
            .unwrap();
        records[i].score = 5.0;
        let df = validity(&records).unwrap();
        assert_eq!(column(&df, "sign_agreement")[2], Some(0.75));
        assert!(column(&df, "perception_fidelity")[2].unwrap() < 1.0);

        // no ground truth: no rows
        for r in &mut records {
            r.gt_view_score = None;
        }
        assert_eq!(validity(&records).unwrap().height(), 0);
    }

    #[test]
    fn iterations_to_reach_counts_to_the_first_iteration_at_the_fraction() {
        let scores = [0.8, 0.6, 0.45, 0.39, 0.5];
        assert_eq!(
            iterations_to_reach(&scores, 0.5),
            3,
            "0.39 ≤ 0.4, 0.45 is not"
        );
        assert_eq!(
            iterations_to_reach(&scores, 0.75),
            1,
            "≤ counts: 0.6 = 0.75 × 0.8"
        );
        assert_eq!(iterations_to_reach(&scores, 1.0), 0);
        assert_eq!(
            iterations_to_reach(&scores, 0.1),
            5,
            "never reached: one past the last iteration"
        );
        // per trial, perceived and by the true angles over the perceived masks
        let records: Vec<IterationRecord> = [(0.8, 1.0), (0.3, 0.9), (0.2, 0.4)]
            .iter()
            .enumerate()
            .map(|(i, &(s, v))| record(0, i as u32, s, v, 0.0))
            .collect();
        let row = &trial_rows(&records, 0.5)[0];
        assert_eq!(
            (row.iterations_to_reach, row.gt_view_iterations_to_reach),
            (1, Some(2))
        );
    }

    #[test]
    fn mean_over_iterations_is_the_convergence_curves_area_over_its_length() {
        let records: Vec<IterationRecord> = [0.9, 0.6, 0.3]
            .iter()
            .enumerate()
            .map(|(i, &s)| record(0, i as u32, s, s, s))
            .collect();
        let rows = trial_rows(&records, 0.5);
        assert!((rows[0].mean_over_iterations - 0.6).abs() < 1e-12);
        assert_eq!(rows[0].final_score, 0.3);
    }
}
