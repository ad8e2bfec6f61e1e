//! The random baselines (docs/design.md §3, "The random baseline"): strand selectors that pick
//! target strands at random, each leaving out a different part of what `root-centric` does, so
//! a comparison can tell which part makes the difference.
//!
//! | selector | where the target strand is seeded | where the comb engages |
//! |---|---|---|
//! | `random` (the paper's baseline as read here) | uniformly in the aligned target mask | the target strand's own root |
//! | `random-in-region` ("where" without "how") | uniformly in the significant-difference regions (on target hair) | the target strand's own root |
//! | `random-at-root` (the literal reading) | uniformly in the aligned target mask | the root of a current strand through a region, as `root-centric` engages |
//!
//! Every strand is traced both ways on the aligned target field, as `root-centric`'s are; the
//! planner turns a selection into a stroke the same way for all of them. Where there is nothing
//! to seed or engage — no target hair inside the regions, no current strand through them — a
//! selector selects nothing and the loop goes on, as `root-centric` does without a region.

use hairloop_api::options::within;
use hairloop_api::{
    derive_seed, Factory, Plugin, PluginInfo, Selection, SelectionInput, StageError, StageKind,
    Strand, StrandSelector, Vec2,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

hairloop_api::options! {
    /// Options of the random selectors (`random`, `random-in-region`, `random-at-root`).
    pub struct RandomOptions {
        /// seeds tried per stroke before giving up on it (a seed fails when its trace is too short or lands on low confidence)
        attempts: usize = 100, within(1.0, 100_000.0);
    }
}

/// Which baseline: where target strands are seeded and where the comb engages.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// Seeded in the aligned target mask, combed from its own root.
    Anywhere,
    /// Seeded in the significant-difference regions' target hair, combed from its own root.
    InRegion,
    /// Seeded in the aligned target mask, combed from a current strand's root.
    AtRoot,
}

impl Variant {
    pub const ALL: [Variant; 3] = [Variant::Anywhere, Variant::InRegion, Variant::AtRoot];

    pub fn name(self) -> &'static str {
        match self {
            Variant::Anywhere => "random",
            Variant::InRegion => "random-in-region",
            Variant::AtRoot => "random-at-root",
        }
    }

    fn description(self) -> &'static str {
        match self {
            Variant::Anywhere => {
                "a target strand seeded uniformly in the aligned target mask, combed from its own \
                 root (the paper's baseline)"
            }
            Variant::InRegion => {
                "a target strand seeded uniformly in the significant-difference regions, combed \
                 from its own root (ablation: where, without root-centric's how)"
            }
            Variant::AtRoot => {
                "a target strand seeded uniformly in the aligned target mask, its shape combed from \
                 a current strand's root (the literal reading of the paper's baseline)"
            }
        }
    }
}

/// The registrations of the three baselines.
pub fn plugins() -> Vec<Plugin> {
    Variant::ALL
        .into_iter()
        .map(|variant| {
            let info = PluginInfo::new(
                variant.name(),
                StageKind::Selector,
                variant.description(),
                env!("CARGO_PKG_VERSION"),
            );
            Plugin::new::<RandomOptions, dyn StrandSelector>(
                info,
                Factory::Selector,
                move |options, _ctx| Ok(Box::new(RandomSelector::new(variant, options))),
            )
        })
        .collect()
}

/// The selector.
#[derive(Clone, Debug)]
pub struct RandomSelector {
    variant: Variant,
    options: RandomOptions,
}

impl RandomSelector {
    pub fn new(variant: Variant, options: RandomOptions) -> Self {
        RandomSelector { variant, options }
    }
}

