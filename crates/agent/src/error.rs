//! Errors of the agent crate.

/// The episode could not go on. Each variant keeps its cause ([`panonav_sim::format_chain`] prints the chain).
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("rendering failed")]
    Render(#[from] panonav_sim::RenderError),
    #[error("writing the episode log failed (the log so far was closed)")]
    Log(#[from] crate::mcap_log::LogError),
    #[error("bad configuration: {0}")]
    Config(String),
    #[error("bad configuration")]
    Option(#[from] crate::limits::LimitError),
    #[error("bad configuration: the prompt overrides")]
    Prompts(#[from] panonav_panorama::PromptError),
    #[error("bad configuration: the model client")]
    Client(#[from] crate::client::ConfigError),
    #[error("bad configuration: the memory queue")]
    Memory(#[from] panonav_memory::MemoryError),
}
