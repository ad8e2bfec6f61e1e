//! Options, declared once: a stage's (or a runner section's) settings as one struct whose every
//! field carries its default, what values it accepts and a one-line doc. Parsing, range checks
//! (with one message format), `hairloop list` and the reference in experiments/README.md all
//! follow from the declaration — see [`options!`](crate::options!).
//!
//! A leaf module: it depends on nothing else in this crate.

use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt;

/// An error from a stage. The runner adds where it happened (stage, method, trial, iteration).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StageError {
    /// A plugin option is wrong; `key` is its path inside the stage's table (e.g. `eps` or
    /// `kernel.sigma`), so the runner can point at the file, line and column.
    #[error("option `{key}`: {message}")]
    Options { key: String, message: String },
    /// The data given to the stage is unusable (e.g. no face found, wrong image size).
    #[error("{0}")]
    Input(String),
    /// The stage failed while working (I/O, a device, a model).
    #[error("{0}")]
    Runtime(String),
    /// The run was interrupted (Ctrl-C) while the stage was working.
    #[error("interrupted")]
    Interrupted,
}

impl StageError {
    pub fn input(msg: impl fmt::Display) -> Self {
        StageError::Input(msg.to_string())
    }
    pub fn runtime(msg: impl fmt::Display) -> Self {
        StageError::Runtime(msg.to_string())
    }
    pub fn option(key: impl Into<String>, msg: impl fmt::Display) -> Self {
        StageError::Options {
            key: key.into(),
            message: msg.to_string(),
        }
    }

    /// The same error with `prefix.` before its option key (an option of a nested group).
    pub fn under(self, prefix: &str) -> Self {
        match self {
            StageError::Options { key, message } if key.is_empty() => StageError::Options {
                key: prefix.to_string(),
                message,
            },
            StageError::Options { key, message } => StageError::Options {
                key: format!("{prefix}.{key}"),
                message,
            },
            other => other,
        }
    }
}

/// One documented option (shown by `hairloop list`, and in experiments/README.md).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct OptionDoc {
    pub key: String,
    /// The default, written as TOML.
    pub default: String,
    pub doc: String,
}

impl OptionDoc {
    pub fn new(key: &str, default: &str, doc: &str) -> Self {
        OptionDoc {
            key: key.into(),
            default: default.into(),
            doc: doc.into(),
        }
    }
}

/// Deserializes an options table strictly (the type should deny unknown fields and default
/// the missing ones), reporting the failing key's path.
pub fn parse_options<T: DeserializeOwned>(table: &toml::Table) -> Result<T, StageError> {
    let de = toml::Value::Table(table.clone());
    serde_path_to_error::deserialize(de).map_err(|e| {
        let key = e.path().to_string();
        // toml's messages can carry a trailing newline
        let message = e.into_inner().to_string().trim().to_string();
        StageError::Options {
            key: if key == "." { String::new() } else { key },
            message,
        }
    })
}

/// A value of an options table as a typed value (for [`Accepts::Rule`] checks of structured
/// options); the error is serde's message.
pub fn decode<T: DeserializeOwned>(v: &toml::Value) -> Result<T, String> {
    v.clone()
        .try_into()
        .map_err(|e: toml::de::Error| e.message().trim().to_string())
}

/// What values an option accepts. Numbers are checked as numbers (integers too), and every
/// element of an array is checked alike.
#[derive(Clone, Copy)]
pub enum Accepts {
    /// Whatever parses.
    Any,
    /// A number between two bounds, each inclusive or not.
    Range {
        lo: f64,
        hi: f64,
        lo_open: bool,
        hi_open: bool,
    },
    /// An odd whole number within [lo, hi].
    Odd { lo: i64, hi: i64 },
    /// A table of options of its own (its keys are documented and checked under this one).
    Group {
        docs: fn() -> Vec<OptionDoc>,
        check: fn(&toml::Value) -> Result<(), StageError>,
    },
    /// A rule of its own: the check (an error message, without the key) and its description
    /// (one starting with "required" marks an option without a default).
    Rule {
        check: fn(&toml::Value) -> Result<(), String>,
        describe: &'static str,
    },
}

