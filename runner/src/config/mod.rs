//! Experiment files: strict TOML, `--set` overrides, range and name checks and plugin-name
//! checks, with errors that name the file, line, column and key path.
//!
//! Loading goes: parse (toml_edit, keeping spans) → merge the `include`d fragments
//! (`include.rs`) → apply overrides (`overrides.rs`) →
//! deserialize the runner's own sections strictly (`file.rs`) → check every declared range and
//! the rules between sections (`check.rs`) → check stage names against the registry → let each
//! stage and pipeline library validate its own table (`settings.rs`). Every problem found is
//! reported, not just the first, so a sweep fails early and completely.

mod check;
mod file;
mod include;
mod locate;
mod overrides;
mod path;
mod reference;
mod settings;
mod sweep;

pub use check::{ConfigError, Location, Problem};
pub use file::{
    ExperimentFile, ExperimentSection, MethodConfig, MethodStages, OutputConfig, PluginsConfig,
    ReportConfig, StageSpec, MAX_ITERATIONS, MAX_THREADS, MAX_TRIALS,
};
pub use hairloop_perceive::PerceptionConfig;
pub use overrides::Override;
pub use path::{KeyPath, Seg};
pub use reference::reference_markdown;
pub use settings::Settings;
pub use sweep::{repeated_value, same_key, Axis, SweepSpec, Variant, SEED_KEY};

use crate::registry::Registry;
use check::Checker;
use file::defaults;
use hairloop_api::{StageError, StageKind};
use overrides::apply_override;
use std::path::{Path, PathBuf};
use toml_edit::{DocumentMut, ImDocument};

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
    /// The file's `[sweep]`, if it declares one (`crate::sweep` runs it; the table itself is
    /// not part of `effective_toml`: each point's configuration is an ordinary experiment).
    pub sweep: Option<SweepSpec>,
    /// What each included fragment set, as notes for `check` and the run to show.
    pub included: Vec<String>,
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

    /// The experiment file it was loaded from.
    pub fn source_path(&self) -> &Path {
        &self.source.path
    }

    /// The experiment file's text as read (before overrides).
    pub fn source_text(&self) -> &str {
        &self.source.text
    }

    /// The key path of a method's stage: its own override, else the experiment's section.
    pub fn stage_key(&self, method: usize, kind: StageKind) -> KeyPath {
        self.file.stage_key(method, kind)
    }

    /// The stages a method runs with: its own overrides, else the experiment's.
    pub fn stages_for<'a>(&'a self, method: &'a MethodConfig) -> MethodStages<'a> {
        self.file.stages_for(method)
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

    // `quickstart.toml` has the parent "": the working directory
    let file_dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut doc: DocumentMut = text.parse().expect("parsed once already");
    let included = include::merge_includes(&mut doc, &file_dir);
    for (key, message) in included.problems {
        checker.report(key, message);
    }
    for o in overrides {
        if let Err(message) = apply_override(&mut doc, o) {
            checker.report(o.key.clone(), message);
        }
    }
    let sweep = doc
        .remove("sweep")
        .and_then(|item| match sweep::parse(&item) {
            Ok(spec) => Some(spec),
            Err(problems) => {
                for (key, message) in problems {
                    checker.report(key, message);
                }
                None
            }
        });
    checker.finish()?;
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
        sweep,
        included: included.notes,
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
pub(crate) fn refine_key(key: KeyPath, message: &str) -> KeyPath {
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
