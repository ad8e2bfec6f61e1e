//! Comb strokes from chosen paths (paper eqs. 6–7): the comb-length root shift, then a
//! least-squares Bezier curve through the path, resampled at even arc length.

use hairloop_api::nalgebra::{DMatrix, DVector};
use hairloop_api::{polyline_length, Strand, Vec2};

/// How far along the path the initial direction is measured, pixels: long enough to average
/// out the trace's pixel noise, short enough to be the direction at the root.
const ROOT_DIRECTION_SPAN_PX: f64 = 10.0;
/// Points at which the fitted curve is evaluated before resampling.
const CURVE_SAMPLES: usize = 400;

/// The raw stroke: `comb_length` before `root` against the path's initial direction, to
/// `root`, then along `path` moved so that it starts at `root`. Points about `spacing` apart
/// on the added segment. The lead-in is shortened (in 1 px steps) to end where `allowed`
/// first fails, so the comb never starts off the hair or in a keep-out zone. `None` for a
/// path without length.
pub fn raw_stroke(
    root: Vec2,
    path: &Strand,
    comb_length: f64,
    spacing: f64,
    allowed: &dyn Fn(Vec2) -> bool,
) -> Option<Vec<Vec2>> {
    let first = path.root()?;
    if path.points.len() < 2 || path.length() <= 1e-9 {
        return None;
    }
    let shift = root - first;
    let points: Vec<Vec2> = path.points.iter().map(|p| p + shift).collect();
    let direction = initial_direction(&points)?;
    let lead_in = lead_in_length(root, direction, comb_length, allowed);
    let start = root - direction * lead_in;
    let n = (lead_in / spacing.max(1e-9)).ceil() as usize;
    let mut raw: Vec<Vec2> = (0..n)
        .map(|i| start + (root - start) * (i as f64 / n as f64))
        .collect();
    raw.extend(points);
    Some(raw)
}

/// How far back from `root` (against `direction`, at most `comb_length`) every point is allowed.
fn lead_in_length(
    root: Vec2,
    direction: Vec2,
    comb_length: f64,
    allowed: &dyn Fn(Vec2) -> bool,
) -> f64 {
    let steps = comb_length.max(0.0).ceil() as usize;
    let mut length = 0.0;
    for k in 1..=steps {
        let t = (k as f64).min(comb_length);
        if !allowed(root - direction * t) {
            break;
        }
        length = t;
    }
    length
}

/// The points before the first one that is not `allowed` (all of them when every one is).
pub fn cut_at_first_forbidden(points: &[Vec2], allowed: &dyn Fn(Vec2) -> bool) -> Vec<Vec2> {
    points
        .iter()
        .take_while(|p| allowed(**p))
        .copied()
        .collect()
}

/// Unit direction from the first point to the point ~10 px further along.
fn initial_direction(points: &[Vec2]) -> Option<Vec2> {
    let root = points[0];
    let total = polyline_length(points);
    let span = ROOT_DIRECTION_SPAN_PX.min(total);
    let mut along = 0.0;
    for w in points.windows(2) {
        along += (w[1] - w[0]).norm();
        if along >= span - 1e-9 {
            let d = w[1] - root;
            return (d.norm() > 1e-9).then(|| d.normalize());
        }
    }
    None
}

/// The least-squares Bezier curve of `degree` through `raw` (chord-length parameters, end
/// points kept exactly), resampled every `spacing` pixels.
pub fn smooth(raw: &[Vec2], degree: usize, spacing: f64) -> Vec<Vec2> {
    if raw.len() < 2 {
        return raw.to_vec();
    }
    let control = fit_bezier(raw, degree);
    let curve: Vec<Vec2> = (0..CURVE_SAMPLES)
        .map(|i| bezier_point(&control, i as f64 / (CURVE_SAMPLES - 1) as f64))
        .collect();
    Strand::new(curve).resample_spacing(spacing).points
}

