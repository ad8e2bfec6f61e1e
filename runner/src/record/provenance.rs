//! Where a run came from: code version, machine, seeds, command line.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;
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
    /// The processor's model name (`/proc/cpuinfo`).
    pub cpu: String,
    #[serde(flatten)]
    pub dispatch: Dispatch,
    pub started_utc: String,
    pub command_line: Vec<String>,
    pub experiment_seed: u64,
    /// How every (method, trial) seed derives from the experiment seed (each is also in the
    /// journal and the tables); a rule, not a list, so the record stays small at any size.
    pub trial_seed_rule: String,
    /// Set when this record was written by `--resume`.
    pub resumed: bool,
    /// The files the experiment's options name (models, cascades, photos, plugin libraries),
    /// by the option's key path: a file edited or replaced under the same name would otherwise
    /// leave no trace, and `--resume` refuses to go on with one that changed.
    pub inputs: BTreeMap<String, InputFile>,
    /// Iterations a resume replayed (a simulated trial goes back to its state by running again)
    /// whose results differ from their journal entries, which were kept: this build or
    /// processor computes otherwise than the one that began the run.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub replay_differs: Vec<String>,
}

/// A file an option names: its size and a fingerprint of its bytes (FNV-1a, 64 bits: enough
/// to tell an edited or replaced file, not a defence against a forged one).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    pub path: String,
    pub bytes: u64,
    pub fnv1a64: String,
}

impl InputFile {
    /// The record of the file at `path`, if it is a readable file — or of the frames in it, if
    /// it is a camera frame folder or a recorded session of them (world `camera`'s `target`
    /// and `frames`): every file of each frame, by its path inside `path`. Other folders are
    /// left out (a capture command's argument may name one it writes into).
    pub fn of(path: &std::path::Path) -> Option<InputFile> {
        let files: Vec<(String, PathBuf)> = if path.is_file() {
            vec![(String::new(), path.to_path_buf())]
        } else if path.join(hairloop_camera::frame::RGB).is_file() {
            files_in(path, "")
        } else if path.is_dir() {
            // a session as world `camera` reads one, each of its frames with its colour image
            let frames = hairloop_camera::frame::session_frames(path).ok()?;
            if !frames
                .iter()
                .all(|f| f.join(hairloop_camera::frame::RGB).is_file())
            {
                return None;
            }
            let files: Vec<_> = frames
                .iter()
                .flat_map(|f| {
                    let name = f.file_name().map(|n| n.to_string_lossy().into_owned());
                    files_in(f, &name.unwrap_or_default())
                })
                .collect();
            if files.is_empty() {
                return None;
            }
            files
        } else {
            return None;
        };
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        let mut fold = |bytes: &[u8]| {
            for b in bytes {
                h = (h ^ *b as u64).wrapping_mul(0x0000_0100_0000_01b3);
            }
        };
        let mut total = 0;
        for (name, file) in &files {
            let bytes = std::fs::read(file).ok()?;
            // a file's name goes in too (a frame renamed is another session), with a separator
            if !name.is_empty() {
                fold(name.as_bytes());
                fold(&[0]);
            }
            fold(&bytes);
            total += bytes.len() as u64;
        }
        Some(InputFile {
            path: path.display().to_string(),
            bytes: total,
            fnv1a64: format!("{h:016x}"),
        })
    }
}

/// The files directly in `dir`, sorted, each named `prefix/name`.
fn files_in(dir: &std::path::Path, prefix: &str) -> Vec<(String, PathBuf)> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| Some(e.ok()?.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let name = p.file_name().map(|n| n.to_string_lossy().into_owned());
            (format!("{prefix}/{}", name.unwrap_or_default()), p)
        })
        .collect()
}

/// The files named by the string values (and lists of strings) of `tables` — each a key path
/// and an option table — resolved against `base_dir`; values that name no file are left out.
pub fn input_files(
    tables: &[(String, &toml::Table)],
    base_dir: &std::path::Path,
) -> BTreeMap<String, InputFile> {
    fn walk(
        at: &str,
        v: &toml::Value,
        base_dir: &std::path::Path,
        out: &mut BTreeMap<String, InputFile>,
    ) {
        match v {
            toml::Value::String(s) if !s.is_empty() => {
                if let Some(f) = InputFile::of(&base_dir.join(s)) {
                    out.insert(at.to_string(), f);
                }
            }
            toml::Value::Array(a) => {
                for (i, x) in a.iter().enumerate() {
                    walk(&format!("{at}[{i}]"), x, base_dir, out);
                }
            }
            toml::Value::Table(t) => {
                for (k, x) in t {
                    walk(&format!("{at}.{k}"), x, base_dir, out);
                }
            }
            _ => {}
        }
    }
    let mut out = BTreeMap::new();
    for (at, table) in tables {
        for (k, v) in table.iter() {
            walk(&format!("{at}.{k}"), v, base_dir, &mut out);
        }
    }
    out
}

