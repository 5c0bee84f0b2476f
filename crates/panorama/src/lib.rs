//! Panoramic scene parsing for PanoNav: SCAFFOLD dot-matrix images, prompts for local
//! directional parsing, the global panoramic summary and the decision, typed answers and a
//! forgiving answer parser, and the [`SceneParser`] implementations (MLLM and ground truth).
//!
//! Pure logic: no HTTP, no Python, no simulator.

pub mod direction;
pub mod dots;
pub mod model;
mod text;

pub use direction::{Direction, DirectionError, ViewSet};
pub use dots::{
    dot_center, dot_label, dot_pixel, draw_dot_matrix, nearest_dot, DotGrid, DotGridError,
};
pub use model::{
    ChatModel, ChatRequest, ChatResponse, Message, ModelError, Part, ResponseSchema, Role,
};
