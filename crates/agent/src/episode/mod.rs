//! Episodes: observation building, decisions (LLM and heuristic) and the loop that runs them
//! in the simulator.

mod config;
pub mod decide;
pub mod failures;
mod log;
pub mod observation;
mod runner;
mod tally;
pub mod topics;

pub use crate::controller::{turns_to, Turn};
pub use config::{episode_metadata, EpisodeConfig, EpisodeReport};
pub use decide::{
    Decider, DecisionFeedback, DecisionInput, DecisionMode, DecisionOutcome, HeuristicPlanner,
    LlmDecider,
};
pub use failures::{ModelFailureCounts, OnModelFailure};
pub use runner::{run_episode, Progress};
