//! `--set KEY.PATH=VALUE`: parsing an override and applying it to the file's text.

use super::{KeyPath, Seg};
use hairloop_api::StageKind;
use toml_edit::DocumentMut;

/// One `--set key.path=value`.
#[derive(Clone, Debug)]
pub struct Override {
    pub text: String,
    pub key: KeyPath,
    pub value: toml_edit::Value,
    /// Where the setting was written when not on the command line (a sweep's variant or
    /// axis), so that a problem with it is placed there, not at a `--set` nobody typed.
    pub origin: Option<String>,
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
        // a whole number past TOML's 64-bit integers would become the string of its digits,
        // and be refused as "a string" where a number is expected
        let digits = raw.strip_prefix(['-', '+']).unwrap_or(raw);
        if !digits.is_empty()
            && digits.bytes().all(|b| b.is_ascii_digit())
            && raw.parse::<i64>().is_err()
        {
            return Err(format!(
                "`--set {text}`: {raw} is beyond TOML's whole numbers ({} to {})",
                i64::MIN,
                i64::MAX
            ));
        }
        let value = raw
            .parse::<toml_edit::Value>()
            .unwrap_or_else(|_| toml_edit::Value::from(raw));
        Ok(Override {
            text: text.to_string(),
            key,
            value,
            origin: None,
        })
    }

    /// The same setting, written at `origin` (e.g. "sweep variant `fast`").
    pub fn written_in(self, origin: String) -> Override {
        Override {
            origin: Some(origin),
            ..self
        }
    }

    /// How a message names this setting: `` `--set k=v` ``, or its origin and `` `k=v` ``.
    pub fn source(&self) -> String {
        match &self.origin {
            Some(origin) => format!("{origin}, `{}`", self.text),
            None => format!("`--set {}`", self.text),
        }
    }

    /// Every `--set` text parsed, or the first one's error; one setting given twice, by any
    /// spelling, is refused (the last would win in silence).
    pub fn parse_all(texts: &[String]) -> Result<Vec<Override>, String> {
        let parsed: Vec<Override> = texts
            .iter()
            .map(|s| Override::parse(s))
            .collect::<Result<_, _>>()?;
        // one inside the other (`arm=…` and `arm.port=…`) too: whichever comes last would
        // replace or drop the other in silence
        let within = |a: &KeyPath, b: &KeyPath| b.0.starts_with(&a.0) || a.0.starts_with(&b.0);
        for (j, later) in parsed.iter().enumerate() {
            if let Some(first) = parsed[..j].iter().find(|o| within(&o.key, &later.key)) {
                let what = match first.key == later.key {
                    true => "set one setting twice",
                    false => "overlap (one sets a table the other sets a key of)",
                };
                return Err(format!(
                    "{} and {} {what}: give it once",
                    first.source(),
                    later.source()
                ));
            }
        }
        Ok(parsed)
    }

    /// The value as a `toml::Value` (for stage option tables built outside a file).
    pub fn toml_value(&self) -> Result<toml::Value, String> {
        toml::from_str::<toml::Table>(&format!("v = {}", self.value))
            .map_err(|e| format!("{}: {e}", self.source()))?
            .remove("v")
            .ok_or_else(|| format!("{}: no value", self.source()))
    }
}

pub(super) fn apply_override(doc: &mut DocumentMut, o: &Override) -> Result<(), String> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_whole_number_past_64_bits_is_refused_not_made_a_string() {
        let e = Override::parse("experiment.seed=18446744073709551615").unwrap_err();
        assert!(e.contains("beyond TOML's whole numbers"), "{e}");
        assert!(Override::parse("experiment.seed=-99999999999999999999").is_err());
        let ok = Override::parse("experiment.seed=9223372036854775807").unwrap();
        assert_eq!(ok.value.as_integer(), Some(i64::MAX));
        // words stay strings
        let word = Override::parse("world.target=part-7-3").unwrap();
        assert_eq!(word.value.as_str(), Some("part-7-3"));
    }

    #[test]
    fn one_setting_set_twice_by_any_spelling_is_refused() {
        let texts = |t: &[&str]| t.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let e = Override::parse_all(&texts(&["method[0].x=1", "a=2", "method.0.x=3"])).unwrap_err();
        assert!(
            e.contains("`--set method[0].x=1` and `--set method.0.x=3` set one setting twice"),
            "{e}"
        );
        let e =
            Override::parse_all(&texts(&["arm.port=x", "arm={ kind = \"mycobot\" }"])).unwrap_err();
        assert!(e.contains("overlap"), "{e}");
        let ok =
            Override::parse_all(&texts(&["method.0.x=1", "method.1.x=1", "arm.port=x"])).unwrap();
        assert_eq!(ok.len(), 3);
    }
}
