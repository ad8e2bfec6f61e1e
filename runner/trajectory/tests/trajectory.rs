//! Trajectories planned and checked on synthetic RGB-D frames made here.

use hairloop_api::{
    DepthMap, Grid, Intrinsics, Landmarks, Observation, Phase, Pose, RootHint, Stroke, Trajectory,
    Vec2, Vec3,
};
use hairloop_trajectory::{
    check, check_transit, plan_and_check, plan_trajectory, planning_face_margin_px,
    trim_above_face, ArmAt, KeepOutBox, Rule, SafetyConfig, TrajectoryConfig, Transform,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const SIZE: usize = 512;

fn intrinsics() -> Intrinsics {
    Intrinsics {
        fx: 600.0,
        fy: 600.0,
        cx: 256.0,
        cy: 256.0,
        width: SIZE,
        height: SIZE,
    }
}

fn landmarks() -> Landmarks {
    let mut lm = Landmarks::default();
    lm.insert(Landmarks::LEFT_BROW, Vec2::new(200.0, 262.0));
    lm.insert(Landmarks::RIGHT_BROW, Vec2::new(312.0, 262.0));
    lm.insert(Landmarks::LEFT_EYE, Vec2::new(205.0, 290.0));
    lm.insert(Landmarks::RIGHT_EYE, Vec2::new(307.0, 290.0));
    lm
}

fn observation(depth: DepthMap) -> Observation {
    Observation {
        rgb: Grid::new(SIZE, SIZE, [0, 0, 0]),
        depth,
        intrinsics: intrinsics(),
        landmarks: Some(landmarks()),
        supplied_mask: None,
        ground_truth: None,
        root_hint: RootHint::Up,
    }
}

/// A spherical head (centre 0.42 m ahead, radius 9 cm) in front of a wall at 1.5 m.
fn head_depth() -> DepthMap {
    let k = intrinsics();
    let c = Vec3::new(0.0, 0.0, 0.42);
    let r = 0.09;
    Grid::from_fn(SIZE, SIZE, |x, y| {
        let d = k.unproject(&Vec2::new(x as f64, y as f64), 1.0).normalize();
        // |t d − c|² = r²
        let b = d.dot(&c);
        let disc = b * b - (c.norm_squared() - r * r);
        if disc < 0.0 {
            1.5
        } else {
            ((b - disc.sqrt()) * d.z) as f32
        }
    })
}

/// A plane with inward normal `n` through (0, 0, 0.4), with noise and outlier pixels.
fn plane_depth(n: Vec3, noise: f64, outliers: f64, seed: u64) -> DepthMap {
    let k = intrinsics();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let p0 = Vec3::new(0.0, 0.0, 0.4);
    Grid::from_fn(SIZE, SIZE, |x, y| {
        let d = k.unproject(&Vec2::new(x as f64, y as f64), 1.0);
        let t = n.dot(&p0) / n.dot(&d);
        if rng.gen_bool(outliers) {
            rng.gen_range(0.2..0.8) as f32
        } else {
            let jitter = if noise > 0.0 {
                rng.gen_range(-noise..noise)
            } else {
                0.0
            };
            (t + jitter) as f32
        }
    })
}

fn stroke(points: &[(f64, f64)]) -> Stroke {
    Stroke {
        path: points.iter().map(|&(x, y)| Vec2::new(x, y)).collect(),
        ..Default::default()
    }
}

fn contacts(t: &Trajectory) -> Vec<&Pose> {
    t.waypoints
        .iter()
        .filter(|w| w.phase == Phase::Contact)
        .map(|w| &w.camera)
        .collect()
}

fn axes(p: &Pose) -> (Vec3, Vec3, Vec3) {
    let r = p.rotation.to_rotation_matrix();
    let m = r.matrix();
    (
        m.column(0).into_owned(),
        m.column(1).into_owned(),
        m.column(2).into_owned(),
    )
}

#[test]
fn plane_recovered_from_noisy_depth_with_outliers_within_two_degrees() {
    let n = Vec3::new(0.25, -0.35, 1.0).normalize();
    let obs = observation(plane_depth(n, 0.001, 0.2, 3));
    let t = plan_trajectory(
        &stroke(&[(220.0, 180.0), (260.0, 230.0), (290.0, 300.0)]),
        &obs,
        &TrajectoryConfig::default(),
        1,
        0,
    )
    .unwrap();
    for pose in contacts(&t) {
        let (_, _, z) = axes(pose);
        let angle = z.dot(&n).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 2.0, "tool z {angle:.2}° from the plane normal");
    }
}

