//! [`ask`]: one model call for a typed answer, with one repair retry when the answer cannot be
//! read (or fails the caller's check), recording every call.

use crate::answer::{parse_answer, Answer, AnswerError};
use crate::model::{ChatModel, ChatRequest, ModelError};
use crate::parser::CallRecord;
use crate::prompts::{PromptError, PromptSet};
use crate::requests::repair_request;

/// Why [`ask`] got no answer. Carries the calls made.
#[derive(Debug, thiserror::Error)]
pub enum AskError {
    #[error("the model call {purpose} failed: {source}")]
    Model {
        purpose: String,
        source: ModelError,
        calls: Vec<CallRecord>,
    },
    #[error("the answer to {purpose} could not be read even after a repair retry: {source}")]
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
}

/// Sends `request`, reads a `T` from the answer and applies `check` (e.g. a decision's
/// direction range). When that fails, sends the repair prompt once with the raw answer and the
/// problem, and reads again. Returns the answer and the records of the one or two calls.
pub fn ask<T, M>(
    model: &M,
    prompts: &PromptSet,
    request: &ChatRequest,
    check: impl Fn(&T) -> Result<(), String>,
) -> Result<(T, Vec<CallRecord>), AskError>
where
    T: Answer,
    M: ChatModel + ?Sized,
{
    let mut calls = Vec::new();
    let read = |raw: &str| -> Result<T, AnswerError> {
        let t = parse_answer::<T>(raw)?;
        check(&t).map_err(|message| AnswerError {
            expected: T::NAME,
            message,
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
