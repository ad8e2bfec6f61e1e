//! hairloop arm `mycobot`: the myCobot 280 M5 over its serial protocol, and an emulator of its
//! firmware on a pseudo-terminal (`mycobot-emulator`) so the whole loop runs through the real
//! serial path without a robot.
//!
//! The arm sends every waypoint's flange pose (base frame) as SEND_COORDS in linear mode,
//! waits for IS_IN_POSITION and not IS_MOVING (with a timeout), reads GET_COORDS back, and sends
//! STOP on any error, on cancel (Ctrl-C) and on [`hairloop_api::Arm::stop`]. Every reply has a
//! timeout; echoes and garbage are skipped by a resynchronising parser.

pub mod arm;
pub mod emulator;
pub mod protocol;

pub use arm::{coords_to_pose, open, pose_to_coords, preflight, MyCobot, MyCobotOptions};
pub use emulator::{Emulator, EmulatorConfig, EmulatorCore, Fault, FaultKind, Snapshot};

use hairloop_api::{
    Arm, Capabilities, Execution, Factory, Plugin, PluginInfo, Pose, StageError, StageKind,
    Trajectory,
};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

/// The arm as a run builds it: the port is checked to exist when the stage is built (so
/// `hairloop check` finds a wrong port without touching the robot — opening a serial port can
/// reset the M5's controller) and opened when first used: the first question of where the arm
/// stands (before an iteration's strokes are checked) or the first motion.
struct OpenedOnFirstUse {
    opts: MyCobotOptions,
    cancel: Arc<AtomicBool>,
    arm: Option<MyCobot<Box<dyn serialport::SerialPort>>>,
}

impl OpenedOnFirstUse {
    fn new(opts: MyCobotOptions, cancel: Arc<AtomicBool>) -> Result<Self, StageError> {
        hairloop_api::Options::validate(&opts)?;
        check_port(&opts.port).map_err(|m| StageError::option("port", m))?;
        Ok(OpenedOnFirstUse {
            opts,
            cancel,
            arm: None,
        })
    }

    /// The robot, its port opened on the first call.
    fn opened(&mut self) -> Result<&mut MyCobot<Box<dyn serialport::SerialPort>>, StageError> {
        if self.arm.is_none() {
            self.arm = Some(open(self.opts.clone(), self.cancel.clone())?);
        }
        Ok(self.arm.as_mut().expect("opened above"))
    }
}

/// That `port` is a character device this process may read and write — without opening it.
fn check_port(port: &str) -> Result<(), String> {
    use std::os::unix::fs::FileTypeExt;
    let meta = std::fs::metadata(port).map_err(|e| {
        format!(
            "the serial device `{port}` cannot be found ({e}): is the robot connected, or the \
             emulator running?"
        )
    })?;
    if !meta.file_type().is_char_device() {
        return Err(format!(
            "`{port}` is not a serial device (not a character device)"
        ));
    }
    nix::unistd::access(
        port,
        nix::unistd::AccessFlags::R_OK | nix::unistd::AccessFlags::W_OK,
    )
    .map_err(|e| {
        format!(
            "the serial device `{port}` cannot be read and written by this user ({e}); on \
                 Debian, serial ports belong to the `dialout` group"
        )
    })
}

impl Arm for OpenedOnFirstUse {
    /// The robot's limits for every pose, without opening the port.
    fn check(&self, trajectory: &Trajectory) -> Result<(), StageError> {
        preflight(trajectory).map(|_| ())
    }

    fn execute(&mut self, trajectory: &Trajectory) -> Result<Execution, StageError> {
        self.opened()?.execute(trajectory)
    }

    /// GET_COORDS, opening the port if this is the trial's first question.
    fn standing(&mut self) -> Result<Option<Pose>, StageError> {
        self.opened()?.standing()
    }

    /// Nothing to stop before the port was opened: this stage has sent nothing.
    fn stop(&mut self) -> Result<(), StageError> {
        match &mut self.arm {
            Some(arm) => arm.stop(),
            None => Ok(()),
        }
    }
}

/// The `mycobot` arm plugin.
pub fn plugins() -> Vec<Plugin> {
    let info = PluginInfo::new(
        "mycobot",
        StageKind::Arm,
        "myCobot 280 M5 over its serial protocol (SEND_COORDS, linear mode)",
        env!("CARGO_PKG_VERSION"),
    );
    let plugin = Plugin::new(info, Factory::Arm, |mut opts: MyCobotOptions, ctx| {
        opts.resolve_port(&ctx.base_dir);
        let arm = OpenedOnFirstUse::new(opts, ctx.cancel.clone())?;
        Ok(Box::new(arm) as Box<dyn Arm>)
    });
    // a real arm in front of a real camera, on one serial port
    vec![plugin.with_capabilities(Capabilities::scene(Capabilities::PHYSICAL_SCENE).exclusive())]
}