#[test]
fn tool_frames_are_orthonormal_right_handed_and_follow_the_path() {
    let obs = observation(head_depth());
    let s = stroke(&[(230.0, 150.0), (250.0, 190.0), (290.0, 230.0)]);
    let t = plan_trajectory(&s, &obs, &TrajectoryConfig::default(), 5, 2).unwrap();
    assert_eq!(t.stroke, 2);
    assert_eq!(t.waypoints.first().unwrap().phase, Phase::Approach);
    assert_eq!(t.waypoints.last().unwrap().phase, Phase::Retreat);
    let c = contacts(&t);
    assert!(c.len() >= 10, "{} contact poses", c.len());
    for w in &t.waypoints {
        let (x, y, z) = axes(&w.camera);
        for v in [x, y, z] {
            assert!((v.norm() - 1.0).abs() < 1e-9);
        }
        assert!(x.dot(&y).abs() < 1e-9 && y.dot(&z).abs() < 1e-9 && z.dot(&x).abs() < 1e-9);
        assert!((x - y.cross(&z)).norm() < 1e-9, "x = y × z");
        assert!((x.cross(&y) - z).norm() < 1e-9, "right-handed");
        // z presses into the head: away from the camera
        assert!(z.z > 0.5);
    }
    // y follows the stroke: its image direction agrees with the path's
    let k = obs.intrinsics;
    for pair in c.windows(2) {
        let a = k.project(&pair[0].translation.vector);
        let b = k.project(&pair[1].translation.vector);
        let (_, y, _) = axes(pair[0]);
        let ahead = k.project(&(pair[0].translation.vector + y * 0.002)) - a;
        assert!(ahead.normalize().dot(&(b - a).normalize()) > 0.8);
    }
    // contact poses sit on the sphere, pressed 3 mm in; spacing as configured
    let centre = Vec3::new(0.0, 0.0, 0.42);
    for p in &c {
        let r = (p.translation.vector - centre).norm();
        assert!((r - (0.09 - 0.003)).abs() < 0.003, "radius {r}");
    }
    for pair in c.windows(2) {
        let d = (pair[1].translation.vector - pair[0].translation.vector).norm();
        assert!((d - 0.003).abs() < 0.0015, "spacing {d}");
    }
    // approach is lifted towards the camera from the first contact
    let first = c[0].translation.vector;
    let approach = t.waypoints[0].camera.translation.vector;
    assert!(approach.z < first.z - 0.02);
}

#[test]
fn flange_pose_is_camera_to_base_times_comb_pose_times_tool_offset_inverse() {
    let cfg = TrajectoryConfig::default();
    let (cam_to_base, tool) = cfg.poses().unwrap();
    let obs = observation(head_depth());
    let t = plan_trajectory(&stroke(&[(256.0, 160.0), (256.0, 220.0)]), &obs, &cfg, 1, 0).unwrap();
    for w in &t.waypoints {
        let tip_in_base = w.base * tool;
        let expected = cam_to_base * w.camera;
        assert!(
            (tip_in_base.to_homogeneous() - expected.to_homogeneous())
                .abs()
                .max()
                < 1e-9
        );
    }
}

#[test]
fn default_safety_accepts_the_fringe_and_refuses_the_face() {
    let obs = observation(head_depth());
    let cfg = TrajectoryConfig::default();
    let safety = SafetyConfig::default();
    for (i, s) in [
        stroke(&[(256.0, 150.0), (262.0, 200.0), (280.0, 240.0)]),
        stroke(&[(200.0, 170.0), (230.0, 230.0)]),
        stroke(&[(320.0, 160.0), (290.0, 235.0)]),
    ]
    .iter()
    .enumerate()
    {
        plan_and_check(s, &obs, &cfg, &safety, 9, i)
            .unwrap_or_else(|r| panic!("fringe stroke {i} refused: {r}"));
    }
    let eyes = stroke(&[(256.0, 240.0), (256.0, 300.0)]);
    let r = plan_and_check(&eyes, &obs, &cfg, &safety, 9, 3).unwrap_err();
    assert_eq!(r.rule, Rule::Face);
    assert_eq!(r.stroke, 3);
    assert!(r.pose.is_some() && r.position.is_some());
    let msg = r.to_string();
    assert!(
        msg.contains("stroke 3") && msg.contains("face-keep-out"),
        "{msg}"
    );

    // without landmarks the face cannot be located: refuse rather than guess
    let mut blind = obs.clone();
    blind.landmarks = None;
    let t = plan_trajectory(
        &stroke(&[(256.0, 150.0), (256.0, 200.0)]),
        &blind,
        &cfg,
        1,
        0,
    )
    .unwrap();
    assert_eq!(check(&t, &blind, &safety).unwrap_err().rule, Rule::Face);
    let off = SafetyConfig {
        face_keep_out: false,
        ..SafetyConfig::default()
    };
    check(&t, &blind, &off).unwrap();
}

