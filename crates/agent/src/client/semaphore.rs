//! A counting semaphore that bounds the requests one client (and all its clones) has in flight.

use std::sync::{Condvar, Mutex, MutexGuard};

/// At most `capacity` permits out at once; [`Semaphore::acquire`] blocks until one is free.
#[derive(Debug)]
pub struct Semaphore {
    capacity: usize,
    in_use: Mutex<usize>,
    freed: Condvar,
}

/// Returns its permit on drop.
#[derive(Debug)]
pub struct Permit<'a> {
    semaphore: &'a Semaphore,
}

impl Semaphore {
    /// `capacity` is raised to 1 if 0 (a semaphore of 0 would block forever).
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            in_use: Mutex::new(0),
            freed: Condvar::new(),
        }
    }

    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Permits out now.
    pub fn in_use(&self) -> usize {
        *self.lock()
    }

    pub fn acquire(&self) -> Permit<'_> {
        let mut n = self.lock();
        while *n >= self.capacity {
            n = self.freed.wait(n).unwrap_or_else(|e| e.into_inner());
        }
        *n += 1;
        Permit { semaphore: self }
    }

    fn lock(&self) -> MutexGuard<'_, usize> {
        // The counter stays consistent even if a holder panicked: recover it.
        self.in_use.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl Drop for Permit<'_> {
    fn drop(&mut self) {
        let mut n = self.semaphore.lock();
        *n -= 1;
        drop(n);
        self.semaphore.freed.notify_one();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Arc;
    use std::time::Duration;

    #[test]
    fn never_more_than_capacity_holders() {
        let s = Arc::new(Semaphore::new(3));
        let now = Arc::new(AtomicUsize::new(0));
        let peak = Arc::new(AtomicUsize::new(0));
        let threads: Vec<_> = (0..12)
            .map(|_| {
                let (s, now, peak) = (s.clone(), now.clone(), peak.clone());
                std::thread::spawn(move || {
                    let _p = s.acquire();
                    let n = now.fetch_add(1, Ordering::SeqCst) + 1;
                    peak.fetch_max(n, Ordering::SeqCst);
                    std::thread::sleep(Duration::from_millis(20));
                    now.fetch_sub(1, Ordering::SeqCst);
                })
            })
            .collect();
        for t in threads {
            t.join().unwrap();
        }
        assert_eq!(peak.load(Ordering::SeqCst), 3);
        assert_eq!(s.in_use(), 0);
    }

    #[test]
    fn zero_capacity_becomes_one() {
        let s = Semaphore::new(0);
        assert_eq!(s.capacity(), 1);
        let p = s.acquire();
        assert_eq!(s.in_use(), 1);
        drop(p);
        assert_eq!(s.in_use(), 0);
    }
}
