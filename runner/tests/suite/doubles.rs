//! Test doubles for the closed loop: a tiny world whose "hair" is a grid of angles, an arm
//! that turns the angles it combs toward the target, and stages that read them back.
//! They live here, in the tests, and are registered under `double-*` names.

use hairloop::registry::Registry;
use hairloop_api::*;
use std::f32::consts::PI;
use std::sync::{Arc, Mutex};

pub const SIZE: usize = 64;
const HAIR: std::ops::Range<usize> = 8..56;

fn intrinsics() -> Intrinsics {
    Intrinsics {
        fx: 80.0,
        fy: 80.0,
        cx: 31.5,
        cy: 31.5,
        width: SIZE,
        height: SIZE,
    }
}

fn in_hair(x: usize, y: usize) -> bool {
    HAIR.contains(&x) && HAIR.contains(&y)
}

hairloop_api::options! {
    struct WorldOptions {
        /// initial angle everywhere (rad)
        initial: f32 = 0.0;
        /// target angle everywhere (rad)
        target: f32 = 0.0;
        /// fail the capture of this iteration (counting captures from 0)
        fail_at_capture: Option<u32> = None;
    }
}

/// The shared "hair": one undirected angle per pixel, and the angle combing aims for.
pub struct Hair {
    pub angles: Vec<f32>,
    pub target: f32,
}
pub type HairState = Mutex<Hair>;

struct DoubleWorld {
    state: Arc<HairState>,
    target: f32,
    captures: u32,
    fail_at: Option<u32>,
}

fn observation(angles: &[f32], target: f32) -> Observation {
    let rgb = Grid::from_fn(SIZE, SIZE, |x, y| {
        if in_hair(x, y) {
            [(angles[y * SIZE + x] / PI * 255.0).round() as u8, 0, 0]
        } else {
            [200, 160, 140]
        }
    });
    let mask = Grid::from_fn(SIZE, SIZE, in_hair);
    let field = |f: &dyn Fn(usize) -> f32| OrientationField {
        angle: Grid::from_fn(SIZE, SIZE, |x, y| f(y * SIZE + x)),
        confidence: mask.map(|&m| m as u8 as f32),
        directed: false,
    };
    let mut landmarks = Landmarks::default();
    landmarks.insert(Landmarks::LEFT_EYE, Vec2::new(24.0, 60.0));
    landmarks.insert(Landmarks::RIGHT_EYE, Vec2::new(40.0, 60.0));
    landmarks.insert(Landmarks::LEFT_BROW, Vec2::new(24.0, 58.0));
    landmarks.insert(Landmarks::RIGHT_BROW, Vec2::new(40.0, 58.0));
    landmarks.insert(Landmarks::NOSE_TIP, Vec2::new(32.0, 63.0));
    Observation {
        rgb,
        depth: Grid::new(SIZE, SIZE, 0.4),
        intrinsics: intrinsics(),
        landmarks: Some(landmarks),
        supplied_mask: None,
        ground_truth: Some(GroundTruth {
            hair_mask: mask.clone(),
            orientation: field(&|i| angles[i]),
            target: Some(TargetTruth {
                hair_mask: mask.clone(),
                orientation: field(&|_| target),
            }),
        }),
        root_hint: RootHint::Up,
    }
}

impl World for DoubleWorld {
    fn capture(&mut self) -> Result<Observation, StageError> {
        let n = self.captures;
        self.captures += 1;
        if self.fail_at == Some(n) {
            return Err(StageError::runtime(format!(
                "double world fails at capture {n}"
            )));
        }
        Ok(observation(&self.state.lock().unwrap().angles, self.target))
    }
    fn target(&mut self, _name: Option<&str>) -> Result<Observation, StageError> {
        Ok(observation(&vec![self.target; SIZE * SIZE], self.target))
    }
    fn target_names(&self) -> Vec<String> {
        vec!["double".into()]
    }
    fn shared_state(&self) -> Option<Arc<dyn std::any::Any + Send + Sync>> {
        Some(self.state.clone())
    }
}

struct DoubleSegmenter;
impl Segmenter for DoubleSegmenter {
    fn segment(&mut self, o: &Observation) -> Result<Mask, StageError> {
        Ok(o.ground_truth
            .as_ref()
            .map(|g| g.hair_mask.clone())
            .unwrap_or_else(|| Grid::new(SIZE, SIZE, true)))
    }
}

struct Identity;
impl Aligner for Identity {
    fn align(&mut self, _t: &Observation, _c: &Observation) -> Result<Similarity, StageError> {
        Ok(Similarity::identity())
    }
}

/// Reads the angle back from the red channel.
struct RedAngle;
impl OrientationExtractor for RedAngle {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError> {
        Ok(OrientationField {
            angle: rgb.map(|p| (p[0] as f32 / 255.0 * PI).min(PI - 1e-4)),
            confidence: mask.map(|&m| m as u8 as f32),
            directed: false,
        })
    }
}

