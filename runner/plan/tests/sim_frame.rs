//! End to end on a frame of the simulated mannequin: regions, current strands, both
//! selectors, strokes and the overlay.

mod support;

use hairloop_api::{angular_distance, Stroke};
use hairloop_plan::{draw_overlay, plan_avoiding, PlanningConfig};
use support::sim_frame::SimFrame;

/// Mean directed angle between the stroke's travel and the target field, over the stroke's
/// points on target hair past the comb-length lead-in.
fn misalignment_to_target(frame: &SimFrame, stroke: &Stroke, lead_in: f64) -> (f64, usize) {
    let root = stroke.origin.root.unwrap();
    let mut sum = 0.0;
    let mut n = 0;
    for w in stroke.path.windows(2) {
        if (w[0] - root).norm() < lead_in * 0.5 && n == 0 {
            continue;
        }
        let d = w[1] - w[0];
        let Some(true) = frame.target_hair.at(w[0]).copied() else {
            continue;
        };
        let theta = d.y.atan2(d.x) as f32;
        let target = *frame.target.angle.at(w[0]).unwrap();
        sum += angular_distance(theta, target, true) as f64;
        n += 1;
    }
    (sum / n.max(1) as f64, n)
}

#[test]
fn both_selectors_plan_strokes_that_follow_the_target() {
    let frame = SimFrame::new(1);
    assert!(frame.difference.score > 0.2, "natural vs part-5-5 differ");
    let cfg = PlanningConfig::default();
    let mut rc = hairloop_root_centric::RootCentric::new(Default::default());
    let p = plan_avoiding(&frame.input(7), Some(&frame.keep_out), &mut rc, &cfg).unwrap();
    let mut random = hairloop_random::RandomSelector::new(
        hairloop_random::Variant::Anywhere,
        Default::default(),
    );
    let a = plan_avoiding(&frame.input(7), Some(&frame.keep_out), &mut random, &cfg).unwrap();
    if let Ok(dir) = std::env::var("HAIRLOOP_PLAN_OVERLAY_DIR") {
        let img = draw_overlay(&frame.observation.rgb, &p, &frame.difference);
        write_ppm(
            &img,
            &std::path::Path::new(&dir).join("overlay-root-centric.ppm"),
        );
        let img = draw_overlay(&frame.observation.rgb, &a, &frame.difference);
        write_ppm(&img, &std::path::Path::new(&dir).join("overlay-random.ppm"));
    }
    assert!(!p.regions.is_empty());
    assert!(!p.candidates.is_empty());
    assert_eq!(p.strokes.len(), 1);
    let s = &p.strokes[0];
    let root = s.origin.root.unwrap();
    // the comb engages at a current root, at most comb_length before it, on hair
    assert!(p.candidates.iter().any(|c| c.strand.points[0] == root));
    assert!((s.path[0] - root).norm() <= cfg.comb_length_px + 1e-6);
    let on_hair = |m: &hairloop_api::Mask| m.at(s.path[0]).copied() == Some(true);
    assert!(on_hair(&frame.current_hair) || on_hair(&frame.target_hair));
    // never into the face
    for stroke in p.strokes.iter() {
        assert!(stroke
            .path
            .iter()
            .all(|q| frame.keep_out.at(*q) != Some(&true)));
    }
    assert!(s.origin.fallback || s.origin.cluster_size >= 5);
    let (err, n) = misalignment_to_target(&frame, s, cfg.comb_length_px);
    assert!(
        n > 10 && err < 0.35,
        "root-centric stroke off the target field: {err} rad over {n}"
    );

    let b = plan_avoiding(&frame.input(7), Some(&frame.keep_out), &mut random, &cfg).unwrap();
    assert_eq!(a.strokes, b.strokes);
    let (err, n) = misalignment_to_target(&frame, &a.strokes[0], cfg.comb_length_px);
    assert!(
        n > 10 && err < 0.35,
        "random stroke off the target field: {err} rad over {n}"
    );

    let img = draw_overlay(&frame.observation.rgb, &p, &frame.difference);
    let magenta = img.data().iter().filter(|&&c| c == [255, 0, 200]).count();
    assert!(magenta > 50, "stroke drawn: {magenta} px");
}

