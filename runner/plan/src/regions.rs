//! Significant-difference regions: threshold, connected components, ranking.

use hairloop_api::{DifferenceMap, Vec2};
use serde::Serialize;

/// A connected set of pixels whose difference exceeds the threshold.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Region {
    /// 0 = the largest summed difference.
    pub rank: usize,
    /// Pixel count.
    pub area: usize,
    /// Summed difference, radians × pixels.
    pub score: f64,
    pub centroid: Vec2,
    /// Row-major pixel indices into the difference map.
    #[serde(skip)]
    pub pixels: Vec<usize>,
}

/// Pixels with `difference > threshold` grouped by 8-connectivity; components smaller than
/// `min_area` dropped; the rest ranked by summed difference (largest first), at most
/// `max_regions` kept.
pub fn significant_regions(
    difference: &DifferenceMap,
    threshold: f64,
    min_area: usize,
    max_regions: usize,
) -> Vec<Region> {
    let values = &difference.values;
    let (w, h) = (values.width(), values.height());
    let significant = |i: usize| {
        let v = values.data()[i];
        v.is_finite() && v as f64 > threshold
    };
    let mut seen = vec![false; values.len()];
    let mut regions = Vec::new();
    let mut stack = Vec::new();
    for start in 0..values.len() {
        if seen[start] || !significant(start) {
            continue;
        }
        seen[start] = true;
        stack.push(start);
        let mut pixels = Vec::new();
        while let Some(i) = stack.pop() {
            pixels.push(i);
            let (x, y) = ((i % w) as i64, (i / w) as i64);
            for dy in -1..=1i64 {
                for dx in -1..=1i64 {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                        continue;
                    }
                    let j = ny as usize * w + nx as usize;
                    if !seen[j] && significant(j) {
                        seen[j] = true;
                        stack.push(j);
                    }
                }
            }
        }
        if pixels.len() < min_area.max(1) {
            continue;
        }
        pixels.sort_unstable();
        let score: f64 = pixels.iter().map(|&i| values.data()[i] as f64).sum();
        let sum = pixels.iter().fold(Vec2::zeros(), |acc, &i| {
            acc + Vec2::new((i % w) as f64, (i / w) as f64)
        });
        regions.push(Region {
            rank: 0,
            area: pixels.len(),
            score,
            centroid: sum / pixels.len() as f64,
            pixels,
        });
    }
    // ties broken by the first pixel so the order never depends on the sort's internals
    regions.sort_by(|a, b| {
        b.score
            .total_cmp(&a.score)
            .then(a.pixels[0].cmp(&b.pixels[0]))
    });
    regions.truncate(max_regions);
    for (rank, r) in regions.iter_mut().enumerate() {
        r.rank = rank;
    }
    regions
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::Grid;

    fn map(w: usize, h: usize, f: impl Fn(usize, usize) -> f32) -> DifferenceMap {
        DifferenceMap {
            values: Grid::from_fn(w, h, f),
            score: 0.0,
            directed: false,
            mismatched: 0,
        }
    }

    #[test]
    fn components_are_thresholded_filtered_and_ranked() {
        // a 10×10 block of 1.0, a 5×5 block of 1.5, a 3×3 block (too small) and NaN elsewhere
        let d = map(60, 30, |x, y| {
            if (2..12).contains(&x) && (2..12).contains(&y) {
                1.0
            } else if ((30..35).contains(&x) && (5..10).contains(&y))
                || ((50..53).contains(&x) && (20..23).contains(&y))
            {
                1.5
            } else if x == 20 {
                0.2 // below threshold
            } else {
                f32::NAN
            }
        });
        let r = significant_regions(&d, std::f64::consts::FRAC_PI_6, 20, 10);
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].area, r[1].area), (100, 25));
        assert!((r[0].score - 100.0).abs() < 1e-6 && (r[1].score - 37.5).abs() < 1e-6);
        assert!((r[0].centroid - Vec2::new(6.5, 6.5)).norm() < 1e-9);
        assert_eq!((r[0].rank, r[1].rank), (0, 1));
        assert_eq!(significant_regions(&d, 0.5, 20, 1).len(), 1);
    }

    #[test]
    fn diagonal_neighbours_join() {
        let d = map(10, 10, |x, y| if x == y { 1.0 } else { 0.0 });
        let r = significant_regions(&d, 0.5, 1, 10);
        assert_eq!(r.len(), 1);
        assert_eq!(r[0].area, 10);
    }
}
