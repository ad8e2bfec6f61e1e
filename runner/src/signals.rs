//! Every catchable way of being told to end — SIGINT (Ctrl-C), SIGTERM (`kill`, a scheduler),
//! SIGHUP (a closed terminal), SIGQUIT — stops a run the same way: the cancel flag is set,
//! the stages stop, the arm is sent STOP and the journal keeps every finished iteration.
//!
//! A terminal that closes can send SIGHUP twice, so a second signal does not cut the stop
//! short; the third exits at once — once every trial holding an arm has stopped it (the motion
//! under way sees the cancel flag within its polling interval), or after a second at most.

use nix::sys::signal::{SigSet, Signal};
use std::sync::atomic::{AtomicBool, AtomicPtr, AtomicUsize, Ordering};
use std::sync::Arc;

/// Signals received since [`install`].
static RECEIVED: AtomicUsize = AtomicUsize::new(0);

/// The cancel flag [`install`] returned, for the handler to set (an atomic store is
/// async-signal-safe); it lives as long as the process.
static CANCEL: AtomicPtr<AtomicBool> = AtomicPtr::new(std::ptr::null_mut());

/// How many signals make the process exit at once, stopping or not.
const EXIT_AT_ONCE: usize = 3;

/// Trials whose arm may be moving ([`ArmInUse`]): the exit of the third signal waits for them to
/// stop it (the motion under way sees the cancel flag within its polling interval, and the
/// trial sends STOP on its way out).
static MOVING: AtomicUsize = AtomicUsize::new(0);

/// The signals that stop a run.
const STOPPING: [Signal; 4] = [
    Signal::SIGINT,
    Signal::SIGTERM,
    Signal::SIGHUP,
    Signal::SIGQUIT,
];

/// Held by a trial from the moment its arm is built until it is stopped or done. The thread
/// holding it does not take the stopping signals (the thread [`install`] starts does), so that
/// the third signal's wait never runs on the thread that has to stop the arm.
pub struct ArmInUse {
    mask: Option<SigSet>,
}

impl ArmInUse {
    pub fn start() -> ArmInUse {
        use nix::sys::signal::{pthread_sigmask, SigmaskHow};
        MOVING.fetch_add(1, Ordering::SeqCst);
        let set: SigSet = STOPPING.into_iter().collect();
        let mut old = SigSet::empty();
        let mask = pthread_sigmask(SigmaskHow::SIG_BLOCK, Some(&set), Some(&mut old))
            .ok()
            .map(|_| old);
        ArmInUse { mask }
    }
}

impl Drop for ArmInUse {
    fn drop(&mut self) {
        use nix::sys::signal::{pthread_sigmask, SigmaskHow};
        if let Some(old) = &self.mask {
            let _ = pthread_sigmask(SigmaskHow::SIG_SETMASK, Some(old), None);
        }
        MOVING.fetch_sub(1, Ordering::SeqCst);
    }
}

extern "C" fn on_signal(_: nix::libc::c_int) {
    // only async-signal-safe work here: atomics, write(2), nanosleep(2), _exit(2)
    let n = RECEIVED.fetch_add(1, Ordering::SeqCst) + 1;
    let cancel = CANCEL.load(Ordering::SeqCst);
    if !cancel.is_null() {
        // SAFETY: `install` leaked the flag's Arc, so it outlives every handler
        unsafe { (*cancel).store(true, Ordering::SeqCst) };
    }
    let message: &[u8] = match n {
        1 => b"\ninterrupt: stopping the arm and the run after the current stage\n",
        2 => b"\ninterrupt: still stopping the arm (once more to quit at once)\n",
        _ => b"\ninterrupt: quitting once the arm has stopped (within a second)\n",
    };
    unsafe {
        nix::libc::write(2, message.as_ptr().cast(), message.len());
        if n >= EXIT_AT_ONCE {
            let pause = nix::libc::timespec {
                tv_sec: 0,
                tv_nsec: 10_000_000,
            };
            // 100 × 10 ms at most
            for _ in 0..100 {
                if MOVING.load(Ordering::SeqCst) == 0 {
                    break;
                }
                nix::libc::nanosleep(&pause, std::ptr::null_mut());
            }
            nix::libc::_exit(130);
        }
    }
}

/// Installs the handlers and returns the flag they set.
pub fn install() -> Arc<AtomicBool> {
    use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler};
    let flag = Arc::new(AtomicBool::new(false));
    // leaked: a handler may be reading the pointer (an earlier call's flag is leaked too)
    CANCEL.store(Arc::into_raw(flag.clone()).cast_mut(), Ordering::SeqCst);
    let action = SigAction::new(
        SigHandler::Handler(on_signal),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for signal in STOPPING {
        // SAFETY: the handler only does async-signal-safe work (see `on_signal`)
        let _ = unsafe { sigaction(signal, &action) };
    }
    // a thread that always takes the signals, whichever others hold an `ArmInUse`
    let _ = std::thread::Builder::new()
        .name("signals".into())
        .spawn(|| loop {
            std::thread::park();
        });
    flag
}