impl fmt::Debug for Accepts {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.describe())
    }
}

/// A number in `[lo, hi]`.
pub const fn within(lo: f64, hi: f64) -> Accepts {
    Accepts::Range {
        lo,
        hi,
        lo_open: false,
        hi_open: false,
    }
}

/// A number in `(lo, hi]`.
pub const fn above(lo: f64, hi: f64) -> Accepts {
    Accepts::Range {
        lo,
        hi,
        lo_open: true,
        hi_open: false,
    }
}

/// An odd whole number in `[lo, hi]`.
pub const fn odd(lo: i64, hi: i64) -> Accepts {
    Accepts::Odd { lo, hi }
}

/// The options of `T`, nested under this key.
pub fn group<T: Options>() -> Accepts {
    Accepts::Group {
        docs: T::docs,
        check: |v| {
            let t: T = v
                .clone()
                .try_into()
                .map_err(|e: toml::de::Error| StageError::option("", e.message().trim()))?;
            t.validate()
        },
    }
}

/// For `check_together`: option `key` (= `value`) must not exceed option `limit_key`
/// (= `limit`); the message has the one format of every option check.
pub fn not_above<T: PartialOrd + fmt::Display>(
    key: &str,
    value: T,
    limit_key: &str,
    limit: T,
) -> Result<(), StageError> {
    match value > limit {
        true => Err(StageError::option(
            key,
            format!("must not exceed {limit_key} ({limit}), got {value}"),
        )),
        false => Ok(()),
    }
}

/// For `check_together`: option `key` (= `value`) must be at least option `limit_key`
/// (= `limit`).
pub fn not_below<T: PartialOrd + fmt::Display>(
    key: &str,
    value: T,
    limit_key: &str,
    limit: T,
) -> Result<(), StageError> {
    match value < limit {
        true => Err(StageError::option(
            key,
            format!("must be at least {limit_key} ({limit}), got {value}"),
        )),
        false => Ok(()),
    }
}

/// A box given by two corners, `min` (option `min_key`) below `max` on every axis: why not.
pub fn ordered_corners(
    min_key: &str,
    min: &[f64; 3],
    max_key: &str,
    max: &[f64; 3],
) -> Result<(), String> {
    for i in 0..3 {
        if !(min[i].is_finite() && max[i].is_finite()) {
            return Err(format!("`{min_key}` and `{max_key}` must be finite"));
        }
        if min[i] >= max[i] {
            return Err(format!(
                "`{max_key}` must exceed `{min_key}` on every axis; axis {} has {} ≤ {}",
                ["x", "y", "z"][i],
                max[i],
                min[i]
            ));
        }
    }
    Ok(())
}

/// Longest name accepted where a name becomes one file or folder name: well inside the file
/// system's 255-byte limit on one path component, with room for what is added to it.
pub const MAX_NAME_LEN: usize = 100;

/// A name that becomes one file or folder name (an experiment's, a method's, a record's): one
/// safe path component — letters, digits, `-`, `_`, `.`, not starting with `.` (so never `.`
/// or `..`), at most [`MAX_NAME_LEN`] characters.
pub fn check_file_name(name: &str) -> Result<(), String> {
    let allowed = |c: char| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.');
    if name.is_empty() {
        return Err("is empty: a name becomes a file or folder name".into());
    }
    if name.len() > MAX_NAME_LEN {
        return Err(format!(
            "is {} characters long: a name becomes a file or folder name, at most {MAX_NAME_LEN}",
            name.len()
        ));
    }
    if !name.chars().all(allowed) || name.starts_with('.') {
        return Err(format!(
            "`{name}` cannot name a file or folder: use letters, digits, `-`, `_` and `.`, not \
             starting with `.`"
        ));
    }
    Ok(())
}

/// The option is a name that becomes one file or folder name ([`check_file_name`]).
pub const FILE_NAME: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some(name) => check_file_name(name),
        None => Ok(()), // the type was checked when parsing
    },
    describe: "a file name: letters, digits, `-`, `_`, `.`",
};

