//! The opening handshake, read and answered here rather than by tungstenite, so that every
//! connection gets an answer and none can hold a thread: the whole request head must arrive
//! within [`super::HANDSHAKE_DEADLINE`] and fit in [`MAX_REQUEST_HEAD`] bytes; a request that is
//! not a WebSocket upgrade gets `400 Bad Request` with a sentence saying what this port is, an
//! unsupported version `426`, a request without a subprotocol this server speaks `400` naming
//! them, a connection over the cap or during shutdown `503`, a head that never completes `408`.
//! An upgrade is answered `101` with `Sec-WebSocket-Accept` (RFC 6455 §4.2.2) and the chosen
//! subprotocol; the bytes the client sent after its head go to the WebSocket.

use super::SUBPROTOCOLS;
use std::io::{Read, Write};
use std::net::TcpStream;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The largest request head accepted (a browser's upgrade request is well under 2 KiB).
pub const MAX_REQUEST_HEAD: usize = 16 << 10;

/// A request that is a WebSocket upgrade this server accepts.
#[derive(Debug)]
pub(super) struct Upgrade {
    key: String,
    pub subprotocol: &'static str,
    /// Bytes after the request head (a client may send its first frame at once).
    pub leftover: Vec<u8>,
}

/// Why a connection was not upgraded: each is answered (except a peer that went away).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) enum Refusal {
    /// Not an HTTP request, or not a WebSocket upgrade (400).
    NotWebSocket(String),
    /// An upgrade for a WebSocket version other than 13 (426).
    Version,
    /// None of the offered subprotocols is one this server speaks (400).
    Subprotocol(String),
    /// The request head is larger than [`MAX_REQUEST_HEAD`] (431).
    HeadTooLarge,
    /// The head did not arrive within the deadline (408).
    Timeout,
    /// Too many connections (503).
    Busy { cap: usize },
    /// The server is stopping (503).
    Stopping,
    /// The peer closed or reset the connection before its head was complete: no answer.
    Gone,
}

impl Refusal {
    /// The HTTP status line's code and reason, and the body: one sentence for a person.
    fn answer(&self) -> (u16, &'static str, String) {
        const WHAT: &str = "This is PanoNav's live view, a Foxglove WebSocket server. Open it in \
                            Foxglove or Lichtblick (Open connection, Foxglove WebSocket, the \
                            ws:// address panonav printed)";
        match self {
            Refusal::NotWebSocket(why) => (
                400,
                "Bad Request",
                format!("{WHAT}; this request is not a WebSocket upgrade ({why}).\n"),
            ),
            Refusal::Version => (
                426,
                "Upgrade Required",
                "This server speaks WebSocket version 13 (RFC 6455) only.\n".into(),
            ),
            Refusal::Subprotocol(offered) => (
                400,
                "Bad Request",
                format!(
                    "{WHAT}; offer one of the subprotocols {} in Sec-WebSocket-Protocol \
                     (offered: {offered}).\n",
                    SUBPROTOCOLS.join(", ")
                ),
            ),
            Refusal::HeadTooLarge => (
                431,
                "Request Header Fields Too Large",
                format!("The request head is over {MAX_REQUEST_HEAD} bytes.\n"),
            ),
            Refusal::Timeout => (
                408,
                "Request Timeout",
                format!(
                    "The request head did not arrive within {} s.\n",
                    super::HANDSHAKE_DEADLINE.as_secs_f32()
                ),
            ),
            Refusal::Busy { cap } => (
                503,
                "Service Unavailable",
                format!(
                    "{cap} viewers are connected, the most this live view serves (--live-max-viewers); \
                     close one, or restart panonav with a higher cap.\n"
                ),
            ),
            Refusal::Stopping => (
                503,
                "Service Unavailable",
                "The episode has ended and the live view is closing.\n".into(),
            ),
            Refusal::Gone => (0, "", String::new()),
        }
    }

