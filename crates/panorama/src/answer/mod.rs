//! Typed model answers, their published JSON Schemas and the forgiving parser.

mod coerce;
mod loose_json;
mod parse;
mod problem;
mod schema;
mod types;

pub use parse::{parse_answer, parse_decision, Answer, AnswerError};
pub use problem::AnswerProblem;
pub use types::{
    distance_of, Decision, Distance, Dot, GlobalSummary, LocalDescription, LocalObject, Relation,
    MID_MAX_M, NEAR_MAX_M,
};
