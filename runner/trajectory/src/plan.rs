//! Stroke → comb poses: depth lookup, RANSAC plane, tool frames, approach and retreat.

use crate::config::TrajectoryConfig;
use crate::plane::{ransac, Plane};
use crate::refusal::{Frame, Refusal, Rule};
use hairloop_api::{
    derive_seed, DepthMap, Intrinsics, Observation, Phase, Pose, Strand, Stroke, Trajectory, Vec2,
    Vec3, Waypoint,
};
use nalgebra::{Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// At most this many band points go into RANSAC (a random subset beyond that).
const MAX_PLANE_POINTS: usize = 4000;

fn valid(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

/// Depth (metres) at a sub-pixel position: bilinear when all four neighbours have readings,
/// else the nearest pixel's reading, else the mean of the readings within `radius` pixels.
pub fn depth_at(depth: &DepthMap, px: &Vec2, radius: usize) -> Option<f64> {
    let (w, h) = (depth.width() as i64, depth.height() as i64);
    let (x0, y0) = (px.x.floor() as i64, px.y.floor() as i64);
    if x0 >= 0 && y0 >= 0 && x0 + 1 < w && y0 + 1 < h {
        let corners = [(x0, y0), (x0 + 1, y0), (x0, y0 + 1), (x0 + 1, y0 + 1)]
            .map(|(x, y)| depth[(x as usize, y as usize)]);
        if corners.iter().all(|v| valid(*v)) {
            if let Some(v) = depth.bilinear(px.x, px.y) {
                return Some(v as f64);
            }
        }
    }
    let (xr, yr) = (px.x.round() as i64, px.y.round() as i64);
    if let Some(v) = depth.get_signed(xr, yr) {
        if valid(*v) {
            return Some(*v as f64);
        }
    }
    let r = radius as i64;
    let (mut sum, mut n) = (0.0, 0usize);
    for dy in -r..=r {
        for dx in -r..=r {
            if dx * dx + dy * dy > r * r {
                continue;
            }
            if let Some(v) = depth.get_signed(xr + dx, yr + dy) {
                if valid(*v) {
                    sum += *v as f64;
                    n += 1;
                }
            }
        }
    }
    (n > 0).then(|| sum / n as f64)
}

/// Depth points (camera frame) of the pixels within `band` pixels of the path.
fn band_points(depth: &DepthMap, k: &Intrinsics, path: &[Vec2], band: f64) -> Vec<Vec3> {
    let (w, h) = (depth.width() as i64, depth.height() as i64);
    let b = band.ceil() as i64;
    let min_x = path
        .iter()
        .map(|p| p.x)
        .fold(f64::INFINITY, f64::min)
        .floor() as i64
        - b;
    let min_y = path
        .iter()
        .map(|p| p.y)
        .fold(f64::INFINITY, f64::min)
        .floor() as i64
        - b;
    let max_x = path
        .iter()
        .map(|p| p.x)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil() as i64
        + b;
    let max_y = path
        .iter()
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil() as i64
        + b;
    let (x0, y0) = (min_x.max(0), min_y.max(0));
    let (x1, y1) = (max_x.min(w - 1), max_y.min(h - 1));
    if x1 < x0 || y1 < y0 {
        return Vec::new();
    }
    let bw = (x1 - x0 + 1) as usize;
    let bh = (y1 - y0 + 1) as usize;
    let mut inside = vec![false; bw * bh];
    // stamp a disc at every path point (they are ~1 px apart, so the union is the band)
    for p in path {
        let (cx, cy) = (p.x.round() as i64, p.y.round() as i64);
        for y in (cy - b).max(y0)..=(cy + b).min(y1) {
            for x in (cx - b).max(x0)..=(cx + b).min(x1) {
                let (dx, dy) = (x as f64 - p.x, y as f64 - p.y);
                if dx * dx + dy * dy <= band * band {
                    inside[(y - y0) as usize * bw + (x - x0) as usize] = true;
                }
            }
        }
    }
    let mut pts = Vec::new();
    for y in 0..bh {
        for x in 0..bw {
            if !inside[y * bw + x] {
                continue;
            }
            let (gx, gy) = (x0 as usize + x, y0 as usize + y);
            let z = depth[(gx, gy)];
            if valid(z) {
                pts.push(k.unproject(&Vec2::new(gx as f64, gy as f64), z as f64));
            }
        }
    }
    pts
}

/// Points evenly spaced by `spacing` along a 3D polyline, both ends kept.
fn resample_3d(points: &[Vec3], spacing: f64) -> Vec<Vec3> {
    let total: f64 = points.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    let n = ((total / spacing).round() as usize).max(1) + 1;
    let mut out = Vec::with_capacity(n);
    let (mut seg, mut seg_start) = (0usize, 0.0);
    for i in 0..n {
        let s = total * i as f64 / (n - 1) as f64;
        loop {
            let len = (points[seg + 1] - points[seg]).norm();
            if s <= seg_start + len || seg + 2 >= points.len() {
                let t = if len > 0.0 {
                    ((s - seg_start) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                out.push(points[seg] + (points[seg + 1] - points[seg]) * t);
                break;
            }
            seg_start += len;
            seg += 1;
        }
    }
    out
}

/// The tool frame at a contact point: z = the plane's inward normal, y = the path direction
/// projected onto the plane, x = y × z (paper eq. 9).
pub fn tool_rotation(z: &Vec3, direction: &Vec3) -> Option<UnitQuaternion<f64>> {
    let y = direction - z * direction.dot(z);
    let len = y.norm();
    if !len.is_finite() || len < 1e-9 {
        return None;
    }
    let y = y / len;
    let x = y.cross(z);
    let m = Matrix3::from_columns(&[x, y, *z]);
    Some(UnitQuaternion::from_rotation_matrix(
        &Rotation3::from_matrix_unchecked(m),
    ))
}

/// Turns `target` towards, but no more than `max_angle` (radians) away from, `prev`.
pub fn limit_rotation(
    prev: &UnitQuaternion<f64>,
    target: &UnitQuaternion<f64>,
    max_angle: f64,
) -> UnitQuaternion<f64> {
    let angle = prev.angle_to(target);
    if angle <= max_angle {
        return *target;
    }
    match prev.try_slerp(target, max_angle / angle, 1e-9) {
        Some(q) => q,
        // a half turn has no unique shortest path: turn about the tool's own z axis
        None => prev * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), max_angle),
    }
}

/// Plans the comb trajectory of one stroke (see the crate docs for the convention).
/// `seed` is the iteration's seed and `index` the stroke's index within the iteration; the
/// RANSAC sampling derives its own seed from both.
pub fn plan_trajectory(
    stroke: &Stroke,
    obs: &Observation,
    cfg: &TrajectoryConfig,
    seed: u64,
    index: usize,
) -> Result<Trajectory, Refusal> {
    let refuse = |rule, detail: String| Refusal::new(index, rule, detail);
    let (cam_to_base, tool_offset) = cfg
        .poses()
        .map_err(|e| refuse(Rule::Stroke, format!("bad trajectory configuration: {e}")))?;
    let depth = &obs.depth;
    let k = &obs.intrinsics;
    if stroke.path.len() < 2 {
        return Err(refuse(
            Rule::Stroke,
            format!(
                "the stroke has {} point(s); at least 2 are needed",
                stroke.path.len()
            ),
        ));
    }
    let (w, h) = (depth.width() as f64, depth.height() as f64);
    for (i, p) in stroke.path.iter().enumerate() {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Err(refuse(
                Rule::NonFinite,
                format!("stroke point {i} is not finite"),
            ));
        }
        if p.x < -0.5 || p.y < -0.5 || p.x > w - 0.5 || p.y > h - 0.5 {
            return Err(refuse(
                Rule::Stroke,
                format!("stroke point {i} lies outside the {w}×{h} depth image"),
            )
            .at(i, Frame::Image, Vec3::new(p.x, p.y, 0.0)));
        }
    }
    let dense = Strand::new(stroke.path.clone())
        .resample_spacing(1.0)
        .points;

    // the plane of the surface around the stroke (paper eq. 8)
    let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(seed, &format!("trajectory/{index}")));
    let mut pts = band_points(depth, k, &dense, cfg.ransac_band_px);
    if pts.len() > MAX_PLANE_POINTS {
        let keep = sample(&mut rng, pts.len(), MAX_PLANE_POINTS);
        pts = keep.into_iter().map(|i| pts[i]).collect();
    }
    let fit = ransac(
        &pts,
        cfg.ransac_threshold_m,
        cfg.ransac_iterations,
        &mut rng,
    )
    .ok_or_else(|| {
        refuse(
            Rule::Plane,
            format!(
                "only {} depth points within {} px of the stroke: no plane",
                pts.len(),
                cfg.ransac_band_px
            ),
        )
    })?;
    let fraction = fit.inliers as f64 / pts.len() as f64;
    if fraction < cfg.ransac_min_inlier_fraction {
        return Err(refuse(
            Rule::Plane,
            format!(
                "the best plane has {} of {} points within {} m ({:.0}%, fewer than ransac_min_inlier_fraction = {})",
                fit.inliers,
                pts.len(),
                cfg.ransac_threshold_m,
                fraction * 100.0,
                cfg.ransac_min_inlier_fraction
            ),
        ));
    }
    let plane: Plane = fit.plane.facing_away_from_origin(&fit.centroid);
    let z = plane.normal;

    // the stroke on the surface; depth outliers taken on the plane
    let mut surface = Vec::with_capacity(dense.len());
    for (i, px) in dense.iter().enumerate() {
        let Some(d) = depth_at(depth, px, cfg.hole_fill_radius_px) else {
            return Err(refuse(
                Rule::Depth,
                format!(
                    "no depth reading within {} px (hole_fill_radius_px)",
                    cfg.hole_fill_radius_px
                ),
            )
            .at(i, Frame::Image, Vec3::new(px.x, px.y, 0.0)));
        };
        let p = k.unproject(px, d);
        let p = if plane.signed_distance(&p).abs() > cfg.max_surface_offset_m {
            plane
                .intersect_ray(&k.unproject(px, 1.0))
                .unwrap_or_else(|| plane.project(&p))
        } else {
            p
        };
        surface.push(p);
    }
    let length: f64 = surface.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
    if length < cfg.min_length_m {
        return Err(refuse(
            Rule::Stroke,
            format!(
                "the stroke is {:.1} mm long on the head, shorter than min_length_m = {} m",
                length * 1000.0,
                cfg.min_length_m
            ),
        ));
    }
    let samples = resample_3d(&surface, cfg.sample_spacing_m);

    // tool frames along the path, turning at most max_rotation_step_deg per pose
    let max_step = cfg.max_rotation_step_deg.to_radians();
    let n = samples.len();
    let mut rotations: Vec<UnitQuaternion<f64>> = Vec::with_capacity(n);
    for i in 0..n {
        let dir = samples[(i + 1).min(n - 1)] - samples[i.saturating_sub(1)];
        let q = match (tool_rotation(&z, &dir), rotations.last()) {
            (Some(q), Some(prev)) => limit_rotation(prev, &q, max_step),
            (Some(q), None) => q,
            (None, Some(prev)) => *prev,
            (None, None) => {
                return Err(refuse(
                    Rule::Stroke,
                    "the stroke runs along the plane's normal: no comb direction".into(),
                ))
            }
        };
        rotations.push(q);
    }

    let waypoint = |p: Vec3, q: UnitQuaternion<f64>, phase| {
        let camera = Pose::from_parts(Translation3::from(p), q);
        let base = cam_to_base * camera * tool_offset.inverse();
        Waypoint {
            camera,
            base,
            phase,
        }
    };
    let mut waypoints = Vec::with_capacity(n + 2);
    waypoints.push(waypoint(
        samples[0] - z * cfg.approach_height_m,
        rotations[0],
        Phase::Approach,
    ));
    for (p, q) in samples.iter().zip(&rotations) {
        waypoints.push(waypoint(p + z * cfg.press_depth_m, *q, Phase::Contact));
    }
    waypoints.push(waypoint(
        samples[n - 1] - z * cfg.approach_height_m,
        rotations[n - 1],
        Phase::Retreat,
    ));
    Ok(Trajectory {
        waypoints,
        speed: cfg.speed_m_s,
        stroke: index,
    })
}
