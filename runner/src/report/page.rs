//! The report's text: `report.html` (one file, pictures embedded) and `report.md` (pictures
//! beside it in `plots/`). Both are built from the same rows, so they always agree.

use super::load::{Comparison, Labelled, Run};
use super::plots::Figures;
use super::PLOTS_DIR;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write;

/// A table as header and rows of already formatted cells.
pub(super) struct Table {
    header: Vec<&'static str>,
    rows: Vec<Vec<String>>,
}

pub(super) fn num(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.4}")
    } else {
        "–".into()
    }
}

/// `[low, high]`, or a dash without an interval.
pub(super) fn interval(ci: Option<(f64, f64)>) -> String {
    ci.map_or("–".into(), |(a, b)| format!("[{}, {}]", num(a), num(b)))
}

pub(super) fn p_value(p: f64) -> String {
    if p < 1e-4 {
        return format!("{p:.2e}");
    }
    // enough decimals that a p below the 5 % level is not shown as 0.0500
    (4..=8)
        .map(|decimals| format!("{p:.decimals$}"))
        .find(|shown| shown.parse::<f64>().is_ok_and(|v| (v < 0.05) == (p < 0.05)))
        .unwrap_or_else(|| format!("{p:e}"))
}

/// Table I: the final difference of every method.
fn table_one(methods: &[Labelled<'_>]) -> Table {
    Table {
        header: vec![
            "method",
            "trials",
            "final difference (rad), mean ± s.d.",
            "median",
            "IQR [Q1, Q3]",
            "initial mean",
            "ground truth final, mean ± s.d.",
        ],
        rows: methods
            .iter()
            .map(|l| {
                let m = l.method;
                vec![
                    l.label.clone(),
                    m.trials.to_string(),
                    format!("{} ± {}", num(m.final_mean), num(m.final_std)),
                    num(m.final_median),
                    format!(
                        "{} [{}, {}]",
                        num(m.final_q3 - m.final_q1),
                        num(m.final_q1),
                        num(m.final_q3)
                    ),
                    num(m.initial_mean),
                    match (m.gt_mean, m.gt_std) {
                        (Some(a), Some(b)) => format!("{} ± {}", num(a), num(b)),
                        _ => "–".into(),
                    },
                ]
            })
            .collect(),
    }
}

/// Each method against its baseline: its run's own, or the one chosen across runs.
fn comparison_table(comparisons: &[Comparison]) -> Table {
    Table {
        header: vec![
            "method",
            "baseline",
            "difference of means (rad)",
            "95% bootstrap CI",
            "reduction",
            "Mann–Whitney U",
            "p (two-sided)",
            "ground truth: reduction, p",
            "ground truth over the perceived masks: reduction, p",
        ],
        rows: comparisons
            .iter()
            .map(|c| {
                vec![
                    c.method.clone(),
                    c.baseline.clone(),
                    num(c.difference),
                    interval(c.ci),
                    format!("{:.1} %", c.reduction_pct),
                    c.u.map_or("–".into(), |u| format!("{u}")),
                    match (c.p, &c.p_method) {
                        (Some(p), Some(m)) => format!("{} ({m})", p_value(p)),
                        _ => "–".into(),
                    },
                    reduction_and_p(c.gt),
                    reduction_and_p(c.gt_view),
                ]
            })
            .collect(),
    }
}

/// What the "how fast" table means, with the `[report] reach` the runs used.
fn beside_explain(runs: &[Run]) -> String {
    let mut goals: Vec<String> = runs
        .iter()
        .flat_map(|r| r.methods.iter().filter_map(|m| m.reach_rule))
        .map(|(r, _)| format!("{r}"))
        .collect();
    goals.sort();
    goals.dedup();
    let goal = match goals.as_slice() {
        [one] => format!("`[report] reach` = {one}"),
        [] => "`[report] reach`".to_string(),
        many => format!("`[report] reach` ({} in these runs)", many.join(", ")),
    };
    format!(
        "Metrics beside the final difference, each as the method's reduction against the \
         baseline and a two-sided Mann–Whitney p. Mean over iterations: the area under the \
         convergence curve over its length (close early as well as at the end). Iterations to \
         reach: the first iteration whose difference is at most {goal} of the trial's initial \
         difference, a trial that never gets there counting one past its last iteration (runs \
         with different goals or lengths are not compared by it); perceived, and by the true \
         angles over the perceived masks (with another head as the target the full ground \
         truth's floor — hair where that head has none — is most of its initial value). \
         Hair-mask mismatch: the share of the union of the current and the target hair (the \
         world's masks) where only one has hair, 1 − IoU, at the end — hair left where the \
         target has none or missing where it has some, which the eroded orientation metric \
         cannot see. Ground truth over the hair regions: the final difference by the true \
         angles over both heads' hair regions (their strand masks closed by {close} px, the \
         gaps between strands filled; not eroded): where the full ground truth counts every \
         current strand pixel between another head's strands as maximally different, this \
         counts the maximum only outside that head's hair region — the style, not the \
         strands' registration. Each p is its own test's, not corrected for the several shown \
         for one pair of methods (nor for the pairs): at 5 % each, one in twenty comparisons of \
         alike methods comes out \"significant\" by chance.",
        close = hairloop_perceive::REGION_CLOSE
    )
}

/// How fast each method gets there, and what the paper's metric cannot see.
fn beside_table(comparisons: &[Comparison]) -> Table {
    Table {
        header: vec![
            "method",
            "baseline",
            "mean over iterations",
            "iterations to reach",
            "iterations to reach, true angles over the perceived masks",
            "hair-mask mismatch (1 − IoU), ground truth",
            "ground truth over the hair regions",
        ],
        rows: comparisons
            .iter()
            .map(|c| {
                vec![
                    c.method.clone(),
                    c.baseline.clone(),
                    reduction_and_p(c.curve),
                    reduction_and_p(c.reach),
                    reduction_and_p(c.gt_view_reach),
                    reduction_and_p(c.hair_mismatch),
                    reduction_and_p(c.gt_region),
                ]
            })
            .collect(),
    }
}

/// A reduction in % and its p; "–" when there is none or it is not a number (a baseline
/// mean of 0: e.g. every trial of both reaching the goal at iteration 0).
fn reduction_and_p(v: Option<(f64, f64)>) -> String {
    match v {
        Some((r, p)) if r.is_finite() && p.is_finite() => {
            format!("{r:.1} %, p = {}", p_value(p))
        }
        _ => "–".into(),
    }
}

/// Below this rank correlation of the perceived final difference with `gt_view`, a report
/// warns that perception decides the verdict more than the hair does.
pub const FIDELITY_WARNING: f64 = 0.9;

const VALIDITY_EXPLAIN: &str = "How far the paper's metric tracks the simulator's truth, over \
every trial of every method. Perception fidelity: Spearman's ρ of the perceived difference with \
the true angles over the same masks (only orientation perception separates them). Metric reach: \
ρ of that with the full ground truth (what the eroded masks hide). Sign agreement: the share of \
steps into the iteration whose perceived change has the true change's sign. Orientation error: \
the perceived current field's mean angular error against the truth over the scored pixels, \
averaged over trials, and the same of its axis alone (root → tip flips not counted; equal for an \
undirected field). Pooled over methods that end far apart, ρ is higher than within any one \
of them.";

/// The metric's validity in one run: a summary sentence, a warning when perception fidelity
/// at the last iteration is low, and the per-iteration table. `None` without ground truth.
pub(super) fn validity(run: &Run) -> Option<(String, Option<String>, Table)> {
    let last = run.validity.last()?;
    let rho = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.2}"));
    let share = |v: Option<f64>| v.map_or("–".into(), |v| format!("{:.0} %", 100.0 * v));
    let degrees = |v: Option<f64>| v.map_or("–".into(), |v| format!("{v:.1}"));
    let summary = format!(
        "At the last iteration ({}): perception fidelity ρ = {}, metric reach ρ = {}, \
         perceived vs full ground truth ρ = {}, sign agreement {}.",
        last.iteration,
        rho(last.perception_fidelity),
        rho(last.metric_reach),
        rho(last.perceived_vs_truth),
        share(last.sign_agreement)
    );
    let warning = match last.perception_fidelity {
        Some(f) if f >= FIDELITY_WARNING => None,
        Some(f) => Some(format!(
            "Perception fidelity at the last iteration is {} (below {FIDELITY_WARNING}): \
             the perceived ranking of final states follows orientation perception more than the \
             hair, so read a perceived verdict together with its ground-truth columns.",
            below(f)
        )),
        None => Some(
            "Perception fidelity at the last iteration cannot be computed (too few trials, or \
             no spread among their final differences), so nothing checks the perceived ranking \
             against the truth: read a perceived verdict together with its ground-truth columns."
                .to_string(),
        ),
    };
    let table = Table {
        header: vec![
            "iteration",
            "perception fidelity ρ",
            "metric reach ρ",
            "perceived vs truth ρ",
            "sign agreement",
            "orientation error (°)",
            "axis error (°)",
        ],
        rows: run
            .validity
            .iter()
            .map(|v| {
                vec![
                    v.iteration.to_string(),
                    rho(v.perception_fidelity),
                    rho(v.metric_reach),
                    rho(v.perceived_vs_truth),
                    share(v.sign_agreement),
                    degrees(v.orientation_error_deg),
                    degrees(v.axis_error_deg),
                ]
            })
            .collect(),
    };
    Some((summary, warning, table))
}

