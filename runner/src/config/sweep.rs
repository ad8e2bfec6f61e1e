//! The `[sweep]` table of an experiment file: which settings take which values, over which
//! seeds, and in which named variants. Expanding it into points is `crate::sweep`'s job; this
//! file only reads the declaration, with problems placed like every other key's.
//!
//! ```toml
//! [sweep]
//! seeds = [1, 2, 3]                      # every point once per seed (experiment.seed)
//! world.target = ["part-5-5", "part-7-3"] # a setting path as --set takes it, and its values
//! "method[1].selector.eps" = [0.1, 0.2]   # quote a path with brackets
//! [[sweep.variants]]                      # named sets of settings, one point each
//! name = "smoothing-3"
//! set = { "orientation.smoothing" = 3.0 }
//! ```

use super::KeyPath;
use toml_edit::{Item, Value};

/// The key the sweep's `seeds` list sets.
pub const SEED_KEY: &str = "experiment.seed";

/// A `[sweep]` table as declared.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SweepSpec {
    /// Named sets of settings; with none, the grid alone makes the points.
    pub variants: Vec<Variant>,
    /// Setting path → its values; the points are their Cartesian product (seeds innermost).
    pub axes: Vec<Axis>,
}

/// One swept setting.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// The setting path as `--set` takes it (`world.target`, `method[1].selector.eps`).
    pub key: String,
    /// Each value as TOML text (`"part-7-3"`, `0.785`, `[1, 2]`).
    pub values: Vec<String>,
}

/// A named set of settings.
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    pub name: String,
    /// `(setting path, TOML value)`, in the file's order.
    pub set: Vec<(String, String)>,
}

impl Axis {
    pub fn is_seed(&self) -> bool {
        self.key == SEED_KEY
    }
}

/// Reads the `[sweep]` item; problems come back as (key path, message).
pub(super) fn parse(item: &Item) -> Result<SweepSpec, Vec<(KeyPath, String)>> {
    let at = KeyPath::root().key("sweep");
    let mut problems = Vec::new();
    let mut spec = SweepSpec::default();
    let Some(table) = item.as_table_like() else {
        return Err(vec![(
            at,
            "must be a table: `[sweep]` with setting paths and their lists of values".into(),
        )]);
    };
    let mut seeds = None;
    for (key, value) in table.iter() {
        let here = at.clone().key(key);
        match key {
            "seeds" => match value_list(value) {
                Some(vs) if !vs.is_empty() => {
                    let mut ok = Vec::new();
                    for v in vs {
                        match v.as_integer() {
                            Some(s) if s >= 0 => ok.push(s.to_string()),
                            _ => problems.push((
                                here.clone(),
                                format!("a seed is a whole number ≥ 0, not `{}`", text(v)),
                            )),
                        }
                    }
                    if let Some((_, again)) = repeated_value(&ok) {
                        problems
                            .push((here.clone(), format!("seed {} is listed twice", ok[again])));
                    }
                    seeds = Some(ok);
                }
                _ => problems.push((here, "a non-empty list of seeds, e.g. `[1, 2, 3]`".into())),
            },
            "variants" => variants(value, &here, &mut spec.variants, &mut problems),
            _ => axes(key, value, &here, &mut spec.axes, &mut problems),
        }
    }
    if let Some(values) = seeds {
        if spec.axes.iter().any(Axis::is_seed) {
            problems.push((
                at.clone().key("seeds"),
                format!("`seeds` and `{SEED_KEY}` both sweep the seed: keep one"),
            ));
        }
        spec.axes.push(Axis {
            key: SEED_KEY.into(),
            values,
        });
    }
    if spec.axes.is_empty() && spec.variants.is_empty() && problems.is_empty() {
        problems.push((
            at,
            "declares no points: give a setting path and its values, `seeds`, or `[[sweep.variants]]`"
                .into(),
        ));
    }
    if problems.is_empty() {
        Ok(spec)
    } else {
        Err(problems)
    }
}

