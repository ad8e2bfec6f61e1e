//! Strand selector `random`: the paper's baseline (docs/design.md §3, "The random baseline").
//!
//! Each stroke's target strand is seeded uniformly at random in the aligned target mask,
//! traced both ways on the aligned target field, and combed from its own root: the same
//! stroke generation as `root-centric`, without any correspondence to the current roots.

use hairloop_api::options::within;
use hairloop_api::{
    derive_seed, Factory, Plugin, PluginInfo, Selection, SelectionInput, StageError, StageKind,
    StrandSelector, Vec2,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

hairloop_api::options! {
    /// Options of selector `random`.
    pub struct RandomOptions {
        /// seeds tried per stroke before giving up on it (a seed fails when its trace is too short or lands on low confidence)
        attempts: usize = 100, within(1.0, 100_000.0);
    }
}

/// The registration of `random`.
pub fn plugins() -> Vec<Plugin> {
    let info = PluginInfo::new(
        "random",
        StageKind::Selector,
        "a target strand seeded uniformly in the aligned target mask, combed from its own root \
         (the paper's baseline)",
        env!("CARGO_PKG_VERSION"),
    );
    vec![Plugin::new::<RandomOptions, dyn StrandSelector>(
        info,
        Factory::Selector,
        |options, _ctx| Ok(Box::new(RandomSelector::new(options))),
    )]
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
        let target = &input.hair.target;
        let mask = target.mask;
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
                let Some(strand) = target
                    .field
                    .trace(seed, mask, input.trace, target.root_hint)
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

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{
        CurrentAndTarget, CurrentStrand, DifferenceMap, Grid, HairView, Mask, MismatchRule,
        OrientationField, RootHint, Strand, TraceParams,
    };

    const W: usize = 120;
    const H: usize = 100;

    fn run(mask: &Mask, count: usize, seed: u64) -> Result<Vec<Selection>, StageError> {
        // target hair hangs straight down inside a band; the current field is irrelevant
        let target = OrientationField {
            angle: Grid::new(W, H, std::f32::consts::FRAC_PI_2),
            confidence: Grid::new(W, H, 1.0),
            directed: false,
        };
        let current = OrientationField::empty(W, H, false);
        let full: Mask = Grid::new(W, H, true);
        let difference = DifferenceMap::compute(&current, &full, &target, mask, MismatchRule::Max);
        // a candidate that the baseline must ignore
        let candidates = vec![CurrentStrand {
            strand: Strand::new(vec![Vec2::new(5.0, 5.0), Vec2::new(5.0, 50.0)]),
            region: 0,
            region_score: 1.0,
        }];
        let trace = TraceParams::default();
        let input = SelectionInput {
            hair: CurrentAndTarget {
                current: HairView::new(&current, &full, &RootHint::Up),
                target: HairView::new(&target, mask, &RootHint::Up),
                difference: &difference,
            },
            regions: &full,
            candidates: &candidates,
            count,
            seed,
            trace: &trace,
        };
        RandomSelector::new(RandomOptions::default()).select(&input)
    }

    fn band() -> Mask {
        Grid::from_fn(W, H, |x, y| (40..90).contains(&x) && (20..80).contains(&y))
    }

    #[test]
    fn reproducible_by_seed_and_different_across_seeds() {
        let a = run(&band(), 3, 11).unwrap();
        assert_eq!(a, run(&band(), 3, 11).unwrap());
        let b = run(&band(), 3, 12).unwrap();
        assert_ne!(a, b);
        assert_eq!(a.len(), 3);
        let roots: Vec<_> = a.iter().map(|s| s.root).collect();
        assert!(roots[0] != roots[1] && roots[1] != roots[2]);
    }

    #[test]
    fn strands_lie_in_the_target_mask_and_are_combed_from_their_own_root() {
        let mask = band();
        let selections = run(&mask, 20, 5).unwrap();
        assert_eq!(selections.len(), 20);
        for s in &selections {
            assert_eq!(s.region, None);
            assert_eq!(s.cluster_size, 1);
            assert!(!s.fallback);
            assert_eq!(s.root, s.path.points[0]);
            // whole strands, root at the band's top (hair hangs from y = 20)
            assert!((s.root.y - 20.0).abs() <= 2.5, "root {}", s.root);
            assert!((s.path.tip().unwrap().y - 79.0).abs() <= 2.5);
            assert!(s.path.points.iter().all(|p| *mask.at(*p).unwrap()));
        }
        // spread over the band, not stuck near the ignored candidate
        let xs: Vec<f64> = selections.iter().map(|s| s.root.x).collect();
        let (lo, hi) = xs
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &x| (a.min(x), b.max(x)));
        assert!(lo < 55.0 && hi > 75.0, "{lo}..{hi}");
    }

    #[test]
    fn an_empty_target_mask_is_an_input_error() {
        let none: Mask = Grid::new(W, H, false);
        match run(&none, 1, 0) {
            Err(StageError::Input(m)) => assert!(m.contains("target mask"), "{m}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn options_are_strict_and_range_checked() {
        let p = &plugins()[0];
        assert_eq!(p.info.name, "random");
        let zero: toml::Table = toml::from_str("attempts = 0").unwrap();
        assert!(
            matches!((p.validate)(&zero), Err(StageError::Options { key, .. }) if key == "attempts")
        );
        let unknown: toml::Table = toml::from_str("tries = 3").unwrap();
        assert!((p.validate)(&unknown).is_err());
        assert!((p.validate)(&toml::Table::new()).is_ok());
        let t: toml::Table = toml::from_str("attempts = 100").unwrap();
        let parsed: RandomOptions = hairloop_api::parse_options(&t).unwrap();
        assert_eq!(parsed, RandomOptions::default());
    }
}
