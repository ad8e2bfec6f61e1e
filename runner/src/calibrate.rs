//! `hairloop calibrate camera | hand-eye | collect`: the command's arguments. The command is
//! its own executable, `hairloop-calibrate` (`runner/src/bin/hairloop-calibrate/`: the
//! calibration mathematics links OpenCV, which `hairloop` does not load, and this library does
//! not reference it): `hairloop calibrate ...` parses the same arguments here, then runs it in
//! its place ([`run_beside`]).

use crate::Failure;
use clap::Subcommand;
use std::path::PathBuf;

/// The executable that runs `hairloop calibrate`, beside `hairloop`.
pub const EXECUTABLE: &str = "hairloop-calibrate";

#[derive(clap::Args)]
pub struct BoardArgs {
    /// A chessboard's inner corners, COLSxROWS (counts of different parity, e.g. 9x6); the
    /// whole board must be in view.
    #[arg(long, required_unless_present = "charuco", conflicts_with = "charuco")]
    pub board: Option<String>,
    /// A ChArUco board's squares, SQUARESxSQUARES (e.g. 7x5); any part of it will do.
    #[arg(long)]
    pub charuco: Option<String>,
    /// The side of one square, millimetres.
    #[arg(long)]
    pub square_mm: f64,
    /// With --charuco: the side of one marker, millimetres.
    #[arg(long, requires = "charuco")]
    pub marker_mm: Option<f64>,
    /// With --charuco: the ArUco dictionary it was printed from (OpenCV's names: 4x4_50,
    /// 5x5_100, 6x6_250, ...; default 4x4_50).
    #[arg(long, requires = "charuco")]
    pub dictionary: Option<String>,
}

#[derive(Subcommand)]
pub enum CalibrateCommand {
    /// Intrinsics and lens distortion from images of the board (10–20, tilted differently):
    /// writes a JSON with the frame layout's intrinsics.json keys, the distortion and the fit.
    Camera {
        #[arg(required = true)]
        images: Vec<PathBuf>,
        #[command(flatten)]
        board: BoardArgs,
        /// The JSON to write (never over an existing file).
        #[arg(long)]
        out: PathBuf,
    },
    /// Eye-to-hand: the camera's pose in the robot base frame from the pairs `calibrate
    /// collect` wrote (board on the flange); writes the TOML fragment
    /// `[trajectory.camera_to_base]` an experiment takes with `include = ["FILE"]`.
    HandEye {
        pairs: PathBuf,
        #[command(flatten)]
        board: BoardArgs,
        /// A `calibrate camera` file (default: each pair's own intrinsics.json, no distortion).
        #[arg(long)]
        camera: Option<PathBuf>,
        /// The fragment to write (never over an existing file).
        #[arg(long)]
        out: PathBuf,
    },
    /// Drive the experiment's arm (mycobot) through the poses of a file, each checked by the
    /// experiment's [safety] before the first motion, reading the flange's pose back and
    /// taking a view with the experiment's world at each: one pair per pose.
    Collect {
        experiment: PathBuf,
        /// `[[pose]] coords = [x, y, z, rx, ry, rz]`: the arm's coordinates (mm, degrees).
        #[arg(long)]
        poses: PathBuf,
        /// The pairs folder to write (new or empty).
        #[arg(long)]
        out: PathBuf,
        /// Wait after a pose is reached before the view, seconds.
        #[arg(long, default_value_t = 0.5)]
        settle_s: f64,
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
}

/// Replaces this process with [`EXECUTABLE`] beside it, given this command's arguments (those
/// after `calibrate`); returns only when it cannot.
pub fn run_beside() -> Failure {
    use std::os::unix::process::CommandExt;
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return Failure::runtime(format!("cannot tell where hairloop is: {e}")),
    };
    let beside = exe.with_file_name(EXECUTABLE);
    if !beside.is_file() {
        return Failure::runtime(format!(
            "{} is missing: `hairloop calibrate` runs it, and it links OpenCV: {}",
            beside.display(),
            crate::dynamic::OPENCV_FEATURE_HINT
        ));
    }
    let args: Vec<_> = std::env::args_os().skip(2).collect();
    let e = std::process::Command::new(&beside).args(args).exec();
    Failure::runtime(format!("cannot run {}: {e}", beside.display()))
}
