//! The comparison report of one or more run folders: Table I with its statistics, a box plot of
//! the final differences (paper Fig. 4), convergence curves (Fig. 3), Fig. 5-style panels, as
//! `report.html` (self-contained) and `report.md`.
//!
//! Everything comes from what the run folders hold — their tables, `panels.json` and panel
//! pictures — so a report written again from a finished folder equals the one its run wrote.

mod across;
mod load;
mod page;
mod plots;
pub mod sweep;

pub use load::{load, Comparison, Method, Run};

use crate::record::folder::RunFolder;
use crate::record::tables;
use polars::prelude::*;
use std::path::{Path, PathBuf};

pub const HTML_FILE: &str = "report.html";
pub const MARKDOWN_FILE: &str = "report.md";
/// Plots and panel figures, beside the report files.
pub const PLOTS_DIR: &str = "plots";

/// What `write` produced.
#[derive(Debug)]
pub struct Written {
    pub html: PathBuf,
    pub markdown: PathBuf,
}

/// Why [`write`] wrote nothing.
#[derive(Debug)]
pub enum WriteError {
    /// The `baseline` asked for names no single method of the runs: the caller's mistake.
    Baseline(String),
    /// A folder that cannot be read, a plot or a file that cannot be written.
    Failed(String),
}

impl std::fmt::Display for WriteError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WriteError::Baseline(m) | WriteError::Failed(m) => f.write_str(m),
        }
    }
}

impl From<String> for WriteError {
    fn from(m: String) -> Self {
        WriteError::Failed(m)
    }
}

/// Writes the report of `run_dirs` into `out_dir` (created if missing). Each run's methods are
/// compared with its own baseline; with `baseline` (a method of one of the runs, see
/// `across::find`) every method is also compared with that one, across runs.
pub fn write(
    run_dirs: &[PathBuf],
    out_dir: &Path,
    baseline: Option<&str>,
) -> Result<Written, WriteError> {
    if run_dirs.is_empty() {
        return Err(WriteError::Failed("no run folder to report on".into()));
    }
    let runs = run_dirs
        .iter()
        .map(|d| load(d))
        .collect::<Result<Vec<_>, _>>()?;
    let labelled = load::label(&runs);
    let comparisons = comparisons(&runs, &labelled, baseline).map_err(WriteError::Baseline)?;
    let plots_dir = out_dir.join(PLOTS_DIR);
    std::fs::create_dir_all(&plots_dir)
        .map_err(|e| format!("cannot create {}: {e}", plots_dir.display()))?;
    let figures = plots::draw_all(&runs, &labelled, &plots_dir)?;
    let html = out_dir.join(HTML_FILE);
    let markdown = out_dir.join(MARKDOWN_FILE);
    let page = page::Page {
        runs: &runs,
        methods: &labelled,
        comparisons: &comparisons,
        figures: &figures,
    };
    write_atomically(&html, &page.html()?)?;
    write_atomically(&markdown, &page.markdown())?;
    Ok(Written { html, markdown })
}

/// Every run's own comparisons, labelled as the report labels methods, then those against
/// the cross-run `baseline`.
fn comparisons(
    runs: &[Run],
    labelled: &[load::Labelled<'_>],
    baseline: Option<&str>,
) -> Result<Vec<Comparison>, String> {
    let ids = load::run_ids(runs);
    let mut all: Vec<Comparison> = runs
        .iter()
        .zip(&ids)
        .flat_map(|(run, id)| {
            run.comparisons.iter().map(move |c| Comparison {
                method: load::method_label(runs, id, &c.method),
                baseline: load::method_label(runs, id, &c.baseline),
                ..c.clone()
            })
        })
        .collect();
    if let Some(wanted) = baseline {
        let positions: Vec<usize> = runs
            .iter()
            .enumerate()
            .flat_map(|(i, r)| std::iter::repeat_n(i, r.methods.len()))
            .collect();
        let base = across::find(labelled, &positions, wanted)?;
        all.extend(across::comparisons(labelled, base));
    }
    Ok(all)
}

/// Through a temporary file renamed into place: an interrupted write never leaves half a report.
fn write_atomically(path: &Path, text: &str) -> Result<(), String> {
    crate::record::folder::replace_file(path, text.as_bytes())
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

/// What the terminal shows of a finished run: the report's opening warnings first (an open
/// loop, methods that combed nothing), the summary table, the metric's validity (worlds with
/// ground truth), and last the comparison sentences the report has.
pub fn summary_text(run_dir: &Path) -> Result<String, String> {
    let run = load(run_dir)?;
    let mut text = String::new();
    for w in page::warnings(std::slice::from_ref(&run)) {
        text.push_str(&w);
        text.push('\n');
    }
    text.push_str(&summary_table(run_dir)?);
    // the metric's validity before the verdicts, so the comparison line stays the last
    if let Some((summary, warning, _)) = page::validity(&run) {
        text.push('\n');
        text.push_str(&summary);
        if let Some(w) = warning {
            text.push_str("\nWARNING: ");
            text.push_str(&w);
        }
    }
    for c in &run.comparisons {
        text.push('\n');
        text.push_str(&page::verdict(c));
    }
    Ok(text)
}

/// The summary table of a run folder, as text (floats to 4 decimals).
fn summary_table(run_dir: &Path) -> Result<String, String> {
    let df = tables::read(&RunFolder::at(run_dir), "summary")?;
    let rounded: Vec<Column> = df
        .get_columns()
        .iter()
        .map(|c| match c.f64() {
            Ok(ca) => ca
                .apply_values(|v| (v * 1e4).round() / 1e4)
                .into_series()
                .into(),
            Err(_) => c.clone(),
        })
        .collect();
    let df = DataFrame::new(rounded).map_err(|e| e.to_string())?;
    // polars reads its table layout from the environment when formatting
    std::env::set_var("POLARS_FMT_MAX_COLS", "30");
    std::env::set_var("POLARS_TABLE_WIDTH", "250");
    std::env::set_var("POLARS_FMT_STR_LEN", "40");
    std::env::set_var("POLARS_FMT_TABLE_HIDE_COLUMN_DATA_TYPES", "1");
    std::env::set_var("POLARS_FMT_TABLE_HIDE_DATAFRAME_SHAPE_INFORMATION", "1");
    Ok(format!("{df}"))
}
