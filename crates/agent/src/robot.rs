//! The agent on a real robot: the views of one panorama in, a decision, then the same
//! closed-loop controller as the simulator loop ([`crate::controller::Controller`]) carrying it
//! out through the robot's motions, with no simulator. The robot supplies the images
//! ([`PanoramaSource`]: six cameras, or one camera it turns; and the forward view while
//! approaching) and moves ([`MotionExecutor`], whose bump signal the controller uses).
//!
//! Per decision: the goal pixel of the chosen view (the target's floor point when found, else
//! the walkable dot) projected onto the floor with [`RobotConfig::camera`]; walking there with
//! dead reckoning, around what it bumps into; when found, an approach that re-parses the
//! forward view after each step and stops only with the target in view. [`RobotAgent::run`]
//! does it all; [`RobotAgent::step`], [`RobotAgent::next_command`], [`RobotAgent::moved`] and
//! [`RobotAgent::look`] are the same loop for a caller that drives its own robot.
//!
//! Without simulator ground truth the parser must be a model ([`panonav_panorama::MllmParser`]);
//! the decider may be [`crate::episode::LlmDecider`] or the offline
//! [`crate::episode::HeuristicPlanner`].

use crate::controller::{
    sightings, CameraModel, Command, Controller, ControllerConfig, GoalPlan, Motion,
    MotionFeedback, MoveReport, Sighting,
};
use crate::episode::decide::note_on_memory;
use crate::episode::{Decider, DecisionFeedback, DecisionInput};
use image::RgbImage;
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::parser::{CallRecord, PanoramaInput, ParsedPanorama, SceneParser, ViewInput};
use panonav_panorama::{draw_dot_matrix, DotGrid, GlobalSummary, ViewSet};
use std::sync::Arc;

/// An error from the robot's own code (camera, motors).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

pub use crate::controller::motion::RobotAction;

/// Captures the views of one panorama, in direction order: direction 1 along the heading, then
/// clockwise in steps of 360° / n (six views: 0°, 60°, ... 300°; three views: 300°, 0°, 60°).
pub trait PanoramaSource {
    fn capture(&mut self) -> Result<Vec<RgbImage>, BoxError>;
    /// The forward view alone, for the approach's looks; `None` (the default): the agent
    /// captures the panorama and takes its view straight ahead.
    fn capture_ahead(&mut self) -> Result<Option<RgbImage>, BoxError> {
        Ok(None)
    }
}

/// Carries out one motion; returns whether it was blocked (a MoveAhead that could not move:
/// the bump signal).
pub trait MotionExecutor {
    fn execute(&mut self, action: &RobotAction) -> Result<bool, BoxError>;
}

/// Why a robot step failed.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    #[error("the panorama has {got} views; this agent is configured for {expected} (direction 1 = heading, then clockwise)")]
    ViewCount { expected: usize, got: usize },
    #[error("view {index} is {width}x{height} pixels, view 1 is {w1}x{h1}: all views must have one size")]
    ViewSize {
        index: usize,
        width: u32,
        height: u32,
        w1: u32,
        h1: u32,
    },
    #[error("view {0} is empty (0 pixels)")]
    EmptyView(usize),
    #[error("capturing the panorama failed")]
    Capture(#[source] BoxError),
    #[error("the robot could not carry out {action:?}")]
    Motion {
        action: RobotAction,
        #[source]
        source: BoxError,
    },
    #[error("bad robot configuration")]
    Config(#[source] crate::limits::LimitError),
    #[error("bad robot configuration: the memory queue")]
    Memory(#[from] panonav_memory::MemoryError),
}

/// How the robot agent looks, remembers and moves.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RobotConfig {
    pub target: String,
    pub views: ViewSet,
    pub memory_capacity: usize,
    pub memory_policy: MemoryPolicy,
    /// The dot grid drawn on the views for the parser.
    pub grid: DotGrid,
    /// One turn, degrees.
    pub turn_deg: f32,
    /// One forward step, metres.
    pub step_m: f32,
    /// The cameras' height, pitch and field of view: what projects a goal pixel onto the
    /// floor. The default is the simulator's (HM3D ObjectNav) camera.
    pub camera: CameraModel,
    /// The controller's budgets and stop distance.
    pub controller: ControllerConfig,
}

impl RobotConfig {
    /// Checks the ranges of `limits` (the same ones, and messages, as the CLI's and the
    /// wheel's): the turn, the step, the camera's height, pitch and field of view, the memory.
    pub fn validate(&self) -> Result<(), crate::limits::LimitError> {
        use crate::limits::{self, named};
        let c = &self.camera;
        for (name, v, limit) in [
            ("turn_deg", self.turn_deg, limits::ROBOT_TURN_DEG),
            ("step_m", self.step_m, limits::ROBOT_STEP_M),
            ("camera.height_m", c.height_m, limits::CAMERA_HEIGHT_M),
            ("camera.pitch_deg", c.pitch_deg, limits::CAMERA_PITCH_DEG),
            ("camera.hfov_deg", c.hfov_deg, limits::HFOV_DEG),
        ] {
            named(name, v, limit.check(v))?;
        }
        let n = self.memory_capacity as u64;
        named("memory_capacity", n, limits::MEMORY.check(n))?;
        Ok(())
    }
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            target: crate::defaults::TARGET.into(),
            views: ViewSet::Six,
            memory_capacity: crate::defaults::MEMORY,
            memory_policy: crate::defaults::MEMORY_POLICY,
            grid: DotGrid::default(),
            turn_deg: 30.0,
            step_m: 0.25,
            camera: CameraModel::of(&panonav_sim::Embodiment::default()),
            controller: ControllerConfig::default(),
        }
    }
}