/// Control points of the fitted curve; the degree is lowered when there are few points.
pub fn fit_bezier(raw: &[Vec2], degree: usize) -> Vec<Vec2> {
    let first = raw[0];
    let last = raw[raw.len() - 1];
    let n = degree.clamp(1, raw.len() - 1);
    if n == 1 {
        return vec![first, last];
    }
    let t = chord_parameters(raw);
    // unknowns: the interior control points 1..n-1, for x and y at once
    let m = n - 1;
    let mut a = DMatrix::<f64>::zeros(raw.len(), m);
    let mut bx = DVector::<f64>::zeros(raw.len());
    let mut by = DVector::<f64>::zeros(raw.len());
    for (i, (&ti, p)) in t.iter().zip(raw).enumerate() {
        let b = bernstein(n, ti);
        for j in 0..m {
            a[(i, j)] = b[j + 1];
        }
        let rest = p - first * b[0] - last * b[n];
        bx[i] = rest.x;
        by[i] = rest.y;
    }
    let normal = a.transpose() * &a;
    let (rx, ry) = (a.transpose() * bx, a.transpose() * by);
    let solved = normal
        .clone()
        .cholesky()
        .map(|c| (c.solve(&rx), c.solve(&ry)))
        .or_else(|| {
            // nearly coincident parameters: a pseudo-inverse still gives the best fit
            let svd = normal.svd(true, true);
            Some((svd.solve(&rx, 1e-12).ok()?, svd.solve(&ry, 1e-12).ok()?))
        });
    let mut control = vec![first];
    match solved {
        Some((x, y)) => control.extend((0..m).map(|j| Vec2::new(x[j], y[j]))),
        None => return vec![first, last],
    }
    control.push(last);
    control
}

fn chord_parameters(raw: &[Vec2]) -> Vec<f64> {
    let mut t = Vec::with_capacity(raw.len());
    let mut acc = 0.0;
    t.push(0.0);
    for w in raw.windows(2) {
        acc += (w[1] - w[0]).norm();
        t.push(acc);
    }
    let total = acc.max(1e-12);
    t.iter_mut().for_each(|v| *v /= total);
    t
}

/// Bernstein basis values B_{k,n}(t), k = 0..=n.
fn bernstein(n: usize, t: f64) -> Vec<f64> {
    // build up degree by degree: stable and free of binomials
    let mut b = vec![0.0; n + 1];
    b[0] = 1.0;
    for d in 1..=n {
        for k in (0..=d).rev() {
            let left = if k > 0 { b[k - 1] } else { 0.0 };
            b[k] = b[k] * (1.0 - t) + left * t;
        }
    }
    b
}

