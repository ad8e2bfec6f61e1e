//! Planning and trajectories for one iteration, and its pictures.

use crate::config::Settings;
use crate::{image_io, render};
use hairloop_api::{derive_seed, Observation, StageError, StrandSelector, Stroke, Trajectory};
use hairloop_perceive::Perceived;
use hairloop_plan::{Plan, PlanInput};
use hairloop_trajectory::Refusal;
use std::path::Path;

/// The strokes for this iteration (paper §III-C). Strokes are cut where they would enter the
/// face keep-out zone of `[safety]`, widened so the whole comb stays out, so the planner does
/// not propose what the safety check must then refuse.
pub fn plan(
    current: &Observation,
    seen: &Perceived,
    selector: &mut dyn StrandSelector,
    settings: &Settings,
    seed: u64,
) -> Result<Plan, StageError> {
    let input = PlanInput {
        hair: seen.hair(&current.root_hint),
        seed,
    };
    let keep_out = match (&current.landmarks, settings.safety.face_keep_out) {
        (Some(landmarks), true) => hairloop_plan::face_keep_out(
            landmarks,
            current.rgb.width(),
            current.rgb.height(),
            hairloop_trajectory::planning_face_margin_px(current, &settings.safety),
        ),
        _ => None,
    };
    hairloop_plan::plan_avoiding(&input, keep_out.as_ref(), selector, &settings.planning)
}

/// Every stroke lifted to 3D and checked (paper §III-D), before anything moves: a trajectory,
/// or the reason it is refused.
pub fn trajectories(
    strokes: &[Stroke],
    current: &Observation,
    settings: &Settings,
    seed: u64,
) -> Vec<Result<Trajectory, Refusal>> {
    strokes
        .iter()
        .enumerate()
        .map(|(i, s)| {
            hairloop_trajectory::plan_and_check(
                s,
                current,
                &settings.trajectory,
                &settings.safety,
                derive_seed(seed, &format!("trajectory/{i}")),
                i,
            )
        })
        .collect()
}

/// Pictures of one iteration: the current image, the aligned target, the difference heat-map
/// and (when strokes were planned) the plan overlay.
pub fn save_pictures(
    dir: &Path,
    iteration: u32,
    current: &Observation,
    seen: &Perceived,
    plan: Option<&Plan>,
) -> Result<(), String> {
    let name = |what: &str| dir.join(format!("iter-{iteration:03}-{what}.png"));
    image_io::write_rgb(&name("current"), &current.rgb)?;
    image_io::write_rgb(&name("target-aligned"), &seen.aligned_rgb)?;
    image_io::write_rgb(
        &name("difference"),
        &render::heatmap(&current.rgb, &seen.difference),
    )?;
    if let Some(plan) = plan {
        image_io::write_rgb(
            &name("plan"),
            &hairloop_plan::draw_overlay(&current.rgb, plan, &seen.difference),
        )?;
    }
    Ok(())
}
