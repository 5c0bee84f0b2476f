//! The episode's account of model use: calls, time and tokens ([`ModelUsage`]), failures and
//! fallbacks with the `--on-model-failure` verdicts ([`Tally`]), and their log events.

use super::decide::DecisionOutcome;
use super::failures::{ModelFailureCounts, OnModelFailure};
use panonav_panorama::ask::CallFailure;
use panonav_panorama::parser::{CallRecord, ParsedPanorama, SceneParseError};
use serde_json::json;

pub(super) fn fallback_event(
    step: usize,
    event: &str,
    purpose: Option<&str>,
    direction: Option<u8>,
    error: &str,
    policy: OnModelFailure,
) -> serde_json::Value {
    let policy_name = policy.to_string();
    if event == "abort" {
        tracing::warn!(step, purpose, policy = %policy_name, "model failure ends the episode: {error}");
    } else {
        tracing::info!(step, event, purpose, direction, policy = %policy_name, "model failure: {error}");
    }
    json!({"step": step, "event": event, "purpose": purpose, "direction": direction,
        "error": error, "policy": policy.to_string()})
}

pub(super) fn abort_event(step: usize, f: &CallFailure) -> serde_json::Value {
    fallback_event(
        step,
        "abort",
        Some(&f.purpose),
        None,
        &f.error,
        OnModelFailure::Abort,
    )
}

/// A parse error that is a model failure (a custom parser's model or answer error), as the
/// failure it is; `None` for the others (no views, no ground truth, a prompt error).
pub(super) fn parse_error_failure(e: &SceneParseError) -> Option<CallFailure> {
    use panonav_panorama::ask::FailureKind;
    let (purpose, kind) = match e {
        SceneParseError::Model { purpose, .. } => (purpose, FailureKind::Model),
        SceneParseError::Answer { purpose, .. } => (purpose, FailureKind::Answer),
        _ => return None,
    };
    Some(CallFailure {
        purpose: purpose.clone(),
        kind,
        error: panonav_sim::format_chain(e),
        attempt: 0,
        retried: false,
    })
}

/// The progress line of a partial parse.
pub(super) fn partial_parse_line(p: &ParsedPanorama) -> String {
    let mut parts = Vec::new();
    let why = |purpose: &str| {
        p.failures
            .iter()
            .rev()
            .find(|f| f.purpose == purpose)
            .map(|f| f.error.clone())
            .unwrap_or_default()
    };
    for d in &p.unavailable {
        parts.push(format!(
            "direction {d} unavailable ({})",
            why(&format!("local:{d}"))
        ));
    }
    if p.global.is_none() {
        parts.push(format!(
            "no global summary ({}; memory not updated)",
            why("global")
        ));
    }
    format!(
        "parse partial: {}; deciding from {} of {} directions",
        parts.join("; "),
        p.locals.len(),
        p.locals.len() + p.unavailable.len()
    )
}

/// The episode's failure counts and the `--on-model-failure` verdicts.
pub(super) struct Tally {
    pub(super) policy: OnModelFailure,
    pub(super) counts: ModelFailureCounts,
    pub(super) aborted: Option<String>,
}

impl Tally {
    /// A parse that failed as a whole: a parse fallback (and a failed call when a model call
    /// failed); its fallback event and the failed call.
    pub(super) fn parse_failed(
        &mut self,
        step: usize,
        e: &SceneParseError,
    ) -> (serde_json::Value, Option<CallFailure>) {
        self.counts.parse_fallbacks += 1;
        let f = parse_error_failure(e);
        if f.is_some() {
            self.counts.failed_calls += 1;
        }
        let event = fallback_event(
            step,
            "no_parse",
            f.as_ref().map(|f| f.purpose.as_str()),
            None,
            &panonav_sim::format_chain(e),
            self.policy,
        );
        (event, f)
    }

    pub(super) fn failures(&mut self, failures: &[CallFailure]) {
        self.counts.failed_calls += failures.len();
        self.counts.retried_calls += failures.iter().filter(|f| f.retried).count();
    }

    pub(super) fn retry_events(
        &self,
        step: usize,
        failures: &[CallFailure],
    ) -> Vec<serde_json::Value> {
        failures
            .iter()
            .filter(|f| f.retried)
            .map(|f| fallback_event(step, "retry", Some(&f.purpose), None, &f.error, self.policy))
            .collect()
    }

    /// Counts a parse; its fallback events. `approach`: the forward view's parse while
    /// approaching, where only the view counts (its global summary is not used).
    pub(super) fn parse(
        &mut self,
        step: usize,
        p: &ParsedPanorama,
        approach: bool,
    ) -> Vec<serde_json::Value> {
        self.failures(&p.failures);
        let mut events = self.retry_events(step, &p.failures);
        let last = |purpose: &str| {
            p.failures
                .iter()
                .rev()
                .find(|f| f.purpose == purpose)
                .map(|f| f.error.clone())
                .unwrap_or_default()
        };
        for &d in &p.unavailable {
            let purpose = format!("local:{d}");
            events.push(fallback_event(
                step,
                "view_unavailable",
                Some(&purpose),
                Some(d),
                &last(&purpose),
                self.policy,
            ));
        }
        self.counts.unavailable_views += p.unavailable.len();
        if !approach && p.global.is_none() {
            self.counts.missing_summaries += 1;
            events.push(fallback_event(
                step,
                "no_global_summary",
                Some("global"),
                None,
                &last("global"),
                self.policy,
            ));
        }
        if !p.unavailable.is_empty() || (!approach && p.global.is_none()) {
            self.counts.parse_fallbacks += 1;
        }
        events
    }

    /// Counts a decision; its fallback events.
    pub(super) fn decision(&mut self, step: usize, o: &DecisionOutcome) -> Vec<serde_json::Value> {
        self.failures(&o.failures);
        let mut events = self.retry_events(step, &o.failures);
        if let Some(why) = &o.fallback {
            self.counts.decision_fallbacks += 1;
            events.push(fallback_event(
                step,
                "decision_fallback",
                o.failures.last().map(|f| f.purpose.as_str()),
                Some(o.decision.direction),
                why,
                self.policy,
            ));
        }
        events
    }

    /// Under `abort`, the first failure among `failures` ends the episode: it is returned
    /// (and kept as the reason).
    pub(super) fn abort_on(&mut self, failures: &[CallFailure]) -> Option<CallFailure> {
        if self.policy != OnModelFailure::Abort {
            return None;
        }
        let f = failures.first()?.clone();
        self.abort(&f);
        Some(f)
    }

    pub(super) fn abort(&mut self, f: &CallFailure) {
        self.aborted
            .get_or_insert_with(|| format!("the model call {} failed: {}", f.purpose, f.error));
    }
}

/// Model calls, time and tokens of an episode so far.
#[derive(Debug, Default)]
pub(super) struct ModelUsage {
    pub(super) calls: usize,
    /// Repair calls whose answer was read.
    pub(super) repaired: usize,
    pub(super) seconds: f64,
    pub(super) prompt_tokens: u64,
    pub(super) completion_tokens: u64,
}

impl ModelUsage {
    pub(super) fn add<'a>(&mut self, calls: impl IntoIterator<Item = &'a CallRecord>) {
        for c in calls {
            self.calls += 1;
            if c.repaired && c.error.is_none() {
                self.repaired += 1;
            }
            self.seconds += c.seconds;
            self.prompt_tokens += c.prompt_tokens.unwrap_or(0);
            self.completion_tokens += c.completion_tokens.unwrap_or(0);
        }
    }
}
