//! Stages 4–5 of the episode loop: the decision from the parse, the memory and the controller's
//! feedback, logged with the views, parse, calls and memory, and its progress line.

use super::{Episode, SLOW_WAIT};
use crate::episode::decide::{DecisionFeedback, DecisionInput, DecisionOutcome};
use crate::episode::log::*;
use panonav_panorama::parser::{PanoramaInput, ParsedPanorama};
use std::time::Instant;

impl Episode<'_> {
    /// Stages 4-5, the decision, from the parse, the memory and the controller's feedback; logged
    /// with the views, parse, calls and memory. `None` when the episode ends here.
    pub(super) fn decide(
        &mut self,
        input: &PanoramaInput,
        parsed: Option<&ParsedPanorama>,
        wait: Instant,
    ) -> Result<Option<DecisionOutcome>, crate::AgentError> {
        let views: Vec<(u8, f32)> = input
            .views
            .iter()
            .map(|v| (v.direction, v.angle_deg))
            .collect();
        let pose = self.controller.pose();
        let feedback = self
            .feedback
            .take()
            .map(|f| DecisionFeedback::from_motion(f, &pose, &views));
        let outcome = self.decider.decide(&DecisionInput {
            target: &self.config.target,
            input,
            parsed,
            memory: &self.memory,
            policy: self.config.memory_policy,
            feedback: feedback.as_ref(),
            floor: self.controller.floors.context(),
        });
        self.controller.floors.decided();
        self.waits = !self.needs_gt || wait.elapsed() > SLOW_WAIT;
        if self.stop.stop_now() {
            // the decision may be a fallback after cancelled calls: not carried out
            self.usage.add(parsed.iter().flat_map(|p| p.calls.iter()));
            self.usage.add(outcome.calls.iter());
            self.interrupted = true;
            return Ok(None);
        }
        self.decisions += 1;
        let step = self.sim.steps();
        let events = self.tally.decision(step, &outcome);
        self.usage.add(
            parsed
                .iter()
                .flat_map(|p| p.calls.iter())
                .chain(outcome.calls.iter()),
        );
        self.decision_points.push(pos3(self.sim.state()));
        let t = self.t();
        if let Some(l) = self.log.as_deref_mut() {
            log_step(
                l,
                t,
                self.sim,
                input,
                parsed,
                &outcome,
                &self.memory,
                self.config,
            )?;
            if let Some(f) = &feedback {
                log_feedback(l, t, step, f)?;
            }
            log_progress(
                l,
                t,
                self.sim,
                self.config,
                &self.trajectory,
                &self.decision_points,
            )?;
            for e in &events {
                log_fallback(l, t, e)?;
            }
        }
        if let Some(f) = self.tally.abort_on(&outcome.failures) {
            self.abort_with(&f, &[])?;
            return Ok(None);
        }
        let d = outcome.decision.direction;
        (self.progress)(&format!(
            "step {:>3}  decision {:>2}  direction {d} ({})  found {}  geodesic {:.2} m{}{}\n          {}",
            step,
            self.decisions,
            panonav_panorama::Direction::new(d)
                .map(|x| x.angle_text())
                .unwrap_or_default(),
            outcome.decision.found,
            self.sim.geodesic_to_goal(&self.sim.state().position),
            if outcome.fallback.is_some() {
                "  [fallback]"
            } else {
                ""
            },
            match &feedback {
                Some(f) => format!("  [feedback: {}]", f.text),
                None => String::new(),
            },
            outcome.decision.reason
        ));
        Ok(Some(outcome))
    }
}
