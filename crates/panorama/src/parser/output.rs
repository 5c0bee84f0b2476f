//! What a scene parser returns.

use crate::answer::{GlobalSummary, LocalDescription};
use crate::calls::{CallFailure, CallRecord};
use serde::{Deserialize, Serialize};

/// Who produced a parse.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ParserSource {
    Mllm { model: String },
    GroundTruth,
}

/// The parse of one panorama. It may be partial: a view whose local description failed is
/// left out of `locals` and named in `unavailable`; a failed global summary is `None`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ParsedPanorama {
    /// One per available view, in the order of the input views.
    pub locals: Vec<LocalDescription>,
    /// The global summary; `None` when its model call failed.
    #[serde(default)]
    pub global: Option<GlobalSummary>,
    /// Directions (1..=6) of the input views whose local description failed.
    #[serde(default)]
    pub unavailable: Vec<u8>,
    pub source: ParserSource,
    /// Every model call made (empty for the ground-truth parser).
    pub calls: Vec<CallRecord>,
    /// Every failed attempt of a call (a model error, or an answer unreadable after its
    /// repair retry), the re-asked ones included.
    #[serde(default)]
    pub failures: Vec<CallFailure>,
}

impl ParsedPanorama {
    /// Some part is missing: a view's local description or the global summary.
    pub fn is_partial(&self) -> bool {
        !self.unavailable.is_empty() || self.global.is_none()
    }

    /// The directions with a local description, in input order.
    pub fn available(&self) -> Vec<u8> {
        self.locals.iter().map(|l| l.direction).collect()
    }
}
