//! From a `[sweep]` declaration and `--over` axes to the list of points: their settings,
//! their overrides and their folder names.

use crate::config::{Axis, KeyPath, Seg, SweepSpec};
use hairloop_api::options::MAX_NAME_LEN;

/// The axis name a variant's setting goes under in the report.
pub const VARIANT_AXIS: &str = "variant";

/// One point of a sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// Its folder name, made from its settings (stable: the same settings, the same name).
    pub name: String,
    /// (axis, value as shown), one per axis, variants first and the seed last.
    pub settings: Vec<(String, String)>,
    /// `KEY=VALUE` texts as `--set` takes them.
    pub overrides: Vec<String>,
}

/// Parses `--over KEY=V1,V2,…`: values are TOML or bare words as in `--set`, split at commas
/// outside brackets and quotes; `A..B` (whole numbers) is every number from A to B.
pub fn parse_over(text: &str) -> Result<Axis, String> {
    let (key, values) = text
        .split_once('=')
        .ok_or_else(|| format!("`--over {text}`: expected KEY.PATH=V1,V2,…"))?;
    let key = key.trim();
    let path = KeyPath::parse(key).map_err(|e| format!("`--over {text}`: {e}"))?;
    if path.is_empty() {
        return Err(format!("`--over {text}`: empty key"));
    }
    let mut out = Vec::new();
    for v in split_top_level(values) {
        let v = v.trim();
        if v.is_empty() {
            return Err(format!("`--over {text}`: an empty value"));
        }
        match integer_range(v) {
            Some(Ok(range)) => out.extend(range.map(|n| n.to_string())),
            Some(Err(e)) => return Err(format!("`--over {text}`: {e}")),
            None => out.push(match v.parse::<toml_edit::Value>() {
                Ok(_) => v.to_string(),
                Err(_) => toml_edit::Value::from(v).to_string(),
            }),
        }
    }
    if let Some((j, i)) = crate::config::repeated_value(&out) {
        return Err(format!(
            "`--over {text}`: {} and {} are the same value",
            out[j], out[i]
        ));
    }
    Ok(Axis {
        key: path.to_string(),
        values: out,
    })
}

/// `1..5` → 1, 2, 3, 4, 5; `None` when the text is no range.
fn integer_range(v: &str) -> Option<Result<std::ops::RangeInclusive<i64>, String>> {
    let (a, b) = v.split_once("..")?;
    let (a, b) = (a.trim().parse::<i64>().ok()?, b.trim().parse::<i64>().ok()?);
    Some(if a <= b && b.checked_sub(a).is_some_and(|d| d < 10_000) {
        Ok(a..=b)
    } else {
        Err(format!(
            "`{v}` is no range of at most 10000 whole numbers, first ≤ last"
        ))
    })
}

fn split_top_level(s: &str) -> Vec<String> {
    let (mut parts, mut cur, mut depth, mut quote) = (Vec::new(), String::new(), 0i32, None);
    for c in s.chars() {
        match (quote, c) {
            (Some(q), c) if c == q => quote = None,
            (Some(_), _) => {}
            (None, '"' | '\'') => quote = Some(c),
            (None, '[' | '{') => depth += 1,
            (None, ']' | '}') => depth -= 1,
            (None, ',') if depth == 0 => {
                parts.push(std::mem::take(&mut cur));
                continue;
            }
            _ => {}
        }
        cur.push(c);
    }
    parts.push(cur);
    parts
}

/// The file's sweep with the command line's axes: an `--over` axis replaces the file's axis
/// of the same key; the seed axis goes last.
pub fn combine(file: Option<&SweepSpec>, overs: &[Axis]) -> SweepSpec {
    let mut spec = file.cloned().unwrap_or_default();
    for o in overs {
        match spec.axes.iter_mut().find(|a| same_key(&a.key, &o.key)) {
            Some(a) => *a = o.clone(),
            None => spec.axes.push(o.clone()),
        }
    }
    spec.axes.sort_by_key(Axis::is_seed); // stable: only the seed moves
    spec
}

/// The most points a sweep may have: each is a run folder, prepared (every stage built) before
/// any runs, so more would take hours to check and a file system of folders.
pub const MAX_POINTS: usize = 10_000;

