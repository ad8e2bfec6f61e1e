//! The experiment file's shape: the runner's own sections (declared once with their defaults,
//! ranges and docs), the stage choices, and the methods.

use super::KeyPath;
use hairloop_api::options::{check_file_name, within, Accepts};
use hairloop_api::{OptionDoc, StageKind};
use hairloop_perceive::PerceptionConfig;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A stage choice: `kind` names the implementation, the rest of the table is its options.
/// Written either as a table (`[orientation] kind = "gabor" ...`) or a bare name (`"gabor"`).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StageSpec {
    pub kind: String,
    #[serde(flatten)]
    pub options: toml::Table,
}

impl StageSpec {
    pub fn named(kind: &str) -> Self {
        StageSpec {
            kind: kind.to_string(),
            options: toml::Table::new(),
        }
    }
}

impl<'de> Deserialize<'de> for StageSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match toml::Value::deserialize(d)? {
            toml::Value::String(kind) => Ok(StageSpec::named(&kind)),
            toml::Value::Table(mut options) => match options.remove("kind") {
                Some(toml::Value::String(kind)) => Ok(StageSpec { kind, options }),
                Some(other) => Err(D::Error::custom(format!(
                    "`kind` must be a string naming the implementation, not {}",
                    other.type_str()
                ))),
                None => Err(D::Error::custom(
                    "missing `kind` (the implementation's name)",
                )),
            },
            other => Err(D::Error::custom(format!(
                "expected an implementation name or a table with `kind`, found {}",
                other.type_str()
            ))),
        }
    }
}

/// Upper bounds of the counts in `[experiment]`: beyond them a run cannot work on any machine
/// this runs on (threads), or would take years and fill the disk (trials, iterations).
pub const MAX_THREADS: usize = 256;
pub const MAX_TRIALS: u32 = 100_000;
pub const MAX_ITERATIONS: u32 = 10_000;

/// A name the run's folders are named by: required, one safe path component.
const REQUIRED_NAME: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some("") => Err("is required: it names the run's folder".into()),
        Some(name) => check_file_name(name),
        None => Ok(()),
    },
    describe: "required; letters, digits, `-`, `_`, `.`, at most 100 characters",
};

hairloop_api::options! {
    /// `[experiment]`.
    pub struct ExperimentSection {
        /// names the run folder `reports/<name>/<timestamp>/`
        name: String = String::new(), REQUIRED_NAME;
        /// free text, kept in the run's config
        description: String = String::new();
        /// trials per method
        trials: u32 = 10, within(1.0, MAX_TRIALS as f64);
        /// closed-loop iterations per trial; the loop also measures the final state after the last
        iterations: u32 = 15, within(1.0, MAX_ITERATIONS as f64);
        /// experiment seed; every (method, trial) seed derives from it, the method name and the trial index; the world of trial k derives from it and k only, so all methods start trial k from the same hair
        seed: u64 = 1;
        /// trials run at once; 0 = one per core; never more than there are trials to run; results do not depend on it. A stage that owns one device (arm `mycobot`: one serial port) runs its trials one at a time whatever this says
        threads: usize = 0, within(0.0, MAX_THREADS as f64);
        /// run although the arm does not move the scene the world shows (e.g. arm `dry-run` or `mycobot` on world `sim`): every method then sees the same uncombed hair. Without it such a pairing is refused; with it the report and the terminal summary say first that nothing was combed
        open_loop: bool = false;
        /// where relative paths in the file resolve (`[plugins] paths`, models, cascades); default: the file's folder. A run writes it into its `config.toml` as an absolute path, so `hairloop run RUN_DIR/config.toml` works from any folder
        base_dir: Option<PathBuf> = None;
    }
}

hairloop_api::options! {
    /// `[output]`.
    pub struct OutputConfig {
        /// parent of run folders (`--out` overrides), relative to the working directory
        dir: PathBuf = PathBuf::from("reports");
        /// per iteration: current image, aligned target, difference heat-map, plan overlay, in `trials/<method>/<trial>/`
        save_images: bool = false;
    }
}

