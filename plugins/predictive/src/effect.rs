//! The model of a comb stroke's effect on the perceived difference: hair under the comb turns
//! toward the stroke's direction, fully at most `amplitude`, less with the distance from the
//! comb's path (a Gaussian of `width_px`) and past the stroke's end (decaying over `tail_px`:
//! combed strands are pulled along beyond where the comb lifts); and hair the target lacks
//! (scored at the mismatch rule's maximum) leaves where the combed strand lay — the current
//! strand from the comb's root — with weight `vacate`, by the same Gaussian.
//!
//! Its parameters are fitted on simulator data by `runner/examples/fit_predictive.rs effect`
//! (model/README.md: the data, the fit, the held-out figures) and read from
//! `model/stroke_effect.json` at build time — never from the simulator at run time.

use hairloop_api::options::within;
use hairloop_api::orientation::{angular_distance, wrap};
use hairloop_api::{Stroke, Vec2};
use std::f32::consts::{PI, TAU};
use std::ops::Range;

hairloop_api::options! {
    /// The stroke-effect model's parameters (defaults: the committed fit).
    pub struct EffectParams {
        /// how far hair under the comb's centre line turns toward the stroke's direction (0 = not at all, 1 = fully)
        amplitude: f64 = fitted().amplitude, within(0.0, 1.0);
        /// Gaussian width of the effect across the comb's path, pixels
        width_px: f64 = fitted().width_px, within(0.5, 100.0);
        /// decay length of the effect past the stroke's end, pixels (0 = none)
        tail_px: f64 = fitted().tail_px, within(0.0, 200.0);
        /// share of the hair the target lacks that leaves from under the combed strand's old place (0 = none, 1 = all)
        vacate: f64 = fitted().vacate, within(0.0, 1.0);
    }
}

/// The committed fit, `model/stroke_effect.json`.
pub fn fitted() -> Fitted {
    serde_json::from_str(include_str!("../model/stroke_effect.json"))
        .expect("model/stroke_effect.json is checked by this crate's tests")
}

/// The parameters as `model/stroke_effect.json` stores them.
#[derive(Clone, Copy, Debug, serde::Deserialize, serde::Serialize, PartialEq)]
pub struct Fitted {
    pub amplitude: f64,
    pub width_px: f64,
    pub tail_px: f64,
    pub vacate: f64,
}

/// One pixel near a stroke: where it lies relative to the comb's path.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Touch {
    /// Row-major pixel index.
    pub pixel: u32,
    /// Distance to the nearest point of the path (or of its extension past the end), px.
    pub distance: f32,
    /// How far past the stroke's end that nearest point lies, px (0 on the stroke).
    pub beyond: f32,
    /// Directed image angle of the comb's travel there, [0, 2π).
    pub heading: f32,
}

impl EffectParams {
    /// How far the hair at `touch` turns toward the comb's heading, in [0, amplitude].
    pub fn weight(&self, touch: &Touch) -> f32 {
        let s = self.width_px as f32;
        let across = (-(touch.distance * touch.distance) / (2.0 * s * s)).exp();
        let past = if touch.beyond > 0.0 {
            if self.tail_px > 0.0 {
                (-touch.beyond / self.tail_px as f32).exp()
            } else {
                0.0
            }
        } else {
            1.0
        };
        self.amplitude as f32 * across * past
    }

    /// How much of the hair at `touch` (of the combed strand's old place) leaves, in [0, vacate].
    pub fn vacated(&self, touch: &Touch) -> f32 {
        let s = self.width_px as f32;
        self.vacate as f32 * (-(touch.distance * touch.distance) / (2.0 * s * s)).exp()
    }

    /// Pixels are visited this far from the path: 3 widths.
    pub fn reach_px(&self) -> f64 {
        3.0 * self.width_px
    }

    /// The path is extended this far past its end: 3 decay lengths.
    pub fn tail_reach_px(&self) -> f64 {
        3.0 * self.tail_px
    }
}

