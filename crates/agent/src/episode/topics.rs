//! Every topic an episode writes to its log (and the live view serves), with its schema, named
//! once: the episode's logging (`log.rs` and the runner's stages), the figures' log reader
//! (`plot/source.rs`) and the tests use these. JSON records are [`JsonTopic`]s (topic, schema
//! name, JSON Schema); the Foxglove (Protobuf) topics are names here and schemas in
//! `mcap_log::descriptors`.

use crate::mcap_log::{EpisodeLog, LogError};
use panonav_panorama::answer::{GlobalSummary, LocalDescription};
use serde::Serialize;
use serde_json::json;

/// A channel of JSON records: its topic, schema name and JSON Schema.
#[derive(Debug, Clone, Copy)]
pub struct JsonTopic {
    pub topic: &'static str,
    pub schema_name: &'static str,
    /// The JSON Schema the log declares for it (and check_mcap.py validates each record by).
    pub schema: fn() -> serde_json::Value,
}

impl JsonTopic {
    /// Writes one record on this topic.
    pub fn log(
        &self,
        l: &mut EpisodeLog,
        t_ns: u64,
        record: &impl Serialize,
    ) -> Result<(), LogError> {
        l.log_json(self.topic, t_ns, self.schema_name, &(self.schema)(), record)
    }
}

macro_rules! json_topics {
    ($($(#[$doc:meta])* $name:ident = $topic:literal, $schema_name:literal, $schema:ident;)*) => {
        $($(#[$doc])* pub const $name: JsonTopic = JsonTopic {
            topic: $topic,
            schema_name: $schema_name,
            schema: $schema,
        };)*
        /// Every JSON topic.
        pub const JSON_TOPICS: &[JsonTopic] = &[$($name),*];
    };
}

json_topics! {
    /// Each simulator action and whether it collided.
    ACTION = "/panonav/action", "panonav.Action", action_schema;
    /// The forward view parsed, or asked about, while approaching the target.
    APPROACH = "/panonav/approach", "panonav.Approach", approach_schema;
    /// A parse that failed as a whole.
    ERROR = "/panonav/error", "panonav.Error", error_schema;
    /// Each retry, unavailable view, missing summary, decision fallback and abort.
    FALLBACK = "/panonav/fallback", "panonav.Fallback", fallback_schema;
    /// Each model call: prompt, raw answer, time, tokens.
    MODEL_CALL = "/panonav/model_call", "panonav.CallRecord", call_schema;
    /// A panorama's parse: local descriptions and the global summary.
    PARSE = "/panonav/parse", "panonav.ParsedPanorama", parse_schema;
    /// The memory queue at each decision.
    MEMORY = "/panonav/memory", "panonav.MemoryQueue", memory_schema;
    /// Each decision: direction, found, reason, pose, geodesic to the goal.
    DECISION = "/panonav/decision", "panonav.Decision", decision_schema;
    /// The floor goal the controller took from a decision.
    GOAL = "/panonav/goal", "panonav.Goal", goal_schema;
    /// What a decision's motion did.
    MOTION = "/panonav/motion", "panonav.MoveReport", motion_schema;
    /// The controller's feedback given to a decision.
    FEEDBACK = "/panonav/feedback", "panonav.Feedback", feedback_schema;
    /// The episode's report, at its end.
    RESULT = "/panonav/result", "panonav.EpisodeReport", result_schema;
}

/// Transforms: world → base_link (each pose) and base_link → camera_D (static).
pub const TF: &str = "/tf";
/// The agent's pose after each action (`foxglove.PoseInFrame`).
pub const AGENT_POSE: &str = "/agent/pose";
/// The path so far, at each decision (`foxglove.PosesInFrame`).
pub const AGENT_PATH: &str = "/agent/path";
/// The whole trajectory, at the end (`foxglove.PosesInFrame`).
pub const AGENT_TRAJECTORY: &str = "/agent/trajectory";
/// The top-down map with the path so far, at each decision (`foxglove.CompressedImage`).
pub const MAP_TOPDOWN: &str = "/map/topdown";

/// View `d`'s image (`foxglove.CompressedImage`).
pub fn camera_image(d: u8) -> String {
    format!("/camera/{d}/image")
}

/// View `d`'s SCAFFOLD dot image (`foxglove.CompressedImage`).
pub fn camera_dots(d: u8) -> String {
    format!("/camera/{d}/dots")
}

/// View `d`'s calibration (`foxglove.CameraCalibration`).
pub fn camera_calibration(d: u8) -> String {
    format!("/camera/{d}/calibration")
}

/// Every topic an episode with `views` views can write.
pub fn all(views: &[u8]) -> Vec<String> {
    let mut out: Vec<String> = [TF, AGENT_POSE, AGENT_PATH, AGENT_TRAJECTORY, MAP_TOPDOWN]
        .iter()
        .map(|t| t.to_string())
        .collect();
    for &d in views {
        out.extend([camera_image(d), camera_dots(d), camera_calibration(d)]);
    }
    out.extend(JSON_TOPICS.iter().map(|t| t.topic.to_string()));
    out
}

fn action_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"}, "action": {"type": "string"}, "collided": {"type": "boolean"},
        "geodesic_to_goal_m": {"type": ["number", "null"]}}})
}

