//! panonav-agent: the PanoNav agent's model clients, episode logs and test support.

pub mod client;
pub mod mcap_log;
pub mod testing;
