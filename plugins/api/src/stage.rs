//! One trait per stage kind, and the way an implementation makes itself known (a [`Plugin`]).
//!
//! Built-in plugins and dynamically loaded ones register the same [`Plugin`] value with the
//! runner's registry and are driven through the same traits.

use crate::compare::CurrentAndTarget;
use crate::grid::{Mask, RgbImage};
use crate::lab::StrokeLab;
use crate::observation::GroundTruth;
use crate::observation::Observation;
use crate::options::{OptionDoc, Options, StageError};
use crate::orientation::OrientationField;
use crate::strand::Strand;
use crate::trace::TraceParams;
use crate::trajectory::{Pose, Trajectory};
use crate::{Similarity, Vec2};
use serde::{Deserialize, Serialize};
use std::any::Any;
use std::fmt;
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The stage kinds (docs/design.md §1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageKind {
    World,
    Segmenter,
    Aligner,
    Orientation,
    Selector,
    Arm,
}

impl StageKind {
    pub const ALL: [StageKind; 6] = [
        StageKind::World,
        StageKind::Segmenter,
        StageKind::Aligner,
        StageKind::Orientation,
        StageKind::Selector,
        StageKind::Arm,
    ];

    /// The name used in experiment files and `hairloop list`.
    pub fn name(self) -> &'static str {
        match self {
            StageKind::World => "world",
            StageKind::Segmenter => "segmenter",
            StageKind::Aligner => "aligner",
            StageKind::Orientation => "orientation",
            StageKind::Selector => "selector",
            StageKind::Arm => "arm",
        }
    }
}

impl fmt::Display for StageKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Who a plugin is.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PluginInfo {
    pub name: String,
    pub kind: StageKind,
    /// One line.
    pub description: String,
    pub version: String,
    /// Filled from the plugin's [`Options`] declaration by [`Plugin::new`].
    pub options: Vec<OptionDoc>,
}

impl PluginInfo {
    /// A plugin's identity; its option docs come from its declaration ([`Plugin::new`]).
    pub fn new(name: &str, kind: StageKind, description: &str, version: &str) -> Self {
        PluginInfo {
            name: name.into(),
            kind,
            description: description.into(),
            version: version.into(),
            options: Vec::new(),
        }
    }
}

/// What every stage is built with, besides its options.
#[derive(Clone)]
pub struct StageContext {
    /// This stage's seed for this (method, trial): derived, so trials replay exactly.
    pub seed: u64,
    /// Folder of the experiment file: relative paths in options (models, frames) resolve here.
    pub base_dir: PathBuf,
    /// This trial's own folder inside the run folder, for stages that record files
    /// (e.g. the dry-run arm's poses); `None` when nothing may be written (e.g. `check`).
    pub output_dir: Option<PathBuf>,
    /// Set when the run is interrupted: long stage work should poll it and stop.
    pub cancel: Arc<AtomicBool>,
    /// State a world shares with stages that act on it (the simulator's hair for arm `sim`).
    pub world_state: Option<Arc<dyn Any + Send + Sync>>,
}

impl fmt::Debug for StageContext {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("StageContext")
            .field("seed", &self.seed)
            .field("base_dir", &self.base_dir)
            .field("output_dir", &self.output_dir)
            .field("world_state", &self.world_state.is_some())
            .finish()
    }
}

impl StageContext {
    /// A context for tests and one-off tools: seed given, nothing written, never cancelled.
    pub fn detached(seed: u64) -> Self {
        StageContext {
            seed,
            base_dir: PathBuf::from("."),
            output_dir: None,
            cancel: Arc::new(AtomicBool::new(false)),
            world_state: None,
        }
    }

