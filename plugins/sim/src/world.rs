//! World `sim` (camera and mannequin) and arm `sim` (the comb moved through the simulated hair).

use crate::comb::{self, StrokeReport};
use crate::hair::{Hair, Physics};
use crate::head::HeadPose;
use crate::options::{HairOptions, TargetViewOptions, ViewOptions, WorldOptions};
use crate::render::{self, Appearance, FaceLayer};
use crate::style::Style;
use hairloop_api::{
    derive_seed, Arm, Execution, Grid, GroundTruth, Intrinsics, Observation, OrientationField,
    RootHint, StageError, TargetTruth, Trajectory, Vec3, World,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::any::Any;
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};

/// The simulated mannequin's state, shared by world `sim` and arm `sim`.
#[derive(Clone, Debug)]
pub struct Scene {
    pub options: WorldOptions,
    /// Where the mannequin's head is in the camera frame.
    pub pose: HeadPose,
    pub hair: Hair,
    pub physics: Physics,
    /// Strokes executed so far.
    pub strokes: usize,
}

/// How world `sim` shares its scene (see [`World::shared_state`]).
pub type SharedScene = Arc<Mutex<Scene>>;

fn view_pose(v: &ViewOptions) -> HeadPose {
    HeadPose::new(v.shift, v.rotation_deg, v.scale)
}

fn appearance(
    hair: [u8; 3],
    skin: [u8; 3],
    light: [f64; 3],
    hairline: f64,
    cuticle_tilt_deg: f64,
) -> Appearance {
    Appearance {
        hair: hair.map(|c| c as f32),
        skin: skin.map(|c| c as f32),
        light: Vec3::from(light).normalize(),
        hairline,
        cuticle_tilt: cuticle_tilt_deg.to_radians(),
    }
}

fn target_look(o: &WorldOptions) -> (HeadPose, Appearance) {
    let t: &TargetViewOptions = &o.target_view;
    let pose = if t.same_pose {
        view_pose(&o.view)
    } else {
        HeadPose::new(t.shift, t.rotation_deg, t.scale)
    };
    // the painted scalp follows the target head's hairline
    let hairline = o.target_hair().hairline;
    // the other head's fibres are hair too
    let tilt = o.hair.cuticle_tilt_deg;
    let look = if t.same_appearance {
        appearance(
            o.view.hair_color,
            o.view.skin_color,
            o.view.light,
            hairline,
            tilt,
        )
    } else {
        appearance(t.hair_color, t.skin_color, t.light, hairline, tilt)
    };
    (pose, look)
}

/// Hair laid out in `style` and settled under gravity.
fn settled(
    h: &HairOptions,
    style: Style,
    noise_deg: f64,
    noise_seed: u64,
    ph: &Physics,
    settle_iterations: usize,
) -> Hair {
    let mut hair = Hair::layout(h, style, noise_deg, noise_seed);
    hair.relax_all(settle_iterations * 4, ph);
    hair
}

fn parse_style(name: &str, what: &str) -> Result<Style, StageError> {
    Style::parse(name).map_err(|m| StageError::input(format!("world `sim`: {what}: {m}")))
}

impl Scene {
    /// The mannequin in its initial style; `seed` varies the initial brushing per trial.
    pub fn new(options: WorldOptions, seed: u64) -> Result<Scene, StageError> {
        hairloop_api::Options::validate(&options)?;
        let style = parse_style(&options.initial, "initial")?;
        let pose = view_pose(&options.view);
        let physics = Physics::new(&options.physics, pose.dir_to_local(&Vec3::y()));
        let hair = settled(
            &options.hair,
            style,
            options.hair.initial_noise_deg,
            derive_seed(seed, "sim/initial-brushing"),
            &physics,
            options.physics.settle_iterations,
        );
        Ok(Scene {
            options,
            pose,
            hair,
            physics,
            strokes: 0,
        })
    }

    /// Moves the comb along `trajectory` (camera-frame poses), with execution noise from `rng`.
    pub fn execute(
        &mut self,
        trajectory: &Trajectory,
        rng: &mut ChaCha8Rng,
    ) -> Result<StrokeReport, StageError> {
        let report = comb::execute(
            &mut self.hair,
            &self.physics,
            &self.options,
            &self.pose,
            trajectory,
            rng,
        )?;
        self.strokes += 1;
        Ok(report)
    }

    /// Further relaxation of every strand (e.g. to check that combed hair stays combed).
    pub fn settle(&mut self, iterations: usize) {
        self.hair.relax_all(iterations, &self.physics);
    }

    /// The mannequin's own hair laid out in `style` (no per-trial noise) and settled.
    pub fn style_hair(&self, style: Style) -> Hair {
        let n = self.options.physics.settle_iterations;
        settled(&self.options.hair, style, 0.0, 0, &self.physics, n)
    }

