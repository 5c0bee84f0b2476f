//! One viewer's outbox, in two halves: the [`Inlet`] the episode's thread pushes into (a
//! lock-free channel send: publishing never waits for a viewer's thread, even one that the
//! scheduler stopped while it worked on its queue) and the [`Outbox`] its own thread owns,
//! where the messages are bounded in number and bytes. The viewer's thread moves what
//! arrived into the outbox every time round its loop (at least every 10 ms, whether its
//! socket takes data or not), so the channel holds only what was published since; a push
//! never wakes it (it polls), so publishing costs the episode a channel send per viewer.
//!
//! When a viewer falls behind (its outbox over either bound), a queued message that a newer
//! message of the same topic (of `/tf`, the same child frame) has replaced is dropped first,
//! as *superseded*: the viewer still gets the latest view of every camera and the latest state
//! of every topic. Only when the distinct topics alone are over the bound are the oldest
//! messages dropped, as *dropped*. Both are counted per viewer.

use std::collections::{HashSet, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::Arc;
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
    /// Messages still queued when the session closed (a viewer that stopped reading).
    pub unsent: u64,
}

enum Item {
    Control(String),
    Data(Pending),
    Close(Closing),
}

/// The counts both halves see.
#[derive(Default)]
struct Counters {
    /// Messages pushed and not yet written or left out.
    waiting: AtomicUsize,
    sent: AtomicU64,
    superseded: AtomicU64,
    dropped: AtomicU64,
    unsent: AtomicU64,
    closing: AtomicBool,
}

/// The episode's half: cheap, never blocks.
pub(super) struct Inlet {
    tx: Sender<Item>,
    counters: Arc<Counters>,
}

/// The viewer thread's half.
pub(super) struct Outbox {
    rx: Receiver<Item>,
    counters: Arc<Counters>,
    control: VecDeque<String>,
    data: VecDeque<Pending>,
    data_bytes: usize,
    closing: Option<Closing>,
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

impl Inlet {
    fn send(&self, item: Item) {
        if self.counters.closing.load(Ordering::Relaxed) {
            return;
        }
        self.counters.waiting.fetch_add(1, Ordering::Relaxed);
        if self.tx.send(item).is_err() {
            // the viewer's thread is gone
            self.counters.waiting.fetch_sub(1, Ordering::Relaxed);
        }
    }

    /// Queues a control message (never dropped).
    pub fn push_control(&self, text: String) {
        self.send(Item::Control(text));
    }

    /// Queues a data message.
    pub fn push_data(&self, p: Pending) {
        self.send(Item::Data(p));
    }

    /// Asks the viewer's thread to close; nothing pushed after this is queued. The first
    /// reason given stands.
    pub fn close(&self, why: Closing) {
        if !self.counters.closing.swap(true, Ordering::Relaxed) {
            let _ = self.tx.send(Item::Close(why));
        }
    }

    /// Messages pushed and not yet written or left out.
    pub fn waiting(&self) -> usize {
        self.counters.waiting.load(Ordering::Relaxed)
    }

    pub fn counts(&self) -> ViewerCounts {
        ViewerCounts {
            sent: self.counters.sent.load(Ordering::Relaxed),
            superseded: self.counters.superseded.load(Ordering::Relaxed),
            dropped: self.counters.dropped.load(Ordering::Relaxed),
            unsent: self.counters.unsent.load(Ordering::Relaxed),
        }
    }
}

impl Outbox {
    /// An outbox bounded to `max_messages` data messages and `max_bytes` of them, and its
    /// inlet.
    pub fn new(max_messages: usize, max_bytes: usize) -> (Inlet, Outbox) {
        let (tx, rx) = mpsc::channel();
        let counters = Arc::new(Counters::default());
        (
            Inlet {
                tx,
                counters: counters.clone(),
            },
            Outbox {
                rx,
                counters,
                control: VecDeque::new(),
                data: VecDeque::new(),
                data_bytes: 0,
                closing: None,
                max_messages: max_messages.max(1),
                max_bytes: max_bytes.max(1),
            },
        )
    }

