//! Test support shared by this crate's tests, the episode-loop tests and the benchmarks:
//! an in-process scripted OpenAI-compatible server. Not used by the agent itself.

pub mod scripted_server;

pub use scripted_server::{chat_completion_json, RecordedRequest, ScriptedReply, ScriptedServer};
