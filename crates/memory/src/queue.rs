//! [`MemoryQueue`]: the bounded FIFO `Q_t = {gs_{t-n}, ..., gs_{t-1}}` of the paper.
//!
//! The queue is empty at the start of an episode (`Q_0 = {}`), entries are appended until it
//! holds `n` of them, at which point the full flag `f_t` is 1; from then on each push drops the
//! oldest entry, so the length stays `n`.

use crate::MemoryError;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::VecDeque;

/// A FIFO of at most `capacity` entries (`capacity >= 1`).
///
/// Generic over the entry type so that a robot can store richer entries than the global-summary
/// text of the paper (pose, step index, ...).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MemoryQueue<T> {
    capacity: usize,
    entries: VecDeque<T>,
}

/// Entries allocated up front at most (the paper's n is 5).
const PREALLOCATE: usize = 16;

impl<T> MemoryQueue<T> {
    /// An empty queue holding at most `capacity` entries.
    ///
    /// Fails with [`MemoryError::ZeroCapacity`] for `capacity == 0`: a queue that can never be
    /// full would silently disable the paper's memory; use `MemoryPolicy::Never` for that.
    pub fn new(capacity: usize) -> Result<Self, MemoryError> {
        if capacity == 0 {
            return Err(MemoryError::ZeroCapacity);
        }
        Ok(Self {
            capacity,
            // grows as entries arrive: a huge capacity must not allocate up front
            entries: VecDeque::with_capacity(capacity.min(PREALLOCATE)),
        })
    }

    /// Appends `entry` as the newest one. When the queue was already full, the oldest entry is
    /// dropped and returned.
    pub fn push(&mut self, entry: T) -> Option<T> {
        let dropped = if self.is_full() {
            self.entries.pop_front()
        } else {
            None
        };
        self.entries.push_back(entry);
        dropped
    }

    /// The paper's full flag `f_t`: true once the queue holds `capacity` entries.
    pub fn is_full(&self) -> bool {
        self.entries.len() >= self.capacity
    }

    /// Entries from oldest to newest.
    pub fn iter(&self) -> std::collections::vec_deque::Iter<'_, T> {
        self.entries.iter()
    }

    /// The newest entry, if any.
    pub fn newest(&self) -> Option<&T> {
        self.entries.back()
    }

    /// The newest entry, to amend it (e.g. with what happened after it was remembered).
    pub fn newest_mut(&mut self) -> Option<&mut T> {
        self.entries.back_mut()
    }

    /// The oldest entry, if any.
    pub fn oldest(&self) -> Option<&T> {
        self.entries.front()
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The maximum length `n`.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Empties the queue (start of a new episode); the capacity stays.
    pub fn clear(&mut self) {
        self.entries.clear();
    }
}

impl<'a, T> IntoIterator for &'a MemoryQueue<T> {
    type Item = &'a T;
    type IntoIter = std::collections::vec_deque::Iter<'a, T>;
    fn into_iter(self) -> Self::IntoIter {
        self.iter()
    }
}

#[derive(Serialize)]
struct ReprRef<'a, T> {
    capacity: usize,
    entries: &'a VecDeque<T>,
}

#[derive(Deserialize)]
struct Repr<T> {
    capacity: usize,
    entries: VecDeque<T>,
}