#[test]
fn out_of_workspace_pose_is_refused_with_the_pose_and_the_rule() {
    let obs = observation(head_depth());
    let cfg = TrajectoryConfig {
        // the robot 0.5 m farther back: the head is out of its box
        camera_to_base: Transform::from_xyz_rpy([-0.65, 0.0, 0.13], [-90.0, 0.0, -90.0]),
        ..TrajectoryConfig::default()
    };
    let t = plan_trajectory(&stroke(&[(256.0, 150.0), (256.0, 200.0)]), &obs, &cfg, 1, 0).unwrap();
    let r = check(&t, &obs, &SafetyConfig::default()).unwrap_err();
    assert_eq!(r.rule, Rule::Workspace);
    assert_eq!(r.pose, Some(0), "the approach is the first pose out");
    let msg = r.to_string();
    assert!(
        msg.contains("pose 0") && msg.contains("workspace") && msg.contains("base"),
        "{msg}"
    );

    // a keep-out box around the fringe
    let safety = SafetyConfig {
        keep_out: vec![KeepOutBox {
            name: "fringe".into(),
            min_m: [0.0, -0.2, 0.0],
            max_m: [0.3, 0.2, 0.4],
        }],
        ..SafetyConfig::default()
    };
    let t = plan_trajectory(
        &stroke(&[(256.0, 150.0), (256.0, 200.0)]),
        &obs,
        &TrajectoryConfig::default(),
        1,
        0,
    )
    .unwrap();
    let r = check(&t, &obs, &safety).unwrap_err();
    assert_eq!(r.rule, Rule::KeepOut);
    assert!(r.to_string().contains("`fringe`"));

    // speed over the cap
    let mut fast = t.clone();
    fast.speed = 0.2;
    assert_eq!(
        check(&fast, &obs, &SafetyConfig::default())
            .unwrap_err()
            .rule,
        Rule::Speed
    );
    // with a person under the comb the slower cap applies: 2 cm/s passes for a mannequin only
    let mut brisk = t.clone();
    brisk.speed = 0.02;
    let person = SafetyConfig {
        person: true,
        ..SafetyConfig::default()
    };
    assert!(check(&brisk, &obs, &SafetyConfig::default()).is_ok());
    let r = check(&brisk, &obs, &person).unwrap_err();
    assert_eq!(r.rule, Rule::Speed);
    assert!(r.to_string().contains("person_max_speed_m_s = 0.01"), "{r}");
    brisk.speed = 0.01;
    assert!(check(&brisk, &obs, &person).is_ok());
    // a jump between contact poses
    let mut jump = t.clone();
    jump.waypoints[3].camera.translation.vector.x += 0.05;
    assert_eq!(
        check(&jump, &obs, &SafetyConfig::default())
            .unwrap_err()
            .rule,
        Rule::Step
    );
}

#[test]
fn depth_holes_are_filled_from_neighbours_or_refused() {
    let mut depth = head_depth();
    // a 5×5 hole on the stroke: filled
    for y in 178..183 {
        for x in 254..259 {
            depth[(x, y)] = 0.0;
        }
    }
    let obs = observation(depth.clone());
    let s = stroke(&[(256.0, 150.0), (256.0, 210.0)]);
    plan_trajectory(&s, &obs, &TrajectoryConfig::default(), 1, 0).unwrap();
    // a 30×30 hole: no reading within the fill radius
    for y in 165..195 {
        for x in 241..271 {
            depth[(x, y)] = f32::NAN;
        }
    }
    let r =
        plan_trajectory(&s, &observation(depth), &TrajectoryConfig::default(), 1, 0).unwrap_err();
    assert_eq!(r.rule, Rule::Depth);
    assert!(r.to_string().contains("pixel 256.0"), "{r}");
}

