//! What a scene parser returns, and the record of each model call.

use crate::answer::{GlobalSummary, LocalDescription};
use crate::ask::CallFailure;
use crate::model::{ChatRequest, ChatResponse, Part};
use serde::{Deserialize, Serialize};

/// Who produced a parse.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ParserSource {
    Mllm { model: String },
    GroundTruth,
}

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

/// The text of a request for logs: each message as "[role]" then its parts, images as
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

/// The parse of one panorama. It may be partial: a view whose local description failed is
/// left out of `locals` and named in `unavailable`; a failed global summary is `None`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParsedPanorama {
    /// One per available view, in the order of the input views.
    pub locals: Vec<LocalDescription>,
    /// The global summary; `None` when its model call failed.
    #[serde(default)]
    pub global: Option<GlobalSummary>,
    /// Directions (1..=6) of the input views whose local description failed.
    #[serde(default)]
    pub unavailable: Vec<u8>,
    pub source: ParserSource,
    /// Every model call made (empty for the ground-truth parser).
    pub calls: Vec<CallRecord>,
    /// Every failed attempt of a call (a model error, or an answer unreadable after its
    /// repair retry), the re-asked ones included.
    #[serde(default)]
    pub failures: Vec<CallFailure>,
}

impl ParsedPanorama {
    /// Some part is missing: a view's local description or the global summary.
    pub fn is_partial(&self) -> bool {
        !self.unavailable.is_empty() || self.global.is_none()
    }

    /// The directions with a local description, in input order.
    pub fn available(&self) -> Vec<u8> {
        self.locals.iter().map(|l| l.direction).collect()
    }
}
