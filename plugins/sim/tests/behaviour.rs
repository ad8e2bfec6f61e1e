//! Behaviour of the simulated mannequin: physics invariants, combing towards a target, plasticity,
//! determinism, and the plugin interface.

use hairloop_api::{
    Arm, DifferenceMap, MismatchRule, Observation, Phase, StageContext, StageError, World,
};
use hairloop_sim::{head, script, SimArm, SimWorld, Style, WorldOptions};

/// The paper's metric on ground truth: mean undirected difference over the current hair mask
/// eroded 15 × 15 (eq. 2), target pixels without hair scoring π/2.
fn score(obs: &Observation) -> f64 {
    let gt = obs.ground_truth.as_ref().expect("ground truth");
    let t = gt.target.as_ref().expect("target truth");
    DifferenceMap::compute(
        &gt.orientation.undirected(),
        &gt.hair_mask.erode(15),
        &t.orientation.undirected(),
        &t.hair_mask,
        MismatchRule::Max,
    )
    .score
}

/// The same without erosion: every visible hair pixel counts.
fn raw_score(obs: &Observation) -> f64 {
    let gt = obs.ground_truth.as_ref().unwrap();
    let t = gt.target.as_ref().unwrap();
    DifferenceMap::compute(
        &gt.orientation.undirected(),
        &gt.hair_mask,
        &t.orientation.undirected(),
        &t.hair_mask,
        MismatchRule::Max,
    )
    .score
}

fn world(seed: u64) -> SimWorld {
    SimWorld::new(WorldOptions::default(), seed).unwrap()
}

/// Strokes along `count` spread strands of the target style, executed by arm `sim`.
fn comb_towards_target(world: &SimWorld, arm: &mut SimArm, count: usize) {
    let scene = world.scene();
    let (target, pose) = {
        let s = scene.lock().unwrap();
        let style = Style::parse(&s.options.target).unwrap();
        (s.style_hair(style), s.pose.clone())
    };
    for t in script::target_strokes(&target, &pose, count, 0.01, 0.004) {
        arm.execute(&t).unwrap();
    }
}

fn check_invariants(world: &SimWorld) {
    let scene = world.scene();
    let s = scene.lock().unwrap();
    let hair = &s.hair;
    for i in 0..hair.strands {
        let strand = hair.strand(i);
        for w in strand.windows(2) {
            let l = (w[1] - w[0]).norm();
            assert!(
                (l / hair.seg_len[i] - 1.0).abs() < 0.01,
                "strand {i}: segment {l} vs rest {}",
                hair.seg_len[i]
            );
        }
        for (j, p) in strand.iter().enumerate().skip(1) {
            assert!(
                head::level(p) >= 1.0,
                "strand {i} particle {j} inside the head"
            );
        }
    }
}

#[test]
fn combing_along_the_target_halves_the_difference_and_it_stays_combed() {
    let mut w = world(3);
    let mut arm = SimArm::new(w.shared_state(), 11).unwrap();
    let before = w.capture().unwrap();
    comb_towards_target(&w, &mut arm, 30);
    let after = w.capture().unwrap();
    let (s0, s1) = (score(&before), score(&after));
    assert!(s1 <= 0.5 * s0, "difference {s0:.4} -> {s1:.4}: not halved");
    // every visible pixel counted, the improvement is smaller but clear
    assert!(raw_score(&after) < 0.7 * raw_score(&before));
    check_invariants(&w);
    // plasticity: long settling does not bring the natural style back
    w.scene().lock().unwrap().settle(500);
    let settled = w.capture().unwrap();
    let s2 = score(&settled);
    assert!(
        s2 <= 0.5 * s0 && s2 <= s1 * 1.15,
        "bounced back: {s1:.4} -> {s2:.4}"
    );
    check_invariants(&w);
}

