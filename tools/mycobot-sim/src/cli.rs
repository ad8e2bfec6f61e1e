//! The command line of `mycobot-sim-emulator` (the binary is built by the runner package:
//! `runner/src/bin/mycobot-sim-emulator.rs`).

use crate::{request, HandEye, Host, HostConfig};
use hairloop_mycobot::EmulatorConfig;
use hairloop_trajectory::Transform;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

pub const USAGE: &str = "usage:
  mycobot-sim-emulator serve --socket PATH [--link PATH] [--experiment FILE] [--set KEY=VALUE]...
                             [--seed N] [--time-scale X] [--camera-to-base X,Y,Z,ROLL,PITCH,YAW]
                             [--board COLSxROWS | --charuco SQUARESxSQUARES --marker-mm M [--dictionary D]]
                             [--square-mm S --board-in-flange X,Y,Z,ROLL,PITCH,YAW]
  mycobot-sim-emulator reset --socket PATH --seed N
  mycobot-sim-emulator capture --socket PATH --out DIR
  mycobot-sim-emulator target --socket PATH --out DIR [--seed N]
  mycobot-sim-emulator board --socket PATH --out DIR

serve: the myCobot 280 M5 serial protocol on a new pseudo-terminal (its path printed on the
first stdout line, the socket's on the second), with world `sim`'s mannequin combed by the
motions it receives; serves until killed.
  --socket PATH      where requests are taken (reset, capture, target)
  --link PATH        also a symlink to the pty here (a fixed `[arm] port` for experiment files)
  --experiment FILE  read the hand-eye chain from its [trajectory] table (default: the defaults)
  --set KEY=VALUE    an option of world `sim` (TOML value, bare words are strings), repeatable
  --seed N           the mannequin's seed until the first reset (default 0)
  --time-scale X     run motions X times faster than real time (default 1)
  --camera-to-base   override the camera's pose in the base frame (metres, degrees), e.g. to
                     see what a wrong hand-eye transform does
  --board, --square-mm, --board-in-flange
                     a chessboard (inner corners, square in mm) mounted on the flange at this
                     pose (metres, degrees): `board` requests render it as the camera sees it
  --charuco, --marker-mm, --dictionary
                     a ChArUco board (squares, marker in mm, ArUco dictionary, default 4x4_50)
                     instead of the chessboard
reset, capture, target, board: send that request to a serving emulator and wait for its answer.";

/// Runs the command line `args` (without the program name).
pub fn main(args: Vec<String>) -> ExitCode {
    match run(&args) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("mycobot-sim-emulator: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(args: &[String]) -> Result<ExitCode, String> {
    let Some((verb, rest)) = args.split_first() else {
        return Err(format!("a command is needed\n\n{USAGE}"));
    };
    // in a flag's place too (`serve --help`): help, never "--help needs a value"; a flag's
    // value may be `-h`
    let help = |a: &String| a == "-h" || a == "--help";
    let verbs = ["serve", "reset", "capture", "target", "board"];
    let known = verbs.contains(&verb.as_str());
    if help(verb) || (known && rest.iter().step_by(2).any(help)) {
        println!("{USAGE}");
        return Ok(ExitCode::SUCCESS);
    }
    if !known {
        return Err(format!("unknown command `{verb}`\n\n{USAGE}"));
    }
    let flags = Flags::parse(rest)?;
    let socket = || flags.one("--socket").map(PathBuf::from);
    match verb.as_str() {
        "serve" => serve(&flags, &socket()?),
        "reset" | "capture" | "target" | "board" => {
            let arg = match verb.as_str() {
                "reset" => flags.one("--seed")?.to_string(),
                _ => {
                    let out = PathBuf::from(flags.one("--out")?);
                    std::fs::create_dir_all(&out)
                        .map_err(|e| format!("cannot create {}: {e}", out.display()))?;
                    match (verb.as_str(), flags.get("--seed")) {
                        ("target", Some(seed)) => format!("{} {seed}", out.display()),
                        _ => out.display().to_string(),
                    }
                }
            };
            match request(
                &socket()?,
                &format!("{verb} {arg}"),
                Duration::from_secs(120),
            ) {
                Ok(reply) => {
                    println!("{reply}");
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => {
                    eprintln!("mycobot-sim-emulator: {verb}: {e}");
                    Ok(ExitCode::FAILURE)
                }
            }
        }
        other => Err(format!("unknown command `{other}`\n\n{USAGE}")),
    }
}

fn serve(flags: &Flags, socket: &Path) -> Result<ExitCode, String> {
    let mut hand_eye = match flags.get("--experiment") {
        Some(file) => HandEye::from_experiment(Path::new(file))?,
        None => HandEye::default(),
    };
    if let Some(pose) = pose_flag(flags, "--camera-to-base")? {
        hand_eye.camera_to_base = pose;
    }
    let mut world = toml::Table::new();
    for kv in flags.all("--set") {
        set(&mut world, kv)?;
    }
    let mut emulator = EmulatorConfig::default();
    if let Some(v) = flags.get("--time-scale") {
        emulator.time_scale = match v.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 => x,
            _ => return Err(format!("--time-scale: `{v}` is not a positive number")),
        };
    }
    let seed = match flags.get("--seed") {
        Some(s) => s
            .parse()
            .map_err(|_| format!("--seed: `{s}` is not a seed"))?,
        None => 0,
    };
    let number = |flag: &str| -> Result<f64, String> {
        flags
            .one(flag)?
            .parse()
            .map_err(|_| format!("{flag}: not a number"))
    };
    let target = match (flags.get("--board"), flags.get("--charuco")) {
        (Some(_), Some(_)) => return Err("give --board or --charuco, not both".into()),
        (Some(size), None) => Some(hairloop_calibrate::Target::Chessboard(
            hairloop_calibrate::Board::parse(size, number("--square-mm")?)?,
        )),
        (None, Some(size)) => Some(hairloop_calibrate::Target::Charuco(
            hairloop_calibrate::Charuco::parse(
                size,
                number("--square-mm")?,
                number("--marker-mm")?,
                flags.get("--dictionary").unwrap_or("4x4_50"),
            )?,
        )),
        (None, None) => None,
    };
    let board = match target {
        None => None,
        Some(board) => {
            let in_flange =
                pose_flag(flags, "--board-in-flange")?.ok_or("--board needs --board-in-flange")?;
            Some(crate::MountedBoard { board, in_flange })
        }
    };
    let host = Host::spawn(
        HostConfig {
            board,
            world,
            hand_eye,
            emulator,
            seed,
        },
        socket,
    )?;
    if let Some(link) = flags.get("--link") {
        let link = Path::new(link);
        let _ = std::fs::remove_file(link);
        std::os::unix::fs::symlink(host.pty(), link)
            .map_err(|e| format!("--link {}: {e}", link.display()))?;
    }
    println!("{}", host.pty().display());
    println!("{}", host.socket().display());
    let _ = std::io::stdout().flush();
    loop {
        std::thread::sleep(Duration::from_secs(1));
    }
}

/// A pose given as `X,Y,Z,ROLL,PITCH,YAW` (metres, degrees; R = Rz·Ry·Rx).
fn pose_flag(flags: &Flags, flag: &str) -> Result<Option<hairloop_api::Pose>, String> {
    let Some(v) = flags.get(flag) else {
        return Ok(None);
    };
    six_numbers(v)
        .and_then(|n| {
            Transform::from_xyz_rpy([n[0], n[1], n[2]], [n[3], n[4], n[5]])
                .to_pose()
                .map_err(|(_, m)| m)
        })
        .map(Some)
        .map_err(|m| format!("{flag} `{v}`: {m}"))
}

fn six_numbers(v: &str) -> Result<Vec<f64>, String> {
    let n: Vec<f64> = v
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| "six comma-separated numbers are needed".to_string())?;
    match n.len() == 6 && n.iter().all(|x| x.is_finite()) {
        true => Ok(n),
        false => Err("six comma-separated numbers are needed".into()),
    }
}

/// `KEY=VALUE` into `table` (dotted keys into nested tables; a value that is not TOML is a
/// string).
fn set(table: &mut toml::Table, kv: &str) -> Result<(), String> {
    let (key, value) = kv
        .split_once('=')
        .ok_or_else(|| format!("--set `{kv}`: KEY=VALUE is needed"))?;
    let value: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
        Ok(mut t) => t.remove("v").expect("parsed"),
        Err(_) => toml::Value::String(value.to_string()),
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    let mut at = table;
    for p in &parts[..parts.len() - 1] {
        let entry = at
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = entry
            .as_table_mut()
            .ok_or_else(|| format!("--set `{kv}`: `{p}` is not a table"))?;
    }
    at.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// `--flag value` pairs.
struct Flags(Vec<(String, String)>);

impl Flags {
    fn parse(args: &[String]) -> Result<Flags, String> {
        let mut out = Vec::new();
        let mut it = args.iter();
        while let Some(flag) = it.next() {
            if !flag.starts_with("--") {
                return Err(format!("unexpected argument `{flag}`\n\n{USAGE}"));
            }
            let value = it.next().ok_or_else(|| format!("{flag} needs a value"))?;
            out.push((flag.clone(), value.clone()));
        }
        Ok(Flags(out))
    }

    fn get(&self, flag: &str) -> Option<&str> {
        self.0
            .iter()
            .rev()
            .find(|(f, _)| f == flag)
            .map(|(_, v)| v.as_str())
    }

    fn one(&self, flag: &str) -> Result<&str, String> {
        self.get(flag).ok_or_else(|| format!("{flag} is needed"))
    }

    fn all<'a>(&'a self, flag: &'a str) -> impl Iterator<Item = &'a str> + 'a {
        self.0
            .iter()
            .filter(move |(f, _)| f == flag)
            .map(|(_, v)| v.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn help_is_help_after_any_command() {
        for args in [&["--help"][..], &["serve", "--help"], &["capture", "-h"]] {
            let args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
            assert_eq!(run(&args), Ok(ExitCode::SUCCESS), "{args:?}");
        }
        let words = |a: &[&str]| a.iter().map(|a| a.to_string()).collect::<Vec<_>>();
        assert_eq!(
            run(&words(&["serve", "--seed"])).unwrap_err(),
            "--seed needs a value",
            "a flag without its value is still refused"
        );
        // a value that reads `-h` is a value; an unknown command stays unknown
        let e = run(&words(&["serve", "--seed", "-h"])).unwrap_err();
        assert!(e.contains("--socket is needed"), "{e}");
        let e = run(&words(&["bogus", "--help"])).unwrap_err();
        assert!(e.starts_with("unknown command `bogus`"), "{e}");
    }

    #[test]
    fn an_experiment_with_include_is_refused_not_read_in_part() {
        let dir = tempfile::tempdir().unwrap();
        let fragment = dir.path().join("hand-eye.toml");
        std::fs::write(
            &fragment,
            "[trajectory.camera_to_base]\nxyz = [0.1, 0, 0]\nrpy = [0, 0, 0]\n",
        )
        .unwrap();
        let file = dir.path().join("e.toml");
        std::fs::write(&file, "include = [\"hand-eye.toml\"]\n").unwrap();
        let e = HandEye::from_experiment(&file).unwrap_err();
        assert!(e.contains("`include` is not followed"), "{e}");
        // the fragment's own table is read
        let own = HandEye::from_experiment(&fragment).unwrap();
        assert!((own.camera_to_base.translation.vector.x - 0.1).abs() < 1e-12);
    }
}