/// De Casteljau evaluation.
pub fn bezier_point(control: &[Vec2], t: f64) -> Vec2 {
    let mut pts = control.to_vec();
    for level in 1..pts.len() {
        for i in 0..pts.len() - level {
            pts[i] = pts[i] * (1.0 - t) + pts[i + 1] * t;
        }
    }
    pts[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distance_to_polyline(p: Vec2, line: &[Vec2]) -> f64 {
        line.windows(2)
            .map(|w| {
                let d = w[1] - w[0];
                let t = ((p - w[0]).dot(&d) / d.norm_squared().max(1e-12)).clamp(0.0, 1.0);
                (w[0] + d * t - p).norm()
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// Turning angle per pixel at each interior point.
    fn max_curvature(points: &[Vec2]) -> f64 {
        points
            .windows(3)
            .map(|w| {
                let (a, b) = (w[1] - w[0], w[2] - w[1]);
                let turn = a.perp(&b).atan2(a.dot(&b)).abs();
                turn / (0.5 * (a.norm() + b.norm())).max(1e-9)
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn stroke_starts_comb_length_before_the_root_against_the_path() {
        let path = Strand::new(
            (0..=40)
                .map(|i| Vec2::new(100.0, 50.0 + 2.0 * i as f64))
                .collect(),
        );
        let root = Vec2::new(100.0, 52.0);
        let raw = raw_stroke(root, &path, 20.0, 2.0, &|_| true).unwrap();
        assert!(
            (raw[0] - Vec2::new(100.0, 32.0)).norm() < 1e-9,
            "{}",
            raw[0]
        );
        let smoothed = smooth(&raw, 5, 2.0);
        assert!((smoothed[0] - Vec2::new(100.0, 32.0)).norm() < 1e-9);
        // moved to start at the root: ends 80 px below it
        assert!((smoothed.last().unwrap() - Vec2::new(100.0, 132.0)).norm() < 1e-6);
        assert!(smoothed.iter().all(|p| (p.x - 100.0).abs() < 1e-6));
    }

    #[test]
    fn lead_in_stops_where_the_hair_ends_and_strokes_cut_at_keep_out() {
        let path = Strand::new(
            (0..=40)
                .map(|i| Vec2::new(100.0, 50.0 + 2.0 * i as f64))
                .collect(),
        );
        // hair only below y = 40: the lead-in from y = 50 may go back 10 px, not 20
        let raw = raw_stroke(Vec2::new(100.0, 50.0), &path, 20.0, 2.0, &|p| p.y >= 40.0).unwrap();
        assert!(
            (raw[0] - Vec2::new(100.0, 40.0)).norm() < 1e-9,
            "{}",
            raw[0]
        );
        let none = raw_stroke(Vec2::new(100.0, 50.0), &path, 20.0, 2.0, &|_| false).unwrap();
        assert!((none[0] - Vec2::new(100.0, 50.0)).norm() < 1e-9);
        let cut = cut_at_first_forbidden(&raw, &|p| p.y < 100.0);
        assert!(cut.last().unwrap().y < 100.0 && cut.last().unwrap().y >= 98.0);
    }

    #[test]
    fn smoothed_stroke_stays_near_the_raw_path_with_bounded_curvature() {
        // a quarter circle of radius 80 with ±1.5 px zigzag noise on every other point
        let raw: Vec<Vec2> = (0..=120u32)
            .map(|i| {
                let a = std::f64::consts::FRAC_PI_2 * i as f64 / 120.0;
                let r = 80.0 + if i.is_multiple_of(2) { 1.5 } else { -1.5 };
                Vec2::new(r * a.cos(), r * a.sin())
            })
            .collect();
        assert!(max_curvature(&raw) > 0.5, "the raw path is jagged");
        let smoothed = smooth(&raw, 5, 2.0);
        // stated bounds: within 2.5 px of the raw path; curvature below 1/40 px⁻¹
        // (the circle's own is 1/80)
        for p in &smoothed {
            assert!(
                distance_to_polyline(*p, &raw) < 2.5,
                "{p} is far from the raw path"
            );
        }
        assert!(
            max_curvature(&smoothed) < 1.0 / 40.0,
            "{}",
            max_curvature(&smoothed)
        );
        // and it covers the whole path
        assert!((smoothed[0] - raw[0]).norm() < 1e-9);
        assert!((smoothed.last().unwrap() - raw.last().unwrap()).norm() < 1e-9);
        // even spacing
        for w in smoothed.windows(2) {
            assert!(((w[1] - w[0]).norm() - 2.0).abs() < 0.1);
        }
    }

    #[test]
    fn straight_paths_stay_straight_and_degenerate_ones_are_refused() {
        let raw: Vec<Vec2> = (0..10)
            .map(|i| Vec2::new(i as f64 * 3.0, i as f64 * 4.0))
            .collect();
        let c = fit_bezier(&raw, 5);
        assert_eq!(c.len(), 6);
        for t in [0.1, 0.5, 0.77] {
            let p = bezier_point(&c, t);
            assert!((p.x * 4.0 - p.y * 3.0).abs() < 1e-6);
        }
        assert_eq!(fit_bezier(&raw[..2], 5).len(), 2);
        let dot = Strand::new(vec![Vec2::new(1.0, 1.0); 3]);
        assert!(raw_stroke(Vec2::new(1.0, 1.0), &dot, 20.0, 2.0, &|_| true).is_none());
        assert!(
            raw_stroke(Vec2::new(1.0, 1.0), &Strand::default(), 20.0, 2.0, &|_| {
                true
            })
            .is_none()
        );
    }

    #[test]
    fn bernstein_sums_to_one() {
        for t in [0.0, 0.3, 1.0] {
            let s: f64 = bernstein(7, t).iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
    }
}