impl<T: Serialize> Serialize for MemoryQueue<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        ReprRef {
            capacity: self.capacity,
            entries: &self.entries,
        }
        .serialize(serializer)
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for MemoryQueue<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let repr = Repr::<T>::deserialize(deserializer)?;
        if repr.capacity == 0 {
            return Err(serde::de::Error::custom(MemoryError::ZeroCapacity));
        }
        if repr.entries.len() > repr.capacity {
            return Err(serde::de::Error::custom(format!(
                "memory queue holds {} entries but its capacity is {}; fix the capacity or drop the oldest entries",
                repr.entries.len(),
                repr.capacity
            )));
        }
        Ok(Self {
            capacity: repr.capacity,
            entries: repr.entries,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contents<T: Clone>(q: &MemoryQueue<T>) -> Vec<T> {
        q.iter().cloned().collect()
    }

    #[test]
    fn zero_capacity_is_an_error() {
        assert_eq!(
            MemoryQueue::<u32>::new(0).unwrap_err(),
            MemoryError::ZeroCapacity
        );
    }

    #[test]
    fn empty_at_episode_start() {
        let q = MemoryQueue::<String>::new(3).unwrap();
        assert!(q.is_empty());
        assert!(!q.is_full());
        assert_eq!(q.len(), 0);
        assert_eq!(q.capacity(), 3);
        assert_eq!(q.iter().count(), 0);
    }

    #[test]
    fn capacity_one_keeps_only_the_newest() {
        let mut q = MemoryQueue::new(1).unwrap();
        assert_eq!(q.push("a"), None);
        assert!(q.is_full());
        assert_eq!(q.push("b"), Some("a"));
        assert_eq!(contents(&q), vec!["b"]);
        assert_eq!(q.push("c"), Some("b"));
        assert_eq!(contents(&q), vec!["c"]);
        assert!(q.is_full());
    }

    #[test]
    fn capacity_n_fills_then_slides() {
        let mut q = MemoryQueue::new(3).unwrap();
        for (k, e) in [1, 2].into_iter().enumerate() {
            assert_eq!(q.push(e), None);
            assert_eq!(q.len(), k + 1);
            assert!(!q.is_full());
        }
        assert_eq!(q.push(3), None);
        assert!(q.is_full());
        assert_eq!(contents(&q), vec![1, 2, 3]);
        assert_eq!(q.push(4), Some(1));
        assert_eq!(contents(&q), vec![2, 3, 4]);
        assert_eq!(q.oldest(), Some(&2));
        assert_eq!(q.newest(), Some(&4));
    }

    #[test]
    fn after_k_pushes_holds_the_last_min_k_n_in_order() {
        for n in 1..=7usize {
            let mut q = MemoryQueue::new(n).unwrap();
            for k in 1..=30usize {
                let dropped = q.push(k);
                // f_t flips exactly at push n and stays set.
                assert_eq!(q.is_full(), k >= n, "n={n} k={k}");
                assert_eq!(
                    dropped,
                    if k > n { Some(k - n) } else { None },
                    "n={n} k={k}"
                );
                let expected: Vec<usize> = (k.saturating_sub(n) + 1..=k).collect();
                assert_eq!(contents(&q), expected, "n={n} k={k}");
                assert_eq!(q.len(), k.min(n));
            }
        }
    }

    #[test]
    fn clear_resets_for_a_new_episode() {
        let mut q = MemoryQueue::new(2).unwrap();
        q.push(1);
        q.push(2);
        q.clear();
        assert!(q.is_empty() && !q.is_full());
        assert_eq!(q.capacity(), 2);
        q.push(9);
        assert_eq!(contents(&q), vec![9]);
    }

    #[test]
    fn serde_round_trip_and_validation() {
        let mut q = MemoryQueue::new(2).unwrap();
        q.push("kitchen".to_string());
        q.push("hallway".to_string());
        q.push("bedroom".to_string());
        let json = serde_json::to_string(&q).unwrap();
        assert_eq!(json, r#"{"capacity":2,"entries":["hallway","bedroom"]}"#);
        let back: MemoryQueue<String> = serde_json::from_str(&json).unwrap();
        assert_eq!(back, q);
        let err =
            serde_json::from_str::<MemoryQueue<u8>>(r#"{"capacity":0,"entries":[]}"#).unwrap_err();
        assert!(err.to_string().contains("capacity of at least 1"), "{err}");
        let err = serde_json::from_str::<MemoryQueue<u8>>(r#"{"capacity":1,"entries":[1,2]}"#)
            .unwrap_err();
        assert!(err.to_string().contains("capacity is 1"), "{err}");
    }

    #[test]
    fn a_huge_capacity_allocates_nothing_up_front() {
        // 2^32 summaries would be hundreds of GB if preallocated
        let mut q = MemoryQueue::<[u8; 64]>::new(1 << 32).unwrap();
        assert!(q.entries.capacity() <= PREALLOCATE);
        q.push([0; 64]);
        assert_eq!(q.len(), 1);
        assert!(!q.is_full());
    }
}
