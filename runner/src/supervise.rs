//! What stands between a checked stroke and a moving arm besides the safety rules: the
//! session's caps (`[safety] max_strokes`, `max_motion_s`) and, with `--confirm`, an operator
//! who sees each iteration's planned strokes and answers y (execute), n (skip) or q (stop)
//! before anything moves.

use hairloop_api::Trajectory;
use hairloop_trajectory::{Refusal, SafetyConfig};
use std::fmt;
use std::io::Write;
use std::os::fd::{AsFd, AsRawFd};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

/// What the operator decided about an iteration's strokes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decision {
    Execute,
    Skip,
    Stop,
}

/// An iteration's plan as the operator is shown it.
pub struct Review<'a> {
    pub method: &'a str,
    pub trial: u32,
    pub iteration: u32,
    /// The planned strokes drawn on the current image, written before asking.
    pub overlay: Option<&'a Path>,
    /// Each planned stroke: its checked trajectory, or why it is refused.
    pub strokes: &'a [Result<Trajectory, Refusal>],
    /// What the session has moved so far, and its caps.
    pub session: String,
}

impl Review<'_> {
    /// One line per stroke: the flange's span in the base frame, its path and time, or the
    /// refusal; then the overlay's path and the session's totals.
    pub fn summary(&self) -> String {
        let mut out = format!(
            "method `{}`, trial {}, iteration {}: {} stroke(s) planned\n",
            self.method,
            self.trial,
            self.iteration,
            self.strokes.len()
        );
        for (k, s) in self.strokes.iter().enumerate() {
            match s {
                Ok(t) => {
                    let mm = |axis: usize| {
                        let v = t
                            .waypoints
                            .iter()
                            .map(|w| w.base.translation.vector[axis] * 1e3);
                        let (lo, hi) = v.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                            (a.min(x), b.max(x))
                        });
                        format!("{lo:.0}..{hi:.0}")
                    };
                    out.push_str(&format!(
                        "  stroke {k}: {} poses, flange x {} y {} z {} mm (base frame), \
                         {:.0} mm of path at {:.0} mm/s = {:.1} s\n",
                        t.waypoints.len(),
                        mm(0),
                        mm(1),
                        mm(2),
                        t.flange_path_m() * 1e3,
                        t.speed * 1e3,
                        t.motion_s()
                    ));
                }
                Err(r) => out.push_str(&format!("  stroke {k}: refused, will not move: {r}\n")),
            }
        }
        if let Some(p) = self.overlay {
            out.push_str(&format!("  overlay: {}\n", p.display()));
        }
        out.push_str(&format!("  session: {}\n", self.session));
        out
    }

    /// Whether any stroke would move the arm.
    pub fn moves(&self) -> bool {
        self.strokes.iter().any(|s| s.is_ok())
    }
}

/// Who is asked before an iteration's strokes move the arm.
pub trait Supervisor: Send + Sync + fmt::Debug {
    /// The decision, or why none could be had (the run then stops as if told to).
    fn review(&self, review: &Review<'_>) -> Result<Decision, String>;
}

/// Asks on the terminal the run was started from: stdin for the answer, stderr for the plan.
/// Anything but y, n or q asks again; the end of input, or an interrupt, is a stop — never a
/// yes.
pub struct Terminal {
    cancel: Arc<AtomicBool>,
    lock: Mutex<()>,
}

impl fmt::Debug for Terminal {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("Terminal")
    }
}

impl Terminal {
    /// Refuses when stdin or stderr is not a terminal: nobody could answer, and silence must
    /// not be taken for yes.
    pub fn open(cancel: Arc<AtomicBool>) -> Result<Terminal, String> {
        use std::io::IsTerminal;
        for (name, is) in [
            ("stdin", std::io::stdin().is_terminal()),
            ("stderr", std::io::stderr().is_terminal()),
        ] {
            if !is {
                return Err(format!(
                    "--confirm asks before every motion, but {name} is not a terminal: run it \
                     from one (refusing to start rather than assume yes)"
                ));
            }
        }
        Ok(Terminal {
            cancel,
            lock: Mutex::new(()),
        })
    }

