//! [`parse_answer`]: reads a typed answer out of what a model actually returned.
//!
//! Steps: take the contents of markdown code fences first, then the whole text; read a JSON
//! value leniently from each `{` or `[` (see `loose_json.rs`); find the object that carries the
//! answer's fields, also when it is nested (`{"answer": {...}}`) or inside a list; as a last
//! resort read `key: value` lines. Fields are then converted leniently (`coerce.rs`). Failure is
//! an [`AnswerError`] that keeps the raw answer for the repair prompt.

use super::coerce::{self, field, norm_key};
use super::loose_json::parse_loose;
use super::problem::AnswerProblem;
use super::types::{Decision, GlobalSummary, LocalDescription};
use serde_json::{Map, Value};

/// How many opening brackets are tried per candidate text (bounds the work on long garbage).
const MAX_STARTS: usize = 32;
/// How deep nested objects are searched for the answer.
const MAX_NEST: usize = 6;

/// A model answer that could not be read. Keeps the raw text so the caller can retry with the
/// repair prompt.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the model's answer is not a valid {expected}: {message}. Ask again with the repair prompt (the raw answer is kept in the error)")]
pub struct AnswerError {
    /// Which answer was expected ("LocalDescription", "GlobalSummary", "Decision").
    pub expected: &'static str,
    /// What is wrong, phrased so it can be shown to the model.
    pub message: String,
    /// The model's answer, unchanged.
    pub raw: String,
}

