//! Combs the initial hair along strands of the target style and prints the ground-truth
//! orientation difference after each stroke; writes the result's capture into DIR.
//! `cargo run -p hairloop-sim --example comb_demo -- [DIR] [STROKES] [TARGET]`

use hairloop_api::{DifferenceMap, MismatchRule, Observation, World};
use hairloop_sim::{script, SimWorld, Style, WorldOptions};

fn score(obs: &Observation) -> f64 {
    let gt = obs.ground_truth.as_ref().expect("sim has ground truth");
    let t = gt.target.as_ref().expect("sim has the target's truth");
    DifferenceMap::compute(
        &gt.orientation.undirected(),
        &gt.hair_mask,
        &t.orientation.undirected(),
        &t.hair_mask,
        MismatchRule::Max,
    )
    .score
}

fn detail(obs: &Observation) -> String {
    let gt = obs.ground_truth.as_ref().unwrap();
    let t = gt.target.as_ref().unwrap();
    let d = DifferenceMap::compute(
        &gt.orientation.undirected(),
        &gt.hair_mask,
        &t.orientation.undirected(),
        &t.hair_mask,
        MismatchRule::Ignore,
    );
    let dd = DifferenceMap::compute(
        &gt.orientation,
        &gt.hair_mask,
        &t.orientation,
        &t.hair_mask,
        MismatchRule::Max,
    );
    let e = DifferenceMap::compute(
        &gt.orientation.undirected(),
        &gt.hair_mask.erode(15),
        &t.orientation.undirected(),
        &t.hair_mask.erode(15),
        MismatchRule::Max,
    );
    let e2 = DifferenceMap::compute(
        &gt.orientation.undirected(),
        &gt.hair_mask.erode(15),
        &t.orientation.undirected(),
        &t.hair_mask,
        MismatchRule::Max,
    );
    format!("eroded-both {:.4} eroded-current {:.4} hair px {} target px {} mismatched {} matched-mean {:.4} directed {:.4}", e.score, e2.score, gt.hair_mask.count(), t.hair_mask.count(), d.mismatched, d.score, dd.score)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = std::path::PathBuf::from(args.next().unwrap_or_else(|| "/tmp/sim/combed".into()));
    let strokes: usize = args.next().map(|s| s.parse().unwrap()).unwrap_or(30);
    let target = args.next().unwrap_or_else(|| "part-5-5".into());
    let o = WorldOptions {
        target: target.clone(),
        ..Default::default()
    };
    let mut world = SimWorld::new(o, 3).unwrap();
    let scene = world.scene();
    let mut arm = hairloop_sim::SimArm::new(world.shared_state(), 5).unwrap();
    let first = world.capture().unwrap();
    println!("initial: {:.4} {}", score(&first), detail(&first));
    let (target_hair, pose) = {
        let s = scene.lock().unwrap();
        (s.style_hair(Style::parse(&target).unwrap()), s.pose.clone())
    };
    let t0 = std::time::Instant::now();
    let trajs = script::target_strokes(&target_hair, &pose, strokes, 0.01, 0.004);
    for (k, t) in trajs.iter().enumerate() {
        hairloop_api::Arm::execute(&mut arm, t).unwrap();
        if k % 5 == 4 || k + 1 == trajs.len() {
            println!(
                "after {:3} strokes: {:.4}  ({:?})",
                k + 1,
                score(&world.capture().unwrap()),
                arm.last
            );
        }
    }
    println!("{} strokes in {:?}", trajs.len(), t0.elapsed());
    scene.lock().unwrap().settle(300);
    let obs = world.capture().unwrap();
    println!("after settling: {:.4} {}", score(&obs), detail(&obs));
    hairloop_sim::output::write_observation(&obs, &dir).unwrap();
}