    /// Writes the answer (best effort, bounded by the socket's write timeout) unless the peer
    /// is gone. The status code written, if any.
    pub fn respond(&self, stream: &mut TcpStream) -> Option<u16> {
        let (code, reason, body) = self.answer();
        if code == 0 {
            return None;
        }
        let extra = if *self == Refusal::Version {
            "Sec-WebSocket-Version: 13\r\n"
        } else {
            ""
        };
        let text = format!(
            "HTTP/1.1 {code} {reason}\r\nContent-Type: text/plain; charset=utf-8\r\n\
             Content-Length: {}\r\nConnection: close\r\n{extra}\r\n{body}",
            body.len()
        );
        let _ = stream.set_write_timeout(Some(Duration::from_millis(500)));
        let _ = stream.write_all(text.as_bytes());
        let _ = stream.flush();
        Some(code)
    }
}

impl Upgrade {
    /// The `101 Switching Protocols` answer.
    pub fn accept(&self, stream: &mut TcpStream) -> std::io::Result<()> {
        let accept = tungstenite::handshake::derive_accept_key(self.key.as_bytes());
        let text = format!(
            "HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
             Sec-WebSocket-Accept: {accept}\r\nSec-WebSocket-Protocol: {}\r\n\r\n",
            self.subprotocol
        );
        let _ = stream.set_write_timeout(Some(Duration::from_millis(500)));
        stream.write_all(text.as_bytes())?;
        stream.flush()
    }
}

/// Reads the request head by `deadline` (checking `stop` at least every 100 ms) and decides.
pub(super) fn read_upgrade(
    stream: &mut TcpStream,
    deadline: Instant,
    stop: &AtomicBool,
) -> Result<Upgrade, Refusal> {
    let mut buf: Vec<u8> = Vec::with_capacity(2048);
    let mut chunk = [0u8; 2048];
    loop {
        if stop.load(Ordering::Relaxed) {
            return Err(Refusal::Stopping);
        }
        let now = Instant::now();
        if now >= deadline {
            return Err(Refusal::Timeout);
        }
        let wait = (deadline - now).min(Duration::from_millis(100));
        let _ = stream.set_read_timeout(Some(wait.max(Duration::from_millis(1))));
        match stream.read(&mut chunk) {
            Ok(0) => return Err(Refusal::Gone),
            Ok(n) => {
                buf.extend_from_slice(&chunk[..n]);
                if let Some(end) = head_end(&buf) {
                    let leftover = buf.split_off(end);
                    return parse_upgrade(&buf, leftover);
                }
                if buf.len() > MAX_REQUEST_HEAD {
                    return Err(Refusal::HeadTooLarge);
                }
                // a request line that is not HTTP at all is refused at once
                if looks_like_garbage(&buf) {
                    return Err(Refusal::NotWebSocket("it is not an HTTP request".into()));
                }
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock
                        | std::io::ErrorKind::TimedOut
                        | std::io::ErrorKind::Interrupted
                ) => {}
            Err(_) => return Err(Refusal::Gone),
        }
    }
}

/// The offset just past `\r\n\r\n`, if the head is complete.
fn head_end(buf: &[u8]) -> Option<usize> {
    buf.windows(4).position(|w| w == b"\r\n\r\n").map(|i| i + 4)
}

/// Whether the first bytes cannot begin an HTTP request line (`METHOD SP target SP HTTP/x`).
fn looks_like_garbage(buf: &[u8]) -> bool {
    let first_line = buf.split(|&b| b == b'\n').next().unwrap_or(buf);
    let method_len = first_line
        .iter()
        .take_while(|b| b.is_ascii_uppercase())
        .count();
    method_len == 0 && !first_line.is_empty()
        || method_len > 16
        || (method_len < first_line.len() && first_line[method_len] != b' ')
}