#[test]
fn without_plasticity_combed_hair_springs_back() {
    let mut o = WorldOptions::default();
    o.physics.plasticity = 0.0;
    let mut w = SimWorld::new(o, 3).unwrap();
    let mut arm = SimArm::new(w.shared_state(), 11).unwrap();
    let s0 = score(&w.capture().unwrap());
    comb_towards_target(&w, &mut arm, 12);
    w.scene().lock().unwrap().settle(500);
    let s2 = score(&w.capture().unwrap());
    assert!(
        s2 > 0.85 * s0,
        "{s0:.4} -> {s2:.4}: should return to the set"
    );
}

#[test]
fn strokes_that_do_not_follow_the_target_help_less() {
    let mut aimed = world(4);
    let mut arm = SimArm::new(aimed.shared_state(), 1).unwrap();
    let s0 = score(&aimed.capture().unwrap());
    comb_towards_target(&aimed, &mut arm, 12);
    let s_aimed = score(&aimed.capture().unwrap());

    // the same number of strokes along another style's strands (swept to one side): they
    // comb real strands, but not towards the target
    let mut random = world(4);
    let mut arm = SimArm::new(random.shared_state(), 1).unwrap();
    let scene = random.scene();
    let (hair, pose) = {
        let s = scene.lock().unwrap();
        (
            s.style_hair(Style::parse("swept-right").unwrap()),
            s.pose.clone(),
        )
    };
    for t in script::target_strokes(&hair, &pose, 12, 0.01, 0.004) {
        arm.execute(&t).unwrap();
    }
    let s_random = score(&random.capture().unwrap());
    assert!(
        s_aimed < s_random,
        "aimed {s_aimed:.4} vs off-target {s_random:.4} (start {s0:.4})"
    );
}

#[test]
fn same_seed_same_images_bit_for_bit_and_other_seeds_differ() {
    let run = |world_seed: u64, arm_seed: u64| {
        let mut w = world(world_seed);
        let mut arm = SimArm::new(w.shared_state(), arm_seed).unwrap();
        comb_towards_target(&w, &mut arm, 3);
        let obs = w.capture().unwrap();
        let target = w.target(None).unwrap();
        (obs, target)
    };
    let (a, ta) = run(5, 6);
    let (b, tb) = run(5, 6);
    assert_eq!(a.rgb, b.rgb);
    assert_eq!(a.depth.data(), b.depth.data());
    assert_eq!(ta.rgb, tb.rgb);
    let ga = a.ground_truth.unwrap();
    let gb = b.ground_truth.unwrap();
    assert_eq!(ga.hair_mask, gb.hair_mask);
    assert_eq!(ga.orientation, gb.orientation);
    // another execution-noise seed combs differently
    let (c, _) = run(5, 7);
    assert_ne!(c.ground_truth.unwrap().hair_mask, ga.hair_mask);
}