/// One decision and the goal it gave the controller.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RobotDecision {
    pub direction: u8,
    pub angle_deg_clockwise: f32,
    pub found: bool,
    pub reason: String,
    /// The floor goal: its kind (approach, target, walkable, ahead), pixel and position.
    pub goal: GoalPlan,
    /// What the controller told this decision of the last motion (a dead end, no progress).
    pub feedback: Option<DecisionFeedback>,
    /// Set when the decision is the safe fallback (unusable answers, failed parse).
    pub fallback: Option<String>,
    /// Why the parse failed, or which of its calls failed when it is partial (the decision was
    /// then made from the available views, or is the fallback).
    pub parse_error: Option<String>,
    pub parsed: Option<ParsedPanorama>,
    /// Every model call of the step (parse, decision), with prompts and raw answers.
    pub calls: Vec<CallRecord>,
}

/// What the robot does next (see [`RobotAgent::next_command`]).
#[derive(Debug, Clone, PartialEq)]
pub enum RobotCommand {
    /// Carry out the motion and report it with [`RobotAgent::moved`].
    Move(RobotAction),
    /// Capture the forward view and give it to [`RobotAgent::look`].
    LookAhead,
    /// The target is reached: carry out Stop.
    Stop,
    /// The decision's motion is over: capture a panorama for [`RobotAgent::step`].
    Decide(MoveReport),
}

/// What [`RobotAgent::run`] did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RobotRun {
    pub decisions: Vec<RobotDecision>,
    /// What each decision's motion did.
    pub reports: Vec<MoveReport>,
    /// Every motion sent to the executor, with whether it was blocked.
    pub executed: Vec<(RobotAction, bool)>,
    /// Forward views parsed while approaching.
    pub looks: usize,
    /// The agent called Stop (target reached) rather than running out of decisions.
    pub stopped: bool,
}

/// The PanoNav agent for a robot: parser, decider, the memory of past panoramas and the
/// controller.
pub struct RobotAgent {
    parser: Box<dyn SceneParser>,
    decider: Box<dyn Decider>,
    config: RobotConfig,
    memory: MemoryQueue<GlobalSummary>,
    controller: Controller,
    feedback: Option<MotionFeedback>,
    /// The size of the last panorama's views (the forward view must match it).
    view_size: (u32, u32),
}

impl RobotAgent {
    pub fn new(
        parser: Box<dyn SceneParser>,
        decider: Box<dyn Decider>,
        config: RobotConfig,
    ) -> Result<Self, RobotError> {
        config.validate().map_err(RobotError::Config)?;
        let memory = MemoryQueue::new(config.memory_capacity)?;
        let controller = Controller::new(
            config.controller.clone(),
            config.camera,
            config.grid,
            config.turn_deg,
            config.step_m,
        );
        Ok(Self {
            parser,
            decider,
            config,
            memory,
            controller,
            feedback: None,
            view_size: (0, 0),
        })
    }

    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// The remembered panorama summaries, oldest first.
    pub fn memory(&self) -> &MemoryQueue<GlobalSummary> {
        &self.memory
    }

