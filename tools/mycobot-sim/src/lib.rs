//! `mycobot-sim-emulator`: the myCobot 280 M5 firmware emulator (`hairloop_mycobot::Emulator`,
//! on a pseudo-terminal) with world `sim`'s mannequin in front of it, so that world `camera` +
//! arm `mycobot` close the loop through every real code path without hardware: frame files,
//! intrinsics, the hand–eye transform, the serial protocol and the emulator's timing.
//!
//! Where the tool's coordinate motions end ([`hairloop_mycobot::EmulatorCore::take_path`]) is
//! the flange's path in the robot base frame; the inverse of the configured hand–eye chain
//! (`[trajectory] camera_to_base` and `tool_offset`, read from the experiment file) takes it
//! into the simulator's camera frame, where the simulated comb follows it through the hair. A
//! wrong hand–eye transform therefore shows as hair that does not move.
//!
//! A Unix socket takes one request per connection, one line each, answered by one line (`ok
//! ...` or `error: ...`):
//!
//! - `reset SEED` — a new mannequin in its initial style, seeded as world `sim` would be for a
//!   trial of that world seed (what world `camera`'s `start` command sends);
//! - `capture DIR` — the comb follows the path moved since the last capture (all of it as one
//!   stroke: the comb lifts between strokes, so the hair sees each stroke apart; plasticity and
//!   settling come once per capture, after every stroke of the iteration), then a frame is
//!   rendered into DIR in the frame folder layout (`hairloop_camera::frame`; with the
//!   simulator's mask.png and orientation.png beside it); the reply counts the strokes, the
//!   comb's substeps in contact with hair, and gives the frame's ground-truth difference
//!   (`gt=`, directed, mismatch rule `max`, as the experiments score it) — what a test of the
//!   loop checks, since world `camera` itself sees pixels only;
//! - `target DIR [SEED]` — the experiment's target style, rendered the same way (by the
//!   mannequin of world seed SEED, as world `sim` renders a trial's target; default: the
//!   current one);
//! - `board DIR` — (with a calibration board configured: `--board` or `--charuco`) a view of
//!   the chessboard
//!   mounted on the flange, where the arm's coordinates and the configured hand–eye chain
//!   put it, as a frame in DIR (rgb, depth, intrinsics of world `sim`'s camera): what
//!   `hairloop calibrate collect` takes its views with. Motions before it comb nothing.

pub mod cli;

use hairloop_api::{derive_seed, Options, Phase, Pose, StageError, Trajectory, Waypoint, World};
use hairloop_mycobot::{coords_to_pose, Emulator, EmulatorConfig};
use hairloop_sim::{SimWorld, WorldOptions};
use hairloop_trajectory::TrajectoryConfig;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Duration;

/// The hand–eye chain the experiment configures: the camera's pose in the robot base frame
/// and the comb's tine-tip frame in the flange frame.
#[derive(Clone, Debug)]
pub struct HandEye {
    pub camera_to_base: Pose,
    pub tool_offset: Pose,
}

impl HandEye {
    /// `[trajectory]`'s transforms (their defaults where the file gives none).
    pub fn from_table(trajectory: &toml::Table) -> Result<HandEye, StageError> {
        let cfg: TrajectoryConfig = hairloop_api::parse_options(trajectory)?;
        let (camera_to_base, tool_offset) = cfg.poses()?;
        Ok(HandEye {
            camera_to_base,
            tool_offset,
        })
    }

    /// The `[trajectory]` table of an experiment file. A file with `include` is refused: its
    /// fragments (e.g. a calibrated `[trajectory.camera_to_base]`) are merged by the runner's
    /// configuration, which the emulator does not link, and skipping them would serve another
    /// hand-eye chain than the file says in silence.
    pub fn from_experiment(path: &Path) -> Result<HandEye, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let file: toml::Table =
            toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
        if file.contains_key("include") {
            return Err(format!(
                "{}: `include` is not followed by the emulator, which reads the file's own \
                 [trajectory] only: write the transforms there, or give --camera-to-base",
                path.display()
            ));
        }
        let table = match file.get("trajectory") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(format!("{}: `trajectory` is not a table", path.display())),
            None => toml::Table::new(),
        };
        HandEye::from_table(&table).map_err(|e| format!("{}: [trajectory] {e}", path.display()))
    }

    /// The comb's pose in the camera frame when the flange is at `flange` (base frame): the
    /// inverse of the trajectory stage's `base = camera_to_base · comb · tool_offset⁻¹`.
    pub fn comb_in_camera(&self, flange: &Pose) -> Pose {
        self.camera_to_base.inverse() * flange * self.tool_offset
    }
}

impl Default for HandEye {
    fn default() -> Self {
        HandEye::from_table(&toml::Table::new()).expect("the defaults are valid")
    }
}