impl StrandSelector for RandomSelector {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let name = self.variant.name();
        let target = &input.hair.target;
        // seed pixels: target hair, inside the regions for `random-in-region`
        let in_region = |i: usize| self.variant != Variant::InRegion || input.regions.data()[i];
        let hair = target.mask.data();
        let pixels: Vec<usize> = (0..hair.len())
            .filter(|&i| hair[i] && in_region(i))
            .collect();
        if pixels.is_empty() {
            if self.variant == Variant::InRegion && hair.iter().any(|&h| h) {
                // what differs lies where the target has no hair: no target strand to seed
                // there, so nothing to comb (as root-centric with no region), not a failed trial
                return Ok(Vec::new());
            }
            return Err(StageError::input(format!(
                "{name} selector: the aligned target mask has no hair pixel"
            )));
        }
        let roots = match self.variant {
            Variant::AtRoot => current_roots(input),
            Variant::Anywhere | Variant::InRegion => Vec::new(),
        };
        if self.variant == Variant::AtRoot && roots.is_empty() {
            return Ok(Vec::new()); // no current strand to engage: nothing to comb
        }
        let w = target.mask.width();
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(input.seed, name));
        let mut out = Vec::with_capacity(input.count);
        for k in 0..input.count {
            for _ in 0..self.options.attempts {
                // a uniform point of the seed area: a pixel, then a place inside it
                let i = pixels[rng.gen_range(0..pixels.len())];
                let seed = Vec2::new(
                    (i % w) as f64 + rng.gen_range(-0.49..0.49),
                    (i / w) as f64 + rng.gen_range(-0.49..0.49),
                );
                let Some(strand) =
                    target
                        .field
                        .trace(seed, target.mask, input.trace, target.root_hint)
                else {
                    continue;
                };
                let (root, region) = match self.variant {
                    Variant::AtRoot => {
                        let (root, region) = roots[k % roots.len()];
                        (root, Some(region))
                    }
                    Variant::Anywhere | Variant::InRegion => (strand.points[0], None),
                };
                out.push(selection(root, region, strand));
                break;
            }
        }
        Ok(out)
    }
}

fn selection(root: Vec2, region: Option<usize>, strand: Strand) -> Selection {
    Selection {
        root,
        path: strand.clone(),
        region,
        cluster_size: 1,
        fallback: false,
        considered: vec![strand.clone()],
        cluster: vec![strand],
    }
}

