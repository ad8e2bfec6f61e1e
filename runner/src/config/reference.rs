//! The reference of experiments/README.md (`hairloop list --markdown`): every section and every
//! stage implementation with its options, generated from their declarations.

use super::file::{ExperimentSection, MethodConfig, OutputConfig, PluginsConfig, ReportConfig};
use crate::registry::{markdown_section, Registry};
use hairloop_api::Options;
use hairloop_perceive::PerceptionConfig;
use hairloop_plan::PlanningConfig;
use hairloop_trajectory::{SafetyConfig, TrajectoryConfig};

/// The runner's sections and the pipeline libraries', in the order of an experiment file.
pub fn sections_markdown() -> String {
    [
        markdown_section("`[experiment]`", "Required.", &ExperimentSection::docs()),
        markdown_section(
            "`[perception]`",
            "Alignment, erosion, orientation maps and the score (paper §III-B; the rules: \
             docs/design.md §2).",
            &PerceptionConfig::docs(),
        ),
        markdown_section(
            "`[planning]`",
            "Significant regions, strand tracing, strokes (paper §III-C).",
            &PlanningConfig::docs(),
        ),
        markdown_section(
            "`[trajectory]`",
            "2D strokes to 3D comb poses (paper §III-D).",
            &TrajectoryConfig::docs(),
        ),
        markdown_section(
            "`[safety]`",
            "Checks on every pose before any motion.",
            &SafetyConfig::docs(),
        ),
        markdown_section("`[output]`", "", &OutputConfig::docs()),
        markdown_section(
            "`[report]`",
            "Every finished run writes `report.html` (self-contained) and `report.md` with \
             `plots/` into its folder; `hairloop report DIR [DIR ...]` writes them again, or \
             compares several runs.",
            &ReportConfig::docs(),
        ),
        markdown_section("`[plugins]`", "", &PluginsConfig::docs()),
        markdown_section(
            "`[[method]]`",
            "One or more; each is compared with the others.",
            &MethodConfig::docs(),
        ),
    ]
    .concat()
}

/// The generated reference of experiments/README.md, between its markers.
pub fn reference_markdown(registry: &Registry) -> String {
    format!(
        "## Sections\n\n{}## Stage implementations\n\n{}",
        sections_markdown(),
        registry.markdown()
    )
}