    /// Moves what arrived into the queue, applying the bounds.
    fn pump(&mut self) {
        while let Ok(item) = self.rx.try_recv() {
            self.put(item);
        }
    }

    fn put(&mut self, item: Item) {
        match item {
            Item::Control(t) => self.control.push_back(t),
            Item::Data(p) => self.put_data(p),
            Item::Close(why) => {
                self.closing.get_or_insert(why);
            }
        }
    }

    /// Queues a data message; if that puts the queue over its bounds, what it supersedes goes
    /// first, then the oldest. O(1) unless the queue is over its bounds, then O(queue).
    fn put_data(&mut self, p: Pending) {
        self.data_bytes += p.payload.len();
        self.data.push_back(p);
        if self.over() {
            let n = self.supersede();
            self.left_out(n, &self.counters.superseded);
        }
        let mut dropped = 0;
        while self.data.len() > 1 && self.over() {
            if let Some(old) = self.data.pop_front() {
                self.data_bytes -= old.payload.len();
                dropped += 1;
            }
        }
        self.left_out(dropped, &self.counters.dropped);
    }

    fn left_out(&self, n: u64, counter: &AtomicU64) {
        if n > 0 {
            counter.fetch_add(n, Ordering::Relaxed);
            self.counters
                .waiting
                .fetch_sub(n as usize, Ordering::Relaxed);
        }
    }

    fn over(&self) -> bool {
        self.data.len() > self.max_messages || self.data_bytes > self.max_bytes
    }

    /// Drops every queued data message that a later one of the same topic replaces; how many.
    fn supersede(&mut self) -> u64 {
        let mut seen: HashSet<&TopicKey> = HashSet::with_capacity(self.data.len());
        let mut keep = Vec::with_capacity(self.data.len());
        for p in self.data.iter().rev() {
            keep.push(seen.insert(&p.key));
        }
        keep.reverse();
        let (mut i, mut removed, mut bytes) = (0, 0u64, self.data_bytes);
        self.data.retain(|p| {
            let k = keep[i];
            i += 1;
            if !k {
                removed += 1;
                bytes -= p.payload.len();
            }
            k
        });
        self.data_bytes = bytes;
        removed
    }

    /// Sleeps `timeout` if nothing waits to be written (or closes), then takes the control
    /// messages and up to `max_data` data messages (at most `max_data_bytes` of them, at least
    /// one).
    pub fn take(&mut self, timeout: Duration, max_data: usize, max_data_bytes: usize) -> Batch {
        self.pump();
        if self.control.is_empty() && self.data.is_empty() && self.closing.is_none() {
            // a sleep, not a wait on the channel: a push never wakes this thread, so that
            // publishing never hands the episode's core to a viewer (on two cores, each wake
            // preempted the episode's thread inside its publish)
            std::thread::sleep(timeout);
            self.pump();
        }
        let control: Vec<String> = self.control.drain(..).collect();
        let mut data = Vec::new();
        let mut bytes = 0usize;
        while data.len() < max_data {
            let Some(front) = self.data.front() else {
                break;
            };
            if !data.is_empty() && bytes + front.payload.len() > max_data_bytes {
                break;
            }
            let p = self.data.pop_front().expect("front exists");
            bytes += p.payload.len();
            self.data_bytes -= p.payload.len();
            data.push(p);
        }
        let taken = control.len() + data.len();
        self.counters
            .sent
            .fetch_add(data.len() as u64, Ordering::Relaxed);
        self.counters.waiting.fetch_sub(taken, Ordering::Relaxed);
        Batch {
            control,
            data,
            closing: self.closing,
        }
    }

    /// Sleeps `timeout` without taking anything (the viewer's thread while its socket cannot
    /// take more: pushes do not wake it), then moves what arrived into the queue; the close,
    /// if one was asked for.
    pub fn wait_closing(&mut self, timeout: Duration) -> Option<Closing> {
        if self.closing.is_none() {
            std::thread::sleep(timeout);
            self.pump();
        }
        self.closing
    }