/// A chessboard on the flange, for calibration runs against the emulator.
#[derive(Clone, Debug)]
pub struct MountedBoard {
    pub board: hairloop_calibrate::Target,
    /// p_flange = T · p_board.
    pub in_flange: Pose,
}

/// What the host is given.
#[derive(Clone, Debug)]
pub struct HostConfig {
    pub board: Option<MountedBoard>,
    /// World `sim`'s options (its `[world]` table).
    pub world: toml::Table,
    pub hand_eye: HandEye,
    pub emulator: EmulatorConfig,
    /// The mannequin's seed until the first `reset`.
    pub seed: u64,
}

/// The mannequin and how it has been combed.
struct Mannequin {
    world: SimWorld,
    rng: ChaCha8Rng,
    strokes: usize,
    contact_substeps: usize,
}

impl Mannequin {
    fn new(options: &WorldOptions, seed: u64) -> Result<Mannequin, StageError> {
        Ok(Mannequin {
            world: SimWorld::new(options.clone(), seed)?,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(seed, "mycobot-sim/execution-noise")),
            strokes: 0,
            contact_substeps: 0,
        })
    }
}

struct Shared {
    board: Option<MountedBoard>,
    emulator: Emulator,
    options: WorldOptions,
    hand_eye: HandEye,
    mannequin: Mutex<Mannequin>,
}

impl Shared {
    fn handle(&self, request: &str) -> Result<String, String> {
        let request = request.trim();
        let (verb, arg) = request.split_once(' ').unwrap_or((request, ""));
        let arg = arg.trim();
        let mut m = self
            .mannequin
            .lock()
            .map_err(|_| "the mannequin is unusable")?;
        match verb {
            "reset" => {
                let seed: u64 = arg
                    .parse()
                    .map_err(|_| format!("reset: `{arg}` is not a seed"))?;
                *m = Mannequin::new(&self.options, seed).map_err(|e| e.to_string())?;
                self.emulator.take_path(); // motions before the reset comb nothing
                Ok(format!("ok seed={seed}"))
            }
            "capture" | "target" | "board" if arg.is_empty() => {
                Err(format!("{verb}: which folder?"))
            }
            "board" => {
                let mounted = self
                    .board
                    .as_ref()
                    .ok_or("board: no calibration board is mounted (serve --board)")?;
                self.emulator.take_path(); // a board on the flange combs nothing
                let flange = coords_to_pose(&self.emulator.snapshot().coords);
                let in_camera = self.hand_eye.camera_to_base.inverse() * flange * mounted.in_flange;
                let intrinsics = m.world.intrinsics();
                let (rgb, depth) = mounted.board.render(&in_camera, &intrinsics)?;
                let obs = hairloop_api::Observation {
                    rgb,
                    depth,
                    intrinsics,
                    landmarks: None,
                    supplied_mask: None,
                    ground_truth: None,
                    root_hint: hairloop_api::RootHint::Up,
                };
                hairloop_sim::output::write_observation(&obs, Path::new(arg))
                    .map_err(|e| e.to_string())?;
                Ok("ok".into())
            }
            "capture" => {
                self.comb(&mut m).map_err(|e| e.to_string())?;
                let obs = m.world.capture().map_err(|e| e.to_string())?;
                hairloop_sim::output::write_observation(&obs, Path::new(arg))
                    .map_err(|e| e.to_string())?;
                let scoring = hairloop_perceive::PerceptionConfig {
                    mismatch: hairloop_api::MismatchRule::Max,
                    ..Default::default()
                };
                let gt = obs
                    .ground_truth
                    .as_ref()
                    .and_then(|t| hairloop_perceive::gt_score(t, true, &scoring))
                    .map_or("none".into(), |g| format!("{g:.6}"));
                Ok(format!(
                    "ok strokes={} contact_substeps={} gt={gt}",
                    m.strokes, m.contact_substeps
                ))
            }
            "target" => {
                let (dir, seed) = match arg.rsplit_once(' ') {
                    Some((dir, seed)) if seed.parse::<u64>().is_ok() => {
                        (dir.trim(), Some(seed.parse::<u64>().expect("checked")))
                    }
                    _ => (arg, None),
                };
                let obs = match seed {
                    Some(seed) => {
                        SimWorld::new(self.options.clone(), seed).and_then(|mut w| w.target(None))
                    }
                    None => m.world.target(None),
                }
                .map_err(|e| e.to_string())?;
                let arg = dir;
                hairloop_sim::output::write_observation(&obs, Path::new(arg))
                    .map_err(|e| e.to_string())?;
                Ok("ok".into())
            }
            _ => Err(format!(
                "unknown request `{request}`: reset SEED, capture DIR, target DIR, board DIR"
            )),
        }
    }