    pub fn is_cancelled(&self) -> bool {
        self.cancel.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// Camera and scene: the source of observations and of the target.
pub trait World: Send {
    /// The current state of the head.
    fn capture(&mut self) -> Result<Observation, StageError>;
    /// A target image by name; `None` = the experiment's target. Names come from
    /// [`World::target_names`].
    fn target(&mut self, name: Option<&str>) -> Result<Observation, StageError>;
    /// Targets this world can show, the experiment's own first (for comparison panels).
    fn target_names(&self) -> Vec<String>;
    /// How many captures this world can give a trial: `None` (the default) for as many as
    /// asked; a recorded session replayed gives its frames. `check` refuses an experiment whose
    /// trials would capture more, rather than the run failing at the capture that runs out.
    fn captures(&self) -> Option<usize> {
        None
    }
    /// Whether [`World::target`] only reads or renders what the world holds, running and moving
    /// nothing (a photo read when the world was built, a simulator's render; not a capture
    /// command). `check` then shows the target to each method's segmenter and aligner, as a
    /// trial's first perception does, so that e.g. a photo without the mask or landmarks they
    /// need is found before any run folder is made. The default says no.
    fn target_is_stored(&self) -> bool {
        false
    }
    /// State shared with stages acting on this world (see [`StageContext::world_state`]).
    fn shared_state(&self) -> Option<Arc<dyn Any + Send + Sync>> {
        None
    }
    /// The ground truth this world would show after `trajectories`, executed in order on a
    /// copy of its true state; the world itself is unchanged. Declared by
    /// [`Capabilities::rehearsal`]; `None` (the default) when the world cannot.
    fn rehearse(&self, trajectories: &[Trajectory]) -> Option<Result<GroundTruth, StageError>> {
        let _ = trajectories;
        None
    }
}

/// Hair segmentation of an observation (before the runner's erosion).
pub trait Segmenter: Send {
    fn segment(&mut self, observation: &Observation) -> Result<Mask, StageError>;
}

/// Face alignment (paper eq. 1): the transform taking target pixels to current pixels.
pub trait Aligner: Send {
    fn align(
        &mut self,
        target: &Observation,
        current: &Observation,
    ) -> Result<Similarity, StageError>;
}

/// An orientation map of the hair in an image.
pub trait OrientationExtractor: Send {
    fn extract(&mut self, rgb: &RgbImage, mask: &Mask) -> Result<OrientationField, StageError>;
}

/// A current strand traced through a significant-difference region.
#[derive(Clone, Debug, PartialEq)]
pub struct CurrentStrand {
    /// Root first (`strand.points[0]` is `p_root`).
    pub strand: Strand,
    /// Rank of the region it passes through (0 = the largest summed difference).
    pub region: usize,
    /// Summed difference of that region, radians × pixels.
    pub region_score: f64,
}

/// Everything a strand selector sees in one iteration.
#[derive(Clone, Copy, Debug)]
pub struct SelectionInput<'a> {
    /// The current hair and the aligned target. Their fields are those strands are traced on
    /// (averaged when `[planning] trace_smoothing` is set; the difference map is always the
    /// perceived one); target strands are traced with `hair.target.root_hint`.
    pub hair: CurrentAndTarget<'a>,
    /// The pixels of the significant-difference regions (those the candidates were traced
    /// through), in the current frame.
    pub regions: &'a Mask,
    /// Current strands near differences, most significant region first.
    pub candidates: &'a [CurrentStrand],
    /// How many target paths are wanted, best first: `strokes_per_iteration`, or, when one of
    /// those could not be combed, that plus the spares the planner then tries in order. The
    /// answer to a larger count must begin with the answer to a smaller one (the planner asks
    /// again and continues where the first answer ended).
    pub count: usize,
    /// This iteration's seed.
    pub seed: u64,
    /// How strands are traced (`[planning.trace]`), for selectors that trace target strands.
    pub trace: &'a TraceParams,
    /// The pipeline's stroke tools (build, check, rehearse a candidate's stroke); `None` where
    /// there is no pipeline to ask (plugin libraries of ABI version 2).
    pub lab: Option<StrokeLab<'a>>,
}

/// A target path chosen for one stroke.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Selection {
    /// Where the comb engages: `p_root` of the current strand, or the target strand's own root.
    pub root: Vec2,
    /// The path to comb along, starting at or near `root`.
    pub path: Strand,
    /// Region rank addressed, if the selection came from one.
    pub region: Option<usize>,
    /// Number of target strands averaged into `path`.
    pub cluster_size: usize,
    /// True when the selector fell back (no cluster: nearest target strand).
    pub fallback: bool,
    /// Target strands considered (for pictures), and the chosen cluster's members.
    pub considered: Vec<Strand>,
    pub cluster: Vec<Strand>,
}