    /// The hair the targets show in `style`: another head unless `target_view.same_head`
    /// ([`WorldOptions::target_hair`]), laid out without per-trial noise and settled.
    pub fn target_hair(&self, style: Style) -> Hair {
        let hair = self.options.target_hair();
        settled(
            &hair,
            style,
            0.0,
            0,
            &self.physics,
            self.options.physics.settle_iterations,
        )
    }
}

/// The pinhole camera of the options.
pub fn intrinsics(o: &WorldOptions) -> Intrinsics {
    let f = o.focal * o.width as f64;
    Intrinsics {
        fx: f,
        fy: f,
        cx: (o.width as f64 - 1.0) / 2.0,
        cy: (o.height as f64 - 1.0) / 2.0,
        width: o.width,
        height: o.height,
    }
}

/// How a frame is seen: head pose, colours and light, and the cached head layer.
#[derive(Clone, Copy)]
struct View<'a> {
    pose: &'a HeadPose,
    look: &'a Appearance,
    face: &'a FaceLayer,
}

/// World `sim`.
pub struct SimWorld {
    scene: SharedScene,
    camera: Intrinsics,
    look: Appearance,
    face: FaceLayer,
    target_pose: HeadPose,
    target_look: Appearance,
    target_face: FaceLayer,
    /// The experiment target's truth from the mannequin's own camera and pose.
    target_truth: TargetTruth,
    targets: BTreeMap<String, Observation>,
    seed: u64,
    rng: ChaCha8Rng,
    /// Render buffers reused by every capture.
    scratch: render::Frame,
}

fn truth_field(
    w: usize,
    h: usize,
    hair: Vec<bool>,
    angle: Vec<f32>,
) -> (hairloop_api::Mask, OrientationField) {
    let mask = Grid::from_vec(w, h, hair).expect("frame size");
    let angle = Grid::from_vec(w, h, angle).expect("frame size");
    let confidence = mask.map(|&m| m as u8 as f32);
    (
        mask,
        OrientationField {
            angle,
            confidence,
            directed: true,
        },
    )
}

impl SimWorld {
    pub fn new(options: WorldOptions, seed: u64) -> Result<SimWorld, StageError> {
        let scene = Scene::new(options, seed)?;
        let o = scene.options.clone();
        let camera = intrinsics(&o);
        let look = appearance(
            o.view.hair_color,
            o.view.skin_color,
            o.view.light,
            o.hair.hairline,
            o.hair.cuticle_tilt_deg,
        );
        let face = render::render_face(&camera, &scene.pose, &look);
        let (target_pose, target_look) = target_look(&o);
        let target_face = if target_pose == scene.pose && target_look == look {
            face.clone()
        } else {
            render::render_face(&camera, &target_pose, &target_look)
        };
        let target_hair = scene.target_hair(parse_style(&o.target, "target")?);
        let frame = render::render_hair(
            &camera,
            &scene.pose,
            &look,
            &target_hair,
            &face,
            o.hair.width_px,
            false,
        );
        let (hair_mask, orientation) =
            truth_field(frame.width, frame.height, frame.hair, frame.angle);
        Ok(SimWorld {
            scene: Arc::new(Mutex::new(scene)),
            camera,
            look,
            face,
            target_pose,
            target_look,
            target_face,
            target_truth: TargetTruth {
                hair_mask,
                orientation,
            },
            targets: BTreeMap::new(),
            seed,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(seed, "sim/camera-noise")),
            scratch: render::Frame::new(camera.width, camera.height),
        })
    }

    /// The scene, for tools and tests that act on the hair directly.
    pub fn scene(&self) -> SharedScene {
        self.scene.clone()
    }

    pub fn intrinsics(&self) -> Intrinsics {
        self.camera
    }
}

/// Renders `hair` seen through `view` into `scratch`, adds camera noise, and packs the
/// observation with its ground truth.
fn observe(
    camera: &Intrinsics,
    scratch: &mut render::Frame,
    hair: &Hair,
    view: View<'_>,
    options: &WorldOptions,
    rng: &mut ChaCha8Rng,
    target: Option<TargetTruth>,
) -> Observation {
    let View { pose, look, face } = view;
    let width_px = options.hair.width_px;
    render::render_hair_into(scratch, camera, pose, look, hair, face, width_px, true);
    let (rgb, depth) = render::finish(scratch, options.noise.rgb, options.noise.depth, rng);
    let (w, h) = (scratch.width, scratch.height);
    let (hair_mask, orientation) = truth_field(w, h, scratch.hair.clone(), scratch.angle.clone());
    Observation {
        rgb: Grid::from_vec(w, h, rgb).expect("frame size"),
        depth: Grid::from_vec(w, h, depth).expect("frame size"),
        intrinsics: *camera,
        landmarks: Some(render::landmarks(camera, pose)),
        supplied_mask: None,
        ground_truth: Some(GroundTruth {
            hair_mask,
            orientation,
            target,
        }),
        root_hint: if options.root_map {
            RootHint::Map(Grid::from_vec(w, h, scratch.arc.clone()).expect("frame size"))
        } else {
            RootHint::Up
        },
    }
}

