//! What a failed model call does (`--on-model-failure`) and how failures are counted.
//!
//! A model call fails when the model errs (HTTP error, timeout, unreachable server, a Python
//! callable's error) or its answer stays unreadable after the one repair retry. A cancelled call
//! ([`panonav_panorama::ModelError::Interrupted`], a stop "now") is a stop, never a failure.

use crate::limits::MODEL_FAILURE_RETRIES;
use panonav_sim::InvalidValue;
use std::fmt;
use std::str::FromStr;

/// What a failed model call does. Written and read as `skip`, `retry:N` or `abort`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OnModelFailure {
    /// The default: the failed call's part is unavailable (a view left out of the decision, no
    /// global summary, or the decider's fallback) and the episode goes on; counted and logged.
    #[default]
    Skip,
    /// A failed call is asked again up to N more times, then treated as `Skip`.
    Retry(u32),
    /// The episode ends at the first failed call (an error record in `eval`, a non-zero exit
    /// in `run`).
    Abort,
}

impl OnModelFailure {
    /// How many more times a failed call is asked (N of `retry:N`, else 0).
    pub fn retries(self) -> u32 {
        match self {
            OnModelFailure::Retry(n) => n,
            _ => 0,
        }
    }
}

impl fmt::Display for OnModelFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OnModelFailure::Skip => f.write_str("skip"),
            OnModelFailure::Retry(n) => write!(f, "retry:{n}"),
            OnModelFailure::Abort => f.write_str("abort"),
        }
    }
}

impl FromStr for OnModelFailure {
    type Err = InvalidValue;

    /// `skip`, `retry:N` (N in [`MODEL_FAILURE_RETRIES`]) or `abort`.
    fn from_str(s: &str) -> Result<Self, InvalidValue> {
        let t = s.trim();
        match t {
            "skip" => Ok(OnModelFailure::Skip),
            "abort" => Ok(OnModelFailure::Abort),
            _ => match t.strip_prefix("retry:") {
                Some(n) => MODEL_FAILURE_RETRIES
                    .parse_u32(n)
                    .map(OnModelFailure::Retry)
                    .map_err(|e| InvalidValue(e.to_string())),
                None => Err(InvalidValue(format!(
                    "{t:?}: use skip (a failed call's part is left out; the default), \
                     retry:N (ask a failed call again up to N more times, N from {} to {}) \
                     or abort (end the episode at the failure)",
                    MODEL_FAILURE_RETRIES.min, MODEL_FAILURE_RETRIES.max
                ))),
            },
        }
    }
}

impl serde::Serialize for OnModelFailure {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for OnModelFailure {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// The model failures of an episode (a record's and a report's `model_failures`; the tables
/// sum them). Every field defaults to 0 so that records written before it read back.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct ModelFailureCounts {
    /// Failed attempts of model calls: a model error, or an answer unreadable after its repair
    /// retry (each attempt counts; cancelled calls do not).
    pub failed_calls: usize,
    /// Unreadable answers that the repair retry made readable.
    pub repaired_answers: usize,
    /// Failed calls that were asked again (`retry:N`).
    pub retried_calls: usize,
    /// Parses that were partial or missing: a view unavailable, no global summary, or no parse
    /// at all (also the forward view's parse while approaching, when that view failed).
    pub parse_fallbacks: usize,
    /// Views left out of a decision because their local description failed.
    pub unavailable_views: usize,
    /// Steps without a global summary (decided from the local descriptions; memory not pushed).
    pub missing_summaries: usize,
    /// Decisions that were the decider's fallback (unusable answers, or nothing to decide
    /// from), the one-step approach's forward-view questions included.
    pub decision_fallbacks: usize,
}

impl std::fmt::Display for ModelFailureCounts {
    /// One line for summaries: "2 failed calls (1 retried), 0 repaired answers, ...".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} failed calls ({} retried), {} repaired answers, {} parse fallbacks ({} views \
             unavailable, {} steps without a global summary), {} decision fallbacks",
            self.failed_calls,
            self.retried_calls,
            self.repaired_answers,
            self.parse_fallbacks,
            self.unavailable_views,
            self.missing_summaries,
            self.decision_fallbacks
        )
    }
}

impl ModelFailureCounts {
    /// Adds `other` field by field.
    pub fn add(&mut self, other: &ModelFailureCounts) {
        self.failed_calls += other.failed_calls;
        self.repaired_answers += other.repaired_answers;
        self.retried_calls += other.retried_calls;
        self.parse_fallbacks += other.parse_fallbacks;
        self.unavailable_views += other.unavailable_views;
        self.missing_summaries += other.missing_summaries;
        self.decision_fallbacks += other.decision_fallbacks;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_policy_reads_and_writes_as_on_the_command_line() {
        for (s, p) in [
            ("skip", OnModelFailure::Skip),
            ("retry:2", OnModelFailure::Retry(2)),
            ("abort", OnModelFailure::Abort),
        ] {
            assert_eq!(s.parse::<OnModelFailure>(), Ok(p));
            assert_eq!(p.to_string(), s);
            assert_eq!(serde_json::to_string(&p).unwrap(), format!("\"{s}\""));
        }
        assert_eq!(OnModelFailure::default(), OnModelFailure::Skip);
        for bad in ["retry:0", "retry:11", "retry:-1", "retry:", "retry:x"] {
            let e = bad.parse::<OnModelFailure>().unwrap_err().0;
            assert!(e.contains("from 1 to 10"), "{bad}: {e}");
        }
        let e = "ignore".parse::<OnModelFailure>().unwrap_err().0;
        assert!(
            e.contains("skip") && e.contains("retry:N") && e.contains("abort"),
            "{e}"
        );
        assert!(serde_json::from_str::<OnModelFailure>("\"retry:99\"").is_err());
    }

    #[test]
    fn counts_of_older_records_default_to_zero() {
        let c: ModelFailureCounts = serde_json::from_str("{}").unwrap();
        assert_eq!(c, ModelFailureCounts::default());
    }
}
