//! Test support shared by this crate's tests, the episode-loop tests and the benchmarks:
//! an in-process scripted OpenAI-compatible server and a Foxglove WebSocket client for the
//! live view. Not used by the agent itself, and built only with the `testing` feature (which
//! the tests turn on), so that neither the CLI nor the wheel ships it.

pub mod live_client;
pub mod scripted_server;

pub use live_client::{LiveClient, LiveClientError, Received};
pub use scripted_server::{chat_completion_json, RecordedRequest, ScriptedReply, ScriptedServer};
