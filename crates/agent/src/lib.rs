//! panonav-agent: the PanoNav agent's model clients, episode logs and test support.

pub mod client;
pub mod episode;
mod error;
pub mod mcap_log;
pub mod testing;

pub use error::AgentError;
