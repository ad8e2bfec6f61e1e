//! The report of a sweep folder: one row per point (each method against its baseline, as the
//! point's own report compares them), the points that differ only by seed pooled, the
//! reduction against every swept setting, and every point's convergence as small multiples.
//! Everything comes from the sweep folder: its definition, its status files and the points'
//! run folders.

use super::load::{self, Run};
use super::page::{self, Block};
use super::{plots, write_atomically, Written, HTML_FILE, MARKDOWN_FILE, PLOTS_DIR};
use crate::record::sweep::{
    PointDefinition, PointState, PointStatus, SweepDefinition, SweepFolder,
};
use crate::record::tables::{col, write_frame};
use crate::stats;
use polars::prelude::*;
use std::path::Path;

/// Resamples of the pooled bootstrap intervals.
const BOOTSTRAP: u32 = 2000;

/// One point as the report sees it.
struct PointView<'a> {
    def: &'a PointDefinition,
    status: PointStatus,
    run: Option<Run>,
    /// Why a point that says it finished cannot be read.
    problem: Option<String>,
}

impl PointView<'_> {
    fn setting(&self, axis: &str) -> String {
        self.def
            .settings
            .iter()
            .find(|(a, _)| a == axis)
            .map_or(String::new(), |(_, v)| v.clone())
    }

    /// Its settings without the seed: the points of one group differ only by seed.
    fn group(&self, seed: &str) -> Vec<(String, String)> {
        self.def
            .settings
            .iter()
            .filter(|(a, _)| a != seed)
            .cloned()
            .collect()
    }

    fn state(&self) -> String {
        match (&self.problem, self.status.state) {
            (Some(p), _) => format!("unreadable: {p}"),
            (None, PointState::Failed | PointState::Interrupted) => format!(
                "{}: {}",
                self.status.state.name(),
                self.status.message.as_deref().unwrap_or("")
            ),
            (None, s) => s.name().to_string(),
        }
    }
}

/// One (method, baseline) pair pooled over the seeds of a group.
pub(super) struct Pooled {
    pub group: Vec<(String, String)>,
    pub method: String,
    pub baseline: String,
    pub seeds: usize,
    pub trials: (usize, usize),
    pub means: (f64, f64),
    pub reduction_pct: f64,
    pub ci: Option<(f64, f64)>,
    pub p: Option<f64>,
    pub per_seed_p: Vec<Option<f64>>,
    /// Ground truth: means, reduction, stratified p and per-seed p.
    pub gt: Option<((f64, f64), f64, Option<f64>)>,
    pub gt_ci: Option<(f64, f64)>,
}

/// Whether a stored `points.csv` has a point whose `state` is `finished` (false when there is
/// none to read).
fn lists_finished_points(csv: &Path) -> bool {
    let table = CsvReadOptions::default()
        .with_has_header(true)
        .try_into_reader_with_file_path(Some(csv.to_path_buf()))
        .and_then(|reader| reader.finish());
    let Ok(table) = table else { return false };
    let states = table
        .column("state")
        .ok()
        .and_then(|c| c.str().ok().cloned());
    let finished = Some(PointState::Finished.name());
    states.is_some_and(|s| s.into_iter().any(|state| state == finished))
}

/// Writes the sweep report into the sweep folder: `report.html`, `report.md`, `plots/`, and
/// the tables `points` and `pooled`.
pub fn write(dir: &Path) -> Result<Written, String> {
    let sweep = SweepFolder::at(dir);
    let def = sweep.read_definition()?;
    // a report copied without its runs (reports/examples/, an archive) would be rewritten as
    // every point "not started", its finished points' results gone
    if !sweep.has_point_records() && lists_finished_points(&sweep.tables().join("points.csv")) {
        return Err(format!(
            "{} has tables of finished points but neither runs/ nor status/: a copy of a sweep's \
             report without its point runs? There is nothing to report from, and its tables are \
             left as they are",
            dir.display()
        ));
    }
    let views: Vec<PointView<'_>> = def
        .points
        .iter()
        .map(|p| {
            let status = sweep.read_status(&p.name)?;
            let (run, problem) = if status.state == PointState::Finished {
                match load::load(sweep.run(&p.name).root()) {
                    Ok(r) => (Some(r), None),
                    Err(e) => (None, Some(e)),
                }
            } else {
                (None, None)
            };
            Ok(PointView {
                def: p,
                status,
                run,
                problem,
            })
        })
        .collect::<Result<_, String>>()?;
    let pooled = pool(&def, &views);
    let plots_dir = dir.join(PLOTS_DIR);
    std::fs::create_dir_all(&plots_dir)
        .map_err(|e| format!("cannot create {}: {e}", plots_dir.display()))?;
    let figures = draw(&def, &views, &pooled, &plots_dir)?;
    write_tables(&sweep, &def, &views, &pooled)?;
    let blocks = blocks(&def, &views, &pooled, &figures);
    let title = format!("Sweep of {}: {} points", def.experiment, def.points.len());
    let html = dir.join(HTML_FILE);
    let markdown = dir.join(MARKDOWN_FILE);
    write_atomically(&html, &page::html_of(&title, &blocks, &plots_dir)?)?;
    write_atomically(&markdown, &page::markdown_of(&title, &blocks))?;
    Ok(Written { html, markdown })
}

