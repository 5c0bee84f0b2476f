//! Asking a run to stop. [`Stop`] holds two requests: finish the current step, then stop (what
//! an embedding program or a plain `AtomicBool` asks), or stop now (what the CLI's Ctrl-C,
//! SIGTERM and SIGHUP ask): abandon the step at its next check point. [`Cancel`] is the "now" half, shared with the model
//! clients so that an HTTP call and its backoff waits end within [`Cancel::POLL`] of it.
//! The episode loop and the evaluation read either through [`StopSignal`], which a plain
//! `AtomicBool` (stop after the step) also implements.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A shared "stop now" flag; clones see the same flag.
#[derive(Debug, Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// How often blocking waits look at the flag.
    pub const POLL: Duration = Duration::from_millis(50);

    pub fn new() -> Self {
        Self::default()
    }

    pub fn cancel(&self) {
        self.0.store(true, Ordering::SeqCst);
    }

    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::SeqCst)
    }

    /// Sleeps `d`, waking every [`Self::POLL`] to look at the flag. False when it was cut
    /// short by a cancellation (or the flag was already set).
    pub fn sleep(&self, d: Duration) -> bool {
        let end = Instant::now() + d;
        loop {
            if self.is_cancelled() {
                return false;
            }
            let now = Instant::now();
            if now >= end {
                return true;
            }
            std::thread::sleep((end - now).min(Self::POLL));
        }
    }
}

/// What the episode loop and the evaluation poll at their check points.
pub trait StopSignal: Sync {
    /// A stop was asked for: end the episode when the current step is done (or sooner).
    fn stop_requested(&self) -> bool;
    /// Stop at once: abandon the current step at the next check point.
    fn stop_now(&self) -> bool {
        false
    }
}

/// A plain flag: stop after the current step.
impl StopSignal for AtomicBool {
    fn stop_requested(&self) -> bool {
        self.load(Ordering::SeqCst)
    }
}

impl<T: StopSignal + Send + ?Sized> StopSignal for Arc<T> {
    fn stop_requested(&self) -> bool {
        (**self).stop_requested()
    }
    fn stop_now(&self) -> bool {
        (**self).stop_now()
    }
}

/// Both requests: after this step, and now (with the [`Cancel`] the model clients share).
#[derive(Debug, Clone, Default)]
pub struct Stop {
    after_step: Arc<AtomicBool>,
    now: Cancel,
}

impl Stop {
    pub fn new() -> Self {
        Self::default()
    }

    /// Finish the current step, then stop. Returns whether a stop had already been asked for.
    pub fn request(&self) -> bool {
        self.after_step.swap(true, Ordering::SeqCst) || self.now.is_cancelled()
    }

    /// Stop now: cancels the model calls in flight and their retries.
    pub fn abort(&self) {
        self.after_step.store(true, Ordering::SeqCst);
        self.now.cancel();
    }

    /// The "now" flag, for the model clients ([`crate::setup::Backends::from_config_cancellable`]).
    pub fn cancel_token(&self) -> Cancel {
        self.now.clone()
    }
}

impl StopSignal for Stop {
    fn stop_requested(&self) -> bool {
        self.after_step.load(Ordering::SeqCst) || self.now.is_cancelled()
    }
    fn stop_now(&self) -> bool {
        self.now.is_cancelled()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn request_then_abort() {
        let s = Stop::new();
        assert!(!s.stop_requested() && !s.stop_now());
        assert!(!s.request(), "the first request");
        assert!(s.stop_requested() && !s.stop_now());
        assert!(s.request(), "a second one is seen as such");
        let c = s.cancel_token();
        assert!(!c.is_cancelled());
        s.abort();
        assert!(s.stop_now() && c.is_cancelled());
    }

    #[test]
    fn a_cancelled_sleep_ends_within_the_poll() {
        let c = Cancel::new();
        let c2 = c.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            c2.cancel();
        });
        let t0 = Instant::now();
        assert!(!c.sleep(Duration::from_secs(30)));
        assert!(t0.elapsed() < Duration::from_secs(1), "{:?}", t0.elapsed());
        t.join().unwrap();
        assert!(Cancel::new().sleep(Duration::from_millis(1)));
    }
}
