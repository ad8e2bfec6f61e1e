//! Orientation fields, the angular distance between them and the paper's difference metric.

use crate::grid::{Grid, Mask};
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;

/// A per-pixel 2D hair orientation with a confidence.
///
/// `angle` follows the crate convention (direction (cos θ, sin θ), y down). An undirected field
/// (`directed == false`, e.g. a Gabor filter bank) holds θ in [0, π); a directed field (root →
/// tip growth direction, e.g. a HairStep strand map) holds θ in [0, 2π). Confidence is in
/// [0, 1]; 0 means "no orientation here" (outside hair, or no response).
#[derive(Clone, Debug, PartialEq)]
pub struct OrientationField {
    pub angle: Grid<f32>,
    pub confidence: Grid<f32>,
    pub directed: bool,
}

impl OrientationField {
    /// A field of zeros (angle 0, confidence 0).
    pub fn empty(width: usize, height: usize, directed: bool) -> Self {
        OrientationField {
            angle: Grid::new(width, height, 0.0),
            confidence: Grid::new(width, height, 0.0),
            directed,
        }
    }

    pub fn width(&self) -> usize {
        self.angle.width()
    }
    pub fn height(&self) -> usize {
        self.angle.height()
    }

    /// The same field with directions folded into [0, π).
    pub fn undirected(&self) -> OrientationField {
        OrientationField {
            angle: self.angle.map(|&a| wrap(a, PI)),
            confidence: self.confidence.clone(),
            directed: false,
        }
    }

    /// Mean [`angular_distance`] (radians) to `truth` over the cells of `over`; directed only
    /// when asked and both fields are directed. `None` when `over` has no cell (or the sizes
    /// differ): an accuracy over nothing is no accuracy.
    pub fn mean_error(&self, truth: &OrientationField, over: &Mask, directed: bool) -> Option<f64> {
        if !self.angle.same_size(over) || !truth.angle.same_size(over) {
            return None;
        }
        let directed = directed && self.directed && truth.directed;
        let (mut sum, mut n) = (0.0f64, 0usize);
        for (i, _) in over.data().iter().enumerate().filter(|(_, &m)| m) {
            sum += angular_distance(self.angle.data()[i], truth.angle.data()[i], directed) as f64;
            n += 1;
        }
        (n > 0).then(|| sum / n as f64)
    }

    /// The field with its orientation-less cells inside `mask` (confidence 0: e.g. the gaps
    /// between strands that a segmentation's closing filled) given their neighbours' orientation,
    /// [`smoothed`](Self::smoothed) over `sigma`; every cell that had a confidence keeps its own
    /// value. A perfect extractor reports the surrounding strands' direction in such a gap;
    /// angle 0 there is no orientation at all. Gaps wider than about 3 sigma stay empty.
    pub fn filled(&self, mask: &Mask, sigma: f64) -> OrientationField {
        let smooth = self.smoothed(mask, sigma);
        let mut out = self.clone();
        for i in 0..mask.len() {
            // NaN confidence counts as none
            let known = self.confidence.data()[i] > 0.0;
            if mask.data()[i] && !known {
                out.angle.data_mut()[i] = smooth.angle.data()[i];
                out.confidence.data_mut()[i] = smooth.confidence.data()[i];
            }
        }
        out
    }

    /// The field averaged over a Gaussian neighbourhood (`sigma` pixels) within `mask`:
    /// confidence-weighted direction vectors (doubled angles when undirected, so θ and θ + π
    /// agree) summed by normalised convolution. A pixel whose own response was weak takes its
    /// confident neighbours' orientation; the new confidence is the vector sum's length over
    /// the mask weight, so it is high only where neighbours agree. Off-mask cells are zero.
    /// `sigma <= 0` returns the field unchanged.
    pub fn smoothed(&self, mask: &Mask, sigma: f64) -> OrientationField {
        if sigma <= 0.0 || !self.angle.same_size(mask) {
            return self.clone();
        }
        let (w, h) = (self.width(), self.height());
        let factor = if self.directed { 1.0 } else { 2.0 };
        let mut vx = Grid::new(w, h, 0.0f32);
        let mut vy = Grid::new(w, h, 0.0f32);
        let mut weight = Grid::new(w, h, 0.0f32);
        for i in 0..mask.len() {
            let c = self.confidence.data()[i];
            let a = self.angle.data()[i] * factor;
            if mask.data()[i] && c.is_finite() && a.is_finite() {
                let c = c.clamp(0.0, 1.0);
                vx.data_mut()[i] = c * a.cos();
                vy.data_mut()[i] = c * a.sin();
                weight.data_mut()[i] = 1.0;
            }
        }
        let Some(window) = mask.bounding_box() else {
            return OrientationField::empty(w, h, self.directed);
        };
        let kernel = gaussian_kernel(sigma);
        let (vx, vy, weight) = (
            blur(&vx, &kernel, window),
            blur(&vy, &kernel, window),
            blur(&weight, &kernel, window),
        );
        let period = if self.directed { 2.0 * PI } else { PI };
        let mut out = OrientationField::empty(w, h, self.directed);
        for i in 0..mask.len() {
            if !mask.data()[i] || weight.data()[i] <= 0.0 {
                continue;
            }
            let (x, y) = (vx.data()[i], vy.data()[i]);
            out.angle.data_mut()[i] = wrap(y.atan2(x) / factor, period);
            out.confidence.data_mut()[i] = ((x * x + y * y).sqrt() / weight.data()[i]).min(1.0);
        }
        out
    }
}