/// The orientation `angle` at a pixel becomes after turning by `weight` toward `heading`:
/// unit vectors blended (doubled angles when `directed` is false, so θ and θ + π agree).
pub fn turned(angle: f32, heading: f32, weight: f32, directed: bool) -> f32 {
    let k = if directed { 1.0 } else { 2.0 };
    let (a, h) = (angle * k, heading * k);
    let x = (1.0 - weight) * a.cos() + weight * h.cos();
    let y = (1.0 - weight) * a.sin() + weight * h.sin();
    if x.abs() + y.abs() < 1e-6 {
        return angle; // opposite and equal: no direction wins
    }
    let period = if directed { TAU } else { PI };
    wrap(y.atan2(x) / k, period)
}

/// The pixels a footprint may touch: those whose prediction can matter (the scored pixels of
/// a frame), listed once so that a footprint visits only them.
#[derive(Clone, Debug)]
pub struct Pixels {
    width: usize,
    height: usize,
    /// Row-major indices, ascending.
    list: Vec<u32>,
    /// Row y's pixels are `list[row_start[y]..row_start[y + 1]]`.
    row_start: Vec<usize>,
}

impl Pixels {
    /// The pixels where `mask` (row-major, `width` × `height`) is true.
    pub fn of(mask: &[bool], width: usize, height: usize) -> Pixels {
        assert_eq!(mask.len(), width * height, "mask of the frame's size");
        let list: Vec<u32> = (0..mask.len() as u32)
            .filter(|&i| mask[i as usize])
            .collect();
        let row_start = (0..=height)
            .map(|y| list.partition_point(|&i| (i as usize) < y * width))
            .collect();
        Pixels {
            width,
            height,
            list,
            row_start,
        }
    }

    /// Every pixel of a `width` × `height` frame.
    pub fn all(width: usize, height: usize) -> Pixels {
        Pixels::of(&vec![true; width * height], width, height)
    }

    /// Row `y`'s listed pixels with x in `x0..=x1`.
    fn row(&self, y: usize, x0: usize, x1: usize) -> &[u32] {
        let row = &self.list[self.row_start[y]..self.row_start[y + 1]];
        let base = (y * self.width) as u32;
        let from = row.partition_point(|&i| i < base + x0 as u32);
        let to = row.partition_point(|&i| i <= base + x1 as u32);
        &row[from..to]
    }
}

/// The listed pixels within `reach` of `stroke`'s path, the path extended straight past its
/// end by `tail_reach`, each with its nearest path point's distance, heading and distance past
/// the end.
///
/// The path is sampled about every pixel; a pixel's touch is its nearest sample (the first of
/// equals), and touches are listed in the order of the first sample within reach of them, then
/// row-major — the order in which painting each sample's disc in turn would first reach them,
/// which sums over a footprint follow.
pub fn footprint(stroke: &Stroke, pixels: &Pixels, reach: f64, tail_reach: f64) -> Vec<Touch> {
    let samples = path_samples(&stroke.path, tail_reach);
    let (width, height) = (pixels.width, pixels.height);
    let r = reach.max(0.0);
    if samples.is_empty() || width == 0 || height == 0 {
        return Vec::new();
    }
    let samples = Samples::new(samples);
    let (lo, hi) = bounds(&samples.points);
    let first_row = (lo.y - r).ceil().max(0.0);
    let last_row = (hi.y + r).floor().min((height - 1) as f64);
    let first_col = (lo.x - r).ceil().max(0.0);
    let last_col = (hi.x + r).floor().min((width - 1) as f64);
    if !(first_row <= last_row && first_col <= last_col) {
        return Vec::new();
    }
    let mut found: Vec<(usize, Touch)> = Vec::new();
    for y in first_row as usize..=last_row as usize {
        // the previous pixel's nearest sample: near this one's, so a tight first bar
        let mut near = None;
        for &i in pixels.row(y, first_col as usize, last_col as usize) {
            let q = Vec2::new((i as usize % width) as f64, y as f64);
            let nearest = samples.nearest(q, r, near);
            near = nearest.map(|(_, k, _)| k);
            if let Some((first, k, d)) = nearest {
                let (_, heading, beyond) = samples.list[k];
                found.push((
                    first,
                    Touch {
                        pixel: i,
                        distance: d,
                        beyond: beyond as f32,
                        heading,
                    },
                ));
            }
        }
    }
    // in the order of the first sample, row-major among equals: a counting sort, `found`
    // being row-major already
    let mut start = vec![0; samples.list.len() + 1];
    for (first, _) in &found {
        start[first + 1] += 1;
    }
    for k in 1..start.len() {
        start[k] += start[k - 1];
    }
    let mut touches = vec![Touch::default(); found.len()];
    for (first, touch) in found {
        touches[start[first]] = touch;
        start[first] += 1;
    }
    touches
}