/// A value under a threshold, cut (not rounded) to three decimals: 0.8985 rounds to the 0.90
/// it is said to be below.
fn below(v: f64) -> String {
    format!("{:.3}", (v * 1000.0).floor() / 1000.0)
}

/// One sentence per comparison, saying what it means at the 5 % level.
pub fn verdict(c: &Comparison) -> String {
    let (Some(p), true) = (c.p, c.reduction_pct.is_finite()) else {
        return format!("`{}` and `{}` cannot be compared.", c.method, c.baseline);
    };
    let direction = if c.difference < 0.0 { "below" } else { "above" };
    let significance = if p < 0.05 {
        "significant at the 5 % level"
    } else {
        "not significant at the 5 % level"
    };
    let mut text = format!(
        "{} ends {:.1} % {direction} {} (difference {} rad, p = {}): {significance}.",
        c.method,
        c.reduction_pct.abs(),
        c.baseline,
        num(c.difference),
        p_value(p)
    );
    let by_truth = [
        ("By the world's ground truth it ends", c.gt),
        (
            "With the true angles over the masks perception used it ends",
            c.gt_view,
        ),
    ];
    for (lead, v) in by_truth {
        if let Some((r, p)) = v {
            let _ = write!(
                text,
                " {lead} {:.1} % {} (p = {}).",
                r.abs(),
                if r > 0.0 { "lower" } else { "higher" },
                p_value(p)
            );
        }
    }
    text
}

