//! Against a real OpenAI-compatible server (llama.cpp via `tests/llama_server.py`): a
//! decision-like text request with a JSON Schema comes back as JSON with the schema's fields.
//!
//!     python crates/agent/tests/llama_server.py     # prints READY http://127.0.0.1:PORT/v1
//!     PANONAV_TEST_LLM_URL=http://127.0.0.1:PORT/v1 cargo test -p panonav-agent --test real_server -- --nocapture
//!
//! Without PANONAV_TEST_LLM_URL the test prints a notice and passes, except under CI (env CI
//! set), where it fails: .ci/run must start the server.

use panonav_agent::client::{ModelConfig, OpenAiClient, ServerFlavor};
use panonav_panorama::{ChatModel, ChatRequest, Message, ResponseSchema};
use serde_json::json;

const URL_VAR: &str = "PANONAV_TEST_LLM_URL";

fn server_url() -> Option<String> {
    match std::env::var(URL_VAR) {
        Ok(url) if !url.trim().is_empty() => Some(url.trim().to_string()),
        _ if std::env::var_os("CI").is_some() => panic!(
            "{URL_VAR} is not set under CI: .ci/run must start the real model server \
             (python crates/agent/tests/llama_server.py) and export {URL_VAR} with the URL it prints"
        ),
        _ => {
            eprintln!(
                "notice: {URL_VAR} not set; skipping the real-server test. Start \
                 crates/agent/tests/llama_server.py and set {URL_VAR} to run it."
            );
            None
        }
    }
}

#[test]
fn decision_request_returns_schema_shaped_json() {
    let Some(url) = server_url() else { return };
    let mut config = ModelConfig::new(url, "smollm2").with_flavor(ServerFlavor::LlamaCpp);
    config.max_tokens = Some(96);
    config.timeout_s = 180.0;
    config.retries = 1;
    let client = OpenAiClient::new(config).unwrap();
    let schema = json!({
        "type": "object",
        "properties": {
            "direction": {"type": "integer", "minimum": 1, "maximum": 6},
            "found": {"type": "boolean"},
            "reason": {"type": "string", "maxLength": 200}
        },
        "required": ["direction", "found", "reason"],
        "additionalProperties": false
    });
    let request = ChatRequest {
        messages: vec![
            Message::system(
                "You guide a robot looking for an object. Directions are numbered 1 to 6: 1 is \
                 straight ahead, each next one is 60 degrees further clockwise. Answer only with \
                 JSON: {\"direction\": 1-6, \"found\": true|false, \"reason\": \"...\"}.",
            ),
            Message::user(
                "Goal: a bed. Direction 1 (0°): a hallway. Direction 2 (60°): a kitchen. \
                 Direction 3 (120°): a wall. Direction 4 (180°): the way back. Direction 5 \
                 (240°): a bedroom door, open. Direction 6 (300°): a sofa. Which direction?",
            ),
        ],
        response_schema: Some(ResponseSchema {
            name: "decision".into(),
            schema,
        }),
        purpose: "decision".into(),
    };
    let mut latencies = Vec::new();
    for round in 0..2 {
        let reply = client.chat(&request).unwrap();
        latencies.push(reply.seconds);
        let v: serde_json::Value = serde_json::from_str(&reply.text)
            .unwrap_or_else(|e| panic!("round {round}: not JSON ({e}): {}", reply.text));
        let direction = v["direction"]
            .as_i64()
            .unwrap_or_else(|| panic!("direction is an integer: {v}"));
        assert!((1..=6).contains(&direction), "{v}");
        assert!(v["found"].is_boolean(), "{v}");
        assert!(v["reason"].is_string(), "{v}");
        assert!(reply.prompt_tokens.unwrap_or(0) > 0, "usage reported");
        assert!(reply.completion_tokens.unwrap_or(0) > 0, "usage reported");
        eprintln!(
            "round {round}: {:.2} s, {} prompt + {} completion tokens: {}",
            reply.seconds,
            reply.prompt_tokens.unwrap_or(0),
            reply.completion_tokens.unwrap_or(0),
            reply.text.replace('\n', " ")
        );
    }
    eprintln!("latency per request (s): {latencies:?}");
}
