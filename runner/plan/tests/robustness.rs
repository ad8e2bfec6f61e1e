//! Arbitrary fields, masks, difference maps and hints through both selectors: a plan or an
//! error, never a panic, and strokes with finite points only.

use hairloop_api::{
    CurrentAndTarget, DifferenceMap, Grid, HairView, Mask, OrientationField, RootHint,
    StrandSelector, Vec2,
};
use hairloop_plan::{plan_avoiding, PlanInput, PlanningConfig};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn noise_field(rng: &mut ChaCha8Rng, w: usize, h: usize, directed: bool) -> OrientationField {
    let period = if directed {
        std::f32::consts::TAU
    } else {
        std::f32::consts::PI
    };
    let smooth = rng.gen_bool(0.5);
    let base: f32 = rng.gen_range(0.0..period);
    OrientationField {
        angle: Grid::from_fn(w, h, |x, y| {
            let v: f32 = if smooth {
                base + 0.02 * (x as f32) + 0.01 * (y as f32)
            } else {
                rng.gen_range(0.0..period)
            };
            if rng.gen_bool(0.01) {
                f32::NAN
            } else {
                v.rem_euclid(period)
            }
        }),
        confidence: Grid::from_fn(w, h, |_, _| rng.gen_range(-0.1..1.1)),
        directed,
    }
}

fn noise_mask(rng: &mut ChaCha8Rng, w: usize, h: usize) -> Mask {
    let p = rng.gen_range(0.0..1.0);
    Grid::from_fn(w, h, |_, _| rng.gen_bool(p))
}

#[test]
fn random_inputs_never_panic() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for case in 0..60 {
        let (w, h) = (rng.gen_range(1..70), rng.gen_range(1..70));
        let directed = rng.gen_bool(0.5);
        let current = noise_field(&mut rng, w, h, directed);
        let target = noise_field(&mut rng, w, h, directed);
        let current_mask = noise_mask(&mut rng, w, h);
        let target_mask = noise_mask(&mut rng, w, h);
        let values = Grid::from_fn(w, h, |_, _| {
            if rng.gen_bool(0.2) {
                f32::NAN
            } else {
                rng.gen_range(0.0..3.2)
            }
        });
        let difference = DifferenceMap {
            values,
            score: 1.0,
            directed,
            mismatched: 0,
        };
        let hint = match case % 3 {
            0 => RootHint::Up,
            1 => RootHint::Toward(Vec2::new(
                rng.gen_range(-10.0..80.0),
                rng.gen_range(-10.0..80.0),
            )),
            _ => RootHint::Map(Grid::from_fn(w, h, |_, _| {
                if rng.gen_bool(0.1) {
                    f32::NAN
                } else {
                    rng.gen_range(0.0..100.0)
                }
            })),
        };
        let keep_out = noise_mask(&mut rng, w, h);
        let cfg = PlanningConfig {
            min_region_area: rng.gen_range(1..20),
            strokes_per_iteration: rng.gen_range(1..4),
            comb_length_px: rng.gen_range(0.0..30.0),
            bezier_degree: rng.gen_range(1..9),
            ..PlanningConfig::default()
        };
        let input = PlanInput {
            hair: CurrentAndTarget {
                current: HairView::new(&current, &current_mask, &hint),
                target: HairView::new(&target, &target_mask, &hint),
                difference: &difference,
            },
            seed: case,
        };
        let mut selectors: Vec<Box<dyn StrandSelector>> = vec![Box::new(
            hairloop_root_centric::RootCentric::new(Default::default()),
        )];
        for variant in hairloop_random::Variant::ALL {
            selectors.push(Box::new(hairloop_random::RandomSelector::new(
                variant,
                Default::default(),
            )));
        }
        for selector in selectors.iter_mut() {
            let keep = rng.gen_bool(0.5).then_some(&keep_out);
            if let Ok(plan) = plan_avoiding(&input, keep, selector.as_mut(), &cfg) {
                for s in &plan.strokes {
                    assert!(s.path.len() >= 2, "case {case}");
                    assert!(
                        s.path.iter().all(|p| p.x.is_finite() && p.y.is_finite()),
                        "case {case}"
                    );
                }
                assert!(plan.strokes.len() <= cfg.strokes_per_iteration);
            }
        }
    }
}