/// A setting (or a table of them) and its list of values.
fn axes(
    key: &str,
    item: &Item,
    at: &KeyPath,
    out: &mut Vec<Axis>,
    problems: &mut Vec<(KeyPath, String)>,
) {
    let path = setting_path(at);
    match KeyPath::parse(&path) {
        Ok(p) if p.is_empty() => {
            problems.push((at.clone(), "an empty setting path".into()));
            return;
        }
        Ok(_) => {}
        Err(e) => {
            problems.push((at.clone(), format!("not a setting path: {e}")));
            return;
        }
    };
    if let Some(values) = value_list(item) {
        let values: Vec<String> = values.into_iter().map(text).collect();
        // one setting on two keys (`world.target` and `world = { target }`) would name points
        // by both and run the last
        let twice = out.iter().find(|a| same_key(&a.key, &path));
        if values.is_empty() {
            problems.push((at.clone(), "an empty list sweeps nothing".into()));
        } else if let Some(first) = twice {
            problems.push((
                at.clone(),
                format!("sweeps the same setting as `{}`: keep one", first.key),
            ));
        } else if let Some((i, j)) = repeated_value(&values) {
            problems.push((
                at.clone(),
                format!("{} and {} are the same value", values[i], values[j]),
            ));
        } else {
            out.push(Axis { key: path, values });
        }
    } else if let Some(t) = item.as_table_like() {
        for (k, v) in t.iter() {
            axes(k, v, &at.clone().key(k), out, problems);
        }
    } else {
        problems.push((
            at.clone(),
            format!(
                "a swept setting takes a list of values, e.g. `{key} = [{}]`",
                item.as_value().map_or("…".into(), text)
            ),
        ));
    }
}

