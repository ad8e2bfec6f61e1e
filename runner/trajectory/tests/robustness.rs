//! Arbitrary strokes and damaged depth never panic: each gives a trajectory or a refusal.

use hairloop_api::{Grid, Intrinsics, Observation, RootHint, Stroke, Vec2};
use hairloop_trajectory::{check, plan_trajectory, SafetyConfig, TrajectoryConfig};
use proptest::prelude::*;

const SIZE: usize = 64;

fn observation(depth: Vec<f32>, fx: f64) -> Observation {
    Observation {
        rgb: Grid::new(SIZE, SIZE, [0, 0, 0]),
        depth: Grid::from_vec(SIZE, SIZE, depth).unwrap(),
        intrinsics: Intrinsics {
            fx,
            fy: fx,
            cx: 32.0,
            cy: 32.0,
            width: SIZE,
            height: SIZE,
        },
        landmarks: None,
        supplied_mask: None,
        ground_truth: None,
        root_hint: RootHint::Up,
    }
}

/// A sloped surface with damage: `None` keeps the surface, `Some(v)` replaces it.
fn damage() -> impl Strategy<Value = Option<f32>> {
    prop_oneof![
        12 => Just(None),
        1 => (0.3f32..0.5).prop_map(Some),
        1 => Just(Some(0.0f32)),
        1 => Just(Some(f32::NAN)),
        1 => Just(Some(f32::INFINITY)),
        1 => (-1.0f32..0.0).prop_map(Some),
    ]
}

fn coordinate() -> impl Strategy<Value = f64> {
    prop_oneof![
        40 => 0.0f64..63.0,
        1 => -5.0f64..70.0,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => -1e9f64..1e9,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn planning_never_panics(
        damage in proptest::collection::vec(damage(), SIZE * SIZE),
        slope in -0.002f32..0.002,
        path in proptest::collection::vec((coordinate(), coordinate()), 0..12),
        fx in prop_oneof![Just(80.0), Just(0.0), 1.0f64..500.0],
        seed in any::<u64>(),
    ) {
        let depth = damage
            .iter()
            .enumerate()
            .map(|(i, d)| d.unwrap_or(0.4 + slope * (i % SIZE) as f32))
            .collect();
        let obs = observation(depth, fx);
        let stroke = Stroke {
            path: path.into_iter().map(|(x, y)| Vec2::new(x, y)).collect(),
            ..Default::default()
        };
        let safety = SafetyConfig { face_keep_out: false, ..SafetyConfig::default() };
        let cfg = TrajectoryConfig { min_length_m: 0.0, ..TrajectoryConfig::default() };
        if let Ok(t) = plan_trajectory(&stroke, &obs, &cfg, seed, 0) {
            // whatever was planned, the check decides without panicking either
            let _ = check(&t, &obs, &safety);
            prop_assert!(t.waypoints.len() >= 3);
        }
    }
}