/// Every point: variants × the grid's Cartesian product, the last axis varying fastest.
pub fn expand(spec: &SweepSpec) -> Result<Vec<Point>, String> {
    // one setting on two axes (spelled two ways) would name points by both and run the last
    for (i, a) in spec.axes.iter().enumerate() {
        if let Some(b) = spec.axes[..i].iter().find(|b| same_key(&a.key, &b.key)) {
            return Err(format!(
                "`{}` and `{}` sweep the same setting: keep one",
                b.key, a.key
            ));
        }
    }
    // a setting both swept and set by a variant would be named by one value and run with the other
    for v in &spec.variants {
        if let Some((k, _)) = v
            .set
            .iter()
            .find(|(k, _)| spec.axes.iter().any(|a| same_key(&a.key, k)))
        {
            return Err(format!(
                "`{k}` is set by variant `{}` and swept as an axis: keep one",
                v.name
            ));
        }
    }
    // one variant setting a setting twice (spelled two ways) would run the last in silence
    for v in &spec.variants {
        for (i, (k, _)) in v.set.iter().enumerate() {
            if let Some((first, _)) = v.set[..i].iter().find(|(b, _)| same_key(b, k)) {
                return Err(format!(
                    "variant `{}` sets `{first}` and `{k}`, the same setting: keep one",
                    v.name
                ));
            }
        }
    }
    // counted before any point is made: a product of long axes would not fit in memory
    let count = spec
        .axes
        .iter()
        .try_fold(spec.variants.len().max(1), |n, a| {
            n.checked_mul(a.values.len())
        })
        .filter(|&n| n <= MAX_POINTS);
    if count.is_none() {
        let variants =
            (!spec.variants.is_empty()).then(|| format!("{} variants", spec.variants.len()));
        let factors: Vec<String> = variants
            .into_iter()
            .chain(
                spec.axes
                    .iter()
                    .map(|a| format!("{} values of `{}`", a.values.len(), a.key)),
            )
            .collect();
        return Err(format!(
            "the sweep would have more than {MAX_POINTS} points ({}): sweep fewer values, or \
             split it into several sweeps",
            factors.join(" × ")
        ));
    }
    let variants: Vec<Option<&crate::config::Variant>> = if spec.variants.is_empty() {
        vec![None]
    } else {
        spec.variants.iter().map(Some).collect()
    };
    let shorts = short_names(&spec.axes);
    let mut points = Vec::new();
    for v in variants {
        let mut combos: Vec<Vec<usize>> = vec![Vec::new()];
        for axis in &spec.axes {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    (0..axis.values.len()).map(move |i| {
                        let mut c = c.clone();
                        c.push(i);
                        c
                    })
                })
                .collect();
        }
        for combo in combos {
            let mut settings = Vec::new();
            let mut overrides = Vec::new();
            let mut parts = Vec::new();
            if let Some(v) = v {
                settings.push((VARIANT_AXIS.to_string(), v.name.clone()));
                overrides.extend(v.set.iter().map(|(k, val)| format!("{k}={val}")));
                parts.push(v.name.clone());
            }
            for ((axis, &i), short) in spec.axes.iter().zip(&combo).zip(&shorts) {
                let shown = shown_value(&axis.values[i]);
                parts.push(format!("{short}-{}", file_safe(&shown)));
                settings.push((axis.key.clone(), shown));
                overrides.push(format!("{}={}", axis.key, axis.values[i]));
            }
            points.push(Point {
                name: point_name(&parts),
                settings,
                overrides,
            });
        }
    }
    let mut seen = std::collections::BTreeMap::new();
    for p in &points {
        if let Some(other) = seen.insert(p.name.clone(), p) {
            return Err(format!(
                "two points would share the folder `{}` ({:?} and {:?}): give the values \
                 names that differ in letters or digits",
                p.name, other.settings, p.settings
            ));
        }
    }
    Ok(points)
}