    /// The session is over: what is still queued is counted as unsent.
    pub fn finish(&mut self) {
        self.counters.closing.store(true, Ordering::Relaxed);
        self.pump();
        let left = self.data.len() as u64;
        self.left_out(left, &self.counters.unsent);
        let control = self.control.len();
        self.counters.waiting.fetch_sub(control, Ordering::Relaxed);
        self.data.clear();
        self.control.clear();
        self.data_bytes = 0;
    }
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

    fn drain(o: &mut Outbox) -> Vec<(u32, u64)> {
        o.take(Duration::ZERO, usize::MAX, usize::MAX)
            .data
            .iter()
            .map(|p| (p.key.0, p.t_ns))
            .collect()
    }

    #[test]
    fn a_viewer_within_its_bounds_loses_nothing() {
        let (inlet, mut o) = Outbox::new(8, 1 << 20);
        for t in 0..8 {
            inlet.push_data(msg(1, "", t, 10));
        }
        assert_eq!(inlet.waiting(), 8);
        assert_eq!(drain(&mut o).len(), 8);
        assert_eq!(inlet.waiting(), 0);
        assert_eq!(inlet.counts().superseded + inlet.counts().dropped, 0);
    }

    #[test]
    fn a_viewer_behind_keeps_the_latest_message_of_every_topic() {
        // six cameras, each publishing four times; room for 8 messages
        let (inlet, mut o) = Outbox::new(8, 1 << 20);
        for t in 0..4 {
            for cam in 1..=6 {
                inlet.push_data(msg(cam, "", t, 100));
            }
        }
        let got = drain(&mut o);
        for cam in 1..=6 {
            assert!(got.contains(&(cam, 3)), "camera {cam}'s last view: {got:?}");
        }
        assert!(got.len() <= 8);
        // nothing was dropped without a newer message of its topic
        let c = inlet.counts();
        assert_eq!(c.dropped, 0);
        assert_eq!(c.superseded, 24 - got.len() as u64);
        assert_eq!(inlet.waiting(), 0);
    }

    #[test]
    fn tf_child_frames_are_separate_topics() {
        let (inlet, mut o) = Outbox::new(2, 1 << 20);
        inlet.push_data(msg(1, "cam1", 0, 1));
        inlet.push_data(msg(1, "cam2", 0, 1));
        inlet.push_data(msg(1, "cam1", 1, 1));
        let got = o.take(Duration::ZERO, 10, usize::MAX).data;
        let frames: Vec<&str> = got.iter().map(|p| &*p.key.1).collect();
        assert_eq!(frames, ["cam2", "cam1"]);
        assert_eq!(got[1].t_ns, 1);
    }

    #[test]
    fn only_distinct_topics_over_the_bound_drop_the_oldest_and_count_it() {
        let (inlet, mut o) = Outbox::new(100, 250);
        for cam in 1..=4 {
            inlet.push_data(msg(cam, "", 0, 100));
        }
        let got = drain(&mut o);
        assert_eq!(got, [(3, 0), (4, 0)]);
        assert_eq!(inlet.counts().dropped, 2);
        // one message larger than the whole budget still goes through
        inlet.push_data(msg(9, "", 1, 1000));
        assert_eq!(drain(&mut o), [(9, 1)]);
    }

    #[test]
    fn closing_wakes_the_writer_and_stops_queueing() {
        let (inlet, mut o) = Outbox::new(8, 1 << 20);
        let t = std::thread::spawn(move || loop {
            if let Some(c) = o.take(Duration::from_millis(5), 8, 1 << 20).closing {
                return c;
            }
        });
        std::thread::sleep(Duration::from_millis(20));
        inlet.close(Closing::Ended);
        assert_eq!(t.join().unwrap(), Closing::Ended);
        inlet.push_data(msg(1, "", 0, 1));
        inlet.push_control("x".into());
        assert_eq!(inlet.waiting(), 0);
    }
}