/// Roots of the current strands the planner traced, one per region in rank order, then round
/// again: the order `root-centric` engages them in (without its choice among a region's
/// candidates, which looks at the target strands).
fn current_roots(input: &SelectionInput<'_>) -> Vec<(Vec2, usize)> {
    let mut by_region: Vec<(usize, Vec<Vec2>)> = Vec::new();
    for c in input.candidates {
        let Some(root) = c.strand.root() else {
            continue;
        };
        match by_region.iter_mut().find(|(r, _)| *r == c.region) {
            Some((_, roots)) => roots.push(root),
            None => by_region.push((c.region, vec![root])),
        }
    }
    let rounds = by_region.iter().map(|(_, r)| r.len()).max().unwrap_or(0);
    (0..rounds)
        .flat_map(|k| {
            by_region
                .iter()
                .filter_map(move |(region, roots)| roots.get(k).map(|r| (*r, *region)))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{
        CurrentAndTarget, CurrentStrand, DifferenceMap, Grid, HairView, Mask, MismatchRule,
        OrientationField, RootHint, TraceParams,
    };

    const W: usize = 120;
    const H: usize = 100;

    fn candidate(root: (f64, f64), region: usize) -> CurrentStrand {
        let r = Vec2::new(root.0, root.1);
        CurrentStrand {
            strand: Strand::new(vec![r, r + Vec2::new(0.0, 45.0)]),
            region,
            region_score: 1.0,
        }
    }

    fn select(
        variant: Variant,
        mask: &Mask,
        regions: &Mask,
        candidates: &[CurrentStrand],
        count: usize,
        seed: u64,
    ) -> Result<Vec<Selection>, StageError> {
        // target hair hangs straight down inside a band; the current field is irrelevant
        let target = OrientationField {
            angle: Grid::new(W, H, std::f32::consts::FRAC_PI_2),
            confidence: Grid::new(W, H, 1.0),
            directed: false,
        };
        let current = OrientationField::empty(W, H, false);
        let full: Mask = Grid::new(W, H, true);
        let difference = DifferenceMap::compute(&current, &full, &target, mask, MismatchRule::Max);
        let trace = TraceParams::default();
        let input = SelectionInput {
            hair: CurrentAndTarget {
                current: HairView::new(&current, &full, &RootHint::Up),
                target: HairView::new(&target, mask, &RootHint::Up),
                difference: &difference,
            },
            regions,
            candidates,
            count,
            seed,
            trace: &trace,
            lab: None,
        };
        RandomSelector::new(variant, RandomOptions::default()).select(&input)
    }

    /// `random`, with a candidate it must ignore.
    fn run(mask: &Mask, count: usize, seed: u64) -> Result<Vec<Selection>, StageError> {
        let full: Mask = Grid::new(W, H, true);
        let ignored = [candidate((5.0, 5.0), 0)];
        select(Variant::Anywhere, mask, &full, &ignored, count, seed)
    }

    fn band() -> Mask {
        Grid::from_fn(W, H, |x, y| (40..90).contains(&x) && (20..80).contains(&y))
    }

    fn bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
        v.fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)))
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
        let (lo, hi) = bounds(selections.iter().map(|s| s.root.x));
        assert!(lo < 55.0 && hi > 75.0, "{lo}..{hi}");
    }

    #[test]
    fn in_region_seeds_only_where_the_regions_are_and_combs_from_the_strands_own_root() {
        let mask = band();
        let regions: Mask =
            Grid::from_fn(W, H, |x, y| (60..70).contains(&x) && (40..60).contains(&y));
        let ignored = [candidate((5.0, 5.0), 0)];
        let selections = select(Variant::InRegion, &mask, &regions, &ignored, 20, 5).unwrap();
        assert_eq!(selections.len(), 20);
        for s in &selections {
            assert_eq!(s.root, s.path.points[0]);
            assert!((s.root.y - 20.0).abs() <= 2.5, "root {}", s.root);
            // the hair hangs straight down: a strand seeded in the region runs at its x
            let (lo, hi) = bounds(s.path.points.iter().map(|p| p.x));
            assert!(lo >= 59.0 && hi <= 70.0, "{lo}..{hi}");
        }
        let (lo, hi) = bounds(selections.iter().map(|s| s.root.x));
        assert!(lo < 62.0 && hi > 67.0, "spread over the region: {lo}..{hi}");
        // the same seed in the whole mask gives other strands: the regions are what changed
        let anywhere = select(Variant::Anywhere, &mask, &regions, &ignored, 20, 5).unwrap();
        assert_ne!(anywhere, selections);

        // regions with no target hair in them (all that differs is hair the target has not):
        // nothing to seed, so nothing to comb; the trial goes on
        let off_hair: Mask = Grid::from_fn(W, H, |x, _| x < 30);
        assert!(select(Variant::InRegion, &mask, &off_hair, &ignored, 1, 0)
            .unwrap()
            .is_empty());
        // but no target hair at all is still an input error
        let none: Mask = Grid::new(W, H, false);
        match select(Variant::InRegion, &none, &off_hair, &ignored, 1, 0) {
            Err(StageError::Input(m)) => {
                assert!(
                    m.contains("random-in-region") && m.contains("target mask"),
                    "{m}"
                )
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn at_root_combs_a_random_target_shape_from_the_current_roots_region_by_region() {
        let mask = band();
        let full: Mask = Grid::new(W, H, true);
        let candidates = [
            candidate((50.0, 30.0), 0),
            candidate((80.0, 25.0), 1),
            candidate((55.0, 32.0), 0),
        ];
        let selections = select(Variant::AtRoot, &mask, &full, &candidates, 5, 9).unwrap();
        assert_eq!(selections.len(), 5);
        // one root per region in rank order, then round again
        let roots: Vec<(f64, f64, Option<usize>)> = selections
            .iter()
            .map(|s| (s.root.x, s.root.y, s.region))
            .collect();
        assert_eq!(
            roots,
            [
                (50.0, 30.0, Some(0)),
                (80.0, 25.0, Some(1)),
                (55.0, 32.0, Some(0)),
                (50.0, 30.0, Some(0)),
                (80.0, 25.0, Some(1)),
            ]
        );
        for s in &selections {
            // the path is a whole target strand somewhere in the band, not one at the root
            assert!(s.path.points.iter().all(|p| *mask.at(*p).unwrap()));
            assert!((s.path.points[0].y - 20.0).abs() <= 2.5);
        }
        let (lo, hi) = bounds(selections.iter().map(|s| s.path.points[0].x));
        assert!(hi - lo > 5.0, "target strands drawn at random: {lo}..{hi}");
        // no current strand: nothing to engage, nothing selected
        assert!(select(Variant::AtRoot, &mask, &full, &[], 3, 9)
            .unwrap()
            .is_empty());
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
    fn three_baselines_with_the_same_strict_options() {
        let names: Vec<String> = plugins().iter().map(|p| p.info.name.clone()).collect();
        assert_eq!(names, ["random", "random-in-region", "random-at-root"]);
        for p in &plugins() {
            let zero: toml::Table = toml::from_str("attempts = 0").unwrap();
            assert!(
                matches!((p.validate)(&zero), Err(StageError::Options { key, .. }) if key == "attempts")
            );
            let unknown: toml::Table = toml::from_str("tries = 3").unwrap();
            assert!((p.validate)(&unknown).is_err());
            assert!((p.validate)(&toml::Table::new()).is_ok());
        }
        let t: toml::Table = toml::from_str("attempts = 100").unwrap();
        let parsed: RandomOptions = hairloop_api::parse_options(&t).unwrap();
        assert_eq!(parsed, RandomOptions::default());
    }
}