/// A normalised 1D Gaussian reaching 3 sigma each side.
fn gaussian_kernel(sigma: f64) -> Vec<f32> {
    let r = (3.0 * sigma).ceil().max(1.0) as i64;
    let g: Vec<f64> = (-r..=r)
        .map(|x| (-(x * x) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let sum: f64 = g.iter().sum();
    g.iter().map(|v| (v / sum) as f32).collect()
}

/// Separable convolution with zeros outside the grid, for a grid that is zero outside
/// `window` = [x0, x1) × [y0, y1), evaluated only there (where it is read).
fn blur(grid: &Grid<f32>, kernel: &[f32], window: (usize, usize, usize, usize)) -> Grid<f32> {
    let (w, h) = (grid.width(), grid.height());
    let across = convolve_1d(grid.data(), w, h, kernel, window, (1, 0));
    let down = convolve_1d(&across, w, h, kernel, window, (0, 1));
    Grid::from_vec(w, h, down).expect("same size")
}

/// One 1D pass along `(dx, dy)` over `window` of a row-major `w × h` plane; zero elsewhere.
fn convolve_1d(
    src: &[f32],
    w: usize,
    h: usize,
    kernel: &[f32],
    (x0, y0, x1, y1): (usize, usize, usize, usize),
    (dx, dy): (i64, i64),
) -> Vec<f32> {
    let r = (kernel.len() / 2) as i64;
    let mut out = vec![0.0f32; w * h];
    // tap by tap over whole rows, so the compiler vectorises along x; each output still adds
    // its taps in kernel order and skips those off the grid, so the sums are the same bits as
    // one pixel at a time
    for y in y0..y1 {
        let row = &mut out[y * w + x0..y * w + x1];
        for (k, &g) in kernel.iter().enumerate() {
            let o = k as i64 - r;
            let (sy, first, last) = (
                y as i64 + o * dy,
                (x0 as i64).max(-o * dx),
                (x1 as i64).min(w as i64 - o * dx),
            );
            if sy < 0 || sy >= h as i64 || first >= last {
                continue;
            }
            let from = (sy * w as i64 + first + o * dx) as usize;
            let taps = &src[from..from + (last - first) as usize];
            let dst = &mut row[(first - x0 as i64) as usize..(last - x0 as i64) as usize];
            for (acc, &v) in dst.iter_mut().zip(taps) {
                *acc += g * v;
            }
        }
    }
    out
}

/// `a` reduced into [0, period).
#[inline]
pub fn wrap(a: f32, period: f32) -> f32 {
    // the common cases without `rem_euclid`'s library call, to the same bits: a − period is
    // exact for a in [period, 2·period) (Sterbenz), as the remainder is
    if (0.0..period).contains(&a) {
        return a;
    }
    if a >= period && a < 2.0 * period {
        return a - period;
    }
    let r = a.rem_euclid(period);
    if r >= period {
        0.0
    } else {
        r
    }
}

/// The angular distance of docs/design.md §2: for undirected angles `|a − b| mod π` folded to
/// [0, π/2]; for directed ones `|a − b| mod 2π` folded to [0, π].
#[inline]
pub fn angular_distance(a: f32, b: f32, directed: bool) -> f32 {
    let period = if directed { 2.0 * PI } else { PI };
    let d = (a - b).abs().rem_euclid(period);
    d.min(period - d).max(0.0)
}

/// The largest value [`angular_distance`] can take.
pub fn max_distance(directed: bool) -> f32 {
    if directed {
        PI
    } else {
        PI / 2.0
    }
}

/// How a pixel of the current mask is scored when the aligned target has no hair there.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MismatchRule {
    /// The maximum distance (π/2 undirected, π directed): the paper counts such pixels.
    #[default]
    Max,
    /// Left out of the map and of the mean.
    Ignore,
}

/// The difference map Δθ over the current mask (paper eq. 3) and its mean (eq. 4).
#[derive(Clone, Debug, PartialEq)]
pub struct DifferenceMap {
    /// Radians at pixels that count, NaN elsewhere.
    pub values: Grid<f32>,
    /// Mean of the finite values, radians (the paper's metric). NaN when no pixel counts:
    /// nothing scored is no difference known (perception refuses such a frame with an error,
    /// `min_scored_fraction`, before anything is recorded).
    pub score: f64,
    /// Whether the directed (2π-periodic) distance was used.
    pub directed: bool,
    /// Pixels of the current mask where the target had no hair.
    pub mismatched: usize,
}

impl DifferenceMap {
    /// Compares `current` with the aligned `target` over `current_mask`.
    ///
    /// The directed distance is used only when both fields are directed; otherwise both are
    /// compared as undirected. Panics if the grids differ in size (a caller's bug, not input).
    pub fn compute(
        current: &OrientationField,
        current_mask: &Mask,
        target: &OrientationField,
        target_mask: &Mask,
        rule: MismatchRule,
    ) -> DifferenceMap {
        assert!(
            current.angle.same_size(current_mask)
                && target.angle.same_size(target_mask)
                && current.angle.same_size(&target.angle),
            "difference map: fields and masks must be the same size"
        );
        let directed = current.directed && target.directed;
        let mut sum = 0.0f64;
        let mut n = 0usize;
        let mut mismatched = 0usize;
        let mut values = Grid::new(current.width(), current.height(), f32::NAN);
        for i in 0..current_mask.len() {
            if !current_mask.data()[i] {
                continue;
            }
            let d = if target_mask.data()[i] {
                angular_distance(current.angle.data()[i], target.angle.data()[i], directed)
            } else {
                mismatched += 1;
                match rule {
                    MismatchRule::Max => max_distance(directed),
                    MismatchRule::Ignore => continue,
                }
            };
            values.data_mut()[i] = d;
            sum += d as f64;
            n += 1;
        }
        DifferenceMap {
            values,
            // nothing scored is no difference known, not a difference of 0
            score: if n == 0 { f64::NAN } else { sum / n as f64 },
            directed,
            mismatched,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `wrap`'s shortcuts give the bits the remainder gives, on both periods: angles over
    /// [−1.2, 2.8] periods, the edges of both shortcuts, and what takes neither (NaN, ±∞,
    /// huge and tiny values).
    #[test]
    fn wrap_shortcuts_equal_the_remainder() {
        let by_remainder = |a: f32, p: f32| {
            let r = a.rem_euclid(p);
            if r >= p {
                0.0
            } else {
                r
            }
        };
        for period in [std::f32::consts::PI, std::f32::consts::TAU] {
            let mut values = vec![0.0, -0.0, period, 2.0 * period, -period, f32::MIN_POSITIVE];
            values.extend([
                f32::NAN,
                f32::INFINITY,
                f32::NEG_INFINITY,
                1e30,
                -1e30,
                -1e-30,
            ]);
            values.extend(
                [period, 2.0 * period]
                    .iter()
                    .flat_map(|&e| [e.next_up(), e.next_down(), -e.next_up(), -e.next_down()]),
            );
            let mut state = 0x9e37_79b9_u32;
            for _ in 0..200_000 {
                state ^= state << 13;
                state ^= state >> 17;
                state ^= state << 5;
                values.push((state as f32 / u32::MAX as f32 - 0.3) * 4.0 * period);
            }
            for a in values {
                let (got, want) = (wrap(a, period), by_remainder(a, period));
                assert!(
                    got.to_bits() == want.to_bits() || (got.is_nan() && want.is_nan()),
                    "wrap({a}, {period})"
                );
            }
        }
    }

    /// `convolve_1d` as it was before the row-wise rewrite: one pixel at a time, its taps in
    /// kernel order.
    fn convolve_pixelwise(
        src: &[f32],
        (w, h): (usize, usize),
        kernel: &[f32],
        (x0, y0, x1, y1): (usize, usize, usize, usize),
        (dx, dy): (i64, i64),
    ) -> Vec<f32> {
        let r = (kernel.len() / 2) as i64;
        let mut out = vec![0.0f32; w * h];
        for y in y0..y1 {
            for x in x0..x1 {
                let mut acc = 0.0f32;
                for (k, g) in kernel.iter().enumerate() {
                    let (sx, sy) = (
                        x as i64 + (k as i64 - r) * dx,
                        y as i64 + (k as i64 - r) * dy,
                    );
                    if sx >= 0 && sy >= 0 && (sx as usize) < w && (sy as usize) < h {
                        acc += g * src[sy as usize * w + sx as usize];
                    }
                }
                out[y * w + x] = acc;
            }
        }
        out
    }

    #[test]
    fn row_wise_convolution_gives_the_pixelwise_sums_bit_for_bit() {
        let (w, h) = (37, 23);
        // values of every sign and scale, and zeros (the sign of a zero sum must not change)
        let src: Vec<f32> = (0..w * h)
            .map(|i| match i % 7 {
                0 => 0.0,
                k => ((i * 7919) % 1000) as f32 / 997.0 * if k % 2 == 0 { -1.0 } else { 3.0 },
            })
            .collect();
        let kernel = gaussian_kernel(3.0);
        for window in [(0, 0, w, h), (2, 3, 30, 20), (10, 0, 11, h)] {
            for direction in [(1, 0), (0, 1)] {
                let fast = convolve_1d(&src, w, h, &kernel, window, direction);
                let slow = convolve_pixelwise(&src, (w, h), &kernel, window, direction);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&fast), bits(&slow), "{window:?} {direction:?}");
            }
        }
    }

    fn field(w: usize, h: usize, a: f32, directed: bool) -> OrientationField {
        OrientationField {
            angle: Grid::new(w, h, a),
            confidence: Grid::new(w, h, 1.0),
            directed,
        }
    }

    #[test]
    fn smoothing_fills_weak_pixels_from_confident_neighbours() {
        let (w, h) = (40, 30);
        // strands at ±0.05 rad of horizontal, written on both sides of the π wrap (0.05 and
        // π − 0.05), with every third column weak and pointing the wrong way
        let field = OrientationField {
            angle: Grid::from_fn(w, h, |x, y| match (x % 3, (x + y) % 2) {
                (0, _) => 1.2,
                (_, 0) => 0.05,
                _ => PI - 0.05,
            }),
            confidence: Grid::from_fn(w, h, |x, _| if x % 3 == 0 { 0.05 } else { 0.9 }),
            directed: false,
        };
        let mask: Mask = Grid::from_fn(w, h, |x, _| x < 30);
        let smooth = field.smoothed(&mask, 2.0);
        assert!(!smooth.directed);
        for y in 5..25 {
            for x in 5..25 {
                let a = smooth.angle[(x, y)];
                assert!(angular_distance(a, 0.0, false) < 0.06, "({x}, {y}): {a}");
                let c = smooth.confidence[(x, y)];
                // agreeing neighbours keep a high confidence, diluted by the weak third
                assert!(c > 0.5 && c <= 1.0, "({x}, {y}): {c}");
            }
        }
        // off the mask: nothing, as for any extractor
        assert_eq!(smooth.confidence[(35, 10)], 0.0);
        // no smoothing: unchanged
        assert_eq!(field.smoothed(&mask, 0.0), field);
        // a directed field averages directions, not orientations: opposite halves cancel
        let directed = OrientationField {
            angle: Grid::from_fn(w, h, |x, _| if x < 20 { 0.0 } else { PI }),
            confidence: Grid::new(w, h, 1.0),
            directed: true,
        };
        let all: Mask = Grid::new(w, h, true);
        let d = directed.smoothed(&all, 2.0);
        assert!(d.directed);
        assert!(angular_distance(d.angle[(5, 15)], 0.0, true) < 1e-4);
        assert!(angular_distance(d.angle[(35, 15)], PI, true) < 1e-4);
        assert!(d.confidence[(20, 15)] < 0.3, "{}", d.confidence[(20, 15)]);
    }

    #[test]
    fn filling_gives_gaps_their_neighbours_orientation_and_keeps_the_rest() {
        let (w, h) = (30, 20);
        // strands pointing down (π/2) with every fourth column a gap without orientation
        let field = OrientationField {
            angle: Grid::from_fn(w, h, |x, y| {
                if x % 4 == 0 {
                    0.0
                } else {
                    1.5 + 0.001 * y as f32
                }
            }),
            confidence: Grid::from_fn(w, h, |x, _| if x % 4 == 0 { 0.0 } else { 1.0 }),
            directed: true,
        };
        let mask: Mask = Grid::from_fn(w, h, |x, _| x < 25);
        let filled = field.filled(&mask, 2.0);
        for y in 0..h {
            for x in 0..w {
                if x % 4 != 0 || !mask[(x, y)] {
                    // own values kept, off-mask cells untouched
                    assert_eq!(filled.angle[(x, y)], field.angle[(x, y)]);
                    assert_eq!(filled.confidence[(x, y)], field.confidence[(x, y)]);
                } else {
                    let a = filled.angle[(x, y)];
                    assert!(angular_distance(a, 1.5, true) < 0.03, "({x}, {y}): {a}");
                    assert!(filled.confidence[(x, y)] > 0.5);
                }
            }
        }
    }

    #[test]
    fn distance_wraps_at_the_boundaries() {
        let eps = 1e-5;
        // undirected: 0 and just under π are the same orientation
        assert!(angular_distance(0.01, PI - 0.01, false) < 0.02 + eps);
        assert!((angular_distance(0.0, PI / 2.0, false) - PI / 2.0).abs() < eps);
        // directed: 0 and just under 2π are neighbours, 0 and π are opposite
        assert!(angular_distance(0.01, 2.0 * PI - 0.01, true) < 0.02 + eps);
        assert!((angular_distance(0.0, PI, true) - PI).abs() < eps);
        // the same pair, undirected, is identical
        assert!(angular_distance(0.0, PI, false) < eps);
    }

    #[test]
    fn identical_fields_score_zero_and_rotation_scores_its_angle() {
        let mask = Grid::new(10, 10, true);
        let a = field(10, 10, 0.3, false);
        let d = DifferenceMap::compute(&a, &mask, &a, &mask, MismatchRule::Max);
        assert_eq!(d.score, 0.0);
        let b = field(10, 10, 0.3 + 0.4, false);
        let d = DifferenceMap::compute(&a, &mask, &b, &mask, MismatchRule::Max);
        assert!((d.score - 0.4).abs() < 1e-5);
    }

    #[test]
    fn directed_rotation_scores_its_angle_and_wraps_differently_undirected() {
        let mask = Grid::new(6, 6, true);
        // a constant rotation of 3.0 rad, across the 2π boundary (5.5 → 2.5 + 2π·0)
        let a = field(6, 6, 5.5, true);
        let b = field(6, 6, 5.5 - 3.0, true);
        let d = DifferenceMap::compute(&a, &mask, &b, &mask, MismatchRule::Max);
        assert!(d.directed);
        assert!((d.score - 3.0).abs() < 1e-5, "{}", d.score);
        // undirected, 3.0 rad is π − 3.0 away (the orientations nearly coincide)
        let d = DifferenceMap::compute(
            &a.undirected(),
            &mask,
            &b.undirected(),
            &mask,
            MismatchRule::Max,
        );
        assert!(!d.directed);
        assert!((d.score - (PI as f64 - 3.0)).abs() < 1e-5, "{}", d.score);
        // one undirected field makes the comparison undirected
        let d = DifferenceMap::compute(&a, &mask, &b.undirected(), &mask, MismatchRule::Max);
        assert!(!d.directed);
        assert!((d.score - (PI as f64 - 3.0)).abs() < 1e-5, "{}", d.score);
        // mismatch scores the directed maximum, π
        let none = Grid::new(6, 6, false);
        let d = DifferenceMap::compute(&a, &mask, &b, &none, MismatchRule::Max);
        assert!((d.score - PI as f64).abs() < 1e-6);
    }

    #[test]
    fn mismatch_rule_counts_or_ignores_missing_target_hair() {
        let mask = Grid::new(4, 1, true);
        let target_mask = Grid::from_vec(4, 1, vec![true, true, false, false]).unwrap();
        let a = field(4, 1, 0.0, false);
        let max = DifferenceMap::compute(&a, &mask, &a, &target_mask, MismatchRule::Max);
        assert!((max.score - (PI as f64 / 2.0) / 2.0).abs() < 1e-6);
        assert_eq!(max.mismatched, 2);
        let ignore = DifferenceMap::compute(&a, &mask, &a, &target_mask, MismatchRule::Ignore);
        assert_eq!(ignore.score, 0.0);
        assert!(ignore.values.data()[2].is_nan());
        // no current hair at all: nothing scored, no score
        let none = Grid::new(4, 1, false);
        let empty = DifferenceMap::compute(&a, &none, &a, &target_mask, MismatchRule::Max);
        assert!(empty.score.is_nan() && empty.values.data().iter().all(|v| v.is_nan()));
    }
}
