//! Strand tracing on an orientation field (docs/design.md §3, "Strand tracing").
//!
//! From a seed the field is integrated both ways with a midpoint (RK2) rule. An undirected
//! field's sign is chosen by continuity with the previous step; a directed field's sign is
//! its own (root → tip). Integration stops outside the mask, at low confidence, at a sharp
//! turn, or at the maximum length; the strand is returned root first, resampled at even
//! arc length. With a per-pixel root map from the world, the root is the end the map falls
//! toward (each small step along the trace votes; steps onto another strand do not), and a
//! jump in the map ends the strand at its own root rather than on hair lying over it.

use crate::grid::Mask;
use crate::observation::RootHint;
use crate::options::within;
use crate::orientation::OrientationField;
use crate::strand::Strand;
use crate::Vec2;

crate::options! {
    /// How strands are traced (the `[planning.trace]` table).
    pub struct TraceParams {
        /// integration step, pixels
        step_px: f64 = 2.0, within(0.1, 20.0);
        /// longest strand kept, pixels from the root
        max_length_px: f64 = 250.0, within(1.0, 100_000.0);
        /// shorter traces are discarded, pixels
        min_length_px: f64 = 10.0, within(0.0, 100_000.0);
        /// stop where the field confidence is lower
        min_confidence: f32 = 0.05, within(0.0, 1.0);
        /// stop where the direction turns more than this in one step, radians
        max_turn_rad: f64 = 0.6, within(0.01, std::f64::consts::PI);
        /// spacing of the strand's points, pixels
        spacing_px: f64 = 2.0, within(0.1, 100.0);
    }
    check_together = |p: &TraceParams| {
        crate::options::not_above("min_length_px", p.min_length_px, "max_length_px", p.max_length_px)
    };
}

/// The two halves of a trace, each starting next to the seed.
struct Halves {
    seed: Vec2,
    rootward: Vec<Vec2>,
    tipward: Vec<Vec2>,
}

impl OrientationField {
    /// The strand through `seed`, root first (the root decided by the field's direction when
    /// directed, else by `hint`), resampled every `params.spacing_px`. `None` when the seed is
    /// outside `mask` or the field, has too little confidence, or the trace is shorter than
    /// `params.min_length_px` (also when `mask` and the field differ in size).
    pub fn trace(
        &self,
        seed: Vec2,
        mask: &Mask,
        params: &TraceParams,
        hint: &RootHint,
    ) -> Option<Strand> {
        let halves = self.trace_halves(seed, mask, params, hint, true)?;
        let mut points: Vec<Vec2> = halves.rootward.iter().rev().copied().collect();
        points.push(halves.seed);
        points.extend(halves.tipward);
        finish(truncate(points, params.max_length_px), params)
    }

    /// The part of the strand through `seed` from the seed to the tip (root first = the seed):
    /// target strands that start where the comb will engage. `None` as for [`Self::trace`].
    pub fn trace_tipward(
        &self,
        seed: Vec2,
        mask: &Mask,
        params: &TraceParams,
        hint: &RootHint,
    ) -> Option<Strand> {
        let halves = self.trace_halves(seed, mask, params, hint, false)?;
        let mut points = vec![halves.seed];
        points.extend(halves.tipward);
        finish(points, params)
    }

    /// The halves of the trace through `seed`; the rootward one only when `whole` (a directed
    /// field, or a root map, tells the way to the root without marching all of it).
    fn trace_halves(
        &self,
        seed: Vec2,
        mask: &Mask,
        params: &TraceParams,
        hint: &RootHint,
        whole: bool,
    ) -> Option<Halves> {
        if !self.angle.same_size(mask) || !self.angle.same_size(&self.confidence) {
            return None;
        }
        if !inside(mask, seed) {
            return None;
        }
        let (d0, conf) = self.sample(seed)?;
        if conf < params.min_confidence {
            return None;
        }
        let full = params.max_length_px;
        // sign = +1 marches along d0, −1 against it
        let march =
            |sign: f64, length: f64| self.march(seed, d0 * sign, sign, mask, params, length);
        let end = |half: &[Vec2]| half.last().copied().unwrap_or(seed);
        let (root_sign, mut along, mut against) = if self.directed {
            // the field points root → tip, so marching against it reaches the root
            (-1.0, None, None)
        } else if let RootHint::Map(map) = hint {
            // the map falls toward the root along one strand, but the trace crosses strands
            // lying over each other, whose values are unrelated: each small step votes, jumps
            // do not, and without a majority the ends decide as for geometric hints
            let (a, b) = (march(1.0, full), march(-1.0, full));
            let votes = root_map_votes(map, seed, &a) - root_map_votes(map, seed, &b);
            let rootward_along = match votes.cmp(&0) {
                std::cmp::Ordering::Less => true,
                std::cmp::Ordering::Greater => false,
                std::cmp::Ordering::Equal => hint.is_rootward(&end(&a), &end(&b)),
            };
            (if rootward_along { 1.0 } else { -1.0 }, Some(a), Some(b))
        } else {
            // geometric hints compare the ends, where the difference is largest
            let (a, b) = (march(1.0, full), march(-1.0, full));
            let sign = if hint.is_rootward(&end(&a), &end(&b)) {
                1.0
            } else {
                -1.0
            };
            (sign, Some(a), Some(b))
        };
        let mut half = |sign: f64| {
            let done = if sign > 0.0 {
                along.take()
            } else {
                against.take()
            };
            done.unwrap_or_else(|| march(sign, full))
        };
        let tipward = half(-root_sign);
        let rootward = if whole { half(root_sign) } else { Vec::new() };
        Some(Halves {
            seed,
            rootward: cut_at_root_jump(seed, rootward, hint),
            tipward,
        })
    }

