//! The chat-model abstraction the MLLM parser and the decision are written against.
//!
//! A [`ChatModel`] takes a conversation of text and image parts and returns text. The agent
//! crate implements it over OpenAI-compatible HTTP and over Python callables; tests implement
//! it with scripted answers. Nothing here knows about HTTP.

use image::RgbImage;
use std::sync::Arc;

/// Who speaks a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Role {
    System,
    User,
    Assistant,
}

/// One part of a message: text or an RGB image.
#[derive(Debug, Clone)]
pub enum Part {
    Text(String),
    /// An 8-bit sRGB image; clients encode it (PNG or JPEG) as they need.
    Image(Arc<RgbImage>),
}

/// One message of a conversation.
#[derive(Debug, Clone)]
pub struct Message {
    pub role: Role,
    pub parts: Vec<Part>,
}

impl Message {
    pub fn system(text: impl Into<String>) -> Self {
        Self {
            role: Role::System,
            parts: vec![Part::Text(text.into())],
        }
    }
    pub fn user(text: impl Into<String>) -> Self {
        Self {
            role: Role::User,
            parts: vec![Part::Text(text.into())],
        }
    }
    pub fn assistant(text: impl Into<String>) -> Self {
        Self {
            role: Role::Assistant,
            parts: vec![Part::Text(text.into())],
        }
    }
    /// Concatenated text parts (images left out).
    pub fn text(&self) -> String {
        self.parts
            .iter()
            .filter_map(|p| match p {
                Part::Text(t) => Some(t.as_str()),
                Part::Image(_) => None,
            })
            .collect::<Vec<_>>()
            .join("\n")
    }
    pub fn images(&self) -> impl Iterator<Item = &Arc<RgbImage>> {
        self.parts.iter().filter_map(|p| match p {
            Part::Image(i) => Some(i),
            Part::Text(_) => None,
        })
    }
}

/// A JSON Schema the answer must follow, with the name servers want for it.
#[derive(Debug, Clone)]
pub struct ResponseSchema {
    pub name: String,
    pub schema: serde_json::Value,
}

/// What a caller asks of a chat model.
#[derive(Debug, Clone)]
pub struct ChatRequest {
    pub messages: Vec<Message>,
    /// Structured-output schema; clients use it where the server supports it and otherwise
    /// rely on the prompt, which always states the schema too.
    pub response_schema: Option<ResponseSchema>,
    /// A short tag for logs: "local:3", "global", "decision", ...
    pub purpose: String,
}

/// What a chat model answered.
#[derive(Debug, Clone, Default)]
pub struct ChatResponse {
    pub text: String,
    pub prompt_tokens: Option<u64>,
    pub completion_tokens: Option<u64>,
    /// Seconds spent waiting for the model.
    pub seconds: f64,
}

/// Why a model call failed.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ModelError {
    #[error("cannot reach the model server at {url}: {detail}. Is the server running, and is the URL right?")]
    Unreachable { url: String, detail: String },
    #[error("the model server at {url} did not answer within {seconds:.1} s; raise the timeout or check the server load")]
    Timeout { url: String, seconds: f64 },
    #[error("the model server at {url} answered HTTP {status}: {body}")]
    Status {
        url: String,
        status: u16,
        body: String,
    },
    #[error("the model server's reply could not be read: {0}")]
    BadReply(String),
    #[error("the model backend failed: {0}")]
    Backend(String),
    #[error("interrupted")]
    Interrupted,
}

/// A chat model: messages of text and images in, text out.
///
/// Implementations must be usable from several threads at once: the parser sends the six local
/// parses and the global summary of one step concurrently.
pub trait ChatModel: Send + Sync {
    /// A human-readable name for logs and summaries ("openai:qwen2.5-vl@http://...", "python").
    fn name(&self) -> String;
    fn chat(&self, request: &ChatRequest) -> Result<ChatResponse, ModelError>;
}

impl<T: ChatModel + ?Sized> ChatModel for Arc<T> {
    fn name(&self) -> String {
        (**self).name()
    }
    fn chat(&self, request: &ChatRequest) -> Result<ChatResponse, ModelError> {
        (**self).chat(request)
    }
}