#[test]
fn sharp_turns_are_spread_over_poses() {
    let obs = observation(plane_depth(Vec3::z(), 0.0, 0.0, 1));
    let cfg = TrajectoryConfig {
        max_rotation_step_deg: 5.0,
        ..TrajectoryConfig::default()
    };
    // right, then straight down: a 90° turn at the corner
    let s = stroke(&[(150.0, 150.0), (250.0, 150.0), (250.0, 250.0)]);
    let t = plan_trajectory(&s, &obs, &cfg, 1, 0).unwrap();
    let mut largest: f64 = 0.0;
    for w in t.waypoints.windows(2) {
        largest = largest.max(
            w[0].camera
                .rotation
                .angle_to(&w[1].camera.rotation)
                .to_degrees(),
        );
    }
    assert!(largest <= 5.0 + 1e-6, "turned {largest}° in one step");
    let (_, y_end, _) = axes(&t.waypoints.last().unwrap().camera);
    assert!(y_end.y > 0.99, "ends combing down: {y_end:?}");
}

#[test]
fn planning_is_deterministic_per_seed_and_refuses_bad_strokes() {
    let obs = observation(plane_depth(
        Vec3::new(0.1, -0.2, 1.0).normalize(),
        0.002,
        0.1,
        4,
    ));
    let s = stroke(&[(200.0, 200.0), (260.0, 260.0)]);
    let cfg = TrajectoryConfig::default();
    assert_eq!(
        plan_trajectory(&s, &obs, &cfg, 11, 0).unwrap(),
        plan_trajectory(&s, &obs, &cfg, 11, 0).unwrap()
    );
    let r = plan_trajectory(&stroke(&[(10.0, 10.0)]), &obs, &cfg, 1, 4).unwrap_err();
    assert_eq!((r.rule, r.stroke), (Rule::Stroke, 4));
    let r = plan_trajectory(&stroke(&[(10.0, 10.0), (900.0, 10.0)]), &obs, &cfg, 1, 0).unwrap_err();
    assert_eq!(r.rule, Rule::Stroke);
    let r =
        plan_trajectory(&stroke(&[(10.0, 10.0), (f64::NAN, 10.0)]), &obs, &cfg, 1, 0).unwrap_err();
    assert_eq!(r.rule, Rule::NonFinite);
    // no depth at all: no plane
    let empty = observation(Grid::new(SIZE, SIZE, 0.0));
    assert_eq!(
        plan_trajectory(&s, &empty, &cfg, 1, 0).unwrap_err().rule,
        Rule::Plane
    );
}

#[test]
fn strokes_trimmed_above_the_face_pass_the_check() {
    let obs = observation(head_depth());
    let (cfg, safety) = (TrajectoryConfig::default(), SafetyConfig::default());
    // combs the fringe down over the brows into the eyes
    let long = stroke(&[(256.0, 150.0), (256.0, 230.0), (256.0, 300.0)]);
    assert_eq!(
        plan_and_check(&long, &obs, &cfg, &safety, 1, 0)
            .unwrap_err()
            .rule,
        Rule::Face
    );
    let short = trim_above_face(&long, &obs, &safety, 8.0).unwrap();
    let end = *short.path.last().unwrap();
    assert!(
        (end.y - (262.0 - 5.0 - 8.0)).abs() < 1e-9,
        "ends at the raised brow line: {end:?}"
    );
    assert_eq!(short.path.len(), 3);
    plan_and_check(&short, &obs, &cfg, &safety, 1, 0).unwrap();
    // a stroke that starts in the face has nothing left
    assert!(trim_above_face(
        &stroke(&[(256.0, 280.0), (256.0, 300.0)]),
        &obs,
        &safety,
        0.0
    )
    .is_none());
}

