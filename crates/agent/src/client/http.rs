//! [`OpenAiClient`]: a [`ChatModel`] over an OpenAI-compatible `/chat/completions` endpoint,
//! with timeouts, retries (backoff, jitter, Retry-After), a bound on requests in flight shared
//! by clones, token usage, and an API key that never appears in Debug output, errors or
//! answers (a server echoing it in a successful reply is scrubbed too). With a [`Cancel`]
//! ([`OpenAiClient::with_cancel`]) a call and its backoff waits end within [`Cancel::POLL`] of
//! the cancellation with [`ModelError::Interrupted`]: the exchange runs on a thread of its own
//! (ureq is blocking), which is left to finish or time out by itself.

use super::config::{ConfigError, ModelConfig};
use super::image_cache::ImageCache;
use super::request::build_body_cached;
use super::response::{parse_reply, truncate};
use super::retry::{is_retryable_status, retry_after_of, Backoff};
use super::secret::ApiKey;
use super::semaphore::Semaphore;
use crate::stop::Cancel;
use panonav_panorama::{ChatModel, ChatRequest, ChatResponse, ModelError};
use std::io::ErrorKind;
use std::sync::mpsc::{sync_channel, RecvTimeoutError};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};

/// How much of an error body goes into [`ModelError::Status`].
const ERROR_BODY_CHARS: usize = 500;

/// A chat client for one model on one OpenAI-compatible server. Clones share the connection
/// pool and the in-flight bound.
#[derive(Clone)]
pub struct OpenAiClient {
    shared: Arc<Shared>,
    /// Set when the run stops now: calls in flight and retries end with `Interrupted`.
    cancel: Option<Cancel>,
}

struct Shared {
    config: ModelConfig,
    endpoint: String,
    agent: ureq::Agent,
    api_key: Option<ApiKey>,
    gate: Semaphore,
    /// One step's images (six views and their dot matrices), encoded once per client.
    images: ImageCache,
}

/// Why one attempt failed, and whether another may succeed.
struct Failure {
    error: ModelError,
    retryable: bool,
    retry_after: Option<Duration>,
}

impl OpenAiClient {
    /// Validates `config` and reads the API key from the variable named by `api_key_env`.
    pub fn new(config: ModelConfig) -> Result<Self, ConfigError> {
        let key = match &config.api_key_env {
            Some(var) => Some(ApiKey::from_env(var)?),
            None => None,
        };
        Self::with_api_key(config, key)
    }

