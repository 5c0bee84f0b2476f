//! The live view under slow, hostile and many viewers, as anything that reaches the port can
//! be: each case runs the offline episode with the hostile clients connected and asserts that
//! the episode's result is the one it has alone, that publishing stays a small share of its
//! wall time, that the server's memory stays bounded, that the connections get an answer or a
//! Close frame with a code, and that shutdown ends within its bound.

mod common;

use common::live::{episode, serial, world, World};
use panonav_agent::episode::EpisodeReport;
use panonav_agent::live::{LiveOptions, LiveServer, LiveStats, HANDSHAKE_DEADLINE};
use panonav_agent::mcap_log::EpisodeLog;
use panonav_agent::testing::{LiveClient, LiveClientError};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

fn start(max_viewers: usize) -> LiveServer {
    LiveServer::start(LiveOptions {
        max_viewers,
        ..LiveOptions::new("127.0.0.1:0".parse().unwrap())
    })
    .unwrap()
}

/// The episode's result without the parts that differ between any two runs (times).
fn outcome(r: &EpisodeReport) -> serde_json::Value {
    let mut v = serde_json::to_value(r).unwrap();
    for k in ["wall_seconds", "model_seconds"] {
        v.as_object_mut().unwrap().remove(k);
    }
    v
}

/// One episode published on `server`; its outcome, wall time and the time spent publishing.
fn published_episode(
    w: &mut World,
    server: &LiveServer,
) -> (serde_json::Value, Duration, Duration) {
    let p0 = server.stats().publish_nanos;
    let mut log = EpisodeLog::live_only(server.tap());
    let (r, wall) = episode(w, Some(&mut log));
    log.finish().unwrap();
    let publishing = Duration::from_nanos(server.stats().publish_nanos - p0);
    (outcome(&r), wall, publishing)
}

/// This process's resident memory now (Linux), in MiB.
fn rss_mib() -> f64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    let kb: f64 = s
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap();
    kb / 1024.0
}

/// Connects, writes `bytes`, and reads what the server answers until it closes (or 10 s).
fn http_exchange(addr: SocketAddr, bytes: &[u8]) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    s.write_all(bytes).unwrap();
    let mut out = Vec::new();
    let _ = s.read_to_end(&mut out);
    String::from_utf8_lossy(&out).into_owned()
}

const UPGRADE: &str = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n\
    Connection: Upgrade\r\nSec-WebSocket-Version: 13\r\n\
    Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
    Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";

/// A raw client past its handshake (what it read of the 101 answer is checked).
fn raw_upgraded(addr: SocketAddr) -> TcpStream {
    let mut s = TcpStream::connect(addr).unwrap();
    s.write_all(UPGRADE.as_bytes()).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    let mut head = Vec::new();
    let mut b = [0u8; 1];
    while !head.ends_with(b"\r\n\r\n") {
        s.read_exact(&mut b).unwrap();
        head.push(b[0]);
    }
    let head = String::from_utf8(head).unwrap();
    assert!(head.starts_with("HTTP/1.1 101"), "{head}");
    assert!(head.contains("s3pPLMBiTxaQ9kYGzzhZRbK+xOo="), "{head}");
    s
}

/// A masked client frame header (mask key 0, so the payload goes as it is).
fn frame_header(fin: bool, opcode: u8, len: usize) -> Vec<u8> {
    let mut h = vec![(if fin { 0x80 } else { 0 }) | opcode];
    if len < 126 {
        h.push(0x80 | len as u8);
    } else if len <= 0xffff {
        h.push(0x80 | 126);
        h.extend_from_slice(&(len as u16).to_be_bytes());
    } else {
        h.push(0x80 | 127);
        h.extend_from_slice(&(len as u64).to_be_bytes());
    }
    h.extend_from_slice(&[0, 0, 0, 0]);
    h
}

/// Reads server frames until a Close; its code (None if the connection ended without one).
fn close_code(s: &mut TcpStream, within: Duration) -> Option<u16> {
    s.set_read_timeout(Some(within)).unwrap();
    loop {
        let mut h = [0u8; 2];
        s.read_exact(&mut h).ok()?;
        let mut len = (h[1] & 0x7f) as u64;
        if len == 126 {
            let mut l = [0u8; 2];
            s.read_exact(&mut l).ok()?;
            len = u16::from_be_bytes(l) as u64;
        } else if len == 127 {
            let mut l = [0u8; 8];
            s.read_exact(&mut l).ok()?;
            len = u64::from_be_bytes(l);
        }
        let mut payload = vec![0u8; len as usize];
        s.read_exact(&mut payload).ok()?;
        if h[0] & 0x0f == 0x8 {
            return (payload.len() >= 2).then(|| u16::from_be_bytes([payload[0], payload[1]]));
        }
    }
}

