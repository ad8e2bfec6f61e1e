//! Finding where a key path sits in the experiment file's text (line and column).

use super::path::{KeyPath, Seg};
use std::ops::Range;
use toml_edit::{ArrayOfTables, ImDocument, Item, TableLike, Value};

/// Line and column (both 1-based) of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// A node of the parsed document while walking a path.
#[derive(Clone, Copy)]
enum Node<'a> {
    Table(&'a dyn TableLike),
    Tables(&'a ArrayOfTables),
    Value(&'a Value),
}

impl<'a> Node<'a> {
    fn of_item(item: &'a Item) -> Option<Node<'a>> {
        match item {
            Item::Value(v) => Some(Node::Value(v)),
            Item::Table(t) => Some(Node::Table(t)),
            Item::ArrayOfTables(a) => Some(Node::Tables(a)),
            Item::None => None,
        }
    }

    fn table(self) -> Option<&'a dyn TableLike> {
        match self {
            Node::Table(t) => Some(t),
            Node::Value(v) => v.as_inline_table().map(|t| t as &dyn TableLike),
            Node::Tables(_) => None,
        }
    }

    /// The child at `seg` and the span that names it.
    fn child(self, seg: &Seg) -> Option<(Node<'a>, Option<Range<usize>>)> {
        match seg {
            Seg::Key(k) => {
                let (key, item) = self.table()?.get_key_value(k)?;
                let node = Node::of_item(item)?;
                Some((node, key.span().or_else(|| node.span())))
            }
            Seg::Index(i) => match self {
                Node::Tables(a) => a.get(*i).map(|t| (Node::Table(t), t.span())),
                Node::Value(v) => v.as_array()?.get(*i).map(|el| (Node::Value(el), el.span())),
                Node::Table(_) => None,
            },
        }
    }

    fn span(self) -> Option<Range<usize>> {
        match self {
            Node::Value(v) => v.span(),
            Node::Tables(a) => a.span(),
            Node::Table(_) => None,
        }
    }
}

/// The span of the deepest part of `path` present in `doc`: the key itself where the path
/// ends at a key, the element for an index; the nearest existing ancestor's otherwise.
pub fn locate(doc: &ImDocument<String>, path: &KeyPath) -> Option<Range<usize>> {
    let mut node = Node::Table(doc.as_table());
    let mut best = None;
    for seg in &path.0 {
        match node.child(seg) {
            Some((next, span)) => {
                best = span.or(best);
                node = next;
            }
            None => break,
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_keys_in_tables_arrays_and_inline_tables() {
        let text = "[experiment]\ntrials = 0\n\n[[method]]\nname = \"a\"\n\n[[method]]\nname = \"b\"\nselector = { kind = \"x\", eps = 2 }\n";
        let doc: ImDocument<String> = text.to_string().parse().unwrap();
        let at = |p: &str| {
            let span = locate(&doc, &KeyPath::parse(p).unwrap()).unwrap();
            line_col(text, span.start)
        };
        assert_eq!(at("experiment.trials"), (2, 1));
        assert_eq!(at("method[1].name"), (8, 1));
        assert_eq!(at("method[1].selector.eps"), (9, 26));
        // a missing key points at its nearest ancestor
        assert_eq!(at("method[1].selector.missing"), (9, 1));
    }
}