/// The inputs `original` (a provenance.json's text) recorded that are not the same file now,
/// each said with its key; empty when all agree or `original` recorded none.
pub fn inputs_changed(original: &str, now: &BTreeMap<String, InputFile>) -> Vec<String> {
    #[derive(Deserialize)]
    struct Recorded {
        #[serde(default)]
        inputs: BTreeMap<String, InputFile>,
    }
    let Ok(recorded) = serde_json::from_str::<Recorded>(original) else {
        return Vec::new();
    };
    recorded
        .inputs
        .iter()
        .filter_map(|(key, was)| match now.get(key) {
            Some(is) if is == was => None,
            Some(is) => Some(format!(
                "`{key}`: {} was {} bytes (fingerprint {}), is {} bytes ({})",
                was.path, was.bytes, was.fnv1a64, is.bytes, is.fnv1a64
            )),
            None => Some(format!("`{key}`: {} is gone", was.path)),
        })
        .collect()
}

/// What kernels chosen at run time (tract's matrix products, rustfft) choose by: a field's last
/// digits follow that choice, and the closed loop turns last digits into other strokes, so a
/// run's tables are repeated exactly only where this is the same.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Dispatch {
    /// The vector instruction sets this processor offers, by their Rust names.
    pub instruction_sets: Vec<String>,
    /// `TRACT_CPU_ISA` when set: it edits which of them tract uses.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tract_cpu_isa: Option<String>,
}

impl Dispatch {
    pub fn of_this_machine() -> Dispatch {
        Dispatch {
            instruction_sets: instruction_sets(),
            tract_cpu_isa: std::env::var("TRACT_CPU_ISA").ok(),
        }
    }
}

impl std::fmt::Display for Dispatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.instruction_sets.join(","))?;
        match &self.tract_cpu_isa {
            Some(t) => write!(f, " (TRACT_CPU_ISA={t})"),
            None => Ok(()),
        }
    }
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
        inputs: BTreeMap<String, InputFile>,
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
            cpus: hairloop_api::parallel::threads(0),
            cpu: cpu_model(),
            dispatch: Dispatch::of_this_machine(),
            started_utc: utc_timestamp(SystemTime::now()),
            command_line: std::env::args().collect(),
            experiment_seed,
            trial_seed_rule: "derive_seed(experiment_seed, \"<method>/<trial>\") (FNV-1a \
                              mixed by SplitMix64; hairloop_api::derive_seed)"
                .to_string(),
            resumed,
            inputs,
            replay_differs: Vec::new(),
        }
    }
}

/// Why a run resumed on this machine may not repeat what its first machine computed: its
/// [`Dispatch`] differs from the one `original` (a provenance.json's text) recorded. `None` when
/// they agree, or when `original` does not say.
pub fn dispatch_differs(original: &str, now: &Dispatch) -> Option<String> {
    let then: Dispatch = serde_json::from_str(original).ok()?;
    (then != *now).then(|| {
        format!(
            "this run began on a processor with {then}; this one has {now}: the trials computed \
             here may differ from what the first machine would have computed (kernels chosen by \
             instruction set round differently, and the closed loop turns that into other strokes)"
        )
    })
}

