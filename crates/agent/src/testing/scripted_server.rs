//! [`ScriptedServer`]: a small HTTP/1.1 server on `127.0.0.1:0` that answers every request with
//! what a handler scripts ([`ScriptedReply`]: status, body, headers, delay, or a hang-up), records
//! each request, and counts how many it handles at once. One request per connection
//! (`Connection: close`); it stops on drop; it accepts at most [`ScriptedServer::MAX_CONNECTIONS`].

use serde_json::Value;
use std::io::{self, BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const MAX_HEADER_BYTES: usize = 64 * 1024;
const MAX_BODY_BYTES: usize = 256 * 1024 * 1024;
const READ_TIMEOUT: Duration = Duration::from_secs(10);

/// One request as the server read it.
#[derive(Debug, Clone)]
pub struct RecordedRequest {
    /// 0 for the first request the server read, then 1, 2, ...
    pub index: usize,
    pub method: String,
    pub path: String,
    /// Header names lower-cased, in arrival order.
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl RecordedRequest {
    /// The first value of header `name` (any case).
    pub fn header(&self, name: &str) -> Option<&str> {
        let name = name.to_ascii_lowercase();
        self.headers
            .iter()
            .find(|(k, _)| *k == name)
            .map(|(_, v)| v.as_str())
    }

    pub fn body_text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// The body as JSON, or None if it is not JSON.
    pub fn json(&self) -> Option<Value> {
        serde_json::from_slice(&self.body).ok()
    }
}

/// What the server does with one request.
#[derive(Debug, Clone)]
pub struct ScriptedReply {
    pub status: u16,
    pub body: String,
    /// Waited before answering (cut short when the server stops).
    pub delay: Duration,
    /// Extra response headers (`Retry-After`, ...).
    pub headers: Vec<(String, String)>,
    /// Close the connection without answering.
    pub hang_up: bool,
}

impl ScriptedReply {
    pub fn new(status: u16, body: impl Into<String>) -> Self {
        Self {
            status,
            body: body.into(),
            delay: Duration::ZERO,
            headers: Vec::new(),
            hang_up: false,
        }
    }

    /// HTTP 200 with a chat completion whose content is `text` (usage 10 prompt, 5 completion).
    pub fn chat(text: &str) -> Self {
        Self::new(200, chat_completion_json(text, 10, 5))
    }

    /// Close the connection without a response.
    pub fn hang_up() -> Self {
        Self {
            hang_up: true,
            ..Self::new(0, "")
        }
    }

    pub fn with_delay(mut self, delay: Duration) -> Self {
        self.delay = delay;
        self
    }

    pub fn with_header(mut self, name: impl Into<String>, value: impl Into<String>) -> Self {
        self.headers.push((name.into(), value.into()));
        self
    }
}

/// An OpenAI chat-completion body with `text` as the first choice's content.
pub fn chat_completion_json(text: &str, prompt_tokens: u64, completion_tokens: u64) -> String {
    serde_json::json!({
        "id": "chatcmpl-scripted",
        "object": "chat.completion",
        "created": 0,
        "model": "scripted",
        "choices": [{
            "index": 0,
            "message": {"role": "assistant", "content": text},
            "finish_reason": "stop"
        }],
        "usage": {
            "prompt_tokens": prompt_tokens,
            "completion_tokens": completion_tokens,
            "total_tokens": prompt_tokens + completion_tokens
        }
    })
    .to_string()
}

type Handler = dyn Fn(&RecordedRequest) -> ScriptedReply + Send + Sync;

struct State {
    handler: Box<Handler>,
    requests: Mutex<Vec<RecordedRequest>>,
    next_index: AtomicUsize,
    handling: AtomicUsize,
    peak_handling: AtomicUsize,
    stop: AtomicBool,
}

/// A scripted OpenAI-compatible server; see the module doc.
pub struct ScriptedServer {
    addr: SocketAddr,
    state: Arc<State>,
    accept: Option<JoinHandle<()>>,
}

impl ScriptedServer {
    /// Connections accepted over the server's life; later ones are closed at once.
    pub const MAX_CONNECTIONS: usize = 10_000;

    /// Starts the server; panics if 127.0.0.1 cannot be bound (use [`Self::try_start`] to
    /// handle that).
    pub fn start(
        handler: impl Fn(&RecordedRequest) -> ScriptedReply + Send + Sync + 'static,
    ) -> Self {
        Self::try_start(handler).expect("cannot bind a test server on 127.0.0.1:0")
    }

    pub fn try_start(
        handler: impl Fn(&RecordedRequest) -> ScriptedReply + Send + Sync + 'static,
    ) -> io::Result<Self> {
        let listener = TcpListener::bind(("127.0.0.1", 0))?;
        let addr = listener.local_addr()?;
        let state = Arc::new(State {
            handler: Box::new(handler),
            requests: Mutex::new(Vec::new()),
            next_index: AtomicUsize::new(0),
            handling: AtomicUsize::new(0),
            peak_handling: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
        });
        let st = state.clone();
        let accept = std::thread::Builder::new()
            .name("scripted-server".into())
            .spawn(move || accept_loop(listener, st))?;
        Ok(Self {
            addr,
            state,
            accept: Some(accept),
        })
    }

    /// The API root to put in a model config: `http://127.0.0.1:PORT/v1`.
    pub fn url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Every request read so far, in arrival order.
    pub fn requests(&self) -> Vec<RecordedRequest> {
        self.state
            .requests
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }

    pub fn request_count(&self) -> usize {
        self.state
            .requests
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .len()
    }

    /// The most requests that were between "read" and "answered" at one time.
    pub fn peak_concurrent_requests(&self) -> usize {
        self.state.peak_handling.load(Ordering::SeqCst)
    }
}

impl Drop for ScriptedServer {
    fn drop(&mut self) {
        self.state.stop.store(true, Ordering::SeqCst);
        // Wake the blocking accept.
        let _ = TcpStream::connect_timeout(&self.addr, Duration::from_secs(1));
        if let Some(t) = self.accept.take() {
            let _ = t.join();
        }
    }
}

fn accept_loop(listener: TcpListener, state: Arc<State>) {
    for (n, conn) in listener.incoming().enumerate() {
        if state.stop.load(Ordering::SeqCst) || n >= ScriptedServer::MAX_CONNECTIONS {
            break;
        }
        let Ok(stream) = conn else { continue };
        let st = state.clone();
        let _ = std::thread::Builder::new()
            .name("scripted-conn".into())
            .spawn(move || {
                let _ = serve_one(stream, &st);
            });
    }
}

fn serve_one(stream: TcpStream, state: &State) -> io::Result<()> {
    stream.set_read_timeout(Some(READ_TIMEOUT))?;
    let mut reader = BufReader::new(stream.try_clone()?);
    let Some(mut request) = read_request(&mut reader)? else {
        return Ok(());
    };
    request.index = state.next_index.fetch_add(1, Ordering::SeqCst);
    state
        .requests
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(request.clone());

    let now = state.handling.fetch_add(1, Ordering::SeqCst) + 1;
    state.peak_handling.fetch_max(now, Ordering::SeqCst);
    let reply = catch_unwind(AssertUnwindSafe(|| (state.handler)(&request))).unwrap_or_else(|_| {
        ScriptedReply::new(
            500,
            r#"{"error":{"message":"the scripted handler panicked"}}"#,
        )
    });
    let deadline = Instant::now() + reply.delay;
    while Instant::now() < deadline && !state.stop.load(Ordering::SeqCst) {
        std::thread::sleep((deadline - Instant::now()).min(Duration::from_millis(10)));
    }
    state.handling.fetch_sub(1, Ordering::SeqCst);

    let mut stream = stream;
    if reply.hang_up {
        return stream.shutdown(std::net::Shutdown::Both);
    }
    let mut head = format!(
        "HTTP/1.1 {} {}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n",
        reply.status,
        reason(reply.status),
        reply.body.len()
    );
    for (k, v) in &reply.headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes())?;
    stream.write_all(reply.body.as_bytes())?;
    stream.flush()
}

/// Reads one request; None when the peer closed before sending one.
fn read_request(reader: &mut BufReader<TcpStream>) -> io::Result<Option<RecordedRequest>> {
    let mut line = String::new();
    if reader.read_line(&mut line)? == 0 {
        return Ok(None);
    }
    let mut parts = line.split_whitespace();
    let (Some(method), Some(path)) = (parts.next(), parts.next()) else {
        return Err(io::Error::new(
            io::ErrorKind::InvalidData,
            "bad request line",
        ));
    };
    let (method, path) = (method.to_string(), path.to_string());
    let mut headers = Vec::new();
    let mut header_bytes = line.len();
    loop {
        let mut h = String::new();
        let n = reader.read_line(&mut h)?;
        header_bytes += n;
        if n == 0 || header_bytes > MAX_HEADER_BYTES {
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                "headers cut or too long",
            ));
        }
        let h = h.trim_end_matches(['\r', '\n']);
        if h.is_empty() {
            break;
        }
        if let Some((k, v)) = h.split_once(':') {
            headers.push((k.trim().to_ascii_lowercase(), v.trim().to_string()));
        }
    }
    let get = |name: &str| {
        headers
            .iter()
            .find(|(k, _)| k == name)
            .map(|(_, v)| v.clone())
    };
    let body = if get("transfer-encoding").is_some_and(|v| v.eq_ignore_ascii_case("chunked")) {
        read_chunked(reader)?
    } else {
        let len: usize = get("content-length")
            .and_then(|v| v.parse().ok())
            .unwrap_or(0);
        if len > MAX_BODY_BYTES {
            return Err(io::Error::new(io::ErrorKind::InvalidData, "body too large"));
        }
        let mut body = vec![0; len];
        reader.read_exact(&mut body)?;
        body
    };
    Ok(Some(RecordedRequest {
        index: 0,
        method,
        path,
        headers,
        body,
    }))
}