/// The lines about a run: where, when, from what.
fn run_facts(run: &Run) -> Vec<String> {
    let mut v = vec![format!("folder: {}", run.dir.display())];
    if !run.description.is_empty() {
        v.push(run.description.clone());
    }
    v.push(format!(
        "{} trials × {} iterations per method, experiment seed {}",
        run.trials,
        run.iterations,
        run.seed.map_or("unknown".into(), |s| s.to_string())
    ));
    if let Some(t) = &run.started_utc {
        v.push(format!("started {t}"));
    }
    if let Some(c) = &run.git_commit {
        v.push(format!("code {c}"));
    }
    if run.provenance_missing {
        v.push(
            "provenance.json is missing or unreadable: the start and the build are unknown".into(),
        );
    }
    v.extend(method_facts(run));
    v
}

/// What each method is: its selector and the stages it has of its own (a name says nothing a
/// reader can check; `random` may run any selector).
fn method_facts(run: &Run) -> Vec<String> {
    let Some(methods) = run.config.get("method").and_then(|m| m.as_array()) else {
        return Vec::new();
    };
    let stage = |v: &toml::Value| match v {
        toml::Value::String(kind) => format!("`{kind}`"),
        toml::Value::Table(t) => {
            let mut options = t.clone();
            let kind = options.remove("kind");
            let kind = kind.as_ref().and_then(|k| k.as_str()).unwrap_or("?");
            match options.is_empty() {
                true => format!("`{kind}`"),
                false => format!("`{kind}` {}", toml::Value::Table(options)),
            }
        }
        other => other.to_string(),
    };
    methods
        .iter()
        .filter_map(|m| m.as_table())
        .map(|m| {
            let name = m.get("name").and_then(|n| n.as_str()).unwrap_or("?");
            let mut parts: Vec<String> = ["selector", "segmenter", "aligner", "orientation"]
                .iter()
                .filter_map(|k| m.get(*k).map(|v| format!("{k} {}", stage(v))))
                .collect();
            if parts.len() > 1 {
                let own = parts.split_off(1);
                parts.push(format!("its own {}", own.join(", ")));
            }
            format!("method `{name}`: {}", parts.join("; "))
        })
        .collect()
}

/// The first line of a report, and of a run's terminal summary, when nothing was combed.
const OPEN_LOOP: &str = "OPEN LOOP: nothing was combed — the arm does not move the hair \
the world shows (`[experiment] open_loop = true`), so every method saw the same hair and any \
difference between them is perception noise, not styling.";

fn title(runs: &[Run]) -> String {
    let ids = super::load::run_ids(runs);
    let open = runs.iter().any(|r| r.open_loop);
    format!(
        "hairloop report: {}{}",
        ids.join(" vs "),
        if open {
            " — OPEN LOOP, nothing was combed"
        } else {
            ""
        }
    )
}

/// The open-loop warning for the runs that are open loops.
fn open_loop_warning(runs: &[Run]) -> Option<String> {
    let ids = super::load::run_ids(runs);
    let open: Vec<&str> = runs
        .iter()
        .zip(&ids)
        .filter(|(r, _)| r.open_loop)
        .map(|(_, id)| id.as_str())
        .collect();
    match open.as_slice() {
        [] => None,
        _ if runs.len() == 1 => Some(OPEN_LOOP.to_string()),
        _ => Some(format!("{OPEN_LOOP} (runs: {})", open.join(", "))),
    }
}

