//! Renderers are created and dropped one at a time, process-wide. wgpu's GL backend shares one
//! EGL display per process between its instances (with its own reference count) and Mesa's
//! drivers keep global state too; an evaluation's workers each own a renderer and, stopped by
//! one signal, drop them in the same instant. That was seen to corrupt the heap at exit
//! (`double free or corruption`, about one run in 30 of an interrupted two-worker `eval`), so
//! creation and teardown are serialised (rendering itself still runs in parallel).
//!
//! [`Begin`] is the renderer's first field and [`End`] its last: fields drop in declaration
//! order, so the lock taken by `Begin`'s drop is held while the GPU objects between them drop,
//! and released by `End`'s.

use std::cell::RefCell;
use std::sync::{Mutex, MutexGuard};

static LIFECYCLE: Mutex<()> = Mutex::new(());

thread_local! {
    static HELD: RefCell<Option<MutexGuard<'static, ()>>> = const { RefCell::new(None) };
}

/// Holds the lock for the creation of a renderer (its scope).
pub(super) fn creating() -> MutexGuard<'static, ()> {
    LIFECYCLE.lock().unwrap_or_else(|e| e.into_inner())
}

/// The first field of a renderer: its drop takes the lock.
#[derive(Debug, Default)]
pub(super) struct Begin;

impl Drop for Begin {
    fn drop(&mut self) {
        let g = LIFECYCLE.lock().unwrap_or_else(|e| e.into_inner());
        HELD.with(|h| *h.borrow_mut() = Some(g));
    }
}

/// The last field of a renderer: its drop releases the lock.
#[derive(Debug, Default)]
pub(super) struct End;

impl Drop for End {
    fn drop(&mut self) {
        HELD.with(|h| h.borrow_mut().take());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lock_is_held_between_begin_and_end_and_released_after() {
        // fields drop in order: Begin takes the lock, the middle field drops under it, End
        // releases it
        struct Probe(Begin, Vec<u8>, End);
        let p = Probe(Begin, vec![1], End);
        assert_eq!(p.1, [1]);
        drop(p);
        // released: it can be taken again
        assert!(LIFECYCLE.try_lock().is_ok());
        let b = Begin;
        drop(b);
        assert!(LIFECYCLE.try_lock().is_err(), "held after Begin's drop");
        drop(End);
        assert!(LIFECYCLE.try_lock().is_ok());
    }
}