/// Whether two setting paths name one setting (`method[0].x` and `method.0.x`).
pub fn same_key(a: &str, b: &str) -> bool {
    match (KeyPath::parse(a), KeyPath::parse(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

/// The first pair of values (as TOML text) that are one value written twice: it would run the
/// same point twice under two names. 0.5 and 0.50 are one value; 1 and 1.0 are not (TOML tells
/// them apart by type).
pub fn repeated_value(values: &[String]) -> Option<(usize, usize)> {
    let parsed: Vec<Option<toml::Value>> = values
        .iter()
        .map(|v| {
            toml::from_str::<toml::Table>(&format!("v = {v}"))
                .ok()
                .and_then(|mut t| t.remove("v"))
        })
        .collect();
    parsed.iter().enumerate().find_map(|(i, a)| {
        let j = (0..i).find(|&j| a.is_some() && parsed[j] == *a)?;
        Some((j, i))
    })
}

fn variants(
    item: &Item,
    at: &KeyPath,
    out: &mut Vec<Variant>,
    problems: &mut Vec<(KeyPath, String)>,
) {
    let tables: Vec<&dyn toml_edit::TableLike> = match item {
        Item::ArrayOfTables(a) => a.iter().map(|t| t as &dyn toml_edit::TableLike).collect(),
        Item::Value(Value::Array(a)) => a
            .iter()
            .filter_map(|v| v.as_inline_table().map(|t| t as &dyn toml_edit::TableLike))
            .collect(),
        _ => {
            problems.push((
                at.clone(),
                "a list of tables, `[[sweep.variants]]` with `name` and `set`".into(),
            ));
            return;
        }
    };
    for (i, t) in tables.into_iter().enumerate() {
        let here = at.clone().index(i);
        let mut name = None;
        let mut set = Vec::new();
        for (k, v) in t.iter() {
            match k {
                "name" => match v.as_str() {
                    // `--point N` takes a number for the point at index N
                    Some(n) if n.parse::<usize>().is_ok() => problems.push((
                        here.clone().key("name"),
                        format!(
                            "`{n}` is a number, which `sweep --resume … --point` reads as a \
                             point's index: name the variant with a word"
                        ),
                    )),
                    Some(n) => match hairloop_api::options::check_file_name(n) {
                        Ok(()) => name = Some(n.to_string()),
                        Err(e) => problems.push((here.clone().key("name"), e)),
                    },
                    None => problems.push((here.clone().key("name"), "must be a string".into())),
                },
                "set" => match v.as_table_like() {
                    Some(s) => flatten_set(s, &here.clone().key("set"), "", &mut set, problems),
                    None => problems.push((
                        here.clone().key("set"),
                        "a table of setting paths and values, e.g. `{ \"planning.threshold\" = 0.785 }`"
                            .into(),
                    )),
                },
                other => problems.push((
                    here.clone().key(other),
                    format!("unknown key `{other}`: a variant has `name` and `set`"),
                )),
            }
        }
        match name {
            Some(n) if out.iter().any(|v| v.name == n) => {
                problems.push((here.key("name"), format!("variant `{n}` is named twice")))
            }
            Some(n) => out.push(Variant { name: n, set }),
            None if !problems.iter().any(|(k, _)| k.starts_with(&here)) => {
                problems.push((here, "a variant needs a `name`".into()))
            }
            None => {}
        }
    }
}

fn flatten_set(
    t: &dyn toml_edit::TableLike,
    at: &KeyPath,
    prefix: &str,
    out: &mut Vec<(String, String)>,
    problems: &mut Vec<(KeyPath, String)>,
) {
    for (k, v) in t.iter() {
        let path = if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        };
        match v {
            Item::Value(Value::InlineTable(inner)) => {
                flatten_set(inner, &at.clone().key(k), &path, out, problems)
            }
            Item::Table(inner) => flatten_set(inner, &at.clone().key(k), &path, out, problems),
            Item::Value(value) => match KeyPath::parse(&path) {
                Ok(_) => out.push((path, text(value))),
                Err(e) => problems.push((at.clone().key(k), format!("not a setting path: {e}"))),
            },
            _ => problems.push((at.clone().key(k), "not a setting value".into())),
        }
    }
}

/// The values of an array item (inline arrays only: a list of tables is no setting's values).
fn value_list(item: &Item) -> Option<Vec<&Value>> {
    item.as_array().map(|a| a.iter().collect())
}

/// A value as TOML text, without the file's surrounding whitespace and comments.
fn text(v: &Value) -> String {
    let mut v = v.clone();
    v.decor_mut().clear();
    v.to_string()
}

/// `sweep.world.target` → `world.target` (the keys after `sweep`, as `--set` takes them).
fn setting_path(at: &KeyPath) -> String {
    let tail = KeyPath(at.0[1..].to_vec());
    tail.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(text: &str) -> Result<SweepSpec, Vec<(KeyPath, String)>> {
        let doc: toml_edit::DocumentMut = text.parse().unwrap();
        parse(doc.get("sweep").unwrap())
    }

    #[test]
    fn reads_axes_seeds_and_variants() {
        let s = spec(
            r#"
[sweep]
seeds = [1, 2]
world.target = ["part-5-5", "part-7-3"]
"method[1].selector.eps" = [0.1]
[[sweep.variants]]
name = "base"
[[sweep.variants]]
name = "smooth"
set = { "orientation.smoothing" = 3.0, planning = { threshold = 0.785 } }
"#,
        )
        .unwrap();
        let keys: Vec<&str> = s.axes.iter().map(|a| a.key.as_str()).collect();
        assert_eq!(
            keys,
            ["world.target", "method[1].selector.eps", "experiment.seed"]
        );
        assert_eq!(s.axes[0].values, ["\"part-5-5\"", "\"part-7-3\""]);
        assert_eq!(s.axes[2].values, ["1", "2"]);
        assert_eq!(s.variants[0].set, []);
        assert_eq!(
            s.variants[1].set,
            [
                ("orientation.smoothing".to_string(), "3.0".to_string()),
                ("planning.threshold".to_string(), "0.785".to_string())
            ]
        );
    }

    #[test]
    fn every_problem_is_named_by_its_key() {
        let problems = spec(
            r#"
[sweep]
seeds = [1, -2]
world.target = "part-5-5"
planning.threshold = []
[[sweep.variants]]
set = { a = 1 }
[[sweep.variants]]
name = "a b"
[[sweep.variants]]
name = "1"
"#,
        )
        .unwrap_err();
        let keys: Vec<String> = problems.iter().map(|(k, _)| k.to_string()).collect();
        assert_eq!(
            keys,
            [
                "sweep.seeds",
                "sweep.world.target",
                "sweep.planning.threshold",
                "sweep.variants[0]",
                "sweep.variants[1].name",
                "sweep.variants[2].name"
            ],
            "{problems:?}"
        );
        assert!(
            problems[5].1.contains("name the variant with a word"),
            "{problems:?}"
        );
        assert!(problems[1].1.contains("list of values"), "{problems:?}");
        // a setting on two keys, one value twice, an empty path, a seed twice: at their keys
        let problems = spec(
            "[sweep]\nworld.target = [\"part-5-5\"]\n\"world.target\" = [\"part-7-3\"]\n\
             planning.threshold = [0.5, 0.50]\n\"\" = [1]\nseeds = [1, 2, 1]\n",
        )
        .unwrap_err();
        let said: Vec<(String, &str)> = problems
            .iter()
            .map(|(k, m)| (k.to_string(), m.as_str()))
            .collect();
        assert_eq!(
            said,
            [
                (
                    "sweep.world.target".to_string(),
                    "sweeps the same setting as `world.target`: keep one"
                ),
                (
                    "sweep.planning.threshold".to_string(),
                    "0.5 and 0.50 are the same value"
                ),
                ("sweep.".to_string(), "an empty setting path"),
                ("sweep.seeds".to_string(), "seed 1 is listed twice"),
            ],
            "{problems:?}"
        );
        assert!(spec("[sweep]\n").unwrap_err()[0].1.contains("no points"));
    }
}