/// The (method, baseline) pairs of the finished points, in the order they first appear.
fn pairs(views: &[PointView<'_>]) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = Vec::new();
    for run in views.iter().filter_map(|v| v.run.as_ref()) {
        for c in &run.comparisons {
            let pair = (c.method.clone(), c.baseline.clone());
            if !out.contains(&pair) {
                out.push(pair);
            }
        }
    }
    out
}

/// Groups of points that differ only by seed, pooled per pair; empty when nothing is
/// replicated over seeds.
fn pool(def: &SweepDefinition, views: &[PointView<'_>]) -> Vec<Pooled> {
    let Some(seed) = def.replicate_axis.as_deref() else {
        return Vec::new();
    };
    let mut groups: Vec<Vec<(String, String)>> = Vec::new();
    for v in views {
        let g = v.group(seed);
        if !groups.contains(&g) {
            groups.push(g);
        }
    }
    let mut out = Vec::new();
    for g in groups {
        let members: Vec<&PointView<'_>> = views.iter().filter(|v| v.group(seed) == g).collect();
        for (m, b) in pairs(views) {
            let mut strata: Vec<(&[f64], &[f64])> = Vec::new();
            let mut gt_strata: Vec<(&[f64], &[f64])> = Vec::new();
            let mut per_seed_p = Vec::new();
            for v in &members {
                let Some(run) = &v.run else {
                    per_seed_p.push(None);
                    continue;
                };
                let find = |name: &str| run.methods.iter().find(|x| x.name == name);
                let (Some(mm), Some(bm)) = (find(&m), find(&b)) else {
                    per_seed_p.push(None);
                    continue;
                };
                strata.push((&mm.finals, &bm.finals));
                if let (Some(a), Some(c)) = (&mm.gt_finals, &bm.gt_finals) {
                    gt_strata.push((a, c));
                }
                per_seed_p.push(
                    run.comparisons
                        .iter()
                        .find(|c| c.method == m && c.baseline == b)
                        .and_then(|c| c.p),
                );
            }
            if strata.is_empty() {
                continue;
            }
            let means = |s: &[(&[f64], &[f64])]| {
                let a: Vec<f64> = s.iter().flat_map(|x| x.0.iter().copied()).collect();
                let b: Vec<f64> = s.iter().flat_map(|x| x.1.iter().copied()).collect();
                ((stats::mean(&a), stats::mean(&b)), (a.len(), b.len()))
            };
            let reduction = |(a, b): (f64, f64)| stats::reduction_pct(a, b);
            let label = format!("{g:?}/{m}/{b}");
            let (mean_pair, trials) = means(&strata);
            let gt = (gt_strata.len() == strata.len()).then(|| {
                let (gm, _) = means(&gt_strata);
                (gm, reduction(gm), stats::van_elteren(&gt_strata))
            });
            out.push(Pooled {
                group: g.clone(),
                method: m.clone(),
                baseline: b.clone(),
                seeds: strata.len(),
                trials,
                means: mean_pair,
                reduction_pct: reduction(mean_pair),
                ci: stats::bootstrap_stratified_difference(
                    &strata,
                    BOOTSTRAP,
                    0.95,
                    hairloop_api::derive_seed(0, &label),
                ),
                p: stats::van_elteren(&strata),
                per_seed_p,
                gt_ci: gt.as_ref().and_then(|_| {
                    stats::bootstrap_stratified_difference(
                        &gt_strata,
                        BOOTSTRAP,
                        0.95,
                        hairloop_api::derive_seed(1, &label),
                    )
                }),
                gt,
            });
        }
    }
    out
}

fn settings_text(settings: &[(String, String)]) -> String {
    if settings.is_empty() {
        return "(the file's settings)".into();
    }
    settings
        .iter()
        .map(|(k, v)| format!("{k} = {v}"))
        .collect::<Vec<_>>()
        .join(", ")
}

fn mean_sd(m: Option<&load::Method>) -> String {
    m.map_or("–".into(), |m| {
        format!("{} ± {}", page::num(m.final_mean), page::num(m.final_std))
    })
}

fn p_text(p: Option<f64>) -> String {
    p.map_or("–".into(), page::p_value)
}

/// The report's text, as blocks both renderers take.
fn blocks(
    def: &SweepDefinition,
    views: &[PointView<'_>],
    pooled: &[Pooled],
    figures: &SweepFigures,
) -> Vec<Block> {
    let count = |s: PointState| views.iter().filter(|v| v.status.state == s).count();
    let readable = views.iter().filter(|v| v.run.is_some()).count();
    let mut out = vec![Block::List(vec![
        format!("experiment `{}` from `{}`", def.experiment, def.source),
        format!(
            "swept: {}",
            if def.axes.is_empty() {
                "–".into()
            } else {
                def.axes.join(" × ")
            }
        ),
        format!(
            "points: {} finished ({readable} readable), {} failed, {} interrupted, {} running or cut short, {} not started",
            count(PointState::Finished),
            count(PointState::Failed),
            count(PointState::Interrupted),
            count(PointState::Running),
            count(PointState::Pending)
        ),
        format!(
            "settings on every point (`--set`): {}",
            if def.sets.is_empty() {
                "none".into()
            } else {
                def.sets.join(", ")
            }
        ),
    ])];
    if readable < views.len() {
        out.push(Block::Warning(format!(
            "{} of {} points have no results: the tables and plots below leave them out \
             (`hairloop sweep --resume` runs them)",
            views.len() - readable,
            views.len()
        )));
    }
    out.push(Block::Heading("Points".into()));
    out.push(Block::Paragraph(
        "Each point is an ordinary run (`runs/<point>/`, with its own report); each method \
         against its run's baseline: final difference (radians, mean ± s.d. over trials), \
         reduction of the mean, bootstrap 95 % CI of the difference and two-sided \
         Mann–Whitney p as the point's own report gives them, and the same reduction and p by \
         the world's ground truth."
            .into(),
    ));
    let mut header: Vec<String> = vec!["point".into()];
    header.extend(def.axes.iter().cloned());
    header.extend(
        [
            "state",
            "method",
            "final",
            "baseline",
            "baseline final",
            "reduction",
            "95 % CI",
            "p",
            "ground truth reduction",
            "ground truth p",
        ]
        .map(String::from),
    );
    let mut rows = Vec::new();
    for v in views {
        let lead: Vec<String> = std::iter::once(v.def.name.clone())
            .chain(def.axes.iter().map(|a| v.setting(a)))
            .chain(std::iter::once(v.state()))
            .collect();
        match &v.run {
            Some(run) if !run.comparisons.is_empty() => {
                for c in &run.comparisons {
                    let find = |n: &str| run.methods.iter().find(|m| m.name == n);
                    let mut row = lead.clone();
                    row.extend([
                        c.method.clone(),
                        mean_sd(find(&c.method)),
                        c.baseline.clone(),
                        mean_sd(find(&c.baseline)),
                        format!("{:.1} %", c.reduction_pct),
                        page::interval(c.ci),
                        p_text(c.p),
                        c.gt.map_or("–".into(), |(r, _)| format!("{r:.1} %")),
                        p_text(c.gt.map(|g| g.1)),
                    ]);
                    rows.push(row);
                }
            }
            _ => {
                let mut row = lead;
                row.extend(std::iter::repeat_n("–".to_string(), 9));
                rows.push(row);
            }
        }
    }
    out.push(Block::Table(header, rows));
    if !pooled.is_empty() {
        out.push(Block::Heading("Pooled over seeds".into()));
        out.push(Block::Paragraph(format!(
            "Points that differ only by `{}` pooled. Each seed draws its own mannequins, \
             so the seeds are strata: p is van Elteren's stratified rank-sum test (trials ranked \
             within their seed, each seed weighted 1/(n + 1); two-sided; exact when the seeds' \
             trials allow at most {} arrangements, else the normal approximation) rather than \
             a Mann–Whitney test of the pooled trials, which a seed whose hair is harder for \
             every method could sway; the 95 % CI of the difference of the pooled means \
             resamples trials within each seed ({BOOTSTRAP} resamples; none when a seed has \
             fewer than two trials of a method, whose resamples would all be that trial). The \
             per-seed p are each point's own Mann–Whitney p.",
            def.replicate_axis.as_deref().unwrap_or("the seed"),
            stats::EXACT_MAX_ARRANGEMENTS
        )));
        let mut header: Vec<String> = vec!["group".into()];
        header.extend(
            [
                "seeds",
                "method",
                "baseline",
                "trials",
                "final (pooled mean)",
                "baseline final",
                "reduction",
                "95 % CI",
                "p (van Elteren)",
                "per-seed p",
                "ground truth reduction",
                "ground truth 95 % CI",
                "ground truth p",
            ]
            .map(String::from),
        );
        let rows = pooled
            .iter()
            .map(|p| {
                vec![
                    settings_text(&p.group),
                    p.seeds.to_string(),
                    p.method.clone(),
                    p.baseline.clone(),
                    format!("{} + {}", p.trials.0, p.trials.1),
                    page::num(p.means.0),
                    page::num(p.means.1),
                    format!("{:.1} %", p.reduction_pct),
                    page::interval(p.ci),
                    p_text(p.p),
                    p.per_seed_p
                        .iter()
                        .map(|&x| p_text(x))
                        .collect::<Vec<_>>()
                        .join(", "),
                    p.gt.as_ref()
                        .map_or("–".into(), |g| format!("{:.1} %", g.1)),
                    page::interval(p.gt_ci),
                    p_text(p.gt.as_ref().and_then(|g| g.2)),
                ]
            })
            .collect();
        out.push(Block::Table(header, rows));
    }
    if !figures.reduction.is_empty() {
        out.push(Block::Heading(
            "Reduction against each swept setting".into(),
        ));
        for (axis, file) in &figures.reduction {
            out.push(Block::Figure(
                file.clone(),
                format!(
                    "Reduction of each method's mean final difference against its baseline, \
                     by `{axis}`{}; bars: the 95 % CI of the difference, in % of the baseline's mean; hollow: by ground truth.",
                    if pooled.is_empty() || Some(axis.as_str()) == def.replicate_axis.as_deref() {
                        ""
                    } else {
                        ", pooled over seeds"
                    }
                ),
            ));
        }
    }
    if let Some(file) = &figures.convergence {
        out.push(Block::Heading("Convergence per point".into()));
        out.push(Block::Figure(
            file.clone(),
            "Mean perceived difference over iterations, one panel per finished point.".into(),
        ));
    }
    out
}

/// File names (without extension) of the sweep's figures.
struct SweepFigures {
    reduction: Vec<(String, String)>,
    convergence: Option<String>,
}

fn draw(
    def: &SweepDefinition,
    views: &[PointView<'_>],
    pooled: &[Pooled],
    dir: &Path,
) -> Result<SweepFigures, String> {
    let mut figures = SweepFigures {
        reduction: Vec::new(),
        convergence: None,
    };
    // the swept settings to plot against: every one but the seed (pooled over it), or, when
    // only the seed varies, the seed itself (one reduction per point)
    let seed = def.replicate_axis.as_deref();
    let mut axes: Vec<&String> = def
        .axes
        .iter()
        .filter(|a| Some(a.as_str()) != seed)
        .collect();
    let mut by_point = pooled.is_empty();
    if axes.is_empty() {
        axes = def.axes.iter().collect();
        by_point = true;
    }
    for (k, axis) in axes.iter().enumerate() {
        // the axis's values in the order the points take them
        let mut values: Vec<String> = Vec::new();
        for p in &def.points {
            if let Some((_, v)) = p.settings.iter().find(|(a, _)| a == *axis) {
                if !values.contains(v) {
                    values.push(v.clone());
                }
            }
        }
        let mut series: Vec<plots::ReductionSeries> = Vec::new();
        let mut add = |label: String, x: usize, y: f64, ci: Option<(f64, f64)>, gt: Option<f64>| {
            let s = match series.iter_mut().position(|s| s.label == label) {
                Some(i) => &mut series[i],
                None => {
                    series.push(plots::ReductionSeries {
                        label,
                        points: Vec::new(),
                    });
                    series.last_mut().expect("just pushed")
                }
            };
            s.points.push((x, y, ci, gt));
        };
        let others = |settings: &[(String, String)]| {
            settings
                .iter()
                .filter(|(a, _)| a != *axis && (by_point || Some(a.as_str()) != seed))
                .map(|(a, v)| format!("{a}={v}"))
                .collect::<Vec<_>>()
        };
        // a CI of the difference of means as a CI of the reduction, in % of the baseline's mean
        let as_pct = |ci: Option<(f64, f64)>, base: f64| {
            ci.map(|(lo, hi)| (-100.0 * hi / base, -100.0 * lo / base))
        };
        if by_point {
            for v in views {
                let Some(run) = &v.run else { continue };
                let x = values
                    .iter()
                    .position(|x| *x == v.setting(axis))
                    .unwrap_or(0);
                for c in &run.comparisons {
                    let base = run
                        .methods
                        .iter()
                        .find(|m| m.name == c.baseline)
                        .map_or(f64::NAN, |m| m.final_mean);
                    let mut label = vec![format!("{} vs {}", c.method, c.baseline)];
                    label.extend(others(&v.def.settings));
                    add(
                        label.join(", "),
                        x,
                        c.reduction_pct,
                        as_pct(c.ci, base),
                        c.gt.map(|g| g.0),
                    );
                }
            }
        } else {
            for p in pooled {
                let Some((_, value)) = p.group.iter().find(|(a, _)| a == *axis) else {
                    continue;
                };
                let x = values.iter().position(|x| x == value).unwrap_or(0);
                let mut label = vec![format!("{} vs {}", p.method, p.baseline)];
                label.extend(others(&p.group));
                add(
                    label.join(", "),
                    x,
                    p.reduction_pct,
                    as_pct(p.ci, p.means.1),
                    p.gt.as_ref().map(|g| g.1),
                );
            }
        }
        if series.is_empty() {
            continue;
        }
        let name = format!("reduction-{k:02}");
        plots::reduction_by_setting(dir, &name, axis, &values, &series)?;
        figures.reduction.push(((*axis).clone(), name));
    }
    let panels: Vec<plots::Panel> = views
        .iter()
        .filter_map(|v| {
            let run = v.run.as_ref()?;
            Some((
                v.def.name.clone(),
                run.methods
                    .iter()
                    .map(|m| {
                        (
                            m.name.clone(),
                            m.curve.iter().map(|c| (c.iteration, c.mean)).collect(),
                        )
                    })
                    .collect(),
            ))
        })
        .collect();
    if !panels.is_empty() {
        plots::small_multiples(dir, "convergence-points", &panels)?;
        figures.convergence = Some("convergence-points".into());
    }
    Ok(figures)
}

/// `tables/points` and `tables/pooled`, as Parquet and CSV.
fn write_tables(
    sweep: &SweepFolder,
    def: &SweepDefinition,
    views: &[PointView<'_>],
    pooled: &[Pooled],
) -> Result<(), String> {
    let dir = sweep.tables();
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    // one row per (point, comparison); a point without results keeps one row of nulls
    struct Row {
        point: usize,
        c: Option<load::Comparison>,
        m: Option<(f64, f64)>,
        b: Option<(f64, f64)>,
    }
    let mut rows = Vec::new();
    for (i, v) in views.iter().enumerate() {
        match &v.run {
            Some(run) if !run.comparisons.is_empty() => {
                for c in &run.comparisons {
                    let stats_of = |n: &str| {
                        run.methods
                            .iter()
                            .find(|m| m.name == n)
                            .map(|m| (m.final_mean, m.final_std))
                    };
                    rows.push(Row {
                        point: i,
                        m: stats_of(&c.method),
                        b: stats_of(&c.baseline),
                        c: Some(c.clone()),
                    });
                }
            }
            _ => rows.push(Row {
                point: i,
                c: None,
                m: None,
                b: None,
            }),
        }
    }
    let text = |name: &str, f: &dyn Fn(&Row) -> Option<String>| col(name, &rows, f);
    let float = |name: &str, f: &dyn Fn(&Row) -> Option<f64>| col(name, &rows, f);
    let mut columns = vec![text("point", &|r| Some(views[r.point].def.name.clone()))];
    for a in &def.axes {
        columns.push(text(a, &|r| Some(views[r.point].setting(a))));
    }
    columns.extend([
        text("state", &|r| {
            Some(views[r.point].status.state.name().to_string())
        }),
        text("method", &|r| r.c.as_ref().map(|c| c.method.clone())),
        text("baseline", &|r| r.c.as_ref().map(|c| c.baseline.clone())),
        float("final_mean", &|r| r.m.map(|m| m.0)),
        float("final_std", &|r| r.m.map(|m| m.1)),
        float("baseline_final_mean", &|r| r.b.map(|m| m.0)),
        float("baseline_final_std", &|r| r.b.map(|m| m.1)),
        float("difference", &|r| r.c.as_ref().map(|c| c.difference)),
        float("reduction_pct", &|r| r.c.as_ref().map(|c| c.reduction_pct)),
        float("ci_low", &|r| r.c.as_ref().and_then(|c| c.ci).map(|c| c.0)),
        float("ci_high", &|r| r.c.as_ref().and_then(|c| c.ci).map(|c| c.1)),
        float("p", &|r| r.c.as_ref().and_then(|c| c.p)),
        float("gt_reduction_pct", &|r| {
            r.c.as_ref().and_then(|c| c.gt).map(|g| g.0)
        }),
        float("gt_p", &|r| r.c.as_ref().and_then(|c| c.gt).map(|g| g.1)),
    ]);
    let mut df = DataFrame::new(columns).map_err(|e| format!("building table points: {e}"))?;
    write_frame(&dir, "points", &mut df)?;

    let ptext = |name: &str, f: &dyn Fn(&Pooled) -> Option<String>| col(name, pooled, f);
    let pfloat = |name: &str, f: &dyn Fn(&Pooled) -> Option<f64>| col(name, pooled, f);
    let mut columns = vec![ptext("group", &|p| Some(settings_text(&p.group)))];
    for a in def
        .axes
        .iter()
        .filter(|a| Some(a.as_str()) != def.replicate_axis.as_deref())
    {
        columns.push(ptext(a, &|p| {
            p.group.iter().find(|(k, _)| k == a).map(|(_, v)| v.clone())
        }));
    }
    columns.extend([
        Column::new(
            "seeds".into(),
            pooled.iter().map(|p| p.seeds as u32).collect::<Vec<_>>(),
        ),
        ptext("method", &|p| Some(p.method.clone())),
        ptext("baseline", &|p| Some(p.baseline.clone())),
        Column::new(
            "trials".into(),
            pooled.iter().map(|p| p.trials.0 as u32).collect::<Vec<_>>(),
        ),
        Column::new(
            "baseline_trials".into(),
            pooled.iter().map(|p| p.trials.1 as u32).collect::<Vec<_>>(),
        ),
        pfloat("final_mean", &|p| Some(p.means.0)),
        pfloat("baseline_final_mean", &|p| Some(p.means.1)),
        pfloat("reduction_pct", &|p| Some(p.reduction_pct)),
        pfloat("ci_low", &|p| p.ci.map(|c| c.0)),
        pfloat("ci_high", &|p| p.ci.map(|c| c.1)),
        pfloat("p_van_elteren", &|p| p.p),
        ptext("per_seed_p", &|p| {
            Some(
                p.per_seed_p
                    .iter()
                    .map(|x| x.map_or("-".into(), |v| format!("{v:e}")))
                    .collect::<Vec<_>>()
                    .join(" "),
            )
        }),
        pfloat("gt_final_mean", &|p| p.gt.as_ref().map(|g| g.0 .0)),
        pfloat("gt_baseline_final_mean", &|p| p.gt.as_ref().map(|g| g.0 .1)),
        pfloat("gt_reduction_pct", &|p| p.gt.as_ref().map(|g| g.1)),
        pfloat("gt_ci_low", &|p| p.gt_ci.map(|c| c.0)),
        pfloat("gt_ci_high", &|p| p.gt_ci.map(|c| c.1)),
        pfloat("gt_p_van_elteren", &|p| p.gt.as_ref().and_then(|g| g.2)),
    ]);
    let mut df = DataFrame::new(columns).map_err(|e| format!("building table pooled: {e}"))?;
    write_frame(&dir, "pooled", &mut df)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_state_column_tells_a_finished_point() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("points.csv");
        assert!(!lists_finished_points(&csv), "no table: nothing finished");
        // an axis value spelt like the state is no finished point
        std::fs::write(
            &csv,
            "point,variant,state,method\nfinished,finished,not started,a\n",
        )
        .unwrap();
        assert!(!lists_finished_points(&csv));
        std::fs::write(
            &csv,
            "point,variant,state,method\nx,finished,not started,a\ny,v,finished,a\n",
        )
        .unwrap();
        assert!(lists_finished_points(&csv));
    }
}
