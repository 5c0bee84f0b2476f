//! What is wrong with an answer: the sentence the repair prompt shows the model.

/// What is wrong with an answer, phrased for the model: the repair prompt shows it
/// ("the field \"direction\" is missing").
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct AnswerProblem(pub String);

impl From<String> for AnswerProblem {
    fn from(s: String) -> Self {
        AnswerProblem(s)
    }
}

impl From<&str> for AnswerProblem {
    fn from(s: &str) -> Self {
        AnswerProblem(s.to_string())
    }
}