/// Chooses target paths for the strokes of one iteration.
pub trait StrandSelector: Send {
    fn select(&mut self, input: &SelectionInput<'_>) -> Result<Vec<Selection>, StageError>;
}

/// What an arm reports after a trajectory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Execution {
    pub waypoints_done: usize,
    /// Seconds the motion took (simulated or measured).
    pub seconds: f64,
}

/// Executes checked trajectories.
pub trait Arm: Send {
    /// Refuses a checked trajectory this arm cannot follow (a pose beyond the robot's own
    /// limits), asked for every stroke of an iteration before the first of them moves; the
    /// message says why. The default refuses nothing.
    fn check(&self, trajectory: &Trajectory) -> Result<(), StageError> {
        let _ = trajectory;
        Ok(())
    }
    fn execute(&mut self, trajectory: &Trajectory) -> Result<Execution, StageError>;
    /// Where the arm stands now — the flange in the base frame, as [`crate::Waypoint::base`] — when it
    /// can read that back. Asked before each iteration's strokes are checked (and again after
    /// `--confirm`'s yes): the iteration's first move starts there and is checked like the
    /// moves between strokes. Nothing moves. The default cannot tell (`None`): the first move
    /// is then checked from the last pose the trial sent, and a trial's very first not at all.
    fn standing(&mut self) -> Result<Option<Pose>, StageError> {
        Ok(None)
    }
    /// Stops any motion at once. Called on errors and on interrupt; must be safe to call twice.
    fn stop(&mut self) -> Result<(), StageError>;
}

type Make<T> = Arc<dyn Fn(&toml::Table, &StageContext) -> Result<Box<T>, StageError> + Send + Sync>;

/// How a plugin builds its stage from options.
#[derive(Clone)]
pub enum Factory {
    World(Make<dyn World>),
    Segmenter(Make<dyn Segmenter>),
    Aligner(Make<dyn Aligner>),
    Orientation(Make<dyn OrientationExtractor>),
    Selector(Make<dyn StrandSelector>),
    Arm(Make<dyn Arm>),
}

impl Factory {
    pub fn kind(&self) -> StageKind {
        match self {
            Factory::World(_) => StageKind::World,
            Factory::Segmenter(_) => StageKind::Segmenter,
            Factory::Aligner(_) => StageKind::Aligner,
            Factory::Orientation(_) => StageKind::Orientation,
            Factory::Selector(_) => StageKind::Selector,
            Factory::Arm(_) => StageKind::Arm,
        }
    }
}

type Validate = Arc<dyn Fn(&toml::Table) -> Result<(), StageError> + Send + Sync>;

/// What a stage can do beyond its trait, declared so that the runner can refuse combinations
/// that cannot work — decided from these facts, never from a plugin's name.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Capabilities {
    /// The scene a world shows or an arm moves: the loop is closed only when the arm moves the
    /// scene the world shows. [`Capabilities::SIM_SCENE`]: the simulator's hair (shared through
    /// [`World::shared_state`]); [`Capabilities::PHYSICAL_SCENE`]: a real head in front of a
    /// real camera. `None`: nothing (an arm that only records poses).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scene: Option<String>,
    /// The stage owns one device (a serial port, a camera): two trials cannot use it at once,
    /// so the runner runs such trials one after another.
    pub exclusive_device: bool,
    /// A world: it can rehearse strokes on a copy of its true state ([`World::rehearse`]).
    /// A selector: it needs a world that can (it scores candidates by rehearsing them), so
    /// `check` refuses it with any other world.
    pub rehearsal: bool,
}

impl Capabilities {
    pub const SIM_SCENE: &'static str = "sim";
    pub const PHYSICAL_SCENE: &'static str = "physical";

