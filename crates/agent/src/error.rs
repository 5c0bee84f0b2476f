//! Errors of the agent crate.

/// The episode could not go on.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("rendering failed: {0}")]
    Render(String),
    #[error("writing the episode log failed: {0}. The log so far was closed")]
    Log(#[from] crate::mcap_log::LogError),
    #[error("bad configuration: {0}")]
    Config(String),
}