// Samples are searched in runs of consecutive ones and groups of runs, each in a circle holding
// all of its samples: a pixel's search looks only inside the circles that come near enough.
/// Samples in a run.
const RUN: usize = 8;
/// Runs in a group.
const GROUP: usize = 8;

/// Circles around consecutive chunks of points.
struct Circles {
    centre: Vec<Vec2>,
    radius: Vec<f64>,
}

impl Circles {
    fn of(points: &[Vec2], chunk: usize) -> Circles {
        let mut circles = Circles {
            centre: Vec::new(),
            radius: Vec::new(),
        };
        for chunk in points.chunks(chunk) {
            let (lo, hi) = bounds(chunk);
            let c = (lo + hi) / 2.0;
            let radius = chunk.iter().map(|p| (p - c).norm()).fold(0.0, f64::max);
            circles.centre.push(c);
            // widened so that rounding never puts a point outside its circle
            circles.radius.push(radius * (1.0 + 1e-9) + 1e-9);
        }
        circles
    }

    fn len(&self) -> usize {
        self.radius.len()
    }

    /// Whether circle `j` may hold a point within `bar` of `q`.
    fn may_hold(&self, j: usize, q: Vec2, bar: f64) -> bool {
        let within = bar + self.radius[j];
        (q - self.centre[j]).norm_squared() <= within * within * (1.0 + 1e-9) + 1e-9
    }

