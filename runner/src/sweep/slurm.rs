//! A sweep as a Slurm job array: one array task per point, each running
//! `hairloop sweep --resume SWEEP --point $SLURM_ARRAY_TASK_ID` into the shared sweep folder,
//! and a report job that waits for the whole array (`afterany`, so failed points are reported).

use crate::record::sweep::SweepFolder;
use std::path::{Path, PathBuf};
use std::process::Command;

/// How the jobs are written.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// The hairloop binary as the nodes see it.
    pub hairloop: PathBuf,
    pub partition: Option<String>,
    /// `--time` of each array task (Slurm's formats, e.g. `2:00:00`).
    pub time: Option<String>,
    pub cpus_per_task: u32,
    /// At most this many array tasks at once (`%K`); 0 = no cap.
    pub max_running: u32,
    /// Extra `#SBATCH` lines, without the prefix (`--mem=4G`, `--account=lab`).
    pub extra: Vec<String>,
}

/// The scripts written into `slurm/`.
#[derive(Debug)]
pub struct Scripts {
    pub array: PathBuf,
    pub report: PathBuf,
    /// The `--array` value (point indices and cap).
    pub array_spec: String,
}

/// `SLURM_ARRAY_JOB_ID_SLURM_ARRAY_TASK_ID` inside an array task.
pub fn task_id() -> Option<String> {
    let job = std::env::var("SLURM_ARRAY_JOB_ID").ok()?;
    let task = std::env::var("SLURM_ARRAY_TASK_ID").ok()?;
    Some(format!("{job}_{task}"))
}

/// Refuses a `--time` that is none of Slurm's formats (`minutes`, `minutes:seconds`,
/// `hours:minutes:seconds`, `days-hours`, `days-hours:minutes`, `days-hours:minutes:seconds`;
/// `UNLIMITED` or `INFINITE`), so that a typo is said before any script is written rather than
/// by `sbatch` on submission, or by a task killed at once.
pub fn check_time(t: &str) -> Result<(), String> {
    let number = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    let fields = |s: &str, most: usize| {
        let parts: Vec<&str> = s.split(':').collect();
        parts.len() <= most && parts.iter().all(|p| number(p))
    };
    let fine = ["UNLIMITED", "INFINITE"].contains(&t.to_ascii_uppercase().as_str())
        || match t.split_once('-') {
            Some((days, rest)) => number(days) && fields(rest, 3),
            None => fields(t, 3),
        };
    if fine {
        Ok(())
    } else {
        Err(format!(
            "--time {t:?}: not a Slurm time limit (minutes, minutes:seconds, \
             hours:minutes:seconds, days-hours, days-hours:minutes or \
             days-hours:minutes:seconds, e.g. 90, 2:00:00, 1-12)"
        ))
    }
}

/// `0-3`, `0,2,5-7`: the indices as Slurm's array ranges, with `%K` when capped.
pub fn array_spec(indices: &[usize], max_running: u32) -> String {
    let mut parts = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    let mut spec = parts.join(",");
    if max_running > 0 {
        spec.push_str(&format!("%{max_running}"));
    }
    spec
}

/// Refuses a sweep folder (or the folder it will be made in) whose absolute path an `#SBATCH
/// --output=` line cannot carry: Slurm takes it as one unquoted word, and `%` starts a file name
/// pattern there.
pub fn check_folder(path: &Path) -> Result<(), String> {
    let text = std::path::absolute(path)
        .map_err(|e| e.to_string())?
        .display()
        .to_string();
    match text.contains(|c: char| c.is_whitespace() || c == '%') {
        true => Err(format!(
            "the sweep folder's path `{text}` has a space or `%`, which an `#SBATCH --output=` \
             line cannot carry (Slurm splits the line at spaces and expands `%`): give --out a \
             path without them"
        )),
        false => Ok(()),
    }
}

/// A word quoted for bash.
pub fn quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

