//! Strand selector `root-centric` (paper §III-C-2, eq. 5; docs/design.md §3).
//!
//! For a current strand's root `p_root`: target strands are seeded on the aligned target
//! field within a radius of `p_root` and traced tipward; each becomes a feature (end point,
//! unit direction end − root), standardised; DBSCAN groups them; the largest cluster's
//! strands, resampled to equal point counts, are averaged pointwise into the representative
//! strand `S_rep`. Without a cluster the nearest target strand is used and the selection is
//! marked as a fallback.

pub mod dbscan;

use hairloop_api::options::{above, within};
use hairloop_api::{
    derive_seed, CurrentStrand, Factory, Plugin, PluginInfo, Selection, SelectionInput, StageError,
    StageKind, Strand, StrandSelector, Vec2,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Smallest spread used when standardising end points, pixels: parallel strands whose ends
/// coincide must not be split by rounding noise.
const POSITION_SPREAD_FLOOR_PX: f64 = 1.0;
/// Smallest spread used when standardising unit directions.
const DIRECTION_SPREAD_FLOOR: f64 = 0.05;

hairloop_api::options! {
    /// Options of selector `root-centric`.
    pub struct RootCentricOptions {
        /// target strands are seeded within this distance of the current root, pixels
        seed_radius_px: f64 = 15.0, above(0.0, 1000.0);
        /// seeds drawn per radius tried
        seeds: usize = 48, within(1.0, 10_000.0);
        /// weight of the standardised direction against the standardised end point
        direction_weight: f64 = 1.0, within(0.0, 100.0);
        /// DBSCAN neighbourhood radius, standardised feature units
        eps: f64 = 0.5, within(1e-6, 100.0);
        /// DBSCAN core size, the point itself included
        min_points: usize = 5, within(1.0, 10_000.0);
        /// times the radius doubles while fewer than min_points strands are found (e.g. no target hair right at the root)
        radius_doublings: usize = 2, within(0.0, 8.0);
        /// current strands of a region tried per stroke; the one whose path crosses the most difference is combed
        candidates_per_stroke: usize = 4, within(1.0, 1000.0);
    }
}

/// The registration of `root-centric`.
pub fn plugins() -> Vec<Plugin> {
    let info = PluginInfo::new(
        "root-centric",
        StageKind::Selector,
        "target strands seeded at the current root, DBSCAN, mean of the largest cluster (paper \
         §III-C-2)",
        env!("CARGO_PKG_VERSION"),
    );
    vec![Plugin::new::<RootCentricOptions, dyn StrandSelector>(
        info,
        Factory::Selector,
        |options, _ctx| Ok(Box::new(RootCentric::new(options))),
    )]
}

/// The selector.
#[derive(Clone, Debug)]
pub struct RootCentric {
    options: RootCentricOptions,
}

impl RootCentric {
    pub fn new(options: RootCentricOptions) -> Self {
        RootCentric { options }
    }

    /// The selection for one current strand, `None` when no target strand could be traced
    /// near its root.
    pub fn select_for(
        &self,
        input: &SelectionInput<'_>,
        current: &CurrentStrand,
        rng: &mut ChaCha8Rng,
    ) -> Option<Selection> {
        let p_root = current.strand.root()?;
        let strands = self.seed_target_strands(input, p_root, rng);
        if strands.is_empty() {
            return None;
        }
        let features = self.features(&strands);
        let labels = dbscan::dbscan(&features, self.options.eps, self.options.min_points);
        let largest = largest_cluster(&labels);
        let spacing = input.trace.spacing_px;
        let (path, cluster, fallback) = match largest {
            Some(c) => {
                let members: Vec<Strand> = strands
                    .iter()
                    .zip(&labels)
                    .filter(|(_, l)| **l == Some(c))
                    .map(|(s, _)| s.clone())
                    .collect();
                let mut lengths: Vec<f64> = members.iter().map(Strand::length).collect();
                lengths.sort_by(f64::total_cmp);
                let median = lengths[lengths.len() / 2];
                let n = ((median / spacing).round() as usize + 1).max(2);
                let rep = Strand::mean(&members, n)?;
                (rep, members, false)
            }
            None => {
                let nearest = strands
                    .iter()
                    .min_by(|a, b| {
                        let da = (a.points[0] - p_root).norm();
                        let db = (b.points[0] - p_root).norm();
                        da.total_cmp(&db)
                    })?
                    .clone();
                (nearest.clone(), vec![nearest], true)
            }
        };
        Some(Selection {
            root: p_root,
            path,
            region: Some(current.region),
            cluster_size: cluster.len(),
            fallback,
            considered: strands,
            cluster,
        })
    }

    /// Target strands from seeds uniform in a disk around `p_root`, traced tipward from the
    /// seed; the disk grows while too few are found.
    fn seed_target_strands(
        &self,
        input: &SelectionInput<'_>,
        p_root: Vec2,
        rng: &mut ChaCha8Rng,
    ) -> Vec<Strand> {
        let mut strands = Vec::new();
        let mut radius = self.options.seed_radius_px;
        for _ in 0..=self.options.radius_doublings {
            for _ in 0..self.options.seeds {
                // uniform in the disk: radius ∝ √u
                let r = radius * rng.gen::<f64>().sqrt();
                let a = std::f64::consts::TAU * rng.gen::<f64>();
                let seed = p_root + Vec2::new(a.cos(), a.sin()) * r;
                let target = &input.hair.target;
                if !matches!(target.mask.at(seed), Some(true)) {
                    continue;
                }
                if let Some(s) =
                    target
                        .field
                        .trace_tipward(seed, target.mask, input.trace, target.root_hint)
                {
                    strands.push(s);
                }
            }
            if strands.len() >= self.options.min_points {
                break;
            }
            radius *= 2.0;
        }
        strands
    }

    /// (end x, end y, w·ux, w·uy): end points and unit directions each standardised as a group
    /// (centred, divided by their RMS spread), so neither the image scale nor a bundle's
    /// elongation decides the clustering; `w` then weighs direction against position.
    fn features(&self, strands: &[Strand]) -> Vec<[f64; 4]> {
        let ends: Vec<Vec2> = strands
            .iter()
            .map(|s| s.tip().unwrap_or_default())
            .collect();
        let dirs: Vec<Vec2> = strands
            .iter()
            .zip(&ends)
            .map(|(s, e)| {
                let d = e - s.points[0];
                if d.norm() > 1e-9 {
                    d.normalize()
                } else {
                    Vec2::zeros()
                }
            })
            .collect();
        let ends = standardise(&ends, POSITION_SPREAD_FLOOR_PX);
        let dirs = standardise(&dirs, DIRECTION_SPREAD_FLOOR);
        let w = self.options.direction_weight;
        ends.iter()
            .zip(&dirs)
            .map(|(e, d)| [e.x, e.y, w * d.x, w * d.y])
            .collect()
    }
}

fn standardise(v: &[Vec2], floor: f64) -> Vec<Vec2> {
    let n = v.len().max(1) as f64;
    let mean = v.iter().fold(Vec2::zeros(), |a, p| a + p) / n;
    let spread = (v.iter().map(|p| (p - mean).norm_squared()).sum::<f64>() / n).sqrt();
    let scale = spread.max(floor);
    v.iter().map(|p| (p - mean) / scale).collect()
}

/// The cluster with the most members; ties go to the one found first.
fn largest_cluster(labels: &[Option<usize>]) -> Option<usize> {
    let count = labels.iter().flatten().max().map_or(0, |m| m + 1);
    let mut sizes = vec![0usize; count];
    for l in labels.iter().flatten() {
        sizes[*l] += 1;
    }
    (0..count).fold(None, |best: Option<usize>, c| match best {
        Some(b) if sizes[b] >= sizes[c] => Some(b),
        _ => Some(c),
    })
}

impl StrandSelector for RootCentric {
    /// One selection per stroke wanted: the best candidate of each region in rank order first,
    /// then further candidates; candidates with no target strand near their root are skipped.
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(input.seed, "root-centric"));
        // candidates grouped by region, in rank order (the planner lists them so)
        let mut groups: Vec<(usize, Vec<usize>)> = Vec::new();
        for (i, c) in input.candidates.iter().enumerate() {
            match groups.iter_mut().find(|(r, _)| *r == c.region) {
                Some((_, members)) => members.push(i),
                None => groups.push((c.region, vec![i])),
            }
        }
        let mut used = vec![false; input.candidates.len()];
        let mut out = Vec::new();
        // one stroke per region in rank order, then round again while strokes are wanted
        while out.len() < input.count {
            let before = out.len();
            for (_, members) in &groups {
                if out.len() >= input.count {
                    break;
                }
                let mut best: Option<(f64, usize, Selection)> = None;
                let unused: Vec<usize> = members
                    .iter()
                    .copied()
                    .filter(|&i| !used[i])
                    .take(self.options.candidates_per_stroke)
                    .collect();
                for i in unused {
                    let Some(s) = self.select_for(input, &input.candidates[i], &mut rng) else {
                        used[i] = true; // no target hair near its root: never useful
                        continue;
                    };
                    let covered = coverage(&s, input);
                    let better = match &best {
                        Some((c, _, _)) => covered > *c,
                        None => true,
                    };
                    if better {
                        best = Some((covered, i, s));
                    }
                }
                if let Some((_, i, s)) = best {
                    used[i] = true;
                    out.push(s);
                }
            }
            if out.len() == before {
                break; // every candidate used or useless
            }
        }
        Ok(out)
    }
}