    /// Shows or moves `scene`.
    pub fn scene(scene: &str) -> Self {
        Capabilities {
            scene: Some(scene.to_string()),
            ..Default::default()
        }
    }

    /// The same, owning one device.
    pub fn exclusive(mut self) -> Self {
        self.exclusive_device = true;
        self
    }

    /// The same, rehearsing strokes (a world) or needing a world that does (a selector).
    pub fn rehearsing(mut self) -> Self {
        self.rehearsal = true;
        self
    }
}

/// A registered implementation of one stage kind.
#[derive(Clone)]
pub struct Plugin {
    pub info: PluginInfo,
    /// Checks options without building anything (no device opened, no model loaded).
    pub validate: Validate,
    pub factory: Factory,
    /// Defaults to none: no scene, no exclusive device.
    pub capabilities: Capabilities,
    /// When what a stage can do depends on its options (world `camera` replaying a recorded
    /// session shows no scene an arm moves; capturing, it shows a real head): the capabilities
    /// of a stage built with these options. `None`: always `capabilities`.
    pub capabilities_for: Option<CapabilitiesFor>,
}

type CapabilitiesFor = Arc<dyn Fn(&toml::Table) -> Capabilities + Send + Sync>;

impl fmt::Debug for Plugin {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Plugin").field("info", &self.info).finish()
    }
}

impl Plugin {
    /// A plugin whose options are the declared type `O` ([`options!`](crate::options!)): its
    /// docs are `O`'s, validation parses `O` strictly and checks every range, and the factory
    /// receives the checked options.
    pub fn new<O: Options, T: ?Sized>(
        mut info: PluginInfo,
        wrap: fn(Make<T>) -> Factory,
        make: impl Fn(O, &StageContext) -> Result<Box<T>, StageError> + Send + Sync + 'static,
    ) -> Plugin {
        info.options = O::docs();
        let factory = wrap(Arc::new(move |table: &toml::Table, ctx: &StageContext| {
            make(O::parse(table)?, ctx)
        }));
        Plugin {
            info,
            validate: Arc::new(|table: &toml::Table| O::parse(table).map(|_| ())),
            factory,
            capabilities: Capabilities::default(),
            capabilities_for: None,
        }
    }

    /// The same plugin, declaring these capabilities.
    pub fn with_capabilities(mut self, capabilities: Capabilities) -> Self {
        self.capabilities = capabilities;
        self
    }

    /// The same plugin, whose stages' capabilities follow from their options `O` (options that
    /// do not parse, which validation refuses anyway, give the declared `capabilities`).
    pub fn with_capabilities_by<O: Options>(
        mut self,
        of: impl Fn(&O) -> Capabilities + Send + Sync + 'static,
    ) -> Self {
        let declared = self.capabilities.clone();
        self.capabilities_for = Some(Arc::new(move |table: &toml::Table| {
            O::parse(table).map_or_else(|_| declared.clone(), |o| of(&o))
        }));
        self
    }

    /// What a stage built with `options` can do.
    pub fn capabilities_of(&self, options: &toml::Table) -> Capabilities {
        match &self.capabilities_for {
            Some(of) => of(options),
            None => self.capabilities.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::options::parse_options;

    #[derive(Deserialize, Debug)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Opts {
        #[serde(default)]
        eps: f64,
        #[serde(default)]
        inner: Inner,
    }
    #[derive(Deserialize, Debug, Default)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Inner {
        #[serde(default)]
        size: u32,
    }

    #[test]
    fn option_errors_name_the_key_path() {
        let t: toml::Table = toml::from_str("eps = 1.0\n[inner]\nsize = \"big\"").unwrap();
        match parse_options::<Opts>(&t) {
            Err(StageError::Options { key, .. }) => assert_eq!(key, "inner.size"),
            other => panic!("{other:?}"),
        }
        let t: toml::Table = toml::from_str("epz = 1.0").unwrap();
        match parse_options::<Opts>(&t) {
            Err(StageError::Options { message, .. }) => {
                assert!(message.contains("epz"), "{message}")
            }
            other => panic!("{other:?}"),
        }
    }
}
