//! Experiment files: strict TOML, `--set` overrides, range checks and plugin-name checks, with
//! errors that name the file, line, column and key path.
//!
//! Loading goes: parse (toml_edit, keeping spans) → apply overrides → deserialize the runner's
//! own sections strictly → check ranges → check stage names against the registry → let each
//! stage and pipeline library validate its own table. Every problem found is reported, not
//! just the first, so a sweep fails early and completely.

mod locate;
mod path;

pub use path::{KeyPath, Seg};

use crate::pipeline::Settings;
use crate::registry::Registry;
use hairloop_api::{MismatchRule, Plugin, StageError, StageKind};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};
use toml_edit::{DocumentMut, ImDocument};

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

/// `[experiment]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentSection {
    /// Names the run's folder: letters, digits, `-`, `_`, `.`.
    pub name: String,
    #[serde(default = "defaults::trials")]
    pub trials: u32,
    #[serde(default = "defaults::iterations")]
    pub iterations: u32,
    #[serde(default = "defaults::seed")]
    pub seed: u64,
    /// Trials run at once; 0 = one per core.
    #[serde(default)]
    pub threads: usize,
    #[serde(default)]
    pub description: String,
    /// Run although the arm does not move the scene the world shows (e.g. arm `dry-run` on
    /// world `sim`): every method then sees the same, uncombed hair, and the report says so.
    #[serde(default)]
    pub open_loop: bool,
    /// The folder relative paths in this file resolve from (plugin libraries, models,
    /// cascades). Written into a run's `config.toml` as an absolute path, so that file re-runs
    /// the experiment from any working directory; default: the experiment file's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_dir: Option<PathBuf>,
}

/// Upper bounds of the counts in `[experiment]`: beyond them a run cannot work on any machine
/// this runs on (threads), or would take years and fill the disk (trials, iterations).
pub const MAX_THREADS: usize = 256;
pub const MAX_TRIALS: u32 = 100_000;
pub const MAX_ITERATIONS: u32 = 10_000;

/// `[perception]`: the runner's own perception steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Side of the square erosion element (paper eq. 2); odd; 1 = no erosion.
    #[serde(default = "defaults::erosion")]
    pub erosion: u32,
    /// Scoring of current-hair pixels where the aligned target has none. (Pixels where the
    /// target has hair but the erosion removed it are not scored at all.)
    #[serde(default)]
    pub mismatch: MismatchRule,
    /// Both orientation maps from the world's ground truth (undirected) instead of the
    /// orientation extractor: perfect orientation perception, to tell the planner's share of
    /// a result from the extractor's. Masks and alignment stay as perceived. Worlds without
    /// ground truth refuse it.
    #[serde(default)]
    pub truth_orientation: bool,
    /// Fewest pixels, as a fraction of the image, the score may be the mean over: an image
    /// too small for the erosion, or one where no hair was found, is an error, never a
    /// difference of 0.
    #[serde(default = "defaults::min_scored_fraction")]
    pub min_scored_fraction: f64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            erosion: defaults::erosion(),
            mismatch: MismatchRule::default(),
            truth_orientation: false,
            min_scored_fraction: defaults::min_scored_fraction(),
        }
    }
}

/// `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputConfig {
    /// Where run folders go (relative to the working directory).
    #[serde(default = "defaults::output_dir")]
    pub dir: PathBuf,
    /// Write per-iteration pictures (current, aligned target, difference, plan overlay).
    #[serde(default)]
    pub save_images: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            dir: defaults::output_dir(),
            save_images: false,
        }
    }
}

/// `[report]`: how the run's comparison report is made.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportConfig {
    /// The method the others are compared with (reduction, confidence interval, p-value);
    /// default: the last method listed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub baseline: Option<String>,
    /// Fig. 5-style panels: trial 0 of every method, initial and final state, each compared
    /// with every target the world can show.
    #[serde(default = "defaults::yes")]
    pub panels: bool,
    /// Bootstrap resamples for the confidence interval of the difference of means.
    #[serde(default = "defaults::bootstrap")]
    pub bootstrap: u32,
}

impl Default for ReportConfig {
    fn default() -> Self {
        ReportConfig {
            baseline: None,
            panels: true,
            bootstrap: defaults::bootstrap(),
        }
    }
}

impl ReportConfig {
    /// The baseline's name (the last method unless one is named).
    pub fn baseline_of<'a>(&'a self, methods: &'a [String]) -> Option<&'a str> {
        self.baseline
            .as_deref()
            .or(methods.last().map(String::as_str))
    }
}

