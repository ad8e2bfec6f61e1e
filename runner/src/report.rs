//! `hairloop report DIR`: the tables of a finished run.

use crate::record::tables;
use polars::prelude::*;
use std::path::Path;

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
