//! The episode loop in the simulator, in named stages (as rapier splits its pipeline step):
//! [`Episode::capture`] the panorama, [`Episode::parse`] it, [`Episode::decide`] with memory and
//! the controller's feedback, [`Episode::remember`], [`Episode::act`] through the
//! [`crate::controller::Controller`] (the same one the robot API drives), and
//! [`Episode::finish`]: metrics, the result record and the log's metadata. Logging goes along
//! in each stage (`log.rs`); model use and failures are counted in `tally.rs`.

use super::decide::{
    note_on_memory, Decider, DecisionFeedback, DecisionInput, DecisionMode, DecisionOutcome,
};
use super::failures::{ModelFailureCounts, OnModelFailure};
use super::log::*;
use super::observation::panorama_input;
use super::tally::*;
use crate::client::ImageFormat;
use crate::controller::{
    capture_turns, sightings, CameraModel, Command, Controller, ControllerConfig, Motion,
    MotionFeedback, MoveReport, Sighting, Turn,
};
use crate::mcap_log::EpisodeLog;
use crate::stop::StopSignal;
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::answer::GlobalSummary;
use panonav_panorama::parser::{PanoramaInput, ParsedPanorama, SceneParser};
use panonav_panorama::DotGrid;
use panonav_sim::render::{capture_panorama, Renderer, ViewLayout};
use panonav_sim::{Action, AgentState, EpisodeMetrics, Simulator, SuccessCriterion};
use serde_json::json;
use std::collections::BTreeMap;
use std::time::Instant;

/// Options of one episode.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeConfig {
    pub target: String,
    pub layout: ViewLayout,
    pub memory_capacity: usize,
    pub memory_policy: MemoryPolicy,
    pub mode: DecisionMode,
    /// Step budget (every action counts, panorama turns included unless `rig_360`).
    pub max_steps: usize,
    /// The motion controller's budgets and stop distance.
    pub controller: ControllerConfig,
    /// The camera rig sees 360° at once: panorama capture costs no turns.
    pub rig_360: bool,
    pub grid: DotGrid,
    /// Format of the logged views and dot images: PNG (lossless; small and fast for rendered
    /// views) or JPEG with `jpeg_quality`.
    pub log_image_format: ImageFormat,
    /// JPEG quality of the logged images when `log_image_format` is JPEG.
    pub jpeg_quality: u8,
    /// What a failed model call does. The loop applies `Abort`; the re-asks of `Retry(N)` are
    /// the parser's and decider's ([`crate::setup::build_agent`] gives them N).
    pub on_model_failure: OnModelFailure,
}

/// The step budget of an episode (Habitat ObjectNav's 500).
pub const DEFAULT_MAX_STEPS: usize = 500;

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            target: crate::defaults::TARGET.into(),
            layout: ViewLayout::Full(crate::defaults::VIEWS),
            memory_capacity: crate::defaults::MEMORY,
            memory_policy: crate::defaults::MEMORY_POLICY,
            mode: DecisionMode::Decoupled,
            max_steps: DEFAULT_MAX_STEPS,
            controller: ControllerConfig::default(),
            rig_360: false,
            grid: DotGrid::default(),
            log_image_format: ImageFormat::Png,
            jpeg_quality: 80,
            on_model_failure: OnModelFailure::Skip,
        }
    }
}

/// What happened, for the summary and `--json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeReport {
    pub target: String,
    /// The success protocol the metrics were measured under.
    pub protocol: Option<SuccessCriterion>,
    pub metrics: EpisodeMetrics,
    pub decisions: usize,
    /// Steps spent turning to capture panoramas (0 with a 360° rig).
    pub capture_turns: usize,
    /// Decisions whose motion the controller found blocked or going nowhere (reported to the
    /// next decision).
    pub stuck_moves: usize,
    /// Decisions that were the decider's fallback (= `model_failures.decision_fallbacks`).
    pub fallbacks: usize,
    /// Failed, repaired and retried model calls, parse and decision fallbacks.
    pub model_failures: ModelFailureCounts,
    /// Set when `--on-model-failure abort` ended the episode: the failed call and its error.
    pub aborted: Option<String>,
    pub interrupted: bool,
    pub wall_seconds: f64,
    pub model_seconds: f64,
    pub model_calls: usize,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    pub parser: String,
    pub decider: String,
    pub renderer: String,
    pub start: AgentState,
    pub trajectory: Vec<[f32; 3]>,
    pub decision_points: Vec<[f32; 3]>,
}

/// A parse and decision slower than this counts as waiting for a model (see `waits`).
const SLOW_WAIT: std::time::Duration = std::time::Duration::from_millis(200);

/// Progress lines for the caller (stderr in the CLI).
pub type Progress<'a> = &'a mut dyn FnMut(&str);

