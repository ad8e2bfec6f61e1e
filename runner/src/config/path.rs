//! Key paths into an experiment file, e.g. `method[1].selector.eps`.

use std::fmt;

/// One step of a key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// A path to a value in an experiment file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct KeyPath(pub Vec<Seg>);

impl KeyPath {
    pub fn root() -> Self {
        KeyPath(Vec::new())
    }

    pub fn key(mut self, k: &str) -> Self {
        self.0.push(Seg::Key(k.to_string()));
        self
    }

    pub fn index(mut self, i: usize) -> Self {
        self.0.push(Seg::Index(i));
        self
    }

    /// `self` followed by every step of `tail`.
    pub fn join(mut self, tail: &KeyPath) -> Self {
        self.0.extend(tail.0.iter().cloned());
        self
    }

    pub fn starts_with(&self, prefix: &KeyPath) -> bool {
        self.0.len() >= prefix.0.len() && self.0[..prefix.0.len()] == prefix.0[..]
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Parses `a.b[2].c`, `a.b.2.c` (a bare number is an index) or serde_path_to_error's output.
    /// `.` alone and the empty string are the root.
    pub fn parse(text: &str) -> Result<KeyPath, String> {
        let mut segs = Vec::new();
        let text = text.trim();
        if text.is_empty() || text == "." {
            return Ok(KeyPath(segs));
        }
        for part in text.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if name.is_empty() && rest.is_empty() {
                return Err(format!("empty key in `{text}`"));
            }
            if !name.is_empty() {
                match name.parse::<usize>() {
                    Ok(i) if !segs.is_empty() => segs.push(Seg::Index(i)),
                    _ => segs.push(Seg::Key(name.to_string())),
                }
            }
            while !rest.is_empty() {
                let close = rest
                    .find(']')
                    .ok_or_else(|| format!("unclosed `[` in `{text}`"))?;
                let index = rest[1..close]
                    .parse::<usize>()
                    .map_err(|_| format!("`{}` is not an index in `{text}`", &rest[1..close]))?;
                segs.push(Seg::Index(index));
                rest = &rest[close + 1..];
                if !rest.is_empty() && !rest.starts_with('[') {
                    return Err(format!("unexpected `{rest}` in `{text}`"));
                }
            }
        }
        Ok(KeyPath(segs))
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_index_styles() {
        let a = KeyPath::parse("method[1].selector.eps").unwrap();
        let b = KeyPath::parse("method.1.selector.eps").unwrap();
        assert_eq!(a, b);
        assert_eq!(a.to_string(), "method[1].selector.eps");
        assert!(KeyPath::parse("a[x]").is_err());
        assert!(KeyPath::parse(".").unwrap().is_empty());
    }
}