#[test]
fn the_other_baselines_seed_in_the_regions_or_engage_the_current_roots() {
    use hairloop_random::{RandomSelector, Variant};
    let frame = SimFrame::new(1);
    let cfg = PlanningConfig {
        strokes_per_iteration: 3,
        ..PlanningConfig::default()
    };
    let plan = |variant| {
        let mut selector = RandomSelector::new(variant, Default::default());
        plan_avoiding(&frame.input(7), Some(&frame.keep_out), &mut selector, &cfg).unwrap()
    };

    // random-in-region: every target strand passes through a significant region (its seed),
    // and is combed from its own root
    let p = plan(Variant::InRegion);
    assert!(!p.selections.is_empty());
    let w = frame.difference.values.width();
    let in_region: std::collections::HashSet<usize> = p
        .regions
        .iter()
        .flat_map(|r| r.pixels.iter().copied())
        .collect();
    let near_region = |q: &hairloop_api::Vec2| {
        (-2..=2i64).any(|dy| {
            (-2..=2i64).any(|dx| {
                let (x, y) = (q.x.round() as i64 + dx, q.y.round() as i64 + dy);
                x >= 0 && y >= 0 && in_region.contains(&(y as usize * w + x as usize))
            })
        })
    };
    for s in &p.selections {
        assert!(s.path.points.iter().any(near_region), "{:?}", s.path.points);
        assert_eq!(s.root, s.path.points[0]);
    }

    // random-at-root: every stroke engages the root of a current strand the planner traced
    let p = plan(Variant::AtRoot);
    assert!(!p.strokes.is_empty());
    for s in &p.strokes {
        let root = s.origin.root.unwrap();
        assert!(p.candidates.iter().any(|c| c.strand.points[0] == root));
        assert!(s.origin.region.is_some());
    }
}

/// For looking at the overlay while developing (PPM: no image crate needed).
fn write_ppm(img: &hairloop_api::RgbImage, path: &std::path::Path) {
    let mut bytes = format!("P6\n{} {}\n255\n", img.width(), img.height()).into_bytes();
    bytes.extend(img.data().iter().flatten());
    std::fs::write(path, bytes).unwrap();
}

/// Refuses every stroke and fails every rehearsal: a selector that consulted it would change.
struct Hostile;
impl hairloop_api::StrokeTrials for Hostile {
    fn check(&self, _: &Stroke) -> Result<(), String> {
        Err("refused".into())
    }
    fn rehearse(&self, _: &[Stroke]) -> Option<Result<f64, hairloop_api::StageError>> {
        Some(Err(hairloop_api::StageError::runtime("no")))
    }
}

#[test]
fn root_centric_and_random_never_consult_the_lab_so_their_plans_stay_as_they_were() {
    let frame = SimFrame::new(1);
    let cfg = PlanningConfig {
        strokes_per_iteration: 3,
        ..PlanningConfig::default()
    };
    for variant in [
        hairloop_random::Variant::Anywhere,
        hairloop_random::Variant::InRegion,
        hairloop_random::Variant::AtRoot,
    ] {
        let random = || hairloop_random::RandomSelector::new(variant, Default::default());
        let plain = plan_avoiding(&frame.input(3), Some(&frame.keep_out), &mut random(), &cfg);
        let asked = hairloop_plan::plan_with(
            &frame.input(3),
            Some(&frame.keep_out),
            &Hostile,
            &mut random(),
            &cfg,
        );
        assert_eq!(
            plain.unwrap().strokes,
            asked.unwrap().strokes,
            "{variant:?}"
        );
    }
    let rc = || hairloop_root_centric::RootCentric::new(Default::default());
    let plain = plan_avoiding(&frame.input(3), Some(&frame.keep_out), &mut rc(), &cfg).unwrap();
    let asked = hairloop_plan::plan_with(
        &frame.input(3),
        Some(&frame.keep_out),
        &Hostile,
        &mut rc(),
        &cfg,
    )
    .unwrap();
    assert_eq!(plain.strokes, asked.strokes);
    assert_eq!(plain.strokes.len(), 3);
}
