//! Parser throughput and request/reply round trips through a pty against the emulator
//! (a bench binary: `cargo bench -p hairloop-mycobot`).

use hairloop_api::nalgebra::{Translation3, UnitQuaternion};
use hairloop_api::{Arm, Phase, Pose, Trajectory, Waypoint};
use hairloop_mycobot::protocol::{Frame, FrameParser, REPLY_SHAPES};
use hairloop_mycobot::{open, Emulator, EmulatorConfig, MyCobotOptions};
use std::f64::consts::FRAC_PI_2;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    // parser: 1 MB of replies with noise between them
    let mut stream = Vec::new();
    let mut frames = 0usize;
    let mut x: u32 = 1;
    while stream.len() < 1 << 20 {
        let (c, n) = REPLY_SHAPES[frames % REPLY_SHAPES.len()];
        stream.extend_from_slice(&Frame::new(c, vec![7; n]).encode());
        for _ in 0..3 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            stream.push((x >> 16) as u8);
        }
        frames += 1;
    }
    let start = Instant::now();
    let mut p = FrameParser::replies();
    let mut got = 0;
    for chunk in stream.chunks(64) {
        p.push(chunk);
        while p.next_frame().is_some() {
            got += 1;
        }
    }
    let s = start.elapsed().as_secs_f64();
    println!(
        "parser: {:.1} MB/s, {} of {} frames amid noise, {:.0} ns per frame",
        stream.len() as f64 / s / 1e6,
        got,
        frames,
        s / got as f64 * 1e9
    );

    // a 20-waypoint stroke through the pty, motion 100× faster than real time
    let emu = Emulator::spawn(EmulatorConfig {
        time_scale: 100.0,
        ..EmulatorConfig::default()
    })
    .expect("a pty");
    let opts = MyCobotOptions {
        port: emu.path().to_string_lossy().into_owned(),
        poll_interval_ms: 1,
        ..MyCobotOptions::default()
    };
    let mut arm = open(opts, Arc::new(AtomicBool::new(false))).expect("the emulator's pty");
    let rot = UnitQuaternion::from_euler_angles(-FRAC_PI_2, 0.0, -FRAC_PI_2);
    let waypoints = (0..20)
        .map(|i| {
            let base =
                Pose::from_parts(Translation3::new(0.16, -0.02 + 0.002 * i as f64, 0.2), rot);
            Waypoint {
                camera: base,
                base,
                phase: Phase::Contact,
            }
        })
        .collect();
    let t = Trajectory {
        waypoints,
        speed: 0.02,
        stroke: 0,
    };
    let start = Instant::now();
    arm.execute(&t).expect("the stroke");
    let s = start.elapsed().as_secs_f64();
    let requests = emu.snapshot().received.len();
    println!(
        "pty: 20 waypoints in {:.3} s, {} requests, {:.2} ms per request (motion time included)",
        s,
        requests,
        s / requests as f64 * 1e3
    );
}
