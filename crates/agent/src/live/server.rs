//! The server: an acceptor thread that refuses connections over the cap (`503` with a
//! sentence) and starts one thread per connection ([`super::session`]), the connections open
//! now (handshaking or connected, so that shutdown reaches both), and a shutdown bounded in
//! time: the viewers get up to [`LiveServer::DRAIN`] to take what is queued for them (none if
//! the run was stopped by a signal), then a Close frame and [`super::session::CLOSE_GRACE`]
//! for the closing handshake; a socket still open after that is shut, and every thread joined.

use super::handshake::Refusal;
use super::outbox::Closing;
use super::registry::{LiveTap, Shared};
use super::{LiveError, LiveOptions, LiveStats};
use std::collections::HashMap;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The connections open now, by id: a clone of each socket (to shut it at the end) and its
/// thread.
#[derive(Default)]
struct Connections {
    open: HashMap<u64, TcpStream>,
    threads: Vec<JoinHandle<()>>,
}

/// The running live view. Dropping it stops it (viewers get a Close frame).
pub struct LiveServer {
    shared: Arc<Shared>,
    addr: SocketAddr,
    acceptor: Option<JoinHandle<()>>,
    connections: Arc<Mutex<Connections>>,
}

impl std::fmt::Debug for LiveServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LiveServer")
            .field("addr", &self.addr)
            .field("stats", &self.stats())
            .finish()
    }
}

impl LiveServer {
    /// Binds `options.addr` (port 0 picks a free port: see [`LiveServer::addr`]) and starts
    /// serving.
    pub fn start(options: LiveOptions) -> Result<Self, LiveError> {
        let listener = TcpListener::bind(options.addr).map_err(|source| LiveError::Bind {
            addr: options.addr,
            source,
        })?;
        let addr = listener.local_addr().map_err(|source| LiveError::Bind {
            addr: options.addr,
            source,
        })?;
        listener
            .set_nonblocking(true)
            .map_err(|source| LiveError::Bind { addr, source })?;
        let shared = Arc::new(Shared::new(options));
        let connections: Arc<Mutex<Connections>> = Arc::default();
        let acceptor = {
            let shared = shared.clone();
            let connections = connections.clone();
            std::thread::Builder::new()
                .name("live-accept".into())
                .spawn(move || accept_loop(listener, shared, connections))
                .map_err(LiveError::Thread)?
        };
        Ok(Self {
            shared,
            addr,
            acceptor: Some(acceptor),
            connections,
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// A tap for an episode log.
    pub fn tap(&self) -> LiveTap {
        LiveTap {
            shared: self.shared.clone(),
        }
    }

    /// Viewers connected now (past their handshake).
    pub fn clients(&self) -> usize {
        self.shared.viewers().len()
    }

    /// Connections open now, handshaking or connected.
    pub fn connections(&self) -> usize {
        super::lock(&self.connections).open.len()
    }

    /// Waits until a viewer is connected, or `timeout` passes; whether one is.
    pub fn wait_for_client(&self, timeout: Duration) -> bool {
        let t0 = Instant::now();
        loop {
            if self.clients() > 0 {
                return true;
            }
            if t0.elapsed() >= timeout || self.shared.stop.load(Ordering::Relaxed) {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn stats(&self) -> LiveStats {
        self.shared.stats()
    }

    /// Stops serving at the end of the episode or evaluation: up to [`LiveServer::DRAIN`] for
    /// the viewers to take what waits for them (its trajectory and result), then a Close frame
    /// with code 1000; the final counts. Returns within [`LiveServer::SHUTDOWN_BOUND`].
    pub fn shutdown(self) -> LiveStats {
        self.shutdown_unless(&|| false)
    }

    /// [`LiveServer::shutdown`], cut short when `stopped()` turns true (a signal: no drain, Close
    /// code 1001), checked every 10 ms.
    pub fn shutdown_unless(mut self, stopped: &dyn Fn() -> bool) -> LiveStats {
        let t0 = Instant::now();
        while t0.elapsed() < Self::DRAIN && !stopped() && self.backlog() > 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
        let why = if stopped() {
            Closing::GoingAway
        } else {
            Closing::Ended
        };
        self.stop_inner(why);
        self.stats()
    }

    /// How long [`LiveServer::shutdown`] waits for viewers to take what is queued for them.
    pub const DRAIN: Duration = Duration::from_secs(1);

    /// The longest [`LiveServer::shutdown`] takes: the drain, the closing handshake, and the
    /// threads' last poll.
    pub const SHUTDOWN_BOUND: Duration = Duration::from_millis(2000);

    /// Messages queued for viewers and not yet written.
    fn backlog(&self) -> usize {
        self.shared
            .viewers()
            .iter()
            .map(|v| v.outbox.waiting())
            .sum()
    }

    fn stop_inner(&mut self, why: Closing) {
        // no new connections or sessions; handshakes in progress answer 503 at their next
        // read (within 100 ms)
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(a) = self.acceptor.take() {
            let _ = a.join();
        }
        for v in self.shared.viewers() {
            v.outbox.close(why);
        }
        // the sessions write their Close and wait for the viewers' (CLOSE_GRACE), then end
        let t0 = Instant::now();
        let grace = super::session::CLOSE_GRACE + Duration::from_millis(150);
        while t0.elapsed() < grace && self.connections() > 0 {
            std::thread::sleep(Duration::from_millis(10));
        }
        // what is still open now is cut off: every socket call of a session returns at once
        let (open, threads): (Vec<TcpStream>, Vec<JoinHandle<()>>) = {
            let mut c = super::lock(&self.connections);
            (
                c.open.drain().map(|(_, s)| s).collect(),
                c.threads.drain(..).collect(),
            )
        };
        for s in open {
            let _ = s.shutdown(std::net::Shutdown::Both);
        }
        for t in threads {
            let _ = t.join();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        if self.acceptor.is_some() {
            self.stop_inner(Closing::GoingAway);
        }
    }
}

fn accept_loop(listener: TcpListener, shared: Arc<Shared>, connections: Arc<Mutex<Connections>>) {
    let mut next_id = 1u64;
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((mut stream, peer)) => {
                let id = next_id;
                next_id += 1;
                shared.connections_seen.fetch_add(1, Ordering::Relaxed);
                let _ = stream.set_nonblocking(false);
                let cap = shared.options.max_viewers.max(1);
                let mut c = super::lock(&connections);
                c.threads.retain(|t| !t.is_finished());
                if c.open.len() >= cap {
                    drop(c);
                    shared.refused.fetch_add(1, Ordering::Relaxed);
                    // small enough for an empty socket buffer: no wait
                    let _ = stream.set_nonblocking(true);
                    Refusal::Busy { cap }.respond(&mut stream);
                    let _ = stream.shutdown(std::net::Shutdown::Both);
                    continue;
                }
                let Ok(clone) = stream.try_clone() else {
                    continue;
                };
                c.open.insert(id, clone);
                let (shared2, connections2) = (shared.clone(), connections.clone());
                let spawned = std::thread::Builder::new()
                    .name(format!("live-client-{id}"))
                    .spawn(move || {
                        super::session::serve(stream, id, peer.to_string(), shared2);
                        super::lock(&connections2).open.remove(&id);
                    });
                match spawned {
                    Ok(t) => c.threads.push(t),
                    Err(_) => {
                        if let Some(s) = c.open.remove(&id) {
                            let _ = s.shutdown(std::net::Shutdown::Both);
                        }
                    }
                }
            }
            Err(_) => std::thread::sleep(Duration::from_millis(10)),
        }
    }
}
