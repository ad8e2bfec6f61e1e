//! Every catchable way of being told to end — SIGINT (Ctrl-C), SIGTERM (`kill`, a scheduler),
//! SIGHUP (a closed terminal), SIGQUIT, and the signals whose default action would end the
//! process without a word (SIGUSR1/2, which schedulers send as a warning, SIGALRM, SIGVTALRM,
//! SIGXCPU at a CPU-time limit, SIGPWR from a UPS) — stops a run the same way: the cancel flag
//! is set, the stages stop, the arm is sent STOP and the journal keeps every finished iteration.
//!
//! A terminal that closes can send SIGHUP twice, so a second signal does not cut the stop
//! short; the third quits at once — but only once every trial holding an arm
//! ([`ArmInUse`]) has stopped it, or after [`STOP_WAIT`] at most.
//!
//! The signals are taken by one thread with `sigwait`, not by a handler: [`install`] blocks
//! them before the run starts any thread, so every later thread inherits the block and the
//! signal thread is the only one that sees them. It can then do ordinary work — set the flag,
//! wait for the arms — which a handler, interrupting whichever thread the kernel chose, cannot
//! (an earlier handler that waited ran on several threads at once, and three signals back to
//! back quit with the arm moving).

use nix::sys::signal::{SigSet, Signal};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

/// The signals that stop a run.
const STOPPING: [Signal; 10] = [
    Signal::SIGINT,
    Signal::SIGTERM,
    Signal::SIGHUP,
    Signal::SIGQUIT,
    Signal::SIGUSR1,
    Signal::SIGUSR2,
    Signal::SIGALRM,
    Signal::SIGVTALRM,
    Signal::SIGXCPU,
    Signal::SIGPWR,
];

/// How many signals make the process quit without the orderly stop.
const QUIT_AT: usize = 3;

/// The longest the quitting signal waits for the trials holding an arm to stop it: a motion
/// under way sees the cancel flag within its polling interval, a serial reply within its
/// timeout, and STOP follows.
pub const STOP_WAIT: Duration = Duration::from_secs(3);

/// Trials whose arm may be moving (each holds an [`ArmInUse`]).
static ARMS_IN_USE: AtomicUsize = AtomicUsize::new(0);

/// The signal thread, for [`forward`] (`pthread_t` is an `unsigned long` on Linux); 0 before
/// it runs.
static SIGNAL_THREAD: AtomicUsize = AtomicUsize::new(0);

/// Held by a trial from the moment its arm is built until the trial is done (its arm stopped,
/// on an error or a cancel): the quitting signal waits for none to be held.
pub struct ArmInUse(());

impl ArmInUse {
    pub fn start() -> ArmInUse {
        ARMS_IN_USE.fetch_add(1, Ordering::SeqCst);
        ArmInUse(())
    }
}

impl Drop for ArmInUse {
    fn drop(&mut self) {
        ARMS_IN_USE.fetch_sub(1, Ordering::SeqCst);
    }
}

/// A handler only for threads that were started before [`install`] and so do not block the
/// signals: it hands the signal on to the signal thread (`pthread_kill` is async-signal-safe).
extern "C" fn forward(signal: nix::libc::c_int) {
    let thread = SIGNAL_THREAD.load(Ordering::SeqCst);
    if thread != 0 {
        // SAFETY: the id is the signal thread's, which runs as long as the process
        unsafe { nix::libc::pthread_kill(thread as nix::libc::pthread_t, signal) };
    }
}

/// Blocks the stopping signals in this thread (and so in every thread it starts after), starts
/// the thread that takes them, and returns the flag it sets. Call it before the run starts any
/// thread. A second call returns the same flag.
pub fn install() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let set: SigSet = STOPPING.into_iter().collect();
        // if blocking fails the signals keep their default action: they end the process
        let _ = set.thread_block();
        let flag = Arc::new(AtomicBool::new(false));
        let cancel = flag.clone();
        let (started, thread_id) = std::sync::mpsc::channel();
        let spawned = std::thread::Builder::new()
            .name("signals".into())
            .spawn(move || {
                // SAFETY: pthread_self has no preconditions
                let _ = started.send(unsafe { nix::libc::pthread_self() } as usize);
                take_signals(&set, &cancel)
            });
        match spawned.ok().and_then(|_| thread_id.recv().ok()) {
            Some(id) => {
                SIGNAL_THREAD.store(id, Ordering::SeqCst);
                install_forwarding();
            }
            // nothing would take them: back to their default action, which ends the process
            None => {
                let _ = set.thread_unblock();
            }
        }
        flag
    })
    .clone()
}

fn install_forwarding() {
    use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler};
    let action = SigAction::new(
        SigHandler::Handler(forward),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for signal in STOPPING {
        // SAFETY: the handler only calls pthread_kill, which is async-signal-safe
        let _ = unsafe { sigaction(signal, &action) };
    }
}

/// The signal thread's loop: the first signal sets the flag, the third quits once the arms are
/// stopped.
fn take_signals(set: &SigSet, cancel: &AtomicBool) -> ! {
    let mut received = 0;
    loop {
        if set.wait().is_err() {
            continue;
        }
        received += 1;
        cancel.store(true, Ordering::SeqCst);
        let message = match received {
            1 => "interrupt: stopping the arm and the run after the current stage",
            2 => "interrupt: still stopping the arm (once more to quit, as soon as the arms are stopped)",
            _ => "interrupt: quitting as soon as every arm is stopped",
        };
        say(&format!("\n{message}"));
        if received >= QUIT_AT {
            let waited = wait_for_arms(STOP_WAIT);
            if !waited {
                say(&format!(
                    "interrupt: a trial holding an arm did not end within {} s: its arm may \
                     still be moving",
                    STOP_WAIT.as_secs()
                ));
            }
            // _exit, not exit: the other threads still run, and exit's destructors would race
            // them
            // SAFETY: _exit has no preconditions
            unsafe { nix::libc::_exit(130) };
        }
    }
}

/// A line on stderr, if it can still be written: a closed terminal (EIO) or a full disk must not
/// end this thread, which every later signal needs (`eprintln!` would panic).
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

/// Waits until no trial holds an arm, or `limit` passes; whether none does.
fn wait_for_arms(limit: Duration) -> bool {
    let end = Instant::now() + limit;
    while ARMS_IN_USE.load(Ordering::SeqCst) > 0 {
        if Instant::now() >= end {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    true
}
