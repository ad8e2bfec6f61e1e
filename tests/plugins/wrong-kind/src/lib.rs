//! A library exporting a world: a stage kind the ABI cannot load.

use hairloop_api::{
    Factory, NoOptions, Observation, Plugin, PluginInfo, StageError, StageKind, World,
};

struct NoWorld;

impl World for NoWorld {
    fn capture(&mut self) -> Result<Observation, StageError> {
        Err(StageError::runtime("no world"))
    }
    fn target(&mut self, _name: Option<&str>) -> Result<Observation, StageError> {
        Err(StageError::runtime("no world"))
    }
    fn target_names(&self) -> Vec<String> {
        Vec::new()
    }
}

pub fn plugins() -> Vec<Plugin> {
    vec![Plugin::new::<NoOptions, dyn World>(
        PluginInfo::new(
            "no-world",
            StageKind::World,
            "a world, which a library cannot provide",
            "0",
        ),
        Factory::World,
        |_o, _ctx| Ok(Box::new(NoWorld)),
    )]
}

hairloop_api::export_plugins!(plugins);