/// How the server recorded the end of each viewer's session.
fn ends(stats: &LiveStats) -> Vec<String> {
    stats.viewers.iter().map(|v| v.end.clone()).collect()
}

#[test]
fn a_request_that_is_not_a_websocket_upgrade_gets_an_http_answer_with_a_sentence() {
    let _serial = serial();
    let server = start(16);
    let a = server.addr();
    let plain = http_exchange(a, b"GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    assert!(plain.starts_with("HTTP/1.1 400 Bad Request"), "{plain}");
    assert!(plain.contains("Foxglove WebSocket server"), "{plain}");
    assert!(plain.contains("not a WebSocket upgrade"), "{plain}");
    let garbage = http_exchange(a, b"\x16\x03\x01\x00\xa5\x01\x00\x00\xa1\x03\x03");
    assert!(garbage.starts_with("HTTP/1.1 400"), "{garbage}");
    assert!(garbage.contains("not an HTTP request"), "{garbage}");
    let post = http_exchange(a, b"POST / HTTP/1.1\r\nContent-Length: 0\r\n\r\n");
    assert!(
        post.starts_with("HTTP/1.1 400") && post.contains("POST"),
        "{post}"
    );
    let v8 = http_exchange(a, UPGRADE.replace("Version: 13", "Version: 8").as_bytes());
    assert!(v8.starts_with("HTTP/1.1 426"), "{v8}");
    assert!(v8.contains("Sec-WebSocket-Version: 13"), "{v8}");
    let chat = http_exchange(
        a,
        UPGRADE.replace("foxglove.websocket.v1", "chat").as_bytes(),
    );
    assert!(chat.starts_with("HTTP/1.1 400"), "{chat}");
    assert!(
        chat.contains("foxglove.sdk.v1, foxglove.websocket.v1"),
        "{chat}"
    );
    let huge = http_exchange(
        a,
        format!("GET / HTTP/1.1\r\nX: {}\r\n", "a".repeat(20_000)).as_bytes(),
    );
    assert!(huge.starts_with("HTTP/1.1 431"), "{huge}");
    // and the server still serves a viewer
    let c = LiveClient::connect(a, "foxglove.websocket.v1").unwrap();
    assert_eq!(c.subprotocol, "foxglove.websocket.v1");
    drop(c);
    let t0 = Instant::now();
    server.shutdown();
    assert!(t0.elapsed() < LiveServer::SHUTDOWN_BOUND);
}

#[test]
fn a_bad_opcode_ends_the_session_with_a_protocol_close() {
    let _serial = serial();
    let server = start(16);
    let mut s = raw_upgraded(server.addr());
    // opcode 0x3 is reserved (RFC 6455 §5.2)
    s.write_all(&frame_header(true, 0x3, 0)).unwrap();
    assert_eq!(close_code(&mut s, Duration::from_secs(5)), Some(1002));
    let stats = server.shutdown();
    assert_eq!(ends(&stats), ["closed by the server (1002)"]);
}

#[test]
fn a_slowloris_handshake_is_answered_at_the_deadline_and_cannot_hold_the_shutdown() {
    let _serial = serial();
    let server = start(16);
    let a = server.addr();
    // one byte of the upgrade every 200 ms: the head would take 50 s
    let drip = |stream: TcpStream| {
        std::thread::spawn(move || {
            let mut s = stream;
            for b in UPGRADE.bytes() {
                if s.write_all(&[b]).is_err() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        })
    };
    let s1 = TcpStream::connect(a).unwrap();
    let mut r1 = s1.try_clone().unwrap();
    let t0 = Instant::now();
    let _d1 = drip(s1);
    r1.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
    let mut answer = Vec::new();
    let _ = r1.read_to_end(&mut answer);
    let answered = t0.elapsed();
    let answer = String::from_utf8_lossy(&answer);
    assert!(answer.starts_with("HTTP/1.1 408"), "{answer}");
    assert!(
        answered >= HANDSHAKE_DEADLINE - Duration::from_millis(100)
            && answered < HANDSHAKE_DEADLINE + Duration::from_secs(1),
        "answered after {answered:?}"
    );
    // one in its handshake and a connected viewer that never reads, at shutdown
    let s2 = TcpStream::connect(a).unwrap();
    let _d2 = drip(s2);
    let mut stalled = LiveClient::connect(a, "foxglove.websocket.v1").unwrap();
    stalled.subscribe_all().unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(server.connections(), 2);
    let t0 = Instant::now();
    let stats = server.shutdown();
    let took = t0.elapsed();
    assert!(took < LiveServer::SHUTDOWN_BOUND, "shutdown took {took:?}");
    assert_eq!(stats.viewers.len(), 1, "{stats}");
}

#[test]
fn shutdown_closes_viewers_with_1000_at_the_end_and_1001_when_stopped() {
    let _serial = serial();
    for (stopped, want) in [(false, 1000u16), (true, 1001)] {
        let server = start(16);
        let mut c = LiveClient::connect(server.addr(), "foxglove.sdk.v1").unwrap();
        assert_eq!(c.subprotocol, "foxglove.sdk.v1");
        c.next_message(Duration::from_millis(200), true).unwrap();
        assert!(c.server_info.is_some());
        let reader = std::thread::spawn(move || loop {
            match c.next_message(Duration::from_millis(100), true) {
                Ok(_) => continue,
                Err(e) => return e,
            }
        });
        std::thread::sleep(Duration::from_millis(100));
        let t0 = Instant::now();
        let stats = server.shutdown_unless(&|| stopped);
        assert!(t0.elapsed() < LiveServer::SHUTDOWN_BOUND);
        match reader.join().unwrap() {
            LiveClientError::Closed { code, reason } => {
                assert_eq!(code, Some(want), "{reason}");
                assert!(!reason.is_empty());
            }
            e => panic!("not a Close frame: {e}"),
        }
        assert_eq!(ends(&stats), [format!("closed by the server ({want})")]);
    }
}

#[test]
fn connections_over_the_cap_are_refused_with_a_503_saying_why() {
    let _serial = serial();
    let server = start(3);
    let clients: Vec<LiveClient> = (0..3)
        .map(|_| LiveClient::connect(server.addr(), "foxglove.websocket.v1").unwrap())
        .collect();
    let answer = http_exchange(server.addr(), UPGRADE.as_bytes());
    assert!(answer.starts_with("HTTP/1.1 503"), "{answer}");
    assert!(answer.contains("--live-max-viewers"), "{answer}");
    drop(clients);
    // the slots come back when the viewers leave
    let t0 = Instant::now();
    while server.connections() > 0 && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(20));
    }
    LiveClient::connect(server.addr(), "foxglove.websocket.v1").unwrap();
    assert_eq!(server.shutdown().refused, 1);
}

