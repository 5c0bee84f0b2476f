//! [`ask`]: one model call for a typed answer, with one repair retry when the answer cannot be
//! read (or fails the caller's check), recording every call.

use crate::answer::{parse_answer, Answer, AnswerError, AnswerProblem};
use crate::calls::CallRecord;
pub use crate::calls::{CallFailure, FailureKind};
use crate::model::{ChatModel, ChatRequest, ModelError};
use crate::prompts::{PromptError, PromptSet};
use crate::requests::repair_request;

/// Why [`ask`] got no answer. Carries the calls made.
#[derive(Debug, thiserror::Error)]
pub enum AskError {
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
    #[error(transparent)]
    Prompt(#[from] PromptError),
}

impl AskError {
    pub fn calls(&self) -> &[CallRecord] {
        match self {
            AskError::Model { calls, .. } | AskError::Answer { calls, .. } => calls,
            AskError::Prompt(_) => &[],
        }
    }

    /// Moves the calls out (the error keeps none).
    pub fn take_calls(&mut self) -> Vec<CallRecord> {
        match self {
            AskError::Model { calls, .. } | AskError::Answer { calls, .. } => std::mem::take(calls),
            AskError::Prompt(_) => Vec::new(),
        }
    }

    /// The call was cancelled ([`ModelError::Interrupted`]): a stop, not a model failure.
    pub fn is_interrupted(&self) -> bool {
        matches!(
            self,
            AskError::Model {
                source: ModelError::Interrupted,
                ..
            }
        )
    }

    /// The purpose of the call that failed ("local:3", "global", "decision", ...).
    pub fn purpose(&self) -> Option<&str> {
        match self {
            AskError::Model { purpose, .. } | AskError::Answer { purpose, .. } => Some(purpose),
            AskError::Prompt(_) => None,
        }
    }
}

/// What [`ask_retrying`] got: the answer (or the last attempt's error, its calls moved into
/// `calls`), every call of every attempt, and each failed attempt.
#[derive(Debug)]
pub struct Asked<T> {
    pub answer: Result<T, AskError>,
    pub calls: Vec<CallRecord>,
    pub failures: Vec<CallFailure>,
}

/// [`ask`], asked again up to `retries` more times when it fails (a model error, or an answer
/// unreadable after its repair retry). A cancelled call is not asked again and is not a
/// failure.
pub fn ask_retrying<T, M>(
    model: &M,
    prompts: &PromptSet,
    request: &ChatRequest,
    check: impl Fn(&T) -> Result<(), AnswerProblem>,
    retries: u32,
) -> Asked<T>
where
    T: Answer,
    M: ChatModel + ?Sized,
{
    let mut calls = Vec::new();
    let mut failures: Vec<CallFailure> = Vec::new();
    let mut attempt = 0;
    loop {
        match ask::<T, M>(model, prompts, request, &check) {
            Ok((t, c)) => {
                calls.extend(c);
                return Asked {
                    answer: Ok(t),
                    calls,
                    failures,
                };
            }
            Err(mut e) => {
                calls.extend(e.take_calls());
                if e.is_interrupted() {
                    return Asked {
                        answer: Err(e),
                        calls,
                        failures,
                    };
                }
                let kind = match &e {
                    AskError::Model { .. } => FailureKind::Model,
                    AskError::Answer { .. } => FailureKind::Answer,
                    AskError::Prompt(_) => FailureKind::Prompt,
                };
                let again = attempt < retries;
                failures.push(CallFailure {
                    purpose: e
                        .purpose()
                        .map(String::from)
                        .unwrap_or_else(|| request.purpose.clone()),
                    kind,
                    // the message and its cause (a model error or an answer error: leaves)
                    error: match std::error::Error::source(&e) {
                        Some(cause) => format!("{e}: {cause}"),
                        None => e.to_string(),
                    },
                    attempt,
                    retried: again,
                });
                if !again {
                    return Asked {
                        answer: Err(e),
                        calls,
                        failures,
                    };
                }
                attempt += 1;
            }
        }
    }
}

/// Sends `request`, reads a `T` from the answer and applies `check` (e.g. a decision's
/// direction range). When that fails, sends the repair prompt once with the raw answer and the
/// problem, and reads again. Returns the answer and the records of the one or two calls.
pub fn ask<T, M>(
    model: &M,
    prompts: &PromptSet,
    request: &ChatRequest,
    check: impl Fn(&T) -> Result<(), AnswerProblem>,
) -> Result<(T, Vec<CallRecord>), AskError>
where
    T: Answer,
    M: ChatModel + ?Sized,
{
    let mut calls = Vec::new();
    let read = |raw: &str| -> Result<T, AnswerError> {
        let t = parse_answer::<T>(raw)?;
        check(&t).map_err(|p| AnswerError {
            expected: T::NAME,
            message: p.0,
            raw: raw.to_string(),
        })?;
        Ok(t)
    };
    let call = |req: &ChatRequest,
                repaired: bool,
                calls: &mut Vec<CallRecord>|
     -> Result<String, AskError> {
        match model.chat(req) {
            Ok(resp) => {
                calls.push(CallRecord::new(req, &resp, repaired));
                Ok(resp.text)
            }
            Err(source) => {
                let mut rec = CallRecord::new(req, &Default::default(), repaired);
                rec.error = Some(source.to_string());
                calls.push(rec);
                Err(AskError::Model {
                    purpose: req.purpose.clone(),
                    source,
                    calls: std::mem::take(calls),
                })
            }
        }
    };
    let raw = call(request, false, &mut calls)?;
    let first_err = match read(&raw) {
        Ok(t) => return Ok((t, calls)),
        Err(e) => e,
    };
    if let Some(last) = calls.last_mut() {
        last.error = Some(first_err.to_string());
    }
    let repair = repair_request(
        prompts,
        &request.purpose,
        T::NAME,
        &T::schema(),
        &raw,
        &first_err.message,
    )?;
    let raw2 = call(&repair, true, &mut calls)?;
    match read(&raw2) {
        Ok(t) => Ok((t, calls)),
        Err(e) => {
            if let Some(last) = calls.last_mut() {
                last.error = Some(e.to_string());
            }
            Err(AskError::Answer {
                purpose: request.purpose.clone(),
                source: e,
                calls,
            })
        }
    }
}
