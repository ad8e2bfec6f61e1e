//! `mycobot-emulator`: the myCobot 280 M5 firmware side on a pseudo-terminal.
//!
//! Prints the pty path on its first stdout line and serves until killed; point an experiment's
//! `[arm] kind = "mycobot"` with `port = "<that path>"` at it.

use hairloop_mycobot::{Emulator, EmulatorConfig, Fault};
use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

const USAGE: &str = "usage: mycobot-emulator [--fault KIND[@N]]... [--time-scale X] [--delay-ms MS]
                        [--echo] [--powered-off] [--full-speed-mm-s V] [--verbose]

Serves the myCobot 280 M5 serial protocol on a new pseudo-terminal and prints its path.
  --fault KIND[@N]   inject a fault once N motion commands were received (default 0: from the
                     start); KIND is one of: drop, garbage, noise, delay, no-reply, power-off,
                     stall
  --time-scale X     run motions X times faster than real time (default 1)
  --delay-ms MS      how late a `delay` fault's reply comes (default 2000)
  --echo             echo every request back before answering, as some firmware does
  --powered-off      start with the servos off (POWER_ON turns them on)
  --full-speed-mm-s  tool speed at speed byte 100 (default 200)
  --verbose          log every request on stderr";

struct Args {
    cfg: EmulatorConfig,
    verbose: bool,
}

fn value<'a>(it: &mut impl Iterator<Item = &'a String>, flag: &str) -> Result<&'a String, String> {
    it.next().ok_or_else(|| format!("{flag} needs a value"))
}

fn number(s: &str, flag: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{flag}: `{s}` is not a positive number")),
    }
}

fn parse(args: &[String]) -> Result<Option<Args>, String> {
    let mut cfg = EmulatorConfig::default();
    let mut verbose = false;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "-h" | "--help" => return Ok(None),
            "--fault" => cfg.faults.push(value(&mut it, a)?.parse::<Fault>()?),
            "--time-scale" => cfg.time_scale = number(value(&mut it, a)?, a)?,
            "--delay-ms" => {
                cfg.delay = Duration::from_secs_f64(number(value(&mut it, a)?, a)? / 1000.0)
            }
            "--full-speed-mm-s" => cfg.full_speed_mm_s = number(value(&mut it, a)?, a)?,
            "--echo" => cfg.echo = true,
            "--powered-off" => cfg.powered = false,
            "--verbose" => verbose = true,
            other => return Err(format!("unknown argument `{other}`")),
        }
    }
    Ok(Some(Args { cfg, verbose }))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let args = match parse(&args) {
        Ok(Some(a)) => a,
        Ok(None) => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("mycobot-emulator: {e}\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    let faults: Vec<String> = args.cfg.faults.iter().map(|f| f.to_string()).collect();
    let emu = match Emulator::spawn(args.cfg) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("mycobot-emulator: cannot open a pseudo-terminal: {e}");
            return ExitCode::FAILURE;
        }
    };
    println!("{}", emu.path().display());
    let _ = std::io::stdout().flush();
    if !faults.is_empty() {
        eprintln!("mycobot-emulator: faults armed: {}", faults.join(", "));
    }
    let mut seen = 0;
    loop {
        std::thread::sleep(Duration::from_millis(50));
        if args.verbose {
            let s = emu.snapshot();
            for f in &s.received[seen..] {
                eprintln!(
                    "mycobot-emulator: {} {:02X?}",
                    hairloop_mycobot::protocol::cmd::name(f.cmd),
                    f.payload
                );
            }
            seen = s.received.len();
        }
    }
}