    /// Forgets the past panoramas and the odometry (a new search).
    pub fn reset(&mut self) {
        self.memory.clear();
        self.feedback = None;
        self.controller = Controller::new(
            self.config.controller.clone(),
            self.config.camera,
            self.config.grid,
            self.config.turn_deg,
            self.config.step_m,
        );
    }

    /// (direction, clockwise angle) of each expected view, in input order.
    fn directions(&self) -> Vec<(u8, f32)> {
        self.config
            .views
            .directions()
            .into_iter()
            .map(|d| (d.index(), d.angle_deg_clockwise()))
            .collect()
    }

    fn input(&self, views: Vec<RgbImage>, dirs: &[(u8, f32)]) -> PanoramaInput {
        let grid = self.config.grid;
        PanoramaInput {
            views: views
                .into_iter()
                .zip(dirs)
                .map(|(rgb, &(direction, angle_deg))| {
                    let dots = Arc::new(draw_dot_matrix(&rgb, grid));
                    ViewInput {
                        direction,
                        angle_deg,
                        rgb: Arc::new(rgb),
                        dots,
                        ground_truth: None,
                    }
                })
                .collect(),
            target: self.config.target.clone(),
        }
    }

    /// One decision from the views of one panorama (see [`PanoramaSource`] for their order);
    /// the controller then has its goal: drive it with [`next_command`](Self::next_command).
    pub fn step(&mut self, views: Vec<RgbImage>) -> Result<RobotDecision, RobotError> {
        let dirs = self.directions();
        if views.len() != dirs.len() {
            return Err(RobotError::ViewCount {
                expected: dirs.len(),
                got: views.len(),
            });
        }
        let (w1, h1) = views[0].dimensions();
        for (i, v) in views.iter().enumerate() {
            if v.width() == 0 || v.height() == 0 {
                return Err(RobotError::EmptyView(i + 1));
            }
            if v.dimensions() != (w1, h1) {
                return Err(RobotError::ViewSize {
                    index: i + 1,
                    width: v.width(),
                    height: v.height(),
                    w1,
                    h1,
                });
            }
        }
        self.view_size = (w1, h1);
        let input = self.input(views, &dirs);
        let mut calls = Vec::new();
        let (parsed, parse_error) = match self.parser.parse(&input) {
            Ok(p) => {
                calls.extend(p.calls.iter().cloned());
                // a partial parse: the failed calls that left a part out
                let error = p.is_partial().then(|| {
                    p.failures
                        .iter()
                        .filter(|f| !f.retried)
                        .map(|f| format!("{}: {}", f.purpose, f.error))
                        .collect::<Vec<_>>()
                        .join("; ")
                });
                (Some(p), error)
            }
            Err(e) => {
                calls.extend(e.calls().iter().cloned());
                (None, Some(panonav_sim::format_chain(&e)))
            }
        };
        let pose = self.controller.pose();
        let feedback = self
            .feedback
            .take()
            .map(|f| DecisionFeedback::from_motion(f, &pose, &dirs));
        let outcome = self.decider.decide(&DecisionInput {
            target: &self.config.target,
            input: &input,
            parsed: parsed.as_ref(),
            memory: &self.memory,
            policy: self.config.memory_policy,
            feedback: feedback.as_ref(),
            floor: self.controller.floors.context(),
        });
        calls.extend(outcome.calls.iter().cloned());
        if let Some(g) = parsed.as_ref().and_then(|p| p.global.as_ref()) {
            self.memory.push(g.clone());
        }
        let d = outcome.decision;
        let angle = dirs
            .iter()
            .find(|(dir, _)| *dir == d.direction)
            .map(|(_, a)| *a)
            .unwrap_or(0.0);
        let local = parsed
            .as_ref()
            .and_then(|p| p.locals.iter().find(|l| l.direction == d.direction));
        let goal = self
            .controller
            .begin(&d, local, &self.config.target, angle, (w1, h1));
        Ok(RobotDecision {
            direction: d.direction,
            angle_deg_clockwise: angle,
            found: d.found,
            reason: d.reason,
            goal,
            feedback,
            fallback: outcome.fallback,
            parse_error,
            parsed,
            calls,
        })
    }

    /// The controller's next command for the current decision.
    pub fn next_command(&mut self) -> RobotCommand {
        let (turn, step) = (self.config.turn_deg, self.config.step_m);
        match self.controller.next_command() {
            Command::Move(m) => RobotCommand::Move(m.robot_action(turn, step)),
            Command::Look => RobotCommand::LookAhead,
            Command::Stop => RobotCommand::Stop,
            Command::Decide(report) => {
                self.feedback = self.controller.feedback();
                if let Some(f) = &self.feedback {
                    note_on_memory(&mut self.memory, f);
                }
                RobotCommand::Decide(report)
            }
        }
    }

