//! Panoramic scene parsing for PanoNav: SCAFFOLD dot-matrix images, prompts for local
//! directional parsing, the global panoramic summary and the decision, typed answers and a
//! forgiving answer parser, and the [`SceneParser`] implementations (MLLM and ground truth).
//!
//! Pure logic: no HTTP, no Python, no simulator.

pub mod answer;
pub mod ask;
pub mod calls;
pub mod categories;
pub mod direction;
pub mod dots;
pub mod model;
pub mod parser;
pub mod priors;
pub mod prompts;
pub mod requests;
mod text;

pub use answer::{
    parse_answer, parse_decision, Answer, AnswerError, AnswerProblem, Decision, Distance, Dot,
    GlobalSummary, LocalDescription, LocalObject, Relation,
};
pub use ask::{ask, ask_retrying, AskError, Asked, CallFailure, FailureKind};
pub use categories::{canonical_category, same_category};
pub use direction::{Direction, DirectionError, ViewSet};
pub use dots::{
    dot_center, dot_label, dot_pixel, draw_dot_matrix, nearest_dot, DotGrid, DotGridError,
};
pub use model::{
    ChatModel, ChatRequest, ChatResponse, Message, ModelError, Part, ResponseSchema, Role,
};
pub use parser::{
    CallRecord, GroundTruthParser, GroundTruthView, MllmParser, PanoramaInput, ParsedPanorama,
    ParserSource, SceneParseError, SceneParser, ViewInput, VisibleObject,
};
pub use priors::{co_occurrence, infer_room};
pub use prompts::{PromptError, PromptKind, PromptSet, RenderedPrompt, PROMPT_VERSION};
pub use requests::{
    decision_request, global_request, local_request, onestep_request, repair_request,
};