    /// A line from stdin, waiting while the run is not interrupted; `None` at the end of
    /// input or on an interrupt.
    fn read_line(&self) -> Option<String> {
        use nix::poll::{poll, PollFd, PollFlags, PollTimeout};
        let stdin = std::io::stdin();
        loop {
            if self.cancel.load(Ordering::Relaxed) {
                return None;
            }
            let mut fds = [PollFd::new(stdin.as_fd(), PollFlags::POLLIN)];
            match poll(&mut fds, PollTimeout::from(200u16)) {
                Ok(0) => continue,
                Ok(_) => break,
                Err(nix::errno::Errno::EINTR) => continue,
                Err(_) => return None,
            }
        }
        // one read of the terminal, not a buffered reader: in canonical mode it returns one
        // line and leaves any typed after it in the terminal's queue, which the next prompt
        // discards (a buffered reader would keep a second `y` for the next iteration)
        let mut buf = [0u8; 1024];
        match nix::unistd::read(stdin.as_raw_fd(), &mut buf) {
            Ok(0) | Err(_) => None,
            Ok(n) => Some(String::from_utf8_lossy(&buf[..n]).into_owned()),
        }
    }

    /// Discards what was typed before the prompt: an answer must be to the strokes shown.
    fn discard_typed_ahead(&self) {
        let _ = nix::sys::termios::tcflush(std::io::stdin(), nix::sys::termios::FlushArg::TCIFLUSH);
    }
}

impl Supervisor for Terminal {
    fn review(&self, review: &Review<'_>) -> Result<Decision, String> {
        let _one_at_a_time = self.lock.lock().map_err(|_| "the terminal is unusable")?;
        let mut err = std::io::stderr().lock();
        let say = |err: &mut std::io::StderrLock<'_>, text: &str| {
            err.write_all(text.as_bytes())
                .and_then(|_| err.flush())
                .map_err(|e| format!("cannot write to the terminal: {e}"))
        };
        say(&mut err, &review.summary())?;
        if !review.moves() {
            say(&mut err, "  nothing to move: going on\n")?;
            return Ok(Decision::Execute);
        }
        loop {
            self.discard_typed_ahead();
            say(
                &mut err,
                "execute these strokes? [y]es / [n]o, skip them / [q]uit, stop the arm: ",
            )?;
            let Some(line) = self.read_line() else {
                say(&mut err, "\nno answer: stopping\n")?;
                return Ok(Decision::Stop);
            };
            match line.trim().to_ascii_lowercase().as_str() {
                "y" | "yes" => return Ok(Decision::Execute),
                "n" | "no" => return Ok(Decision::Skip),
                "q" | "quit" => return Ok(Decision::Stop),
                other => say(&mut err, &format!("`{other}`: answer y, n or q\n"))?,
            }
        }
    }
}

/// The caps of one session (a `hairloop run`, or one resume of it), shared by its trials,
/// and who is asked before each iteration moves.
#[derive(Debug)]
pub struct Session {
    max_strokes: usize,
    max_motion_s: f64,
    used: Mutex<Used>,
    supervisor: Option<Arc<dyn Supervisor>>,
    stopped: Mutex<Option<String>>,
}

#[derive(Debug, Default)]
struct Used {
    strokes: usize,
    motion_s: f64,
}

impl Session {
    pub fn new(safety: &SafetyConfig, supervisor: Option<Arc<dyn Supervisor>>) -> Session {
        Session {
            max_strokes: safety.max_strokes,
            max_motion_s: safety.max_motion_s,
            used: Mutex::new(Used::default()),
            supervisor,
            stopped: Mutex::new(None),
        }
    }

    pub fn supervised(&self) -> bool {
        self.supervisor.is_some()
    }

    /// The operator's decision (execute, when nobody is asked).
    pub fn review(&self, review: &Review<'_>) -> Result<Decision, String> {
        match &self.supervisor {
            Some(s) => s.review(review),
            None => Ok(Decision::Execute),
        }
    }

    /// What has moved and the caps, for the operator.
    pub fn totals(&self) -> String {
        let used = self.used.lock().map(|u| (u.strokes, u.motion_s));
        let (strokes, motion) = used.unwrap_or((0, 0.0));
        let cap = |v: String, on: bool| if on { v } else { "no cap".to_string() };
        format!(
            "{strokes} stroke(s) and {motion:.1} s of motion so far (max_strokes: {}, \
             max_motion_s: {})",
            cap(self.max_strokes.to_string(), self.max_strokes > 0),
            cap(format!("{}", self.max_motion_s), self.max_motion_s > 0.0)
        )
    }

