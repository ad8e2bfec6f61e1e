//! `hairloop calibrate`'s own executable (`hairloop calibrate ...` runs it in its place, with
//! the arguments after `calibrate`): the calibration mathematics links OpenCV, which
//! `hairloop` does not load. `ops.rs` holds the operations on files, the arm and the world.

mod ops;

use clap::Parser;
use hairloop::calibrate::{BoardArgs, CalibrateCommand};
use hairloop::config::{self, Override};
use hairloop::registry::Registry;
use hairloop::Failure;
use std::io::Write;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hairloop calibrate",
    version,
    about = "Calibrate the camera and the camera–robot transform from chessboard views"
)]
struct Cli {
    #[command(subcommand)]
    command: CalibrateCommand,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    Failure::exit(run(cli.command, &Registry::builtin()))
}

/// The board the arguments describe.
fn target(args: &BoardArgs) -> Result<hairloop_calibrate::Target, Failure> {
    use hairloop_calibrate::{Board, Charuco, Target};
    match (&args.board, &args.charuco) {
        // clap's `requires = "charuco"` is not enforced while --board (which conflicts
        // with it) is given
        (Some(_), _) if args.marker_mm.is_some() || args.dictionary.is_some() => Err(
            "--marker-mm and --dictionary describe a ChArUco board (--charuco), not a \
                 chessboard"
                .into(),
        ),
        (Some(size), _) => Board::parse(size, args.square_mm).map(Target::Chessboard),
        (_, Some(size)) => {
            let marker = args.marker_mm.ok_or_else(|| {
                Failure::usage("--charuco needs --marker-mm (the side of one marker)")
            })?;
            let dictionary = args.dictionary.as_deref().unwrap_or("4x4_50");
            Charuco::parse(size, args.square_mm, marker, dictionary).map(Target::Charuco)
        }
        (None, None) => Err("--board or --charuco is needed".into()),
    }
    .map_err(Failure::usage)
}

/// Runs a calibrate command.
pub fn run(command: CalibrateCommand, registry: &Registry) -> Result<(), Failure> {
    let mut out = std::io::stdout();
    match command {
        CalibrateCommand::Camera {
            images,
            board,
            out: file,
        } => {
            let found = ops::camera(&images, &target(&board)?, &file).map_err(Failure::runtime)?;
            for (p, why) in &found.skipped {
                eprintln!("note: {} not used: {why}", p.display());
            }
            let k = &found.calibration.model.intrinsics;
            let d = &found.calibration.model.distortion;
            let _ = writeln!(
                out,
                "{} views: fx {:.2}, fy {:.2}, cx {:.2}, cy {:.2} px; distortion k1 {:.5}, k2 {:.5},                  p1 {:.5}, p2 {:.5}\nRMS reprojection error {:.3} px\nwrote {}",
                found.used.len(),
                k.fx,
                k.fy,
                k.cx,
                k.cy,
                d[0],
                d[1],
                d[2],
                d[3],
                found.calibration.rms_px,
                file.display()
            );
            Ok(())
        }
        CalibrateCommand::HandEye {
            pairs,
            board,
            camera,
            out: file,
        } => {
            let found = ops::hand_eye(&pairs, &target(&board)?, camera.as_deref(), &file)
                .map_err(Failure::runtime)?;
            for (p, why) in &found.skipped {
                eprintln!("note: pair {p} not used: {why}");
            }
            for (i, name) in found.used.iter().enumerate() {
                let _ = writeln!(
                    out,
                    "pair {name}: residual {:.2} mm, {:.2}°",
                    found.result.residual_mm[i], found.result.residual_deg[i]
                );
            }
            let _ = writeln!(out, "{}wrote {}", found.fragment, file.display());
            Ok(())
        }
        CalibrateCommand::Collect {
            experiment,
            poses,
            out: dir,
            settle_s,
            set,
        } => {
            if !(0.0..=60.0).contains(&settle_s) {
                return Err(Failure::usage(
                    "--settle-s must be between 0 and 60 seconds",
                ));
            }
            let overrides = Override::parse_all(&set).map_err(Failure::usage)?;
            let exp = config::load(&experiment, &overrides, registry)
                .map_err(|e| Failure::usage(e.to_string()))?;
            let opts = ops::CollectOptions {
                poses,
                out: dir.clone(),
                settle: std::time::Duration::from_secs_f64(settle_s),
            };
            let cancel = hairloop::signals::install();
            let n = ops::collect(&exp, &opts, cancel, &mut |i, n, r| {
                let _ = writeln!(
                    std::io::stderr(),
                    "pose {}/{n}: flange at {:.1}, {:.1}, {:.1} mm",
                    i + 1,
                    r.xyz_m[0] * 1000.0,
                    r.xyz_m[1] * 1000.0,
                    r.xyz_m[2] * 1000.0
                );
            })
            .map_err(Failure::runtime)?;
            let _ = writeln!(out, "{n} pairs in {}", dir.display());
            Ok(())
        }
    }
}