#[test]
fn capture_fills_every_field_consistently() {
    let mut w = world(1);
    let obs = w.capture().unwrap();
    let k = obs.intrinsics;
    assert_eq!((obs.rgb.width(), obs.rgb.height()), (512, 512));
    assert!(obs.depth.same_size(&obs.rgb));
    let gt = obs.ground_truth.as_ref().unwrap();
    let hair = gt.hair_mask.count();
    assert!(hair > 10_000, "hair pixels {hair}");
    assert!(gt.orientation.directed);
    // depth: hair at 0.33..0.46 m, background 0
    assert_eq!(obs.depth[(0, 0)], 0.0);
    for (i, &m) in gt.hair_mask.data().iter().enumerate() {
        if m {
            let z = obs.depth.data()[i];
            assert!((0.30..0.5).contains(&z), "hair depth {z}");
            let a = gt.orientation.angle.data()[i];
            assert!((0.0..std::f32::consts::TAU).contains(&a));
        }
    }
    // natural hair is brushed down: mostly pointing down the image (θ near π/2)
    let down = gt
        .hair_mask
        .data()
        .iter()
        .zip(gt.orientation.angle.data())
        .filter(|(&m, &a)| m && a.sin() > 0.5)
        .count();
    assert!(
        down as f64 > 0.8 * hair as f64,
        "{down} of {hair} point down"
    );
    // landmarks: image-left/right, eyes above nose above mouth, brows above eyes
    let lm = obs.landmarks.as_ref().unwrap();
    let p = |n: &str| lm.get(n).unwrap_or_else(|| panic!("landmark {n}"));
    use hairloop_api::Landmarks as L;
    assert!(p(L::LEFT_EYE).x < p(L::RIGHT_EYE).x);
    assert!(p(L::MOUTH_LEFT).x < p(L::MOUTH_RIGHT).x);
    assert!(p(L::LEFT_BROW).y < p(L::LEFT_EYE).y);
    assert!(p(L::LEFT_EYE).y < p(L::NOSE_TIP).y && p(L::NOSE_TIP).y < p(L::MOUTH_LEFT).y);
    assert!((p(L::NOSE_TIP).x - k.cx).abs() < 5.0);
    // the eyes are dark-and-light features where the landmark says
    let eye = p(L::LEFT_EYE);
    let c = obs.rgb[(eye.x.round() as usize, eye.y.round() as usize)];
    assert!(c.iter().all(|&v| v < 90), "pupil colour {c:?}");
    // root hint: arc length grows from the root
    match &obs.root_hint {
        hairloop_api::RootHint::Map(m) => {
            let finite = m.data().iter().filter(|v| v.is_finite()).count();
            assert_eq!(finite, hair);
        }
        other => panic!("{other:?}"),
    }
    // target truth from the current pose
    let t = gt.target.as_ref().unwrap();
    assert!(t.hair_mask.count() > 10_000);
}

#[test]
fn without_the_root_map_frames_carry_the_cameras_upward_rule_and_nothing_else_changes() {
    let mut with = world(3);
    let o = WorldOptions {
        root_map: false,
        ..WorldOptions::default()
    };
    let mut without = SimWorld::new(o, 3).unwrap();
    for (a, b) in [
        (with.capture().unwrap(), without.capture().unwrap()),
        (with.target(None).unwrap(), without.target(None).unwrap()),
    ] {
        assert!(matches!(a.root_hint, hairloop_api::RootHint::Map(_)));
        assert!(matches!(b.root_hint, hairloop_api::RootHint::Up));
        assert_eq!(a.rgb, b.rgb);
        let bits = |d: &[f32]| d.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a.depth.data()), bits(b.depth.data()));
    }
}

#[test]
fn targets_have_their_own_pose_unless_told_otherwise() {
    let mut w = world(1);
    let own = w.target(None).unwrap();
    let cur = w.capture().unwrap();
    let e = |o: &Observation| o.landmarks.as_ref().unwrap().get("left_eye").unwrap();
    assert!((e(&own) - e(&cur)).norm() > 3.0);
    assert_eq!(w.target_names(), vec!["part-5-5", "natural", "part-7-3"]);
    let t7 = w.target(Some("part-7-3")).unwrap();
    assert_ne!(t7.rgb, own.rgb);
    assert!(matches!(
        w.target(Some("mohawk")),
        Err(StageError::Input(_))
    ));

    let mut o = WorldOptions::default();
    o.target_view.same_pose = true;
    o.target_view.same_appearance = true;
    o.initial = "part-5-5".into();
    let mut same = SimWorld::new(o, 1).unwrap();
    let t = same.target(None).unwrap();
    let c = same.capture().unwrap();
    assert_eq!(t.landmarks, c.landmarks);
    // the same style, pose and look: the target truth matches the target image's truth
    let gt = t.ground_truth.unwrap();
    let tt = c.ground_truth.unwrap().target.unwrap();
    assert_eq!(gt.hair_mask, tt.hair_mask);
}

