//! DBSCAN (Ester et al. 1996) with a uniform-grid spatial index.
//!
//! Points are visited in index order and neighbours listed in index order, so the labels are
//! a pure function of the input (border points go to the first cluster that reaches them).

use std::collections::HashMap;

/// Cluster label per point (`Some(cluster)`, numbered from 0 in discovery order) or `None` for
/// noise. A point is core when at least `min_points` points (itself included) lie within
/// `eps` (Euclidean, inclusive). `eps` must be positive and finite, and coordinates finite.
pub fn dbscan<const D: usize>(
    points: &[[f64; D]],
    eps: f64,
    min_points: usize,
) -> Vec<Option<usize>> {
    let index = GridIndex::new(points, eps);
    cluster_with(points.len(), min_points, |i, out| {
        index.neighbours(points, i, out)
    })
}

/// The DBSCAN expansion over any neighbourhood query (`region(i, out)` fills `out` with the
/// indices within eps of point i, ascending, including i).
pub(crate) fn cluster_with(
    n: usize,
    min_points: usize,
    mut region: impl FnMut(usize, &mut Vec<usize>),
) -> Vec<Option<usize>> {
    let mut labels = vec![None; n];
    let mut visited = vec![false; n];
    let mut next_cluster = 0;
    let mut nbrs = Vec::new();
    let mut queue = std::collections::VecDeque::new();
    for i in 0..n {
        if visited[i] {
            continue;
        }
        visited[i] = true;
        region(i, &mut nbrs);
        if nbrs.len() < min_points {
            continue; // noise unless a later cluster reaches it
        }
        let c = next_cluster;
        next_cluster += 1;
        labels[i] = Some(c);
        queue.extend(nbrs.iter().copied());
        while let Some(j) = queue.pop_front() {
            if labels[j].is_none() {
                labels[j] = Some(c);
            }
            if visited[j] {
                continue;
            }
            visited[j] = true;
            region(j, &mut nbrs);
            if nbrs.len() >= min_points {
                queue.extend(nbrs.iter().copied());
            }
        }
    }
    labels
}

/// Points bucketed by cells of side eps: all neighbours of a point lie in the 3^D cells
/// around its own.
struct GridIndex<const D: usize> {
    eps: f64,
    cells: HashMap<[i64; D], Vec<usize>>,
}

impl<const D: usize> GridIndex<D> {
    fn new(points: &[[f64; D]], eps: f64) -> Self {
        let mut cells: HashMap<[i64; D], Vec<usize>> = HashMap::new();
        for (i, p) in points.iter().enumerate() {
            cells.entry(cell_of(p, eps)).or_default().push(i);
        }
        GridIndex { eps, cells }
    }

    fn neighbours(&self, points: &[[f64; D]], i: usize, out: &mut Vec<usize>) {
        out.clear();
        let p = &points[i];
        let home = cell_of(p, self.eps);
        let eps2 = self.eps * self.eps;
        for offset in 0..3usize.pow(D as u32) {
            let mut key = home;
            let mut rest = offset;
            for k in key.iter_mut() {
                *k = k.saturating_add((rest % 3) as i64 - 1);
                rest /= 3;
            }
            if let Some(members) = self.cells.get(&key) {
                out.extend(
                    members
                        .iter()
                        .copied()
                        .filter(|&j| dist2(p, &points[j]) <= eps2),
                );
            }
        }
        out.sort_unstable();
    }
}

fn cell_of<const D: usize>(p: &[f64; D], eps: f64) -> [i64; D] {
    std::array::from_fn(|k| (p[k] / eps).floor() as i64)
}

pub(crate) fn dist2<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn brute_force<const D: usize>(
        points: &[[f64; D]],
        eps: f64,
        min_points: usize,
    ) -> Vec<Option<usize>> {
        cluster_with(points.len(), min_points, |i, out| {
            out.clear();
            out.extend((0..points.len()).filter(|&j| dist2(&points[i], &points[j]) <= eps * eps));
        })
    }

    /// Core points in one cluster exactly when linked by chains of core points within eps.
    fn check_core_connectivity<const D: usize>(
        points: &[[f64; D]],
        eps: f64,
        min_points: usize,
        labels: &[Option<usize>],
    ) {
        let n = points.len();
        let core: Vec<bool> = (0..n)
            .map(|i| {
                (0..n)
                    .filter(|&j| dist2(&points[i], &points[j]) <= eps * eps)
                    .count()
                    >= min_points
            })
            .collect();
        // union-find over core–core links
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(p: &mut [usize], i: usize) -> usize {
            let mut r = i;
            while p[r] != r {
                r = p[r];
            }
            p[i] = r;
            r
        }
        for i in 0..n {
            for j in 0..n {
                if core[i] && core[j] && dist2(&points[i], &points[j]) <= eps * eps {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a] = b;
                }
            }
        }
        for i in (0..n).filter(|&i| core[i]) {
            assert!(labels[i].is_some());
            for j in (0..n).filter(|&j| core[j]) {
                let same = find(&mut parent, i) == find(&mut parent, j);
                assert_eq!(labels[i] == labels[j], same, "core points {i}, {j}");
            }
        }
        // a non-core point is clustered exactly when some core point is within eps
        for i in (0..n).filter(|&i| !core[i]) {
            let reachable = (0..n).any(|j| core[j] && dist2(&points[i], &points[j]) <= eps * eps);
            assert_eq!(labels[i].is_some(), reachable, "border point {i}");
        }
    }

    #[test]
    fn matches_brute_force_on_random_data() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for trial in 0..30 {
            let n = rng.gen_range(1..300);
            // blobs plus uniform noise, 4D like the strand features
            let centres: Vec<[f64; 4]> = (0..rng.gen_range(1..5))
                .map(|_| std::array::from_fn(|_| rng.gen_range(-3.0..3.0)))
                .collect();
            let points: Vec<[f64; 4]> = (0..n)
                .map(|_| {
                    if rng.gen_bool(0.7) {
                        let c = centres[rng.gen_range(0..centres.len())];
                        std::array::from_fn(|k| c[k] + rng.gen_range(-0.5..0.5))
                    } else {
                        std::array::from_fn(|_| rng.gen_range(-4.0..4.0))
                    }
                })
                .collect();
            let eps = rng.gen_range(0.1..1.2);
            let min_points = rng.gen_range(1..8);
            let fast = dbscan(&points, eps, min_points);
            assert_eq!(fast, brute_force(&points, eps, min_points), "trial {trial}");
            check_core_connectivity(&points, eps, min_points, &fast);
        }
    }

    #[test]
    fn extreme_coordinates_do_not_overflow_the_grid() {
        let points = [[1e300, -1e300], [1e300, -1e300], [0.0, 0.0]];
        assert_eq!(dbscan(&points, 1e-6, 2), vec![Some(0), Some(0), None]);
    }

    #[test]
    fn two_blobs_and_an_outlier() {
        let mut points: Vec<[f64; 2]> = Vec::new();
        for i in 0..10 {
            points.push([i as f64 * 0.1, 0.0]);
            points.push([10.0 + i as f64 * 0.1, 5.0]);
        }
        points.push([50.0, 50.0]);
        let labels = dbscan(&points, 0.25, 3);
        assert_eq!(labels[0], Some(0));
        assert_eq!(labels[1], Some(1));
        assert!(labels.iter().step_by(2).take(10).all(|l| *l == Some(0)));
        assert_eq!(labels[20], None);
        // negative coordinates fall in their own cells correctly
        let neg = [[-0.05], [0.05], [-0.14]];
        assert_eq!(dbscan(&neg, 0.11, 2), vec![Some(0); 3]);
    }
}