/// The `episode` metadata record of a log: scene source, target, parser, decider, the config,
/// start and embodiment as JSON, and the navigable grid's cell size and floor height (what
/// [`crate::plot::plot_episode`] needs to rebuild the map), and the goal's boxes and view
/// points (`goal`, a [`crate::plot::PlotGoal`]). Call after `reset`.
pub fn episode_metadata(
    sim: &Simulator,
    config: &EpisodeConfig,
    parser: &dyn SceneParser,
    decider: &dyn Decider,
) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert("scene".into(), sim.scene.source.display().to_string());
    md.insert("target".into(), config.target.clone());
    md.insert("parser".into(), parser.name());
    md.insert("decider".into(), decider.name());
    // these types always serialise
    let json = |r: Result<String, serde_json::Error>| r.unwrap_or_default();
    md.insert("config".into(), json(serde_json::to_string(config)));
    md.insert(
        "start".into(),
        json(serde_json::to_string(sim.start_state())),
    );
    md.insert(
        "embodiment".into(),
        json(serde_json::to_string(&sim.embodiment)),
    );
    md.insert("cell_size".into(), sim.grid.cell_size.to_string());
    md.insert("floor_y".into(), sim.start_state().position.y.to_string());
    // the goal's boxes and view points, for figures (`panonav plot`, `eval report`)
    if let Some(goal) = sim.goal() {
        md.insert(
            "goal".into(),
            json(serde_json::to_string(&crate::plot::PlotGoal::of(goal))),
        );
    }
    md
}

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
                self.sim.step(match t {
                    Turn::Left => Action::TurnLeft,
                    Turn::Right => Action::TurnRight,
                });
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

    /// Stages 2-3, the parse (decoupled mode): `Some(None)` in one-step mode or after a failed parse
    /// (counted and logged as a fallback event; the decision is then the fallback); `None`
    /// when the episode ends here (cancelled, or `--on-model-failure abort`). A failed part is
    /// left out (a view unavailable, no global summary), counted and logged.
    fn parse(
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
                self.tally.counts.parse_fallbacks += 1;
                let model_failure = parse_error_failure(&err);
                if model_failure.is_some() {
                    self.tally.counts.failed_calls += 1;
                }
                let t = self.t();
                let policy = self.tally.policy;
                if let Some(l) = self.log.as_deref_mut() {
                    log_calls(l, t, err.calls())?;
                    l.log_json(
                        "/panonav/error",
                        t,
                        "panonav.Error",
                        &json!({"type": "object", "properties": {
                            "step": {"type": "integer"}, "error": {"type": "string"}}}),
                        &json!({"step": step, "error": err.to_string()}),
                    )?;
                    log_fallback(
                        l,
                        t,
                        &fallback_event(
                            step,
                            "no_parse",
                            model_failure.as_ref().map(|f| f.purpose.as_str()),
                            None,
                            &err.to_string(),
                            policy,
                        ),
                    )?;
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
    fn abort_with(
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

    /// Stages 4-5, the decision, from the parse, the memory and the controller's feedback; logged
    /// with the views, parse, calls and memory. `None` when the episode ends here.
    fn decide(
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
        });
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

    /// Stage 6, memory: the step's global summary (a step without one adds nothing).
    fn remember(&mut self, parsed: Option<&ParsedPanorama>) {
        if let Some(g) = parsed.and_then(|p| p.global.as_ref()) {
            self.memory.push(g.clone());
        }
    }

    /// Stage 7, the controller carries the decision out: motions, looks at the forward view while
    /// approaching, Stop; its report becomes the next decision's feedback (and a note on the
    /// newest memory entry when the walk went nowhere).
    fn act(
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
                    let bumped = self.step(motion_action(m))?;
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
    fn step(&mut self, a: Action) -> Result<bool, crate::AgentError> {
        let out = self.sim.step(a);
        self.trajectory.push(pos3(&out.state));
        let t = self.t();
        let camera_height = self.sim.embodiment.camera_height;
        let steps = self.sim.steps();
        let geodesic = finite(self.sim.geodesic_to_goal(&out.state.position));
        if let Some(l) = self.log.as_deref_mut() {
            log_pose(l, t, &out.state, camera_height)?;
            l.log_json(
                "/panonav/action",
                t,
                "panonav.Action",
                &action_schema(),
                &json!({
                    "step": steps, "action": a.to_string(), "collided": out.collided,
                    "geodesic_to_goal_m": geodesic,
                }),
            )?;
        }
        Ok(out.collided)
    }

    /// The forward view looked at while approaching: the objects of the target's category seen
    /// there (empty: none), or `None` when the episode ends here (stopped, aborted). Decoupled mode
    /// parses the view (the parse is logged); one-step mode asks the one-step decider, whose
    /// "found" places the target straight ahead.
    fn look(&mut self, size: (u32, u32)) -> Result<Option<Vec<Sighting>>, crate::AgentError> {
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
                l.log_json(
                    "/panonav/approach",
                    t,
                    "panonav.Approach",
                    &approach_schema(),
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
        let parsed_one = self.parser.parse(&one);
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
                self.tally.counts.parse_fallbacks += 1;
                let f = parse_error_failure(e);
                if f.is_some() {
                    self.tally.counts.failed_calls += 1;
                }
                let event = fallback_event(
                    step,
                    "no_parse",
                    f.as_ref().map(|f| f.purpose.as_str()),
                    None,
                    &e.to_string(),
                    self.tally.policy,
                );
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
                Err(e) => (None, Some(e.to_string())),
            };
            l.log_json(
                "/panonav/approach",
                t,
                "panonav.Approach",
                &approach_schema(),
                &json!({"step": step, "local": local, "error": error}),
            )?;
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

    /// The controller's report of a decision's motion: logged; when it went nowhere, the next
    /// decision is told and the newest memory entry notes it.
    fn after_move(&mut self, report: &MoveReport) -> Result<(), crate::AgentError> {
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

/// The simulator action of a controller motion.
fn motion_action(m: Motion) -> Action {
    match m {
        Motion::TurnLeft => Action::TurnLeft,
        Motion::TurnRight => Action::TurnRight,
        Motion::Forward => Action::MoveAhead,
        Motion::Stop => Action::Stop,
    }
}
