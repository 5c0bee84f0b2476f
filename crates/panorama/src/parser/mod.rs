//! The [`SceneParser`] trait: one step's panorama in, six local descriptions and a global
//! summary out, plus a record of every model call for the episode log.
//!
//! Implementations: [`MllmParser`] (the paper's Panoramic Scene Parsing with a multimodal
//! model) and [`GroundTruthParser`] (the same outputs from simulator ground truth).

mod error;
mod ground_truth;
mod input;
mod mllm;
mod output;

pub use crate::answer::{MID_MAX_M, NEAR_MAX_M};
pub use crate::calls::CallRecord;
pub use error::SceneParseError;
pub use ground_truth::GroundTruthParser;
pub use input::{FloorDot, GroundTruthView, PanoramaInput, ViewInput, VisibleObject};
pub use mllm::MllmParser;
pub use output::{ParsedPanorama, ParserSource};

/// Turns one step's panorama into local descriptions and a global summary.
pub trait SceneParser: Send + Sync {
    /// A name for logs (`"mllm:<model>"`, `"ground-truth"`).
    fn name(&self) -> String;
    /// Whether the parser reads the simulator's ground truth (instance ids and depth), so that
    /// the caller renders those passes; RGB-only parsers leave it false.
    fn needs_ground_truth(&self) -> bool {
        false
    }
    /// Parses one panorama. `locals` come back in the order of `input.views`.
    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError>;
    /// Parses the views of an approach's look (the forward view): their local descriptions
    /// only, no global summary (a look adds nothing to the memory). By default the whole parse.
    fn parse_view(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        self.parse(input)
    }
}
