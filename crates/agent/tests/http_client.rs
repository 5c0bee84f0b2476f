//! The OpenAI-compatible client against the scripted server: request shape, retries, timeouts,
//! errors, the API key's secrecy (errors and answers) and the in-flight bound, cancellation of
//! a call in flight and of the backoff waits.

use image::RgbImage;
use panonav_agent::client::{
    ApiKey, ConfigError, ImageFormat, ModelConfig, OpenAiClient, ServerFlavor,
};
use panonav_agent::testing::{ScriptedReply, ScriptedServer};
use panonav_agent::Cancel;
use panonav_panorama::{ChatModel, ChatRequest, Message, ModelError, Part, ResponseSchema, Role};
use serde_json::json;
use std::sync::Arc;
use std::time::{Duration, Instant};

fn config(url: &str) -> ModelConfig {
    let mut c = ModelConfig::new(url, "test-model");
    c.retry_base_delay_s = 0.01;
    c.retry_max_delay_s = 2.0;
    c.timeout_s = 10.0;
    c
}

fn image(seed: u8) -> Arc<RgbImage> {
    Arc::new(RgbImage::from_fn(16, 12, move |x, y| {
        image::Rgb([x as u8 * 10, y as u8 * 10, seed])
    }))
}

fn decision_schema() -> ResponseSchema {
    ResponseSchema {
        name: "decision".into(),
        schema: json!({
            "type": "object",
            "properties": {
                "direction": {"type": "integer", "minimum": 1, "maximum": 6},
                "found": {"type": "boolean"},
                "reason": {"type": "string"}
            },
            "required": ["direction", "found", "reason"]
        }),
    }
}

fn two_image_request() -> ChatRequest {
    ChatRequest {
        messages: vec![
            Message::system("Describe the views in JSON."),
            Message {
                role: Role::User,
                parts: vec![
                    Part::Text("Direction 1 (0°) and direction 2 (60° right):".into()),
                    Part::Image(image(1)),
                    Part::Image(image(2)),
                ],
            },
        ],
        response_schema: Some(decision_schema()),
        purpose: "local:1".into(),
    }
}

fn text_request() -> ChatRequest {
    ChatRequest {
        messages: vec![Message::user("Which direction? Answer in JSON.")],
        response_schema: Some(decision_schema()),
        purpose: "decision".into(),
    }
}