    /// Validates `config` and uses `api_key` (ignoring `api_key_env`).
    pub fn with_api_key(config: ModelConfig, api_key: Option<ApiKey>) -> Result<Self, ConfigError> {
        config.validate()?;
        // ring rather than aws-lc-rs keeps the build light; rustls deprecates its ring provider
        // only for lacking post-quantum key exchange, which these model servers do not need.
        #[allow(deprecated)]
        let provider = rustls::crypto::ring::default_provider();
        let tls = ureq::tls::TlsConfig::builder()
            .provider(ureq::tls::TlsProvider::Rustls)
            .unversioned_rustls_crypto_provider(Arc::new(provider))
            .build();
        let mut builder = ureq::Agent::config_builder();
        if is_loopback(&config.base_url) {
            // A proxy from the environment (HTTP_PROXY, ...) never serves a local server.
            builder = builder.proxy(None);
        }
        let agent: ureq::Agent = builder
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs_f64(config.timeout_s)))
            .timeout_connect(Some(Duration::from_secs_f64(config.connect_timeout_s)))
            .max_idle_connections_per_host(config.max_in_flight)
            .user_agent(concat!("panonav/", env!("CARGO_PKG_VERSION")))
            .tls_config(tls)
            .build()
            .into();
        Ok(Self {
            shared: Arc::new(Shared {
                endpoint: config.endpoint(),
                gate: Semaphore::new(config.max_in_flight),
                images: ImageCache::new(16),
                config,
                agent,
                api_key,
            }),
            cancel: None,
        })
    }

    /// Calls observe `cancel`: once it is set, a call waiting for its answer, for a permit or
    /// between retries returns [`ModelError::Interrupted`] within [`Cancel::POLL`].
    pub fn with_cancel(mut self, cancel: Cancel) -> Self {
        self.cancel = Some(cancel);
        self
    }

    pub fn config(&self) -> &ModelConfig {
        &self.shared.config
    }

    /// The `/chat/completions` URL requests go to.
    pub fn endpoint(&self) -> &str {
        &self.shared.endpoint
    }

    /// Requests in flight now, over all clones.
    pub fn in_flight(&self) -> usize {
        self.shared.gate.in_use()
    }

    fn backoff(&self) -> Backoff {
        Backoff {
            base: Duration::from_secs_f64(self.shared.config.retry_base_delay_s),
            max: Duration::from_secs_f64(self.shared.config.retry_max_delay_s),
        }
    }

    /// One HTTP exchange, holding an in-flight permit.
    fn attempt(&self, body: &[u8]) -> Result<ChatResponse, Failure> {
        let s = &*self.shared;
        let _permit = s.gate.acquire();
        let mut req = s
            .agent
            .post(&s.endpoint)
            .header("Content-Type", "application/json")
            .header("Accept", "application/json");
        if let Some(key) = &s.api_key {
            req = req.header("Authorization", key.bearer());
        }
        let mut resp = req.send(body).map_err(|e| self.transport_failure(e))?;
        let status = resp.status().as_u16();
        let header = |name: &str| resp.headers().get(name).and_then(|v| v.to_str().ok());
        let retry_after = retry_after_of(
            header("retry-after-ms"),
            header("retry-after"),
            SystemTime::now(),
        );
        let text = resp
            .body_mut()
            .read_to_string()
            .map_err(|e| self.transport_failure(e))?;
        if !(200..300).contains(&status) {
            return Err(Failure {
                error: ModelError::Status {
                    url: s.endpoint.clone(),
                    status,
                    body: truncate(text.trim(), ERROR_BODY_CHARS),
                },
                retryable: is_retryable_status(status),
                retry_after,
            });
        }
        let reply = parse_reply(&text).map_err(|error| Failure {
            error,
            retryable: false,
            retry_after: None,
        })?;
        // a server that echoes the request (headers included) must not put the key in the
        // answer, which is logged, kept in results and shown
        let text = match &s.api_key {
            Some(key) => key.scrub(&reply.text),
            None => reply.text,
        };
        Ok(ChatResponse {
            text,
            prompt_tokens: reply.prompt_tokens,
            completion_tokens: reply.completion_tokens,
            seconds: 0.0,
        })
    }

    /// [`Self::attempt`] on a thread of its own while this one watches `cancel`: a cancelled
    /// call returns at once and leaves the exchange (and its permit) to end by itself.
    fn attempt_cancellable(
        &self,
        body: &Arc<Vec<u8>>,
        cancel: &Cancel,
    ) -> Result<ChatResponse, Failure> {
        let interrupted = || Failure {
            error: ModelError::Interrupted,
            retryable: false,
            retry_after: None,
        };
        if cancel.is_cancelled() {
            return Err(interrupted());
        }
        let (tx, rx) = sync_channel(1);
        let (me, body) = (self.clone(), body.clone());
        std::thread::Builder::new()
            .name("panonav-http".into())
            .spawn(move || {
                let _ = tx.send(me.attempt(&body));
            })
            .map_err(|e| Failure {
                error: ModelError::Backend(format!("cannot start a request thread: {e}")),
                retryable: false,
                retry_after: None,
            })?;
        loop {
            match rx.recv_timeout(Cancel::POLL) {
                Ok(result) => return result,
                Err(RecvTimeoutError::Timeout) if cancel.is_cancelled() => {
                    return Err(interrupted())
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(Failure {
                        error: ModelError::Backend(
                            "the request thread ended without an answer".into(),
                        ),
                        retryable: false,
                        retry_after: None,
                    })
                }
            }
        }
    }

    fn transport_failure(&self, e: ureq::Error) -> Failure {
        let s = &*self.shared;
        let url = s.endpoint.clone();
        let unreachable = |detail: String, retryable: bool| Failure {
            error: ModelError::Unreachable {
                url: url.clone(),
                detail,
            },
            retryable,
            retry_after: None,
        };
        let timeout = || Failure {
            error: ModelError::Timeout {
                url: url.clone(),
                seconds: s.config.timeout_s,
            },
            retryable: s.config.retry_on_timeout,
            retry_after: None,
        };
        match e {
            ureq::Error::Timeout(ureq::Timeout::Connect | ureq::Timeout::Resolve) => unreachable(
                format!(
                    "no connection within connect_timeout_s = {} s",
                    s.config.connect_timeout_s
                ),
                true,
            ),
            ureq::Error::Timeout(_) => timeout(),
            ureq::Error::Io(io) => match io.kind() {
                ErrorKind::TimedOut | ErrorKind::WouldBlock => timeout(),
                ErrorKind::ConnectionRefused => {
                    unreachable("connection refused (nothing listens there)".into(), true)
                }
                _ => unreachable(format!("I/O error: {io}"), true),
            },
            ureq::Error::HostNotFound => unreachable("host name not found".into(), true),
            ureq::Error::ConnectionFailed => unreachable("connection failed".into(), true),
            ureq::Error::BadUri(detail) => Failure {
                error: ModelError::Backend(format!(
                    "bad URL {url}: {detail}; check base_url in the model config"
                )),
                retryable: false,
                retry_after: None,
            },
            ureq::Error::Tls(detail) => unreachable(format!("TLS failed: {detail}"), false),
            ureq::Error::Rustls(err) => unreachable(format!("TLS failed: {err}"), false),
            ureq::Error::Protocol(err) => Failure {
                error: ModelError::BadReply(format!(
                    "the server broke the HTTP protocol ({err}); is base_url an HTTP API?"
                )),
                retryable: true,
                retry_after: None,
            },
            other => Failure {
                error: ModelError::Backend(format!("HTTP request to {url} failed: {other}")),
                retryable: false,
                retry_after: None,
            },
        }
    }

    /// `error` with the API key removed from every string it carries.
    fn scrub(&self, error: ModelError) -> ModelError {
        let Some(key) = &self.shared.api_key else {
            return error;
        };
        match error {
            ModelError::Unreachable { url, detail } => ModelError::Unreachable {
                url: key.scrub(&url),
                detail: key.scrub(&detail),
            },
            ModelError::Timeout { url, seconds } => ModelError::Timeout {
                url: key.scrub(&url),
                seconds,
            },
            ModelError::Status { url, status, body } => ModelError::Status {
                url: key.scrub(&url),
                status,
                body: key.scrub(&body),
            },
            ModelError::BadReply(s) => ModelError::BadReply(key.scrub(&s)),
            ModelError::Backend(s) => ModelError::Backend(key.scrub(&s)),
            ModelError::Interrupted => ModelError::Interrupted,
        }
    }
}

