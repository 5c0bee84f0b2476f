//! The episode loop in the simulator, in named stages (as rapier splits its pipeline step):
//! [`Episode::capture`] the panorama, [`Episode::parse`] it, [`Episode::decide`] with memory and
//! the controller's feedback, [`Episode::remember`], [`Episode::act`] through the
//! [`crate::controller::Controller`] (the same one the robot API drives), and
//! [`Episode::finish`]: metrics, the result record and the log's metadata. Logging goes along
//! in each stage (`log.rs`); model use and failures are counted in `tally.rs`.
//!
//! One file a stage group: `parse.rs` (stages 2–3 and `--on-model-failure abort`),
//! `decision.rs` (stages 4–5), `act.rs` (stage 7: the controller's motions and the log of each
//! action), `look.rs` (the approach's looks at the forward view).

mod act;
mod decision;
mod look;
mod parse;

use super::config::{EpisodeConfig, EpisodeReport};
use super::decide::Decider;
use super::failures::ModelFailureCounts;
use super::log::*;
use super::observation::panorama_input;
use super::tally::*;
use crate::controller::{capture_turns, CameraModel, Controller, Motion, MotionFeedback};
use crate::mcap_log::EpisodeLog;
use crate::stop::StopSignal;
use panonav_memory::MemoryQueue;
use panonav_panorama::answer::GlobalSummary;
use panonav_panorama::parser::{PanoramaInput, ParsedPanorama, SceneParser};
use panonav_sim::render::{capture_panorama, Renderer, ViewLayout};
use panonav_sim::{Action, Simulator};
use std::time::Instant;

/// A parse and decision slower than this counts as waiting for a model (see `waits`).
const SLOW_WAIT: std::time::Duration = std::time::Duration::from_millis(200);

/// Progress lines for the caller (stderr in the CLI).
pub type Progress<'a> = &'a mut dyn FnMut(&str);

/// Runs one episode. The simulator must have been `reset` with the goal.
///
/// `stop` is polled at check points: a requested stop ends the episode when the current step
/// is done (`interrupted`); a stop "now" also abandons the step after the panorama, the parse,
/// the decision, or an approach move (the model clients return [`panonav_panorama::ModelError::Interrupted`]
/// at once when they share its [`crate::Cancel`]). Either way the trajectory, the result record
/// and metadata are still written to the log. A plain `&AtomicBool` is a stop after the step.
#[allow(clippy::too_many_arguments)]
pub fn run_episode(
    sim: &mut Simulator,
    renderer: &mut Renderer,
    parser: &dyn SceneParser,
    decider: &dyn Decider,
    config: &EpisodeConfig,
    log: Option<&mut EpisodeLog>,
    stop: &dyn StopSignal,
    progress: Progress,
) -> Result<EpisodeReport, crate::AgentError> {
    let mut ep = Episode::new(sim, renderer, parser, decider, config, log, stop, progress)?;
    ep.run()?;
    ep.finish()
}

/// Whether the episode goes on after a stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Flow {
    Continue,
    /// Over: Stop, the step budget, an interruption or an abort.
    End,
}

/// One running episode: the pieces it runs with and what it has gathered so far.
struct Episode<'a> {
    sim: &'a mut Simulator,
    renderer: &'a mut Renderer,
    parser: &'a dyn SceneParser,
    decider: &'a dyn Decider,
    config: &'a EpisodeConfig,
    log: Option<&'a mut EpisodeLog>,
    stop: &'a dyn StopSignal,
    progress: Progress<'a>,
    t0: Instant,
    memory: MemoryQueue<GlobalSummary>,
    controller: Controller,
    trajectory: Vec<[f32; 3]>,
    decision_points: Vec<[f32; 3]>,
    decisions: usize,
    capture_turns: usize,
    usage: ModelUsage,
    tally: Tally,
    interrupted: bool,
    needs_gt: bool,
    /// Whether the parser and decider wait (for a model): the log is then flushed before each
    /// wait, so that a process killed during one loses nothing written before it; instant ones
    /// (the offline default) leave the chunks to the log's own interval, which compresses
    /// better. A model parser always counts as waiting; otherwise the last step's wait is the
    /// guess.
    waits: bool,
    /// The controller's report of the last motion, for the next decision.
    feedback: Option<MotionFeedback>,
}

impl<'a> Episode<'a> {
    #[allow(clippy::too_many_arguments)]
    fn new(
        sim: &'a mut Simulator,
        renderer: &'a mut Renderer,
        parser: &'a dyn SceneParser,
        decider: &'a dyn Decider,
        config: &'a EpisodeConfig,
        log: Option<&'a mut EpisodeLog>,
        stop: &'a dyn StopSignal,
        progress: Progress<'a>,
    ) -> Result<Self, crate::AgentError> {
        let memory = MemoryQueue::new(config.memory_capacity.max(1))?;
        let e = &sim.embodiment;
        let controller = Controller::new(
            config.controller.clone(),
            CameraModel::of(e),
            config.grid,
            e.turn_deg,
            e.forward_step,
        );
        let needs_gt = parser.needs_ground_truth();
        let mut ep = Self {
            trajectory: vec![pos3(sim.state())],
            sim,
            renderer,
            parser,
            decider,
            config,
            log,
            stop,
            progress,
            t0: Instant::now(),
            memory,
            controller,
            decision_points: Vec::new(),
            decisions: 0,
            capture_turns: 0,
            usage: ModelUsage::default(),
            tally: Tally {
                policy: config.on_model_failure,
                counts: ModelFailureCounts::default(),
                aborted: None,
            },
            interrupted: false,
            needs_gt,
            waits: true,
            feedback: None,
        };
        let camera_height = ep.sim.embodiment.camera_height;
        if let Some(l) = ep.log.as_deref_mut() {
            log_cameras(l, config.layout, &ep.sim.embodiment)?;
            log_pose(l, 0, ep.sim.state(), camera_height)?;
        }
        Ok(ep)
    }

