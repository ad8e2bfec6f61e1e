//! The candidate pool: target paths worth trying for one stroke, each later built into the
//! stroke the pipeline would comb ([`hairloop_api::StrokeLab::stroke`]).
//!
//! Per current strand through a significant region (its root is the paper's `p_root`), most
//! significant first: root-centric's idea without its clustering (the mean of target strands
//! seeded near the root), the target strand from the root itself, the same engaged a third and
//! two thirds down the current strand, the mean turned by ± `turn_deg`, and the mean shortened.
//! Then target strands seeded at random in and around the regions, combed from their own roots,
//! until the pool is full.

use hairloop_api::options::within;
use hairloop_api::{derive_seed, Selection, SelectionInput, Strand, Vec2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

hairloop_api::options! {
    /// How the candidate pool is drawn.
    pub struct PoolOptions {
        /// candidates per stroke (at least this many when the hair allows)
        size: usize = 64, within(1.0, 4096.0);
        /// current strands (roots) whose variations enter the pool, most significant region first
        roots: usize = 6, within(0.0, 1000.0);
        /// target strands are seeded within this distance of a root for its mean path, pixels
        seed_radius_px: f64 = 15.0, within(1.0, 1000.0);
        /// target strands averaged into a root's mean path
        strands_per_root: usize = 12, within(1.0, 1000.0);
        /// the mean path is also tried turned by plus and minus this angle, degrees
        turn_deg: f64 = 20.0, within(0.0, 90.0);
        /// the mean path is also tried cut to this share of its length
        shorter: f64 = 0.6, within(0.05, 1.0);
        /// random target strands are seeded up to this far outside the regions, pixels
        around_px: f64 = 20.0, within(0.0, 1000.0);
    }
}

/// Why a candidate is in the pool (for tests and pictures).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Mean of target strands near a current root.
    RootMean,
    /// The target strand traced from the current root.
    RootStrand,
    /// Engaged further down the current strand.
    LaterStart,
    /// The root mean turned.
    Turned,
    /// The root mean shortened.
    Shorter,
    /// A target strand seeded in or around a region, from its own root.
    Random,
}

/// A candidate and where it came from.
#[derive(Clone, Debug)]
pub struct Candidate {
    pub selection: Selection,
    pub kind: Kind,
}

/// The pool for one planning step, deterministic in `input.seed`.
pub fn candidates(input: &SelectionInput<'_>, o: &PoolOptions) -> Vec<Candidate> {
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(input.seed, "predictive/pool"));
    let mut pool = Vec::new();
    for current in input.candidates.iter().take(o.roots) {
        let strand = &current.strand;
        let Some(root) = strand.root() else { continue };
        let region = Some(current.region);
        let mut add = |path: Strand, root: Vec2, kind: Kind, cluster: usize| {
            if path.points.len() >= 2 {
                let selection = Selection {
                    root,
                    path,
                    region,
                    cluster_size: cluster,
                    ..Selection::default()
                };
                pool.push(Candidate { selection, kind });
            }
        };
        let near = target_strands_near(input, root, o, &mut rng);
        if let Some(mean) = mean_path(&near, input.trace.spacing_px) {
            add(turn(&mean, o.turn_deg), root, Kind::Turned, near.len());
            add(turn(&mean, -o.turn_deg), root, Kind::Turned, near.len());
            add(shorten(&mean, o.shorter), root, Kind::Shorter, near.len());
            add(mean, root, Kind::RootMean, near.len());
        }
        if let Some(s) = tipward(input, root) {
            add(s, root, Kind::RootStrand, 1);
        }
        for share in [1.0 / 3.0, 2.0 / 3.0] {
            let later = point_along(strand, share);
            if let Some(s) = tipward(input, later) {
                add(s, later, Kind::LaterStart, 1);
            }
        }
    }
    fill_with_random(input, o, &mut rng, &mut pool);
    pool
}