    /// Reports a [`RobotCommand::Move`]: `blocked` is the bump signal.
    pub fn moved(&mut self, action: &RobotAction, blocked: bool) {
        self.controller.moved(Motion::from(action), blocked);
    }

    /// Answers a [`RobotCommand::LookAhead`]: parses the forward view and gives the controller
    /// the objects of the target's category seen there. Returns them and the parse's calls.
    pub fn look(&mut self, view: RgbImage) -> Result<(Vec<Sighting>, Vec<CallRecord>), RobotError> {
        if view.width() == 0 || view.height() == 0 {
            return Err(RobotError::EmptyView(1));
        }
        let size = view.dimensions();
        let input = self.input(vec![view], &[(1, 0.0)]);
        let (local, calls) = match self.parser.parse_view(&input) {
            Ok(p) => (p.locals.into_iter().next(), p.calls),
            Err(e) => (None, e.calls().to_vec()),
        };
        let seen = local.map_or_else(Vec::new, |l| {
            sightings(
                &l,
                &self.config.target,
                0.0,
                size,
                &self.config.camera,
                self.config.grid,
            )
        });
        self.controller.looked(&seen);
        Ok((seen, calls))
    }

    /// Captures, decides and moves up to `max_decisions` times, until Stop.
    pub fn run(
        &mut self,
        source: &mut dyn PanoramaSource,
        executor: &mut dyn MotionExecutor,
        max_decisions: usize,
    ) -> Result<RobotRun, RobotError> {
        let mut run = RobotRun {
            decisions: Vec::new(),
            reports: Vec::new(),
            executed: Vec::new(),
            looks: 0,
            stopped: false,
        };
        'decisions: for _ in 0..max_decisions {
            let views = source.capture().map_err(RobotError::Capture)?;
            let decision = self.step(views)?;
            run.decisions.push(decision);
            loop {
                match self.next_command() {
                    RobotCommand::Move(a) => {
                        let blocked = executor
                            .execute(&a)
                            .map_err(|source| RobotError::Motion { action: a, source })?;
                        run.executed.push((a, blocked));
                        self.moved(&a, blocked);
                    }
                    RobotCommand::LookAhead => {
                        let view = match source.capture_ahead().map_err(RobotError::Capture)? {
                            Some(v) => v,
                            None => {
                                let ahead = self
                                    .directions()
                                    .iter()
                                    .position(|&(_, a)| a == 0.0)
                                    .unwrap_or(0);
                                let mut all = source.capture().map_err(RobotError::Capture)?;
                                if ahead >= all.len() {
                                    return Err(RobotError::ViewCount {
                                        expected: self.directions().len(),
                                        got: all.len(),
                                    });
                                }
                                all.swap_remove(ahead)
                            }
                        };
                        self.look(view)?;
                        run.looks += 1;
                    }
                    RobotCommand::Stop => {
                        let a = RobotAction::Stop;
                        executor
                            .execute(&a)
                            .map_err(|source| RobotError::Motion { action: a, source })?;
                        run.executed.push((a, false));
                        run.stopped = true;
                        break 'decisions;
                    }
                    RobotCommand::Decide(report) => {
                        run.reports.push(report);
                        break;
                    }
                }
            }
        }
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{GoalKind, MoveEnd};
    use crate::episode::{DecisionMode, HeuristicPlanner, LlmDecider};
    use panonav_panorama::prompts::PromptSet;
    use panonav_panorama::Dot;
    use panonav_panorama::{ChatModel, ChatRequest, ChatResponse, MllmParser, ModelError};
    use std::sync::Mutex;

    type Answer = dyn Fn(&ChatRequest, usize) -> Result<String, ModelError> + Send + Sync;

    /// A chat model answering by request purpose; `usize` counts the decision calls so far.
    struct Fake {
        answer: Box<Answer>,
        log: Mutex<Vec<(String, usize)>>,
        decisions: Mutex<usize>,
    }

