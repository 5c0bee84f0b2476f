//! The published JSON Schemas of the answers, as the prompts state them and structured-output
//! servers enforce them. Copies live in `crates/panorama/schemas/*.json`; a test keeps them
//! equal to these (run it with `UPDATE_SCHEMAS=1` to rewrite them).

use super::types::{Decision, GlobalSummary, LocalDescription};
use serde_json::{json, Value};

impl LocalDescription {
    /// Schema of a Local Directional Parsing answer.
    pub fn json_schema() -> Value {
        json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "LocalDescription",
            "type": "object",
            "properties": {
                "direction": {"type": "integer", "minimum": 1, "maximum": 6,
                    "description": "number of the direction this view shows"},
                "objects": {"type": "array", "description": "objects visible in this view",
                    "items": {
                        "type": "object",
                        "properties": {
                            "name": {"type": "string", "description": "object category, e.g. chair"},
                            "dot": {"type": "array", "items": {"type": "integer", "minimum": 1},
                                "minItems": 2, "maxItems": 2,
                                "description": "nearest dot as [row, col], row 1 at the top"},
                            "distance": {"type": "string", "enum": ["near", "mid", "far"]},
                            "confidence": {"type": "number", "minimum": 0, "maximum": 1},
                            "floor_px": {"type": "array", "items": {"type": "number", "minimum": 0},
                                "minItems": 2, "maxItems": 2,
                                "description": "optional, for models that ground to pixels: [x, y] of the point where the object meets the floor (bottom centre of its image box)"}
                        },
                        "required": ["name", "dot", "distance"],
                        "additionalProperties": false
                    }},
                "relations": {"type": "array", "description": "spatial relations between objects",
                    "items": {
                        "type": "object",
                        "properties": {
                            "subject": {"type": "string"},
                            "relation": {"type": "string", "description": "e.g. left of, on, next to"},
                            "object": {"type": "string"}
                        },
                        "required": ["subject", "relation", "object"],
                        "additionalProperties": false
                    }},
                "room_type": {"type": "string", "description": "room or scene type, or unknown"},
                "target_likelihood": {"type": "number", "minimum": 0, "maximum": 1,
                    "description": "how likely the target is found by going this way"},
                "information_richness": {"type": "number", "minimum": 0, "maximum": 1,
                    "description": "how much there is to discover this way"},
                "explorable": {"type": "boolean", "description": "the way is open to walk into"},
                "walkable": {"type": ["array", "null"], "items": {"type": "integer", "minimum": 1},
                    "minItems": 2, "maxItems": 2,
                    "description": "the dot on free floor farthest from the camera as [row, col], or null when no floor is visible"},
                "notes": {"type": "string"}
            },
            "required": ["direction", "objects", "relations", "room_type", "target_likelihood",
                         "information_richness", "explorable"],
            "additionalProperties": false
        })
    }
}

impl GlobalSummary {
    /// Schema of a Global Panoramic Summary answer.
    pub fn json_schema() -> Value {
        json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "GlobalSummary",
            "type": "object",
            "properties": {
                "objects": {"type": "array", "items": {"type": "string"},
                    "description": "objects around the agent, over all views"},
                "room_type": {"type": "string", "description": "room or scene the agent is in"},
                "description": {"type": "string",
                    "description": "one or two sentences describing this place, to be remembered"}
            },
            "required": ["objects", "room_type", "description"],
            "additionalProperties": false
        })
    }
}

impl Decision {
    /// Schema of a decision answer.
    pub fn json_schema() -> Value {
        json!({
            "$schema": "https://json-schema.org/draft/2020-12/schema",
            "title": "Decision",
            "type": "object",
            "properties": {
                "direction": {"type": "integer", "minimum": 1, "maximum": 6,
                    "description": "number of the direction to go"},
                "found": {"type": "boolean",
                    "description": "true when the target is visible in that direction and close enough to stop by"},
                "reason": {"type": "string", "description": "a short justification"}
            },
            "required": ["direction", "found", "reason"],
            "additionalProperties": false
        })
    }
}