/// The warnings a report opens with: an open loop, methods that combed nothing, methods
/// measured on different scales, runs whose settings differ, comparisons on few trials.
pub(super) fn warnings(runs: &[Run]) -> Vec<String> {
    [
        open_loop_warning(runs),
        nothing_combed_warning(runs),
        refusals_warning(runs),
        scale_warning(runs),
        same_method_warning(runs),
        settings_warning(runs),
        few_trials_warning(runs),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// Below this many trials a method's comparison is a pilot: the percentile bootstrap's 95 %
/// interval covers the true difference far less often than 95 % (it is too narrow: with 3
/// trials it can exclude 0 beside p = 0.1) and the rank tests have little power.
pub const FEW_TRIALS: u32 = 10;

/// Compared methods (those of a report with more than one) with fewer than [`FEW_TRIALS`]
/// trials.
fn few_trials_warning(runs: &[Run]) -> Option<String> {
    let ids = super::load::run_ids(runs);
    let methods: Vec<(String, u32)> = runs
        .iter()
        .zip(&ids)
        .flat_map(|(r, id)| {
            r.methods.iter().map(move |m| match runs.len() {
                1 => (format!("`{}`", m.name), m.trials),
                _ => (format!("`{}` of {id}", m.name), m.trials),
            })
        })
        .collect();
    few_trials_listed(&methods).map(|few| {
        format!(
            "FEW TRIALS: {few} (trials a method). Below {FEW_TRIALS} the 95 % bootstrap \
             intervals are too narrow (the percentile bootstrap under-covers small samples) and \
             the rank tests have little power: read the comparison as a pilot, by its p rather \
             than its interval, and run more trials for a verdict."
        )
    })
}

/// The methods of `(label, trials)` with fewer than [`FEW_TRIALS`], listed, when there are two
/// methods or more to compare.
fn few_trials_listed(methods: &[(String, u32)]) -> Option<String> {
    let few: Vec<String> = methods
        .iter()
        .filter(|(_, n)| *n < FEW_TRIALS)
        .map(|(label, n)| format!("{label} {n}"))
        .collect();
    (methods.len() > 1 && !few.is_empty()).then(|| few.join(", "))
}

/// Methods of one run whose strokes were refused (by the safety rules or the operator) in
/// shares more than 10 points apart: the comparison then measures the refusals too.
fn refusals_warning(runs: &[Run]) -> Option<String> {
    let ids = super::load::run_ids(runs);
    let said: Vec<String> = runs
        .iter()
        .zip(&ids)
        .filter_map(|(run, id)| {
            let strokes: Vec<(&str, (u64, u64))> = run
                .methods
                .iter()
                .filter_map(|m| Some((m.name.as_str(), m.strokes?)))
                .collect();
            let listed = refused_shares_apart(&strokes)?;
            Some(match runs.len() {
                1 => listed,
                _ => format!("{listed} (run {id})"),
            })
        })
        .collect();
    (!said.is_empty()).then(|| {
        format!(
            "REFUSALS DIFFER: the share of planned strokes refused (by the safety rules or the \
             operator) is {}; the comparison measures the refusals as well as the planners \
             (each refusal's rule is in the journal).",
            said.join("; ")
        )
    })
}

/// Each method's share of refused strokes (`(executed, refused)`), listed, when two of them are
/// more than 10 points apart.
fn refused_shares_apart(strokes: &[(&str, (u64, u64))]) -> Option<String> {
    let shares: Vec<(&str, f64)> = strokes
        .iter()
        .filter(|(_, (done, refused))| done + refused > 0)
        .map(|(name, (done, refused))| (*name, 100.0 * *refused as f64 / (done + refused) as f64))
        .collect();
    let lo = shares.iter().map(|s| s.1).fold(f64::INFINITY, f64::min);
    let hi = shares.iter().map(|s| s.1).fold(0.0, f64::max);
    (shares.len() > 1 && hi - lo > 10.0).then(|| {
        shares
            .iter()
            .map(|(name, s)| format!("`{name}` {s:.0} %"))
            .collect::<Vec<_>>()
            .join(", ")
    })
}

/// Methods whose perception gave directed fields beside methods whose fields were undirected:
/// the paper's metric, and the ground truth scored beside it, then has a floor of π for some
/// and π/2 for others, and no comparison between the two kinds means anything.
fn scale_warning(runs: &[Run]) -> Option<String> {
    let ids = super::load::run_ids(runs);
    let of = |directed: bool| -> Vec<String> {
        runs.iter()
            .zip(&ids)
            .flat_map(|(r, id)| {
                r.methods
                    .iter()
                    .filter(move |m| m.directed == Some(directed))
                    .map(move |m| match runs.len() {
                        1 => format!("`{}`", m.name),
                        _ => format!("`{}` of {id}", m.name),
                    })
            })
            .collect()
    };
    let (directed, undirected) = (of(true), of(false));
    (!directed.is_empty() && !undirected.is_empty()).then(|| {
        format!(
            "DIFFERENT SCALES: {} perceived directed orientation (differences in [0, π]), {} \
             undirected orientation ([0, π/2]); their differences, perceived and by ground \
             truth, are on different scales and cannot be compared. Give every method the same \
             kind of orientation extractor.",
            directed.join(", "),
            undirected.join(", ")
        )
    })
}

/// Two methods of one run with the same stages and options, names apart: what separates them
/// is their seeds, so a "significant" difference between them is a false positive.
fn same_method_warning(runs: &[Run]) -> Option<String> {
    let ids = super::load::run_ids(runs);
    let mut pairs = Vec::new();
    for (run, id) in runs.iter().zip(&ids) {
        let Some(methods) = run.config.get("method").and_then(|m| m.as_array()) else {
            continue;
        };
        let without_name = |m: &toml::Value| {
            let mut t = m.as_table().cloned().unwrap_or_default();
            let name = t
                .remove("name")
                .map(|n| n.as_str().unwrap_or_default().to_string());
            (name.unwrap_or_default(), t)
        };
        let methods: Vec<(String, toml::Table)> = methods.iter().map(without_name).collect();
        for (i, (a, ta)) in methods.iter().enumerate() {
            for (b, tb) in &methods[i + 1..] {
                if ta == tb {
                    pairs.push(match runs.len() {
                        1 => format!("`{a}` and `{b}`"),
                        _ => format!("`{a}` and `{b}` of {id}"),
                    });
                }
            }
        }
    }
    (!pairs.is_empty()).then(|| {
        format!(
            "SAME METHOD: {} have the same stages and options, only their names (and so their \
             seeds) differ: any difference between them, significant or not, is chance.",
            pairs.join(", ")
        )
    })
}

/// The settings two runs of one report differ in, beyond their methods and what only names or
/// reports them (`[experiment]` name, description, threads, where its file was; `[output]`,
/// `[report]`), and the seed (runs over seeds replicate; each run's seed is among its facts);
/// and the files of one option name whose contents differ.
fn settings_warning(runs: &[Run]) -> Option<String> {
    if runs.len() < 2 {
        return None;
    }
    let ids = super::load::run_ids(runs);
    let settings: Vec<BTreeMap<String, String>> = runs
        .iter()
        .map(|r| {
            let mut out = BTreeMap::new();
            flatten("", &r.config, &mut out);
            out
        })
        .collect();
    let ignored = |k: &str| {
        [
            "experiment.name",
            "experiment.description",
            "experiment.threads",
            "experiment.base_dir",
            "experiment.seed",
        ]
        .contains(&k)
            || ["output", "report", "method"]
                .iter()
                .any(|s| k == *s || k.starts_with(&format!("{s}.")))
    };
    let keys: BTreeSet<&String> = settings.iter().flat_map(|s| s.keys()).collect();
    let differing: Vec<String> = keys
        .into_iter()
        .filter(|k| !ignored(k))
        .filter(|k| settings.iter().any(|s| s.get(*k) != settings[0].get(*k)))
        .map(|k| {
            let values: Vec<String> = settings
                .iter()
                .zip(&ids)
                .map(|(s, id)| format!("{id}: {}", s.get(k).map_or("(unset)", |v| v.as_str())))
                .collect();
            format!("`{k}` ({})", values.join("; "))
        })
        .collect();
    // the same option text naming files whose contents differ (a model retrained in place)
    let files: BTreeSet<&String> = runs.iter().flat_map(|r| r.inputs.keys()).collect();
    let differing: Vec<String> = differing
        .into_iter()
        .chain(files.into_iter().filter_map(|k| {
            let prints: Vec<Option<&String>> = runs.iter().map(|r| r.inputs.get(k)).collect();
            let known = prints.iter().all(Option::is_some);
            (known && prints.iter().any(|p| *p != prints[0])).then(|| {
                let values: Vec<String> = prints
                    .iter()
                    .zip(&ids)
                    .map(|(p, id)| format!("{id}: {}", p.map_or("", |p| p.as_str())))
                    .collect();
                format!("the file of `{k}` (contents differ: {})", values.join("; "))
            })
        }))
        .collect();
    (!differing.is_empty()).then(|| {
        format!(
            "SETTINGS DIFFER between the runs: {}. A comparison across them measures these as \
             well as the methods.",
            differing.join(", ")
        )
    })
}

/// `table` as `dotted.key → value` (arrays of tables, the methods, are left out).
fn flatten(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, String>) {
    for (k, v) in table {
        let key = match prefix {
            "" => k.clone(),
            _ => format!("{prefix}.{k}"),
        };
        match v {
            toml::Value::Table(t) => flatten(&key, t, out),
            toml::Value::Array(a) if a.iter().all(toml::Value::is_table) && !a.is_empty() => {}
            other => {
                out.insert(key, other.to_string());
            }
        }
    }
}

/// The warning for methods of a combing run that executed no stroke at all (every one refused
/// by the safety rules, or none planned): their differences are perception noise, as an open
/// loop's are.
fn nothing_combed_warning(runs: &[Run]) -> Option<String> {
    let ids = super::load::run_ids(runs);
    let idle: Vec<String> = runs
        .iter()
        .zip(&ids)
        .filter(|(r, _)| !r.open_loop)
        .flat_map(|(r, id)| {
            r.methods.iter().filter_map(move |m| match m.strokes {
                Some((0, refused)) => {
                    let which = if runs.len() == 1 {
                        format!("`{}`", m.name)
                    } else {
                        format!("`{}` of {id}", m.name)
                    };
                    Some(format!("{which} ({refused} refused)"))
                }
                _ => None,
            })
        })
        .collect();
    (!idle.is_empty()).then(|| {
        format!(
            "NOTHING COMBED: {} executed no stroke in any trial, so any difference it shows is \
             perception noise, not styling; a refused stroke's rule and reason are in the \
             journal (`refused`, `refused_by`: the safety rules, `[trajectory]` and \
             `[safety]`, or the operator); with none refused, nothing was planned \
             (`[planning]`).",
            idle.join(", ")
        )
    })
}

/// What a report shows: the runs, their labelled methods, the comparisons and the figures.
pub struct Page<'a> {
    pub runs: &'a [Run],
    pub methods: &'a [Labelled<'a>],
    pub comparisons: &'a [Comparison],
    pub figures: &'a Figures,
}