    /// Integrates from `start` (not included) along `dir` until a stop rule fires or
    /// `max_length` is reached. `sign` is +1 along a directed field's growth direction and −1
    /// against it (unused when undirected).
    fn march(
        &self,
        start: Vec2,
        dir: Vec2,
        sign: f64,
        mask: &Mask,
        params: &TraceParams,
        max_length: f64,
    ) -> Vec<Vec2> {
        let h = params.step_px;
        let cos_max_turn = params.max_turn_rad.cos();
        let max_steps = (max_length / h).ceil() as usize;
        let mut points = Vec::new();
        let mut p = start;
        let mut prev = dir;
        for _ in 0..max_steps {
            let Some(d1) = self.step_direction(p, prev, sign, params) else {
                break;
            };
            let mid = p + d1 * (h / 2.0);
            if !inside(mask, mid) {
                break;
            }
            let Some(d2) = self.step_direction(mid, d1, sign, params) else {
                break;
            };
            if d2.dot(&prev) < cos_max_turn {
                break;
            }
            let next = p + d2 * h;
            if !inside(mask, next) {
                break;
            }
            points.push(next);
            p = next;
            prev = d2;
        }
        points
    }

    /// The unit direction at `p` continuing `prev`, or `None` at low confidence.
    fn step_direction(&self, p: Vec2, prev: Vec2, sign: f64, params: &TraceParams) -> Option<Vec2> {
        let (d, conf) = self.sample(p)?;
        if conf < params.min_confidence {
            return None;
        }
        if self.directed {
            // a directed field that reverses under us is a sharp turn, which the caller stops at
            Some(d * sign)
        } else if d.dot(&prev) < 0.0 {
            Some(-d)
        } else {
            Some(d)
        }
    }

    /// Bilinear, confidence-weighted direction and the confidence at a sub-pixel point.
    /// Undirected angles are averaged as doubled-angle vectors so θ and θ + π agree.
    fn sample(&self, p: Vec2) -> Option<(Vec2, f32)> {
        let (w, h) = (self.width(), self.height());
        if w == 0 || h == 0 {
            return None;
        }
        if !(p.x > -0.5 && p.y > -0.5 && p.x < w as f64 - 0.5 && p.y < h as f64 - 0.5) {
            return None;
        }
        let x = p.x.clamp(0.0, (w - 1) as f64);
        let y = p.y.clamp(0.0, (h - 1) as f64);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let x1 = (x0 + 1).min(w - 1);
        let y1 = (y0 + 1).min(h - 1);
        let factor = if self.directed { 1.0 } else { 2.0 };
        let mut sum = Vec2::zeros();
        let mut conf = 0.0f64;
        for (cx, cy, weight) in [
            (x0, y0, (1.0 - fx) * (1.0 - fy)),
            (x1, y0, fx * (1.0 - fy)),
            (x0, y1, (1.0 - fx) * fy),
            (x1, y1, fx * fy),
        ] {
            if weight <= 0.0 {
                continue;
            }
            let c = self.confidence[(cx, cy)] as f64;
            let a = self.angle[(cx, cy)] as f64 * factor;
            if !(c.is_finite() && a.is_finite()) {
                continue;
            }
            conf += weight * c;
            let (sin, cos) = a.sin_cos();
            sum += Vec2::new(cos, sin) * (weight * c.max(0.0));
        }
        if sum.norm() < 1e-9 {
            return None;
        }
        let angle = sum.y.atan2(sum.x) / factor;
        Some((Vec2::new(angle.cos(), angle.sin()), conf as f32))
    }
}