/// Each axis's name in point names: its last key (`target`, `seed`), or its whole path when
/// two axes end in the same key.
fn short_names(axes: &[Axis]) -> Vec<String> {
    let last = |a: &Axis| match KeyPath::parse(&a.key)
        .ok()
        .and_then(|k| k.0.last().cloned())
    {
        Some(Seg::Key(k)) => k,
        _ => a.key.clone(),
    };
    axes.iter()
        .map(|a| {
            let l = last(a);
            if axes.iter().filter(|b| last(b) == l).count() > 1 {
                key_safe(&a.key)
            } else {
                file_safe(&l)
            }
        })
        .collect()
}

/// A TOML value as the report shows it: strings without their quotes.
fn shown_value(text: &str) -> String {
    match text.parse::<toml_edit::Value>() {
        Ok(toml_edit::Value::String(s)) => s.value().clone(),
        _ => text.to_string(),
    }
}

/// A setting path in a folder name: `method[0].selector.eps` → `method-0-selector-eps`.
fn key_safe(key: &str) -> String {
    key.split(|c: char| !c.is_ascii_alphanumeric() && c != '_')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("-")
}

/// Letters, digits, `-`, `_`, `.` kept; anything else becomes `-`.
fn file_safe(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.') {
                c
            } else {
                '-'
            }
        })
        .collect();
    while out.starts_with('.') {
        out.replace_range(..1, "-");
    }
    out
}

/// The parts joined by `_`; a name too long for a folder keeps its start and a hash of the rest.
fn point_name(parts: &[String]) -> String {
    let name = if parts.is_empty() {
        "base".to_string()
    } else {
        parts.join("_")
    };
    if name.len() <= MAX_NAME_LEN {
        return name;
    }
    let hash = format!("{:016x}", hairloop_api::derive_seed(0, &name));
    format!("{}-{hash}", &name[..MAX_NAME_LEN - 17])
}