const EXPLAIN: &str = "Difference = the mean angular difference (radians) between the current and \
the aligned target orientation maps over the eroded hair masks (paper eq. 3); lower is closer \
to the target. Final = after the last iteration.";

impl Page<'_> {
    pub fn markdown(&self) -> String {
        let (runs, methods, figures) = (self.runs, self.methods, self.figures);
        let mut s = String::new();
        let _ = writeln!(s, "# {}\n", title(runs));
        for w in warnings(runs) {
            let _ = writeln!(s, "**{w}**\n");
        }
        for (run, id) in runs.iter().zip(super::load::run_ids(runs)) {
            let _ = writeln!(s, "## Run `{id}`\n");
            for f in run_facts(run) {
                let _ = writeln!(s, "- {f}");
            }
            s.push('\n');
        }
        let _ = writeln!(s, "## Table I: final orientation difference\n\n{EXPLAIN}\n");
        md_table(&mut s, &table_one(methods));
        if !self.comparisons.is_empty() {
            let _ = writeln!(s, "## Against the baseline\n");
            md_table(&mut s, &comparison_table(self.comparisons));
            for c in self.comparisons {
                let _ = writeln!(s, "- {}", verdict(c));
            }
            s.push('\n');
            let _ = writeln!(
                s,
                "### How fast, and what the metric cannot see\n\n{}\n",
                beside_explain(runs)
            );
            md_table(&mut s, &beside_table(self.comparisons));
        }
        let ids = super::load::run_ids(runs);
        for (i, (run, id)) in runs.iter().zip(ids).enumerate() {
            let Some((summary, warning, table)) = validity(run) else {
                continue;
            };
            let _ = writeln!(
                s,
                "## Metric validity (`{id}`)\n\n{VALIDITY_EXPLAIN}\n\n{summary}\n"
            );
            if let Some(w) = warning {
                let _ = writeln!(s, "**{w}**\n");
            }
            md_table(&mut s, &table);
            if let Some(f) = figures.validity_of(i) {
                let _ = writeln!(
                    s,
                    "![validity]({PLOTS_DIR}/{f}.png)\n\n[SVG]({PLOTS_DIR}/{f}.svg)\n"
                );
            }
        }
        if let Some(f) = &figures.boxplot {
            let _ = writeln!(
            s,
            "## Final differences (Fig. 4)\n\n![box plot]({PLOTS_DIR}/{f}.png)\n\n[SVG]({PLOTS_DIR}/{f}.svg)\n"
        );
        }
        if let Some(f) = &figures.convergence {
            let _ = writeln!(
            s,
            "## Convergence (Fig. 3)\n\n![convergence]({PLOTS_DIR}/{f}.png)\n\n[SVG]({PLOTS_DIR}/{f}.svg)\n"
        );
        }
        if !figures.panels.is_empty() {
            let _ = writeln!(s, "## Against every target (Fig. 5)\n");
            for (label, file) in &figures.panels {
                let _ = writeln!(s, "### {label}\n\n![{label}]({PLOTS_DIR}/{file})\n");
            }
        }
        s
    }
}