    /// The circle among `among` whose centre is nearest to `q`.
    fn nearest(&self, among: Range<usize>, q: Vec2) -> usize {
        let start = among.start;
        among
            .map(|j| (j, (q - self.centre[j]).norm_squared()))
            .fold((start, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
            .0
    }
}

/// The smallest and largest coordinates of non-empty `points`.
fn bounds(points: &[Vec2]) -> (Vec2, Vec2) {
    points[1..]
        .iter()
        .fold((points[0], points[0]), |(lo, hi), p| (lo.inf(p), hi.sup(p)))
}

/// A path's samples (point, heading, distance past the end) with their runs' and groups'
/// circles.
struct Samples {
    list: Vec<(Vec2, f32, f64)>,
    /// the points of `list` again, contiguous: the nearest-sample scans, the hot loop of a
    /// footprint, read only them
    points: Vec<Vec2>,
    runs: Circles,
    groups: Circles,
}

impl Samples {
    fn new(list: Vec<(Vec2, f32, f64)>) -> Samples {
        let points: Vec<Vec2> = list.iter().map(|s| s.0).collect();
        Samples {
            runs: Circles::of(&points, RUN),
            groups: Circles::of(&points, RUN * GROUP),
            list,
            points,
        }
    }

    /// The squared distance from `q` to sample `k` (its square root is the distance).
    fn squared_distance(&self, k: usize, q: Vec2) -> f64 {
        let p = self.points[k];
        (q.x - p.x).powi(2) + (q.y - p.y).powi(2)
    }

    fn of_run(&self, j: usize) -> Range<usize> {
        j * RUN..((j + 1) * RUN).min(self.points.len())
    }

    fn runs_of_group(&self, g: usize) -> Range<usize> {
        g * GROUP..((g + 1) * GROUP).min(self.runs.len())
    }

    /// The runs from run `from` on that may hold a sample within `bar` of `q`, in order.
    fn runs_near(&self, q: Vec2, bar: f64, from: usize) -> impl Iterator<Item = usize> + '_ {
        (from / GROUP..self.groups.len())
            .filter(move |&g| self.groups.may_hold(g, q, bar))
            .flat_map(move |g| self.runs_of_group(g))
            .filter(move |&j| j >= from && self.runs.may_hold(j, q, bar))
    }

    /// For pixel `q`: the first sample within `r` and the nearest one (the first of those
    /// whose distance, as f32, is least) with that distance; `None` when no sample is within
    /// `r`. `near` is a sample near `q` (e.g. the previous pixel's nearest), if known.
    ///
    /// Square roots are taken only where they may decide: the rounded square root is
    /// monotonic, so a sample farther in square is never nearer.
    fn nearest(&self, q: Vec2, r: f64, near: Option<usize>) -> Option<(usize, usize, f32)> {
        let within_r = |k: usize| {
            let d2 = self.squared_distance(k, q);
            d2 <= r * r * (1.0 + 1e-9) + 1e-9 && d2.sqrt() <= r
        };
        let first = self
            .runs_near(q, r, 0)
            .find_map(|j| self.of_run(j).find(|&k| within_r(k)))?;
        // a bar the nearest sample is under
        let near = near.unwrap_or_else(|| {
            // the nearest in the nearest run of the nearest group
            let g = self.groups.nearest(0..self.groups.len(), q);
            let j = self.runs.nearest(self.runs_of_group(g), q);
            let d2 = |k: &usize| self.squared_distance(*k, q);
            self.of_run(j)
                .min_by(|a, b| d2(a).total_cmp(&d2(b)))
                .unwrap_or(first)
        });
        let first_d2 = self.squared_distance(first, q);
        let bar = self.squared_distance(near, q).min(first_d2).sqrt();
        // the nearest so far: `first`, and only later samples can beat it (earlier ones are out
        // of reach, and one of those must not win a tie in f32 with a sample within reach)
        let (mut best, mut best_d, mut best_d2) = (first, first_d2.sqrt() as f32, first_d2);
        // samples as near as the nearest in f32 are within a relative 2⁻²³ of it
        for j in self.runs_near(q, bar * (1.0 + 1e-6) + 1e-9, first / RUN) {
            for k in self.of_run(j).filter(|&k| k > first) {
                let d2 = self.squared_distance(k, q);
                if d2 >= best_d2 {
                    continue;
                }
                let d = d2.sqrt() as f32;
                if d < best_d {
                    (best, best_d, best_d2) = (k, d, d2);
                }
            }
        }
        Some((first, best, best_d))
    }
}

/// Points along the path about every pixel, with the heading there and the distance past the
/// end (0 on the path), then the straight extension.
fn path_samples(path: &[Vec2], tail_reach: f64) -> Vec<(Vec2, f32, f64)> {
    let mut out = Vec::new();
    let heading = |d: Vec2| wrap(d.y.atan2(d.x) as f32, TAU);
    let mut last_dir = None;
    for w in path.windows(2) {
        let d = w[1] - w[0];
        let len = d.norm();
        if len < 1e-9 {
            continue;
        }
        let h = heading(d);
        let n = len.ceil() as usize;
        for k in 0..n {
            out.push((w[0] + d * (k as f64 / n as f64), h, 0.0));
        }
        last_dir = Some(d / len);
    }
    let (Some(end), Some(dir)) = (path.last(), last_dir) else {
        return out;
    };
    let h = heading(dir);
    out.push((*end, h, 0.0));
    let n = tail_reach.max(0.0).ceil() as usize;
    for k in 1..=n {
        out.push((end + dir * k as f64, h, k as f64));
    }
    out
}

/// The predicted change of the summed difference at the touched pixels if the hair there
/// turned as the model says: Σ [d(θ', θ_t) − d(θ, θ_t)] over pixels that are scored
/// (`scored`), where `current` and `target` give θ and θ_t. Negative = better.
pub fn predicted_change(
    params: &EffectParams,
    touches: &[Touch],
    current: &[f32],
    target: &[f32],
    scored: &[bool],
    directed: bool,
) -> f64 {
    touches
        .iter()
        .filter(|t| scored[t.pixel as usize])
        .map(|t| {
            let i = t.pixel as usize;
            let before = angular_distance(current[i], target[i], directed);
            let after = angular_distance(
                turned(current[i], t.heading, params.weight(t), directed),
                target[i],
                directed,
            );
            (after - before) as f64
        })
        .sum()
}

/// The predicted change of the score (the mean of `values` over `scored_px` pixels, now
/// `score`) as hair leaves the `mismatched` pixels (scored; the target has no hair there) near
/// where the combed strand lay (`lay`: the footprint of the current strand from the comb's
/// root): each leaves the mean in part. Negative = better.
pub fn predicted_vacated(
    params: &EffectParams,
    lay: &[Touch],
    values: &[f32],
    mismatched: &[bool],
    score: f64,
    scored_px: f64,
) -> f64 {
    lay.iter()
        .filter(|t| mismatched[t.pixel as usize])
        .map(|t| -(params.vacated(t) as f64) * (values[t.pixel as usize] as f64 - score))
        .sum::<f64>()
        / scored_px.max(1.0)
}

/// Turns the hair at the touched pixels of `current` as the model says (the predicted field
/// after the stroke, for choosing the next one).
pub fn apply(params: &EffectParams, touches: &[Touch], current: &mut [f32], directed: bool) {
    for t in touches {
        let i = t.pixel as usize;
        current[i] = turned(current[i], t.heading, params.weight(t), directed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::Options;

    #[test]
    fn the_committed_fit_is_the_default_and_within_range() {
        let p = EffectParams::default();
        let f = fitted();
        assert_eq!(
            (p.amplitude, p.width_px, p.tail_px),
            (f.amplitude, f.width_px, f.tail_px)
        );
        p.validate().unwrap();
    }

    #[test]
    fn turning_blends_toward_the_heading_on_the_right_scale() {
        // undirected: 170° and 10° are 20° apart through 0, the blend goes that way
        let a = turned(170f32.to_radians(), 10f32.to_radians(), 0.5, false);
        assert!((a.to_degrees() - 0.0).abs() < 0.01 || (a.to_degrees() - 180.0).abs() < 0.01);
        // directed: fully turned is the heading; not turned is itself
        let h = 4.0;
        assert!((turned(1.0, h, 1.0, true) - h).abs() < 1e-5);
        assert!((turned(1.0, h, 0.0, true) - 1.0).abs() < 1e-5);
    }

    #[test]
    fn the_footprint_is_the_band_around_the_path_and_its_tail() {
        // a horizontal stroke from x = 10 to 30 at y = 20, heading 0
        let stroke = Stroke {
            path: (0..=10)
                .map(|i| Vec2::new(10.0 + 2.0 * i as f64, 20.0))
                .collect(),
            ..Stroke::default()
        };
        let t = footprint(&stroke, &Pixels::all(64, 40), 3.0, 5.0);
        let at = |x: usize, y: usize| t.iter().find(|t| t.pixel as usize == y * 64 + x);
        let on = at(20, 20).unwrap();
        assert_eq!((on.distance, on.beyond), (0.0, 0.0));
        assert!(on.heading.abs() < 1e-6);
        assert!((at(20, 23).unwrap().distance - 3.0).abs() < 1e-6);
        assert!(at(20, 24).is_none(), "beyond reach");
        assert_eq!(at(34, 20).unwrap().beyond, 4.0, "on the tail");
        assert!(
            at(38, 20).is_some() && at(39, 20).is_none(),
            "past the tail's reach"
        );
        assert!(at(6, 20).is_none(), "nothing before the start");
        // each pixel once
        let mut px: Vec<u32> = t.iter().map(|t| t.pixel).collect();
        px.sort();
        px.dedup();
        assert_eq!(px.len(), t.len());
    }

    #[test]
    fn the_predicted_change_is_negative_where_the_stroke_goes_the_target_way() {
        let (w, h) = (64, 40);
        let stroke = Stroke {
            path: (0..=20)
                .map(|i| Vec2::new(10.0 + 2.0 * i as f64, 20.0))
                .collect(),
            ..Stroke::default()
        };
        let params = EffectParams {
            amplitude: 0.8,
            width_px: 3.0,
            tail_px: 0.0,
            vacate: 0.5,
        };
        let t = footprint(&stroke, &Pixels::all(w, h), params.reach_px(), 0.0);
        let current = vec![PI / 2.0; w * h]; // hair hangs down
        let scored = vec![true; w * h];
        let toward = predicted_change(&params, &t, &current, &vec![0.0; w * h], &scored, false);
        assert!(toward < -1.0, "{toward}");
        let already = predicted_change(&params, &t, &current, &current, &scored, false);
        assert!(
            already > 1.0,
            "combing across a matching field makes it worse: {already}"
        );
        let mut after = current.clone();
        apply(&params, &t, &mut after, false);
        assert!(
            after[20 * w + 30] < 0.5,
            "turned toward 0: {}",
            after[20 * w + 30]
        );
        assert_eq!(after[2 * w + 30], PI / 2.0, "out of reach");
    }

    /// The footprint's definition, painted sample by sample: each sample's disc in turn, a
    /// pixel taking a sample strictly nearer than its nearest so far.
    fn painted(stroke: &Stroke, w: usize, h: usize, reach: f64, tail_reach: f64) -> Vec<Touch> {
        let mut best = vec![f32::INFINITY; w * h];
        let mut slot = vec![0usize; w * h];
        let mut touches: Vec<Touch> = Vec::new();
        for (p, heading, beyond) in path_samples(&stroke.path, tail_reach) {
            for y in 0..h {
                for x in 0..w {
                    let d = ((x as f64 - p.x).powi(2) + (y as f64 - p.y).powi(2)).sqrt();
                    let i = y * w + x;
                    if d > reach || d as f32 >= best[i] {
                        continue;
                    }
                    let touch = Touch {
                        pixel: i as u32,
                        distance: d as f32,
                        beyond: beyond as f32,
                        heading,
                    };
                    if best[i].is_infinite() {
                        slot[i] = touches.len();
                        touches.push(touch);
                    } else {
                        touches[slot[i]] = touch;
                    }
                    best[i] = d as f32;
                }
            }
        }
        touches
    }

    #[test]
    fn a_sample_out_of_reach_never_wins_a_tie_in_f32_with_one_within() {
        // pixel (0, 0): the first sample is 2 + 1e-8 away (out of reach, 2.0 in f32), the
        // path's end exactly 2.0 (within): the touch is the end's
        let stroke = Stroke {
            path: vec![
                Vec2::new(2.0 + 1e-8, 0.0),
                Vec2::new(4.0, 4.0),
                Vec2::new(0.0, 2.0),
            ],
            ..Stroke::default()
        };
        let touches = footprint(&stroke, &Pixels::all(8, 8), 2.0, 0.0);
        assert_eq!(touches, painted(&stroke, 8, 8, 2.0, 0.0));
        let origin = touches
            .iter()
            .find(|t| t.pixel == 0)
            .expect("(0, 0) is within reach");
        assert!((origin.heading - (-2.0f32).atan2(-4.0).rem_euclid(TAU)).abs() < 1e-6);
    }

    #[test]
    fn the_footprint_is_exactly_the_painted_one_on_the_listed_pixels() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for case in 0..60 {
            // every tenth case (one without the looping drift below) at the committed fit's
            // reach and tail, 48 and 180 px, on a frame large enough to hold the footprint's edge
            let fit_sized = case % 10 == 1;
            let (w, h) = if fit_sized { (240, 200) } else { (90, 70) };
            // wandering paths with 2 px steps, some looping back, some leaving the frame
            let mut p = Vec2::new(rng.gen_range(-10.0..100.0), rng.gen_range(-10.0..80.0));
            let mut angle: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
            let turn = rng.gen_range(0.0..0.4);
            let mut path = vec![p];
            for _ in 0..rng.gen_range(1..60) {
                angle += rng.gen_range(-turn..turn) + if case % 5 == 0 { 0.2 } else { 0.0 };
                let len = if rng.gen_bool(0.1) {
                    rng.gen_range(0.0..0.5)
                } else {
                    2.0
                };
                p += Vec2::new(angle.cos(), angle.sin()) * len;
                path.push(p);
            }
            let stroke = Stroke {
                path,
                ..Stroke::default()
            };
            let reach = if fit_sized {
                48.0
            } else {
                rng.gen_range(0.5..20.0)
            };
            let tail = match fit_sized {
                true => 180.0,
                false if rng.gen_bool(0.5) => rng.gen_range(0.0..30.0),
                false => 0.0,
            };
            let painted = painted(&stroke, w, h, reach, tail);
            assert_eq!(
                footprint(&stroke, &Pixels::all(w, h), reach, tail),
                painted,
                "case {case}"
            );
            // on a subset of pixels: the painted touches there, in the same order
            let mask: Vec<bool> = (0..w * h).map(|_| rng.gen_bool(0.3)).collect();
            let listed: Vec<Touch> = painted
                .into_iter()
                .filter(|t| mask[t.pixel as usize])
                .collect();
            assert_eq!(
                footprint(&stroke, &Pixels::of(&mask, w, h), reach, tail),
                listed,
                "case {case}, subset"
            );
        }
    }
}
