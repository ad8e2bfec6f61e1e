//! The arm backend: checked trajectories sent as SEND_COORDS over a serial port.

use crate::protocol::{self, cmd, Frame, FrameParser, Mode};
use hairloop_api::options::{above, within, Accepts};
use hairloop_api::{Arm, Execution, Pose, StageError, Trajectory};
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The myCobot 280's own coordinate limits (pymycobot robot_info), millimetres and degrees.
pub const LIMIT_XY_MM: f64 = 281.45;
pub const LIMIT_Z_MIN_MM: f64 = -70.0;
pub const LIMIT_Z_MAX_MM: f64 = 412.67;

hairloop_api::options! {
    /// Options of the `mycobot` arm (`[arm]` table).
    pub struct MyCobotOptions {
        /// serial device of the robot (or the emulator's pty); a relative path is relative to the experiment file
        port: String = "/dev/ttyUSB0".into(), NON_EMPTY;
        /// baud rate (the M5 uses 115200)
        baud: u32 = 115_200, within(1_200.0, 4_000_000.0);
        /// highest speed byte sent, % of the firmware's full speed
        speed: u8 = 30, within(1.0, 100.0);
        /// tool speed at speed 100, to turn the trajectory's speed into a speed byte, mm/s
        full_speed_mm_s: f64 = 200.0, above(0.0, 10_000.0);
        /// longest wait for any reply, ms
        reply_timeout_ms: u64 = 500, within(1.0, 60_000.0);
        /// longest wait for one waypoint to be reached, s
        move_timeout_s: f64 = 20.0, above(0.0, 3600.0);
        /// longest standstill short of a waypoint before failing (a pose the firmware will not go to), s
        stall_timeout_s: f64 = 3.0, above(0.0, 3600.0);
        /// time between IS_IN_POSITION / IS_MOVING polls, ms
        poll_interval_ms: u64 = 50, within(1.0, 10_000.0);
        /// largest GET_COORDS readback error accepted, mm
        position_tolerance_mm: f64 = 5.0, above(0.0, 1000.0);
        /// send POWER_ON if the servos are off (else refuse)
        power_on: bool = true;
    }
}

impl MyCobotOptions {
    /// A relative port (e.g. an emulator's link) is relative to the experiment file's folder.
    pub fn resolve_port(&mut self, base_dir: &std::path::Path) {
        if std::path::Path::new(&self.port).is_relative() {
            self.port = base_dir.join(&self.port).display().to_string();
        }
    }
}

const NON_EMPTY: Accepts = Accepts::Rule {
    check: |v| match v.as_str() {
        Some(s) if s.trim().is_empty() => Err("must name a serial device".into()),
        _ => Ok(()),
    },
    describe: "a device path",
};

/// The flange pose in the base frame that myCobot coordinates name (the inverse of
/// [`pose_to_coords`]).
pub fn coords_to_pose(c: &[f64; 6]) -> Pose {
    let rotation = hairloop_api::nalgebra::UnitQuaternion::from_euler_angles(
        c[3].to_radians(),
        c[4].to_radians(),
        c[5].to_radians(),
    );
    Pose::from_parts(
        hairloop_api::nalgebra::Translation3::new(c[0] / 1000.0, c[1] / 1000.0, c[2] / 1000.0),
        rotation,
    )
}

/// myCobot coordinates of a flange pose in the base frame: x, y, z in millimetres, then
/// rx, ry, rz in degrees (fixed-axis roll about x, pitch about y, yaw about z: R = Rz·Ry·Rx).
pub fn pose_to_coords(p: &Pose) -> [f64; 6] {
    let t = p.translation.vector * 1000.0;
    let (r, pi, y) = p.rotation.euler_angles();
    [
        t.x,
        t.y,
        t.z,
        r.to_degrees(),
        pi.to_degrees(),
        y.to_degrees(),
    ]
}