fn lock(scene: &SharedScene) -> Result<std::sync::MutexGuard<'_, Scene>, StageError> {
    scene.lock().map_err(|_| {
        StageError::runtime("world `sim`: the scene is unusable after a crash in another stage")
    })
}

impl World for SimWorld {
    fn capture(&mut self) -> Result<Observation, StageError> {
        let scene = self.scene.clone();
        let scene = lock(&scene)?;
        let mut rng = self.rng.clone();
        let view = View {
            pose: &scene.pose,
            look: &self.look,
            face: &self.face,
        };
        let obs = observe(
            &self.camera,
            &mut self.scratch,
            &scene.hair,
            view,
            &scene.options,
            &mut rng,
            Some(self.target_truth.clone()),
        );
        self.rng = rng;
        Ok(obs)
    }

    fn target(&mut self, name: Option<&str>) -> Result<Observation, StageError> {
        let scene = self.scene.clone();
        let scene = lock(&scene)?;
        let name = name.unwrap_or(&scene.options.target).to_string();
        if let Some(obs) = self.targets.get(&name) {
            return Ok(obs.clone());
        }
        let style = parse_style(&name, "target")?;
        let hair = scene.target_hair(style);
        let mut rng =
            ChaCha8Rng::seed_from_u64(derive_seed(self.seed, &format!("sim/target/{name}")));
        let view = View {
            pose: &self.target_pose,
            look: &self.target_look,
            face: &self.target_face,
        };
        let obs = observe(
            &self.camera,
            &mut self.scratch,
            &hair,
            view,
            &scene.options,
            &mut rng,
            None,
        );
        self.targets.insert(name, obs.clone());
        Ok(obs)
    }

    /// A render of the target head: nothing runs or moves.
    fn target_is_stored(&self) -> bool {
        true
    }

    fn target_names(&self) -> Vec<String> {
        let scene = match self.scene.lock() {
            Ok(s) => s,
            Err(_) => return Vec::new(),
        };
        let mut names = vec![scene.options.target.clone()];
        for c in &scene.options.compare {
            if !names.contains(c) {
                names.push(c.clone());
            }
        }
        names
    }

    fn shared_state(&self) -> Option<Arc<dyn Any + Send + Sync>> {
        Some(self.scene.clone())
    }

    /// A copy of the scene combed along `trajectories` (execution noise from a fixed seed of
    /// its own, so a rehearsal neither draws from nor foresees the arm's) and its ground truth
    /// rendered from this camera; the scene itself is only read.
    fn rehearse(&self, trajectories: &[Trajectory]) -> Option<Result<GroundTruth, StageError>> {
        let rehearsed = || {
            let mut copy = lock(&self.scene)?.clone();
            let mut rng = ChaCha8Rng::seed_from_u64(derive_seed(self.seed, "sim/rehearsal"));
            for t in trajectories {
                copy.execute(t, &mut rng)?;
            }
            let mut frame = render::Frame::new(self.camera.width, self.camera.height);
            let width_px = copy.options.hair.width_px;
            render::render_hair_into(
                &mut frame,
                &self.camera,
                &copy.pose,
                &self.look,
                &copy.hair,
                &self.face,
                width_px,
                false,
            );
            let (hair_mask, orientation) =
                truth_field(frame.width, frame.height, frame.hair, frame.angle);
            Ok(GroundTruth {
                hair_mask,
                orientation,
                target: Some(self.target_truth.clone()),
            })
        };
        Some(rehearsed())
    }
}

/// Arm `sim`: executes trajectories by moving the comb through the shared scene.
pub struct SimArm {
    scene: SharedScene,
    rng: ChaCha8Rng,
    /// What the last stroke did (for tests and tools).
    pub last: Option<StrokeReport>,
}

impl SimArm {
    /// Finds world `sim`'s scene in the shared state; execution noise is seeded by `seed`.
    pub fn new(
        world_state: Option<Arc<dyn Any + Send + Sync>>,
        seed: u64,
    ) -> Result<SimArm, StageError> {
        let missing = || {
            StageError::input("arm `sim` needs world `sim` (it combs the simulated hair); choose `kind = \"sim\"` for the world too")
        };
        let state = world_state.ok_or_else(missing)?;
        let scene = state.downcast::<Mutex<Scene>>().map_err(|_| missing())?;
        Ok(SimArm {
            scene,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(seed, "sim/execution-noise")),
            last: None,
        })
    }
}

impl Arm for SimArm {
    fn execute(&mut self, trajectory: &Trajectory) -> Result<Execution, StageError> {
        let mut scene = lock(&self.scene)?;
        let report = scene.execute(trajectory, &mut self.rng)?;
        let speed = if trajectory.speed.is_finite() && trajectory.speed > 0.0 {
            trajectory.speed
        } else {
            0.02
        };
        let seconds = report.path_length / speed;
        self.last = Some(report);
        Ok(Execution {
            waypoints_done: trajectory.waypoints.len(),
            seconds,
        })
    }

    fn stop(&mut self) -> Result<(), StageError> {
        Ok(())
    }
}
