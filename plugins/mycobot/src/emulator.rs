//! The firmware side of the myCobot 280 M5 protocol, on a pseudo-terminal.
//!
//! [`EmulatorCore`] is the robot: it keeps coordinate and joint state, "moves" towards commanded
//! targets at the commanded speed, answers the queries the arm backend uses and injects faults.
//! [`Emulator`] serves a core on a pty from a thread, so the real serial path (the
//! `serialport` crate opening `/dev/pts/N`) is exercised without a robot.
//!
//! Joint and coordinate moves are kept apart: there is no kinematic model, so SEND_ANGLES moves
//! the joints and SEND_COORDS the coordinates, each independently.

use crate::protocol::{self, cmd, Frame, FrameParser};
use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
use nix::sys::termios::{cfmakeraw, tcgetattr, tcsetattr, SetArg};
use std::os::fd::{AsFd, AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A fault the emulator injects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// The next reply is not sent.
    Drop,
    /// The next reply is replaced by garbage bytes (no valid frame).
    Garbage,
    /// Garbage bytes, including stray headers, come before the next reply (recoverable).
    Noise,
    /// The next reply comes `delay` late.
    Delay,
    /// No reply at all from then on.
    NoReply,
    /// The robot loses power: it stops, ignores motion and POWER_ON, reports power off.
    PowerOff,
    /// The motion command is ignored (as for a pose without an inverse kinematics solution).
    Stall,
}

impl FaultKind {
    pub const NAMES: [&'static str; 7] = [
        "drop",
        "garbage",
        "noise",
        "delay",
        "no-reply",
        "power-off",
        "stall",
    ];

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::Drop => "drop",
            FaultKind::Garbage => "garbage",
            FaultKind::Noise => "noise",
            FaultKind::Delay => "delay",
            FaultKind::NoReply => "no-reply",
            FaultKind::PowerOff => "power-off",
            FaultKind::Stall => "stall",
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}", self.kind.name(), self.after_moves)
    }
}

/// A fault and when it strikes: once `after_moves` motion commands (SEND_COORDS or
/// SEND_ANGLES) have been received (0 = from the start). A power-off or a stall strikes on
/// receipt of that motion command, which is then not executed; the others hit the next reply
/// after it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    pub kind: FaultKind,
    pub after_moves: usize,
}

impl FromStr for Fault {
    type Err = String;

    /// `KIND[@N]`, e.g. `drop@3`, `power-off@2`, `noise`.
    fn from_str(s: &str) -> Result<Self, String> {
        let (name, n) = match s.split_once('@') {
            Some((k, n)) => (
                k,
                n.parse::<usize>()
                    .map_err(|_| format!("fault `{s}`: `{n}` after @ is not a count"))?,
            ),
            None => (s, 0),
        };
        let kind = match name {
            "drop" => FaultKind::Drop,
            "garbage" => FaultKind::Garbage,
            "noise" => FaultKind::Noise,
            "delay" => FaultKind::Delay,
            "no-reply" => FaultKind::NoReply,
            "power-off" => FaultKind::PowerOff,
            "stall" => FaultKind::Stall,
            _ => {
                return Err(format!(
                    "unknown fault `{name}`; known: {}",
                    FaultKind::NAMES.join(", ")
                ))
            }
        };
        Ok(Fault {
            kind,
            after_moves: n,
        })
    }
}

/// How the emulated robot behaves.
#[derive(Clone, Debug)]
pub struct EmulatorConfig {
    /// Tool speed at speed byte 100 (mm/s); a move at speed s goes at s % of it.
    pub full_speed_mm_s: f64,
    /// Rotation speed at speed byte 100 (degrees per second), for orientations and joints.
    pub full_speed_deg_s: f64,
    /// Simulated time runs this many times faster than the wall clock.
    pub time_scale: f64,
    /// How late a `delay` fault's reply comes.
    pub delay: Duration,
    /// Echo every request back before answering (as some M5 firmware does).
    pub echo: bool,
    /// Powered at start (an unpowered robot can be powered on with POWER_ON).
    pub powered: bool,
    /// IS_IN_POSITION tolerance: millimetres for positions, degrees for angles.
    pub tolerance_mm: f64,
    pub tolerance_deg: f64,
    pub start_coords: [f64; 6],
    pub start_angles: [f64; 6],
    pub faults: Vec<Fault>,
}