/// Checks coordinates against the robot's own limits.
pub fn check_limits(c: &[f64; 6]) -> Result<(), String> {
    if c.iter().any(|v| !v.is_finite()) {
        return Err(format!("coordinates {c:?} are not finite"));
    }
    for (i, axis) in ["x", "y"].iter().enumerate() {
        if c[i].abs() > LIMIT_XY_MM {
            return Err(format!(
                "{axis} = {:.1} mm is beyond the myCobot 280's ±{LIMIT_XY_MM} mm",
                c[i]
            ));
        }
    }
    if c[2] < LIMIT_Z_MIN_MM || c[2] > LIMIT_Z_MAX_MM {
        return Err(format!(
            "z = {:.1} mm is outside the myCobot 280's [{LIMIT_Z_MIN_MM}, {LIMIT_Z_MAX_MM}] mm",
            c[2]
        ));
    }
    protocol::encode_coords(c).map_err(|e| e.0)?;
    Ok(())
}

/// The byte stream to the robot: a serial port, or anything else in tests.
pub trait Link: Read + Write + Send {
    /// Sets how long a read may block.
    fn set_read_timeout(&mut self, timeout: Duration) -> std::io::Result<()>;
}

impl Link for Box<dyn serialport::SerialPort> {
    fn set_read_timeout(&mut self, timeout: Duration) -> std::io::Result<()> {
        self.set_timeout(timeout).map_err(std::io::Error::other)
    }
}

/// A myCobot 280 M5 driven over its serial protocol.
pub struct MyCobot<L: Link> {
    link: L,
    opts: MyCobotOptions,
    parser: FrameParser,
    cancel: Arc<AtomicBool>,
}

/// Opens the configured port.
pub fn open(
    opts: MyCobotOptions,
    cancel: Arc<AtomicBool>,
) -> Result<MyCobot<Box<dyn serialport::SerialPort>>, StageError> {
    hairloop_api::Options::validate(&opts)?;
    let port = serialport::new(&opts.port, opts.baud)
        .timeout(Duration::from_millis(opts.reply_timeout_ms))
        // TIOCEXCL and an exclusive flock: no second process (another run, a calibration)
        // can open the arm's port and interleave its motions with these
        .exclusive(true)
        .open()
        .map_err(|e| {
            StageError::runtime(format!(
                "cannot open the myCobot serial port `{}` at {} baud: {e} (is another process \
                 using the arm?)",
                opts.port, opts.baud
            ))
        })?;
    Ok(MyCobot::new(port, opts, cancel))
}

impl<L: Link> MyCobot<L> {
    pub fn new(link: L, opts: MyCobotOptions, cancel: Arc<AtomicBool>) -> Self {
        MyCobot {
            link,
            opts,
            parser: FrameParser::replies(),
            cancel,
        }
    }

    fn send(&mut self, frame: &Frame) -> Result<(), StageError> {
        self.link
            .write_all(&frame.encode())
            .and_then(|_| self.link.flush())
            .map_err(|e| {
                StageError::runtime(format!(
                    "writing {} to `{}` failed: {e}",
                    cmd::name(frame.cmd),
                    self.opts.port
                ))
            })
    }

    /// Drops bytes already waiting (stale echoes or replies), without blocking.
    fn drain(&mut self) {
        self.parser.clear();
        let _ = self.link.set_read_timeout(Duration::from_millis(1));
        let mut buf = [0u8; 256];
        // bounded, in case the line never falls silent
        for _ in 0..64 {
            match self.link.read(&mut buf) {
                Ok(n) if n > 0 => {}
                _ => break,
            }
        }
    }

