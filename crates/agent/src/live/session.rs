//! One connection's thread: the handshake ([`super::handshake`]), then the WebSocket session on
//! a non-blocking socket, alternating between writing what its outbox holds (never more than
//! one batch inside tungstenite's buffer, so a viewer that does not read holds at most its
//! outbox's bytes and one batch) and reading what the viewer sent (at most
//! [`super::MAX_CLIENT_MESSAGE`] a message or frame; `subscribe`s handled here, on this
//! thread, against a snapshot of the latched messages), then the closing handshake: a Close
//! frame with a code (1000 at the end of the episode or evaluation, 1001 when stopped by a
//! signal, 1002 for a protocol error, 1009 for an oversize message), the viewer's Close
//! awaited for a moment, the socket shut. The thread ends with its connection.

use super::handshake::{read_upgrade, Refusal};
use super::outbox::{Closing, Outbox, Pending};
use super::registry::{Shared, Viewer};
use std::collections::HashMap;
use std::net::TcpStream;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tungstenite::protocol::frame::coding::CloseCode;
use tungstenite::protocol::{CloseFrame, Role, WebSocketConfig};
use tungstenite::{Error as WsError, Message, WebSocket};

/// How long a session's thread sleeps when it has nothing to write, before it looks at its
/// outbox and reads the socket again: what a viewer's latency can add.
const POLL: Duration = Duration::from_millis(10);
/// Data messages (and bytes) moved from the outbox into the socket's buffer at a time.
const BATCH_MESSAGES: usize = 32;
const BATCH_BYTES: usize = 4 << 20;
/// How long the closing handshake may take (our Close written, the viewer's awaited).
pub(super) const CLOSE_GRACE: Duration = Duration::from_millis(500);

/// Serves one accepted connection to its end.
pub(super) fn serve(mut stream: TcpStream, id: u64, peer: String, shared: Arc<Shared>) {
    let _ = stream.set_nodelay(true);
    let deadline = Instant::now() + super::HANDSHAKE_DEADLINE;
    let mut upgrade = match read_upgrade(&mut stream, deadline, &shared.stop) {
        Ok(u) => u,
        Err(refusal) => {
            refusal.respond(&mut stream);
            let _ = stream.shutdown(std::net::Shutdown::Both);
            return;
        }
    };
    if shared.stop.load(Ordering::Relaxed) {
        Refusal::Stopping.respond(&mut stream);
        return;
    }
    if upgrade.accept(&mut stream).is_err() || stream.set_nonblocking(true).is_err() {
        return;
    }
    let config = WebSocketConfig::default()
        .read_buffer_size(16 << 10)
        .write_buffer_size(64 << 10)
        .max_message_size(Some(super::MAX_CLIENT_MESSAGE))
        .max_frame_size(Some(super::MAX_CLIENT_MESSAGE));
    let mut ws = WebSocket::from_partially_read(
        stream,
        std::mem::take(&mut upgrade.leftover),
        Role::Server,
        Some(config),
    );
    let (inlet, mut outbox) =
        Outbox::new(shared.options.client_backlog, shared.options.client_bytes);
    let viewer = Arc::new(Viewer {
        id,
        peer,
        subprotocol: upgrade.subprotocol,
        outbox: inlet,
        subscriptions: Mutex::new(HashMap::new()),
    });
    let Some(viewer) = shared.join(viewer) else {
        close_handshake(
            &mut ws,
            CloseCode::Away,
            "the live view is closing",
            Readable::Yes,
        );
        return;
    };
    let end = run(&mut ws, &mut outbox, &viewer, &shared);
    outbox.finish();
    let description = match end {
        End::Server(code, reason, readable) => {
            close_handshake(&mut ws, code, reason, readable);
            format!("closed by the server ({})", u16::from(code))
        }
        End::Viewer => {
            // tungstenite queued the reply to the viewer's Close: write it out
            let t0 = Instant::now();
            while t0.elapsed() < CLOSE_GRACE && would_block(ws.flush()) {
                std::thread::sleep(Duration::from_millis(5));
            }
            "closed by the viewer".to_string()
        }
        End::Lost(why) => format!("connection lost ({why})"),
    };
    let _ = ws.get_ref().shutdown(std::net::Shutdown::Both);
    shared.leave(&viewer, description);
}