fn md_table(s: &mut String, t: &Table) {
    md_rows(s, &t.header, &t.rows);
}

fn md_rows<H: AsRef<str>>(s: &mut String, header: &[H], rows: &[Vec<String>]) {
    let header: Vec<&str> = header.iter().map(AsRef::as_ref).collect();
    let _ = writeln!(s, "| {} |", header.join(" | "));
    let _ = writeln!(s, "|{}", "---|".repeat(header.len()));
    for r in rows {
        let _ = writeln!(s, "| {} |", r.join(" | "));
    }
    s.push('\n');
}

impl Page<'_> {
    pub fn html(&self) -> Result<String, String> {
        let (runs, methods, figures) = (self.runs, self.methods, self.figures);
        let image = |file: &str, alt: &str| -> Result<String, String> {
            let path = figures.dir.join(file);
            let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
            Ok(format!(
                "<img alt=\"{}\" src=\"data:image/png;base64,{}\">",
                escape(alt),
                base64(&bytes)
            ))
        };
        let mut s = String::new();
        let _ = write!(
            s,
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{}</title><style>{STYLE}</style></head><body>\n<h1>{}</h1>\n",
            escape(&title(runs)),
            escape(&title(runs))
        );
        for w in warnings(runs) {
            let _ = writeln!(
                s,
                "<p class=\"warning\"><strong>{}</strong></p>",
                escape(&w)
            );
        }
        for (run, id) in runs.iter().zip(super::load::run_ids(runs)) {
            let _ = write!(s, "<h2>Run <code>{}</code></h2><ul>", escape(&id));
            for f in run_facts(run) {
                let _ = write!(s, "<li>{}</li>", escape(&f));
            }
            s.push_str("</ul>\n");
        }
        let _ = write!(
            s,
            "<h2>Table I: final orientation difference</h2><p>{}</p>",
            escape(EXPLAIN)
        );
        html_table(&mut s, &table_one(methods));
        if !self.comparisons.is_empty() {
            s.push_str("<h2>Against the baseline</h2>");
            html_table(&mut s, &comparison_table(self.comparisons));
            s.push_str("<ul>");
            for c in self.comparisons {
                let _ = write!(s, "<li>{}</li>", escape(&verdict(c)));
            }
            s.push_str("</ul>\n");
            let _ = write!(
                s,
                "<h3>How fast, and what the metric cannot see</h3><p>{}</p>",
                escape(&beside_explain(runs))
            );
            html_table(&mut s, &beside_table(self.comparisons));
        }
        let ids = super::load::run_ids(runs);
        for (i, (run, id)) in runs.iter().zip(ids).enumerate() {
            let Some((summary, warning, table)) = validity(run) else {
                continue;
            };
            let _ = write!(
                s,
                "<h2>Metric validity (<code>{}</code>)</h2><p>{}</p><p>{}</p>",
                escape(&id),
                escape(VALIDITY_EXPLAIN),
                escape(&summary)
            );
            if let Some(w) = warning {
                let _ = write!(
                    s,
                    "<p class=\"warning\"><strong>{}</strong></p>",
                    escape(&w)
                );
            }
            html_table(&mut s, &table);
            if let Some(f) = figures.validity_of(i) {
                let _ = write!(
                    s,
                    "<figure>{}<figcaption>Perception fidelity, metric reach and sign agreement per iteration; dashed: the fidelity below which this report warns.</figcaption></figure>",
                    image(&format!("{f}.png"), "validity per iteration")?
                );
            }
        }
        let mut figure_row = Vec::new();
        if let Some(f) = &figures.boxplot {
            figure_row.push(format!(
            "<figure>{}<figcaption>Final differences per method (paper Fig. 4); dots are trials.</figcaption></figure>",
            image(&format!("{f}.png"), "box plot of final differences")?
        ));
        }
        if let Some(f) = &figures.convergence {
            figure_row.push(format!(
            "<figure>{}<figcaption>Difference over iterations, mean ± 1 s.d. over trials (paper Fig. 3).</figcaption></figure>",
            image(&format!("{f}.png"), "convergence curves")?
        ));
        }
        if !figure_row.is_empty() {
            let _ = writeln!(
                s,
                "<h2>Plots</h2><div class=\"plots\">{}</div>",
                figure_row.join("")
            );
        }
        if !figures.panels.is_empty() {
            s.push_str("<h2>Against every target (Fig. 5)</h2>");
            for (label, file) in &figures.panels {
                let _ = writeln!(
                s,
                "<figure>{}<figcaption>{}: trial 0, initial and final state, each compared with every target; red = larger difference.</figcaption></figure>",
                image(file, label)?,
                escape(label)
            );
            }
        }
        for (run, id) in runs.iter().zip(super::load::run_ids(runs)) {
            let _ = writeln!(
            s,
            "<details><summary>Configuration of <code>{}</code></summary><pre>{}</pre></details>",
            escape(&id),
            escape(&run.config_text)
        );
        }
        s.push_str("</body></html>\n");
        Ok(s)
    }
}