    /// Sends `frame` and waits for the reply with the same command and `reply_len` payload bytes.
    fn request(&mut self, frame: &Frame, reply_len: usize) -> Result<Vec<u8>, StageError> {
        self.drain();
        self.send(frame)?;
        let timeout = Duration::from_millis(self.opts.reply_timeout_ms);
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 256];
        loop {
            while let Some(f) = self.parser.next_frame() {
                if f.cmd == frame.cmd && f.payload.len() == reply_len {
                    return Ok(f.payload);
                }
            }
            // a cancel does not wait out the reply: STOP follows at once (reply_timeout_ms may
            // be a minute, the quitting signal waits seconds)
            if self.cancelled() {
                return Err(StageError::Interrupted);
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(StageError::runtime(format!(
                    "no reply to {} from `{}` within {} ms",
                    cmd::name(frame.cmd),
                    self.opts.port,
                    self.opts.reply_timeout_ms
                )));
            }
            let _ = self
                .link
                .set_read_timeout((deadline - now).min(Duration::from_millis(20)));
            match self.link.read(&mut buf) {
                Ok(n) => self.parser.push(&buf[..n]),
                Err(e)
                    if e.kind() == std::io::ErrorKind::TimedOut
                        || e.kind() == std::io::ErrorKind::WouldBlock
                        || e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => {
                    return Err(StageError::runtime(format!(
                        "reading the reply to {} from `{}` failed: {e}",
                        cmd::name(frame.cmd),
                        self.opts.port
                    )))
                }
            }
        }
    }

    fn flag(&mut self, frame: &Frame) -> Result<bool, StageError> {
        let p = self.request(frame, 1)?;
        match p[0] {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(StageError::runtime(format!(
                "{} answered {} (an error code)",
                cmd::name(frame.cmd),
                v as i8
            ))),
        }
    }

    pub fn is_powered(&mut self) -> Result<bool, StageError> {
        self.flag(&protocol::bare(cmd::IS_POWER_ON))
    }

    pub fn get_coords(&mut self) -> Result<[f64; 6], StageError> {
        let p = self.request(&protocol::bare(cmd::GET_COORDS), 12)?;
        protocol::decode_coords(&p)
            .ok_or_else(|| StageError::runtime("GET_COORDS reply of the wrong size"))
    }

    fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// Sleeps `d`, waking early on cancel.
    fn pause(&self, d: Duration) -> Result<(), StageError> {
        let end = Instant::now() + d;
        loop {
            if self.cancelled() {
                return Err(StageError::Interrupted);
            }
            let now = Instant::now();
            if now >= end {
                return Ok(());
            }
            std::thread::sleep((end - now).min(Duration::from_millis(10)));
        }
    }

    fn ensure_powered(&mut self) -> Result<(), StageError> {
        if self.is_powered()? {
            return Ok(());
        }
        if !self.opts.power_on {
            return Err(StageError::runtime(
                "the myCobot reports its servos powered off (and `power_on = false`)",
            ));
        }
        self.send(&protocol::bare(cmd::POWER_ON))?;
        let deadline = Instant::now() + Duration::from_secs(3);
        while Instant::now() < deadline {
            self.pause(Duration::from_millis(100))?;
            if self.is_powered()? {
                return Ok(());
            }
        }
        Err(StageError::runtime(
            "the myCobot stays powered off after POWER_ON",
        ))
    }

    /// Polls until the robot is at `target` and still, or fails.
    fn wait_arrival(&mut self, target: &[f64; 6]) -> Result<(), StageError> {
        let query = protocol::is_in_position(target, true)
            .map_err(|e| StageError::runtime(e.to_string()))?;
        let start = Instant::now();
        let deadline = start + Duration::from_secs_f64(self.opts.move_timeout_s);
        let stall = Duration::from_secs_f64(self.opts.stall_timeout_s);
        let mut last_moving = start;
        loop {
            if self.cancelled() {
                return Err(StageError::Interrupted);
            }
            let there = self.flag(&query)?;
            let moving = self.flag(&protocol::bare(cmd::IS_MOVING))?;
            if there && !moving {
                return Ok(());
            }
            if moving {
                last_moving = Instant::now();
            } else if !there {
                if !self.is_powered()? {
                    return Err(StageError::runtime(
                        "the myCobot lost power (IS_POWER_ON = 0) before reaching the pose",
                    ));
                }
                if last_moving.elapsed() >= stall {
                    return Err(StageError::runtime(format!(
                        "the myCobot stood still short of the pose for stall_timeout_s = {} s \
                         (a pose its firmware will not go to?)",
                        self.opts.stall_timeout_s
                    )));
                }
            }
            if Instant::now() >= deadline {
                return Err(StageError::runtime(format!(
                    "the pose was not reached within move_timeout_s = {} s",
                    self.opts.move_timeout_s
                )));
            }
            self.pause(Duration::from_millis(self.opts.poll_interval_ms))?;
        }
    }

    /// The speed byte for a trajectory speed (m/s): its share of `full_speed_mm_s`, rounded
    /// down (never faster than asked: the speed may be a cap, e.g. `[safety]
    /// person_max_speed_m_s`) and capped by `speed`; refused below 1 %, the slowest the
    /// firmware goes.
    pub fn speed_byte(&self, speed_m_s: f64) -> Result<u8, StageError> {
        let full = self.opts.full_speed_mm_s;
        // the nudge keeps an exact share (20 of 200 mm/s) from flooring to one less
        let pct = (speed_m_s * 1000.0 / full * 100.0 + 1e-9).floor();
        if pct.is_nan() || pct < 1.0 {
            return Err(StageError::input(format!(
                "the trajectory's speed, {:.2} mm/s, is below the arm's slowest, 1 % of \
                 full_speed_mm_s = {:.2} mm/s: raise [trajectory] speed_m_s",
                speed_m_s * 1000.0,
                full / 100.0
            )));
        }
        Ok((pct.min(100.0) as u8).min(self.opts.speed))
    }

    fn run(&mut self, coords: &[[f64; 6]], speed: u8, done: &mut usize) -> Result<(), StageError> {
        self.ensure_powered()?;
        for (i, c) in coords.iter().enumerate() {
            if self.cancelled() {
                return Err(StageError::Interrupted);
            }
            let at = |e: StageError| match e {
                StageError::Runtime(m) => {
                    StageError::runtime(format!("waypoint {i} of {}: {m}", coords.len()))
                }
                other => other,
            };
            let frame = protocol::send_coords(c, speed, Mode::Linear)
                .map_err(|e| StageError::runtime(e.to_string()))?;
            self.send(&frame).map_err(at)?;
            self.wait_arrival(c).map_err(at)?;
            let got = self.get_coords().map_err(at)?;
            let off = ((got[0] - c[0]).powi(2) + (got[1] - c[1]).powi(2) + (got[2] - c[2]).powi(2))
                .sqrt();
            if off > self.opts.position_tolerance_mm {
                return Err(at(StageError::runtime(format!(
                    "GET_COORDS reads {got:?}, {off:.1} mm from the commanded {c:?} \
                     (position_tolerance_mm = {})",
                    self.opts.position_tolerance_mm
                ))));
            }
            *done = i + 1;
        }
        Ok(())
    }
}

