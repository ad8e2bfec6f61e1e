//! The run's tables (polars): `iterations`, `trials` and `summary`, each as Parquet and CSV.

use super::folder::RunFolder;
use super::IterationRecord;
use crate::stats;
use polars::prelude::*;
use std::fs::File;
use std::io::Write;
use std::path::Path;

pub const NAMES: [&str; 4] = ["iterations", "trials", "summary", "comparison"];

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

fn col<R, X>(name: &str, rows: &[R], f: impl Fn(&R) -> X) -> Column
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
    pub initial_gt_score: Option<f64>,
    pub final_gt_score: Option<f64>,
    pub final_gt_view_score: Option<f64>,
    pub strokes_executed: u32,
    pub strokes_refused: u32,
    pub fallbacks: u32,
}

/// Trials from sorted records (each trial's records consecutive, iteration 0 first).
pub fn trial_rows(sorted: &[IterationRecord]) -> Vec<TrialRow> {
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
                initial_gt_score: first.gt_score,
                final_gt_score: last.gt_score,
                final_gt_view_score: last.gt_view_score,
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
        col("initial_gt_score", rows, |x| x.initial_gt_score),
        col("final_gt_score", rows, |x| x.final_gt_score),
        col("final_gt_view_score", rows, |x| x.final_gt_view_score),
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
            }
        })
        .collect();
    DataFrame::new(vec![
        col("method", &c, |x| x.method.clone()),
        col("baseline", &c, |x| x.baseline.clone()),
        col("final_mean", &c, |x| x.mean),
        col("baseline_final_mean", &c, |x| x.baseline_mean),
        col("difference", &c, |x| x.mean - x.baseline_mean),
        col("reduction_pct", &c, |x| {
            100.0 * (x.baseline_mean - x.mean) / x.baseline_mean
        }),
        col("difference_ci95_low", &c, |x| x.ci.map(|c| c.0)),
        col("difference_ci95_high", &c, |x| x.ci.map(|c| c.1)),
        col("mann_whitney_u", &c, |x| x.test.map(|t| t.u)),
        col("p_value", &c, |x| x.test.map(|t| t.p)),
        col("p_method", &c, |x| {
            x.test.map(|t| t.method.name().to_string())
        }),
        col("gt_final_mean", &c, |x| x.gt.map(|g| g.0)),
        col("gt_baseline_final_mean", &c, |x| x.gt.map(|g| g.1)),
        col("gt_reduction_pct", &c, |x| {
            x.gt.map(|g| 100.0 * (g.1 - g.0) / g.1)
        }),
        col("gt_p_value", &c, |x| x.gt.map(|g| g.2.p)),
        col("gt_view_final_mean", &c, |x| x.gt_view.map(|g| g.0)),
        col("gt_view_baseline_final_mean", &c, |x| {
            x.gt_view.map(|g| g.1)
        }),
        col("gt_view_reduction_pct", &c, |x| {
            x.gt_view.map(|g| 100.0 * (g.1 - g.0) / g.1)
        }),
        col("gt_view_p_value", &c, |x| x.gt_view.map(|g| g.2.p)),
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
    let rows = trial_rows(&sorted);
    let frames = [
        ("iterations", iterations(&sorted)),
        ("trials", trials(&rows)),
        ("summary", summary(&rows, methods)),
        ("comparison", comparison(&rows, with)),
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
fn write_frame(dir: &Path, name: &str, df: &mut DataFrame) -> Result<(), String> {
    let write = |ext: &str, df: &mut DataFrame| -> Result<(), String> {
        let path = dir.join(format!("{name}.{ext}"));
        let tmp = dir.join(format!(".{name}.{ext}.tmp"));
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
        let mut file = File::create(&tmp).map_err(|e| err(&e))?;
        let written = file.write_all(&bytes).and_then(|()| file.sync_all());
        if let Err(e) = written {
            let _ = std::fs::remove_file(&tmp);
            return Err(err(&e));
        }
        std::fs::rename(&tmp, &path).map_err(|e| err(&e))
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