fn html_table(s: &mut String, t: &Table) {
    html_rows(s, &t.header, &t.rows);
}

fn html_rows<H: AsRef<str>>(s: &mut String, header: &[H], rows: &[Vec<String>]) {
    s.push_str("<table><thead><tr>");
    for h in header {
        let _ = write!(s, "<th>{}</th>", escape(h.as_ref()));
    }
    s.push_str("</tr></thead><tbody>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{}</td>", escape(c));
        }
        s.push_str("</tr>");
    }
    s.push_str("</tbody></table>\n");
}

/// A piece of a report page that has no run behind it (the sweep's), written the same way
/// to markdown and HTML.
pub(super) enum Block {
    Heading(String),
    Paragraph(String),
    Warning(String),
    List(Vec<String>),
    /// Header and rows of formatted cells.
    Table(Vec<String>, Vec<Vec<String>>),
    /// A figure in the plots folder (name without extension) and its caption.
    Figure(String, String),
}

pub(super) fn markdown_of(title: &str, blocks: &[Block]) -> String {
    let mut s = format!("# {title}\n\n");
    for b in blocks {
        match b {
            Block::Heading(h) => {
                let _ = writeln!(s, "## {h}\n");
            }
            Block::Paragraph(p) => {
                let _ = writeln!(s, "{p}\n");
            }
            Block::Warning(w) => {
                let _ = writeln!(s, "**{w}**\n");
            }
            Block::List(items) => {
                for i in items {
                    let _ = writeln!(s, "- {i}");
                }
                s.push('\n');
            }
            Block::Table(header, rows) => md_rows(&mut s, header, rows),
            Block::Figure(f, caption) => {
                let _ = writeln!(
                    s,
                    "![{caption}]({PLOTS_DIR}/{f}.png)\n\n{caption} [SVG]({PLOTS_DIR}/{f}.svg)\n"
                );
            }
        }
    }
    s
}

