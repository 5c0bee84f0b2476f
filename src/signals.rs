//! SIGINT, SIGTERM and SIGHUP during `panonav run` and `panonav eval`. Signals only set the
//! run's [`Stop`] flags: SIGINT (Ctrl-C), SIGTERM and SIGHUP stop now: the step in progress is
//! abandoned at its next check point and the model calls in flight are cancelled (within the
//! clients' 50 ms poll), so a Ctrl-C never waits for a slow server. A third signal exits at
//! once, whatever is running (work that does not poll the stop, such as a grid being built,
//! cannot hold the process); the log then reads up to its last complete chunk. The main thread then finishes the logs, prints what it
//! has and exits with 128 + the number of the last signal (130, 143, 129).
//!
//! On Unix the three signals are blocked in every thread and taken by one thread with
//! `sigwait`, so nothing runs in signal-handler context. Until [`Signals::protect`] (called
//! just before a log or a results file is opened) a stop-now exits at once: nothing is lost
//! while the scene is still loading, and nothing can be left half-written after it.

use panonav_agent::Stop;
use std::sync::atomic::{AtomicI32, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

/// The installed handling; see the module doc.
#[derive(Clone)]
pub struct Signals {
    shared: Arc<Shared>,
}

struct Shared {
    stop: Stop,
    /// Signals received so far.
    received: AtomicU32,
    /// Whether a stop-now may still exit the process at once (no log open yet).
    exit_allowed: Mutex<bool>,
    /// What the first Ctrl-C does, for the user.
    first_note: &'static str,
}

impl Signals {
    /// The exit code of the last signal received (128 + its number), if any.
    pub fn exit_code(&self) -> Option<i32> {
        last_exit_code()
    }

    /// From now on no signal exits the process: the main thread finishes the logs and exits
    /// (until a third signal, which exits at once).
    pub fn protect(&self) {
        *self
            .shared
            .exit_allowed
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = false;
    }
}

/// 128 + the last signal's number; 0 before any. Process-wide, so that `main` can give an
/// error that follows a signal the signal's exit code rather than "bad input".
static LAST_CODE: AtomicI32 = AtomicI32::new(0);

/// The exit code of the last signal received, if any (see [`Signals::exit_code`]).
pub fn last_exit_code() -> Option<i32> {
    match LAST_CODE.load(Ordering::SeqCst) {
        0 => None,
        c => Some(c),
    }
}

impl Shared {
    /// What a signal does (on the signal thread, not in a handler).
    fn on_signal(&self, number: i32, name: &str) {
        LAST_CODE.store(128 + number, Ordering::SeqCst);
        let interrupt = number == SIGINT;
        let again = self.stop.request();
        self.stop.abort();
        if self.received.fetch_add(1, Ordering::SeqCst) + 1 >= ESCAPE_AFTER {
            // the user insists: work that does not poll the stop (a grid being built, a disk
            // that hangs) must not hold the process; the log then reads up to its last chunk
            eprintln!("\n{name} again: exiting at once without finishing the log");
            std::process::exit(128 + number);
        }
        let what = match (interrupt, again) {
            (true, false) => "Ctrl-C".to_string(),
            (true, true) => "Ctrl-C again".to_string(),
            _ => name.to_string(),
        };
        let exit_allowed = self.exit_allowed.lock().unwrap_or_else(|e| e.into_inner());
        if *exit_allowed {
            // nothing is open yet; the lock keeps `protect` (and the log after it) waiting
            eprintln!("\n{what}: exiting");
            std::process::exit(128 + number);
        }
        eprintln!(
            "\n{what}: stopping now (the step in progress is abandoned, model calls cancelled); \
             finishing the log. {}",
            if again {
                "A third signal exits at once."
            } else {
                self.first_note
            }
        );
    }
}

const SIGINT: i32 = 2;
/// The signal that exits at once, whatever is running.
const ESCAPE_AFTER: u32 = 3;

/// Takes SIGINT, SIGTERM and SIGHUP for `stop`. Call first thing in the command, before any
/// other thread is started (they inherit the blocked signals). `first_note` is printed with
/// the first signal's message.
pub fn install(stop: Stop, first_note: &'static str) -> Signals {
    let shared = Arc::new(Shared {
        stop,
        received: AtomicU32::new(0),
        exit_allowed: Mutex::new(true),
        first_note,
    });
    platform::start(shared.clone());
    Signals { shared }
}

#[cfg(unix)]
mod platform {
    use super::Shared;
    use nix::sys::signal::{SigSet, Signal};
    use std::sync::Arc;

    pub(super) fn start(shared: Arc<Shared>) {
        let mut set = SigSet::empty();
        for s in [Signal::SIGINT, Signal::SIGTERM, Signal::SIGHUP] {
            set.add(s);
        }
        if let Err(e) = set.thread_block() {
            eprintln!("warning: cannot take over the signals ({e}); Ctrl-C will not close the log");
            return;
        }
        let spawned = std::thread::Builder::new()
            .name("panonav-signals".into())
            .spawn(move || {
                while let Ok(sig) = set.wait() {
                    shared.on_signal(sig as i32, sig.as_str());
                }
            });
        if let Err(e) = spawned {
            // back to the default actions rather than signals nobody takes
            let _ = set.thread_unblock();
            eprintln!(
                "warning: cannot start the signal thread ({e}); Ctrl-C will not close the log"
            );
        }
    }
}

#[cfg(not(unix))]
mod platform {
    use super::{Shared, SIGINT};
    use std::sync::Arc;

    pub(super) fn start(shared: Arc<Shared>) {
        // Ctrl-C (and Ctrl-Break) only; the handler runs on ctrlc's own thread
        if let Err(e) = ctrlc::set_handler(move || shared.on_signal(SIGINT, "SIGINT")) {
            eprintln!("warning: cannot handle Ctrl-C ({e}); it will not close the log");
        }
    }
}