fn tipward(input: &SelectionInput<'_>, seed: Vec2) -> Option<Strand> {
    let target = &input.hair.target;
    if !matches!(target.mask.at(seed), Some(true)) {
        return None;
    }
    target
        .field
        .trace_tipward(seed, target.mask, input.trace, target.root_hint)
}

fn target_strands_near(
    input: &SelectionInput<'_>,
    root: Vec2,
    o: &PoolOptions,
    rng: &mut ChaCha8Rng,
) -> Vec<Strand> {
    let mut strands = Vec::new();
    // a few tries per wanted strand: seeds off the target's hair give none
    for _ in 0..o.strands_per_root * 3 {
        if strands.len() == o.strands_per_root {
            break;
        }
        let r = o.seed_radius_px * rng.gen::<f64>().sqrt();
        let a = std::f64::consts::TAU * rng.gen::<f64>();
        if let Some(s) = tipward(input, root + Vec2::new(a.cos(), a.sin()) * r) {
            strands.push(s);
        }
    }
    strands
}

/// The pointwise mean at the median length (paper eq. 5 over all the strands).
fn mean_path(strands: &[Strand], spacing: f64) -> Option<Strand> {
    let mut lengths: Vec<f64> = strands.iter().map(Strand::length).collect();
    lengths.sort_by(f64::total_cmp);
    let median = *lengths.get(lengths.len() / 2)?;
    Strand::mean(
        strands,
        ((median / spacing.max(0.1)).round() as usize + 1).max(2),
    )
}

fn turn(path: &Strand, degrees: f64) -> Strand {
    let Some(origin) = path.root() else {
        return path.clone();
    };
    let (s, c) = degrees.to_radians().sin_cos();
    Strand::new(
        path.points
            .iter()
            .map(|p| {
                let d = p - origin;
                origin + Vec2::new(c * d.x - s * d.y, s * d.x + c * d.y)
            })
            .collect(),
    )
}

fn shorten(path: &Strand, share: f64) -> Strand {
    let keep = path.length() * share;
    let mut out = vec![path.points[0]];
    let mut along = 0.0;
    for w in path.points.windows(2) {
        let len = (w[1] - w[0]).norm();
        if along + len >= keep {
            let t = if len > 0.0 { (keep - along) / len } else { 0.0 };
            out.push(w[0] + (w[1] - w[0]) * t);
            break;
        }
        along += len;
        out.push(w[1]);
    }
    Strand::new(out)
}

fn point_along(strand: &Strand, share: f64) -> Vec2 {
    let n = 64;
    let even = strand.resample(n);
    even.points[((n - 1) as f64 * share).round() as usize]
}

/// Random target strands from pixels in or up to `around_px` outside the regions, combed from
/// their own roots, until the pool has `size` candidates (or the tries run out).
fn fill_with_random(
    input: &SelectionInput<'_>,
    o: &PoolOptions,
    rng: &mut ChaCha8Rng,
    pool: &mut Vec<Candidate>,
) {
    let w = input.regions.width();
    let pixels: Vec<usize> = input
        .regions
        .data()
        .iter()
        .enumerate()
        .filter_map(|(i, &r)| r.then_some(i))
        .collect();
    if pixels.is_empty() {
        return;
    }
    let target = &input.hair.target;
    let mut tries = 0;
    while pool.len() < o.size && tries < o.size * 8 {
        tries += 1;
        let i = pixels[rng.gen_range(0..pixels.len())];
        let r = o.around_px * rng.gen::<f64>().sqrt();
        let a = std::f64::consts::TAU * rng.gen::<f64>();
        let seed = Vec2::new((i % w) as f64, (i / w) as f64) + Vec2::new(a.cos(), a.sin()) * r;
        if !matches!(target.mask.at(seed), Some(true)) {
            continue;
        }
        let Some(strand) = target
            .field
            .trace(seed, target.mask, input.trace, target.root_hint)
        else {
            continue;
        };
        let Some(root) = strand.root() else { continue };
        pool.push(Candidate {
            selection: Selection {
                root,
                path: strand,
                region: None,
                cluster_size: 1,
                ..Selection::default()
            },
            kind: Kind::Random,
        });
    }
}