hairloop_api::options! {
    /// `[report]`: how the run's comparison report is made.
    pub struct ReportConfig {
        /// the method every other is compared with (reduction in %, bootstrap 95 % CI of the difference of mean final scores, two-sided Mann–Whitney U p-value); default: the last method
        baseline: Option<String> = None;
        /// the method compared with every other, each as its baseline (e.g. a planner against every baseline); with `baseline` set too, only that pair; default: every method against `baseline`
        method: Option<String> = None;
        /// Fig. 5 panels: trial 0 of every method, initial and final state, compared with every target the world can show (`sim`: its `target`, then `compare`), in `trials/<method>/000/panels/`
        panels: bool = true;
        /// bootstrap resamples, seeded from the experiment seed and the two method names
        bootstrap: u32 = 10_000, within(0.0, 1_000_000.0);
        /// iterations to reach: each trial's first iteration whose difference is at most this fraction of its initial difference (a trial that never gets there counts one past its last iteration), compared between methods beside the final difference — how fast, not only how close
        reach: f64 = 0.5, within(0.01, 0.99);
    }
}

impl ReportConfig {
    /// The (method, baseline) pairs the comparison table holds, in the order of `methods`.
    pub fn pairs(&self, methods: &[String]) -> Vec<(String, String)> {
        let others =
            |m: &String| -> Vec<String> { methods.iter().filter(|o| *o != m).cloned().collect() };
        match (&self.method, &self.baseline) {
            (Some(m), Some(b)) => vec![(m.clone(), b.clone())],
            (Some(m), None) => others(m).into_iter().map(|b| (m.clone(), b)).collect(),
            (None, b) => match b.as_ref().or(methods.last()) {
                Some(b) => others(b).into_iter().map(|m| (m, b.clone())).collect(),
                None => Vec::new(),
            },
        }
    }
}

hairloop_api::options! {
    /// `[plugins]`: shared libraries whose plugins this experiment may name (PLUGINS.md).
    pub struct PluginsConfig {
        /// shared libraries (relative to `base_dir`) whose orientation, selector and arm plugins the file may name; see PLUGINS.md and `hairloop list --plugin PATH`
        paths: Vec<PathBuf> = Vec::new();
    }
}

/// One `[[method]]`: a strand selector, optionally with its own perception stages.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MethodConfig {
    pub name: String,
    pub selector: StageSpec,
    #[serde(default)]
    pub segmenter: Option<StageSpec>,
    #[serde(default)]
    pub aligner: Option<StageSpec>,
    #[serde(default)]
    pub orientation: Option<StageSpec>,
}

impl MethodConfig {
    /// The keys of a `[[method]]`.
    pub fn docs() -> Vec<OptionDoc> {
        vec![
            OptionDoc::new(
                "name",
                "(required)",
                "unique; names the method in tables and plots, and its trial folders (letters, \
                 digits, `-`, `_`, `.`)",
            ),
            OptionDoc::new(
                "selector",
                "(required)",
                "strand selector stage: `\"root-centric\"`, `\"random\"`, or a table with `kind`",
            ),
            OptionDoc::new(
                "segmenter",
                "the experiment's",
                "per-method override of that stage, whole: a name or a table with `kind` and its \
                 options, none taken from the experiment's section (to compare perception \
                 choices too)",
            ),
            OptionDoc::new("aligner", "the experiment's", "as `segmenter`"),
            OptionDoc::new("orientation", "the experiment's", "as `segmenter`"),
        ]
    }
}

/// The whole file, as written (pipeline sections still raw tables; see [`Experiment`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentFile {
    pub experiment: ExperimentSection,
    #[serde(default = "defaults::world")]
    pub world: StageSpec,
    #[serde(default = "defaults::segmenter")]
    pub segmenter: StageSpec,
    #[serde(default = "defaults::aligner")]
    pub aligner: StageSpec,
    #[serde(default = "defaults::orientation")]
    pub orientation: StageSpec,
    #[serde(default = "defaults::arm")]
    pub arm: StageSpec,
    #[serde(default)]
    pub perception: PerceptionConfig,
    #[serde(default)]
    pub planning: toml::Table,
    #[serde(default)]
    pub trajectory: toml::Table,
    #[serde(default)]
    pub safety: toml::Table,
    #[serde(default)]
    pub output: OutputConfig,
    #[serde(default)]
    pub report: ReportConfig,
    #[serde(default)]
    pub plugins: PluginsConfig,
    #[serde(rename = "method")]
    pub methods: Vec<MethodConfig>,
}