/// By default the target shows another head: its own root layout, strand count, lengths and
/// hairline, so no target strand starts at a root of the mannequin's hair; `same_head` brings
/// back the mannequin's own hair in the target style.
#[test]
fn the_target_is_another_head_unless_same_head() {
    let roots = |hair: &hairloop_sim::hair::Hair| -> Vec<hairloop_api::Vec3> {
        (0..hair.strands).map(|i| hair.strand(i)[0]).collect()
    };
    let length =
        |hair: &hairloop_sim::hair::Hair, i: usize| hair.seg_len[i] * (hair.particles - 1) as f64;
    let w = world(1);
    let scene = w.scene();
    let s = scene.lock().unwrap();
    let style = Style::parse("part-5-5").unwrap();
    let (own, other) = (s.style_hair(style), s.target_hair(style));
    assert_eq!(own.strands, 600);
    assert_eq!(other.strands, 520);
    let own_roots = roots(&own);
    let mut nearest: Vec<f64> = roots(&other)
        .iter()
        .map(|r| {
            own_roots
                .iter()
                .map(|q| (r - q).norm())
                .fold(f64::INFINITY, f64::min)
        })
        .collect();
    nearest.sort_by(f64::total_cmp);
    let median_mm = nearest[nearest.len() / 2] * 1000.0;
    assert!(
        median_mm > 1.0,
        "target roots {median_mm:.2} mm from the mannequin's"
    );
    let mean = |h: &hairloop_sim::hair::Hair| {
        (0..h.strands).map(|i| length(h, i)).sum::<f64>() / h.strands as f64
    };
    assert!(
        mean(&other) > mean(&own) + 0.004,
        "target strands are longer"
    );
    // the raised hairline: the target's lowest root sits higher on the head (y is down)
    let lowest = |rs: &[hairloop_api::Vec3]| rs.iter().map(|r| r.y).fold(f64::MIN, f64::max);
    assert!(lowest(&roots(&other)) < lowest(&own_roots) - 0.002);
    drop(s);

    let mut o = WorldOptions::default();
    o.target_view.same_head = true;
    let same = SimWorld::new(o, 1).unwrap();
    let scene = same.scene();
    let s = scene.lock().unwrap();
    assert_eq!(s.target_hair(style).pos, s.style_hair(style).pos);
}
#[test]
fn arm_needs_world_sim_and_rejects_bad_poses() {
    match SimArm::new(None, 1) {
        Err(StageError::Input(m)) => assert!(m.contains("world `sim`"), "{m}"),
        Err(e) => panic!("{e:?}"),
        Ok(_) => panic!("arm without world"),
    }
    let other: std::sync::Arc<dyn std::any::Any + Send + Sync> = std::sync::Arc::new(5u32);
    assert!(matches!(
        SimArm::new(Some(other), 1),
        Err(StageError::Input(_))
    ));

    let w = world(1);
    let mut arm = SimArm::new(w.shared_state(), 1).unwrap();
    let mut t = script::trajectory_along(
        &[
            hairloop_api::Vec3::new(0.0, -0.05, 0.36),
            hairloop_api::Vec3::new(0.01, -0.05, 0.36),
        ],
        &[hairloop_api::Vec3::z(), hairloop_api::Vec3::z()],
        0.004,
        0.02,
        0,
    );
    assert_eq!(t.waypoints[0].phase, Phase::Approach);
    t.waypoints[1].camera.translation.vector.x = f64::NAN;
    assert!(matches!(arm.execute(&t), Err(StageError::Input(_))));
    // an empty trajectory does nothing
    t.waypoints.clear();
    assert_eq!(arm.execute(&t).unwrap().waypoints_done, 0);
}

#[test]
fn plugins_register_world_and_arm_with_strict_options() {
    let plugins = hairloop_sim::plugins();
    assert_eq!(plugins.len(), 2);
    let world = &plugins[0];
    assert_eq!(world.info.name, "sim");
    let bad: toml::Table = toml::from_str("[comb]\nwidth = 1.0").unwrap();
    match (world.validate)(&bad) {
        Err(StageError::Options { key, .. }) => assert_eq!(key, "comb.width"),
        other => panic!("{other:?}"),
    }
    (world.validate)(&toml::Table::new()).unwrap();
    let ctx = StageContext::detached(1);
    let small: toml::Table =
        toml::from_str("width = 128\nheight = 96\n[hair]\nstrands = 50").unwrap();
    let mut w = match &world.factory {
        hairloop_api::Factory::World(make) => make(&small, &ctx).unwrap(),
        _ => panic!("world factory"),
    };
    let obs = w.capture().unwrap();
    assert_eq!((obs.rgb.width(), obs.rgb.height()), (128, 96));
    let mut arm_ctx = StageContext::detached(2);
    arm_ctx.world_state = w.shared_state();
    match &plugins[1].factory {
        hairloop_api::Factory::Arm(make) => {
            make(&toml::Table::new(), &arm_ctx).unwrap();
            let typo: toml::Table = toml::from_str("speed = 1").unwrap();
            assert!(matches!(
                make(&typo, &arm_ctx),
                Err(StageError::Options { .. })
            ));
        }
        _ => panic!("arm factory"),
    }
}

