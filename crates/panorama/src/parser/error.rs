//! Errors of scene parsing.

use crate::answer::AnswerError;
use crate::ask::AskError;
use crate::calls::CallRecord;
use crate::model::ModelError;
use crate::prompts::PromptError;

/// Why a panorama could not be parsed. Failures after model calls carry the calls made so far
/// (`calls()`), so the episode log keeps every prompt and raw answer.
#[derive(Debug, thiserror::Error)]
pub enum SceneParseError {
    #[error("the model call {purpose} failed")]
    Model {
        purpose: String,
        source: ModelError,
        calls: Vec<CallRecord>,
    },
    #[error("the answer to {purpose} could not be read even after a repair retry")]
    Answer {
        purpose: String,
        source: AnswerError,
        calls: Vec<CallRecord>,
    },
    #[error("view {direction} has no ground truth; the ground-truth parser needs it for every view, so ask the simulator to render depth and instance ids")]
    MissingGroundTruth { direction: u8 },
    #[error("the panorama has no views; capture at least one view before parsing")]
    NoViews,
    #[error(transparent)]
    Prompt(#[from] PromptError),
}

impl SceneParseError {
    /// The model calls made before the failure (empty where none were made).
    pub fn calls(&self) -> &[CallRecord] {
        match self {
            SceneParseError::Model { calls, .. } | SceneParseError::Answer { calls, .. } => calls,
            _ => &[],
        }
    }

    pub(crate) fn from_ask(e: AskError, mut calls: Vec<CallRecord>) -> Self {
        match e {
            AskError::Model {
                purpose,
                source,
                calls: c,
            } => {
                calls.extend(c);
                SceneParseError::Model {
                    purpose,
                    source,
                    calls,
                }
            }
            AskError::Answer {
                purpose,
                source,
                calls: c,
            } => {
                calls.extend(c);
                SceneParseError::Answer {
                    purpose,
                    source,
                    calls,
                }
            }
            AskError::Prompt(p) => SceneParseError::Prompt(p),
        }
    }
}
