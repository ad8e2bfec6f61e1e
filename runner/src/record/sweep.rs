//! The sweep folder: its layout, the sweep's definition as run, and the sweep journal — one
//! status file per point, so points running at once (threads, or Slurm tasks on other nodes
//! sharing the folder) never write the same file.

use super::folder::{LockError, RunFolder, RunLock};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// One sweep folder and every path inside it:
///
/// ```text
/// sweep.json            the definition as run: file, --set, --over, every point and its settings
/// experiment.toml       the experiment file as read
/// provenance.json       build, plugins (provenance.resume-<time>.json for each resume)
/// points/<name>.toml    a point's configuration: an ordinary experiment file, no [sweep]
/// status/<name>.json    the point's state (the sweep journal, one file per point)
/// runs/<name>/          the point's run folder, exactly what `hairloop run` writes
/// tables/points.*, tables/pooled.*   the sweep report's tables
/// report.html, report.md, plots/
/// slurm/                job scripts and their logs (`--slurm`)
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SweepFolder {
    root: PathBuf,
}

impl SweepFolder {
    pub const DEFINITION: &str = "sweep.json";
    pub const EXPERIMENT: &str = "experiment.toml";

    pub fn at(root: impl Into<PathBuf>) -> SweepFolder {
        SweepFolder { root: root.into() }
    }

    /// Whether `dir` holds a sweep (its definition).
    pub fn is_sweep(dir: &Path) -> bool {
        dir.join(Self::DEFINITION).is_file()
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn definition(&self) -> PathBuf {
        self.root.join(Self::DEFINITION)
    }

    pub fn experiment(&self) -> PathBuf {
        self.root.join(Self::EXPERIMENT)
    }

    pub fn provenance(&self) -> PathBuf {
        self.root.join("provenance.json")
    }

    pub fn resume_provenance(&self, stamp: &str) -> PathBuf {
        self.root.join(format!("provenance.resume-{stamp}.json"))
    }

    pub fn point_config(&self, name: &str) -> PathBuf {
        self.root.join("points").join(format!("{name}.toml"))
    }

    /// Whether the folder keeps any record of its points' runs (`runs/`, `status/`): a copy of
    /// a sweep's report alone (e.g. `reports/examples/`) keeps neither.
    pub fn has_point_records(&self) -> bool {
        self.root.join("runs").exists() || self.root.join("status").exists()
    }

    pub fn status(&self, name: &str) -> PathBuf {
        self.root.join("status").join(format!("{name}.json"))
    }

    pub fn run(&self, name: &str) -> RunFolder {
        RunFolder::at(self.root.join(Self::run_dir(name)))
    }

    /// A point's run folder relative to the sweep folder.
    pub fn run_dir(name: &str) -> String {
        format!("runs/{name}")
    }

    pub fn tables(&self) -> PathBuf {
        self.root.join("tables")
    }

    pub fn slurm(&self) -> PathBuf {
        self.root.join("slurm")
    }

    /// The definition written when the sweep began.
    pub fn read_definition(&self) -> Result<SweepDefinition, String> {
        let path = self.definition();
        let text = std::fs::read_to_string(&path).map_err(|e| {
            format!(
                "{} is not a sweep folder (cannot read {}: {e})",
                self.root.display(),
                Self::DEFINITION
            )
        })?;
        let def: SweepDefinition =
            serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        // the names become paths inside this folder: never outside it, never two alike
        let mut seen = std::collections::BTreeSet::new();
        for p in &def.points {
            hairloop_api::options::check_file_name(&p.name)
                .map_err(|e| format!("{}: point name {e}", path.display()))?;
            if !seen.insert(&p.name) {
                return Err(format!(
                    "{}: point `{}` is named twice",
                    path.display(),
                    p.name
                ));
            }
        }
        Ok(def)
    }

    /// Whether a point with this status has finished: the status says so and its run folder
    /// has its tables.
    pub fn is_finished(&self, name: &str, status: &PointStatus) -> bool {
        status.state == PointState::Finished && self.run(name).tables().is_dir()
    }

    /// A point's state; `Pending` when it has never started.
    pub fn read_status(&self, name: &str) -> Result<PointStatus, String> {
        let path = self.status(name);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display())),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(PointStatus::default()),
            Err(e) => Err(format!("{}: {e}", path.display())),
        }
    }

    /// Takes the point's lock (`status/<name>.lock`), held while one process runs the point,
    /// so two sweep processes (a resume beside a running sweep, two Slurm tasks) never run
    /// one point at once; `None` when another process holds it. Released when dropped or
    /// when the process ends in any way.
    pub fn lock_point(&self, name: &str) -> Result<Option<RunLock>, String> {
        let status = self.root.join("status");
        std::fs::create_dir_all(&status).map_err(|e| format!("{}: {e}", status.display()))?;
        match RunLock::acquire_file(status.join(format!("{name}.lock")), &self.root) {
            Ok(lock) => Ok(Some(lock)),
            Err(LockError::Held { .. }) => Ok(None),
            Err(LockError::Io(m)) => Err(m),
        }
    }

    /// Replaces a point's status file in one rename, so a reader never sees half of it.
    pub fn write_status(&self, name: &str, status: &PointStatus) -> Result<(), String> {
        let path = self.status(name);
        let text = serde_json::to_string_pretty(status).expect("serializable");
        std::fs::create_dir_all(path.parent().expect("status/"))
            .and_then(|_| super::folder::replace_file(&path, text.as_bytes()))
            .map_err(|e| format!("writing {}: {e}", path.display()))
    }
}

