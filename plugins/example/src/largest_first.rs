//! Strand selector `largest-first`: combs the largest-difference regions first.
//!
//! The candidates arrive most significant region first. For each of the first `regions`
//! regions, in that order, the selector takes the region's first current strand whose root
//! starts a usable strand on the aligned target field, and returns that target strand (traced
//! tipward from the current root): the comb engages the current root and follows the target.
//! One stroke per region, up to the number of strokes wanted.

use hairloop_api::options::within;
use hairloop_api::{
    Factory, Plugin, PluginInfo, Selection, SelectionInput, StageError, StageKind, StrandSelector,
};

hairloop_api::options! {
    /// Options of `largest-first`.
    pub struct LargestFirstOptions {
        /// regions, largest first, that may get a stroke
        regions: usize = 3, within(1.0, 1000.0);
    }
}

/// The selector.
#[derive(Clone, Debug)]
pub struct LargestFirst {
    pub options: LargestFirstOptions,
}

impl StrandSelector for LargestFirst {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let mut out: Vec<Selection> = Vec::new();
        for c in input.candidates {
            if out.len() >= input.count {
                break;
            }
            if c.region >= self.options.regions || out.iter().any(|s| s.region == Some(c.region)) {
                continue;
            }
            let Some(root) = c.strand.root() else {
                continue;
            };
            let target = &input.hair.target;
            let Some(path) =
                target
                    .field
                    .trace_tipward(root, target.mask, input.trace, target.root_hint)
            else {
                continue;
            };
            out.push(Selection {
                root,
                path: path.clone(),
                region: Some(c.region),
                cluster_size: 1,
                fallback: false,
                considered: vec![path.clone()],
                cluster: vec![path],
            });
        }
        Ok(out)
    }
}

/// The registration of `largest-first`.
pub fn plugin() -> Plugin {
    Plugin::new(
        PluginInfo::new(
            "largest-first",
            StageKind::Selector,
            "per region, largest difference first: the target strand from a current root \
             (example dynamic plugin)",
            env!("CARGO_PKG_VERSION"),
        ),
        Factory::Selector,
        |options: LargestFirstOptions, _ctx| {
            Ok(Box::new(LargestFirst { options }) as Box<dyn StrandSelector>)
        },
    )
}