pub(super) fn html_of(
    title: &str,
    blocks: &[Block],
    plots: &std::path::Path,
) -> Result<String, String> {
    let mut s = String::new();
    let _ = write!(
        s,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\
         <title>{0}</title><style>{STYLE}</style></head><body>\n<h1>{0}</h1>\n",
        escape(title)
    );
    for b in blocks {
        match b {
            Block::Heading(h) => {
                let _ = writeln!(s, "<h2>{}</h2>", escape(h));
            }
            Block::Paragraph(p) => {
                let _ = writeln!(s, "<p>{}</p>", escape(p));
            }
            Block::Warning(w) => {
                let _ = writeln!(s, "<p class=\"warning\"><strong>{}</strong></p>", escape(w));
            }
            Block::List(items) => {
                s.push_str("<ul>");
                for i in items {
                    let _ = write!(s, "<li>{}</li>", escape(i));
                }
                s.push_str("</ul>\n");
            }
            Block::Table(header, rows) => {
                // wide tables scroll instead of running off the page
                s.push_str("<div style=\"overflow-x:auto\">");
                html_rows(&mut s, header, rows);
                s.push_str("</div>\n");
            }
            Block::Figure(f, caption) => {
                let path = plots.join(format!("{f}.png"));
                let bytes = std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?;
                let _ = writeln!(
                    s,
                    "<figure><img alt=\"{0}\" src=\"data:image/png;base64,{1}\"><figcaption>{0}</figcaption></figure>",
                    escape(caption),
                    base64(&bytes)
                );
            }
        }
    }
    s.push_str("</body></html>\n");
    Ok(s)
}

const STYLE: &str = "body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;max-width:1180px;\
margin:1.5em auto;padding:0 1em;color:#222;line-height:1.45}h1{font-size:1.6em}h2{font-size:1.25em;\
margin-top:1.6em;border-bottom:1px solid #ddd}table{border-collapse:collapse;margin:.6em 0;font-size:.92em}\
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:right}th{background:#f3f3f3}\
td:first-child,th:first-child{text-align:left}img{max-width:100%;height:auto}\
.plots{display:grid;grid-template-columns:repeat(auto-fit,minmax(460px,1fr));gap:1em}\
figure{margin:0}figcaption{font-size:.9em;color:#555}pre{background:#f7f7f7;padding:.8em;overflow:auto}\
code{background:#f3f3f3;padding:0 .2em}.warning{background:#fff3cd;border:1px solid #e0b000;\
padding:.6em}";

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Standard base64 with padding (RFC 4648), for the embedded pictures.
fn base64(bytes: &[u8]) -> String {
    const ABC: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            *chunk.get(1).unwrap_or(&0),
            *chunk.get(2).unwrap_or(&0),
        ];
        let n = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for i in 0..4 {
            if i <= chunk.len() {
                out.push(ABC[(n >> (18 - 6 * i) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{base64, few_trials_listed, refused_shares_apart};

    #[test]
    fn a_value_below_a_threshold_is_never_shown_as_the_threshold() {
        assert_eq!(super::p_value(0.049996), "0.049996");
        assert_eq!(super::p_value(0.05), "0.0500");
        assert_eq!(super::p_value(0.0461), "0.0461");
        assert_eq!(super::p_value(3e-5), "3.00e-5");
        assert_eq!(super::below(0.8985), "0.898");
        assert_eq!(super::below(0.89999), "0.899");
        assert_eq!(super::below(0.42), "0.420");
    }

    #[test]
    fn methods_with_few_trials_are_listed_when_compared() {
        let of = |m: &[(&str, u32)]| {
            let m: Vec<(String, u32)> = m.iter().map(|(l, n)| (l.to_string(), *n)).collect();
            few_trials_listed(&m)
        };
        assert_eq!(of(&[("`a`", 3), ("`b`", 30)]).unwrap(), "`a` 3");
        assert_eq!(of(&[("`a`", 9), ("`b`", 2)]).unwrap(), "`a` 9, `b` 2");
        // enough trials, or nothing to compare with
        assert!(of(&[("`a`", 10), ("`b`", 30)]).is_none());
        assert!(of(&[("`a`", 3)]).is_none());
    }

    #[test]
    fn refusal_shares_far_apart_are_listed() {
        let listed = refused_shares_apart(&[("a", (10, 0)), ("b", (5, 5))]).unwrap();
        assert_eq!(listed, "`a` 0 %, `b` 50 %");
        // within 10 points, or one method alone, or nothing planned: nothing to say
        assert!(refused_shares_apart(&[("a", (9, 1)), ("b", (10, 0))]).is_none());
        assert!(refused_shares_apart(&[("a", (1, 9))]).is_none());
        assert!(refused_shares_apart(&[("a", (0, 0)), ("b", (5, 5))]).is_none());
    }

    #[test]
    fn base64_known_values() {
        // RFC 4648 §10 test vectors.
        for (plain, coded) in [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ] {
            assert_eq!(base64(plain.as_bytes()), coded);
        }
    }
}
