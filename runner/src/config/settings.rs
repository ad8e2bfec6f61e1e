//! The pipeline libraries' sections, `[planning]`, `[trajectory]` and `[safety]`: kept as
//! tables while the file is read, then each parsed by its declared options, so that a problem in
//! one is reported together with every other problem of the file.

use super::{ExperimentFile, KeyPath};
use hairloop_api::{Options, StageError};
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
        let planning = section::<PlanningConfig>(&file.planning, "planning", &mut problems);
        let trajectory = section::<TrajectoryConfig>(&file.trajectory, "trajectory", &mut problems);
        let safety = section::<SafetyConfig>(&file.safety, "safety", &mut problems);
        match (planning, trajectory, safety) {
            (Some(planning), Some(trajectory), Some(safety)) => {
                // every stroke would be refused: say so before anything runs
                if trajectory.speed_m_s > safety.speed_cap() {
                    return Err(vec![(
                        KeyPath::root().key("trajectory"),
                        StageError::option(
                            "speed_m_s",
                            format!(
                                "{} m/s is above the [safety] cap {}: every stroke would be \
                                 refused",
                                trajectory.speed_m_s,
                                safety.speed_cap_rule()
                            ),
                        ),
                    )]);
                }
                Ok(Settings {
                    planning,
                    trajectory,
                    safety,
                })
            }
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

/// One section parsed by its declaration, or its problem recorded under its name.
fn section<O: Options>(
    table: &toml::Table,
    name: &str,
    problems: &mut Vec<(KeyPath, StageError)>,
) -> Option<O> {
    O::parse(table)
        .map_err(|e| problems.push((KeyPath::root().key(name), e)))
        .ok()
}
