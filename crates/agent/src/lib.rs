//! panonav-agent: the PanoNav agent's model clients, episode loop, episode logs and plots, the
//! robot-facing API, and test support.

pub mod client;
pub mod controller;
pub mod defaults;
pub mod episode;
mod error;
pub mod eval;
pub mod image_encoding;
pub mod job;
pub mod limits;
pub mod live;
pub mod mcap_log;
pub mod plot;
pub mod robot;
pub mod setup;
pub mod stop;
#[cfg(feature = "testing")]
pub mod testing;

pub use error::AgentError;
pub use stop::{Cancel, Stop, StopSignal};