fn number(n: f64) -> String {
    if n == n.trunc() && n.abs() < 1e15 {
        format!("{}", n as i64)
    } else {
        format!("{n}")
    }
}

impl Accepts {
    /// What the option accepts, in words (the reference's and the errors' wording).
    pub fn describe(&self) -> String {
        match *self {
            Accepts::Any => String::new(),
            Accepts::Range {
                lo,
                hi,
                lo_open,
                hi_open,
            } => format!(
                "{}{}, {}{}",
                if lo_open { "(" } else { "[" },
                number(lo),
                number(hi),
                if hi_open { ")" } else { "]" }
            ),
            Accepts::Odd { lo, hi } => format!("odd, [{lo}, {hi}]"),
            Accepts::Group { .. } => String::new(),
            Accepts::Rule { describe, .. } => describe.to_string(),
        }
    }

    /// Checks one value; the message names neither the key nor the table.
    fn check_value(&self, v: &toml::Value) -> Result<(), StageError> {
        let out_of_range = |shown: String| {
            StageError::option(
                "",
                format!("must be within {}, got {shown}", self.describe()),
            )
        };
        match (self, v) {
            (_, toml::Value::Array(items)) if !matches!(self, Accepts::Rule { .. }) => {
                items.iter().enumerate().try_for_each(|(i, item)| {
                    self.check_value(item).map_err(|e| e.under(&format!("{i}")))
                })
            }
            (Accepts::Any, _) => Ok(()),
            (
                Accepts::Range {
                    lo,
                    hi,
                    lo_open,
                    hi_open,
                },
                _,
            ) => {
                let Some(x) = v.as_float().or(v.as_integer().map(|i| i as f64)) else {
                    return Ok(()); // the type was checked when parsing
                };
                let low_ok = if *lo_open { x > *lo } else { x >= *lo };
                let high_ok = if *hi_open { x < *hi } else { x <= *hi };
                if x.is_finite() && low_ok && high_ok {
                    Ok(())
                } else {
                    Err(out_of_range(number(x)))
                }
            }
            (Accepts::Odd { lo, hi }, toml::Value::Integer(i)) => {
                if (lo..=hi).contains(&i) && i % 2 == 1 {
                    Ok(())
                } else {
                    Err(StageError::option(
                        "",
                        format!("must be an odd whole number within [{lo}, {hi}], got {i}"),
                    ))
                }
            }
            (Accepts::Odd { .. }, _) => Ok(()),
            (Accepts::Group { check, .. }, _) => check(v),
            (Accepts::Rule { check, .. }, _) => check(v).map_err(|m| StageError::option("", m)),
        }
    }
}

/// One option of a declaration.
#[derive(Clone, Copy, Debug)]
pub struct OptionSpec {
    pub key: &'static str,
    pub doc: &'static str,
    pub accepts: Accepts,
}