/// Whether a session's incoming frames can still be parsed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Readable {
    Yes,
    No,
}

/// How a session ended.
enum End {
    /// We close, with this code and reason; whether the viewer's frames can still be read
    /// (after a protocol or size error they cannot: what it sends is discarded unread).
    Server(CloseCode, &'static str, Readable),
    /// The viewer sent its Close.
    Viewer,
    /// The socket failed.
    Lost(String),
}

fn would_block(r: Result<(), WsError>) -> bool {
    matches!(r, Err(WsError::Io(ref e)) if e.kind() == std::io::ErrorKind::WouldBlock)
}

fn run(
    ws: &mut WebSocket<TcpStream>,
    outbox: &mut Outbox,
    viewer: &Viewer,
    shared: &Shared,
) -> End {
    // whether tungstenite's buffer still holds what was written: then nothing more goes in
    let mut unflushed = false;
    loop {
        if unflushed {
            match ws.flush() {
                Ok(()) => unflushed = false,
                Err(WsError::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                Err(e) => return End::Lost(e.to_string()),
            }
        }
        if unflushed {
            // the viewer is not reading: wait, but wake for a close
            if let Some(c) = outbox.wait_closing(POLL) {
                return closing(c);
            }
        } else {
            let batch = outbox.take(POLL, BATCH_MESSAGES, BATCH_BYTES);
            if let Some(c) = batch.closing {
                return closing(c);
            }
            let idle = batch.is_empty();
            for text in batch.control {
                if let Err(e) = write(ws, Message::text(text), &mut unflushed) {
                    return e;
                }
            }
            for p in batch.data {
                if let Err(e) = write(ws, data_frame(&p), &mut unflushed) {
                    return e;
                }
            }
            if !idle && !unflushed {
                match ws.flush() {
                    Ok(()) => {}
                    Err(WsError::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
                        unflushed = true
                    }
                    Err(e) => return End::Lost(e.to_string()),
                }
            }
        }
        if let Some(end) = read_all(ws, viewer, shared) {
            return end;
        }
    }
}

fn closing(c: Closing) -> End {
    match c {
        Closing::Ended => End::Server(CloseCode::Normal, "the episode ended", Readable::Yes),
        Closing::GoingAway => End::Server(CloseCode::Away, "panonav is stopping", Readable::Yes),
    }
}

/// Writes one message into tungstenite's buffer (which tries the socket).
fn write(ws: &mut WebSocket<TcpStream>, m: Message, unflushed: &mut bool) -> Result<(), End> {
    match ws.write(m) {
        Ok(()) => Ok(()),
        // the frame is in the buffer; the socket is full
        Err(WsError::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
            *unflushed = true;
            Ok(())
        }
        Err(e) => Err(End::Lost(e.to_string())),
    }
}

/// A binary `MessageData` frame: opcode 0x01, subscription id (u32 LE), log time (u64 LE),
/// the message.
fn data_frame(p: &Pending) -> Message {
    let mut b = Vec::with_capacity(13 + p.payload.len());
    b.push(0x01);
    b.extend_from_slice(&p.subscription.to_le_bytes());
    b.extend_from_slice(&p.t_ns.to_le_bytes());
    b.extend_from_slice(&p.payload);
    Message::binary(b)
}

/// Reads what the viewer sent until the socket has nothing more (at most 64 messages, so
/// that a chatty viewer cannot keep its thread from writing).
fn read_all(ws: &mut WebSocket<TcpStream>, viewer: &Viewer, shared: &Shared) -> Option<End> {
    for _ in 0..64 {
        match ws.read() {
            Ok(Message::Text(t)) => on_text(t.as_str(), viewer, shared),
            Ok(Message::Close(_)) => return Some(End::Viewer),
            Ok(_) => {}
            Err(WsError::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => return None,
            Err(WsError::Capacity(_)) => {
                return Some(End::Server(
                    CloseCode::Size,
                    "a client message is limited to 256 KiB",
                    Readable::No,
                ))
            }
            Err(WsError::Protocol(_)) | Err(WsError::Utf8(_)) => {
                return Some(End::Server(
                    CloseCode::Protocol,
                    "WebSocket protocol error",
                    Readable::No,
                ))
            }
            Err(WsError::ConnectionClosed) | Err(WsError::AlreadyClosed) => {
                return Some(End::Viewer)
            }
            Err(e) => return Some(End::Lost(e.to_string())),
        }
    }
    None
}

/// Our Close frame, written within [`CLOSE_GRACE`], then the viewer's awaited for what is
/// left of it: read as frames when they can be parsed, else discarded unread (so that the
/// socket is not reset under our Close while the viewer is still sending).
fn close_handshake(
    ws: &mut WebSocket<TcpStream>,
    code: CloseCode,
    reason: &'static str,
    readable: Readable,
) {
    let t0 = Instant::now();
    let mut r = ws.close(Some(CloseFrame {
        code,
        reason: reason.into(),
    }));
    while t0.elapsed() < CLOSE_GRACE && would_block(r) {
        std::thread::sleep(Duration::from_millis(5));
        r = ws.flush();
    }
    if readable == Readable::No {
        let _ = ws.get_ref().shutdown(std::net::Shutdown::Write);
        let mut sink = [0u8; 64 << 10];
        while t0.elapsed() < CLOSE_GRACE {
            match std::io::Read::read(&mut ws.get_ref(), &mut sink) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(Duration::from_millis(5));
                }
                Err(_) => break,
            }
        }
        return;
    }
    while t0.elapsed() < CLOSE_GRACE {
        match ws.read() {
            Ok(_) => {}
            Err(WsError::Io(e)) if e.kind() == std::io::ErrorKind::WouldBlock => {
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(_) => break,
        }
    }
}

/// `subscribe` and `unsubscribe`; anything else is ignored (the server advertises no
/// capabilities). A subscription to an unknown channel is skipped.
fn on_text(text: &str, viewer: &Viewer, shared: &Shared) {
    let Ok(v) = serde_json::from_str::<serde_json::Value>(text) else {
        return;
    };
    match v.get("op").and_then(|o| o.as_str()) {
        Some("subscribe") => {
            // each channel once (the last subscription naming it, as a repeated subscribe
            // replaces the earlier one), so that the work under the registry's lock is bounded
            // by the channels, not by the message
            let mut wanted = std::collections::BTreeMap::new();
            for s in v
                .get("subscriptions")
                .and_then(|s| s.as_array())
                .into_iter()
                .flatten()
            {
                let (Some(sub), Some(ch)) = (
                    s.get("id").and_then(|x| x.as_u64()),
                    s.get("channelId").and_then(|x| x.as_u64()),
                ) else {
                    continue;
                };
                if let (Ok(sub), Ok(ch)) = (u32::try_from(sub), u32::try_from(ch)) {
                    wanted.insert(ch, sub);
                }
            }
            // what the channels last carried comes with them: a late viewer has it at once
            shared.subscribe(viewer, &wanted);
        }
        Some("unsubscribe") => {
            let ids: Vec<u64> = v
                .get("subscriptionIds")
                .and_then(|s| s.as_array())
                .into_iter()
                .flatten()
                .filter_map(|x| x.as_u64())
                .collect();
            super::lock(&viewer.subscriptions).retain(|_, sub| !ids.contains(&(*sub as u64)));
        }
        _ => {}
    }
}
