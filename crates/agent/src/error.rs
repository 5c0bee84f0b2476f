//! Errors of the agent crate.

/// The episode could not go on. Each variant keeps its cause ([`with_causes`] prints the chain).
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    #[error("rendering failed")]
    Render(#[from] panonav_sim::RenderError),
    #[error("writing the episode log failed: {0}. The log so far was closed")]
    Log(#[from] crate::mcap_log::LogError),
    #[error("bad configuration: {0}")]
    Config(String),
    #[error("bad configuration: the prompt overrides")]
    Prompts(#[from] panonav_panorama::PromptError),
    #[error("bad configuration: the model client")]
    Client(#[from] crate::client::ConfigError),
    #[error("bad configuration: the memory queue")]
    Memory(#[from] panonav_memory::MemoryError),
}

/// An error's message followed by those of its causes that it does not already say
/// (`message: cause: cause`): what the CLI prints after `error:` and the wheel raises. Many of
/// this project's messages name their cause themselves, so a plain walk of the chain (anyhow's
/// `{:#}`) would print it twice.
pub fn with_causes(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let m = c.to_string();
        if !out.contains(&m) {
            out.push_str(": ");
            out.push_str(&m);
        }
        cause = c.source();
    }
    out
}
