//! The comb on a single strand: it re-orients what it catches from the root, keeps the root and
//! the lengths, and leaves hair it does not touch alone.

use hairloop_api::Vec3;
use hairloop_sim::{head, script, Scene, WorldOptions};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn one_strand() -> Scene {
    let mut o = WorldOptions::default();
    o.hair.strands = 1;
    o.comb.jitter = 0.0;
    o.comb.jitter_deg = 0.0;
    o.comb.slip = 0.0;
    Scene::new(o, 1).unwrap()
}

/// A stroke over the surface from (phi0, lambda0) in `steps` steps of (dphi, dlambda), 3 mm up.
fn surface_stroke(
    scene: &Scene,
    start: (f64, f64),
    step: (f64, f64),
    steps: usize,
    lift: f64,
) -> hairloop_api::Trajectory {
    let (mut path, mut inward) = (Vec::new(), Vec::new());
    for k in 0..steps {
        let p = head::surface_point(start.0 + step.0 * k as f64, start.1 + step.1 * k as f64);
        let p = p + head::normal(&p) * 0.003;
        path.push(scene.pose.to_camera(&p));
        inward.push(-scene.pose.dir_to_camera(&head::normal(&p)));
    }
    // `lift` > 0 raises the whole contact path off the head
    let mut t = script::trajectory_along(&path, &inward, 0.004, 0.025, 0);
    for (w, n) in t.waypoints.iter_mut().skip(1).zip(&inward) {
        w.camera.translation.vector -= n * lift;
    }
    t
}

/// Mean over segments of how well each points towards image-right along the head (the local
/// "side" tangent): 1 = combed straight sideways.
fn sideways(s: &[Vec3]) -> f64 {
    let sum: f64 = s
        .windows(2)
        .map(|w| {
            let (phi, lambda) = head::coords(&w[0]);
            let (side, _) = head::tangents(phi, lambda);
            (w[1] - w[0]).normalize().dot(&side)
        })
        .sum();
    sum / (s.len() - 1) as f64
}

#[test]
fn a_stroke_from_the_root_lays_the_strand_along_it() {
    let mut scene = one_strand();
    let before = scene.hair.strand(0).to_vec();
    let (phi, lambda) = head::coords(&before[0]);
    // sideways (towards image-right) from just before the root
    let t = surface_stroke(&scene, (phi - 0.08, lambda), (0.02, 0.0), 100, 0.0);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let report = scene.execute(&t, &mut rng).unwrap();
    assert_eq!(report.strands_touched, 1);
    let after = scene.hair.strand(0).to_vec();
    assert_eq!(after[0], before[0], "the root moved");
    let was = sideways(&before);
    let now = sideways(&after);
    assert!(was.abs() < 0.5, "natural hair hangs down: {was}");
    assert!(now > 0.8, "combed sideways: mean cos = {now}");
    for w in after.windows(2) {
        assert!(((w[1] - w[0]).norm() / scene.hair.seg_len[0] - 1.0).abs() < 0.01);
    }
}

#[test]
fn a_lifted_comb_or_a_stroke_elsewhere_leaves_the_strand_alone() {
    let mut scene = one_strand();
    let before = scene.hair.strand(0).to_vec();
    let (phi, lambda) = head::coords(&before[0]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // the same stroke 2 cm above the hair
    let lifted = surface_stroke(&scene, (phi - 0.08, lambda), (0.02, 0.0), 60, 0.02);
    let r = scene.execute(&lifted, &mut rng).unwrap();
    assert_eq!((r.contact_substeps, r.strands_touched), (0, 0));
    // on the other side of the head
    let away = surface_stroke(&scene, (-phi - 0.3, lambda), (0.0, -0.02), 20, 0.0);
    let r = scene.execute(&away, &mut rng).unwrap();
    assert!(r.contact_substeps > 0);
    assert_eq!(r.strands_touched, 0);
    assert_eq!(scene.hair.strand(0), &before[..]);
}

#[test]
fn plasticity_decides_how_much_of_the_stroke_stays() {
    let combed_share = |plasticity: f64| {
        let mut o = WorldOptions::default();
        o.hair.strands = 1;
        o.physics.plasticity = plasticity;
        o.comb.slip = 0.0;
        o.comb.jitter = 0.0;
        o.comb.jitter_deg = 0.0;
        let mut scene = Scene::new(o, 1).unwrap();
        let before = scene.hair.strand(0).to_vec();
        let (phi, lambda) = head::coords(&before[0]);
        let t = surface_stroke(&scene, (phi - 0.08, lambda), (0.02, 0.0), 100, 0.0);
        scene
            .execute(&t, &mut ChaCha8Rng::seed_from_u64(1))
            .unwrap();
        scene.settle(400);
        sideways(scene.hair.strand(0))
    };
    let (none, most) = (combed_share(0.0), combed_share(0.9));
    assert!(none < 0.5, "without plasticity it hangs again: {none}");
    assert!(most > 0.8, "with plasticity it stays combed: {most}");
}