    fn t(&self) -> u64 {
        self.t0.elapsed().as_nanos() as u64
    }

    fn budget_spent(&self) -> bool {
        self.sim.steps() >= self.config.max_steps
    }

    /// What is logged so far reaches the file before the next (long) wait.
    fn flush_before_wait(&mut self) -> Result<(), crate::AgentError> {
        if self.waits {
            if let Some(l) = self.log.as_deref_mut() {
                l.flush()?;
            }
        }
        Ok(())
    }

    /// The decide–act loop until Stop, the budget, an interruption or an abort.
    fn run(&mut self) -> Result<(), crate::AgentError> {
        // a decision that moved nothing would repeat itself forever (a 360° rig's panorama
        // costs no steps, so a "found" on the last step, with no room left to act, came round
        // again)
        let mut steps_at_last_decision = None;
        while !self.budget_spent() {
            if steps_at_last_decision == Some(self.sim.steps()) {
                break;
            }
            steps_at_last_decision = Some(self.sim.steps());
            if self.stop.stop_requested() {
                self.interrupted = true;
                break;
            }
            self.flush_before_wait()?;
            let Some(input) = self.capture()? else { break };
            if self.stop.stop_now() {
                self.interrupted = true;
                break;
            }
            let wait = Instant::now();
            let Some(parsed) = self.parse(&input)? else {
                break;
            };
            let Some(outcome) = self.decide(&input, parsed.as_ref(), wait)? else {
                break;
            };
            self.remember(parsed.as_ref());
            if self.act(&input, parsed.as_ref(), &outcome)? == Flow::End {
                break;
            }
        }
        Ok(())
    }

    /// Stage 1, the panorama (a single-camera robot turns for it): the parser's input, or `None` when
    /// the budget ran out while turning.
    fn capture(&mut self) -> Result<Option<PanoramaInput>, crate::AgentError> {
        if !self.config.rig_360 {
            for t in capture_turns(self.config.layout, self.sim.embodiment.turn_deg) {
                if self.budget_spent() {
                    return Ok(None);
                }
                self.sim.step(Action::from(Motion::from(t)));
                self.capture_turns += 1;
            }
        }
        Ok(Some(self.observe(self.config.layout)?))
    }

    /// Renders `layout`'s views at the agent's pose as the parser's input.
    fn observe(&mut self, layout: ViewLayout) -> Result<PanoramaInput, crate::AgentError> {
        let pano = capture_panorama(
            self.renderer,
            self.sim.state(),
            &self.sim.embodiment,
            layout,
            self.needs_gt,
        )?;
        let room = self
            .sim
            .scene
            .room_at(&self.sim.state().position)
            .map(|r| r.name.clone());
        Ok(panorama_input(
            &self.sim.scene,
            &pano,
            &self.config.target,
            self.config.grid,
            room,
        ))
    }

    /// Stage 6, memory: the step's global summary (a step without one adds nothing).
    fn remember(&mut self, parsed: Option<&ParsedPanorama>) {
        if let Some(g) = parsed.and_then(|p| p.global.as_ref()) {
            self.memory.push(GlobalSummary {
                floor: Some(self.controller.floors.context().floor),
                ..g.clone()
            });
        }
    }

    /// Metrics, the report, the trajectory and result records and the `result` metadata.
    fn finish(self) -> Result<EpisodeReport, crate::AgentError> {
        let metrics = self.sim.metrics();
        let report = EpisodeReport {
            target: self.config.target.clone(),
            protocol: self.sim.goal().map(|g| g.criterion),
            metrics,
            decisions: self.decisions,
            capture_turns: self.capture_turns,
            stuck_moves: self.controller.monitor.stuck_count,
            fallbacks: self.tally.counts.decision_fallbacks,
            model_failures: {
                let mut c = self.tally.counts.clone();
                c.repaired_answers = self.usage.repaired;
                c
            },
            aborted: self.tally.aborted.clone(),
            interrupted: self.interrupted,
            wall_seconds: self.t0.elapsed().as_secs_f64(),
            model_seconds: self.usage.seconds,
            model_calls: self.usage.calls,
            prompt_tokens: self.usage.prompt_tokens,
            completion_tokens: self.usage.completion_tokens,
            parser: self.parser.name(),
            decider: self.decider.name(),
            renderer: self.renderer.adapter_description(),
            start: *self.sim.start_state(),
            trajectory: self.trajectory,
            decision_points: self.decision_points,
        };
        if let Some(l) = self.log {
            log_result(l, self.t0.elapsed().as_nanos() as u64, &report)?;
        }
        Ok(report)
    }
}
