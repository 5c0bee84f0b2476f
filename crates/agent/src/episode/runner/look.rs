//! The approach's look at the forward view: the target's objects seen there, from the parser
//! (decoupled mode) or the one-step decider, logged on `/panonav/approach`.

use super::{Episode, SLOW_WAIT};
use crate::controller::{sightings, Sighting};
use crate::episode::decide::{DecisionInput, DecisionMode};
use crate::episode::log::*;
use crate::episode::tally::*;
use crate::episode::topics;
use panonav_sim::render::ViewLayout;
use serde_json::json;
use std::time::Instant;

impl Episode<'_> {
    /// The forward view looked at while approaching: the objects of the target's category seen
    /// there (empty: none), or `None` when the episode ends here (stopped, aborted). Decoupled mode
    /// parses the view (the parse is logged); one-step mode asks the one-step decider, whose
    /// "found" places the target straight ahead.
    pub(super) fn look(
        &mut self,
        size: (u32, u32),
    ) -> Result<Option<Vec<Sighting>>, crate::AgentError> {
        // each look follows a move: a requested stop ends the episode here
        if self.stop.stop_requested() {
            self.interrupted = true;
            return Ok(None);
        }
        self.flush_before_wait()?;
        let one = self.observe(ViewLayout::Full(1))?;
        let wait = Instant::now();
        let step = self.sim.steps();
        if self.config.mode == DecisionMode::OneStep {
            let out = self.decider.decide(&DecisionInput {
                target: &self.config.target,
                input: &one,
                parsed: None,
                memory: &self.memory,
                policy: self.config.memory_policy,
                feedback: None,
                floor: self.controller.floors.context(),
            });
            self.waits = !self.needs_gt || wait.elapsed() > SLOW_WAIT;
            self.usage.add(out.calls.iter());
            if self.stop.stop_now() {
                self.interrupted = true;
                return Ok(None);
            }
            let events = self.tally.decision(step, &out);
            let t = self.t();
            if let Some(l) = self.log.as_deref_mut() {
                log_calls(l, t, &out.calls)?;
                topics::APPROACH.log(
                    l,
                    t,
                    &json!({"step": step, "local": null, "error": out.fallback,
                        "found": out.decision.found, "reason": out.decision.reason}),
                )?;
                for e in &events {
                    log_fallback(l, t, e)?;
                }
            }
            if let Some(f) = self.tally.abort_on(&out.failures) {
                self.abort_with(&f, &[])?;
                return Ok(None);
            }
            let (w, h) = size;
            return Ok(Some(
                out.decision
                    .found
                    .then_some(Sighting {
                        offset: Some([0.0, 1.0]),
                        bearing_deg: 0.0,
                        near: true,
                        pixel: [w as f32 * 0.5, h as f32 * 0.5],
                    })
                    .into_iter()
                    .collect(),
            ));
        }
        let parsed_one = self.parser.parse_view(&one);
        self.waits = !self.needs_gt || wait.elapsed() > SLOW_WAIT;
        let one_calls = match &parsed_one {
            Ok(p) => p.calls.clone(),
            Err(e) => e.calls().to_vec(),
        };
        self.usage.add(one_calls.iter());
        if self.stop.stop_now() {
            self.interrupted = true;
            return Ok(None);
        }
        let (events, failed) = match &parsed_one {
            Ok(p) => (
                self.tally.parse(step, p, true),
                self.tally.abort_on(&p.failures),
            ),
            Err(e) => {
                let (event, f) = self.tally.parse_failed(step, e);
                (vec![event], f.and_then(|f| self.tally.abort_on(&[f])))
            }
        };
        let t = self.t();
        if let Some(l) = self.log.as_deref_mut() {
            log_calls(l, t, &one_calls)?;
            let (local, error) = match &parsed_one {
                Ok(p) => (
                    p.locals.first(),
                    p.failures
                        .iter()
                        .find(|f| f.purpose.starts_with("local:") && !f.retried)
                        .map(|f| f.error.clone()),
                ),
                Err(e) => (None, Some(panonav_sim::format_chain(e))),
            };
            topics::APPROACH.log(l, t, &json!({"step": step, "local": local, "error": error}))?;
            for e in &events {
                log_fallback(l, t, e)?;
            }
            if let Some(f) = &failed {
                log_fallback(l, t, &abort_event(step, f))?;
            }
        }
        if failed.is_some() {
            return Ok(None);
        }
        let local = parsed_one.ok().and_then(|p| p.locals.into_iter().next());
        Ok(Some(local.map_or_else(Vec::new, |l| {
            sightings(
                &l,
                &self.config.target,
                0.0,
                size,
                &self.controller.camera,
                self.config.grid,
            )
        })))
    }
}