impl Default for EmulatorConfig {
    fn default() -> Self {
        EmulatorConfig {
            full_speed_mm_s: 200.0,
            full_speed_deg_s: 180.0,
            time_scale: 1.0,
            delay: Duration::from_secs(2),
            echo: false,
            powered: true,
            tolerance_mm: 1.0,
            tolerance_deg: 1.0,
            start_coords: [150.0, 0.0, 200.0, -180.0, 0.0, -90.0],
            start_angles: [0.0; 6],
            faults: Vec::new(),
        }
    }
}

/// Bytes to write, and how long after the request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Reply {
    pub bytes: Vec<u8>,
    pub delay: Duration,
}

#[derive(Clone, Debug)]
struct Motion {
    coords: bool,
    from: [f64; 6],
    to: [f64; 6],
    duration_s: f64,
    elapsed_s: f64,
}

/// What the emulator has seen and where it is.
#[derive(Clone, Debug, PartialEq)]
pub struct Snapshot {
    pub coords: [f64; 6],
    pub angles: [f64; 6],
    pub powered: bool,
    pub moving: bool,
    /// Every request frame received, in order.
    pub received: Vec<Frame>,
    /// Motion commands received, and how many of them reached their target.
    pub moves_received: usize,
    pub moves_completed: usize,
    /// Motion commands received after the first STOP.
    pub moves_after_stop: usize,
    pub stops: usize,
}

/// Shortest signed difference b − a between two angles in degrees.
fn angle_diff(a: f64, b: f64) -> f64 {
    let d = (b - a).rem_euclid(360.0);
    if d > 180.0 {
        d - 360.0
    } else {
        d
    }
}

/// The emulated robot (no I/O: frames in, replies out, time advanced explicitly).
#[derive(Clone, Debug)]
pub struct EmulatorCore {
    cfg: EmulatorConfig,
    coords: [f64; 6],
    angles: [f64; 6],
    powered: bool,
    power_lost: bool,
    silent: bool,
    motion: Option<Motion>,
    fired: Vec<bool>,
    garbage_state: u64,
    snapshot: Snapshot,
    /// Where coordinate motions ended (reached, stopped or superseded), oldest first, until
    /// taken ([`EmulatorCore::take_path`]): the tool's path, for a host that moves a scene.
    path: Vec<[f64; 6]>,
}

