//! Stage 7 of the episode loop: the controller carries a decision out, one logged simulator
//! action at a time, and its report becomes the next decision's feedback.

use super::{Episode, Flow};
use crate::controller::{Command, MoveReport};
use crate::episode::decide::{note_on_memory, DecisionOutcome};
use crate::episode::log::*;
use crate::episode::topics;
use panonav_panorama::parser::{PanoramaInput, ParsedPanorama};
use panonav_sim::Action;
use serde_json::json;

impl Episode<'_> {
    /// Stage 7, the controller carries the decision out: motions, looks at the forward view while
    /// approaching, Stop; its report becomes the next decision's feedback (and a note on the
    /// newest memory entry when the walk went nowhere).
    pub(super) fn act(
        &mut self,
        input: &PanoramaInput,
        parsed: Option<&ParsedPanorama>,
        outcome: &DecisionOutcome,
    ) -> Result<Flow, crate::AgentError> {
        let d = outcome.decision.direction;
        let view = input.views.iter().find(|v| v.direction == d);
        let angle = view.map(|v| v.angle_deg).unwrap_or(0.0);
        let e = &self.sim.embodiment;
        let size = view
            .map(|v| v.rgb.dimensions())
            .unwrap_or((e.image_width, e.image_height));
        let local = parsed.and_then(|p| p.locals.iter().find(|l| l.direction == d));
        let plan =
            self.controller
                .begin(&outcome.decision, local, &self.config.target, angle, size);
        let (t, step) = (self.t(), self.sim.steps());
        if let Some(l) = self.log.as_deref_mut() {
            log_goal(l, t, step, &plan)?;
        }
        loop {
            match self.controller.next_command() {
                Command::Move(m) => {
                    if self.budget_spent() {
                        return Ok(Flow::End);
                    }
                    let bumped = self.step(Action::from(m))?;
                    self.controller.moved(m, bumped);
                }
                Command::Look => match self.look(size)? {
                    Some(s) => self.controller.looked(&s),
                    None => return Ok(Flow::End),
                },
                Command::Stop => {
                    if !self.budget_spent() {
                        self.step(Action::Stop)?;
                    }
                    return Ok(Flow::End);
                }
                Command::Decide(report) => {
                    self.after_move(&report)?;
                    return Ok(Flow::Continue);
                }
            }
        }
    }

    /// One action in the simulator, logged; whether it collided.
    pub(super) fn step(&mut self, a: Action) -> Result<bool, crate::AgentError> {
        let out = self.sim.step(a);
        self.controller.observe_height(out.state.position.y);
        self.trajectory.push(pos3(&out.state));
        let t = self.t();
        let camera_height = self.sim.embodiment.camera_height;
        let steps = self.sim.steps();
        let geodesic = finite(self.sim.geodesic_to_goal(&out.state.position));
        if let Some(l) = self.log.as_deref_mut() {
            log_pose(l, t, &out.state, camera_height)?;
            topics::ACTION.log(
                l,
                t,
                &json!({
                    "step": steps, "action": a.to_string(), "collided": out.collided,
                    "geodesic_to_goal_m": geodesic,
                }),
            )?;
        }
        Ok(out.collided)
    }

    /// The controller's report of a decision's motion: logged; when it went nowhere, the next
    /// decision is told and the newest memory entry notes it.
    pub(super) fn after_move(&mut self, report: &MoveReport) -> Result<(), crate::AgentError> {
        let (t, step) = (self.t(), self.sim.steps());
        if let Some(l) = self.log.as_deref_mut() {
            log_motion(l, t, step, report)?;
        }
        if let Some(p) = &report.plan {
            (self.progress)(&format!(
                "          motion: {:?} goal {:.1} m away -> {:?} after {:.2} m walked, {} motions, {} bumps",
                p.kind,
                p.offset[0].hypot(p.offset[1]),
                report.end,
                report.walked_m,
                report.motions,
                report.bumps
            ));
        }
        self.feedback = self.controller.feedback();
        if let Some(f) = &self.feedback {
            note_on_memory(&mut self.memory, f);
        }
        Ok(())
    }
}
