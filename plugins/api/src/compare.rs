//! The current hair and the aligned target side by side, in the current camera frame: what
//! planning and strand selection work on.

use crate::{DifferenceMap, Mask, OrientationField, RootHint};

/// One head of hair as a stage sees it: its orientation field, its hair mask, and how to tell
/// a traced strand's root from its tip.
#[derive(Clone, Copy, Debug)]
pub struct HairView<'a> {
    pub field: &'a OrientationField,
    pub mask: &'a Mask,
    pub root_hint: &'a RootHint,
}

/// The current hair, the target warped onto the current face, and their difference map.
///
/// The two root hints differ: the current one is the world's (where this head's strands
/// grow), the target's is the target's own hint carried through the alignment.
#[derive(Clone, Copy, Debug)]
pub struct CurrentAndTarget<'a> {
    pub current: HairView<'a>,
    pub target: HairView<'a>,
    pub difference: &'a DifferenceMap,
}

impl<'a> HairView<'a> {
    pub fn new(field: &'a OrientationField, mask: &'a Mask, root_hint: &'a RootHint) -> Self {
        HairView {
            field,
            mask,
            root_hint,
        }
    }
}

impl<'a> CurrentAndTarget<'a> {
    /// The same with other fields (e.g. smoothed ones to trace strands on); masks, root hints
    /// and the difference map stay.
    pub fn with_fields(
        self,
        current: &'a OrientationField,
        target: &'a OrientationField,
    ) -> CurrentAndTarget<'a> {
        CurrentAndTarget {
            current: HairView {
                field: current,
                ..self.current
            },
            target: HairView {
                field: target,
                ..self.target
            },
            difference: self.difference,
        }
    }

    /// Why the grids cannot be compared pixel for pixel, if they cannot: each named with its
    /// size, against the difference map's.
    pub fn size_mismatch(&self) -> Option<String> {
        let want = (
            self.difference.values.width(),
            self.difference.values.height(),
        );
        let sides = [("current", &self.current), ("target", &self.target)];
        let mut wrong = Vec::new();
        for (side, view) in sides {
            let grids = [
                ("field", view.field.width(), view.field.height()),
                (
                    "confidence",
                    view.field.confidence.width(),
                    view.field.confidence.height(),
                ),
                ("mask", view.mask.width(), view.mask.height()),
            ];
            for (what, w, h) in grids {
                if (w, h) != want {
                    wrong.push(format!("{side} {what} is {w}×{h}"));
                }
            }
            if let RootHint::Map(m) = view.root_hint {
                if (m.width(), m.height()) != want {
                    wrong.push(format!("{side} root map is {}×{}", m.width(), m.height()));
                }
            }
        }
        (!wrong.is_empty()).then(|| {
            format!(
                "{} where the difference map is {}×{}",
                wrong.join(", "),
                want.0,
                want.1
            )
        })
    }
}