#[test]
fn the_whole_row_of_tines_is_kept_out_of_the_face() {
    let obs = observation(head_depth());
    let (cfg, safety) = (TrajectoryConfig::default(), SafetyConfig::default());
    // a sideways stroke 15 px above the brow line: its centre clears the line, but a comb
    // combing sideways has its row of tines upright, and its lower end reaches the eyes
    let sideways = stroke(&[(220.0, 242.0), (290.0, 242.0)]);
    let r = plan_and_check(&sideways, &obs, &cfg, &safety, 1, 0).unwrap_err();
    assert_eq!(r.rule, Rule::Face);
    assert!(r.detail.contains("end"), "{r}");
    let narrow = SafetyConfig {
        comb_half_width_m: 0.0,
        ..SafetyConfig::default()
    };
    plan_and_check(&sideways, &obs, &cfg, &narrow, 1, 0).unwrap();
    // kept above the planning margin, the same sideways stroke passes with the full comb
    let margin = planning_face_margin_px(&obs, &safety);
    // 5 px + 2 cm at ~0.34 m with f = 600 px: about 40 px
    assert!(
        (margin - (5.0 + 0.02 * 600.0 / 0.34)).abs() < 3.0,
        "{margin}"
    );
    let y = 262.0 - margin - 1.0;
    plan_and_check(
        &stroke(&[(220.0, y), (290.0, y)]),
        &obs,
        &cfg,
        &safety,
        1,
        0,
    )
    .unwrap();
}

#[test]
fn a_keep_out_box_between_two_poses_or_between_two_strokes_refuses_the_move() {
    let obs = observation(head_depth());
    let cfg = TrajectoryConfig::default();
    let t = plan_trajectory(&stroke(&[(256.0, 150.0), (256.0, 200.0)]), &obs, &cfg, 1, 0).unwrap();
    let safety = SafetyConfig::default();
    check(&t, &obs, &safety).unwrap();
    // a thin box across the middle of the move from the approach pose to the first contact:
    // neither pose is in it
    let (a, b) = (
        t.waypoints[0].base.translation.vector,
        t.waypoints[1].base.translation.vector,
    );
    let mid = (a + b) / 2.0;
    let thin = |name: &str, at: Vec3| KeepOutBox {
        name: name.into(),
        min_m: [at.x - 0.0005, at.y - 0.0005, at.z - 0.0005],
        max_m: [at.x + 0.0005, at.y + 0.0005, at.z + 0.0005],
    };
    let cable = SafetyConfig {
        keep_out: vec![thin("cable", mid)],
        ..SafetyConfig::default()
    };
    assert!(!cable.keep_out[0].contains(&a) && !cable.keep_out[0].contains(&b));
    let r = check(&t, &obs, &cable).unwrap_err();
    assert_eq!((r.rule, r.pose), (Rule::KeepOut, Some(1)));
    assert!(
        r.to_string().contains("the move to the") && r.to_string().contains("`cable`"),
        "{r}"
    );
    // between the last pose the arm was sent to and the stroke's first
    let from = Pose::translation(a.x, a.y + 0.1, a.z);
    let on_the_way = (from.translation.vector + a) / 2.0;
    let tripod = SafetyConfig {
        keep_out: vec![thin("tripod", on_the_way)],
        ..SafetyConfig::default()
    };
    check(&t, &obs, &tripod).unwrap();
    let r = check_transit(&ArmAt::AfterStroke(from), &t, &obs, &cfg, &tripod).unwrap_err();
    assert_eq!(r.rule, Rule::KeepOut);
    assert!(
        r.to_string()
            .contains("first pose from the previous stroke's last pose")
            && r.to_string().contains("`tripod`"),
        "{r}"
    );
    check_transit(&ArmAt::AfterStroke(from), &t, &obs, &cfg, &safety).unwrap();
    // an arm standing with its comb in front of the face (below the brow line, y 262) would
    // cross the face on its way up: refused, though no box is in the way
    let low = plan_trajectory(&stroke(&[(256.0, 300.0), (256.0, 320.0)]), &obs, &cfg, 1, 0);
    let standing = low.unwrap().waypoints[0].base;
    let r = check_transit(&ArmAt::Standing(standing), &t, &obs, &cfg, &safety).unwrap_err();
    assert_eq!(r.rule, Rule::Face);
    assert!(
        r.to_string()
            .contains("first pose from where the arm stands, 0 mm along it")
            && r.to_string().contains("below the brow line"),
        "{r}"
    );
    let unguarded = SafetyConfig {
        face_keep_out: false,
        ..SafetyConfig::default()
    };
    check_transit(&ArmAt::Standing(standing), &t, &obs, &cfg, &unguarded).unwrap();
}