/// What `sweep.json` holds: enough to resume the sweep and to label its report, without the
/// experiment file it came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepDefinition {
    /// The experiment's name.
    pub experiment: String,
    /// The experiment file as given on the command line.
    pub source: String,
    /// `--set` overrides applied to every point.
    pub sets: Vec<String>,
    /// `--over` axes given on the command line.
    pub overs: Vec<String>,
    /// The swept setting paths in order (a variant's as `variant`), the seed's last.
    pub axes: Vec<String>,
    /// The axis that repeats every point over seeds (`experiment.seed`), if any: the report
    /// pools the points that differ only in it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub replicate_axis: Option<String>,
    pub points: Vec<PointDefinition>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PointDefinition {
    /// The point's folder name, made from its settings.
    pub name: String,
    /// (axis, value as the report shows it), one per axis.
    pub settings: Vec<(String, String)>,
    /// The `--set` texts that make this point from the file.
    pub overrides: Vec<String>,
}

impl SweepDefinition {
    /// The point with this index or name.
    pub fn point(&self, which: &str) -> Option<(usize, &PointDefinition)> {
        match which.parse::<usize>() {
            Ok(i) => self.points.get(i).map(|p| (i, p)),
            Err(_) => self
                .points
                .iter()
                .enumerate()
                .find(|(_, p)| p.name == which),
        }
    }
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PointState {
    #[default]
    Pending,
    Running,
    Finished,
    Failed,
    Interrupted,
}

impl PointState {
    pub fn name(self) -> &'static str {
        match self {
            PointState::Pending => "pending",
            PointState::Running => "running",
            PointState::Finished => "finished",
            PointState::Failed => "failed",
            PointState::Interrupted => "interrupted",
        }
    }
}

/// One point's entry in the sweep journal (the default: never started).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PointStatus {
    pub state: PointState,
    /// Why it failed or stopped.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub started_utc: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ended_utc: Option<String>,
    /// Where it ran (a Slurm task's node) and as which process.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pid: Option<u32>,
    /// The point's run folder, relative to the sweep folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run_dir: Option<String>,
    /// `SLURM_ARRAY_JOB_ID_SLURM_ARRAY_TASK_ID` when a Slurm task ran it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slurm_task: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_status_is_replaced_whole_and_a_missing_one_is_pending() {
        let dir = tempfile::tempdir().unwrap();
        let sweep = SweepFolder::at(dir.path());
        assert_eq!(sweep.read_status("a").unwrap().state, PointState::Pending);
        let s = PointStatus {
            state: PointState::Failed,
            message: Some("boom".into()),
            ..Default::default()
        };
        sweep.write_status("a", &s).unwrap();
        assert_eq!(sweep.read_status("a").unwrap(), s);
        let left: Vec<_> = std::fs::read_dir(dir.path().join("status"))
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(left, ["a.json"], "no temporary file left behind");
    }

    #[test]
    fn a_point_is_run_by_one_process_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let sweep = SweepFolder::at(dir.path());
        let held = sweep.lock_point("a").unwrap().expect("free");
        assert!(sweep.lock_point("a").unwrap().is_none(), "held");
        assert!(
            sweep.lock_point("b").unwrap().is_some(),
            "another point is free"
        );
        drop(held);
        assert!(sweep.lock_point("a").unwrap().is_some(), "released");
    }
}