    /// The comb follows the flange's path since the last capture.
    fn comb(&self, m: &mut Mannequin) -> Result<(), StageError> {
        let path = self.emulator.take_path();
        if path.len() < 2 {
            return Ok(());
        }
        let waypoints = path
            .iter()
            .map(|c| {
                let base = coords_to_pose(c);
                Waypoint {
                    camera: self.hand_eye.comb_in_camera(&base),
                    base,
                    phase: Phase::Contact,
                }
            })
            .collect();
        let trajectory = Trajectory {
            waypoints,
            speed: 0.02,
            stroke: m.strokes,
        };
        let scene = m.world.scene();
        let report = {
            let mut scene = scene
                .lock()
                .map_err(|_| StageError::runtime("the scene is unusable"))?;
            scene.execute(&trajectory, &mut m.rng)?
        };
        m.strokes += 1;
        m.contact_substeps += report.contact_substeps;
        Ok(())
    }
}

/// The emulator and its mannequin, served on a pty and a Unix socket until dropped.
pub struct Host {
    shared: Arc<Shared>,
    socket: PathBuf,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Host {
    /// Opens the pty and listens on `socket` (replacing a stale socket file there).
    pub fn spawn(cfg: HostConfig, socket: &Path) -> Result<Host, String> {
        let options: WorldOptions =
            hairloop_api::parse_options(&cfg.world).map_err(|e| format!("world `sim`: {e}"))?;
        options
            .validate()
            .map_err(|e| format!("world `sim`: {e}"))?;
        let mannequin = Mannequin::new(&options, cfg.seed).map_err(|e| e.to_string())?;
        let emulator = Emulator::spawn(cfg.emulator)
            .map_err(|e| format!("cannot open a pseudo-terminal: {e}"))?;
        if socket.exists() {
            let _ = std::fs::remove_file(socket);
        }
        let listener = UnixListener::bind(socket)
            .map_err(|e| format!("cannot listen on {}: {e}", socket.display()))?;
        listener
            .set_nonblocking(true)
            .map_err(|e| format!("{}: {e}", socket.display()))?;
        let shared = Arc::new(Shared {
            board: cfg.board,
            emulator,
            options,
            hand_eye: cfg.hand_eye,
            mannequin: Mutex::new(mannequin),
        });
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let (shared, stop) = (shared.clone(), stop.clone());
            std::thread::Builder::new()
                .name("mycobot-sim".into())
                .spawn(move || serve(listener, shared, stop))
                .map_err(|e| e.to_string())?
        };
        Ok(Host {
            shared,
            socket: socket.to_path_buf(),
            stop,
            thread: Some(thread),
        })
    }

    /// The serial port to give arm `mycobot`.
    pub fn pty(&self) -> &Path {
        self.shared.emulator.path()
    }

    pub fn socket(&self) -> &Path {
        &self.socket
    }

    /// A request answered in-process (as the socket answers it).
    pub fn handle(&self, request: &str) -> Result<String, String> {
        self.shared.handle(request)
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.socket);
    }
}

fn serve(listener: UnixListener, shared: Arc<Shared>, stop: Arc<AtomicBool>) {
    while !stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((stream, _)) => answer(stream, &shared),
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5))
            }
            Err(_) => std::thread::sleep(Duration::from_millis(5)),
        }
    }
}

fn answer(stream: UnixStream, shared: &Shared) {
    let _ = stream.set_nonblocking(false);
    let _ = stream.set_read_timeout(Some(Duration::from_secs(10)));
    let mut line = String::new();
    let mut reader = BufReader::new(&stream);
    if reader.read_line(&mut line).is_err() {
        return;
    }
    let reply = match shared.handle(&line) {
        Ok(r) => r,
        Err(e) => format!("error: {}", e.replace('\n', " ")),
    };
    let _ = (&stream).write_all(format!("{reply}\n").as_bytes());
}

/// Sends one request to a host's socket and returns its `ok` reply, or the error it gave.
pub fn request(socket: &Path, line: &str, timeout: Duration) -> Result<String, String> {
    let stream = UnixStream::connect(socket)
        .map_err(|e| format!("cannot reach the emulator at {}: {e}", socket.display()))?;
    stream
        .set_read_timeout(Some(timeout))
        .map_err(|e| e.to_string())?;
    (&stream)
        .write_all(format!("{line}\n").as_bytes())
        .map_err(|e| format!("{}: {e}", socket.display()))?;
    let mut reply = String::new();
    BufReader::new(&stream)
        .read_line(&mut reply)
        .map_err(|e| format!("no reply from {}: {e}", socket.display()))?;
    let reply = reply.trim().to_string();
    match reply.strip_prefix("error: ") {
        Some(e) => Err(e.to_string()),
        None if reply.starts_with("ok") => Ok(reply),
        None => Err(format!(
            "unexpected reply `{reply}` from {}",
            socket.display()
        )),
    }
}