/// A note when the build resuming a run is not the one that began it (another commit, or
/// uncommitted changes either side): its trials may compute otherwise.
pub fn build_differs(original: &str, now: &Provenance) -> Option<String> {
    let then: serde_json::Value = serde_json::from_str(original).ok()?;
    let commit = then.get("git_commit").and_then(|c| c.as_str());
    let dirty = then.get("git_dirty").and_then(|d| d.as_bool());
    let named = |commit: Option<&str>, dirty: Option<bool>| match (commit, dirty) {
        (Some(c), Some(true)) => format!("commit {c} with uncommitted changes"),
        (Some(c), _) => format!("commit {c}"),
        (None, _) => "a build outside a git checkout".to_string(),
    };
    let same =
        commit == now.git_commit.as_deref() && dirty != Some(true) && now.git_dirty != Some(true);
    (!same).then(|| {
        format!(
            "this run began with hairloop {}; this is {}: the trials computed here may differ \
             from what that build would have computed (the report names the first build only)",
            named(commit, dirty),
            named(now.git_commit.as_deref(), now.git_dirty)
        )
    })
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|text| {
            text.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, name)| name.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// The run-time-dispatched vector extensions this processor offers, by their Rust names.
fn instruction_sets() -> Vec<String> {
    #[allow(unused_mut)] // on an architecture neither list covers
    let mut found = Vec::new();
    #[allow(unused_macros)]
    macro_rules! detect {
        ($detected:ident: $($name:tt),*) => {
            $(if std::arch::$detected!($name) {
                found.push($name.to_string());
            })*
        };
    }
    #[cfg(target_arch = "x86_64")]
    detect!(
        is_x86_feature_detected: "sse4.1", "sse4.2", "avx", "avx2", "fma", "f16c", "avx512f",
        "avx512bw", "avx512vl", "avx512vnni", "avx512fp16", "avxvnni"
    );
    #[cfg(target_arch = "aarch64")]
    detect!(is_aarch64_feature_detected: "neon", "fp16", "dotprod", "i8mm", "sve", "sve2");
    found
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

    fn on(sets: &[&str], tract: Option<&str>) -> Dispatch {
        Dispatch {
            instruction_sets: sets.iter().map(|s| s.to_string()).collect(),
            tract_cpu_isa: tract.map(str::to_string),
        }
    }

    #[test]
    fn a_recorded_session_is_fingerprinted_frame_by_frame() {
        let dir = tempfile::tempdir().unwrap();
        let session = dir.path().join("session");
        for (frame, byte) in [("000", 1u8), ("001", 2)] {
            std::fs::create_dir_all(session.join(frame)).unwrap();
            std::fs::write(session.join(frame).join("rgb.png"), [byte; 8]).unwrap();
            std::fs::write(session.join(frame).join("depth.png"), [byte; 4]).unwrap();
        }
        let before = InputFile::of(&session).unwrap();
        assert_eq!(before.bytes, 24);
        // a frame folder alone, and a file as before (its bytes' FNV-1a)
        assert_eq!(InputFile::of(&session.join("001")).unwrap().bytes, 12);
        let file = InputFile::of(&session.join("000/rgb.png")).unwrap();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for b in [1u8; 8] {
            h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
        }
        assert_eq!(file.fnv1a64, format!("{h:016x}"));
        // another frame's contents, or a frame renamed, is another session
        std::fs::write(session.join("001/depth.png"), [9u8; 4]).unwrap();
        let edited = InputFile::of(&session).unwrap();
        assert_ne!(edited.fnv1a64, before.fnv1a64);
        std::fs::rename(session.join("001"), session.join("002")).unwrap();
        assert_ne!(InputFile::of(&session).unwrap().fnv1a64, edited.fnv1a64);
        // a folder of no frames (only a session in it) is no input: a capture command's
        // argument may name a folder it writes into
        assert_eq!(InputFile::of(dir.path()), None);
    }

    #[test]
    fn a_resume_by_another_build_is_told_apart() {
        let mut now = Provenance::collect(
            &crate::registry::Registry::empty(),
            1,
            true,
            BTreeMap::new(),
        );
        now.git_commit = Some("abc1234".into());
        now.git_dirty = Some(false);
        let first = |commit: &str, dirty: bool| {
            serde_json::json!({"git_commit": commit, "git_dirty": dirty}).to_string()
        };
        assert_eq!(build_differs(&first("abc1234", false), &now), None);
        let why = build_differs(&first("0ff1ce5", false), &now).unwrap();
        assert!(
            why.contains("began with hairloop commit 0ff1ce5; this is commit abc1234"),
            "{why}"
        );
        // uncommitted changes on either side cannot be shown to be the same build
        assert!(build_differs(&first("abc1234", true), &now).is_some());
        now.git_dirty = Some(true);
        assert!(build_differs(&first("abc1234", false), &now).is_some());
    }

    #[test]
    fn a_resume_on_other_instruction_sets_is_told_apart() {
        let first = serde_json::to_string(&on(&["avx2", "fma", "avx512f"], None)).unwrap();
        assert_eq!(
            dispatch_differs(&first, &on(&["avx2", "fma", "avx512f"], None)),
            None
        );
        let why = dispatch_differs(&first, &on(&["avx2", "fma"], None)).unwrap();
        assert!(
            why.contains("avx2,fma,avx512f") && why.contains("has avx2,fma:"),
            "{why}"
        );
        // tract's override counts, whichever side sets it
        let why = dispatch_differs(&first, &on(&["avx2", "fma", "avx512f"], Some("-avx512f")));
        assert!(why.unwrap().contains("TRACT_CPU_ISA=-avx512f"));
        // a record from before the field existed says nothing
        assert_eq!(
            dispatch_differs(r#"{"cpus": 2}"#, &on(&["avx2"], None)),
            None
        );
        assert!(!first.contains("tract_cpu_isa"), "{first}");
    }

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
