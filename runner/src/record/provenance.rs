//! Where a run came from: code version, machine, seeds, command line.

use serde::Serialize;
use std::collections::BTreeMap;
use std::time::{SystemTime, UNIX_EPOCH};

#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    pub hairloop_version: String,
    /// The commit the running hairloop was built from, and whether its tracked files differed
    /// from it (both read when it was built; `None` for a build outside a git checkout).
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
    /// How every (method, trial) seed derives from the experiment seed (each is also in the
    /// journal and the tables); a rule, not a list, so the record stays small at any size.
    pub trial_seed_rule: String,
    /// Set when this record was written by `--resume`.
    pub resumed: bool,
}

/// The build's commit and dirty flag, as embedded by `build.rs`.
pub fn build_commit() -> (Option<String>, Option<bool>) {
    let commit = option_env!("HAIRLOOP_GIT_COMMIT").filter(|c| !c.is_empty());
    let dirty = option_env!("HAIRLOOP_GIT_DIRTY").and_then(|d| match d {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    });
    (commit.map(str::to_string), commit.and(dirty))
}

impl Provenance {
    pub fn collect(
        registry: &crate::registry::Registry,
        experiment_seed: u64,
        resumed: bool,
    ) -> Provenance {
        let (git_commit, git_dirty) = build_commit();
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
            host: host_name(),
            os: format!("{} {}", std::env::consts::OS, std::env::consts::ARCH),
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            started_utc: utc_timestamp(SystemTime::now()),
            command_line: std::env::args().collect(),
            experiment_seed,
            trial_seed_rule: "derive_seed(experiment_seed, \"<method>/<trial>\") (FNV-1a \
                              mixed by SplitMix64; hairloop_api::derive_seed)"
                .to_string(),
            resumed,
        }
    }
}

/// This machine's name (a Slurm task's node).
pub fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown".into())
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