/// The default implementation of each of the experiment's stage sections.
pub(super) mod defaults {
    use super::StageSpec;
    pub fn world() -> StageSpec {
        StageSpec::named("sim")
    }
    pub fn segmenter() -> StageSpec {
        StageSpec::named("sim")
    }
    pub fn aligner() -> StageSpec {
        StageSpec::named("landmarks")
    }
    pub fn orientation() -> StageSpec {
        StageSpec::named("gabor")
    }
    pub fn arm() -> StageSpec {
        StageSpec::named("sim")
    }
}

/// The stage choices of one method.
#[derive(Clone, Copy, Debug)]
pub struct MethodStages<'a> {
    pub world: &'a StageSpec,
    pub segmenter: &'a StageSpec,
    pub aligner: &'a StageSpec,
    pub orientation: &'a StageSpec,
    pub selector: &'a StageSpec,
    pub arm: &'a StageSpec,
}

impl<'a> MethodStages<'a> {
    pub fn get(&self, kind: StageKind) -> &'a StageSpec {
        match kind {
            StageKind::World => self.world,
            StageKind::Segmenter => self.segmenter,
            StageKind::Aligner => self.aligner,
            StageKind::Orientation => self.orientation,
            StageKind::Selector => self.selector,
            StageKind::Arm => self.arm,
        }
    }
}

impl ExperimentFile {
    /// The stages a method runs with: its own overrides, else the experiment's.
    pub fn stages_for<'a>(&'a self, method: &'a MethodConfig) -> MethodStages<'a> {
        MethodStages {
            world: &self.world,
            segmenter: method.segmenter.as_ref().unwrap_or(&self.segmenter),
            aligner: method.aligner.as_ref().unwrap_or(&self.aligner),
            orientation: method.orientation.as_ref().unwrap_or(&self.orientation),
            selector: &method.selector,
            arm: &self.arm,
        }
    }

    /// The key path of a method's stage: its own override, else the experiment's section.
    pub fn stage_key(&self, method: usize, kind: StageKind) -> KeyPath {
        let m = &self.methods[method];
        let own = match kind {
            StageKind::Selector => true,
            StageKind::Segmenter => m.segmenter.is_some(),
            StageKind::Aligner => m.aligner.is_some(),
            StageKind::Orientation => m.orientation.is_some(),
            StageKind::World | StageKind::Arm => false,
        };
        if own {
            KeyPath::root().key("method").index(method).key(kind.name())
        } else {
            KeyPath::root().key(kind.name())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_comparison_pairs_follow_method_and_baseline() {
        let methods: Vec<String> = ["root-centric", "random", "random-at-root"]
            .map(String::from)
            .to_vec();
        let pairs = |method: Option<&str>, baseline: Option<&str>| {
            let report = ReportConfig {
                method: method.map(String::from),
                baseline: baseline.map(String::from),
                ..ReportConfig::default()
            };
            report
                .pairs(&methods)
                .into_iter()
                .map(|(m, b)| format!("{m}/{b}"))
                .collect::<Vec<_>>()
        };
        // default: every method against the last
        assert_eq!(
            pairs(None, None),
            ["root-centric/random-at-root", "random/random-at-root"]
        );
        assert_eq!(
            pairs(None, Some("random")),
            ["root-centric/random", "random-at-root/random"]
        );
        // one method against every other
        assert_eq!(
            pairs(Some("root-centric"), None),
            ["root-centric/random", "root-centric/random-at-root"]
        );
        assert_eq!(
            pairs(Some("random"), Some("root-centric")),
            ["random/root-centric"]
        );
    }
}