/// Options declared with [`options!`](crate::options!): parsing, checks and docs from one
/// declaration.
pub trait Options: Serialize + DeserializeOwned + Default + 'static {
    /// Every option, in the order documented.
    fn specs() -> Vec<OptionSpec>;

    /// Rules between options (a minimum below a maximum); each option's own range is checked
    /// from its declaration first.
    fn check_together(&self) -> Result<(), StageError> {
        Ok(())
    }

    /// Every option's range, then (when those hold) the rules between them: every problem,
    /// each naming its option's key.
    fn problems(&self) -> Vec<StageError> {
        let value = match toml::Value::try_from(self) {
            Ok(v) => v,
            Err(e) => {
                return vec![StageError::runtime(format!(
                    "options do not serialize: {e}"
                ))]
            }
        };
        let problems: Vec<StageError> = Self::specs()
            .into_iter()
            .filter_map(|spec| {
                let v = value.get(spec.key)?;
                spec.accepts.check_value(v).err().map(|e| e.under(spec.key))
            })
            .collect();
        if problems.is_empty() {
            self.check_together().err().into_iter().collect()
        } else {
            problems
        }
    }

    /// The first of [`Options::problems`].
    fn validate(&self) -> Result<(), StageError> {
        match self.problems().into_iter().next() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// Parses a table strictly and validates it.
    fn parse(table: &toml::Table) -> Result<Self, StageError> {
        let options: Self = parse_options(table)?;
        options.validate()?;
        Ok(options)
    }

    /// The reference of every option, defaults written as TOML; a group's options follow
    /// under `group.key`.
    fn docs() -> Vec<OptionDoc> {
        let defaults = toml::Value::try_from(Self::default()).ok();
        let mut out = Vec::new();
        for spec in Self::specs() {
            if let Accepts::Group { docs, .. } = spec.accepts {
                out.extend(docs().into_iter().map(|d| OptionDoc {
                    key: format!("{}.{}", spec.key, d.key),
                    ..d
                }));
                continue;
            }
            let required = matches!(spec.accepts, Accepts::Rule { describe, .. } if describe.starts_with("required"));
            let default = match defaults.as_ref().and_then(|d| d.get(spec.key)) {
                _ if required => "(required)".to_string(),
                Some(v) => tidy(v.clone()).to_string(),
                None => "(none)".to_string(),
            };
            let accepts = spec.accepts.describe();
            let doc = if accepts.is_empty() || spec.doc.contains(&accepts) {
                spec.doc.trim().to_string()
            } else {
                format!("{}; {accepts}", spec.doc.trim())
            };
            out.push(OptionDoc {
                key: spec.key.to_string(),
                default,
                doc,
            });
        }
        out
    }
}

/// A value as it was written: an `f32` option's default (0.05) is serialised widened
/// (0.05000000074505806); written back through `f32` it reads as declared.
fn tidy(v: toml::Value) -> toml::Value {
    match v {
        toml::Value::Float(x) if (x as f32) as f64 == x => {
            toml::Value::Float(format!("{}", x as f32).parse().unwrap_or(x))
        }
        toml::Value::Array(items) => toml::Value::Array(items.into_iter().map(tidy).collect()),
        toml::Value::Table(t) => {
            toml::Value::Table(t.into_iter().map(|(k, v)| (k, tidy(v))).collect())
        }
        other => other,
    }
}

/// Declares an options struct once: each field with its type, default, what it accepts and a
/// doc comment that becomes its one-line reference. Generates the struct (strict: unknown keys
/// are errors, missing ones take their defaults), `Default`, and [`Options`].
///
/// ```
/// hairloop_api::options! {
///     /// The options of a made-up stage.
///     pub struct Knobs {
///         /// kernels over [0, π)
///         orientations: usize = 32, hairloop_api::options::within(2.0, 720.0);
///         /// the colour to paint
///         colour: String = "red".into();
///     }
/// }
/// use hairloop_api::Options;
/// let table: toml::Table = toml::from_str("orientations = 1000").unwrap();
/// let e = Knobs::parse(&table).unwrap_err();
/// assert_eq!(e.to_string(), "option `orientations`: must be within [2, 720], got 1000");
/// assert_eq!(Knobs::docs()[1].default, "\"red\"");
/// ```
#[macro_export]
macro_rules! options {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $ty:ty = $default:expr $(, $accepts:expr)? ;
            )*
        }
        $(check_together = $together:expr;)?
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        $vis struct $name {
            $( $(#[doc = $doc])* pub $field: $ty, )*
        }

        impl Default for $name {
            fn default() -> Self {
                $name { $( $field: $default, )* }
            }
        }

        impl $crate::options::Options for $name {
            fn specs() -> Vec<$crate::options::OptionSpec> {
                vec![$(
                    $crate::options::OptionSpec {
                        key: stringify!($field),
                        doc: concat!($($doc),*),
                        accepts: $crate::options!(@accepts $($accepts)?),
                    },
                )*]
            }
            $(
                fn check_together(&self) -> Result<(), $crate::options::StageError> {
                    ($together)(self)
                }
            )?
        }
    };
    (@accepts) => { $crate::options::Accepts::Any };
    (@accepts $accepts:expr) => { $accepts };
}

options! {
    /// The options of a stage that has none: an empty table, and any key is an error.
    pub struct NoOptions {}
}