/// Summed difference under the stroke's path (moved to start at the root, as the planner
/// combs it): how much of what differs the stroke would comb.
fn coverage(s: &Selection, input: &SelectionInput<'_>) -> f64 {
    let Some(first) = s.path.root() else {
        return 0.0;
    };
    let shift = s.root - first;
    s.path
        .points
        .iter()
        .filter_map(|p| input.hair.difference.values.at(p + shift))
        .filter(|v| v.is_finite())
        .map(|&v| v as f64)
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{
        CurrentAndTarget, DifferenceMap, Grid, HairView, Mask, MismatchRule, OrientationField,
        RootHint, TraceParams,
    };
    use std::f32::consts::PI;

    const W: usize = 200;
    const H: usize = 200;

    fn field(directed: bool, angle: impl Fn(usize, usize) -> f32) -> OrientationField {
        OrientationField {
            angle: Grid::from_fn(W, H, angle),
            confidence: Grid::new(W, H, 1.0),
            directed,
        }
    }

    fn candidate(root: Vec2, region: usize) -> CurrentStrand {
        CurrentStrand {
            strand: Strand::new(vec![root, root + Vec2::new(0.0, 30.0)]),
            region,
            region_score: 1.0,
        }
    }

    /// Runs the selector on `target` for current strands rooted at `roots`.
    fn select(
        options: RootCentricOptions,
        target: &OrientationField,
        roots: &[(Vec2, usize)],
        count: usize,
        seed: u64,
    ) -> Vec<Selection> {
        let mask: Mask = Grid::new(W, H, true);
        let current = field(false, |_, _| 0.0);
        let difference = DifferenceMap::compute(&current, &mask, target, &mask, MismatchRule::Max);
        let candidates: Vec<CurrentStrand> = roots
            .iter()
            .map(|&(r, region)| candidate(r, region))
            .collect();
        let trace = TraceParams::default();
        let input = SelectionInput {
            hair: CurrentAndTarget {
                current: HairView::new(&current, &mask, &RootHint::Up),
                target: HairView::new(target, &mask, &RootHint::Up),
                difference: &difference,
            },
            regions: &mask,
            candidates: &candidates,
            count,
            seed,
            trace: &trace,
            lab: None,
        };
        RootCentric::new(options).select(&input).unwrap()
    }

    fn direction(s: &Strand) -> Vec2 {
        (s.tip().unwrap() - s.root().unwrap()).normalize()
    }

    #[test]
    fn constant_field_gives_a_representative_along_it() {
        let theta = PI / 3.0;
        let target = field(false, |_, _| theta);
        let root = Vec2::new(60.0, 40.0);
        let s = select(RootCentricOptions::default(), &target, &[(root, 0)], 1, 1);
        assert_eq!(s.len(), 1);
        let s = &s[0];
        assert!(!s.fallback);
        assert_eq!(s.root, root);
        assert_eq!(s.region, Some(0));
        // nearly every strand seeded joins the one cluster
        assert!(
            s.cluster_size * 10 >= s.considered.len() * 9,
            "{} of {}",
            s.cluster_size,
            s.considered.len()
        );
        let want = Vec2::new((theta as f64).cos(), (theta as f64).sin());
        let got = direction(&s.path);
        assert!(got.dot(&want) > (0.02f64).cos(), "direction {got}");
        // it starts where the comb engages: within the seed radius of the root
        assert!((s.path.root().unwrap() - root).norm() <= 15.0);
        assert!(s.path.length() > 100.0);
    }

    #[test]
    fn the_larger_of_two_bundles_is_chosen() {
        let down = Vec2::new(0.0, 1.0);
        let down_right = Vec2::new(1.0, 1.0).normalize();
        let root = Vec2::new(60.0, 40.0);
        for (boundary, want) in [(66usize, down), (54usize, down_right)] {
            // directed: left of the boundary hair grows down, right of it down-right
            let target = field(true, |x, _| if x < boundary { PI / 2.0 } else { PI / 4.0 });
            let s = &select(RootCentricOptions::default(), &target, &[(root, 0)], 1, 3)[0];
            assert!(!s.fallback);
            assert!(
                s.cluster_size * 2 > s.considered.len(),
                "{} of {}",
                s.cluster_size,
                s.considered.len()
            );
            let got = direction(&s.path);
            assert!(
                got.dot(&want) > 0.99,
                "boundary {boundary}: direction {got}"
            );
            for m in &s.cluster {
                assert!(direction(m).dot(&want) > 0.95);
            }
        }
    }

    #[test]
    fn no_cluster_falls_back_to_the_nearest_target_strand() {
        let target = field(false, |_, _| PI / 2.0);
        let root = Vec2::new(100.0, 30.0);
        let options = RootCentricOptions {
            min_points: 1000, // more than could ever be seeded: no core point
            radius_doublings: 0,
            ..RootCentricOptions::default()
        };
        let s = &select(options, &target, &[(root, 2)], 1, 5)[0];
        assert!(s.fallback);
        assert_eq!(s.cluster_size, 1);
        let nearest = s
            .considered
            .iter()
            .map(|t| (t.points[0] - root).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(((s.path.points[0] - root).norm() - nearest).abs() < 1e-12);
    }

    #[test]
    fn one_stroke_per_region_first_and_replayable_by_seed() {
        let target = field(false, |x, _| if x < 100 { 1.2 } else { 1.9 });
        let roots = [
            (Vec2::new(40.0, 30.0), 0),
            (Vec2::new(45.0, 30.0), 0),
            (Vec2::new(160.0, 30.0), 1),
        ];
        let a = select(RootCentricOptions::default(), &target, &roots, 2, 9);
        assert_eq!(
            a.iter().map(|s| s.region).collect::<Vec<_>>(),
            vec![Some(0), Some(1)]
        );
        assert_eq!(a[1].root, roots[2].0);
        let b = select(RootCentricOptions::default(), &target, &roots, 2, 9);
        assert_eq!(a, b);
        let three = select(RootCentricOptions::default(), &target, &roots, 3, 9);
        assert_eq!(three[2].root, roots[1].0);
    }

    #[test]
    fn the_candidate_whose_path_crosses_most_difference_is_combed() {
        let target = field(false, |_, _| PI / 2.0);
        let current = field(false, |_, _| 0.0);
        let mask: Mask = Grid::new(W, H, true);
        // differences only on the left half
        let difference = DifferenceMap {
            values: Grid::from_fn(W, H, |x, _| if x < 100 { 1.0 } else { 0.0 }),
            score: 0.5,
            directed: false,
            mismatched: 0,
        };
        let right = Vec2::new(160.0, 30.0);
        let left = Vec2::new(40.0, 30.0);
        let candidates = vec![candidate(right, 0), candidate(left, 0)];
        let trace = TraceParams::default();
        let input = SelectionInput {
            hair: CurrentAndTarget {
                current: HairView::new(&current, &mask, &RootHint::Up),
                target: HairView::new(&target, &mask, &RootHint::Up),
                difference: &difference,
            },
            regions: &mask,
            candidates: &candidates,
            count: 1,
            seed: 4,
            trace: &trace,
            lab: None,
        };
        let chosen = RootCentric::new(RootCentricOptions::default())
            .select(&input)
            .unwrap();
        assert_eq!(chosen[0].root, left);
        let first_only = RootCentricOptions {
            candidates_per_stroke: 1,
            ..RootCentricOptions::default()
        };
        let chosen = RootCentric::new(first_only).select(&input).unwrap();
        assert_eq!(chosen[0].root, right);
    }

    #[test]
    fn no_target_hair_near_the_root_selects_nothing() {
        let mask_left: Mask = Grid::from_fn(W, H, |x, _| x < 20);
        let target = field(false, |_, _| PI / 2.0);
        let current = field(false, |_, _| 0.0);
        let full: Mask = Grid::new(W, H, true);
        let difference =
            DifferenceMap::compute(&current, &full, &target, &mask_left, MismatchRule::Max);
        let candidates = vec![candidate(Vec2::new(150.0, 100.0), 0)];
        let trace = TraceParams::default();
        let input = SelectionInput {
            hair: CurrentAndTarget {
                current: HairView::new(&current, &full, &RootHint::Up),
                target: HairView::new(&target, &mask_left, &RootHint::Up),
                difference: &difference,
            },
            regions: &full,
            candidates: &candidates,
            count: 1,
            seed: 0,
            trace: &trace,
            lab: None,
        };
        // radius 15 → 30 → 60 never reaches x < 20 from x = 150
        assert!(RootCentric::new(RootCentricOptions::default())
            .select(&input)
            .unwrap()
            .is_empty());
    }

    #[test]
    fn options_are_strict_and_range_checked() {
        let p = &plugins()[0];
        assert_eq!(p.info.name, "root-centric");
        assert_eq!(p.info.kind, StageKind::Selector);
        assert_eq!(p.info.options.len(), 7);
        let ok: toml::Table = toml::from_str("eps = 0.8\nmin_points = 4").unwrap();
        assert!((p.validate)(&ok).is_ok());
        let unknown: toml::Table = toml::from_str("epsilon = 0.8").unwrap();
        assert!(matches!(
            (p.validate)(&unknown),
            Err(StageError::Options { .. })
        ));
        let range: toml::Table = toml::from_str("eps = -1.0").unwrap();
        match (p.validate)(&range) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "eps"),
            other => panic!("{other:?}"),
        }
        let wrong_type: toml::Table = toml::from_str("seeds = \"many\"").unwrap();
        match (p.validate)(&wrong_type) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "seeds"),
            other => panic!("{other:?}"),
        }
        let Factory::Selector(make) = &p.factory else {
            panic!("not a selector")
        };
        assert!(make(&ok, &hairloop_api::StageContext::detached(1)).is_ok());
        assert!(make(&range, &hairloop_api::StageContext::detached(1)).is_err());
        // every documented default is the real default
        for doc in &p.info.options {
            let t: toml::Table = toml::from_str(&format!("{} = {}", doc.key, doc.default)).unwrap();
            let parsed: RootCentricOptions = hairloop_api::parse_options(&t).unwrap();
            assert_eq!(parsed, RootCentricOptions::default(), "{}", doc.key);
        }
    }
}
