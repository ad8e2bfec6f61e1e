//! A 512² frame of world `sim` (natural hair, target part-5-5) prepared as the runner would
//! without perception: ground-truth fields, the 15 px erosion, the difference map.

// shared by the tests and the benchmark, each using part of it
#![allow(dead_code)]

use hairloop_api::{
    CurrentAndTarget, DifferenceMap, HairView, Mask, MismatchRule, Observation, Options,
    OrientationField, RootHint, World,
};
use hairloop_plan::PlanInput;

pub struct SimFrame {
    pub observation: Observation,
    pub current: OrientationField,
    /// Eroded (where the difference counts) and whole (where strands are traced).
    pub current_mask: Mask,
    pub current_hair: Mask,
    pub target: OrientationField,
    pub target_mask: Mask,
    /// The target's hair before erosion: where its field is defined.
    pub target_hair: Mask,
    pub difference: DifferenceMap,
    pub root_hint: RootHint,
    /// The target truth carries no root map: its strands are rooted upward.
    pub target_root_hint: RootHint,
    /// The face below the brows, 8 px margin.
    pub keep_out: Mask,
}

impl SimFrame {
    /// The runner's default erosion (15 px, the paper's).
    pub fn new(seed: u64) -> SimFrame {
        SimFrame::with_erosion(seed, 15)
    }

    pub fn with_erosion(seed: u64, erosion: usize) -> SimFrame {
        SimFrame::segmented(seed, 1, erosion)
    }

    /// The hair masks closed by `close` px before the erosion, as segmenter `sim` does in the
    /// experiments (`close = 9`): the renderer's gaps between strands filled.
    pub fn segmented(seed: u64, close: usize, erosion: usize) -> SimFrame {
        let options = hairloop_sim::WorldOptions::parse(&toml::Table::new()).unwrap();
        let mut world = hairloop_sim::SimWorld::new(options, seed).unwrap();
        let observation = world.capture().unwrap();
        let mut truth = observation.ground_truth.clone().unwrap();
        let mut target_truth = truth.target.clone().unwrap();
        if close > 1 {
            truth.hair_mask = hairloop_segment::close(&truth.hair_mask, close);
            target_truth.hair_mask = hairloop_segment::close(&target_truth.hair_mask, close);
        }
        let current_mask = truth.hair_mask.erode(erosion);
        let target_mask = target_truth.hair_mask.erode(erosion);
        let difference = DifferenceMap::compute(
            &truth.orientation,
            &current_mask,
            &target_truth.orientation,
            &target_mask,
            MismatchRule::Max,
        );
        let keep_out = hairloop_plan::face_keep_out(
            observation.landmarks.as_ref().unwrap(),
            current_mask.width(),
            current_mask.height(),
            8.0,
        )
        .unwrap();
        SimFrame {
            root_hint: observation.root_hint.clone(),
            target_root_hint: RootHint::Up,
            keep_out,
            current_hair: truth.hair_mask.clone(),
            observation,
            current: truth.orientation,
            current_mask,
            target: target_truth.orientation,
            target_mask,
            target_hair: target_truth.hair_mask,
            difference,
        }
    }

    pub fn input(&self, seed: u64) -> PlanInput<'_> {
        PlanInput {
            hair: CurrentAndTarget {
                current: HairView::new(&self.current, &self.current_hair, &self.root_hint),
                target: HairView::new(&self.target, &self.target_hair, &self.target_root_hint),
                difference: &self.difference,
            },
            seed,
        }
    }
}
