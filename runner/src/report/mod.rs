//! The comparison report of one or more run folders: Table I with its statistics, a box plot of
//! the final differences (paper Fig. 4), convergence curves (Fig. 3), Fig. 5-style panels, as
//! `report.html` (self-contained) and `report.md`.
//!
//! Everything comes from what the run folders hold — their tables, `panels.json` and panel
//! pictures — so a report written again from a finished folder equals the one its run wrote.

mod load;
mod page;
mod plots;

pub use load::{load, Method, Run};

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

/// Writes the report of `run_dirs` into `out_dir` (created if missing).
pub fn write(run_dirs: &[PathBuf], out_dir: &Path) -> Result<Written, String> {
    if run_dirs.is_empty() {
        return Err("no run folder to report on".into());
    }
    let runs = run_dirs
        .iter()
        .map(|d| load(d))
        .collect::<Result<Vec<_>, _>>()?;
    let labelled = load::label(&runs);
    let plots_dir = out_dir.join(PLOTS_DIR);
    std::fs::create_dir_all(&plots_dir)
        .map_err(|e| format!("cannot create {}: {e}", plots_dir.display()))?;
    let figures = plots::draw_all(&labelled, &plots_dir)?;
    let html = out_dir.join(HTML_FILE);
    let markdown = out_dir.join(MARKDOWN_FILE);
    write_atomically(&html, &page::html(&runs, &labelled, &figures)?)?;
    write_atomically(&markdown, &page::markdown(&runs, &labelled, &figures))?;
    Ok(Written { html, markdown })
}

/// Through a temporary file renamed into place: an interrupted write never leaves half a report.
fn write_atomically(path: &Path, text: &str) -> Result<(), String> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, text)
        .and_then(|_| std::fs::rename(&tmp, path))
        .map_err(|e| format!("writing {}: {e}", path.display()))
}

/// The summary table of a run folder, as text (floats to 4 decimals).
pub fn summary_text(run_dir: &Path) -> Result<String, String> {
    let df = tables::read(run_dir, "summary")?;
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
