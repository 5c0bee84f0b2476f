//! An OpenAI-compatible HTTP chat client ([`OpenAiClient`], a [`panonav_panorama::ChatModel`])
//! and its TOML configuration ([`ModelConfig`], [`AgentModelsConfig`]).

pub mod config;
pub mod http;
pub mod image_cache;
pub mod request;
pub mod response;
pub mod retry;
pub mod secret;
pub mod semaphore;

pub use config::{
    AgentModelsConfig, ConfigError, ImageFormat, ModelConfig, ServerFlavor, StructuredOutput,
};
pub use http::OpenAiClient;
pub use secret::ApiKey;