#[test]
fn request_shape_images_schema_and_usage() {
    let server = ScriptedServer::start(|_| {
        ScriptedReply::new(
            200,
            panonav_agent::testing::chat_completion_json(r#"{"direction":2}"#, 321, 17),
        )
    });
    let client = OpenAiClient::new(config(&server.url())).unwrap();
    let reply = client.chat(&two_image_request()).unwrap();
    assert_eq!(reply.text, r#"{"direction":2}"#);
    assert_eq!(reply.prompt_tokens, Some(321));
    assert_eq!(reply.completion_tokens, Some(17));
    assert!(reply.seconds > 0.0);

    let reqs = server.requests();
    assert_eq!(reqs.len(), 1);
    let r = &reqs[0];
    assert_eq!(r.method, "POST");
    assert_eq!(r.path, "/v1/chat/completions");
    assert!(r
        .header("content-type")
        .unwrap()
        .starts_with("application/json"));
    assert_eq!(
        r.header("authorization"),
        None,
        "no key configured, none sent"
    );
    let body = r.json().expect("the body is JSON");
    assert_eq!(body["model"], "test-model");
    let messages = body["messages"].as_array().unwrap();
    assert_eq!(messages.len(), 2);
    assert_eq!(messages[0]["role"], "system");
    let parts = messages[1]["content"].as_array().unwrap();
    let images: Vec<&str> = parts
        .iter()
        .filter(|p| p["type"] == "image_url")
        .map(|p| p["image_url"]["url"].as_str().unwrap())
        .collect();
    assert_eq!(images.len(), 2, "two images given, two sent");
    assert!(images
        .iter()
        .all(|u| u.starts_with("data:image/png;base64,")));
    assert_ne!(images[0], images[1]);
    assert_eq!(parts[0]["type"], "text");
    let rf = &body["response_format"];
    assert_eq!(rf["type"], "json_schema");
    assert_eq!(rf["json_schema"]["name"], "decision");
    assert_eq!(rf["json_schema"]["schema"], decision_schema().schema);
    assert!(rf["json_schema"]["strict"].is_boolean());
}

#[test]
fn jpeg_images_and_llamacpp_string_content() {
    let server = ScriptedServer::start(|_| ScriptedReply::chat("ok"));
    let mut c = config(&server.url()).with_flavor(ServerFlavor::LlamaCpp);
    c.image_format = ImageFormat::Jpeg;
    c.jpeg_quality = 70;
    let client = OpenAiClient::new(c).unwrap();
    client.chat(&two_image_request()).unwrap();
    let body = server.requests()[0].json().unwrap();
    assert_eq!(
        body["messages"][0]["content"],
        "Describe the views in JSON."
    );
    let url = body["messages"][1]["content"][1]["image_url"]["url"]
        .as_str()
        .unwrap();
    assert!(url.starts_with("data:image/jpeg;base64,"), "{}", &url[..30]);
}

#[test]
fn deepseek_flavor_sends_json_object() {
    let server = ScriptedServer::start(|_| ScriptedReply::chat("{}"));
    let client =
        OpenAiClient::new(config(&server.url()).with_flavor(ServerFlavor::DeepSeek)).unwrap();
    client.chat(&text_request()).unwrap();
    let body = server.requests()[0].json().unwrap();
    assert_eq!(body["response_format"], json!({"type": "json_object"}));
    assert!(body["messages"][0]["content"].is_string());
}

#[test]
fn server_down_is_unreachable_quickly_naming_the_url() {
    // A port nothing listens on: bind, read the port, close.
    let port = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap().port()
    };
    let url = format!("http://127.0.0.1:{port}/v1");
    let mut c = config(&url);
    c.retries = 2;
    let client = OpenAiClient::new(c).unwrap();
    let start = Instant::now();
    let err = client.chat(&text_request()).unwrap_err();
    let took = start.elapsed();
    match &err {
        ModelError::Unreachable { url: u, .. } => {
            assert_eq!(u, &format!("{url}/chat/completions"))
        }
        other => panic!("expected Unreachable, got {other:?}"),
    }
    assert!(
        err.to_string().contains(&format!("127.0.0.1:{port}")),
        "{err}"
    );
    assert!(took < Duration::from_secs(3), "took {took:?}");
}

#[test]
fn slow_server_times_out_within_the_limit_and_is_not_retried() {
    let server =
        ScriptedServer::start(|_| ScriptedReply::chat("late").with_delay(Duration::from_secs(20)));
    let mut c = config(&server.url());
    c.timeout_s = 0.5;
    c.retries = 3;
    let client = OpenAiClient::new(c).unwrap();
    let start = Instant::now();
    let err = client.chat(&text_request()).unwrap_err();
    let took = start.elapsed();
    assert!(
        matches!(err, ModelError::Timeout { seconds, .. } if seconds == 0.5),
        "{err:?}"
    );
    assert!(took >= Duration::from_millis(450), "took {took:?}");
    assert!(took < Duration::from_secs(3), "took {took:?}");
    assert_eq!(
        server.request_count(),
        1,
        "timeouts are not retried by default"
    );
}

#[test]
fn timeouts_are_retried_when_asked() {
    let server = ScriptedServer::start(|r| {
        if r.index == 0 {
            ScriptedReply::chat("late").with_delay(Duration::from_secs(20))
        } else {
            ScriptedReply::chat("on time")
        }
    });
    let mut c = config(&server.url());
    c.timeout_s = 0.3;
    c.retry_on_timeout = true;
    let client = OpenAiClient::new(c).unwrap();
    assert_eq!(client.chat(&text_request()).unwrap().text, "on time");
    assert_eq!(server.request_count(), 2);
}

#[test]
fn two_500s_then_success_after_retries() {
    let server = ScriptedServer::start(|r| {
        if r.index < 2 {
            ScriptedReply::new(500, r#"{"error":{"message":"overloaded"}}"#)
        } else {
            ScriptedReply::chat("third time")
        }
    });
    let client = OpenAiClient::new(config(&server.url())).unwrap();
    let reply = client.chat(&text_request()).unwrap();
    assert_eq!(reply.text, "third time");
    assert_eq!(server.request_count(), 3);
    let bodies: Vec<_> = server.requests().iter().map(|r| r.body.clone()).collect();
    assert!(
        bodies.windows(2).all(|w| w[0] == w[1]),
        "retries resend the same body"
    );
}

#[test]
fn retries_run_out_with_a_truncated_status_body() {
    let long = "x".repeat(5000);
    let server = ScriptedServer::start(move |_| ScriptedReply::new(503, long.clone()));
    let mut c = config(&server.url());
    c.retries = 2;
    let client = OpenAiClient::new(c).unwrap();
    let err = client.chat(&text_request()).unwrap_err();
    match &err {
        ModelError::Status { status, body, url } => {
            assert_eq!(*status, 503);
            assert!(body.len() < 600, "body kept short: {}", body.len());
            assert!(body.contains("more characters"));
            assert!(url.ends_with("/v1/chat/completions"));
        }
        other => panic!("expected Status, got {other:?}"),
    }
    assert_eq!(server.request_count(), 3, "1 try + 2 retries");
}

#[test]
fn client_errors_are_not_retried() {
    let server =
        ScriptedServer::start(|_| ScriptedReply::new(400, r#"{"error":{"message":"bad schema"}}"#));
    let client = OpenAiClient::new(config(&server.url())).unwrap();
    let err = client.chat(&text_request()).unwrap_err();
    assert!(
        matches!(err, ModelError::Status { status: 400, .. }),
        "{err:?}"
    );
    assert!(err.to_string().contains("bad schema"));
    assert_eq!(server.request_count(), 1);
}

#[test]
fn retry_after_is_honoured() {
    let server = ScriptedServer::start(|r| {
        if r.index == 0 {
            ScriptedReply::new(429, r#"{"error":{"message":"rate limited"}}"#)
                .with_header("Retry-After", "1")
        } else {
            ScriptedReply::chat("after the wait")
        }
    });
    // Backoff alone would wait ~10 ms; the server asks for 1 s.
    let client = OpenAiClient::new(config(&server.url())).unwrap();
    let start = Instant::now();
    let reply = client.chat(&text_request()).unwrap();
    let took = start.elapsed();
    assert_eq!(reply.text, "after the wait");
    assert!(took >= Duration::from_millis(950), "took {took:?}");
    assert!(took < Duration::from_secs(4), "took {took:?}");
    assert_eq!(server.request_count(), 2);
}

#[test]
fn hang_up_is_a_connection_error_and_retried() {
    let server = ScriptedServer::start(|r| {
        if r.index == 0 {
            ScriptedReply::hang_up()
        } else {
            ScriptedReply::chat("second")
        }
    });
    let client = OpenAiClient::new(config(&server.url())).unwrap();
    assert_eq!(client.chat(&text_request()).unwrap().text, "second");
    assert_eq!(server.request_count(), 2);
}

#[test]
fn garbage_body_is_bad_reply_and_not_retried() {
    let server =
        ScriptedServer::start(|_| ScriptedReply::new(200, "<html>definitely not json</html>"));
    let client = OpenAiClient::new(config(&server.url())).unwrap();
    let err = client.chat(&text_request()).unwrap_err();
    assert!(matches!(err, ModelError::BadReply(_)), "{err:?}");
    assert!(err.to_string().contains("not JSON"), "{err}");
    assert_eq!(server.request_count(), 1);
}

#[test]
fn api_key_is_sent_but_never_shown() {
    const SECRET: &str = "sk-panonav-test-secret-8f3a";
    let var = "PANONAV_HTTP_CLIENT_TEST_KEY";
    // Only this test reads this variable.
    std::env::set_var(var, SECRET);
    // The server echoes the Authorization header back in a 401, as some proxies do.
    let server = ScriptedServer::start(|r| {
        let auth = r.header("authorization").unwrap_or("").to_string();
        ScriptedReply::new(
            401,
            format!(r#"{{"error":{{"message":"invalid key {auth}"}}}}"#),
        )
    });
    let mut c = config(&server.url());
    c.api_key_env = Some(var.into());
    let client = OpenAiClient::new(c).unwrap();
    let err = client.chat(&text_request()).unwrap_err();

    assert_eq!(
        server.requests()[0].header("authorization"),
        Some(format!("Bearer {SECRET}").as_str())
    );
    let debug = format!("{client:?}");
    assert!(!debug.contains(SECRET), "{debug}");
    assert!(debug.contains("<redacted>"), "{debug}");
    assert!(
        !format!("{:?}", client.config()).contains(SECRET),
        "the config holds only the name"
    );
    let shown = [err.to_string(), format!("{err:?}")];
    for s in &shown {
        assert!(!s.contains(SECRET), "{s}");
    }
    assert!(shown[0].contains("<redacted>"), "{}", shown[0]);

    // Every other error kind, with the same key.
    let key = Some(ApiKey::new(SECRET));
    let down = OpenAiClient::with_api_key(config("http://127.0.0.1:9/v1"), key.clone()).unwrap();
    let e = down.chat(&text_request()).unwrap_err();
    assert!(!e.to_string().contains(SECRET) && !format!("{e:?}").contains(SECRET));
    let garbage = ScriptedServer::start(|r| {
        ScriptedReply::new(
            200,
            format!("garbage {}", r.header("authorization").unwrap_or("")),
        )
    });
    let g = OpenAiClient::with_api_key(config(&garbage.url()), key).unwrap();
    let e = g.chat(&text_request()).unwrap_err();
    assert!(matches!(e, ModelError::BadReply(_)));
    assert!(
        !e.to_string().contains(SECRET) && !format!("{e:?}").contains(SECRET),
        "{e}"
    );
}

#[test]
fn missing_key_variable_is_a_config_error_naming_it() {
    let mut c = config("http://127.0.0.1:9/v1");
    c.api_key_env = Some("PANONAV_SURELY_UNSET_KEY_VAR_91".into());
    let err = OpenAiClient::new(c).unwrap_err();
    assert!(matches!(err, ConfigError::MissingApiKey { .. }));
    assert!(err.to_string().contains("PANONAV_SURELY_UNSET_KEY_VAR_91"));
}

#[test]
fn max_in_flight_bounds_concurrent_requests_over_clones() {
    let server =
        ScriptedServer::start(|_| ScriptedReply::chat("ok").with_delay(Duration::from_millis(150)));
    let mut c = config(&server.url());
    c.max_in_flight = 2;
    let client = OpenAiClient::new(c).unwrap();
    let start = Instant::now();
    let threads: Vec<_> = (0..8)
        .map(|_| {
            let client = client.clone();
            std::thread::spawn(move || client.chat(&text_request()).map(|r| r.text))
        })
        .collect();
    for t in threads {
        assert_eq!(t.join().unwrap().unwrap(), "ok");
    }
    assert_eq!(server.request_count(), 8);
    assert_eq!(server.peak_concurrent_requests(), 2);
    // 8 requests, 2 at a time, 150 ms each: at least 4 rounds.
    assert!(
        start.elapsed() >= Duration::from_millis(580),
        "{:?}",
        start.elapsed()
    );
    assert_eq!(client.in_flight(), 0);
}

#[test]
fn without_a_bound_requests_overlap() {
    // The counterpart of the test above: the server does see overlap when the client allows it.
    let server =
        ScriptedServer::start(|_| ScriptedReply::chat("ok").with_delay(Duration::from_millis(200)));
    let mut c = config(&server.url());
    c.max_in_flight = 6;
    let client = OpenAiClient::new(c).unwrap();
    let threads: Vec<_> = (0..6)
        .map(|_| {
            let client = client.clone();
            std::thread::spawn(move || client.chat(&text_request()).unwrap())
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
    assert!(
        server.peak_concurrent_requests() >= 3,
        "{}",
        server.peak_concurrent_requests()
    );
}

#[test]
fn name_says_model_and_server() {
    let client = OpenAiClient::new(config("http://127.0.0.1:8080/v1")).unwrap();
    assert_eq!(client.name(), "openai:test-model@http://127.0.0.1:8080/v1");
    assert_eq!(
        client.endpoint(),
        "http://127.0.0.1:8080/v1/chat/completions"
    );
}

#[test]
fn a_key_echoed_in_a_successful_answer_is_scrubbed() {
    const SECRET: &str = "sk-panonav-echo-secret-41c7";
    // an "echo" server: the answer repeats the request's Authorization header
    let server = ScriptedServer::start(|r| {
        let auth = r.header("authorization").unwrap_or("").to_string();
        ScriptedReply::chat(&format!(
            r#"{{"direction":2,"found":false,"reason":"you sent {auth}; key again: {}"}}"#,
            auth.trim_start_matches("Bearer ")
        ))
    });
    let client =
        OpenAiClient::with_api_key(config(&server.url()), Some(ApiKey::new(SECRET))).unwrap();
    let reply = client.chat(&text_request()).unwrap();
    assert_eq!(
        server.requests()[0].header("authorization"),
        Some(format!("Bearer {SECRET}").as_str()),
        "the key is sent"
    );
    assert!(!reply.text.contains(SECRET), "{}", reply.text);
    assert_eq!(
        reply.text,
        r#"{"direction":2,"found":false,"reason":"you sent Bearer <redacted>; key again: <redacted>"}"#
    );
    assert!(!format!("{reply:?}").contains(SECRET));
}

/// A call cancelled from another thread after `after`; returns the error and how long the call
/// took after the cancellation.
fn cancel_after(client: &OpenAiClient, cancel: &Cancel, after: Duration) -> (ModelError, Duration) {
    let c = cancel.clone();
    let t = std::thread::spawn(move || {
        std::thread::sleep(after);
        c.cancel();
        Instant::now()
    });
    let err = client.chat(&text_request()).unwrap_err();
    let done = Instant::now();
    let cancelled_at = t.join().unwrap();
    (err, done.saturating_duration_since(cancelled_at))
}

#[test]
fn a_hanging_request_is_cancelled_within_a_second() {
    // the server holds every request for a minute (the 117 s seen with a real server)
    let server =
        ScriptedServer::start(|_| ScriptedReply::chat("late").with_delay(Duration::from_secs(60)));
    let mut c = config(&server.url());
    c.timeout_s = 120.0;
    let cancel = Cancel::new();
    let client = OpenAiClient::new(c).unwrap().with_cancel(cancel.clone());
    let start = Instant::now();
    let (err, latency) = cancel_after(&client, &cancel, Duration::from_millis(300));
    assert!(matches!(err, ModelError::Interrupted), "{err:?}");
    assert!(
        latency < Duration::from_secs(1),
        "returned {latency:?} after the cancellation"
    );
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    eprintln!("cancel latency in flight: {latency:?}");
    assert_eq!(server.request_count(), 1);
    // a cancelled client answers at once, without a request
    let t0 = Instant::now();
    assert!(matches!(
        client.chat(&text_request()),
        Err(ModelError::Interrupted)
    ));
    assert!(t0.elapsed() < Duration::from_millis(100));
    assert_eq!(server.request_count(), 1);
}

#[test]
fn the_backoff_wait_is_cancelled_too() {
    // 503 with Retry-After: 60 (capped at retry_max_delay_s = 90): the client would sleep a minute
    let server = ScriptedServer::start(|_| {
        ScriptedReply::new(503, r#"{"error":{"message":"busy"}}"#).with_header("Retry-After", "60")
    });
    let mut c = config(&server.url());
    c.retry_max_delay_s = 90.0;
    c.retries = 3;
    let cancel = Cancel::new();
    let client = OpenAiClient::new(c).unwrap().with_cancel(cancel.clone());
    let (err, latency) = cancel_after(&client, &cancel, Duration::from_millis(500));
    assert!(matches!(err, ModelError::Interrupted), "{err:?}");
    assert!(
        latency < Duration::from_secs(1),
        "returned {latency:?} after the cancellation"
    );
    eprintln!("cancel latency in backoff: {latency:?}");
    assert_eq!(server.request_count(), 1, "no retry after the cancellation");
}

#[test]
fn an_uncancelled_client_with_a_cancel_token_answers_as_before() {
    let server = ScriptedServer::start(|r| {
        if r.index == 0 {
            ScriptedReply::new(500, "oops")
        } else {
            ScriptedReply::chat("fine").with_delay(Duration::from_millis(200))
        }
    });
    let client = OpenAiClient::new(config(&server.url()))
        .unwrap()
        .with_cancel(Cancel::new());
    let reply = client.chat(&text_request()).unwrap();
    assert_eq!(reply.text, "fine");
    assert_eq!(reply.prompt_tokens, Some(10));
    assert!(reply.seconds >= 0.2);
    assert_eq!(server.request_count(), 2);
}