/// Takes the candidates in order and combs straight along the target's angle at the root.
struct StraightSelector;
impl StrandSelector for StraightSelector {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError> {
        let mut out = Vec::new();
        for k in 0..input.count {
            let root = match input.candidates.get(k % input.candidates.len().max(1)) {
                Some(c) => c.strand.root().unwrap(),
                None => {
                    let s = input.seed.wrapping_add(k as u64);
                    Vec2::new(
                        (HAIR.start + (s % 40) as usize) as f64,
                        (HAIR.start + (s / 40 % 40) as usize) as f64,
                    )
                }
            };
            let a = input
                .hair
                .target
                .field
                .angle
                .at(root)
                .copied()
                .unwrap_or(0.0) as f64;
            let dir = Vec2::new(a.cos(), a.sin().abs());
            let path = Strand::new((0..=10).map(|i| root + dir * (2.0 * i as f64)).collect());
            out.push(Selection {
                root,
                path,
                cluster_size: 1,
                ..Default::default()
            });
        }
        Ok(out)
    }
}

hairloop_api::options! {
    struct ArmOptions {
        /// fraction of the way to the target angle per combed pixel
        rate: Option<f32> = None;
    }
}

/// Turns the combed pixels (near contact waypoints) toward the target angle, with seeded jitter.
struct DoubleArm {
    state: Arc<HairState>,
    rate: f32,
    rng: u64,
}

impl Arm for DoubleArm {
    fn execute(&mut self, t: &Trajectory) -> Result<Execution, StageError> {
        let k = intrinsics();
        let mut hair = self.state.lock().unwrap();
        let target = hair.target;
        for w in t.waypoints.iter().filter(|w| w.phase == Phase::Contact) {
            self.rng = self
                .rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let jitter = ((self.rng >> 40) as f32 / (1u64 << 24) as f32 - 0.5) * 0.05;
            let p = k.project(&w.camera.translation.vector);
            for y in HAIR {
                for x in HAIR {
                    if (Vec2::new(x as f64, y as f64) - p).norm() <= 3.0 {
                        let a = &mut hair.angles[y * SIZE + x];
                        *a = (*a + (target - *a) * self.rate + jitter).clamp(0.0, PI - 1e-3);
                    }
                }
            }
        }
        Ok(Execution {
            waypoints_done: t.waypoints.len(),
            seconds: 0.0,
        })
    }
    fn stop(&mut self) -> Result<(), StageError> {
        Ok(())
    }
}

fn info(name: &str, kind: StageKind) -> PluginInfo {
    PluginInfo::new(name, kind, &format!("test double {name}"), "0")
}

/// The doubles, as a registry (plus whatever `extra` adds).
pub fn registry() -> Registry {
    let mut r = Registry::empty();
    r.add(
        Plugin::new(
            info("double", StageKind::World),
            Factory::World,
            |o: WorldOptions, _ctx| {
                let state = Arc::new(Mutex::new(Hair {
                    angles: vec![o.initial; SIZE * SIZE],
                    target: o.target,
                }));
                Ok(Box::new(DoubleWorld {
                    state,
                    target: o.target,
                    captures: 0,
                    fail_at: o.fail_at_capture,
                }) as Box<dyn World>)
            },
        )
        .with_capabilities(Capabilities::scene("double")),
    )
    .unwrap();
    r.add(Plugin::new(
        info("double", StageKind::Segmenter),
        Factory::Segmenter,
        |_: NoOptions, _| Ok(Box::new(DoubleSegmenter) as Box<dyn Segmenter>),
    ))
    .unwrap();
    r.add(Plugin::new(
        info("double", StageKind::Aligner),
        Factory::Aligner,
        |_: NoOptions, _| Ok(Box::new(Identity) as Box<dyn Aligner>),
    ))
    .unwrap();
    r.add(Plugin::new(
        info("double", StageKind::Orientation),
        Factory::Orientation,
        |_: NoOptions, _| Ok(Box::new(RedAngle) as Box<dyn OrientationExtractor>),
    ))
    .unwrap();
    r.add(Plugin::new(
        info("double", StageKind::Selector),
        Factory::Selector,
        |_: NoOptions, _| Ok(Box::new(StraightSelector) as Box<dyn StrandSelector>),
    ))
    .unwrap();
    r.add(
        Plugin::new(
            info("double", StageKind::Arm),
            Factory::Arm,
            |o: ArmOptions, ctx: &StageContext| {
                let state = ctx
                    .world_state
                    .clone()
                    .and_then(|s| s.downcast::<HairState>().ok())
                    .ok_or_else(|| StageError::input("arm `double` needs world `double`"))?;
                Ok(Box::new(DoubleArm {
                    state,
                    rate: o.rate.unwrap_or(0.5),
                    rng: ctx.seed,
                }) as Box<dyn Arm>)
            },
        )
        .with_capabilities(Capabilities::scene("double")),
    )
    .unwrap();
    r
}