    /// Takes an iteration's strokes out of the caps before the first of them moves, or says
    /// which cap they would pass (then none of them moves).
    pub fn admit(&self, strokes: &[&Trajectory]) -> Result<(), String> {
        let mut used = self.used.lock().map_err(|_| "the session is unusable")?;
        let n = strokes.len();
        let motion: f64 = strokes.iter().map(|t| t.motion_s()).sum();
        if self.max_strokes > 0 && used.strokes + n > self.max_strokes {
            return Err(format!(
                "[safety] max_strokes = {}: {} stroke(s) moved the arm this session and the \
                 next iteration has {n}",
                self.max_strokes, used.strokes
            ));
        }
        if self.max_motion_s > 0.0 && used.motion_s + motion > self.max_motion_s {
            return Err(format!(
                "[safety] max_motion_s = {}: {:.1} s of motion this session and the next \
                 iteration's strokes take {motion:.1} s",
                self.max_motion_s, used.motion_s
            ));
        }
        used.strokes += n;
        used.motion_s += motion;
        Ok(())
    }

    /// Records why the session stops (the first reason stays).
    pub fn stop(&self, reason: String) {
        if let Ok(mut s) = self.stopped.lock() {
            s.get_or_insert(reason);
        }
    }

    pub fn stopped(&self) -> Option<String> {
        self.stopped.lock().ok().and_then(|s| s.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hairloop_api::{Phase, Pose, Waypoint};

    /// A straight flange path of `mm` millimetres at 10 mm/s.
    fn stroke(mm: f64) -> Trajectory {
        let at = |x: f64| Waypoint {
            camera: Pose::identity(),
            base: Pose::translation(x / 1e3, 0.0, 0.0),
            phase: Phase::Contact,
        };
        Trajectory {
            waypoints: vec![at(0.0), at(mm / 2.0), at(mm)],
            speed: 0.01,
            stroke: 0,
        }
    }

    #[test]
    fn the_caps_admit_whole_iterations_until_the_next_would_pass_one() {
        let safety = SafetyConfig {
            max_strokes: 3,
            max_motion_s: 100.0,
            ..SafetyConfig::default()
        };
        let session = Session::new(&safety, None);
        let (a, b) = (stroke(100.0), stroke(200.0)); // 10 s, 20 s
        session.admit(&[&a, &b]).unwrap();
        let e = session.admit(&[&a, &b]).unwrap_err();
        assert!(e.contains("max_strokes = 3") && e.contains("has 2"), "{e}");
        session.admit(&[&a]).unwrap(); // 3 strokes, 40 s
        let safety = SafetyConfig {
            max_motion_s: 25.0,
            ..SafetyConfig::default()
        };
        let session = Session::new(&safety, None);
        session.admit(&[&b]).unwrap();
        let e = session.admit(&[&a]).unwrap_err();
        assert!(
            e.contains("max_motion_s = 25") && e.contains("20.0 s"),
            "{e}"
        );
        assert!(session.totals().starts_with("1 stroke(s) and 20.0 s"));
        // no caps: anything goes
        let free = Session::new(&SafetyConfig::default(), None);
        for _ in 0..100 {
            free.admit(&[&b, &b]).unwrap();
        }
    }

    #[test]
    fn a_review_names_every_stroke_and_the_session() {
        let t = stroke(50.0);
        let strokes = [Ok(t)];
        let r = Review {
            method: "m",
            trial: 1,
            iteration: 2,
            overlay: Some(Path::new("plan.png")),
            strokes: &strokes,
            session: "0 stroke(s)".into(),
        };
        let s = r.summary();
        assert!(s.contains("trial 1, iteration 2: 1 stroke(s)"), "{s}");
        assert!(
            s.contains("3 poses, flange x 0..50 y 0..0 z 0..0 mm"),
            "{s}"
        );
        assert!(s.contains("50 mm of path at 10 mm/s = 5.0 s"), "{s}");
        assert!(s.contains("overlay: plan.png") && s.contains("session: 0 stroke(s)"));
        assert!(r.moves());
    }
}