/// Whether `url`'s host is this machine (localhost, 127.0.0.0/8, ::1).
fn is_loopback(url: &str) -> bool {
    let rest = url.split_once("://").map_or(url, |(_, r)| r);
    let authority = rest.split('/').next().unwrap_or("");
    let authority = authority.rsplit_once('@').map_or(authority, |(_, a)| a);
    let host = if let Some(v6) = authority.strip_prefix('[') {
        v6.split(']').next().unwrap_or("")
    } else {
        authority.split(':').next().unwrap_or("")
    };
    host.eq_ignore_ascii_case("localhost")
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

impl ChatModel for OpenAiClient {
    fn name(&self) -> String {
        format!(
            "openai:{}@{}",
            self.shared.config.model, self.shared.config.base_url
        )
    }

    /// Sends the request, retrying as configured. `seconds` in the answer is the whole call:
    /// queueing for a permit, every attempt and the waits between them. With a cancellation
    /// ([`Self::with_cancel`]) set, it returns [`ModelError::Interrupted`] within
    /// [`Cancel::POLL`], whether waiting for the server or between retries.
    fn chat(&self, request: &ChatRequest) -> Result<ChatResponse, ModelError> {
        let start = Instant::now();
        if self.cancel.as_ref().is_some_and(Cancel::is_cancelled) {
            return Err(ModelError::Interrupted);
        }
        let body = build_body_cached(&self.shared.config, request, Some(&self.shared.images))?;
        let bytes = Arc::new(
            serde_json::to_vec(&body)
                .map_err(|e| ModelError::Backend(format!("cannot serialise the request: {e}")))?,
        );
        let backoff = self.backoff();
        let retries = self.shared.config.retries;
        let mut attempt = 0;
        loop {
            let result = match &self.cancel {
                Some(cancel) => self.attempt_cancellable(&bytes, cancel),
                None => self.attempt(&bytes),
            };
            match result {
                Ok(mut reply) => {
                    reply.seconds = start.elapsed().as_secs_f64();
                    if reply.seconds >= SLOW_CALL_SECS {
                        tracing::info!(
                            model = %self.shared.config.model,
                            purpose = %request.purpose,
                            seconds = reply.seconds,
                            attempts = attempt + 1,
                            "slow model call"
                        );
                    }
                    return Ok(reply);
                }
                Err(f) if f.retryable && attempt < retries => {
                    let wait = backoff.delay(attempt, f.retry_after);
                    tracing::info!(
                        model = %self.shared.config.model,
                        purpose = %request.purpose,
                        retry = attempt + 1,
                        of = retries,
                        wait_ms = wait.as_millis() as u64,
                        "model call failed, retrying: {}",
                        self.scrub(f.error)
                    );
                    match &self.cancel {
                        Some(cancel) => {
                            if !cancel.sleep(wait) {
                                return Err(ModelError::Interrupted);
                            }
                        }
                        None => std::thread::sleep(wait),
                    }
                    attempt += 1;
                }
                Err(f) => {
                    let e = self.scrub(f.error);
                    if matches!(e, ModelError::Interrupted) {
                        return Err(e);
                    }
                    tracing::warn!(
                        model = %self.shared.config.model,
                        purpose = %request.purpose,
                        attempts = attempt + 1,
                        "model call failed: {e}"
                    );
                    return Err(e);
                }
            }
        }
    }
}

/// A model call that takes this long (seconds, retries included) is logged.
const SLOW_CALL_SECS: f64 = 30.0;

impl std::fmt::Debug for OpenAiClient {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.shared.config;
        f.debug_struct("OpenAiClient")
            .field("endpoint", &self.shared.endpoint)
            .field("model", &c.model)
            .field("flavor", &c.flavor)
            .field(
                "api_key",
                &self.shared.api_key.as_ref().map(|_| "<redacted>"),
            )
            .field("max_in_flight", &c.max_in_flight)
            .field("in_flight", &self.in_flight())
            .finish()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loopback_hosts_are_recognised() {
        for url in [
            "http://127.0.0.1:8080/v1",
            "http://localhost/v1",
            "http://127.1.2.3:1/v1",
            "http://[::1]:8000/v1",
            "https://user@LOCALHOST:9/v1",
        ] {
            assert!(is_loopback(url), "{url}");
        }
        for url in [
            "http://10.0.0.1:8080/v1",
            "https://api.example.invalid/v1",
            "http://[2001:db8::1]/v1",
        ] {
            assert!(!is_loopback(url), "{url}");
        }
    }
}
