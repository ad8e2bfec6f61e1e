//! The pipeline steps that are the same for every method: perception here, planning and
//! trajectories in their own crates (`runner/plan`, `runner/trajectory`), glued in `act`.

pub mod act;
pub mod perceive;

use crate::config::{ExperimentFile, KeyPath};
use hairloop_api::{parse_options, StageError};
use hairloop_plan::PlanningConfig;
use hairloop_trajectory::{SafetyConfig, TrajectoryConfig};

/// The `[planning]`, `[trajectory]` and `[safety]` sections, parsed and validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub planning: PlanningConfig,
    pub trajectory: TrajectoryConfig,
    pub safety: SafetyConfig,
}

impl Settings {
    /// Parses the sections strictly; each problem comes with the section it is in.
    pub fn parse(file: &ExperimentFile) -> Result<Settings, Vec<(KeyPath, StageError)>> {
        let mut problems = Vec::new();
        let at = |name: &str| KeyPath::root().key(name);
        let planning = parse_options::<PlanningConfig>(&file.planning)
            .and_then(|c| c.validate().map(|()| c))
            .map_err(|e| problems.push((at("planning"), e)))
            .ok();
        let trajectory = parse_options::<TrajectoryConfig>(&file.trajectory)
            .and_then(|c| c.validate().map(|()| c))
            .map_err(|e| problems.push((at("trajectory"), e)))
            .ok();
        let safety = parse_options::<SafetyConfig>(&file.safety)
            .and_then(|c| c.validate().map(|()| c))
            .map_err(|e| problems.push((at("safety"), e)))
            .ok();
        match (planning, trajectory, safety) {
            (Some(planning), Some(trajectory), Some(safety)) => Ok(Settings {
                planning,
                trajectory,
                safety,
            }),
            _ => Err(problems),
        }
    }

    /// The three sections with every default filled in.
    pub fn to_toml(&self) -> String {
        #[derive(serde::Serialize)]
        struct All<'a> {
            planning: &'a PlanningConfig,
            trajectory: &'a TrajectoryConfig,
            safety: &'a SafetyConfig,
        }
        toml::to_string(&All {
            planning: &self.planning,
            trajectory: &self.trajectory,
            safety: &self.safety,
        })
        .unwrap_or_else(|e| format!("# not serializable: {e}\n"))
    }
}

/// The pipeline sections' option docs, as markdown (part of experiments/README.md).
pub fn settings_markdown() -> String {
    use crate::registry::markdown_section;
    [
        markdown_section(
            "`[planning]`",
            "Significant regions, strand tracing, strokes (paper §III-C).",
            &hairloop_plan::PlanningConfig::option_docs(),
        ),
        markdown_section(
            "`[trajectory]`",
            "2D strokes to 3D comb poses (paper §III-D).",
            &hairloop_trajectory::trajectory_options(),
        ),
        markdown_section(
            "`[safety]`",
            "Checks on every pose before any motion.",
            &hairloop_trajectory::safety_options(),
        ),
    ]
    .concat()
}

/// The generated reference of experiments/README.md, between its markers.
pub fn reference_markdown(registry: &crate::registry::Registry) -> String {
    format!(
        "## Pipeline settings\n\n{}## Stage implementations\n\n{}",
        settings_markdown(),
        registry.markdown()
    )
}