/// A step whose root-map change exceeds this many times the half's median change has
/// crossed onto another strand, and does not vote.
const ROOT_MAP_STEP_FACTOR: f32 = 3.0;

/// Along `half` (marched from `seed`): the steps where the root map rises minus those where
/// it falls, counting only steps on one strand (no larger than a few median steps).
fn root_map_votes(map: &crate::grid::Grid<f32>, seed: Vec2, half: &[Vec2]) -> i64 {
    let value = |p: Vec2| map.at(p).copied().filter(|v| v.is_finite());
    let changes: Vec<f32> = std::iter::once(seed)
        .chain(half.iter().copied())
        .map(value)
        .collect::<Vec<_>>()
        .windows(2)
        .filter_map(|w| Some(w[1]? - w[0]?))
        .collect();
    let mut sizes: Vec<f32> = changes.iter().map(|c| c.abs()).collect();
    if sizes.is_empty() {
        return 0;
    }
    let mid = sizes.len() / 2;
    let median = *sizes.select_nth_unstable_by(mid, f32::total_cmp).1;
    let limit = ROOT_MAP_STEP_FACTOR * median;
    changes
        .iter()
        .filter(|c| c.abs() <= limit && **c != 0.0)
        .map(|c| if *c > 0.0 { 1 } else { -1 })
        .sum()
}

/// A rise of the root map this many times the mean step change is a jump onto another strand.
const ROOT_JUMP_FACTOR: f32 = 5.0;

/// With a per-pixel root map ([`RootHint::Map`], e.g. arc length from the root), values fall
/// steadily along the rootward half of one strand; a sudden rise means the trace has left its
/// strand for one lying over its root (crown hair over the fringe's roots, say). The half is
/// cut there, so the root found is the strand's own. Other hints carry no such jumps.
fn cut_at_root_jump(seed: Vec2, points: Vec<Vec2>, hint: &RootHint) -> Vec<Vec2> {
    let RootHint::Map(map) = hint else {
        return points;
    };
    let value = |p: Vec2| map.at(p).copied().filter(|v| v.is_finite());
    let mut prev = value(seed);
    let (mut sum_abs, mut steps) = (0.0f32, 0usize);
    for (i, p) in points.iter().enumerate() {
        let v = value(*p);
        if let (Some(a), Some(b)) = (prev, v) {
            let change = b - a;
            // a few steps first, to know what a normal step looks like
            if steps >= 3 && change > 0.0 && change > ROOT_JUMP_FACTOR * sum_abs / steps as f32 {
                return points[..i].to_vec();
            }
            sum_abs += change.abs();
            steps += 1;
        }
        if v.is_some() {
            prev = v;
        }
    }
    points
}

fn inside(mask: &Mask, p: Vec2) -> bool {
    matches!(mask.at(p), Some(true))
}

/// The polyline cut at arc length `max_len` from its first point.
fn truncate(points: Vec<Vec2>, max_len: f64) -> Vec<Vec2> {
    let mut out = Vec::with_capacity(points.len());
    let mut len = 0.0;
    for (i, &p) in points.iter().enumerate() {
        if i > 0 {
            let prev = points[i - 1];
            let seg = (p - prev).norm();
            if len + seg > max_len {
                if seg > 0.0 {
                    out.push(prev + (p - prev) * ((max_len - len) / seg));
                }
                break;
            }
            len += seg;
        }
        out.push(p);
    }
    out
}

