//! Strand selector `largest-first`: combs the largest-difference regions first.
//!
//! The candidates arrive most significant region first. For each of the first `regions`
//! regions, in that order, the selector takes the region's first current strand whose root
//! starts a usable strand on the aligned target field, and returns that target strand (traced
//! tipward from the current root): the comb engages the current root and follows the target.
//! One stroke per region, up to the number of strokes wanted.

use hairloop_api::{
    Factory, OptionDoc, Plugin, PluginInfo, Selection, SelectionInput, StageError, StageKind,
    StrandSelector,
};
use serde::Deserialize;

/// Options of `largest-first`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Options {
    /// How many regions, largest first, may get a stroke.
    pub regions: usize,
}

impl Default for Options {
    fn default() -> Self {
        Options { regions: 3 }
    }
}

impl Options {
    pub fn check(&self) -> Result<(), StageError> {
        if !(1..=1000).contains(&self.regions) {
            return Err(StageError::option(
                "regions",
                format!("{} is out of range: expected 1 to 1000", self.regions),
            ));
        }
        Ok(())
    }
}

/// The selector.
#[derive(Clone, Debug)]
pub struct LargestFirst {
    pub options: Options,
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
            let Some(path) =
                input
                    .target
                    .trace_tipward(root, input.target_mask, input.trace, input.root_hint)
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
    let mut p = Plugin::new::<Options, dyn StrandSelector>(
        PluginInfo {
            name: "largest-first".into(),
            kind: StageKind::Selector,
            description: "per region, largest difference first: the target strand from a current root (example dynamic plugin)".into(),
            version: env!("CARGO_PKG_VERSION").into(),
            options: vec![OptionDoc::new(
                "regions",
                &Options::default().regions.to_string(),
                "regions, largest first, that may get a stroke",
            )],
        },
        Factory::Selector,
        |options: Options, _ctx| {
            options.check()?;
            Ok(Box::new(LargestFirst { options }))
        },
    );
    p.validate = std::sync::Arc::new(|t| hairloop_api::parse_options::<Options>(t)?.check());
    p
}