fn read_chunked(reader: &mut BufReader<TcpStream>) -> io::Result<Vec<u8>> {
    let mut body = Vec::new();
    loop {
        let mut size_line = String::new();
        reader.read_line(&mut size_line)?;
        let size_hex = size_line.trim().split(';').next().unwrap_or("");
        let size = usize::from_str_radix(size_hex, 16)
            .map_err(|_| io::Error::new(io::ErrorKind::InvalidData, "bad chunk size"))?;
        if size == 0 {
            // Trailers until an empty line.
            loop {
                let mut t = String::new();
                if reader.read_line(&mut t)? == 0 || t.trim().is_empty() {
                    return Ok(body);
                }
            }
        }
        if body.len() + size > MAX_BODY_BYTES {
            return Err(io::Error::new(io::ErrorKind::InvalidData, "body too large"));
        }
        let start = body.len();
        body.resize(start + size, 0);
        reader.read_exact(&mut body[start..])?;
        let mut crlf = [0u8; 2];
        reader.read_exact(&mut crlf)?;
    }
}

fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        400 => "Bad Request",
        401 => "Unauthorized",
        404 => "Not Found",
        408 => "Request Timeout",
        429 => "Too Many Requests",
        500 => "Internal Server Error",
        502 => "Bad Gateway",
        503 => "Service Unavailable",
        504 => "Gateway Timeout",
        _ => "Status",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn raw_post(addr: SocketAddr, body: &str, chunked: bool) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        let req = if chunked {
            let half = body.len() / 2;
            format!(
                "POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nTransfer-Encoding: chunked\r\nX-Test: yes\r\n\r\n{:x}\r\n{}\r\n{:x}\r\n{}\r\n0\r\n\r\n",
                half,
                &body[..half],
                body.len() - half,
                &body[half..]
            )
        } else {
            format!(
                "POST /v1/chat/completions HTTP/1.1\r\nHost: x\r\nContent-Length: {}\r\nX-Test: yes\r\n\r\n{}",
                body.len(),
                body
            )
        };
        s.write_all(req.as_bytes()).unwrap();
        let mut out = String::new();
        s.read_to_string(&mut out).unwrap();
        out
    }

    #[test]
    fn records_requests_and_sends_scripted_replies() {
        let server = ScriptedServer::start(|r| {
            if r.index == 0 {
                ScriptedReply::new(503, "busy").with_header("Retry-After", "1")
            } else {
                ScriptedReply::chat("hi")
            }
        });
        let first = raw_post(server.addr(), r#"{"a":1}"#, false);
        assert!(first.starts_with("HTTP/1.1 503"), "{first}");
        assert!(first.contains("Retry-After: 1"));
        assert!(first.ends_with("busy"));
        let second = raw_post(server.addr(), r#"{"b":2}"#, true);
        assert!(second.starts_with("HTTP/1.1 200"), "{second}");
        assert!(second.contains("\"content\":\"hi\""));
        let reqs = server.requests();
        assert_eq!(reqs.len(), 2);
        assert_eq!(reqs[0].method, "POST");
        assert_eq!(reqs[0].path, "/v1/chat/completions");
        assert_eq!(reqs[0].header("x-test"), Some("yes"));
        assert_eq!(reqs[0].json().unwrap()["a"], 1);
        assert_eq!(reqs[1].json().unwrap()["b"], 2, "chunked body decoded");
        assert_eq!(reqs[1].index, 1);
        assert!(server.url().starts_with("http://127.0.0.1:"));
    }

    #[test]
    fn a_panicking_handler_answers_500() {
        let server = ScriptedServer::start(|_| panic!("scripted failure"));
        let out = raw_post(server.addr(), "{}", false);
        assert!(out.starts_with("HTTP/1.1 500"), "{out}");
    }

    #[test]
    fn drop_stops_a_long_delay_quickly() {
        let server =
            ScriptedServer::start(|_| ScriptedReply::chat("x").with_delay(Duration::from_secs(60)));
        let addr = server.addr();
        let t = std::thread::spawn(move || {
            let mut s = TcpStream::connect(addr).unwrap();
            s.write_all(b"POST / HTTP/1.1\r\nContent-Length: 0\r\n\r\n")
                .unwrap();
            let mut out = String::new();
            let _ = s.read_to_string(&mut out);
        });
        while server.request_count() == 0 {
            std::thread::sleep(Duration::from_millis(5));
        }
        let start = Instant::now();
        drop(server);
        t.join().unwrap();
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "{:?}",
            start.elapsed()
        );
    }
}
