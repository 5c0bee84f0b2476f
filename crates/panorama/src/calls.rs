//! The record of each model call (what was asked, what came back, how long it took) and of each
//! failed attempt: what the parsers, the asking and the decisions all log.

use crate::model::{ChatRequest, ChatResponse, Part};
use serde::{Deserialize, Serialize};

/// One model call, for the episode log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CallRecord {
    /// "local:3", "global", "decision", ...; a repair call keeps the purpose of the call it
    /// repairs and has `repaired` set.
    pub purpose: String,
    /// The prompt text (system and user; images shown as `<image>`).
    pub prompt: String,
    /// The model's raw answer (empty when the call failed).
    pub raw_answer: String,
    pub seconds: f64,
    pub prompt_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
    /// True for the repair retry after an unreadable answer.
    pub repaired: bool,
    /// Why this call's answer was not used (model error or parse error), if so.
    pub error: Option<String>,
}

impl CallRecord {
    /// A record of `request` answered by `response`.
    pub fn new(request: &ChatRequest, response: &ChatResponse, repaired: bool) -> Self {
        CallRecord {
            purpose: request.purpose.clone(),
            prompt: prompt_text(request),
            raw_answer: response.text.clone(),
            seconds: response.seconds,
            prompt_tokens: response.prompt_tokens,
            completion_tokens: response.completion_tokens,
            repaired,
            error: None,
        }
    }
}

/// The text of a request for logs: each message as `[role]` then its parts, images as
/// `<image>`.
pub fn prompt_text(request: &ChatRequest) -> String {
    let mut out = String::new();
    for m in &request.messages {
        if !out.is_empty() {
            out.push('\n');
        }
        out.push_str(&format!(
            "[{}]\n",
            serde_json::to_value(m.role)
                .ok()
                .and_then(|v| v.as_str().map(String::from))
                .unwrap_or_default()
        ));
        for p in &m.parts {
            match p {
                Part::Text(t) => out.push_str(t),
                Part::Image(i) => out.push_str(&format!("<image {}x{}>", i.width(), i.height())),
            }
            out.push('\n');
        }
    }
    out
}

/// What kind of failure a model call had.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FailureKind {
    /// The model call itself failed (HTTP error, timeout, unreachable server, ...).
    Model,
    /// The answer could not be read even after the repair retry.
    Answer,
    /// The repair prompt could not be built.
    Prompt,
}

/// One failed attempt of a model call: an error, or an answer unreadable after its repair
/// retry. A cancelled call ([`ModelError::Interrupted`](crate::model::ModelError::Interrupted)) is never one.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CallFailure {
    /// The call's purpose ("local:3", "global", "decision", "onestep").
    pub purpose: String,
    pub kind: FailureKind,
    /// The error, as the log shows it.
    pub error: String,
    /// 0 for the first attempt, then 1, 2, ... for the re-asks of `--on-model-failure retry:N`.
    pub attempt: u32,
    /// The call was asked again after this failure (under `retry:N`).
    pub retried: bool,
}
