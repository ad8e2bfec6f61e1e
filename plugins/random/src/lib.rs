//! Strand selector `random`: the paper's baseline (DESIGN §1, "Random baseline").
//!
//! Each stroke's target strand is seeded uniformly at random in the aligned target mask,
//! traced both ways on the aligned target field, and combed from its own root: the same
//! stroke generation as `root-centric`, without any correspondence to the current roots.

use hairloop_api::{
    derive_seed, Factory, OptionDoc, Plugin, PluginInfo, Selection, SelectionInput, StageError,
    StageKind, StrandSelector, Vec2,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Options of selector `random`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomOptions {
    /// Seeds tried per stroke before giving up on it (a seed fails when its trace is too
    /// short or lands on low confidence). Default 100.
    pub attempts: usize,
}

impl Default for RandomOptions {
    fn default() -> Self {
        RandomOptions { attempts: 100 }
    }
}

impl RandomOptions {
    pub fn validate(&self) -> Result<(), StageError> {
        if !(1..=100_000).contains(&self.attempts) {
            return Err(StageError::option(
                "attempts",
                format!("{} is out of range: expected 1 to 100000", self.attempts),
            ));
        }
        Ok(())
    }
}

/// The registration of `random`.
pub fn plugins() -> Vec<Plugin> {
    let info = PluginInfo {
        name: "random".into(),
        kind: StageKind::Selector,
        description: "a target strand seeded uniformly in the aligned target mask, combed from its own root (the paper's baseline)".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        options: vec![OptionDoc::new(
            "attempts",
            "100",
            "seeds tried per stroke before giving up on it",
        )],
    };
    let mut plugin = Plugin::new::<RandomOptions, dyn StrandSelector>(
        info,
        Factory::Selector,
        |options, _ctx| {
            options.validate()?;
            Ok(Box::new(RandomSelector::new(options)))
        },
    );
    plugin.validate =
        Arc::new(|table| hairloop_api::parse_options::<RandomOptions>(table)?.validate());
    vec![plugin]
}

/// The selector.
#[derive(Clone, Debug)]
pub struct RandomSelector {
    options: RandomOptions,
}

impl RandomSelector {
    pub fn new(options: RandomOptions) -> Self {
        RandomSelector { options }
    }
}

impl StrandSelector for RandomSelector {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let mask = input.target_mask;
        let hair: Vec<usize> = (0..mask.len()).filter(|&i| mask.data()[i]).collect();
        if hair.is_empty() {
            return Err(StageError::input(
                "random selector: the aligned target mask has no hair pixel",
            ));
        }
        let w = mask.width();
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(input.seed, "random"));
        let mut out = Vec::with_capacity(input.count);
        for _ in 0..input.count {
            for _ in 0..self.options.attempts {
                // a uniform point of the mask's area: a hair pixel, then a place inside it
                let i = hair[rng.gen_range(0..hair.len())];
                let seed = Vec2::new(
                    (i % w) as f64 + rng.gen_range(-0.49..0.49),
                    (i / w) as f64 + rng.gen_range(-0.49..0.49),
                );
                let Some(strand) = input.target.trace(seed, mask, input.trace, input.root_hint)
                else {
                    continue;
                };
                out.push(Selection {
                    root: strand.points[0],
                    path: strand.clone(),
                    region: None,
                    cluster_size: 1,
                    fallback: false,
                    considered: vec![strand.clone()],
                    cluster: vec![strand],
                });
                break;
            }
        }
        Ok(out)
    }
}
