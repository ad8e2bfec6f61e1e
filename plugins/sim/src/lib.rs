//! `hairloop-sim`: the simulated mannequin — world `sim` (camera, head, front hair, renderer)
//! and arm `sim` (a comb moved through the simulated hair by the trajectories it is given).
//!
//! Geometry: the camera looks along +z; the head is an ellipsoid with semi-axes
//! [`head::RADII`] (0.075, 0.115, 0.095 m) centred at [`head::CENTRE`] (0, 0.015, 0.44 m) for the
//! mannequin (its face surface ~0.345 m from the camera), focal length 700 px at 512 × 512.
//! Front hair: strands rooted between the hairline and the crown, each a chain of particles.
//! Physics is quasi-static and position based (see [`hair`]); the comb is described in [`comb`].

pub mod comb;
pub mod hair;
pub mod head;
pub mod options;
pub mod output;
pub mod render;
pub mod script;
pub mod style;
pub mod variety;
pub mod world;

use hairloop_api::{Capabilities, Factory, Options, Plugin, PluginInfo, StageError, StageKind};
use std::path::{Path, PathBuf};

pub use options::{ArmOptions, WorldOptions};
pub use style::Style;
pub use world::{intrinsics, Scene, SharedScene, SimArm, SimWorld};

/// World `sim` and arm `sim`.
pub fn plugins() -> Vec<Plugin> {
    let version = env!("CARGO_PKG_VERSION");
    let world = Plugin::new(
        PluginInfo::new(
            "sim",
            StageKind::World,
            "simulated mannequin: head, front hair physics and renderer with ground truth",
            version,
        ),
        Factory::World,
        |o: WorldOptions, ctx| {
            Ok(Box::new(SimWorld::new(o, ctx.seed)?) as Box<dyn hairloop_api::World>)
        },
    )
    .with_capabilities(Capabilities::scene(Capabilities::SIM_SCENE).rehearsing());
    let arm = Plugin::new(
        PluginInfo::new(
            "sim",
            StageKind::Arm,
            "mock arm: moves a comb through world `sim`'s hair along each trajectory",
            version,
        ),
        Factory::Arm,
        |_: ArmOptions, ctx| {
            Ok(Box::new(SimArm::new(ctx.world_state.clone(), ctx.seed)?)
                as Box<dyn hairloop_api::Arm>)
        },
    )
    .with_capabilities(Capabilities::scene(Capabilities::SIM_SCENE));
    vec![world, arm]
}

/// `hairloop sim render`: builds world `sim` from `options` (the world's options table) with the
/// hair in `style`, captures one frame with camera noise from `seed`, and writes rgb.png,
/// depth.png (16-bit mm), mask.png, orientation.png, landmarks.json and intrinsics.json into `out`.
pub fn render_to_dir(
    style: &str,
    seed: u64,
    options: &toml::Table,
    out: &Path,
) -> Result<Vec<PathBuf>, StageError> {
    let mut o = WorldOptions::parse(options)?;
    Style::parse(style).map_err(|m| StageError::option("style", m))?;
    o.initial = style.to_string();
    let mut world = SimWorld::new(o, seed)?;
    let obs = hairloop_api::World::capture(&mut world)?;
    output::write_observation(&obs, out)
}