/// Every waypoint's coordinates, or the first one beyond the robot's limits.
pub fn preflight(trajectory: &Trajectory) -> Result<Vec<[f64; 6]>, StageError> {
    if !trajectory.speed.is_finite() || trajectory.speed <= 0.0 {
        return Err(StageError::input(format!(
            "stroke {}: speed {} m/s is not a positive number",
            trajectory.stroke, trajectory.speed
        )));
    }
    trajectory
        .waypoints
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let c = pose_to_coords(&w.base);
            check_limits(&c).map(|_| c).map_err(|m| {
                StageError::input(format!(
                    "stroke {} waypoint {i}: {m}; nothing was sent",
                    trajectory.stroke
                ))
            })
        })
        .collect()
}

impl<L: Link> Arm for MyCobot<L> {
    fn check(&self, trajectory: &Trajectory) -> Result<(), StageError> {
        preflight(trajectory).map(|_| ())
    }

    fn execute(&mut self, trajectory: &Trajectory) -> Result<Execution, StageError> {
        // defence in depth: the runner checked the trajectory; the robot's own limits again,
        // for every pose, before the first byte
        let coords = preflight(trajectory)?;
        let speed = self.speed_byte(trajectory.speed)?;
        let start = Instant::now();
        let mut done = 0;
        match self.run(&coords, speed, &mut done) {
            Ok(()) => Ok(Execution {
                waypoints_done: done,
                seconds: start.elapsed().as_secs_f64(),
            }),
            Err(e) => {
                // stop whatever moves; the first error is the one reported
                let _ = self.send(&protocol::bare(cmd::STOP));
                Err(match e {
                    StageError::Runtime(m) => StageError::runtime(format!(
                        "stroke {}: {m}; STOP sent after {done} waypoint(s) done",
                        trajectory.stroke
                    )),
                    other => other,
                })
            }
        }
    }

    fn standing(&mut self) -> Result<Option<Pose>, StageError> {
        self.get_coords().map(|c| Some(coords_to_pose(&c)))
    }

    fn stop(&mut self) -> Result<(), StageError> {
        self.send(&protocol::bare(cmd::STOP))
    }
}
