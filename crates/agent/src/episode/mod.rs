//! Episodes: observation building, decisions (LLM and heuristic) and the loop that runs them
//! in the simulator.

pub mod controller;
pub mod decide;
pub mod failures;
pub mod observation;
mod runner;

pub use controller::{turns_to, Turn};
pub use decide::{Decider, DecisionMode, DecisionOutcome, HeuristicPlanner, LlmDecider};
pub use failures::{ModelFailureCounts, OnModelFailure};
pub use runner::{episode_metadata, run_episode, EpisodeConfig, EpisodeReport};
