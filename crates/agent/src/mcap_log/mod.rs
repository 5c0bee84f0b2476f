//! Episode logs as MCAP files: Foxglove well-known Protobuf schemas for images, transforms,
//! poses, calibration and text; JSON with JSON Schema for prompts, answers, memory and decisions.

pub mod descriptors;
pub mod episode_log;
pub mod error;
pub mod foxglove;
pub mod reader;

pub use episode_log::{EpisodeLog, LogSummary, PinholeCalibration};
pub use error::LogError;
pub use foxglove::LogLevel;
pub use reader::{read_log, LoggedMessage, ReadLog};