/// `[plugins]`: shared libraries whose plugins this experiment may name (PLUGINS.md).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PluginsConfig {
    /// Library files, relative to the experiment file's folder.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub paths: Vec<PathBuf>,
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

mod defaults {
    use super::StageSpec;
    use std::path::PathBuf;
    pub fn trials() -> u32 {
        10
    }
    pub fn iterations() -> u32 {
        15
    }
    pub fn seed() -> u64 {
        1
    }
    pub fn erosion() -> u32 {
        15
    }
    pub fn min_scored_fraction() -> f64 {
        0.01
    }
    pub fn yes() -> bool {
        true
    }
    pub fn bootstrap() -> u32 {
        10_000
    }
    pub fn output_dir() -> PathBuf {
        PathBuf::from("reports")
    }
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

/// A validated experiment, ready to run.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub file: ExperimentFile,
    /// The pipeline libraries' sections (`[planning]`, `[trajectory]`, `[safety]`), parsed.
    pub settings: Settings,
    /// The experiment file's folder: relative paths in stage options resolve here.
    pub base_dir: PathBuf,
    /// The file after overrides, exactly as it will be saved in the run folder.
    pub effective_toml: String,
    /// The registry the stages were checked against and are built from: the one given to
    /// [`load`] plus the plugins of `[plugins] paths`.
    pub registry: Registry,
    /// Where the file came from, to place problems found after loading (see [`Experiment::problems`]).
    source: Source,
}

/// The experiment file as read, and the overrides applied to it.
#[derive(Clone, Debug)]
struct Source {
    path: PathBuf,
    text: String,
    overrides: Vec<Override>,
}

impl Experiment {
    /// Problems found after loading (e.g. while building the stages), each placed in the file
    /// or the override it comes from, as [`load`] places its own.
    pub fn problems(&self, found: Vec<(KeyPath, StageError)>) -> ConfigError {
        let original: ImDocument<String> = match self.source.text.clone().parse() {
            Ok(doc) => doc,
            Err(_) => unreachable!("the text parsed when it was loaded"),
        };
        let mut checker = Checker {
            path: &self.source.path,
            original: Some((&self.source.text, &original)),
            overrides: &self.source.overrides,
            problems: Vec::new(),
        };
        for (at, e) in found {
            checker.stage_error(at, e);
        }
        checker.into_error()
    }