impl EmulatorCore {
    pub fn new(cfg: EmulatorConfig) -> Self {
        let fired = vec![false; cfg.faults.len()];
        EmulatorCore {
            coords: cfg.start_coords,
            angles: cfg.start_angles,
            powered: cfg.powered,
            power_lost: false,
            silent: false,
            motion: None,
            fired,
            garbage_state: 0x9E37_79B9_7F4A_7C15,
            path: Vec::new(),
            snapshot: Snapshot {
                coords: cfg.start_coords,
                angles: cfg.start_angles,
                powered: cfg.powered,
                moving: false,
                received: Vec::new(),
                moves_received: 0,
                moves_completed: 0,
                moves_after_stop: 0,
                stops: 0,
            },
            cfg,
        }
    }

    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            coords: self.coords,
            angles: self.angles,
            powered: self.powered,
            moving: self.motion.is_some(),
            ..self.snapshot.clone()
        }
    }

    /// Moves on by `dt` of wall-clock time.
    pub fn advance(&mut self, dt: Duration) {
        let Some(m) = &mut self.motion else {
            return;
        };
        m.elapsed_s += dt.as_secs_f64() * self.cfg.time_scale;
        let t = if m.duration_s > 0.0 {
            (m.elapsed_s / m.duration_s).min(1.0)
        } else {
            1.0
        };
        let coords = m.coords;
        let (from, to) = (m.from, m.to);
        let mut now: [f64; 6] = std::array::from_fn(|i| {
            let rotational = !coords || i >= 3;
            if rotational {
                from[i] + angle_diff(from[i], to[i]) * t
            } else {
                from[i] + (to[i] - from[i]) * t
            }
        });
        let done = t >= 1.0;
        if done {
            now = m.to;
        }
        if m.coords {
            self.coords = now;
        } else {
            self.angles = now;
        }
        if done {
            if coords {
                self.path.push(now);
            }
            self.motion = None;
            self.snapshot.moves_completed += 1;
        }
    }

    /// Someone moved the arm by hand (free mode, jogging) to `coords`: it stands there, still,
    /// with no command received.
    pub fn move_by_hand(&mut self, coords: [f64; 6]) {
        self.motion = None;
        self.coords = coords;
    }

    /// The coordinates where coordinate motions ended since the last call, oldest first.
    pub fn take_path(&mut self) -> Vec<[f64; 6]> {
        std::mem::take(&mut self.path)
    }

    /// A coordinate motion cut short (STOP, power loss, a new target) ends where it is.
    fn cut_motion(&mut self) {
        if self.motion.as_ref().is_some_and(|m| m.coords) {
            self.path.push(self.coords);
        }
        self.motion = None;
    }

    fn start_motion(&mut self, coords: bool, to: [f64; 6], speed: u8) {
        self.cut_motion();
        let from = if coords { self.coords } else { self.angles };
        let s = speed.clamp(1, 100) as f64 / 100.0;
        let (lin, rot) = (self.cfg.full_speed_mm_s * s, self.cfg.full_speed_deg_s * s);
        let mut duration: f64 = 0.0;
        if coords {
            let d =
                ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2) + (to[2] - from[2]).powi(2))
                    .sqrt();
            duration = duration.max(d / lin);
        }
        let first_rot = if coords { 3 } else { 0 };
        for i in first_rot..6 {
            duration = duration.max(angle_diff(from[i], to[i]).abs() / rot);
        }
        self.motion = Some(Motion {
            coords,
            from,
            to,
            duration_s: duration,
            elapsed_s: 0.0,
        });
    }

    fn in_position(&self, target: &[f64; 6], coords: bool) -> bool {
        let now = if coords { &self.coords } else { &self.angles };
        if coords {
            let d = ((target[0] - now[0]).powi(2)
                + (target[1] - now[1]).powi(2)
                + (target[2] - now[2]).powi(2))
            .sqrt();
            d <= self.cfg.tolerance_mm
                && (3..6).all(|i| angle_diff(now[i], target[i]).abs() <= self.cfg.tolerance_deg)
        } else {
            (0..6).all(|i| angle_diff(now[i], target[i]).abs() <= self.cfg.tolerance_deg)
        }
    }

    fn garbage(&mut self, n: usize, allow_header: bool) -> Vec<u8> {
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            // xorshift64: deterministic noise
            let mut x = self.garbage_state;
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            self.garbage_state = x;
            let b = (x >> 24) as u8;
            if allow_header || b != protocol::HEADER {
                out.push(b);
            }
        }
        if allow_header {
            // stray and truncated headers, the hard case for resynchronising
            out.extend_from_slice(&[0xFE, 0x00, 0xFE, 0xFE, 0x03, 0x2B, 0xFE, 0xFE, 0x0E]);
        }
        out
    }

    fn armed(&self, i: usize) -> bool {
        !self.fired[i] && self.snapshot.moves_received >= self.cfg.faults[i].after_moves
    }

    /// Sends `frame` back, through whatever fault is armed.
    fn deliver(&mut self, frame: Frame) -> Vec<Reply> {
        if self.silent {
            return Vec::new();
        }
        let now = |bytes| Reply {
            bytes,
            delay: Duration::ZERO,
        };
        for i in 0..self.cfg.faults.len() {
            let on_motion = matches!(
                self.cfg.faults[i].kind,
                FaultKind::PowerOff | FaultKind::Stall
            );
            if !self.armed(i) || on_motion {
                continue;
            }
            self.fired[i] = true;
            return match self.cfg.faults[i].kind {
                FaultKind::Drop => Vec::new(),
                FaultKind::Garbage => vec![now(self.garbage(frame.encode().len() + 8, false))],
                FaultKind::Noise => vec![now(self.garbage(12, true)), now(frame.encode())],
                FaultKind::Delay => vec![Reply {
                    bytes: frame.encode(),
                    delay: self.cfg.delay,
                }],
                FaultKind::NoReply => {
                    self.silent = true;
                    Vec::new()
                }
                FaultKind::PowerOff | FaultKind::Stall => Vec::new(),
            };
        }
        vec![now(frame.encode())]
    }

    fn lose_power_if_due(&mut self) {
        for i in 0..self.cfg.faults.len() {
            if self.cfg.faults[i].kind == FaultKind::PowerOff && self.armed(i) {
                self.fired[i] = true;
                self.power_lost = true;
                self.powered = false;
                self.cut_motion();
            }
        }
    }

    /// True when a stall fault swallows this motion command.
    fn stall_if_due(&mut self) -> bool {
        for i in 0..self.cfg.faults.len() {
            let f = self.cfg.faults[i];
            // strikes on the motion command that reaches the count, not on queries after it
            if f.kind == FaultKind::Stall
                && self.armed(i)
                && self.snapshot.moves_received == f.after_moves.max(1)
            {
                self.fired[i] = true;
                return true;
            }
        }
        false
    }

    fn flag(&mut self, c: u8, v: bool) -> Vec<Reply> {
        self.deliver(Frame::new(c, vec![v as u8]))
    }

    /// Handles one request; returns the bytes to send back.
    pub fn handle(&mut self, frame: &Frame) -> Vec<Reply> {
        self.snapshot.received.push(frame.clone());
        let mut out = Vec::new();
        if self.cfg.echo {
            out.push(Reply {
                bytes: frame.encode(),
                delay: Duration::ZERO,
            });
        }
        let motion = frame.cmd == cmd::SEND_COORDS || frame.cmd == cmd::SEND_ANGLES;
        if motion {
            self.snapshot.moves_received += 1;
            if self.snapshot.stops > 0 {
                self.snapshot.moves_after_stop += 1;
            }
        }
        self.lose_power_if_due();
        let replies = match frame.cmd {
            cmd::POWER_ON => {
                if !self.power_lost {
                    self.powered = true;
                }
                Vec::new()
            }
            cmd::POWER_OFF => {
                self.powered = false;
                self.cut_motion();
                Vec::new()
            }
            cmd::IS_POWER_ON => self.flag(cmd::IS_POWER_ON, self.powered),
            cmd::GET_COORDS => {
                let p = protocol::encode_coords(&self.coords).unwrap_or_default();
                self.deliver(Frame::new(cmd::GET_COORDS, p))
            }
            cmd::GET_ANGLES => {
                let p = protocol::encode_angles(&self.angles).unwrap_or_default();
                self.deliver(Frame::new(cmd::GET_ANGLES, p))
            }
            cmd::SEND_COORDS | cmd::SEND_ANGLES if frame.payload.len() >= 13 => {
                let coords = frame.cmd == cmd::SEND_COORDS;
                if self.stall_if_due() {
                    return out;
                }
                let target = if coords {
                    protocol::decode_coords(&frame.payload[..12])
                } else {
                    protocol::decode_angles(&frame.payload[..12])
                };
                if let (true, Some(t)) = (self.powered, target) {
                    self.start_motion(coords, t, frame.payload[12]);
                }
                Vec::new()
            }
            cmd::STOP => {
                self.snapshot.stops += 1;
                self.cut_motion();
                Vec::new()
            }
            cmd::IS_IN_POSITION if frame.payload.len() == 13 => {
                let coords = frame.payload[12] == 1;
                let target = if coords {
                    protocol::decode_coords(&frame.payload[..12])
                } else {
                    protocol::decode_angles(&frame.payload[..12])
                };
                let v = self.powered && target.is_some_and(|t| self.in_position(&t, coords));
                self.flag(cmd::IS_IN_POSITION, v)
            }
            cmd::IS_MOVING => self.flag(cmd::IS_MOVING, self.motion.is_some()),
            _ => Vec::new(),
        };
        out.extend(replies);
        out
    }
}

