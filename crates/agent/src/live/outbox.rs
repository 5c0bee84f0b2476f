//! One viewer's outbox: the control messages (JSON text, few, never dropped) and the data
//! messages waiting to be written to it, bounded in messages and bytes. When a viewer falls
//! behind (its queue over either bound), a queued message that a newer message of the same
//! topic (of `/tf`, the same child frame) has replaced is dropped first, as *superseded*: the
//! viewer still gets the latest view of every camera and the latest state of every topic. Only
//! when the distinct topics alone are over the bound are the oldest messages dropped, as
//! *dropped*. Both are counted per viewer.

use std::collections::{HashSet, VecDeque};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

/// A topic as the conflation sees it: the channel and, for `/tf`, the child frame.
pub(super) type TopicKey = (u32, Arc<str>);

/// A data message waiting for one viewer.
pub(super) struct Pending {
    pub subscription: u32,
    pub key: TopicKey,
    pub t_ns: u64,
    pub payload: Arc<[u8]>,
}

/// Why a viewer's session ends, for its Close frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Closing {
    /// The episode or evaluation ended (close code 1000).
    Ended,
    /// The server is stopping before its end: a signal (close code 1001).
    GoingAway,
}

/// What one viewer's queue did, over its session.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct ViewerCounts {
    /// Data messages written to it.
    pub sent: u64,
    /// Messages left out because a newer one of the same topic was queued after them while
    /// it was behind.
    pub superseded: u64,
    /// Messages left out with no newer one of their topic queued (its queue held only distinct
    /// topics over the bound).
    pub dropped: u64,
}

#[derive(Default)]
struct Queue {
    control: VecDeque<String>,
    data: VecDeque<Pending>,
    data_bytes: usize,
    closing: Option<Closing>,
    counts: ViewerCounts,
}

/// A viewer's outbox; the episode's thread pushes, the viewer's thread takes.
pub(super) struct Outbox {
    queue: Mutex<Queue>,
    ready: Condvar,
    max_messages: usize,
    max_bytes: usize,
}

/// What the viewer's thread takes in one go.
pub(super) struct Batch {
    pub control: Vec<String>,
    pub data: Vec<Pending>,
    pub closing: Option<Closing>,
}

impl Batch {
    pub fn is_empty(&self) -> bool {
        self.control.is_empty() && self.data.is_empty()
    }
}

