//! SIGINT, SIGTERM and SIGHUP during `panonav run` and `panonav eval`. Signals only set the
//! run's [`Stop`] flags: SIGINT (Ctrl-C), SIGTERM and SIGHUP stop now: the step in progress is
//! abandoned at its next check point and the model calls in flight are cancelled (within the
//! clients' 50 ms poll), so a Ctrl-C never waits for a slow server. The main thread then finishes the logs, prints what it
//! has and exits with 128 + the number of the last signal (130, 143, 129).
//!
//! On Unix the three signals are blocked in every thread and taken by one thread with
//! `sigwait`, so nothing runs in signal-handler context. Until [`Signals::protect`] (called
//! just before a log or a results file is opened) a stop-now exits at once: nothing is lost
//! while the scene is still loading, and nothing can be left half-written after it.

use panonav_agent::Stop;
use std::sync::atomic::{AtomicI32, Ordering};
use std::sync::{Arc, Mutex};

/// The installed handling; see the module doc.
#[derive(Clone)]
pub struct Signals {
    shared: Arc<Shared>,
}

struct Shared {
    stop: Stop,
    /// 128 + the last signal's number; 0 before any.
    code: AtomicI32,
    /// Whether a stop-now may still exit the process at once (no log open yet).
    exit_allowed: Mutex<bool>,
    /// What the first Ctrl-C does, for the user.
    first_note: &'static str,
}

impl Signals {
    /// The exit code of the last signal received (128 + its number), if any.
    pub fn exit_code(&self) -> Option<i32> {
        match self.shared.code.load(Ordering::SeqCst) {
            0 => None,
            c => Some(c),
        }
    }

    /// From now on no signal exits the process: the main thread finishes the logs and exits.
    pub fn protect(&self) {
        *self
            .shared
            .exit_allowed
            .lock()
            .unwrap_or_else(|e| e.into_inner()) = false;
    }
}

impl Shared {
    /// What a signal does (on the signal thread, not in a handler).
    fn on_signal(&self, number: i32, name: &str) {
        self.code.store(128 + number, Ordering::SeqCst);
        let interrupt = number == SIGINT;
        let again = self.stop.request();
        self.stop.abort();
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
            self.first_note
        );
    }
}

const SIGINT: i32 = 2;

/// Takes SIGINT, SIGTERM and SIGHUP for `stop`. Call first thing in the command, before any
/// other thread is started (they inherit the blocked signals). `first_note` is printed on the
/// first Ctrl-C.
pub fn install(stop: Stop, first_note: &'static str) -> Signals {
    let shared = Arc::new(Shared {
        stop,
        code: AtomicI32::new(0),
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