/// An answer type the forgiving parser can read.
pub trait Answer: Sized {
    /// Name used in errors and prompts.
    const NAME: &'static str;
    /// Canonical field names (with aliases) that identify this answer's object.
    const KEYS: &'static [&'static [&'static str]];
    /// The published JSON Schema.
    fn schema() -> Value;
    /// Builds the answer from a loosely-typed object.
    fn from_loose(obj: &Map<String, Value>) -> Result<Self, AnswerProblem>;
}

/// Reads a `T` from a model's raw answer; see the module doc for what is tolerated.
pub fn parse_answer<T: Answer>(raw: &str) -> Result<T, AnswerError> {
    let fail = |message: String| AnswerError {
        expected: T::NAME,
        message,
        raw: raw.to_string(),
    };
    let mut last_err: Option<String> = None;
    for cand in candidates(raw) {
        for (start, _) in cand
            .char_indices()
            .filter(|(_, c)| *c == '{' || *c == '[')
            .take(MAX_STARTS)
        {
            let Ok((value, _)) = parse_loose(&cand[start..]) else {
                continue;
            };
            if let Some(obj) = best_object::<T>(&value, 0) {
                match T::from_loose(obj) {
                    Ok(t) => return Ok(t),
                    Err(e) => {
                        last_err.get_or_insert(e.0);
                    }
                }
            }
        }
    }
    if let Some(obj) = key_value_lines(raw) {
        if score::<T>(&obj) > 0 {
            match T::from_loose(&obj) {
                Ok(t) => return Ok(t),
                Err(e) => {
                    last_err.get_or_insert(e.0);
                }
            }
        }
    }
    Err(fail(last_err.unwrap_or_else(|| {
        if raw.trim().is_empty() {
            "the answer is empty; reply with one JSON object".to_string()
        } else {
            format!("no JSON object with the fields {} was found; reply with one JSON object following the schema", field_list::<T>())
        }
    })))
}

/// [`parse_answer`] for a decision, also checking the direction is one of `allowed`.
pub fn parse_decision(raw: &str, allowed: &[u8]) -> Result<Decision, AnswerError> {
    let d = parse_answer::<Decision>(raw)?;
    d.validate(allowed).map_err(|p| AnswerError {
        expected: Decision::NAME,
        message: p.0,
        raw: raw.to_string(),
    })?;
    Ok(d)
}

fn field_list<T: Answer>() -> String {
    T::KEYS
        .iter()
        .map(|k| format!("\"{}\"", k[0]))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Texts to search: code-fence contents (in order), then the whole answer.
fn candidates(raw: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = raw;
    while let Some(a) = rest.find("```") {
        let after = &rest[a + 3..];
        // Skip a language tag such as "json" up to the end of the line.
        let body_start = after.find('\n').map(|i| i + 1).unwrap_or(0);
        let body = &after[body_start..];
        match body.find("```") {
            Some(b) => {
                out.push(&body[..b]);
                rest = &body[b + 3..];
            }
            None => {
                out.push(body);
                break;
            }
        }
    }
    out.push(raw);
    out
}

/// How many of `T`'s fields `obj` has.
fn score<T: Answer>(obj: &Map<String, Value>) -> usize {
    let keys: Vec<String> = obj.keys().map(|k| norm_key(k)).collect();
    T::KEYS
        .iter()
        .filter(|aliases| aliases.iter().any(|a| keys.iter().any(|k| k == a)))
        .count()
}

/// The object within `v` (itself or nested) that has the most of `T`'s fields; on a tie the
/// outermost, first one.
fn best_object<T: Answer>(v: &Value, depth: usize) -> Option<&Map<String, Value>> {
    best_scored::<T>(v, depth).map(|(m, _)| m)
}

fn best_scored<T: Answer>(v: &Value, depth: usize) -> Option<(&Map<String, Value>, usize)> {
    if depth > MAX_NEST {
        return None;
    }
    let mut best: Option<(&Map<String, Value>, usize)> = None;
    let children: Box<dyn Iterator<Item = &Value>> = match v {
        Value::Object(m) => {
            let s = score::<T>(m);
            if s > 0 {
                best = Some((m, s));
            }
            Box::new(m.values())
        }
        Value::Array(a) => Box::new(a.iter()),
        _ => return None,
    };
    for child in children {
        if let Some((m, s)) = best_scored::<T>(child, depth + 1) {
            if best.is_none_or(|(_, bs)| s > bs) {
                best = Some((m, s));
            }
        }
    }
    best
}

/// "Key: value" lines (markdown bullets and bold allowed) as an object.
fn key_value_lines(raw: &str) -> Option<Map<String, Value>> {
    let mut map = Map::new();
    for line in raw.lines() {
        let line = line.trim().trim_start_matches(['-', '*', '#', ' ']);
        let Some((k, v)) = line.split_once(':') else {
            continue;
        };
        // A key is a few plain words, optionally in markdown bold or quotes.
        let k = k
            .trim()
            .trim_matches(|c: char| c == '*' || c == '"' || c == '\'' || c == '`')
            .trim();
        if k.is_empty()
            || !k
                .chars()
                .all(|c| c.is_ascii_alphabetic() || c == ' ' || c == '_' || c == '-')
        {
            continue;
        }
        let key = norm_key(k);
        if key.is_empty() || key.split('_').count() > 4 {
            continue;
        }
        let v = v.trim().trim_matches('*').trim();
        let value = match parse_loose(v) {
            Ok((val, used)) if used >= v.chars().count() => val,
            _ => Value::String(v.to_string()),
        };
        map.entry(key).or_insert(value);
    }
    (!map.is_empty()).then_some(map)
}

// Field aliases (canonical form). The first of each list is the schema's name.
const DIRECTION: &[&str] = &[
    "direction",
    "best_direction",
    "chosen_direction",
    "next_direction",
    "selected_direction",
    "direction_index",
    "dir",
    "action",
    "decision",
    "answer",
];
const FOUND: &[&str] = &[
    "found",
    "target_found",
    "is_found",
    "found_target",
    "target_visible",
    "stop",
];
const REASON: &[&str] = &[
    "reason",
    "reasoning",
    "explanation",
    "rationale",
    "why",
    "thought",
    "justification",
];
const OBJECTS: &[&str] = &[
    "objects",
    "visible_objects",
    "object_list",
    "detected_objects",
    "objects_around",
    "surrounding_objects",
    "all_objects",
    "items",
];
const RELATIONS: &[&str] = &[
    "relations",
    "spatial_relations",
    "relationships",
    "spatial_relationships",
    "relation",
];
const ROOM: &[&str] = &[
    "room_type",
    "room",
    "scene",
    "scene_type",
    "room_or_scene",
    "room_or_scene_type",
    "location_type",
];
const LIKELIHOOD: &[&str] = &[
    "target_likelihood",
    "likelihood",
    "target_probability",
    "target_presence_likelihood",
    "target_likelihood_score",
    "target_presence",
    "probability",
];
const RICHNESS: &[&str] = &[
    "information_richness",
    "richness",
    "info_richness",
    "informativeness",
    "information",
];
const EXPLORABLE: &[&str] = &[
    "explorable",
    "is_explorable",
    "open",
    "is_open",
    "navigable",
    "passable",
    "explorable_open",
];
const WALKABLE: &[&str] = &[
    "walkable",
    "walkable_dot",
    "free_floor",
    "floor_dot",
    "farthest_floor",
    "farthest_free_floor",
];
const NOTES: &[&str] = &["notes", "note", "comment", "comments", "remarks"];
const DESCRIPTION: &[&str] = &[
    "description",
    "summary",
    "scene_description",
    "global_summary",
    "memory_entry",
    "short_description",
];
const VIEW: &[&str] = &["direction", "direction_index", "view", "view_index", "dir"];

impl Answer for Decision {
    const NAME: &'static str = "Decision";
    const KEYS: &'static [&'static [&'static str]] = &[DIRECTION, FOUND, REASON];
    fn schema() -> Value {
        Decision::json_schema()
    }
    fn from_loose(obj: &Map<String, Value>) -> Result<Self, AnswerProblem> {
        let dv = field(obj, DIRECTION).ok_or("the field \"direction\" is missing")?;
        let direction = coerce::direction(dv).map_err(|e| format!("\"direction\": {e}"))?;
        let found = match field(obj, FOUND) {
            None | Some(Value::Null) => false,
            Some(v) => coerce::boolean(v).map_err(|e| format!("\"found\": {e}"))?,
        };
        let reason = field(obj, REASON)
            .and_then(coerce::text)
            .unwrap_or_default();
        Ok(Decision {
            direction,
            found,
            reason,
        })
    }
}

impl Answer for GlobalSummary {
    const NAME: &'static str = "GlobalSummary";
    const KEYS: &'static [&'static [&'static str]] = &[OBJECTS, ROOM, DESCRIPTION];
    fn schema() -> Value {
        GlobalSummary::json_schema()
    }
    fn from_loose(obj: &Map<String, Value>) -> Result<Self, AnswerProblem> {
        let objects = match field(obj, OBJECTS) {
            Some(v) => coerce::names(v).map_err(|e| format!("\"objects\": {e}"))?,
            None => Vec::new(),
        };
        let room_type = field(obj, ROOM)
            .and_then(coerce::text)
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "unknown".into());
        let description = field(obj, DESCRIPTION)
            .and_then(coerce::text)
            .filter(|s| !s.is_empty());
        let description = description.unwrap_or_else(|| {
            if objects.is_empty() {
                room_type.clone()
            } else {
                format!("{room_type} with {}", objects.join(", "))
            }
        });
        Ok(GlobalSummary {
            objects,
            room_type,
            description,
            floor: None,
        })
    }
}

impl Answer for LocalDescription {
    const NAME: &'static str = "LocalDescription";
    const KEYS: &'static [&'static [&'static str]] =
        &[OBJECTS, RELATIONS, ROOM, LIKELIHOOD, RICHNESS, EXPLORABLE];
    fn schema() -> Value {
        LocalDescription::json_schema()
    }
    /// Required: `target_likelihood` and one of `objects` / `room_type`. Defaults: no objects
    /// or relations, room "unknown", information richness 0.5, explorable true, no notes;
    /// direction 0 (the caller sets it from the request).
    fn from_loose(obj: &Map<String, Value>) -> Result<Self, AnswerProblem> {
        let objects_v = field(obj, OBJECTS);
        let room_v = field(obj, ROOM)
            .and_then(coerce::text)
            .filter(|s| !s.is_empty());
        if objects_v.is_none() && room_v.is_none() {
            return Err("the fields \"objects\" and \"room_type\" are both missing".into());
        }
        let objects = objects_v
            .map(coerce::objects)
            .transpose()
            .map_err(|e| format!("\"objects\": {e}"))?
            .unwrap_or_default();
        let relations = field(obj, RELATIONS)
            .map(coerce::relations)
            .transpose()
            .map_err(|e| format!("\"relations\": {e}"))?
            .unwrap_or_default();
        let lv = field(obj, LIKELIHOOD)
            .ok_or("the field \"target_likelihood\" (a number from 0 to 1) is missing")?;
        let target_likelihood =
            coerce::probability(lv).map_err(|e| format!("\"target_likelihood\": {e}"))?;
        let information_richness = match field(obj, RICHNESS) {
            None | Some(Value::Null) => 0.5,
            Some(v) => {
                coerce::probability(v).map_err(|e| format!("\"information_richness\": {e}"))?
            }
        };
        let explorable = match field(obj, EXPLORABLE) {
            None | Some(Value::Null) => true,
            Some(v) => coerce::boolean(v).map_err(|e| format!("\"explorable\": {e}"))?,
        };
        let direction = field(obj, VIEW)
            .and_then(|v| coerce::direction(v).ok())
            .unwrap_or(0);
        let notes = field(obj, NOTES)
            .and_then(coerce::text)
            .filter(|s| !s.is_empty());
        // optional: a missing or unreadable dot is no walkable point (the controller then
        // walks straight that way)
        let walkable = field(obj, WALKABLE).and_then(coerce::dot);
        Ok(LocalDescription {
            direction,
            objects,
            relations,
            room_type: room_v.unwrap_or_else(|| "unknown".into()),
            target_likelihood,
            information_richness,
            explorable,
            walkable,
            notes,
        })
    }
}