/// An [`EmulatorCore`] served on a pseudo-terminal from its own thread.
pub struct Emulator {
    path: PathBuf,
    core: Arc<Mutex<EmulatorCore>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn io_err(e: nix::Error) -> std::io::Error {
    std::io::Error::from_raw_os_error(e as i32)
}

impl Emulator {
    /// Opens a pty and starts serving; the slave's path is [`Emulator::path`].
    pub fn spawn(cfg: EmulatorConfig) -> std::io::Result<Emulator> {
        let pty = nix::pty::openpty(None, None).map_err(io_err)?;
        // raw: no echo, no line editing, no CR/LF translation by the line discipline
        let mut t = tcgetattr(&pty.slave).map_err(io_err)?;
        cfmakeraw(&mut t);
        tcsetattr(&pty.slave, SetArg::TCSANOW, &t).map_err(io_err)?;
        let path = nix::unistd::ttyname(&pty.slave).map_err(io_err)?;
        let core = Arc::new(Mutex::new(EmulatorCore::new(cfg)));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (core, stop) = (core.clone(), stop.clone());
            let (master, slave) = (pty.master, pty.slave);
            std::thread::Builder::new()
                .name("mycobot-emulator".into())
                .spawn(move || serve(master, slave, core, stop))?
        };
        Ok(Emulator {
            path,
            core,
            stop,
            thread: Some(thread),
        })
    }

