//! Ctrl-C and SIGTERM: an interrupted run leaves no output and exits 130, whatever the
//! work in progress made of the interrupt. The handler removes the temporary output
//! folders while workers may still be writing into them (a plot, a CSV), so the run
//! itself may fail on the missing folder; such a failure is the interrupt, not an error.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set first thing when an interrupt arrives, before any folder is removed: an error
/// caused by the removal always finds it set.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);
/// Set by the one thread that reports the interrupt and ends the process.
static EXITING: AtomicBool = AtomicBool::new(false);

/// Install the handler: on SIGINT or SIGTERM, [`exit`].
pub fn install() {
    if let Err(e) = ctrlc::set_handler(|| {
        INTERRUPTED.store(true, Ordering::SeqCst);
        exit();
    }) {
        warn!("warning: cannot handle interrupts: {e}");
    }
}

/// Whether an interrupt has arrived.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Remove the uncommitted output folders, say so once, and exit 130. Called by the
/// handler and by a run that failed after the interrupt; only the first caller goes on,
/// the other waits for the process to end.
pub fn exit() -> ! {
    if EXITING.swap(true, Ordering::SeqCst) {
        loop {
            std::thread::park();
        }
    }
    crate::outdir::remove_active();
    warn!("interrupted: no output written");
    std::process::exit(130);
}

/// A place where the test suite can deliver an interrupt at a chosen point of a run:
/// with `HILLFIT_TEST_INTERRUPT` set to `point`, the run behaves as if Ctrl-C arrived
/// here (the flag is set and the temporary folders removed), and goes on as the real
/// handler would let it, into whatever failure the missing folder causes.
pub fn test_point(point: &str) {
    if std::env::var_os("HILLFIT_TEST_INTERRUPT").is_some_and(|v| v == point) {
        INTERRUPTED.store(true, Ordering::SeqCst);
        crate::outdir::remove_active();
    }
}
