//! Where a run came from: code version, machine, seeds, command line.

use serde::Serialize;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{SystemTime, UNIX_EPOCH};

pub const FILE_NAME: &str = "provenance.json";

#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    pub hairloop_version: String,
    pub git_commit: Option<String>,
    pub git_dirty: Option<bool>,
    /// Crate versions of the registered implementations, by `kind/name`.
    pub plugins: BTreeMap<String, String>,
    pub host: String,
    pub os: String,
    pub cpus: usize,
    pub started_utc: String,
    pub command_line: Vec<String>,
    pub experiment_seed: u64,
    /// The seed of every (method, trial).
    pub trial_seeds: Vec<TrialSeed>,
    /// Set when this record was written by `--resume`.
    pub resumed: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct TrialSeed {
    pub method: String,
    pub trial: u32,
    pub seed: u64,
}

impl Provenance {
    pub fn collect(
        registry: &crate::registry::Registry,
        experiment_seed: u64,
        trial_seeds: Vec<TrialSeed>,
        resumed: bool,
    ) -> Provenance {
        let (git_commit, git_dirty) = git_state(Path::new("."));
        Provenance {
            hairloop_version: env!("CARGO_PKG_VERSION").to_string(),
            git_commit,
            git_dirty,
            plugins: registry
                .plugins()
                .iter()
                .map(|p| {
                    (
                        format!("{}/{}", p.info.kind, p.info.name),
                        p.info.version.clone(),
                    )
                })
                .collect(),
            host: std::fs::read_to_string("/proc/sys/kernel/hostname")
                .map(|h| h.trim().to_string())
                .unwrap_or_else(|_| "unknown".into()),
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            started_utc: utc_timestamp(SystemTime::now()),
            command_line: std::env::args().collect(),
            experiment_seed,
            trial_seeds,
            resumed,
        }
    }
}

/// The commit checked out in `dir` and whether tracked files differ from it; `None` outside git.
pub fn git_state(dir: &Path) -> (Option<String>, Option<bool>) {
    let run = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(dir)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let commit = run(&["rev-parse", "HEAD"]);
    let dirty = commit
        .as_ref()
        .and_then(|_| run(&["status", "--porcelain", "--untracked-files=no"]))
        .map(|s| !s.is_empty());
    (commit, dirty)
}

/// `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_timestamp(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = civil(t);
    format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}Z")
}

/// `YYYYMMDD-HHMMSS`, for folder names.
pub fn folder_timestamp(t: SystemTime) -> String {
    let (y, mo, d, h, mi, s) = civil(t);
    format!("{y:04}{mo:02}{d:02}-{h:02}{mi:02}{s:02}")
}

/// UTC calendar fields of a time (days-to-civil conversion of the proleptic Gregorian calendar).
fn civil(t: SystemTime) -> (i64, u32, u32, u32, u32, u32) {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = (doy - (153 * mp + 2) / 5 + 1) as u32;
    let m = if mp < 10 { mp + 3 } else { mp - 9 } as u32;
    let y = yoe + era * 400 + if m <= 2 { 1 } else { 0 };
    (
        y,
        m,
        d,
        (rem / 3600) as u32,
        (rem % 3600 / 60) as u32,
        (rem % 60) as u32,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn timestamps_are_utc_calendar_dates() {
        let t = UNIX_EPOCH + Duration::from_secs(1_797_206_400 + 3_723); // 2026-12-14 01:02:03
        assert_eq!(utc_timestamp(t), "2026-12-14T01:02:03Z");
        assert_eq!(folder_timestamp(t), "20261214-010203");
        assert_eq!(
            utc_timestamp(UNIX_EPOCH + Duration::from_secs(951_782_400)),
            "2000-02-29T00:00:00Z"
        );
    }
}
