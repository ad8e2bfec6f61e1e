//! `panels.json`: the Fig. 5 panels one trial wrote, for the report.

use serde::{Deserialize, Serialize};
use std::path::Path;

pub const INDEX: &str = "panels.json";

/// One panel: a state of the trial compared with one target.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PanelRecord {
    /// `initial` or `final`.
    pub state: String,
    pub iteration: u32,
    pub target: String,
    /// `None`: not scored (too few pixels to score against this target; the picture says so).
    pub score: Option<f64>,
    /// The picture, relative to the panels folder.
    pub file: String,
}

/// Writes the index of the panels in `dir`.
pub fn write(dir: &Path, panels: &[PanelRecord]) -> Result<(), String> {
    let path = dir.join(INDEX);
    let text = serde_json::to_string_pretty(panels).expect("serializable");
    std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))
}

/// The panels in `dir`; none when the trial made none.
pub fn read(dir: &Path) -> Result<Vec<PanelRecord>, String> {
    let path = dir.join(INDEX);
    match std::fs::read_to_string(&path) {
        Ok(text) => serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display())),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Vec::new()),
        Err(e) => Err(format!("{}: {e}", path.display())),
    }
}