#[test]
fn render_to_dir_writes_the_cli_files() {
    let dir = std::env::temp_dir().join(format!("hairloop-sim-test-{}", std::process::id()));
    let opts: toml::Table = toml::from_str("width = 160\nheight = 160").unwrap();
    let files = hairloop_sim::render_to_dir("part-7-3", 2, &opts, &dir).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    for n in [
        "rgb.png",
        "depth.png",
        "mask.png",
        "orientation.png",
        "landmarks.json",
        "intrinsics.json",
    ] {
        assert!(names.contains(&n.to_string()), "{n} missing");
    }
    let decoder = png::Decoder::new(std::fs::File::open(dir.join("depth.png")).unwrap());
    let reader = decoder.read_info().unwrap();
    assert_eq!(reader.info().bit_depth, png::BitDepth::Sixteen);
    let lm: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("landmarks.json")).unwrap())
            .unwrap();
    assert!(lm.get("nose_tip").is_some());
    assert!(matches!(
        hairloop_sim::render_to_dir("mohawk", 1, &opts, &dir),
        Err(StageError::Options { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_rehearsal_shows_what_the_arm_then_does_and_changes_nothing() {
    // noiseless execution, so the rehearsal's own noise seed cannot differ from the arm's
    let mut o = WorldOptions::default();
    (o.comb.jitter, o.comb.jitter_deg, o.comb.slip) = (0.0, 0.0, 0.0);
    let mut w = SimWorld::new(o, 3).unwrap();
    let (target, pose) = {
        let scene = w.scene();
        let s = scene.lock().unwrap();
        (
            s.style_hair(Style::parse(&s.options.target).unwrap()),
            s.pose.clone(),
        )
    };
    let strokes = script::target_strokes(&target, &pose, 4, 0.01, 0.004);
    let before = w.capture().unwrap();
    let truth = |obs: &Observation| obs.ground_truth.clone().unwrap();
    let rehearsed = w.rehearse(&strokes).expect("world sim rehearses").unwrap();
    let again = w.rehearse(&strokes).unwrap().unwrap();
    assert_eq!(rehearsed.orientation, again.orientation, "deterministic");
    // the world is untouched: the same truth as before, and no stroke counted
    let after = w.capture().unwrap();
    assert_eq!(truth(&after).orientation, truth(&before).orientation);
    assert_eq!(truth(&after).hair_mask, truth(&before).hair_mask);
    assert_eq!(w.scene().lock().unwrap().strokes, 0);
    let changed = rehearsed
        .orientation
        .angle
        .data()
        .iter()
        .zip(truth(&before).orientation.angle.data())
        .filter(|(a, b)| (*a - *b).abs() > 0.1)
        .count();
    assert!(changed > 1000, "the strokes moved hair: {changed} px");
    // executed for real, the strokes leave exactly the rehearsed truth
    let mut arm = SimArm::new(w.shared_state(), 9).unwrap();
    for t in &strokes {
        arm.execute(t).unwrap();
    }
    let combed = truth(&w.capture().unwrap());
    assert_eq!(combed.orientation, rehearsed.orientation);
    assert_eq!(combed.hair_mask, rehearsed.hair_mask);
    assert!(
        rehearsed.target.is_some(),
        "scored against the target's truth"
    );
}