fn finish(points: Vec<Vec2>, params: &TraceParams) -> Option<Strand> {
    let strand = Strand::new(points);
    if strand.points.len() < 2 || strand.length() < params.min_length_px.max(1e-9) {
        return None;
    }
    Some(strand.resample_spacing(params.spacing_px))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;
    use crate::StageError;
    use std::f32::consts::PI;

    fn field(
        w: usize,
        h: usize,
        directed: bool,
        angle: impl Fn(usize, usize) -> f32,
    ) -> OrientationField {
        OrientationField {
            angle: Grid::from_fn(w, h, angle),
            confidence: Grid::new(w, h, 1.0),
            directed,
        }
    }

    #[test]
    fn vertical_field_traces_down_with_the_root_on_top() {
        let f = field(64, 100, false, |_, _| PI / 2.0);
        let mask = Grid::new(64, 100, true);
        let s = f
            .trace(
                Vec2::new(30.0, 50.0),
                &mask,
                &TraceParams::default(),
                &RootHint::Up,
            )
            .unwrap();
        let (root, tip) = (s.root().unwrap(), s.tip().unwrap());
        assert!(root.y < 3.0 && tip.y > 96.0, "root {root} tip {tip}");
        assert!(s.points.iter().all(|p| (p.x - 30.0).abs() < 1e-3));
        // even spacing
        for w in s.points.windows(2) {
            assert!(((w[1] - w[0]).norm() - 2.0).abs() < 0.1);
        }
    }

    #[test]
    fn a_root_map_jump_ends_the_strand_at_its_own_root() {
        let f = field(64, 100, false, |_, _| PI / 2.0);
        let mask = Grid::new(64, 100, true);
        // a fringe strand rooted at y = 50, under crown hair whose arc values are larger
        let arc = Grid::from_fn(64, 100, |_, y| {
            if y >= 50 {
                (y - 50) as f32
            } else {
                y as f32 + 100.0
            }
        });
        let p = TraceParams::default();
        let s = f
            .trace(Vec2::new(30.0, 80.0), &mask, &p, &RootHint::Map(arc))
            .unwrap();
        let root = s.root().unwrap();
        assert!((root.y - 50.0).abs() <= 2.5, "root {root}");
        assert!(s.tip().unwrap().y > 96.0);
        // the geometric hint sees no jump: the root is the top
        let s = f
            .trace(Vec2::new(30.0, 80.0), &mask, &p, &RootHint::Up)
            .unwrap();
        assert!(s.root().unwrap().y < 3.0);
    }

    #[test]
    fn a_root_map_decides_the_root_by_the_steps_along_the_strand_not_one_probe() {
        let f = field(64, 100, false, |_, _| PI / 2.0);
        let mask = Grid::new(64, 100, true);
        // arc length from a root at the top, except a strand lying across rows 86..=93 just
        // below the seed whose own values are near its root (small): one probe ten pixels
        // down would land on it and call "down" rootward
        let arc = Grid::from_fn(64, 100, |_, y| {
            if (86..=93).contains(&y) {
                1.0 + (y - 86) as f32 * 0.1
            } else {
                y as f32
            }
        });
        let s = f
            .trace(
                Vec2::new(30.0, 80.0),
                &mask,
                &TraceParams::default(),
                &RootHint::Map(arc),
            )
            .unwrap();
        let (root, tip) = (s.root().unwrap(), s.tip().unwrap());
        assert!(root.y < 3.0, "root {root}");
        assert!(tip.y > 96.0, "tip {tip}");
    }

    #[test]
    fn tracing_stops_at_the_mask_edge() {
        let f = field(64, 100, false, |_, _| PI / 2.0);
        // hair only between rows 20 and 70
        let mask = Grid::from_fn(64, 100, |_, y| (20..=70).contains(&y));
        let s = f
            .trace(
                Vec2::new(30.0, 40.0),
                &mask,
                &TraceParams::default(),
                &RootHint::Up,
            )
            .unwrap();
        for p in &s.points {
            assert!(*mask.at(*p).unwrap(), "point {p} left the mask");
        }
        let (root, tip) = (s.root().unwrap(), s.tip().unwrap());
        // within one step of each edge
        assert!((root.y - 20.0).abs() <= 2.5, "root {root}");
        assert!((tip.y - 70.0).abs() <= 2.5, "tip {tip}");
    }

    #[test]
    fn directed_field_root_is_upstream_whatever_the_hint() {
        // growth points up (θ = −π/2 ≡ 3π/2): the root is the lower end
        let f = field(40, 80, true, |_, _| 1.5 * PI);
        let mask = Grid::new(40, 80, true);
        let s = f
            .trace(
                Vec2::new(20.0, 40.0),
                &mask,
                &TraceParams::default(),
                &RootHint::Up,
            )
            .unwrap();
        assert!(s.root().unwrap().y > s.tip().unwrap().y);
        let tip_part = f
            .trace_tipward(
                Vec2::new(20.0, 40.0),
                &mask,
                &TraceParams::default(),
                &RootHint::Up,
            )
            .unwrap();
        assert!((tip_part.root().unwrap() - Vec2::new(20.0, 40.0)).norm() < 1e-9);
        assert!(tip_part.tip().unwrap().y < 3.0);
    }

    #[test]
    fn undirected_sign_is_kept_across_the_angle_wrap() {
        // angles alternate between just above 0 and just below π by column parity: the same
        // near-horizontal orientation, written both ways; the trace must not fold back
        let f = field(200, 20, false, |x, _| {
            if x.is_multiple_of(2) {
                0.02
            } else {
                PI - 0.02
            }
        });
        let mask = Grid::new(200, 20, true);
        let s = f
            .trace(
                Vec2::new(100.0, 10.0),
                &mask,
                &TraceParams::default(),
                &RootHint::Toward(Vec2::new(0.0, 10.0)),
            )
            .unwrap();
        assert!(s.root().unwrap().x < 3.0, "{:?}", s.root());
        assert!(s.tip().unwrap().x > 196.0, "{:?}", s.tip());
    }

    #[test]
    fn circular_field_follows_the_circle_and_stops_at_sharp_turns() {
        // tangent field around (50, 50): traced strands stay at their radius
        let c = Vec2::new(50.0, 50.0);
        let f = field(100, 100, false, |x, y| {
            let d = Vec2::new(x as f64, y as f64) - c;
            crate::orientation::wrap((d.y.atan2(d.x) + std::f64::consts::FRAC_PI_2) as f32, PI)
        });
        let mask = Grid::new(100, 100, true);
        let params = TraceParams {
            max_length_px: 100.0,
            ..TraceParams::default()
        };
        let s = f
            .trace(Vec2::new(80.0, 50.0), &mask, &params, &RootHint::Up)
            .unwrap();
        for p in &s.points {
            assert!(((p - c).norm() - 30.0).abs() < 1.0, "drifted to {p}");
        }
        assert!(s.length() <= 100.0 + 1e-6);
        // a field that reverses (vertical then horizontal) is a 90° turn: stop at the seam
        let seam = field(60, 60, false, |_, y| if y < 30 { PI / 2.0 } else { 0.0 });
        let s = seam
            .trace(
                Vec2::new(30.0, 10.0),
                &Grid::new(60, 60, true),
                &params,
                &RootHint::Up,
            )
            .unwrap();
        assert!(s.tip().unwrap().y < 32.0 && (s.tip().unwrap().x - 30.0).abs() < 1.0);
    }

    #[test]
    fn refuses_seeds_outside_low_confidence_and_short_traces() {
        let mut f = field(30, 30, false, |_, _| 0.0);
        let mask = Grid::new(30, 30, true);
        let p = TraceParams::default();
        assert!(f
            .trace(Vec2::new(-5.0, 3.0), &mask, &p, &RootHint::Up)
            .is_none());
        assert!(f
            .trace(
                Vec2::new(5.0, 5.0),
                &Grid::new(30, 30, false),
                &p,
                &RootHint::Up
            )
            .is_none());
        assert!(f
            .trace(
                Vec2::new(5.0, 5.0),
                &Grid::new(10, 10, true),
                &p,
                &RootHint::Up
            )
            .is_none());
        let short = TraceParams {
            min_length_px: 40.0,
            ..p.clone()
        };
        assert!(f
            .trace(Vec2::new(5.0, 5.0), &mask, &short, &RootHint::Up)
            .is_none());
        f.confidence = Grid::new(30, 30, 0.0);
        assert!(f
            .trace(Vec2::new(5.0, 5.0), &mask, &p, &RootHint::Up)
            .is_none());
    }

    #[test]
    fn params_validate_and_name_the_key() {
        assert!(TraceParams::default().validate().is_ok());
        let bad = TraceParams {
            step_px: 0.0,
            ..TraceParams::default()
        };
        match bad.validate() {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "step_px"),
            other => panic!("{other:?}"),
        }
        let bad = TraceParams {
            max_turn_rad: f64::NAN,
            ..TraceParams::default()
        };
        assert!(
            matches!(bad.validate(), Err(StageError::Options { key, .. }) if key == "max_turn_rad")
        );
        let t: toml::Table = toml::from_str("step_px = 1.5").unwrap();
        let p: TraceParams = crate::parse_options(&t).unwrap();
        assert_eq!(p.step_px, 1.5);
        assert_eq!(p.max_length_px, 250.0);
        let t: toml::Table = toml::from_str("stepsize = 1.5").unwrap();
        assert!(crate::parse_options::<TraceParams>(&t).is_err());
        use crate::Options;
        let docs = TraceParams::docs();
        assert_eq!(docs.len(), 6);
        // the f32 default reads as written, not as its f64 widening
        assert_eq!(docs[3].default, "0.05");
        let both = TraceParams {
            min_length_px: 300.0,
            ..TraceParams::default()
        };
        match both.validate() {
            Err(StageError::Options { key, message }) => {
                assert_eq!(key, "min_length_px");
                assert!(
                    message.contains("must not exceed max_length_px (250)"),
                    "{message}"
                );
            }
            other => panic!("{other:?}"),
        }
    }
}