pub use crate::config::same_key;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Variant;

    #[test]
    fn over_takes_lists_ranges_and_bracketed_values() {
        let a = parse_over("experiment.seed=1..3,7").unwrap();
        assert_eq!(a.key, "experiment.seed");
        assert_eq!(a.values, ["1", "2", "3", "7"]);
        let b = parse_over("world.target=part-5-5,\"a,b\",[1, 2]").unwrap();
        assert_eq!(b.values, ["\"part-5-5\"", "\"a,b\"", "[1, 2]"]);
        assert!(parse_over("world.target").is_err());
        assert!(parse_over("x=1,,2").is_err());
        assert!(parse_over("x=5..1").is_err());
        // one value written twice is refused, naming both spellings; values of other types
        // (1 and 1.0) differ
        let e = parse_over("planning.threshold=0.5,0.25,5e-1").unwrap_err();
        assert!(e.contains("0.5 and 5e-1 are the same value"), "{e}");
        assert!(parse_over("experiment.seed=1..3,2").is_err());
        assert_eq!(parse_over("x=1,1.0").unwrap().values, ["1", "1.0"]);
    }

    #[test]
    fn points_are_the_product_named_by_their_settings() {
        let spec = SweepSpec {
            variants: vec![
                Variant {
                    name: "base".into(),
                    set: vec![],
                },
                Variant {
                    name: "smooth".into(),
                    set: vec![("orientation.smoothing".into(), "3.0".into())],
                },
            ],
            axes: vec![],
        };
        let overs = [
            parse_over("experiment.seed=1,2").unwrap(),
            parse_over("world.target=part-5-5,part-7-3").unwrap(),
        ];
        let points = expand(&combine(Some(&spec), &overs)).unwrap();
        let names: Vec<&str> = points.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "base_target-part-5-5_seed-1",
                "base_target-part-5-5_seed-2",
                "base_target-part-7-3_seed-1",
                "base_target-part-7-3_seed-2",
                "smooth_target-part-5-5_seed-1",
                "smooth_target-part-5-5_seed-2",
                "smooth_target-part-7-3_seed-1",
                "smooth_target-part-7-3_seed-2",
            ]
        );
        assert_eq!(
            points[5].overrides,
            [
                "orientation.smoothing=3.0",
                "world.target=\"part-5-5\"",
                "experiment.seed=2"
            ]
        );
        assert_eq!(
            points[5].settings,
            [
                ("variant".to_string(), "smooth".to_string()),
                ("world.target".to_string(), "part-5-5".to_string()),
                ("experiment.seed".to_string(), "2".to_string())
            ]
        );
        for p in &points {
            hairloop_api::options::check_file_name(&p.name).unwrap();
        }
    }

    #[test]
    fn a_sweep_of_too_many_points_is_refused_before_they_are_made() {
        // 10⁸ points: counted, not made
        let spec = SweepSpec {
            variants: vec![],
            axes: vec![
                parse_over("experiment.seed=1..10000").unwrap(),
                parse_over("experiment.trials=1..10000").unwrap(),
            ],
        };
        let err = expand(&spec).unwrap_err();
        assert!(
            err.contains("more than 10000 points (10000 values of `experiment.seed` × 10000 values of `experiment.trials`)"),
            "{err}"
        );
        // at the cap it is made
        let spec = SweepSpec {
            variants: vec![],
            axes: vec![
                parse_over("experiment.seed=1..100").unwrap(),
                parse_over("experiment.trials=1..100").unwrap(),
            ],
        };
        assert_eq!(expand(&spec).unwrap().len(), MAX_POINTS);
    }

    #[test]
    fn a_setting_swept_and_set_by_a_variant_is_refused() {
        let spec = SweepSpec {
            variants: vec![Variant {
                name: "other".into(),
                set: vec![("world.target".into(), "\"part-7-3\"".into())],
            }],
            axes: vec![parse_over("world.target=part-5-5").unwrap()],
        };
        let err = expand(&spec).unwrap_err();
        assert!(err.contains("variant `other`"), "{err}");
        // one variant setting one setting twice, spelled two ways
        let twice_in_one = SweepSpec {
            variants: vec![Variant {
                name: "both".into(),
                set: vec![
                    ("method[0].selector.eps".into(), "0.1".into()),
                    ("method.0.selector.eps".into(), "0.2".into()),
                ],
            }],
            axes: vec![],
        };
        let err = expand(&twice_in_one).unwrap_err();
        assert!(
            err.contains(
                "variant `both` sets `method[0].selector.eps` and `method.0.selector.eps`"
            ),
            "{err}"
        );
        assert!(same_key("method[0].selector.eps", "method.0.selector.eps"));
        // --over replaces a file axis however it is spelled; two spellings in one spec are refused
        let file = SweepSpec {
            variants: vec![],
            axes: vec![parse_over("method.0.selector.eps=0.1").unwrap()],
        };
        let combined = combine(
            Some(&file),
            &[parse_over("method[0].selector.eps=0.2,0.3").unwrap()],
        );
        assert_eq!(combined.axes.len(), 1);
        assert_eq!(combined.axes[0].values, ["0.2", "0.3"]);
        let twice = SweepSpec {
            variants: vec![],
            axes: vec![
                parse_over("method.0.selector.eps=0.1").unwrap(),
                parse_over("method[0].selector.eps=0.2").unwrap(),
            ],
        };
        assert!(expand(&twice)
            .unwrap_err()
            .contains("sweep the same setting"));
        assert!(parse_over("x=-5000000000000000000..5000000000000000000").is_err());
    }

    #[test]
    fn colliding_names_and_long_names_are_handled() {
        let spec = combine(
            None,
            &[
                parse_over("planning.threshold=0.5").unwrap(),
                parse_over("method[0].selector.threshold=1").unwrap(),
                parse_over("world.target=a b,a-b").unwrap(),
            ],
        );
        let err = expand(&spec).unwrap_err();
        assert!(err.contains("share the folder"), "{err}");
        let spec = combine(
            None,
            &[
                parse_over("planning.threshold=0.5").unwrap(),
                parse_over("method[0].selector.threshold=1").unwrap(),
            ],
        );
        assert_eq!(
            expand(&spec).unwrap()[0].name,
            "planning-threshold-0.5_method-0-selector-threshold-1"
        );
        let long = expand(&combine(
            None,
            &[parse_over(&format!("world.target={}", "x".repeat(300))).unwrap()],
        ))
        .unwrap();
        assert_eq!(long[0].name.len(), MAX_NAME_LEN);
        hairloop_api::options::check_file_name(&long[0].name).unwrap();
    }
}
