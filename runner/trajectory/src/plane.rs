//! RANSAC plane fit (paper eq. 8) with a least-squares refinement on the inliers.

use hairloop_api::Vec3;
use nalgebra::{Matrix3, SymmetricEigen};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The plane n·p + d = 0 with |n| = 1.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    pub normal: Vec3,
    pub d: f64,
}

impl Plane {
    pub fn signed_distance(&self, p: &Vec3) -> f64 {
        self.normal.dot(p) + self.d
    }

    pub fn project(&self, p: &Vec3) -> Vec3 {
        p - self.normal * self.signed_distance(p)
    }

    /// Where the ray from the origin through `dir` meets the plane (None if parallel or behind).
    pub fn intersect_ray(&self, dir: &Vec3) -> Option<Vec3> {
        let denom = self.normal.dot(dir);
        if denom.abs() < 1e-12 {
            return None;
        }
        let t = -self.d / denom;
        (t > 0.0).then(|| dir * t)
    }

    /// The same plane with its normal turned so that it points away from the camera (into the
    /// head the camera looks at): n · centroid > 0.
    pub fn facing_away_from_origin(self, centroid: &Vec3) -> Plane {
        if self.normal.dot(centroid) < 0.0 {
            Plane {
                normal: -self.normal,
                d: -self.d,
            }
        } else {
            self
        }
    }
}

/// A fitted plane and how many points support it.
#[derive(Clone, Debug)]
pub struct PlaneFit {
    pub plane: Plane,
    pub inliers: usize,
    pub centroid: Vec3,
}

/// Least-squares plane through points: the centroid and the covariance's smallest eigenvector.
pub fn fit_least_squares(points: &[Vec3]) -> Option<(Plane, Vec3)> {
    if points.len() < 3 {
        return None;
    }
    let centroid = points.iter().sum::<Vec3>() / points.len() as f64;
    let mut cov = Matrix3::zeros();
    for p in points {
        let q = p - centroid;
        cov += q * q.transpose();
    }
    let eig = SymmetricEigen::new(cov);
    let (mut imin, mut vmin) = (0, f64::INFINITY);
    for (i, v) in eig.eigenvalues.iter().enumerate() {
        if *v < vmin {
            vmin = *v;
            imin = i;
        }
    }
    let n: Vec3 = eig.eigenvectors.column(imin).into_owned();
    let norm = n.norm();
    if !norm.is_finite() || norm < 1e-12 {
        return None;
    }
    let n = n / norm;
    Some((
        Plane {
            normal: n,
            d: -n.dot(&centroid),
        },
        centroid,
    ))
}

fn plane_through(a: &Vec3, b: &Vec3, c: &Vec3) -> Option<Plane> {
    let n = (b - a).cross(&(c - a));
    let len = n.norm();
    if len < 1e-12 {
        return None;
    }
    let n = n / len;
    Some(Plane {
        normal: n,
        d: -n.dot(a),
    })
}

/// RANSAC over `iterations` random 3-point samples, then least-squares refits on the
/// inliers of the best model. `None` when no sample gives a plane.
pub fn ransac(
    points: &[Vec3],
    threshold: f64,
    iterations: usize,
    rng: &mut ChaCha8Rng,
) -> Option<PlaneFit> {
    if points.len() < 3 {
        return None;
    }
    let count = |pl: &Plane| {
        points
            .iter()
            .filter(|p| pl.signed_distance(p).abs() < threshold)
            .count()
    };
    let mut best: Option<(Plane, usize)> = None;
    for _ in 0..iterations {
        let i = rng.gen_range(0..points.len());
        let j = rng.gen_range(0..points.len());
        let k = rng.gen_range(0..points.len());
        if i == j || j == k || i == k {
            continue;
        }
        let Some(pl) = plane_through(&points[i], &points[j], &points[k]) else {
            continue;
        };
        let n = count(&pl);
        let better = match &best {
            Some((_, b)) => n > *b,
            None => true,
        };
        if better {
            best = Some((pl, n));
        }
    }
    let (mut plane, mut inliers) = best?;
    let mut centroid = points.iter().sum::<Vec3>() / points.len() as f64;
    // the least-squares plane of the inliers is always better than the 3-point sample that
    // found them (whose tilt the threshold tolerates); a few rounds settle the inlier set
    for _ in 0..4 {
        let support: Vec<Vec3> = points
            .iter()
            .copied()
            .filter(|p| plane.signed_distance(p).abs() < threshold)
            .collect();
        let Some((refit, c)) = fit_least_squares(&support) else {
            break;
        };
        plane = refit;
        centroid = c;
        let n = count(&plane);
        if n == inliers {
            break;
        }
        inliers = n;
    }
    Some(PlaneFit {
        plane,
        inliers,
        centroid,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn recovers_a_tilted_plane_among_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let n = Vec3::new(0.3, -0.4, -1.0).normalize();
        let origin = Vec3::new(0.0, 0.0, 0.4);
        let u = n.cross(&Vec3::x()).normalize();
        let v = n.cross(&u);
        let mut pts = Vec::new();
        for _ in 0..600 {
            let (a, b): (f64, f64) = (rng.gen_range(-0.05..0.05), rng.gen_range(-0.05..0.05));
            let noise = rng.gen_range(-0.0005..0.0005);
            pts.push(origin + u * a + v * b + n * noise);
        }
        for _ in 0..300 {
            pts.push(Vec3::new(
                rng.gen_range(-0.1..0.1),
                rng.gen_range(-0.1..0.1),
                rng.gen_range(0.2..0.6),
            ));
        }
        let fit = ransac(&pts, 0.002, 200, &mut rng).unwrap();
        let angle = fit.plane.normal.dot(&n).abs().min(1.0).acos().to_degrees();
        assert!(angle < 0.5, "normal off by {angle}°");
        assert!(fit.inliers >= 600);
        let away = fit.plane.facing_away_from_origin(&fit.centroid);
        assert!(away.normal.dot(&fit.centroid) > 0.0);
    }

    #[test]
    fn too_few_points_give_none() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(ransac(&[Vec3::zeros(), Vec3::x()], 0.01, 10, &mut rng).is_none());
    }
}