/// Writes the array job for `indices` and the report job into `slurm/`; they are ordinary
/// batch scripts, to submit by hand or by [`submit`].
pub fn write_scripts(
    sweep: &SweepFolder,
    experiment: &str,
    indices: &[usize],
    opts: &SlurmOptions,
) -> Result<Scripts, String> {
    if indices.is_empty() {
        return Err("no point to submit".into());
    }
    let root = std::path::absolute(sweep.root()).map_err(|e| e.to_string())?;
    let root_text = root.display().to_string();
    check_folder(&root)?;
    let dir = sweep.slurm();
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let hairloop = opts.hairloop.display().to_string();
    let mut common = Vec::new();
    if let Some(p) = &opts.partition {
        common.push(format!("#SBATCH --partition={p}"));
    }
    common.extend(opts.extra.iter().map(|l| format!("#SBATCH {l}")));
    let array_spec = array_spec(indices, opts.max_running);
    let mut array = vec![
        "#!/bin/bash".to_string(),
        format!("#SBATCH --job-name=hairloop-{experiment}"),
        format!("#SBATCH --array={array_spec}"),
        format!("#SBATCH --cpus-per-task={}", opts.cpus_per_task.max(1)),
        // job id in the name: a resubmitted point keeps the failed attempt's log
        format!("#SBATCH --output={root_text}/slurm/point-%a-%A.out"),
    ];
    if let Some(t) = &opts.time {
        array.push(format!("#SBATCH --time={t}"));
    }
    array.extend(common.iter().cloned());
    array.push(String::new());
    array.push(
        "# one point per array task; its trials use the task's CPUs (Slurm kills a task \
         that runs out of time: resubmit it, the point resumes from its journal)"
            .into(),
    );
    array.push(format!(
        "exec {} sweep --resume {} --point \"$SLURM_ARRAY_TASK_ID\" --threads \"${{SLURM_CPUS_PER_TASK:-1}}\" --no-report --quiet",
        quote(&hairloop),
        quote(&root_text)
    ));
    let mut report = vec![
        "#!/bin/bash".to_string(),
        format!("#SBATCH --job-name=hairloop-{experiment}-report"),
        "#SBATCH --cpus-per-task=1".to_string(),
        format!("#SBATCH --output={root_text}/slurm/report-%j.out"),
    ];
    report.extend(common);
    report.push(String::new());
    report.push(format!(
        "exec {} report {}",
        quote(&hairloop),
        quote(&root_text)
    ));
    let write = |name: &str, lines: Vec<String>| -> Result<PathBuf, String> {
        let path = dir.join(name);
        std::fs::write(&path, lines.join("\n") + "\n")
            .map_err(|e| format!("writing {}: {e}", path.display()))?;
        Ok(path)
    };
    Ok(Scripts {
        array: write("sweep.sbatch", array)?,
        report: write("report.sbatch", report)?,
        array_spec,
    })
}

/// Submits the array, then the report job depending on it; returns both job ids.
pub fn submit(scripts: &Scripts) -> Result<(String, String), String> {
    let array = sbatch(&[], &scripts.array)?;
    let report =
        sbatch(&[format!("--dependency=afterany:{array}")], &scripts.report).map_err(|e| {
            format!(
                "array job {array} was submitted, the report job was not: {e}\n(once the \
                 array is done: hairloop report SWEEP_DIR, or sbatch {} by hand)",
                scripts.report.display()
            )
        })?;
    Ok((array, report))
}

fn sbatch(args: &[String], script: &Path) -> Result<String, String> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .arg(script)
        .output()
        .map_err(|e| format!("cannot run sbatch (is Slurm installed here?): {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "sbatch {} failed ({}): {}",
            script.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    // `--parsable` prints `jobid` or `jobid;cluster`
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.chars().all(|c| c.is_ascii_digit()) {
        return Err(format!(
            "sbatch {} printed no job id: `{}`",
            script.display(),
            text.trim()
        ));
    }
    Ok(id)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_ranges_are_compact() {
        assert_eq!(array_spec(&[0, 1, 2, 3], 2), "0-3%2");
        assert_eq!(array_spec(&[0, 2, 5, 6, 7], 0), "0,2,5-7");
        assert_eq!(array_spec(&[4], 1), "4%1");
    }

    #[test]
    fn time_limits_follow_slurms_formats() {
        for t in [
            "90",
            "90:30",
            "2:00:00",
            "1-12",
            "1-12:30",
            "1-12:30:00",
            "unlimited",
        ] {
            assert_eq!(check_time(t), Ok(()), "{t}");
        }
        for t in [
            "", "2h", "1:2:3:4", "1-", "-5", "1-2-3", "2:00:", " 90", "1.5",
        ] {
            let e = check_time(t).unwrap_err();
            assert!(e.contains("not a Slurm time limit"), "{t}: {e}");
        }
    }

    #[test]
    fn quoting_survives_spaces_and_quotes() {
        assert_eq!(quote("a b"), "'a b'");
        assert_eq!(quote("it's"), "'it'\\''s'");
    }

    #[test]
    fn a_sweep_folder_an_sbatch_line_cannot_carry_is_refused_before_any_script() {
        let dir = tempfile::tempdir().unwrap();
        let opts = SlurmOptions {
            hairloop: PathBuf::from("hairloop"),
            partition: None,
            time: None,
            cpus_per_task: 1,
            max_running: 0,
            extra: Vec::new(),
        };
        for name in ["my sweep", "100%"] {
            let sweep = SweepFolder::at(dir.path().join(name));
            let e = write_scripts(&sweep, "x", &[0], &opts).unwrap_err();
            assert!(e.contains("space or `%`"), "{e}");
            assert_eq!(check_folder(sweep.root()).unwrap_err(), e);
            assert!(!sweep.slurm().exists(), "nothing written");
        }
        let plain = SweepFolder::at(dir.path().join("plain"));
        write_scripts(&plain, "x", &[0], &opts).unwrap();
        assert!(plain.slurm().is_dir());
    }
}
