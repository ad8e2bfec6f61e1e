//! hairloop arm `dry-run`: checks every trajectory it is given and records the poses it would
//! execute, as JSON (`<file_stem>.json`, the whole record, rewritten after each trajectory) and
//! CSV (`<file_stem>.csv`, one row per waypoint, appended) in the trial's output folder.
//! For real images with no robot attached.

use hairloop_api::options::{ordered_corners, within, FILE_NAME};
use hairloop_api::{
    Arm, Execution, Factory, Phase, Plugin, PluginInfo, StageContext, StageError, StageKind,
    Trajectory, Waypoint,
};
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

hairloop_api::options! {
    /// Options of the `dry-run` arm (`[arm]` table).
    pub struct DryRunOptions {
        /// name of the .json and .csv files written in the trial folder
        file_stem: String = "poses".into(), FILE_NAME;
        /// refuse flange poses outside the workspace box
        check_limits: bool = true;
        /// lower corner of the box, base frame (m); the myCobot 280's limits
        workspace_min_m: [f64; 3] = [-0.28145, -0.28145, -0.07], within(-10.0, 10.0);
        /// upper corner of the box, base frame (m)
        workspace_max_m: [f64; 3] = [0.28145, 0.28145, 0.41267], within(-10.0, 10.0);
    }
    check_together = |o: &DryRunOptions| {
        ordered_corners("workspace_min_m", &o.workspace_min_m, "workspace_max_m", &o.workspace_max_m)
            .map_err(|m| StageError::option("workspace_max_m", m))
    };
}

/// One trajectory as recorded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recorded {
    /// Order of execution within this folder.
    pub index: usize,
    pub stroke: usize,
    pub speed_m_s: f64,
    /// Path length of the flange (metres) and the time it would take at `speed_m_s`.
    pub length_m: f64,
    pub seconds: f64,
    pub waypoints: Vec<Waypoint>,
}

/// The JSON file's content.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Record {
    pub arm: String,
    pub version: String,
    pub trajectories: Vec<Recorded>,
}

const CSV_HEADER: &str = "index,stroke,waypoint,phase,speed_m_s,\
camera_x,camera_y,camera_z,camera_qx,camera_qy,camera_qz,camera_qw,\
base_x,base_y,base_z,base_roll_deg,base_pitch_deg,base_yaw_deg";

/// The dry-run arm: nothing moves, everything is written down (kept in memory only when the
/// stage is built where nothing may be written, as `hairloop check` builds it).
pub struct DryRun {
    opts: DryRunOptions,
    json: PathBuf,
    csv: PathBuf,
    write_files: bool,
    record: Record,
    cancel: Arc<AtomicBool>,
}

fn io(path: &Path, what: &str, e: std::io::Error) -> StageError {
    StageError::runtime(format!("dry-run: cannot {what} `{}`: {e}", path.display()))
}

impl DryRun {
    /// An arm writing into `dir`; an existing record there (a resumed run) is continued.
    pub fn new(
        opts: DryRunOptions,
        dir: &Path,
        cancel: Arc<AtomicBool>,
    ) -> Result<DryRun, StageError> {
        hairloop_api::Options::validate(&opts)?;
        fs::create_dir_all(dir).map_err(|e| io(dir, "create folder", e))?;
        let json = dir.join(format!("{}.json", opts.file_stem));
        let csv = dir.join(format!("{}.csv", opts.file_stem));
        let record = if json.exists() {
            let text = fs::read_to_string(&json).map_err(|e| io(&json, "read", e))?;
            serde_json::from_str(&text).map_err(|e| {
                StageError::runtime(format!(
                    "dry-run: `{}` exists but is not a pose record: {e}",
                    json.display()
                ))
            })?
        } else {
            Record {
                arm: "dry-run".into(),
                version: env!("CARGO_PKG_VERSION").into(),
                trajectories: Vec::new(),
            }
        };
        Ok(DryRun {
            opts,
            json,
            csv,
            write_files: true,
            record,
            cancel,
        })
    }

    /// An arm that records in memory only.
    pub fn in_memory(opts: DryRunOptions, cancel: Arc<AtomicBool>) -> Result<DryRun, StageError> {
        hairloop_api::Options::validate(&opts)?;
        Ok(DryRun {
            json: PathBuf::new(),
            csv: PathBuf::new(),
            write_files: false,
            record: Record {
                arm: "dry-run".into(),
                version: env!("CARGO_PKG_VERSION").into(),
                trajectories: Vec::new(),
            },
            opts,
            cancel,
        })
    }

    pub fn record(&self) -> &Record {
        &self.record
    }

