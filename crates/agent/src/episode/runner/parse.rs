//! Stages 2–3 of the episode loop: the panorama's parse, with its failures counted, logged and
//! judged by `--on-model-failure`, and the abort that policy may call for.

use super::Episode;
use crate::episode::decide::DecisionMode;
use crate::episode::log::*;
use crate::episode::tally::*;
use crate::episode::topics;
use panonav_panorama::parser::{PanoramaInput, ParsedPanorama};
use serde_json::json;

impl Episode<'_> {
    /// Stages 2-3, the parse (decoupled mode): `Some(None)` in one-step mode or after a failed parse
    /// (counted and logged as a fallback event; the decision is then the fallback); `None`
    /// when the episode ends here (cancelled, or `--on-model-failure abort`). A failed part is
    /// left out (a view unavailable, no global summary), counted and logged.
    pub(super) fn parse(
        &mut self,
        input: &PanoramaInput,
    ) -> Result<Option<Option<ParsedPanorama>>, crate::AgentError> {
        if self.config.mode == DecisionMode::OneStep {
            return Ok(Some(None));
        }
        let step = self.sim.steps();
        let p = match self.parser.parse(input) {
            Ok(p) => p,
            Err(err) if self.stop.stop_now() => {
                // cancelled calls are not a model failure: count them, and stop
                self.usage.add(err.calls());
                self.interrupted = true;
                return Ok(None);
            }
            Err(err) => {
                (self.progress)(&format!(
                    "parse failed, the decision is the fallback: {err}"
                ));
                // the failed parse's calls (prompts, raw answers, errors) count and are logged
                self.usage.add(err.calls());
                let (event, model_failure) = self.tally.parse_failed(step, &err);
                let t = self.t();
                if let Some(l) = self.log.as_deref_mut() {
                    log_calls(l, t, err.calls())?;
                    topics::ERROR.log(
                        l,
                        t,
                        &json!({"step": step, "error": panonav_sim::format_chain(&err)}),
                    )?;
                    log_fallback(l, t, &event)?;
                }
                if let Some(f) = model_failure.and_then(|f| self.tally.abort_on(&[f])) {
                    self.abort_with(&f, &[])?;
                    return Ok(None);
                }
                return Ok(Some(None));
            }
        };
        let events = self.tally.parse(step, &p, false);
        if p.is_partial() {
            (self.progress)(&partial_parse_line(&p));
        }
        let t = self.t();
        if let Some(l) = self.log.as_deref_mut() {
            for e in &events {
                log_fallback(l, t, e)?;
            }
        }
        if let Some(f) = self.tally.abort_on(&p.failures) {
            self.usage.add(p.calls.iter());
            self.abort_with(&f, &p.calls)?;
            return Ok(None);
        }
        Ok(Some(Some(p)))
    }

    /// `--on-model-failure abort`: logs the failed call (and `calls`) and says so.
    pub(super) fn abort_with(
        &mut self,
        f: &panonav_panorama::ask::CallFailure,
        calls: &[panonav_panorama::parser::CallRecord],
    ) -> Result<(), crate::AgentError> {
        let (t, step) = (self.t(), self.sim.steps());
        if let Some(l) = self.log.as_deref_mut() {
            log_calls(l, t, calls)?;
            log_fallback(l, t, &abort_event(step, f))?;
        }
        (self.progress)(&format!(
            "--on-model-failure abort: the model call {} failed: {}",
            f.purpose, f.error
        ));
        Ok(())
    }
}