    /// The key path of a method's stage: its own override, else the experiment's section.
    pub fn stage_key(&self, method: usize, kind: StageKind) -> KeyPath {
        let m = &self.file.methods[method];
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

    /// The stages a method runs with: its own overrides, else the experiment's.
    pub fn stages_for<'a>(&'a self, method: &'a MethodConfig) -> MethodStages<'a> {
        let f = &self.file;
        MethodStages {
            world: &f.world,
            segmenter: method.segmenter.as_ref().unwrap_or(&f.segmenter),
            aligner: method.aligner.as_ref().unwrap_or(&f.aligner),
            orientation: method.orientation.as_ref().unwrap_or(&f.orientation),
            selector: &method.selector,
            arm: &f.arm,
        }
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

/// Where a problem is.
#[derive(Clone, Debug, PartialEq)]
pub enum Location {
    /// In the file: 1-based line and column.
    File { line: usize, col: usize },
    /// In a `--set` override given on the command line.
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
            Location::Override(o) => write!(f, "{file}: in `--set {o}`: ")?,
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

/// One `--set key.path=value`.
#[derive(Clone, Debug)]
pub struct Override {
    pub text: String,
    pub key: KeyPath,
    pub value: toml_edit::Value,
}

impl Override {
    /// Parses `key.path=value`; the value is TOML (`3`, `true`, `"x"`, `[1, 2]`), and anything
    /// that is not valid TOML is taken as a string (`--set world.target=part-7-3`).
    pub fn parse(text: &str) -> Result<Override, String> {
        let (key, value) = text
            .split_once('=')
            .ok_or_else(|| format!("`--set {text}`: expected KEY.PATH=VALUE"))?;
        let key = KeyPath::parse(key.trim()).map_err(|e| format!("`--set {text}`: {e}"))?;
        if key.is_empty() {
            return Err(format!("`--set {text}`: empty key"));
        }
        let raw = value.trim();
        let value = raw
            .parse::<toml_edit::Value>()
            .unwrap_or_else(|_| toml_edit::Value::from(raw));
        Ok(Override {
            text: text.to_string(),
            key,
            value,
        })
    }

    /// The value as a `toml::Value` (for stage option tables built outside a file).
    pub fn toml_value(&self) -> Result<toml::Value, String> {
        toml::from_str::<toml::Table>(&format!("v = {}", self.value))
            .map_err(|e| format!("`--set {}`: {e}", self.text))?
            .remove("v")
            .ok_or_else(|| format!("`--set {}`: no value", self.text))
    }
}

/// Loads, overrides and validates an experiment file.
pub fn load(
    path: &Path,
    overrides: &[Override],
    registry: &Registry,
) -> Result<Experiment, ConfigError> {
    let fail = |key: KeyPath, location: Location, message: String| ConfigError {
        problems: vec![Problem {
            file: path.to_path_buf(),
            location,
            key,
            message,
        }],
    };
    let text = std::fs::read_to_string(path).map_err(|e| {
        fail(
            KeyPath::root(),
            Location::Unknown,
            format!("cannot read the experiment file: {e}"),
        )
    })?;
    load_str(path, &text, overrides, registry)
}

/// [`load`] on text already read (`path` is used for messages and relative paths).
pub fn load_str(
    path: &Path,
    text: &str,
    overrides: &[Override],
    registry: &Registry,
) -> Result<Experiment, ConfigError> {
    let mut checker = Checker {
        path,
        original: None,
        overrides,
        problems: Vec::new(),
    };
    let original: ImDocument<String> = match text.to_string().parse() {
        Ok(doc) => doc,
        Err(e) => {
            let e: toml_edit::TomlError = e;
            let location = e.span().map_or(Location::Unknown, |s| {
                let (line, col) = locate::line_col(text, s.start);
                Location::File { line, col }
            });
            return Err(ConfigError {
                problems: vec![Problem {
                    file: path.to_path_buf(),
                    location,
                    key: KeyPath::root(),
                    message: format!("invalid TOML: {}", e.message()),
                }],
            });
        }
    };
    checker.original = Some((text, &original));

    let mut doc: DocumentMut = text.parse().expect("parsed once already");
    for o in overrides {
        if let Err(message) = apply_override(&mut doc, o) {
            checker.report(o.key.clone(), message);
        }
    }
    checker.finish()?;
    // `quickstart.toml` has the parent "": the working directory
    let file_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    record_base_dir(&mut doc, &file_dir);
    let effective_toml = doc.to_string();
    let mut value: toml::Value = match toml::from_str(&effective_toml) {
        Ok(v) => v,
        Err(e) => {
            checker.report(KeyPath::root(), format!("after overrides: {}", e.message()));
            return Err(checker.into_error());
        }
    };
    default_stage_kinds(&mut value);
    let file: ExperimentFile = match serde_path_to_error::deserialize(value) {
        Ok(f) => f,
        Err(e) => {
            let key = KeyPath::parse(&e.path().to_string()).unwrap_or_default();
            let message = e.into_inner().message().trim().to_string();
            checker.report(refine_key(key, &message), message);
            return Err(checker.into_error());
        }
    };
    let base_dir = match &file.experiment.base_dir {
        Some(d) => file_dir.join(d),
        None => file_dir,
    };
    let registry = checker.load_plugins(&file, &base_dir, registry);
    checker.check_ranges(&file);
    checker.check_stages(&file, &registry);
    let settings = Settings::parse(&file).map_err(|errors| {
        for (at, e) in errors {
            checker.stage_error(at, e);
        }
    });
    checker.finish()?;
    let settings = settings.expect("problems were reported above");
    Ok(Experiment {
        file,
        settings,
        base_dir,
        effective_toml,
        registry,
        source: Source {
            path: path.to_path_buf(),
            text: text.to_string(),
            overrides: overrides.to_vec(),
        },
    })
}

/// Writes `[experiment] base_dir` as an absolute path when the file has none (or a relative
/// one), so the effective configuration names the folder its relative paths resolve from.
fn record_base_dir(doc: &mut DocumentMut, file_dir: &Path) {
    let Some(section) = doc
        .get_mut("experiment")
        .and_then(|i| i.as_table_like_mut())
    else {
        return; // reported as missing when deserialized
    };
    let given = section
        .get("base_dir")
        .and_then(|i| i.as_str())
        .map(PathBuf::from);
    if matches!(&given, Some(g) if g.is_absolute()) {
        return;
    }
    let dir = file_dir.join(given.unwrap_or_default());
    let Ok(absolute) = std::path::absolute(&dir) else {
        return;
    };
    let absolute = std::fs::canonicalize(&absolute).unwrap_or(absolute);
    if let Some(text) = absolute.to_str() {
        section.insert("base_dir", toml_edit::value(text));
    }
}

/// The stage sections of the experiment (not of a method) default their `kind`: a table
/// without one (`[world] target = ...`, or made by `--set world.target=...`) names the
/// default implementation.
fn default_stage_kinds(value: &mut toml::Value) {
    let Some(top) = value.as_table_mut() else {
        return;
    };
    for (section, kind) in [
        ("world", defaults::world()),
        ("segmenter", defaults::segmenter()),
        ("aligner", defaults::aligner()),
        ("orientation", defaults::orientation()),
        ("arm", defaults::arm()),
    ] {
        if let Some(toml::Value::Table(t)) = top.get_mut(section) {
            t.entry("kind").or_insert(toml::Value::String(kind.kind));
        }
    }
}

/// serde reports an unknown or missing field at its parent's path, naming the field in the
/// message: point at the field itself.
fn refine_key(key: KeyPath, message: &str) -> KeyPath {
    match quoted_after(message, "unknown field `")
        .or_else(|| quoted_after(message, "missing field `"))
    {
        Some(field) if key.0.last() != Some(&Seg::Key(field.clone())) => key.key(&field),
        _ => key,
    }
}

/// The name in `prefix` … "`" of a serde message.
fn quoted_after(message: &str, prefix: &str) -> Option<String> {
    let start = message.find(prefix)? + prefix.len();
    let end = message[start..].find('`')?;
    Some(message[start..start + end].to_string())
}

fn apply_override(doc: &mut DocumentMut, o: &Override) -> Result<(), String> {
    set_in(doc.as_table_mut(), &o.key.0, &o.value, KeyPath::root())
}

fn set_in(
    table: &mut dyn toml_edit::TableLike,
    path: &[Seg],
    value: &toml_edit::Value,
    walked: KeyPath,
) -> Result<(), String> {
    let (Seg::Key(k), rest) = (&path[0], &path[1..]) else {
        return Err(format!(
            "`{walked}` is a table: index it by key, not by number"
        ));
    };
    let here = walked.key(k);
    match rest.first() {
        None => {
            table.insert(k, toml_edit::Item::Value(value.clone()));
            Ok(())
        }
        Some(Seg::Index(i)) => {
            let tables = table
                .get_mut(k)
                .and_then(|it| it.as_array_of_tables_mut())
                .ok_or_else(|| format!("`{here}` is not an array of tables (`[[{here}]]`)"))?;
            let n = tables.len();
            let entry = tables
                .get_mut(*i)
                .ok_or_else(|| format!("`{here}` has {n} entries; index {i} is out of range"))?;
            if rest.len() == 1 {
                return Err("an override must end in a key, not an index".to_string());
            }
            set_in(entry, &rest[1..], value, here.index(*i))
        }
        Some(Seg::Key(_)) => {
            if table.get(k).is_none() {
                let mut t = toml_edit::Table::new();
                t.set_implicit(true);
                table.insert(k, toml_edit::Item::Table(t));
            }
            // a stage written as a bare name (`selector = "root-centric"`) takes options
            // once it is a table with that `kind`
            let bare_stage = StageKind::ALL.iter().any(|s| s.name() == k);
            if let Some(name) = table
                .get(k)
                .and_then(|it| it.as_str())
                .filter(|_| bare_stage)
            {
                let mut t = toml_edit::InlineTable::new();
                t.insert("kind", name.into());
                table.insert(k, toml_edit::value(t));
            }
            let inner = table
                .get_mut(k)
                .and_then(|it| it.as_table_like_mut())
                .ok_or_else(|| format!("`{here}` is a value, not a table"))?;
            set_in(inner, rest, value, here)
        }
    }
}

/// Collects problems and places them.
struct Checker<'a> {
    path: &'a Path,
    original: Option<(&'a str, &'a ImDocument<String>)>,
    overrides: &'a [Override],
    problems: Vec<Problem>,
}

impl Checker<'_> {
    fn report(&mut self, key: KeyPath, message: String) {
        let overridden = self
            .overrides
            .iter()
            .rev()
            .find(|o| key.starts_with(&o.key) || (o.key.starts_with(&key) && !key.is_empty()));
        let location = match (overridden, self.original) {
            (Some(o), _) => Location::Override(o.text.clone()),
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

    fn stage_error(&mut self, at: KeyPath, e: StageError) {
        match e {
            StageError::Options { key, message } => {
                let tail = KeyPath::parse(&key).unwrap_or_default();
                let key = refine_key(at.join(&tail), &message);
                self.report(key, message)
            }
            other => self.report(at, other.to_string()),
        }
    }

    fn finish(&mut self) -> Result<(), ConfigError> {
        if self.problems.is_empty() {
            Ok(())
        } else {
            Err(ConfigError {
                problems: std::mem::take(&mut self.problems),
            })
        }
    }

    fn into_error(self) -> ConfigError {
        ConfigError {
            problems: self.problems,
        }
    }

    /// `registry` plus the plugins of `[plugins] paths`; a library that cannot be loaded is
    /// a problem at its entry.
    fn load_plugins(
        &mut self,
        f: &ExperimentFile,
        base_dir: &Path,
        registry: &Registry,
    ) -> Registry {
        let mut registry = registry.clone();
        for (i, p) in f.plugins.paths.iter().enumerate() {
            if let Err(message) = crate::dynamic::add_to(&mut registry, &base_dir.join(p)) {
                self.report(
                    KeyPath::root().key("plugins").key("paths").index(i),
                    message,
                );
            }
        }
        registry
    }

    fn check_ranges(&mut self, f: &ExperimentFile) {
        let e = &f.experiment;
        let at = || KeyPath::root().key("experiment");
        if let Err(m) = crate::record::folder::check_name(&e.name) {
            self.report(at().key("name"), m);
        }
        if !(1..=MAX_TRIALS).contains(&e.trials) {
            self.report(
                at().key("trials"),
                format!("must be within [1, {MAX_TRIALS}] (got {})", e.trials),
            );
        }
        if !(1..=MAX_ITERATIONS).contains(&e.iterations) {
            self.report(
                at().key("iterations"),
                format!(
                    "must be within [1, {MAX_ITERATIONS}] (got {})",
                    e.iterations
                ),
            );
        }
        if e.threads > MAX_THREADS {
            self.report(
                at().key("threads"),
                format!(
                    "must be within [0, {MAX_THREADS}] (got {}; 0 = one per core)",
                    e.threads
                ),
            );
        }
        let fraction = f.perception.min_scored_fraction;
        if !(0.0..=1.0).contains(&fraction) {
            self.report(
                KeyPath::root().key("perception").key("min_scored_fraction"),
                format!("must be within [0, 1] (got {fraction})"),
            );
        }
        let erosion = f.perception.erosion;
        if erosion == 0 || erosion.is_multiple_of(2) || erosion > 255 {
            self.report(
                KeyPath::root().key("perception").key("erosion"),
                format!("must be an odd size between 1 and 255 (got {erosion})"),
            );
        }
        if f.methods.is_empty() {
            self.report(
                KeyPath::root(),
                "no `[[method]]`: name at least one method to run".into(),
            );
        }
        if let Some(b) = &f.report.baseline {
            if !f.methods.iter().any(|m| &m.name == b) {
                let names: Vec<String> =
                    f.methods.iter().map(|m| format!("`{}`", m.name)).collect();
                self.report(
                    KeyPath::root().key("report").key("baseline"),
                    format!(
                        "`{b}` is not a method of this experiment (methods: {})",
                        names.join(", ")
                    ),
                );
            }
        }
        if f.report.bootstrap > 1_000_000 {
            self.report(
                KeyPath::root().key("report").key("bootstrap"),
                format!("at most 1000000 resamples (got {})", f.report.bootstrap),
            );
        }
        let mut seen = std::collections::BTreeMap::new();
        for (i, m) in f.methods.iter().enumerate() {
            let key = KeyPath::root().key("method").index(i).key("name");
            if let Err(m) = crate::record::folder::check_name(&m.name) {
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
        let closed = world.capabilities.scene.is_some()
            && world.capabilities.scene == arm.capabilities.scene;
        let key = KeyPath::root().key("experiment").key("open_loop");
        match (closed, f.experiment.open_loop) {
            (false, false) => {
                let moves = arm
                    .capabilities
                    .scene
                    .as_deref()
                    .map_or("moves nothing".to_string(), |s| {
                        format!("moves the {s} scene")
                    });
                let shows = world
                    .capabilities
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

    fn check_stages(&mut self, f: &ExperimentFile, registry: &Registry) {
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