    fn check(&self, t: &Trajectory) -> Result<(), StageError> {
        if !t.speed.is_finite() || t.speed <= 0.0 {
            return Err(StageError::input(format!(
                "stroke {}: speed {} m/s is not a positive number",
                t.stroke, t.speed
            )));
        }
        if t.waypoints.is_empty() {
            return Err(StageError::input(format!(
                "stroke {}: the trajectory has no waypoints",
                t.stroke
            )));
        }
        for (i, w) in t.waypoints.iter().enumerate() {
            let values = w
                .camera
                .translation
                .vector
                .iter()
                .chain(w.base.translation.vector.iter())
                .chain(w.camera.rotation.coords.iter())
                .chain(w.base.rotation.coords.iter());
            if values.clone().any(|v| !v.is_finite()) {
                return Err(StageError::input(format!(
                    "stroke {} waypoint {i}: a pose value is not finite",
                    t.stroke
                )));
            }
            if !self.opts.check_limits {
                continue;
            }
            let p = w.base.translation.vector;
            for k in 0..3 {
                let (lo, hi) = (self.opts.workspace_min_m[k], self.opts.workspace_max_m[k]);
                if p[k] < lo || p[k] > hi {
                    return Err(StageError::input(format!(
                        "stroke {} waypoint {i}: flange {} = {:.4} m is outside [{lo}, {hi}]",
                        t.stroke,
                        ["x", "y", "z"][k],
                        p[k]
                    )));
                }
            }
        }
        Ok(())
    }

    fn write(&self, added: &Recorded) -> Result<(), StageError> {
        if !self.write_files {
            return Ok(());
        }
        // JSON: the whole record, replaced atomically so a crash never leaves half a file
        let tmp = self.json.with_extension("json.tmp");
        let text = serde_json::to_string_pretty(&self.record)
            .map_err(|e| StageError::runtime(format!("dry-run: cannot encode poses: {e}")))?;
        fs::write(&tmp, text).map_err(|e| io(&tmp, "write", e))?;
        fs::rename(&tmp, &self.json).map_err(|e| io(&self.json, "replace", e))?;
        // CSV: this trajectory's rows appended
        let new = !self.csv.exists();
        let mut f = fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.csv)
            .map_err(|e| io(&self.csv, "open", e))?;
        let mut out = String::new();
        if new {
            out.push_str(CSV_HEADER);
            out.push('\n');
        }
        for (i, w) in added.waypoints.iter().enumerate() {
            let c = w.camera.translation.vector;
            let q = w.camera.rotation.coords;
            let b = w.base.translation.vector;
            let (r, p, y) = w.base.rotation.euler_angles();
            let phase = match w.phase {
                Phase::Approach => "approach",
                Phase::Contact => "contact",
                Phase::Retreat => "retreat",
            };
            out.push_str(&format!(
                "{},{},{i},{phase},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                added.index,
                added.stroke,
                added.speed_m_s,
                c.x,
                c.y,
                c.z,
                q.x,
                q.y,
                q.z,
                q.w,
                b.x,
                b.y,
                b.z,
                r.to_degrees(),
                p.to_degrees(),
                y.to_degrees()
            ));
        }
        f.write_all(out.as_bytes())
            .map_err(|e| io(&self.csv, "append to", e))
    }
}

impl Arm for DryRun {
    fn execute(&mut self, t: &Trajectory) -> Result<Execution, StageError> {
        if self.cancel.load(Ordering::Relaxed) {
            return Err(StageError::Interrupted);
        }
        self.check(t)?;
        let length_m = t.flange_path_m();
        let added = Recorded {
            index: self.record.trajectories.len(),
            stroke: t.stroke,
            speed_m_s: t.speed,
            length_m,
            seconds: t.motion_s(),
            waypoints: t.waypoints.clone(),
        };
        self.record.trajectories.push(added.clone());
        if let Err(e) = self.write(&added) {
            self.record.trajectories.pop();
            return Err(e);
        }
        Ok(Execution {
            waypoints_done: t.waypoints.len(),
            seconds: added.seconds,
        })
    }

    fn stop(&mut self) -> Result<(), StageError> {
        Ok(())
    }
}

fn make(opts: DryRunOptions, ctx: &StageContext) -> Result<Box<dyn Arm>, StageError> {
    Ok(Box::new(match &ctx.output_dir {
        Some(dir) => DryRun::new(opts, dir, ctx.cancel.clone())?,
        None => DryRun::in_memory(opts, ctx.cancel.clone())?,
    }))
}

/// The `dry-run` arm plugin.
pub fn plugins() -> Vec<Plugin> {
    let info = PluginInfo::new(
        "dry-run",
        StageKind::Arm,
        "checks trajectories and records the poses it would execute (JSON + CSV)",
        env!("CARGO_PKG_VERSION"),
    );
    vec![Plugin::new(info, Factory::Arm, make)]
}
