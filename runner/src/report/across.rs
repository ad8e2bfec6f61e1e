//! Comparing methods of different runs: every method of the report against one baseline
//! chosen among them (`hairloop report A B --baseline LABEL`), from the per-trial finals the
//! runs' tables store — the same statistics a run's own comparison table holds.

use super::load::{Comparison, Labelled};
use crate::stats;

/// Bootstrap resamples of a cross-run comparison (a run's own table uses its `[report]`).
pub const BOOTSTRAP: u32 = 10_000;

/// The labelled method `wanted` names: a label as the report prints it (`run/method`), the
/// 1-based position of a run among the report's folders with a method (`2/random`), or a
/// method name that only one run has.
pub fn find<'a, 'b>(
    methods: &'b [Labelled<'a>],
    run_positions: &[usize],
    wanted: &str,
) -> Result<&'b Labelled<'a>, String> {
    if let Some(l) = methods.iter().find(|l| l.label == wanted) {
        return Ok(l);
    }
    if let Some((n, name)) = wanted.split_once('/') {
        if let Ok(n) = n.parse::<usize>() {
            let hit = methods
                .iter()
                .zip(run_positions)
                .find(|(l, &run)| run + 1 == n && l.method.name == name);
            if let Some((l, _)) = hit {
                return Ok(l);
            }
        }
    }
    let by_name: Vec<&Labelled<'_>> = methods.iter().filter(|l| l.method.name == wanted).collect();
    if let [one] = by_name.as_slice() {
        return Ok(one);
    }
    let labels: Vec<&str> = methods.iter().map(|l| l.label.as_str()).collect();
    Err(format!(
        "--baseline `{wanted}` names no single method of these runs (labels: {}; or N/METHOD \
         with N the run's position on the command line)",
        labels.join(", ")
    ))
}

/// Every other method against `baseline`.
pub fn comparisons(methods: &[Labelled<'_>], baseline: &Labelled<'_>) -> Vec<Comparison> {
    let b = baseline.method;
    methods
        .iter()
        .filter(|l| l.label != baseline.label)
        .map(|l| {
            let a = l.method;
            let (ma, mb) = (stats::mean(&a.finals), stats::mean(&b.finals));
            let seed =
                hairloop_api::derive_seed(0, &format!("bootstrap/{}/{}", l.label, baseline.label));
            let test = stats::mann_whitney(&a.finals, &b.finals);
            let same_reach = a.reach_rule.is_some() && a.reach_rule == b.reach_rule;
            let by = |x: &Option<Vec<f64>>, y: &Option<Vec<f64>>| match (x, y) {
                (Some(x), Some(y)) => stats::mann_whitney(x, y).map(|t| {
                    let (mx, my) = (stats::mean(x), stats::mean(y));
                    (stats::reduction_pct(mx, my), t.p)
                }),
                _ => None,
            };
            Comparison {
                method: l.label.clone(),
                baseline: baseline.label.clone(),
                difference: ma - mb,
                reduction_pct: stats::reduction_pct(ma, mb),
                ci: stats::bootstrap_mean_difference(&a.finals, &b.finals, BOOTSTRAP, 0.95, seed),
                u: test.map(|t| t.u),
                p: test.map(|t| t.p),
                p_method: test.map(|t| t.method.name().to_string()),
                gt: by(&a.gt_finals, &b.gt_finals),
                gt_view: by(&a.gt_view_finals, &b.gt_view_finals),
                curve: by(&a.curve_means, &b.curve_means),
                hair_mismatch: by(&a.hair_mismatch_finals, &b.hair_mismatch_finals),
                gt_region: by(&a.gt_region_finals, &b.gt_region_finals),
                // counts to different goals, or capped at different lengths, do not compare
                reach: same_reach.then(|| by(&a.reach, &b.reach)).flatten(),
                gt_view_reach: same_reach
                    .then(|| by(&a.gt_view_reach, &b.gt_view_reach))
                    .flatten(),
            }
        })
        .collect()
}