fn parse_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"},
        "source": {"type": "object"},
        "locals": {"type": "array", "items": LocalDescription::json_schema(),
            "description": "the available views' local descriptions"},
        "global": {"anyOf": [GlobalSummary::json_schema(), {"type": "null"}],
            "description": "null when the global summary's model call failed"},
        "unavailable": {"type": "array", "items": {"type": "integer"},
            "description": "directions whose local description failed"}}})
}

fn call_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "purpose": {"type": "string"}, "prompt": {"type": "string"},
        "raw_answer": {"type": "string"}, "seconds": {"type": "number"},
        "prompt_tokens": {"type": ["integer", "null"]},
        "completion_tokens": {"type": ["integer", "null"]},
        "repaired": {"type": "boolean"}, "error": {"type": ["string", "null"]}}})
}

fn approach_schema() -> serde_json::Value {
    json!({"type": "object", "description": "the forward view parsed (decoupled mode) or asked about (one-step mode: found, reason) while approaching the target",
        "properties": {
        "step": {"type": "integer"},
        "local": {"anyOf": [LocalDescription::json_schema(), {"type": "null"}]},
        "error": {"type": ["string", "null"]},
        "found": {"type": "boolean"},
        "reason": {"type": "string"}}})
}

fn fallback_schema() -> serde_json::Value {
    json!({"type": "object",
        "description": "a model failure and what was done instead (--on-model-failure)",
        "properties": {
        "step": {"type": "integer"},
        "event": {"type": "string", "enum": ["retry", "view_unavailable", "no_global_summary",
            "no_parse", "decision_fallback", "abort"]},
        "purpose": {"type": ["string", "null"],
            "description": "the failed call: local:<direction>, global, decision, onestep"},
        "direction": {"type": ["integer", "null"],
            "description": "the unavailable view, or the fallback decision's direction"},
        "error": {"type": "string"},
        "policy": {"type": "string", "description": "skip, retry:N or abort"}}})
}

fn memory_schema() -> serde_json::Value {
    // a memory entry is a model's summary with the floor the agent made it on
    let mut entry = GlobalSummary::json_schema();
    entry["properties"]["floor"] = json!({"type": "integer",
        "description": "the floor the summary was made on, from the start's (0), up positive"});
    json!({"type": "object", "properties": {
        "step": {"type": "integer"}, "capacity": {"type": "integer"}, "full": {"type": "boolean"},
        "used_in_decision": {"type": "boolean"},
        "entries": {"type": "array", "items": entry}}})
}

fn decision_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"},
        "direction": {"type": "integer", "minimum": 1, "maximum": 6},
        "found": {"type": "boolean"}, "reason": {"type": "string"},
        "fallback": {"type": ["string", "null"]},
        "position": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
            "description": "agent position (x, y, z) in the world frame, metres"},
        "yaw_rad": {"type": "number"},
        "geodesic_to_goal_m": {"type": ["number", "null"]}}})
}

fn goal_schema() -> serde_json::Value {
    json!({"type": "object", "description": "the floor goal of a decision: kind (approach, target, walkable, ahead), the goal pixel of the chosen view, the goal in the agent's frame at the decision ([right, ahead], m) and in the odometry frame",
            "properties": {"step": {"type": "integer"}, "plan": {"type": "object"}}})
}

fn motion_schema() -> serde_json::Value {
    json!({"type": "object", "description": "how a decision's motion ended (arrived, blocked, over-budget, lost), its motions, bumps, distance walked and net displacement (dead reckoning), and whether it was stuck",
            "properties": {"step": {"type": "integer"}, "report": {"type": "object"},
                "stuck": {"type": "boolean"}}})
}

fn feedback_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {"step": {"type": "integer"},
            "text": {"type": "string"}, "avoid": {"type": ["integer", "null"]}}})
}

fn result_schema() -> serde_json::Value {
    json!({"type": "object"})
}

fn error_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"}, "error": {"type": "string"}}})
}