/// Parses a complete head and checks it is an upgrade this server takes.
fn parse_upgrade(head: &[u8], leftover: Vec<u8>) -> Result<Upgrade, Refusal> {
    let mut headers = [httparse::EMPTY_HEADER; 64];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(head) {
        Ok(httparse::Status::Complete(_)) => {}
        Ok(httparse::Status::Partial) => {
            return Err(Refusal::NotWebSocket("an incomplete request head".into()))
        }
        Err(httparse::Error::TooManyHeaders) => return Err(Refusal::HeadTooLarge),
        Err(e) => return Err(Refusal::NotWebSocket(format!("not HTTP: {e}"))),
    }
    let header = |name: &str| -> Option<String> {
        req.headers
            .iter()
            .filter(|h| h.name.eq_ignore_ascii_case(name))
            .map(|h| String::from_utf8_lossy(h.value).trim().to_string())
            .reduce(|a, b| format!("{a}, {b}"))
    };
    let has_token = |name: &str, token: &str| {
        header(name).is_some_and(|v| v.split(',').any(|t| t.trim().eq_ignore_ascii_case(token)))
    };
    let method = req.method.unwrap_or("");
    if method != "GET" {
        return Err(Refusal::NotWebSocket(format!("method {method}, not GET")));
    }
    if req.version != Some(1) {
        return Err(Refusal::NotWebSocket("HTTP/1.0".into()));
    }
    if !has_token("Upgrade", "websocket") || !has_token("Connection", "upgrade") {
        return Err(Refusal::NotWebSocket(
            "no Upgrade: websocket and Connection: Upgrade headers".into(),
        ));
    }
    if header("Sec-WebSocket-Version").as_deref() != Some("13") {
        return Err(Refusal::Version);
    }
    let key = header("Sec-WebSocket-Key")
        .filter(|k| !k.is_empty() && !k.contains(','))
        .ok_or_else(|| Refusal::NotWebSocket("no Sec-WebSocket-Key header".into()))?;
    let offered = header("Sec-WebSocket-Protocol");
    let subprotocol = choose_subprotocol(offered.as_deref())
        .ok_or_else(|| Refusal::Subprotocol(offered.unwrap_or_else(|| "none".into())))?;
    Ok(Upgrade {
        key,
        subprotocol,
        leftover,
    })
}

/// The subprotocol to answer a client's offer with: the first of [`SUBPROTOCOLS`] it offers.
pub(super) fn choose_subprotocol(offered: Option<&str>) -> Option<&'static str> {
    let offered: Vec<&str> = offered.unwrap_or("").split(',').map(str::trim).collect();
    SUBPROTOCOLS.iter().copied().find(|p| offered.contains(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    const UPGRADE: &str = "GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\n\
        Connection: keep-alive, Upgrade\r\nSec-WebSocket-Version: 13\r\n\
        Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\
        Sec-WebSocket-Protocol: foxglove.websocket.v1\r\n\r\n";

    #[test]
    fn an_upgrade_is_accepted_with_its_subprotocol_and_leftover_bytes() {
        let mut bytes = UPGRADE.as_bytes().to_vec();
        bytes.extend_from_slice(&[0x81, 0x80]);
        let end = head_end(&bytes).unwrap();
        let up = parse_upgrade(&bytes[..end], bytes[end..].to_vec()).unwrap();
        assert_eq!(up.subprotocol, "foxglove.websocket.v1");
        assert_eq!(up.leftover, [0x81, 0x80]);
        // RFC 6455's example key and answer
        assert_eq!(
            tungstenite::handshake::derive_accept_key(up.key.as_bytes()),
            "s3pPLMBiTxaQ9kYGzzhZRbK+xOo="
        );
    }

    #[test]
    fn what_is_not_an_upgrade_says_why() {
        let plain = b"GET / HTTP/1.1\r\nHost: x\r\n\r\n";
        assert!(matches!(
            parse_upgrade(plain, vec![]),
            Err(Refusal::NotWebSocket(_))
        ));
        let v8 = UPGRADE.replace("Version: 13", "Version: 8");
        assert_eq!(
            parse_upgrade(v8.as_bytes(), vec![]).unwrap_err(),
            Refusal::Version
        );
        let chat = UPGRADE.replace("foxglove.websocket.v1", "chat");
        assert!(matches!(
            parse_upgrade(chat.as_bytes(), vec![]),
            Err(Refusal::Subprotocol(o)) if o == "chat"
        ));
        assert!(looks_like_garbage(b"\x16\x03\x01\x02\x00"));
        assert!(looks_like_garbage(b"hello world"));
        assert!(!looks_like_garbage(b"GET /"));
        assert!(!looks_like_garbage(b"GE"));
    }

    #[test]
    fn the_subprotocols_are_chosen_in_the_servers_order() {
        assert_eq!(
            choose_subprotocol(Some("foxglove.websocket.v1")),
            Some("foxglove.websocket.v1")
        );
        assert_eq!(choose_subprotocol(Some("chat")), None);
        assert_eq!(choose_subprotocol(None), None);
    }
}