    impl Fake {
        fn new(
            answer: impl Fn(&ChatRequest, usize) -> Result<String, ModelError> + Send + Sync + 'static,
        ) -> Arc<Self> {
            Arc::new(Self {
                answer: Box::new(answer),
                log: Mutex::new(Vec::new()),
                decisions: Mutex::new(0),
            })
        }
        fn purposes(&self) -> Vec<String> {
            let mut p: Vec<String> = self
                .log
                .lock()
                .unwrap()
                .iter()
                .map(|x| x.0.clone())
                .collect();
            p.sort();
            p
        }
    }

    impl ChatModel for Fake {
        fn name(&self) -> String {
            "fake".into()
        }
        fn chat(&self, r: &ChatRequest) -> Result<ChatResponse, ModelError> {
            let images = r.messages.iter().map(|m| m.images().count()).sum();
            self.log.lock().unwrap().push((r.purpose.clone(), images));
            let n = {
                let mut d = self.decisions.lock().unwrap();
                if r.purpose == "decision" {
                    *d += 1;
                }
                *d
            };
            Ok(ChatResponse {
                text: (self.answer)(r, n)?,
                prompt_tokens: Some(1),
                completion_tokens: Some(1),
                seconds: 0.0,
            })
        }
    }

    fn local(objects: &str, walkable: &str) -> String {
        format!(
            r#"```json
{{"objects": [{objects}], "relations": [], "room_type": "living room",
  "target_likelihood": 0.4, "information_richness": 0.6, "explorable": true,
  "walkable": {walkable}}}
```"#
        )
    }

    const GLOBAL: &str = r#"{"objects": ["sofa", "tv"], "room_type": "living room", "description": "a living room"}"#;
    const LAMP: &str = r#"{"name": "lamp", "dot": [2, 2], "distance": "far"}"#;
    const SOFA_NEAR: &str = r#"{"name": "sofa", "dot": [4, 4], "distance": "near"}"#;

    /// Every view shows `objects(n)` (n: decision calls so far) and no walkable dot; decisions
    /// come from `decide(n)`.
    fn scene_model(
        objects: impl Fn(usize) -> &'static str + Send + Sync + 'static,
        decide: impl Fn(usize) -> String + Send + Sync + 'static,
    ) -> Arc<Fake> {
        Fake::new(move |r, n| {
            Ok(match r.purpose.as_str() {
                "global" => GLOBAL.into(),
                "decision" => decide(n),
                _ => local(objects(n), "null"),
            })
        })
    }

    fn agent(m: Arc<Fake>, config: RobotConfig) -> RobotAgent {
        let parser = MllmParser::new(m.clone());
        let decider = LlmDecider {
            model: m,
            prompts: PromptSet::builtin(),
            mode: DecisionMode::Decoupled,
            grid: DotGrid::default(),
            retries: 0,
        };
        RobotAgent::new(Box::new(parser), Box::new(decider), config).unwrap()
    }

    fn views(n: usize) -> Vec<RgbImage> {
        (0..n)
            .map(|i| RgbImage::from_pixel(64, 48, image::Rgb([40 * i as u8, 100, 150])))
            .collect()
    }

    /// Drives the agent's commands for one decision with nothing ever blocked and no looks;
    /// the motions and how it ended.
    fn drive_open(a: &mut RobotAgent) -> (Vec<RobotAction>, RobotCommand) {
        let mut out = Vec::new();
        loop {
            match a.next_command() {
                RobotCommand::Move(m) => {
                    a.moved(&m, false);
                    out.push(m);
                }
                other => return (out, other),
            }
        }
    }

    #[test]
    fn a_decision_without_a_floor_goal_turns_to_its_direction_then_walks() {
        let m = scene_model(
            |_| LAMP,
            |_| r#"{"direction": 3, "found": false, "reason": "the hallway"}"#.into(),
        );
        let mut a = agent(m.clone(), RobotConfig::default());
        let d = a.step(views(6)).unwrap();
        assert_eq!((d.direction, d.angle_deg_clockwise), (3, 120.0));
        assert!(!d.found && d.fallback.is_none() && d.parse_error.is_none());
        assert_eq!(d.goal.kind, GoalKind::Ahead);
        let (moves, end) = drive_open(&mut a);
        let mut want = vec![RobotAction::TurnRight(30.0); 4];
        want.extend([RobotAction::MoveAhead(0.25); 6]);
        assert_eq!(moves, want);
        assert!(
            matches!(&end, RobotCommand::Decide(r) if r.end == MoveEnd::Arrived),
            "{end:?}"
        );
        assert_eq!(d.reason, "the hallway");
        // six local parses with two images each, a summary of six, a text-only decision
        let log = m.log.lock().unwrap().clone();
        assert_eq!(log.len(), 8);
        for (p, images) in &log {
            let want = match p.as_str() {
                "global" => 6,
                "decision" => 0,
                _ => 2,
            };
            assert_eq!(*images, want, "{p}");
        }
        assert_eq!(d.calls.len(), 8);
        assert_eq!(a.memory().len(), 1);
    }

    #[test]
    fn the_walkable_dot_is_the_goal_projected_onto_the_floor() {
        let m = Fake::new(|r, _| {
            Ok(match r.purpose.as_str() {
                "global" => GLOBAL.into(),
                "decision" => r#"{"direction": 1, "found": false, "reason": "open floor"}"#.into(),
                _ => local(LAMP, "[5, 4]"),
            })
        });
        let mut a = agent(m, RobotConfig::default());
        let d = a.step(views(6)).unwrap();
        assert_eq!(d.goal.kind, GoalKind::Walkable);
        assert_eq!(d.goal.dot, Some(Dot { row: 5, col: 4 }));
        // dot (5, 4) of a 64 x 48 view: x = 4 * 64 / 7, y = 5 * 48 / 7
        let cam = RobotConfig::default().camera;
        let seen = cam
            .floor_offset((64, 48), 0.0, [4.0 * 64.0 / 7.0, 5.0 * 48.0 / 7.0])
            .unwrap();
        assert!(seen[1] > 2.0 && seen[1] < 5.0, "{seen:?}");
        // brought in to the farthest exploration goal along its bearing
        let max = RobotConfig::default().controller.max_goal_m;
        let k = (max / seen[0].hypot(seen[1])).min(1.0);
        let want = [seen[0] * k, seen[1] * k];
        assert!(
            (d.goal.offset[0] - want[0]).abs() < 1e-4 && (d.goal.offset[1] - want[1]).abs() < 1e-4,
            "{:?} vs {want:?}",
            d.goal.offset
        );
        let (moves, _) = drive_open(&mut a);
        let forwards = moves
            .iter()
            .filter(|m| matches!(m, RobotAction::MoveAhead(_)))
            .count();
        let walked = forwards as f32 * 0.25;
        let dist = want[0].hypot(want[1]);
        assert!(
            (walked - dist).abs() <= 0.5,
            "walked {walked} m to a goal {dist} m away"
        );
    }

    #[derive(Default)]
    struct Recorder {
        done: Vec<RobotAction>,
        /// Indices (over all actions) at which a MoveAhead is blocked.
        block: Vec<usize>,
        /// Every MoveAhead from this index on is blocked.
        block_from: Option<usize>,
    }

    impl MotionExecutor for Recorder {
        fn execute(&mut self, a: &RobotAction) -> Result<bool, BoxError> {
            let i = self.done.len();
            let blocked = matches!(a, RobotAction::MoveAhead(_))
                && (self.block.contains(&i) || self.block_from.is_some_and(|f| i >= f));
            self.done.push(*a);
            Ok(blocked)
        }
    }

    struct Cameras(usize);

    impl PanoramaSource for Cameras {
        fn capture(&mut self) -> Result<Vec<RgbImage>, BoxError> {
            self.0 += 1;
            Ok(views(6))
        }
    }

    #[test]
    fn a_found_target_is_approached_with_looks_and_stopped_at_when_blocked_near_it() {
        let m = scene_model(
            |_| SOFA_NEAR,
            |_| r#"{"direction": 1, "found": true, "reason": "the sofa is right there"}"#.into(),
        );
        let mut a = agent(m, RobotConfig::default());
        let mut rec = Recorder {
            block_from: Some(2),
            ..Default::default()
        };
        let run = a.run(&mut Cameras(0), &mut rec, 1).unwrap();
        assert!(run.stopped);
        assert_eq!(run.decisions[0].goal.kind, GoalKind::Approach);
        use RobotAction::*;
        assert_eq!(
            rec.done,
            [MoveAhead(0.25), MoveAhead(0.25), MoveAhead(0.25), Stop]
        );
        assert_eq!(
            run.looks, 3,
            "a look before the walk and after each step that moved"
        );
    }

    #[test]
    fn no_stop_without_the_target_in_view() {
        // "found", but the forward view never shows the sofa: the approach gives up
        let m = Fake::new(|r, n| {
            Ok(match r.purpose.as_str() {
                "global" => GLOBAL.into(),
                "decision" => r#"{"direction": 1, "found": true, "reason": "sofa?"}"#.into(),
                // the panorama (before the decision) shows it, the looks do not
                _ if n == 0 => local(SOFA_NEAR, "null"),
                _ => local(LAMP, "null"),
            })
        });
        let mut a = agent(m, RobotConfig::default());
        let mut rec = Recorder {
            block_from: Some(0),
            ..Default::default()
        };
        let run = a.run(&mut Cameras(0), &mut rec, 1).unwrap();
        assert!(!run.stopped);
        assert!(!rec.done.contains(&RobotAction::Stop), "{:?}", rec.done);
        assert_eq!(run.reports[0].end, MoveEnd::Lost);
    }

    #[test]
    fn run_explores_until_the_target_is_found_then_stops_by_it() {
        // explore ahead twice (nothing there), then the sofa near, in every view
        let m = scene_model(
            |n| if n < 2 { LAMP } else { SOFA_NEAR },
            |n| {
                if n < 3 {
                    r#"{"direction": 1, "found": false, "reason": "onwards"}"#.into()
                } else {
                    r#"{"direction": 2, "found": true, "reason": "sofa"}"#.into()
                }
            },
        );
        let mut a = agent(m, RobotConfig::default());
        // the two walks of six steps and the approach's first step move; then blocked
        let (mut cams, mut rec) = (
            Cameras(0),
            Recorder {
                block_from: Some(12 + 2 + 1),
                ..Default::default()
            },
        );
        let run = a.run(&mut cams, &mut rec, 10).unwrap();
        assert!(run.stopped);
        assert_eq!(run.decisions.len(), 3);
        use RobotAction::*;
        let mut want = vec![MoveAhead(0.25); 12];
        want.extend([
            TurnRight(30.0),
            TurnRight(30.0),
            MoveAhead(0.25),
            MoveAhead(0.25),
            Stop,
        ]);
        assert_eq!(rec.done, want);
        assert_eq!(a.memory().len(), 3);
        assert_eq!(
            cams.0,
            3 + run.looks,
            "the forward view comes from the panorama"
        );
    }

    #[test]
    fn a_blocked_step_goes_around_instead_of_giving_up() {
        let m = scene_model(
            |_| LAMP,
            |_| r#"{"direction": 1, "found": false, "reason": "ahead"}"#.into(),
        );
        let mut a = agent(m, RobotConfig::default());
        // blocked at once: the controller turns away and walks on
        let mut rec = Recorder {
            block: vec![0],
            ..Default::default()
        };
        let run = a.run(&mut Cameras(0), &mut rec, 1).unwrap();
        use RobotAction::*;
        assert_eq!(rec.done[0], MoveAhead(0.25));
        assert!(
            matches!(rec.done[1], TurnLeft(_) | TurnRight(_)),
            "{:?}",
            rec.done
        );
        assert_eq!(rec.done[2], MoveAhead(0.25));
        assert_eq!(run.reports[0].bumps, 1);
        assert!(run.reports[0].walked_m >= 1.0, "{:?}", run.reports[0]);
    }

    #[test]
    fn a_failed_parse_still_gives_a_safe_decision() {
        let m = Fake::new(|r, _| {
            if r.purpose == "decision" {
                Ok(r#"{"direction": 2, "found": false, "reason": "x"}"#.into())
            } else {
                Err(ModelError::Unreachable {
                    url: "http://127.0.0.1:9/v1".into(),
                    detail: "connection refused".into(),
                })
            }
        });
        let parser = MllmParser::new(m.clone());
        let mut a = RobotAgent::new(
            Box::new(parser),
            Box::new(HeuristicPlanner::default()),
            RobotConfig::default(),
        )
        .unwrap();
        let d = a.step(views(6)).unwrap();
        assert!(d.parse_error.as_deref().unwrap().contains("cannot reach"));
        assert!(d.fallback.is_some());
        assert!(!d.found);
        assert_eq!(d.direction, 1);
        assert_eq!(d.goal.kind, GoalKind::Ahead);
        assert_eq!(drive_open(&mut a).0, [RobotAction::MoveAhead(0.25); 6]);
        assert_eq!(a.memory().len(), 0, "nothing to remember");
        assert_eq!(m.purposes().iter().filter(|p| *p == "decision").count(), 0);
    }

    #[test]
    fn wrong_views_are_refused_before_any_model_call() {
        let m = scene_model(|_| LAMP, |_| String::new());
        let mut a = agent(m.clone(), RobotConfig::default());
        assert!(matches!(
            a.step(views(5)),
            Err(RobotError::ViewCount {
                expected: 6,
                got: 5
            })
        ));
        let mut v = views(6);
        v[3] = RgbImage::new(32, 32);
        let e = a.step(v).unwrap_err();
        assert!(matches!(e, RobotError::ViewSize { index: 4, .. }), "{e}");
        assert!(m.log.lock().unwrap().is_empty());
    }

    #[test]
    fn three_views_are_left_ahead_right() {
        let m = scene_model(
            |_| LAMP,
            |_| r#"{"direction": 6, "found": false, "reason": "left"}"#.into(),
        );
        let config = RobotConfig {
            views: ViewSet::Three,
            ..Default::default()
        };
        let mut a = agent(m.clone(), config);
        let d = a.step(views(3)).unwrap();
        assert_eq!(d.angle_deg_clockwise, 300.0);
        assert_eq!(&drive_open(&mut a).0[..2], [RobotAction::TurnLeft(30.0); 2]);
        assert_eq!(
            m.purposes(),
            ["decision", "global", "local:1", "local:2", "local:6"]
        );
    }

    struct Broken;
    impl PanoramaSource for Broken {
        fn capture(&mut self) -> Result<Vec<RgbImage>, BoxError> {
            Err("camera 4 disconnected".into())
        }
    }

    #[test]
    fn a_config_out_of_the_limits_ranges_is_refused_naming_the_field_and_range() {
        assert!(RobotConfig::default().validate().is_ok());
        let bad = |f: &dyn Fn(&mut RobotConfig)| {
            let mut c = RobotConfig::default();
            f(&mut c);
            c.validate().unwrap_err().to_string()
        };
        let e = bad(&|c| c.turn_deg = 0.0);
        assert!(
            e.starts_with("turn_deg = 0") && e.contains("above 0 and at most 180"),
            "{e}"
        );
        let e = bad(&|c| c.step_m = f32::NAN);
        assert!(
            e.contains("step_m = NaN") && e.contains("not a finite number"),
            "{e}"
        );
        let e = bad(&|c| c.camera.hfov_deg = 180.0);
        assert!(
            e.contains("camera.hfov_deg") && e.contains("from 1 to 179"),
            "{e}"
        );
        let e = bad(&|c| c.camera.height_m = -1.0);
        assert!(e.contains("camera.height_m"), "{e}");
        let e = bad(&|c| c.camera.pitch_deg = 120.0);
        assert!(
            e.contains("camera.pitch_deg") && e.contains("-90 to 90"),
            "{e}"
        );
        let e = bad(&|c| c.memory_capacity = 0);
        assert!(
            e.contains("memory_capacity = 0") && e.contains("from 1 to 1000"),
            "{e}"
        );
    }

    #[test]
    fn camera_and_motor_errors_surface() {
        let m = scene_model(
            |_| LAMP,
            |_| r#"{"direction": 1, "found": false, "reason": "ahead"}"#.into(),
        );
        let mut a = agent(m, RobotConfig::default());
        let e = a.run(&mut Broken, &mut Recorder::default(), 3).unwrap_err();
        assert!(
            panonav_sim::format_chain(&e).contains("camera 4 disconnected"),
            "{e}"
        );
        struct Stuck;
        impl MotionExecutor for Stuck {
            fn execute(&mut self, _: &RobotAction) -> Result<bool, BoxError> {
                Err("motor driver fault".into())
            }
        }
        let e = a.run(&mut Cameras(0), &mut Stuck, 3).unwrap_err();
        assert!(matches!(
            e,
            RobotError::Motion {
                action: RobotAction::MoveAhead(_),
                ..
            }
        ));
        assert!(panonav_sim::format_chain(&e).contains("motor driver fault"));
    }

    #[test]
    fn bad_configs_are_refused() {
        let m = scene_model(|_| LAMP, |_| String::new());
        let bad = |c: RobotConfig| {
            RobotAgent::new(
                Box::new(MllmParser::new(m.clone())),
                Box::new(HeuristicPlanner::default()),
                c,
            )
            .err()
        };
        assert!(bad(RobotConfig {
            turn_deg: 0.0,
            ..Default::default()
        })
        .is_some());
        assert!(bad(RobotConfig {
            memory_capacity: 0,
            ..Default::default()
        })
        .is_some());
    }
}