/// Subscribes `n` viewers to every channel (advertised by a warm-up episode first); they then
/// never read.
fn stalled_viewers(server: &LiveServer, n: usize) -> Vec<LiveClient> {
    (0..n)
        .map(|_| {
            let mut c = LiveClient::connect(server.addr(), "foxglove.websocket.v1").unwrap();
            let t0 = Instant::now();
            while c.channels.len() < 20 && t0.elapsed() < Duration::from_secs(5) {
                c.next_message(Duration::from_millis(50), false).unwrap();
            }
            c.subscribe_all().unwrap();
            c
        })
        .collect()
}

#[test]
fn sixteen_viewers_that_never_read_leave_the_episode_and_memory_alone() {
    let _serial = serial();
    let mut w = world();
    let server = start(16);
    let (alone, _, _) = published_episode(&mut w, &server); // warm-up: every channel exists
    let (_, alone_wall, alone_publishing) = published_episode(&mut w, &server);
    eprintln!("alone: publishing {alone_publishing:?}");
    let rss0 = rss_mib();
    let viewers = stalled_viewers(&server, 16);
    std::thread::sleep(Duration::from_millis(200));
    let (with, wall, publishing) = published_episode(&mut w, &server);
    let rss1 = rss_mib();
    let stats = server.stats();
    eprintln!(
        "16 stalled viewers: episode {wall:?} (alone {alone_wall:?}), publishing {publishing:?}, \
         RSS {rss0:.0} -> {rss1:.0} MiB; {stats}"
    );
    assert_eq!(with, alone, "the episode's result changed");
    assert!(
        publishing.as_secs_f64() < 0.05 * wall.as_secs_f64(),
        "publishing took {publishing:?} of {wall:?}"
    );
    assert!(
        wall.as_secs_f64() < 1.5 * alone_wall.as_secs_f64() + 0.5,
        "{wall:?} vs {alone_wall:?} alone"
    );
    // each viewer's queue is bounded by bytes (32 MiB, shared payloads), and the payloads are
    // shared between the viewers
    assert!(rss1 - rss0 < 200.0, "RSS grew {:.0} MiB", rss1 - rss0);
    drop(viewers);
    let t0 = Instant::now();
    server.shutdown();
    assert!(t0.elapsed() < LiveServer::SHUTDOWN_BOUND);
}

