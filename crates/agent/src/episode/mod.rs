//! Episodes: observation building, decisions (LLM and heuristic) and the loop that runs them
//! in the simulator.

pub mod decide;
pub mod failures;
mod log;
pub mod observation;
mod runner;
mod tally;

pub use crate::controller::{turns_to, Turn};
pub use decide::{
    Decider, DecisionFeedback, DecisionInput, DecisionMode, DecisionOutcome, HeuristicPlanner,
    LlmDecider,
};
pub use failures::{ModelFailureCounts, OnModelFailure};
pub use runner::{
    episode_metadata, run_episode, EpisodeConfig, EpisodeReport, Progress, DEFAULT_MAX_STEPS,
};
