//! Problems with an experiment file, placed at file:line:col and key path, and the checks
//! that find them (names, the closed loop, stage names and options).

use super::file::ExperimentFile;
use super::{locate, refine_key, KeyPath, Override, StageSpec};
use crate::registry::Registry;
use hairloop_api::{Options, Plugin, StageError, StageKind};
use std::fmt;
use std::path::{Path, PathBuf};
use toml_edit::ImDocument;

/// Where a problem is.
#[derive(Clone, Debug, PartialEq)]
pub enum Location {
    /// In the file: 1-based line and column.
    File { line: usize, col: usize },
    /// In an override: `--set` on the command line, or a sweep's setting
    /// ([`Override::source`]).
    Override(String),
    /// Nowhere more precise than the file.
    Unknown,
}

/// One thing wrong with an experiment file.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    pub file: PathBuf,
    pub location: Location,
    pub key: KeyPath,
    pub message: String,
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let file = self.file.display();
        match &self.location {
            Location::File { line, col } => write!(f, "{file}:{line}:{col}: ")?,
            Location::Override(o) => write!(f, "{file}: in {o}: ")?,
            Location::Unknown => write!(f, "{file}: ")?,
        }
        if !self.key.is_empty() {
            write!(f, "`{}`: ", self.key)?;
        }
        write!(f, "{}", self.message)
    }
}

/// Everything wrong with an experiment file.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub struct ConfigError {
    pub problems: Vec<Problem>,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, p) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{p}")?;
        }
        Ok(())
    }
}

/// Collects problems and places them.
pub(super) struct Checker<'a> {
    pub(super) path: &'a Path,
    pub(super) original: Option<(&'a str, &'a ImDocument<String>)>,
    pub(super) overrides: &'a [Override],
    pub(super) problems: Vec<Problem>,
}

