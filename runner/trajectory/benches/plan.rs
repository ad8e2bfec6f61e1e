//! Time to plan and check one stroke on a synthetic 512×512 head (a bench binary:
//! `cargo bench -p hairloop-trajectory`).

use hairloop_api::{Grid, Intrinsics, Landmarks, Observation, RootHint, Stroke, Vec2, Vec3};
use hairloop_trajectory::{plan_and_check, SafetyConfig, TrajectoryConfig};
use std::time::Instant;

fn observation() -> Observation {
    let k = Intrinsics {
        fx: 700.0,
        fy: 700.0,
        cx: 255.5,
        cy: 255.5,
        width: 512,
        height: 512,
    };
    let (c, r) = (Vec3::new(0.0, 0.015, 0.44), 0.11);
    let depth = Grid::from_fn(512, 512, |x, y| {
        let d = k.unproject(&Vec2::new(x as f64, y as f64), 1.0).normalize();
        let b = d.dot(&c);
        let disc = b * b - (c.norm_squared() - r * r);
        if disc < 0.0 {
            0.0
        } else {
            ((b - disc.sqrt()) * d.z) as f32
        }
    });
    let mut lm = Landmarks::default();
    lm.insert(Landmarks::LEFT_BROW, Vec2::new(197.0, 248.0));
    lm.insert(Landmarks::RIGHT_BROW, Vec2::new(314.0, 248.0));
    Observation {
        rgb: Grid::new(512, 512, [0, 0, 0]),
        depth,
        intrinsics: k,
        landmarks: Some(lm),
        supplied_mask: None,
        ground_truth: None,
        root_hint: RootHint::Up,
    }
}

fn main() {
    let obs = observation();
    let (cfg, safety) = (TrajectoryConfig::default(), SafetyConfig::default());
    // a 120 px stroke across the fringe
    let stroke = Stroke {
        path: (0..=24)
            .map(|i| {
                let t = i as f64 / 24.0;
                Vec2::new(210.0 + 80.0 * t, 120.0 + 100.0 * t - 30.0 * (t * 3.0).sin())
            })
            .collect(),
        ..Default::default()
    };
    let mut times = Vec::new();
    let mut poses = 0;
    for i in 0..200 {
        let start = Instant::now();
        let t = plan_and_check(&stroke, &obs, &cfg, &safety, i, 0).expect("a fringe stroke");
        times.push(start.elapsed().as_secs_f64() * 1e3);
        poses = t.waypoints.len();
    }
    times.sort_by(f64::total_cmp);
    println!(
        "plan_and_check, 512×512 depth, {} waypoints: median {:.3} ms, p90 {:.3} ms, min {:.3} ms (200 runs)",
        poses,
        times[times.len() / 2],
        times[times.len() * 9 / 10],
        times[0]
    );
}