    /// The pty slave to open as the serial port.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The emulated robot, whether or not its serving thread panicked holding it.
    fn core(&self) -> std::sync::MutexGuard<'_, EmulatorCore> {
        self.core
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
    }

    pub fn snapshot(&self) -> Snapshot {
        self.core().snapshot()
    }

    /// See [`EmulatorCore::move_by_hand`].
    pub fn move_by_hand(&self, coords: [f64; 6]) {
        self.core().move_by_hand(coords)
    }

    /// Where coordinate motions ended since the last call ([`EmulatorCore::take_path`]).
    pub fn take_path(&self) -> Vec<[f64; 6]> {
        self.core().take_path()
    }

    /// Stops serving and waits for the thread.
    pub fn shutdown(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.shutdown();
    }
}

fn write_all(fd: &OwnedFd, mut bytes: &[u8]) {
    while !bytes.is_empty() {
        match nix::unistd::write(fd.as_fd(), bytes) {
            Ok(n) => bytes = &bytes[n..],
            Err(nix::errno::Errno::EAGAIN) | Err(nix::errno::Errno::EINTR) => {
                std::thread::sleep(Duration::from_millis(1))
            }
            Err(_) => return,
        }
    }
}

/// The serving loop: read requests, advance time, write replies when due.
fn serve(master: OwnedFd, slave: OwnedFd, core: Arc<Mutex<EmulatorCore>>, stop: Arc<AtomicBool>) {
    // holding the slave open keeps the master readable between clients (no EIO on close)
    let _slave = slave;
    let mut parser = FrameParser::requests();
    let mut pending: Vec<(Instant, Vec<u8>)> = Vec::new();
    let mut last = Instant::now();
    let mut buf = [0u8; 512];
    while !stop.load(Ordering::Relaxed) {
        let readable = {
            let mut fds = [PollFd::new(master.as_fd(), PollFlags::POLLIN)];
            matches!(poll(&mut fds, PollTimeout::from(2u8)), Ok(n) if n > 0)
                && fds[0]
                    .revents()
                    .is_some_and(|r| r.contains(PollFlags::POLLIN))
        };
        if readable {
            match nix::unistd::read(master.as_raw_fd(), &mut buf) {
                Ok(n) => parser.push(&buf[..n]),
                Err(_) => std::thread::sleep(Duration::from_millis(2)),
            }
        }
        let now = Instant::now();
        let mut c = match core.lock() {
            Ok(c) => c,
            Err(_) => return,
        };
        c.advance(now - last);
        last = now;
        while let Some(frame) = parser.next_frame() {
            for r in c.handle(&frame) {
                pending.push((now + r.delay, r.bytes));
            }
        }
        drop(c);
        // due replies in order; a delayed one holds back nothing queued before it
        let mut i = 0;
        while i < pending.len() {
            if pending[i].0 <= now {
                let (_, bytes) = pending.remove(i);
                write_all(&master, &bytes);
            } else {
                i += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frames(replies: &[Reply]) -> Vec<Frame> {
        let mut p = FrameParser::replies();
        for r in replies {
            p.push(&r.bytes);
        }
        std::iter::from_fn(|| p.next_frame()).collect()
    }

    #[test]
    fn moves_at_the_commanded_speed_and_reports_position() {
        let mut core = EmulatorCore::new(EmulatorConfig::default());
        let target = [150.0, 100.0, 200.0, -180.0, 0.0, -90.0];
        // 100 mm at speed 50 of 200 mm/s: one second
        core.handle(&protocol::send_coords(&target, 50, protocol::Mode::Linear).unwrap());
        core.advance(Duration::from_millis(500));
        let moving = frames(&core.handle(&protocol::bare(cmd::IS_MOVING)));
        assert_eq!(moving, vec![Frame::new(cmd::IS_MOVING, vec![1])]);
        let coords = frames(&core.handle(&protocol::bare(cmd::GET_COORDS)));
        let c = protocol::decode_coords(&coords[0].payload).unwrap();
        assert!((c[1] - 50.0).abs() < 0.2, "halfway: {c:?}");
        let q = protocol::is_in_position(&target, true).unwrap();
        assert_eq!(frames(&core.handle(&q))[0].payload, vec![0]);
        core.advance(Duration::from_millis(600));
        assert_eq!(frames(&core.handle(&q))[0].payload, vec![1]);
        assert_eq!(core.snapshot().moves_completed, 1);
    }

    #[test]
    fn faults_parse_and_strike_after_the_given_move() {
        assert_eq!(
            "drop@2".parse::<Fault>().unwrap(),
            Fault {
                kind: FaultKind::Drop,
                after_moves: 2
            }
        );
        assert!("melt".parse::<Fault>().unwrap_err().contains("known"));
        let mut core = EmulatorCore::new(EmulatorConfig {
            faults: vec!["drop@1".parse().unwrap()],
            ..EmulatorConfig::default()
        });
        assert_eq!(core.handle(&protocol::bare(cmd::IS_MOVING)).len(), 1);
        core.handle(&protocol::send_coords(&[0.0; 6], 50, protocol::Mode::Linear).unwrap());
        assert!(
            core.handle(&protocol::bare(cmd::IS_MOVING)).is_empty(),
            "dropped"
        );
        assert_eq!(
            core.handle(&protocol::bare(cmd::IS_MOVING)).len(),
            1,
            "once"
        );
    }

    #[test]
    fn the_tool_path_holds_where_each_coordinate_motion_ended() {
        let mut core = EmulatorCore::new(EmulatorConfig::default());
        let a = [150.0, 100.0, 200.0, -180.0, 0.0, -90.0];
        let b = [150.0, 100.0, 100.0, -180.0, 0.0, -90.0];
        let move_to = |core: &mut EmulatorCore, c: &[f64; 6]| {
            core.handle(&protocol::send_coords(c, 50, protocol::Mode::Linear).unwrap());
        };
        move_to(&mut core, &a);
        core.advance(Duration::from_secs(2));
        // cut short: the path ends where STOP caught it, halfway to b
        move_to(&mut core, &b);
        core.advance(Duration::from_millis(500));
        core.handle(&protocol::bare(cmd::STOP));
        // joint motions are not tool positions
        let mut angles = protocol::encode_angles(&[10.0; 6]).unwrap();
        angles.push(50);
        core.handle(&Frame::new(cmd::SEND_ANGLES, angles));
        core.advance(Duration::from_secs(2));
        let path = core.take_path();
        assert_eq!(path.len(), 2, "{path:?}");
        assert_eq!(path[0], a);
        assert!((path[1][2] - 150.0).abs() < 0.5, "{:?}", path[1]);
        assert!(core.take_path().is_empty(), "taken once");
        // and the flange pose of a reading comes back from its coordinates
        let pose = crate::coords_to_pose(&a);
        let again = crate::pose_to_coords(&pose);
        for (x, y) in a.iter().zip(again) {
            let d = (x - y).abs() % 360.0;
            assert!(d < 1e-9 || (360.0 - d) < 1e-9, "{a:?} vs {again:?}");
        }
    }
}