#[test]
fn oversize_and_largest_allowed_subscribes_cost_the_episode_nothing() {
    let _serial = serial();
    let mut w = world();
    let server = start(16);
    let (alone, _, _) = published_episode(&mut w, &server);
    let (_, alone_wall, _) = published_episode(&mut w, &server);
    // 8 viewers, each sending one 13 MiB subscribe naming real channels, while the episode runs
    let big: String = {
        let subs: Vec<String> = (0..600_000)
            .map(|i| format!("{{\"id\":{i},\"channelId\":{}}}", 1 + i % 20))
            .collect();
        format!(
            "{{\"op\":\"subscribe\",\"subscriptions\":[{}]}}",
            subs.join(",")
        )
    };
    assert!(big.len() > 13 << 20);
    let senders: Vec<_> = (0..8)
        .map(|_| {
            let mut s = raw_upgraded(server.addr());
            let big = big.clone();
            std::thread::spawn(move || {
                let _ = s.write_all(&frame_header(true, 0x1, big.len()));
                let _ = s.write_all(big.as_bytes());
            })
        })
        .collect();
    // and 8 viewers sending subscribes just under the limit (8,000 real subscriptions each,
    // each re-sending the channel's latched messages), 20 times each during the episode
    let allowed: String = {
        let subs: Vec<String> = (0..8_000)
            .map(|i| format!("{{\"id\":{i},\"channelId\":{}}}", 1 + i % 20))
            .collect();
        format!(
            "{{\"op\":\"subscribe\",\"subscriptions\":[{}]}}",
            subs.join(",")
        )
    };
    assert!(allowed.len() < panonav_agent::live::MAX_CLIENT_MESSAGE);
    let busy: Vec<_> = (0..8)
        .map(|_| {
            let mut s = raw_upgraded(server.addr());
            let m = allowed.clone();
            std::thread::spawn(move || {
                for _ in 0..20 {
                    let _ = s.write_all(&frame_header(true, 0x1, m.len()));
                    let _ = s.write_all(m.as_bytes());
                    std::thread::sleep(Duration::from_millis(10));
                }
                s
            })
        })
        .collect();
    let (with, wall, publishing) = published_episode(&mut w, &server);
    for s in senders {
        s.join().unwrap();
    }
    let _busy: Vec<TcpStream> = busy.into_iter().map(|b| b.join().unwrap()).collect();
    let stats = server.shutdown();
    eprintln!("8 oversize and 8 x 20 largest subscribes: episode {wall:?} (alone {alone_wall:?}), publishing {publishing:?}; {stats}");
    assert_eq!(with, alone);
    assert!(publishing < Duration::from_millis(100), "{publishing:?}");
    assert!(
        wall.as_secs_f64() < 1.5 * alone_wall.as_secs_f64() + 0.5,
        "{wall:?} vs {alone_wall:?} alone"
    );
    let ends = ends(&stats);
    assert_eq!(
        ends.iter()
            .filter(|e| *e == "closed by the server (1009)")
            .count(),
        8,
        "{ends:?}"
    );
    assert_eq!(
        ends.iter()
            .filter(|e| *e == "closed by the server (1000)")
            .count(),
        8,
        "{ends:?}"
    );
}

#[test]
fn a_flood_of_fragments_is_cut_off_at_the_message_limit() {
    let _serial = serial();
    let server = start(16);
    let rss0 = rss_mib();
    // 20 clients, each starting a 63 MiB message in 1 MiB fragments: 16 are served (the cap)
    let floods: Vec<_> = (0..20)
        .map(|_| {
            let addr = server.addr();
            std::thread::spawn(move || {
                let mut s = TcpStream::connect(addr).unwrap();
                s.write_all(UPGRADE.as_bytes()).unwrap();
                let chunk = vec![b'a'; 1 << 20];
                let mut sent = 0usize;
                for i in 0..63 {
                    let h = frame_header(i == 62, if i == 0 { 0x1 } else { 0x0 }, chunk.len());
                    if s.write_all(&h).and_then(|_| s.write_all(&chunk)).is_err() {
                        break;
                    }
                    sent += chunk.len();
                }
                sent
            })
        })
        .collect();
    let mut peak = rss0;
    let t0 = Instant::now();
    while floods.iter().any(|f| !f.is_finished()) && t0.elapsed() < Duration::from_secs(60) {
        peak = peak.max(rss_mib());
        std::thread::sleep(Duration::from_millis(5));
    }
    let sent: Vec<usize> = floods.into_iter().map(|f| f.join().unwrap()).collect();
    let stats = server.shutdown();
    eprintln!("fragment flood: RSS {rss0:.0} -> peak {peak:.0} MiB; sent {sent:?}; {stats}");
    // each session ended at its first 1 MiB fragment (over the 256 KiB limit); what the client
    // sent after that was read and discarded for the closing handshake's 0.5 s, never kept:
    // the RSS bound below and the 1009 closes are what show it
    assert!(peak - rss0 < 64.0, "RSS grew {:.0} MiB", peak - rss0);
    // over the cap at once: refused (a slot freed by a session already cut off serves another)
    assert_eq!(stats.refused as usize + stats.viewers.len(), 20, "{stats}");
    assert!(stats.viewers.len() >= 16, "{stats}");
    assert!(
        ends(&stats)
            .iter()
            .all(|e| e == "closed by the server (1009)"),
        "{stats}"
    );
}