impl Outbox {
    pub fn new(max_messages: usize, max_bytes: usize) -> Self {
        Self {
            queue: Mutex::new(Queue::default()),
            ready: Condvar::new(),
            max_messages: max_messages.max(1),
            max_bytes: max_bytes.max(1),
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Queue> {
        super::lock(&self.queue)
    }

    /// Queues a control message (never dropped). Ignored once the outbox is closing.
    pub fn push_control(&self, text: String) {
        let mut q = self.lock();
        if q.closing.is_none() {
            let was_empty = q.control.is_empty() && q.data.is_empty();
            q.control.push_back(text);
            drop(q);
            if was_empty {
                self.ready.notify_one();
            }
        }
    }

    /// Queues a data message; if that puts the queue over its bounds, what it supersedes goes
    /// first, then the oldest. O(1) unless the queue is over its bounds, then O(queue).
    pub fn push_data(&self, p: Pending) {
        let mut q = self.lock();
        if q.closing.is_some() {
            return;
        }
        // the viewer's thread waits only on an empty queue (or polls): waking it for every
        // message would put a context switch on the episode's thread per viewer and message
        let was_empty = q.control.is_empty() && q.data.is_empty();
        q.data_bytes += p.payload.len();
        q.data.push_back(p);
        if self.over(&q) {
            supersede(&mut q);
        }
        while q.data.len() > 1 && self.over(&q) {
            if let Some(old) = q.data.pop_front() {
                q.data_bytes -= old.payload.len();
                q.counts.dropped += 1;
            }
        }
        drop(q);
        if was_empty {
            self.ready.notify_one();
        }
    }

    fn over(&self, q: &Queue) -> bool {
        q.data.len() > self.max_messages || q.data_bytes > self.max_bytes
    }

    /// Waits up to `timeout` for something to write (or the close), then takes the control
    /// messages and up to `max_data` data messages (at most `max_data_bytes` of them, at least
    /// one).
    pub fn take(&self, timeout: Duration, max_data: usize, max_data_bytes: usize) -> Batch {
        let mut q = self.lock();
        if q.control.is_empty() && q.data.is_empty() && q.closing.is_none() {
            q = self
                .ready
                .wait_timeout(q, timeout)
                .map(|(g, _)| g)
                .unwrap_or_else(|p| p.into_inner().0);
        }
        let control: Vec<String> = q.control.drain(..).collect();
        let mut data = Vec::new();
        let mut bytes = 0usize;
        while data.len() < max_data {
            let Some(front) = q.data.front() else { break };
            if !data.is_empty() && bytes + front.payload.len() > max_data_bytes {
                break;
            }
            let p = q.data.pop_front().expect("front exists");
            bytes += p.payload.len();
            q.data_bytes -= p.payload.len();
            data.push(p);
        }
        q.counts.sent += data.len() as u64;
        Batch {
            control,
            data,
            closing: q.closing,
        }
    }

    /// Waits up to `timeout` without taking anything (the viewer's thread while its socket
    /// cannot take more): a close wakes it.
    pub fn wait_closing(&self, timeout: Duration) -> Option<Closing> {
        let q = self.lock();
        if q.closing.is_some() {
            return q.closing;
        }
        let (q, _) = self
            .ready
            .wait_timeout(q, timeout)
            .unwrap_or_else(|p| p.into_inner());
        q.closing
    }

    /// Asks the viewer's thread to close; what is still queued is left out (and counted as
    /// dropped). The first reason given stands.
    pub fn close(&self, why: Closing) {
        let mut q = self.lock();
        if q.closing.is_none() {
            q.closing = Some(why);
        }
        let left = q.data.len() as u64;
        q.counts.dropped += left;
        q.data.clear();
        q.data_bytes = 0;
        drop(q);
        self.ready.notify_all();
    }

    /// Messages waiting (control and data).
    pub fn waiting(&self) -> usize {
        let q = self.lock();
        q.control.len() + q.data.len()
    }

    pub fn counts(&self) -> ViewerCounts {
        self.lock().counts
    }
}

/// Drops every queued data message that a later one of the same topic replaces.
fn supersede(q: &mut Queue) {
    let mut seen: HashSet<&TopicKey> = HashSet::with_capacity(q.data.len());
    let mut keep = Vec::with_capacity(q.data.len());
    for p in q.data.iter().rev() {
        keep.push(seen.insert(&p.key));
    }
    keep.reverse();
    let mut i = 0;
    let mut removed = 0u64;
    let mut bytes = q.data_bytes;
    q.data.retain(|p| {
        let k = keep[i];
        i += 1;
        if !k {
            removed += 1;
            bytes -= p.payload.len();
        }
        k
    });
    q.data_bytes = bytes;
    q.counts.superseded += removed;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(channel: u32, frame: &str, t: u64, bytes: usize) -> Pending {
        Pending {
            subscription: channel,
            key: (channel, Arc::from(frame)),
            t_ns: t,
            payload: Arc::from(vec![0u8; bytes]),
        }
    }

    fn drain(o: &Outbox) -> Vec<(u32, u64)> {
        o.take(Duration::ZERO, usize::MAX, usize::MAX)
            .data
            .iter()
            .map(|p| (p.key.0, p.t_ns))
            .collect()
    }

    #[test]
    fn a_viewer_within_its_bounds_loses_nothing() {
        let o = Outbox::new(8, 1 << 20);
        for t in 0..8 {
            o.push_data(msg(1, "", t, 10));
        }
        assert_eq!(drain(&o).len(), 8);
        assert_eq!(o.counts().superseded + o.counts().dropped, 0);
    }

    #[test]
    fn a_viewer_behind_keeps_the_latest_message_of_every_topic() {
        // six cameras, each publishing four times; room for 8 messages
        let o = Outbox::new(8, 1 << 20);
        for t in 0..4 {
            for cam in 1..=6 {
                o.push_data(msg(cam, "", t, 100));
            }
        }
        let got = drain(&o);
        for cam in 1..=6 {
            assert!(got.contains(&(cam, 3)), "camera {cam}'s last view: {got:?}");
        }
        assert!(got.len() <= 8);
        // nothing was dropped without a newer message of its topic
        assert_eq!(o.counts().dropped, 0);
        assert_eq!(o.counts().superseded, 24 - got.len() as u64);
    }

    #[test]
    fn tf_child_frames_are_separate_topics() {
        let o = Outbox::new(2, 1 << 20);
        o.push_data(msg(1, "cam1", 0, 1));
        o.push_data(msg(1, "cam2", 0, 1));
        o.push_data(msg(1, "cam1", 1, 1));
        let got = o.take(Duration::ZERO, 10, usize::MAX).data;
        let frames: Vec<&str> = got.iter().map(|p| &*p.key.1).collect();
        assert_eq!(frames, ["cam2", "cam1"]);
        assert_eq!(got[1].t_ns, 1);
    }

    #[test]
    fn only_distinct_topics_over_the_bound_drop_the_oldest_and_count_it() {
        let o = Outbox::new(100, 250);
        for cam in 1..=4 {
            o.push_data(msg(cam, "", 0, 100));
        }
        let got = drain(&o);
        assert_eq!(got, [(3, 0), (4, 0)]);
        assert_eq!(o.counts().dropped, 2);
        // one message larger than the whole budget still goes through
        o.push_data(msg(9, "", 1, 1000));
        assert_eq!(drain(&o), [(9, 1)]);
    }

    #[test]
    fn closing_stops_queueing_and_wakes_the_writer() {
        let o = Arc::new(Outbox::new(8, 1 << 20));
        let o2 = o.clone();
        let t = std::thread::spawn(move || o2.wait_closing(Duration::from_secs(10)));
        std::thread::sleep(Duration::from_millis(20));
        o.close(Closing::Ended);
        assert_eq!(t.join().unwrap(), Some(Closing::Ended));
        o.push_data(msg(1, "", 0, 1));
        o.push_control("x".into());
        assert_eq!(o.waiting(), 0);
    }
}