impl Checker<'_> {
    pub(super) fn report(&mut self, key: KeyPath, message: String) {
        let overridden = self
            .overrides
            .iter()
            .rev()
            .find(|o| key.starts_with(&o.key) || (o.key.starts_with(&key) && !key.is_empty()));
        let location = match (overridden, self.original) {
            (Some(o), _) => Location::Override(o.source()),
            (None, Some((text, doc))) => match locate::locate(doc, &key) {
                Some(span) => {
                    let (line, col) = locate::line_col(text, span.start);
                    Location::File { line, col }
                }
                None => Location::Unknown,
            },
            (None, None) => Location::Unknown,
        };
        self.problems.push(Problem {
            file: self.path.to_path_buf(),
            location,
            key,
            message,
        });
    }

    pub(super) fn stage_error(&mut self, at: KeyPath, e: StageError) {
        match e {
            StageError::Options { key, message } => {
                let tail = KeyPath::parse(&key).unwrap_or_default();
                let key = refine_key(at.join(&tail), &message);
                self.report(key, message)
            }
            other => self.report(at, other.to_string()),
        }
    }

    pub(super) fn finish(&mut self) -> Result<(), ConfigError> {
        if self.problems.is_empty() {
            Ok(())
        } else {
            Err(ConfigError {
                problems: std::mem::take(&mut self.problems),
            })
        }
    }

    pub(super) fn into_error(self) -> ConfigError {
        ConfigError {
            problems: self.problems,
        }
    }

    /// `registry` plus the plugins of `[plugins] paths`; a library that cannot be loaded is
    /// a problem at its entry.
    pub(super) fn load_plugins(
        &mut self,
        f: &ExperimentFile,
        base_dir: &Path,
        registry: &Registry,
    ) -> Registry {
        let mut registry = registry.clone();
        let mut seen: Vec<std::path::PathBuf> = Vec::new();
        for (i, p) in f.plugins.paths.iter().enumerate() {
            let path = base_dir.join(p);
            // the same file listed twice (perhaps by two spellings) would otherwise be said
            // to clash with itself
            let file = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
            if let Some(first) = seen.iter().position(|s| *s == file) {
                self.report(
                    KeyPath::root().key("plugins").key("paths").index(i),
                    format!(
                        "{} is the library of `plugins.paths[{first}]` again: list it once",
                        path.display()
                    ),
                );
                continue;
            }
            seen.push(file);
            if let Err(message) = crate::dynamic::add_to(&mut registry, &path) {
                self.report(
                    KeyPath::root().key("plugins").key("paths").index(i),
                    message,
                );
            }
        }
        registry
    }

    pub(super) fn check_ranges(&mut self, f: &ExperimentFile) {
        // every declared range of the runner's own sections, all problems at once
        let mut section = |name: &str, problems: Vec<StageError>| {
            for e in problems {
                self.stage_error(KeyPath::root().key(name), e);
            }
        };
        section("experiment", f.experiment.problems());
        section("perception", f.perception.problems());
        section("output", f.output.problems());
        section("report", f.report.problems());
        section("plugins", f.plugins.problems());
        if f.methods.is_empty() {
            self.report(
                KeyPath::root(),
                "no `[[method]]`: name at least one method to run".into(),
            );
        }
        let named = [
            ("baseline", &f.report.baseline),
            ("method", &f.report.method),
        ];
        for (key, name) in named {
            let Some(name) = name else { continue };
            if !f.methods.iter().any(|m| &m.name == name) {
                let names: Vec<String> =
                    f.methods.iter().map(|m| format!("`{}`", m.name)).collect();
                self.report(
                    KeyPath::root().key("report").key(key),
                    format!(
                        "`{name}` is not a method of this experiment (methods: {})",
                        names.join(", ")
                    ),
                );
            }
        }
        if let (Some(m), Some(b)) = (&f.report.method, &f.report.baseline) {
            if m == b {
                self.report(
                    KeyPath::root().key("report").key("method"),
                    format!("`{m}` is also the baseline: a method compared with itself"),
                );
            }
        }
        // perfect orientation perception replaces every extractor: a method's own would be
        // ignored, and a comparison of extractors would measure seed noise
        let truth = f.perception.truth_orientation || f.perception.truth_directed;
        if truth && f.perception.truth_sign {
            self.report(
                KeyPath::root().key("perception").key("truth_sign"),
                "`perception.truth_orientation`/`truth_directed` give both maps the world's \
                 true orientation already: the truth's sign would change nothing"
                    .into(),
            );
        }
        for (i, m) in f.methods.iter().enumerate() {
            if truth && m.orientation.is_some() {
                self.report(
                    KeyPath::root().key("method").index(i).key("orientation"),
                    format!(
                        "method `{}` has its own orientation extractor, but \
                         `perception.truth_orientation`/`truth_directed` gives every method the \
                         world's true orientation instead: it would be ignored",
                        m.name
                    ),
                );
            }
        }
        let mut seen = std::collections::BTreeMap::new();
        for (i, m) in f.methods.iter().enumerate() {
            let key = KeyPath::root().key("method").index(i).key("name");
            if let Err(m) = hairloop_api::options::check_file_name(&m.name) {
                self.report(key.clone(), m);
            }
            if let Some(first) = seen.insert(m.name.clone(), i) {
                self.report(
                    key,
                    format!("method `{}` is already defined by method[{first}]", m.name),
                );
            }
        }
    }

    /// The arm must move the scene the world shows, or the experiment must say it measures
    /// an open loop: otherwise every method scores the same uncombed hair.
    fn check_loop(&mut self, f: &ExperimentFile, world: &Plugin, arm: &Plugin) {
        let (world_can, arm_can) = (
            world.capabilities_of(&f.world.options),
            arm.capabilities_of(&f.arm.options),
        );
        let closed = world_can.scene.is_some() && world_can.scene == arm_can.scene;
        let key = KeyPath::root().key("experiment").key("open_loop");
        match (closed, f.experiment.open_loop) {
            (false, false) => {
                let moves = arm_can
                    .scene
                    .as_deref()
                    .map_or("moves nothing".to_string(), |s| {
                        format!("moves the {s} scene")
                    });
                let shows = world_can
                    .scene
                    .as_deref()
                    .map_or("no scene an arm can move".to_string(), |s| {
                        format!("the {s} scene")
                    });
                self.report(
                    KeyPath::root().key("arm").key("kind"),
                    format!(
                        "arm `{}` {moves}, but world `{}` shows {shows}: the hair would never \
                         move and every method would score the same. Choose an arm that acts on \
                         the world (e.g. `sim` for world `sim`), or set `[experiment] open_loop \
                         = true` to measure perception on an open loop",
                        f.arm.kind, f.world.kind
                    ),
                );
            }
            (true, true) => self.report(
                key,
                format!(
                    "arm `{}` moves world `{}`'s hair: the loop is closed, remove `open_loop`",
                    f.arm.kind, f.world.kind
                ),
            ),
            _ => {}
        }
    }

    pub(super) fn check_stages(&mut self, f: &ExperimentFile, registry: &Registry) {
        let check = |this: &mut Self, kind: StageKind, spec: &StageSpec, at: KeyPath| match registry
            .find(kind, &spec.kind)
        {
            Ok(plugin) => {
                if let Err(e) = (plugin.validate)(&spec.options) {
                    this.stage_error(at, e);
                }
            }
            Err(message) => this.report(at.key("kind"), message),
        };
        let root = KeyPath::root;
        check(self, StageKind::World, &f.world, root().key("world"));
        check(
            self,
            StageKind::Segmenter,
            &f.segmenter,
            root().key("segmenter"),
        );
        check(self, StageKind::Aligner, &f.aligner, root().key("aligner"));
        check(
            self,
            StageKind::Orientation,
            &f.orientation,
            root().key("orientation"),
        );
        check(self, StageKind::Arm, &f.arm, root().key("arm"));
        if let (Ok(world), Ok(arm)) = (
            registry.find(StageKind::World, &f.world.kind),
            registry.find(StageKind::Arm, &f.arm.kind),
        ) {
            self.check_loop(f, world, arm);
        }
        for (i, m) in f.methods.iter().enumerate() {
            let at = root().key("method").index(i);
            check(
                self,
                StageKind::Selector,
                &m.selector,
                at.clone().key("selector"),
            );
            if let (Ok(world), Ok(selector)) = (
                registry.find(StageKind::World, &f.world.kind),
                registry.find(StageKind::Selector, &m.selector.kind),
            ) {
                if selector.capabilities.rehearsal && !world.capabilities.rehearsal {
                    self.report(
                        at.clone().key("selector"),
                        format!(
                            "selector `{}` scores candidates by rehearsing them on a copy of the \
                             world's true state, which world `{}` cannot do (only a simulator \
                             can: world `sim`)",
                            m.selector.kind, f.world.kind
                        ),
                    );
                }
                // what sees the true state must say so wherever methods are named
                if selector.capabilities.rehearsal && !m.name.contains("oracle") {
                    self.report(
                        at.clone().key("name"),
                        format!(
                            "method `{}` uses selector `{}`, which sees the simulator's true \
                             state: name it so every table and plot says so (a name containing \
                             `oracle`)",
                            m.name, m.selector.kind
                        ),
                    );
                }
            }
            for (kind, spec, name) in [
                (StageKind::Segmenter, &m.segmenter, "segmenter"),
                (StageKind::Aligner, &m.aligner, "aligner"),
                (StageKind::Orientation, &m.orientation, "orientation"),
            ] {
                if let Some(spec) = spec {
                    check(self, kind, spec, at.clone().key(name));
                }
            }
        }
    }
}
