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

pub use arm::{open, pose_to_coords, preflight, MyCobot, MyCobotOptions};
pub use emulator::{Emulator, EmulatorConfig, EmulatorCore, Fault, FaultKind, Snapshot};

use hairloop_api::{parse_options, Arm, Factory, OptionDoc, Plugin, PluginInfo, StageKind};
use std::sync::Arc;

/// The `mycobot` arm plugin.
pub fn plugins() -> Vec<Plugin> {
    let d = MyCobotOptions::default();
    let info = PluginInfo {
        name: "mycobot".into(),
        kind: StageKind::Arm,
        description: "myCobot 280 M5 over its serial protocol (SEND_COORDS, linear mode)".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        options: vec![
            OptionDoc::new(
                "port",
                &format!("{:?}", d.port),
                "serial device of the robot (or the emulator's pty)",
            ),
            OptionDoc::new(
                "baud",
                &d.baud.to_string(),
                "baud rate (the M5 uses 115200)",
            ),
            OptionDoc::new(
                "speed",
                &d.speed.to_string(),
                "highest speed byte sent, 1–100 (% of full speed)",
            ),
            OptionDoc::new(
                "full_speed_mm_s",
                &format!("{:.1}", d.full_speed_mm_s),
                "tool speed at speed 100, to turn the trajectory's speed into a speed byte",
            ),
            OptionDoc::new(
                "reply_timeout_ms",
                &d.reply_timeout_ms.to_string(),
                "longest wait for any reply",
            ),
            OptionDoc::new(
                "move_timeout_s",
                &format!("{:.1}", d.move_timeout_s),
                "longest wait for one waypoint to be reached",
            ),
            OptionDoc::new(
                "stall_timeout_s",
                &format!("{:.1}", d.stall_timeout_s),
                "longest standstill short of a waypoint before failing",
            ),
            OptionDoc::new(
                "poll_interval_ms",
                &d.poll_interval_ms.to_string(),
                "time between IS_IN_POSITION / IS_MOVING polls",
            ),
            OptionDoc::new(
                "position_tolerance_mm",
                &format!("{:.1}", d.position_tolerance_mm),
                "largest GET_COORDS readback error accepted",
            ),
            OptionDoc::new(
                "power_on",
                &d.power_on.to_string(),
                "send POWER_ON if the servos are off (else refuse)",
            ),
        ],
    };
    let mut plugin = Plugin::new(info, Factory::Arm, |opts: MyCobotOptions, ctx| {
        let arm = open(opts, ctx.cancel.clone())?;
        Ok(Box::new(arm) as Box<dyn Arm>)
    });
    // validation parses and range-checks; it never opens the port
    plugin.validate = Arc::new(|table| parse_options::<MyCobotOptions>(table)?.validate());
    vec![plugin]
}
