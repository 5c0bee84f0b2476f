//! Episodes: observation building, decisions (LLM and heuristic) and the loop that runs them
//! in the simulator.

pub mod decide;
pub mod observation;
mod runner;

pub use decide::{Decider, DecisionMode, DecisionOutcome, HeuristicPlanner, LlmDecider};
pub use runner::{run_episode, EpisodeConfig, EpisodeReport};
