//! Every catchable way of being told to end — SIGINT (Ctrl-C), SIGTERM (`kill`, a scheduler),
//! SIGHUP (a closed terminal), SIGQUIT — stops a run the same way: the cancel flag is set,
//! the stages stop, the arm is sent STOP and the journal keeps every finished iteration.
//!
//! A terminal that closes can send SIGHUP twice, so a second signal does not cut the stop
//! short; the third exits at once.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Signals received since [`install`].
static RECEIVED: AtomicUsize = AtomicUsize::new(0);

/// How many signals make the process exit at once, stopping or not.
const EXIT_AT_ONCE: usize = 3;

extern "C" fn on_signal(_: nix::libc::c_int) {
    // only async-signal-safe work here: an atomic, write(2), _exit(2)
    let n = RECEIVED.fetch_add(1, Ordering::SeqCst) + 1;
    let message: &[u8] = match n {
        1 => b"\ninterrupt: stopping the arm and the run after the current stage\n",
        2 => b"\ninterrupt: still stopping the arm (once more to quit at once)\n",
        _ => b"\ninterrupt: quitting at once\n",
    };
    unsafe {
        nix::libc::write(2, message.as_ptr().cast(), message.len());
        if n >= EXIT_AT_ONCE {
            nix::libc::_exit(130);
        }
    }
}

/// Installs the handlers and returns the flag they set (a watcher thread carries the count
/// into it, since a handler may only touch atomics of its own).
pub fn install() -> Arc<AtomicBool> {
    use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler, SigSet, Signal};
    let action = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for signal in [
        Signal::SIGINT,
        Signal::SIGTERM,
        Signal::SIGHUP,
        Signal::SIGQUIT,
    ] {
        // SAFETY: the handler only does async-signal-safe work (see `on_signal`)
        let _ = unsafe { sigaction(signal, &action) };
    }
    let flag = Arc::new(AtomicBool::new(false));
    let set = flag.clone();
    let _ = std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || loop {
            if RECEIVED.load(Ordering::SeqCst) > 0 {
                set.store(true, Ordering::SeqCst);
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        });
    flag
}
