//! Planning and trajectories for one iteration, and its pictures.

use crate::config::Settings;
use crate::{image_io, render};
use hairloop_api::{
    derive_seed, Arm, Observation, Pose, StageError, StrandSelector, Stroke, StrokeTrials,
    Trajectory, World,
};
use hairloop_perceive::{Perceived, PerceptionConfig};
use hairloop_plan::{Plan, PlanInput};
use hairloop_trajectory::{ArmAt, Refusal};
use std::path::Path;

/// The strokes for this iteration (paper §III-C). Strokes are cut where they would enter the
/// face keep-out zone of `[safety]`, widened so the whole comb stays out, so the planner does
/// not propose what the safety check must then refuse. The selector may ask about candidate
/// strokes: their trajectory's checks, and a rehearsal in `world` ([`Trials`]).
pub fn plan(
    current: &Observation,
    seen: &Perceived,
    selector: &mut dyn StrandSelector,
    world: &dyn World,
    settings: &Settings,
    perception: &PerceptionConfig,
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
    let trials = Trials {
        current,
        world,
        settings,
        perception,
        directed: seen.difference.directed,
        seed,
    };
    hairloop_plan::plan_with(
        &input,
        keep_out.as_ref(),
        &trials,
        selector,
        &settings.planning,
    )
}

/// What the pipeline tells a selector about a candidate stroke before anything moves.
struct Trials<'a> {
    current: &'a Observation,
    world: &'a dyn World,
    settings: &'a Settings,
    perception: &'a PerceptionConfig,
    directed: bool,
    seed: u64,
}

impl Trials<'_> {
    fn lift(&self, stroke: &Stroke, index: usize) -> Result<Trajectory, Refusal> {
        hairloop_trajectory::plan_and_check(
            stroke,
            self.current,
            &self.settings.trajectory,
            &self.settings.safety,
            trajectory_seed(self.seed, index),
            index,
        )
    }
}

impl StrokeTrials for Trials<'_> {
    fn check(&self, stroke: &Stroke) -> Result<(), String> {
        self.lift(stroke, 0).map(|_| ()).map_err(|r| r.to_string())
    }

    fn rehearse(&self, strokes: &[Stroke]) -> Option<Result<f64, StageError>> {
        // what the loop would execute: each stroke lifted as the i-th, a refused one skipped
        let trajectories: Vec<Trajectory> = strokes
            .iter()
            .enumerate()
            .filter_map(|(i, s)| self.lift(s, i).ok())
            .collect();
        let truth = match self.world.rehearse(&trajectories)? {
            Ok(truth) => truth,
            Err(e) => return Some(Err(e)),
        };
        Some(
            hairloop_perceive::gt_score(&truth, self.directed, self.perception).ok_or_else(|| {
                StageError::runtime("the world's rehearsal has no target truth to score against")
            }),
        )
    }
}

fn trajectory_seed(iteration_seed: u64, index: usize) -> u64 {
    derive_seed(iteration_seed, &format!("trajectory/{index}"))
}

/// An iteration's strokes, checked before anything moves.
pub struct Checked {
    /// Per stroke, its trajectory or the reason it is refused.
    pub outcomes: Vec<Result<Trajectory, Refusal>>,
    /// Set when every stroke was refused for the move from where the arm stands: while it
    /// stands there no later iteration's stroke would be reached either, so the trial stops
    /// rather than record iterations that comb nothing.
    pub stranded: Option<Refusal>,
}

/// Every stroke lifted to 3D and checked (paper §III-D), and then by the arm itself, before
/// anything moves. `start` is where the arm is, when known: the move from there to each
/// stroke's first pose, and from each stroke's last pose to the next one's first, is checked
/// too.
pub fn trajectories(
    strokes: &[Stroke],
    current: &Observation,
    settings: &Settings,
    seed: u64,
    start: Option<ArmAt>,
    arm: &dyn Arm,
) -> Checked {
    let mut arm_at = start;
    // refusals for the move from where the arm stands: how many, and the first
    let (mut from_standing, mut first_from_standing) = (0, None);
    let mut outcomes = Vec::with_capacity(strokes.len());
    for (i, s) in strokes.iter().enumerate() {
        let checked = (|| {
            let t = hairloop_trajectory::plan_and_check(
                s,
                current,
                &settings.trajectory,
                &settings.safety,
                trajectory_seed(seed, i),
                i,
            )?;
            if let Some(from) = &arm_at {
                hairloop_trajectory::check_transit(
                    from,
                    &t,
                    current,
                    &settings.trajectory,
                    &settings.safety,
                )
                .inspect_err(|r| {
                    if matches!(from, ArmAt::Standing(_)) {
                        from_standing += 1;
                        first_from_standing.get_or_insert_with(|| r.clone());
                    }
                })?;
            }
            arm.check(&t)
                .map_err(|e| Refusal::new(i, hairloop_trajectory::Rule::Robot, e.to_string()))?;
            Ok(t)
        })();
        if let Ok(t) = &checked {
            arm_at = last_pose(t).map(ArmAt::AfterStroke).or(arm_at);
        }
        outcomes.push(checked);
    }
    let stranded = first_from_standing.filter(|_| from_standing == outcomes.len());
    Checked { outcomes, stranded }
}

/// Where a trajectory leaves the arm: its last pose.
pub fn last_pose(t: &Trajectory) -> Option<Pose> {
    t.waypoints.last().map(|w| w.base)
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
