//! The agent on a real robot: the views of one panorama in, a decision and the motions that
//! carry it out back, with no simulator. The robot supplies the images ([`PanoramaSource`]:
//! six cameras, or one camera it turns) and moves ([`MotionExecutor`]); [`RobotAgent`] parses,
//! remembers, decides and plans with the same controller rule as the simulator loop: turn to
//! the chosen direction the shorter way in steps of the turn angle, then walk up to
//! `forward_steps` steps, sidestepping once when the first step is blocked; when the target is
//! found and near, a few approach steps and Stop.
//!
//! Without simulator ground truth the parser must be a model ([`panonav_panorama::MllmParser`]);
//! the decider may be [`crate::episode::LlmDecider`] or the offline
//! [`crate::episode::HeuristicPlanner`].

use crate::episode::controller::{turns_to, Turn};
use crate::episode::Decider;
use image::RgbImage;
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::parser::{CallRecord, PanoramaInput, ParsedPanorama, SceneParser, ViewInput};
use panonav_panorama::{draw_dot_matrix, same_category, Distance, DotGrid, GlobalSummary, ViewSet};
use std::sync::Arc;

/// An error from the robot's own code (camera, motors).
pub type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// One motion of the robot. Angles in degrees, distances in metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum RobotAction {
    TurnLeft(f32),
    TurnRight(f32),
    MoveAhead(f32),
    /// The target is reached: the episode ends.
    Stop,
}

/// Captures the views of one panorama, in direction order: direction 1 along the heading, then
/// clockwise in steps of 360° / n (six views: 0°, 60°, ... 300°; three views: 300°, 0°, 60°).
pub trait PanoramaSource {
    fn capture(&mut self) -> Result<Vec<RgbImage>, BoxError>;
}

/// Carries out one motion; returns whether it was blocked (a MoveAhead that could not move).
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
    #[error("capturing the panorama failed: {0}")]
    Capture(#[source] BoxError),
    #[error("the robot could not carry out {action:?}: {source}")]
    Motion {
        action: RobotAction,
        #[source]
        source: BoxError,
    },
    #[error("bad robot configuration: {0}")]
    Config(String),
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
    /// Forward steps per decision while exploring.
    pub forward_steps: usize,
    /// Forward steps before Stop once the target is found and near.
    pub approach_steps: usize,
}

impl Default for RobotConfig {
    fn default() -> Self {
        Self {
            target: "sofa".into(),
            views: ViewSet::Six,
            memory_capacity: 5,
            memory_policy: MemoryPolicy::WhenFull,
            grid: DotGrid::default(),
            turn_deg: 30.0,
            step_m: 0.25,
            forward_steps: 6,
            approach_steps: 3,
        }
    }
}

/// One decision and its plan.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RobotDecision {
    pub direction: u8,
    pub angle_deg_clockwise: f32,
    pub found: bool,
    /// The parse saw the target near in the chosen direction.
    pub near: bool,
    pub reason: String,
    /// Turns, then forward steps, then Stop when found and near.
    pub actions: Vec<RobotAction>,
    /// Set when the decision is the safe fallback (unusable answers, failed parse).
    pub fallback: Option<String>,
    /// Why the parse failed, or which of its calls failed when it is partial (the decision was
    /// then made from the available views, or is the fallback).
    pub parse_error: Option<String>,
    pub parsed: Option<ParsedPanorama>,
    /// Every model call of the step (parse, decision), with prompts and raw answers.
    pub calls: Vec<CallRecord>,
}

/// What [`RobotAgent::run`] did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct RobotRun {
    pub decisions: Vec<RobotDecision>,
    /// Every motion sent to the executor, with whether it was blocked.
    pub executed: Vec<(RobotAction, bool)>,
    /// The agent called Stop (target reached) rather than running out of decisions.
    pub stopped: bool,
}

/// The PanoNav agent for a robot: parser, decider and the memory of past panoramas.
pub struct RobotAgent {
    parser: Box<dyn SceneParser>,
    decider: Box<dyn Decider>,
    config: RobotConfig,
    memory: MemoryQueue<GlobalSummary>,
}

impl RobotAgent {
    pub fn new(
        parser: Box<dyn SceneParser>,
        decider: Box<dyn Decider>,
        config: RobotConfig,
    ) -> Result<Self, RobotError> {
        if config.turn_deg.is_nan() || config.turn_deg <= 0.0 || config.turn_deg > 180.0 {
            return Err(RobotError::Config(format!(
                "turn_deg {} must be in (0, 180]",
                config.turn_deg
            )));
        }
        if config.step_m.is_nan() || config.step_m <= 0.0 {
            return Err(RobotError::Config(format!(
                "step_m {} must be positive",
                config.step_m
            )));
        }
        let memory = MemoryQueue::new(config.memory_capacity)
            .map_err(|e| RobotError::Config(e.to_string()))?;
        Ok(Self {
            parser,
            decider,
            config,
            memory,
        })
    }

    pub fn config(&self) -> &RobotConfig {
        &self.config
    }

    /// The remembered panorama summaries, oldest first.
    pub fn memory(&self) -> &MemoryQueue<GlobalSummary> {
        &self.memory
    }

    /// Forgets the past panoramas (a new search).
    pub fn reset(&mut self) {
        self.memory.clear();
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

    /// One decision from the views of one panorama (see [`PanoramaSource`] for their order).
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
        let grid = self.config.grid;
        let input = PanoramaInput {
            views: views
                .into_iter()
                .zip(&dirs)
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
        };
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
                (None, Some(e.to_string()))
            }
        };
        let outcome = self.decider.decide(
            &self.config.target,
            &input,
            parsed.as_ref(),
            &self.memory,
            self.config.memory_policy,
        );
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
        let near = d.found
            && parsed.as_ref().is_some_and(|p| {
                p.locals
                    .iter()
                    .filter(|l| l.direction == d.direction)
                    .flat_map(|l| &l.objects)
                    .any(|o| {
                        same_category(&o.name, &self.config.target)
                            && o.distance == Some(Distance::Near)
                    })
            });
        let actions = self.plan(angle, d.found && near);
        Ok(RobotDecision {
            direction: d.direction,
            angle_deg_clockwise: angle,
            found: d.found,
            near,
            reason: d.reason,
            actions,
            fallback: outcome.fallback,
            parse_error,
            parsed,
            calls,
        })
    }

    /// The controller rule: turns, then forward steps; approach steps and Stop when `arrive`.
    pub fn plan(&self, angle_deg_clockwise: f32, arrive: bool) -> Vec<RobotAction> {
        let c = &self.config;
        let (turn, k) = turns_to(angle_deg_clockwise, c.turn_deg);
        let mut out = vec![
            match turn {
                Turn::Right => RobotAction::TurnRight(c.turn_deg),
                Turn::Left => RobotAction::TurnLeft(c.turn_deg),
            };
            k
        ];
        let n = if arrive {
            c.approach_steps
        } else {
            c.forward_steps
        };
        out.extend(std::iter::repeat_n(RobotAction::MoveAhead(c.step_m), n));
        if arrive {
            out.push(RobotAction::Stop);
        }
        out
    }

    /// Captures, decides and moves up to `max_decisions` times, until Stop. A blocked first
    /// step sidesteps (one turn right and a step, else two turns left and a step); any blocked
    /// step ends the plan's walking (an arriving plan still stops).
    pub fn run(
        &mut self,
        source: &mut dyn PanoramaSource,
        executor: &mut dyn MotionExecutor,
        max_decisions: usize,
    ) -> Result<RobotRun, RobotError> {
        let mut run = RobotRun {
            decisions: Vec::new(),
            executed: Vec::new(),
            stopped: false,
        };
        let turn = self.config.turn_deg;
        let step = self.config.step_m;
        for _ in 0..max_decisions {
            let views = source.capture().map_err(RobotError::Capture)?;
            let decision = self.step(views)?;
            let mut exec = |a: RobotAction, run: &mut RobotRun| -> Result<bool, RobotError> {
                let blocked = executor
                    .execute(&a)
                    .map_err(|source| RobotError::Motion { action: a, source })?;
                run.executed.push((a, blocked));
                Ok(blocked)
            };
            let mut walked = 0;
            let mut walking = true;
            for &a in &decision.actions {
                match a {
                    RobotAction::MoveAhead(_) if !walking => {}
                    RobotAction::MoveAhead(_) => {
                        if exec(a, &mut run)? {
                            walking = false;
                            if walked == 0 && !decision.near {
                                // blocked at once: 30° right and a step, else 30° left of it
                                exec(RobotAction::TurnRight(turn), &mut run)?;
                                if exec(RobotAction::MoveAhead(step), &mut run)? {
                                    exec(RobotAction::TurnLeft(turn), &mut run)?;
                                    exec(RobotAction::TurnLeft(turn), &mut run)?;
                                    exec(RobotAction::MoveAhead(step), &mut run)?;
                                }
                            }
                        }
                        walked += 1;
                    }
                    RobotAction::Stop => {
                        exec(a, &mut run)?;
                        run.stopped = true;
                    }
                    _ => {
                        exec(a, &mut run)?;
                    }
                }
            }
            run.decisions.push(decision);
            if run.stopped {
                break;
            }
        }
        Ok(run)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{DecisionMode, HeuristicPlanner, LlmDecider};
    use panonav_panorama::prompts::PromptSet;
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

    fn local(objects: &str) -> String {
        format!(
            r#"```json
{{"objects": [{objects}], "relations": [], "room_type": "living room",
  "target_likelihood": 0.4, "information_richness": 0.6, "explorable": true}}
```"#
        )
    }

    const GLOBAL: &str = r#"{"objects": ["sofa", "tv"], "room_type": "living room", "description": "a living room"}"#;

    /// Direction `sofa_at` shows a sofa at `distance`; decisions come from `decide(n)`.
    fn scene_model(
        sofa_at: u8,
        distance: &'static str,
        decide: impl Fn(usize) -> String + Send + Sync + 'static,
    ) -> Arc<Fake> {
        Fake::new(move |r, n| {
            Ok(match r.purpose.as_str() {
                "global" => GLOBAL.into(),
                "decision" => decide(n),
                p if p == format!("local:{sofa_at}") => local(&format!(
                    r#"{{"name": "sofa", "dot": [4, 3], "distance": "{distance}"}}"#
                )),
                _ => local(r#"{"name": "lamp", "dot": [2, 2], "distance": "far"}"#),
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

    #[test]
    fn a_decision_turns_to_its_direction_then_walks() {
        let m = scene_model(1, "far", |_| {
            r#"{"direction": 3, "found": false, "reason": "the hallway"}"#.into()
        });
        let mut a = agent(m.clone(), RobotConfig::default());
        let d = a.step(views(6)).unwrap();
        assert_eq!((d.direction, d.angle_deg_clockwise), (3, 120.0));
        assert!(!d.found && d.fallback.is_none() && d.parse_error.is_none());
        let mut want = vec![RobotAction::TurnRight(30.0); 4];
        want.extend([RobotAction::MoveAhead(0.25); 6]);
        assert_eq!(d.actions, want);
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
    fn found_and_near_approaches_and_stops() {
        let m = scene_model(5, "near", |_| {
            r#"{"direction": 5, "found": true, "reason": "the sofa is right there"}"#.into()
        });
        let mut a = agent(m, RobotConfig::default());
        let d = a.step(views(6)).unwrap();
        assert!(d.found && d.near);
        assert_eq!(d.angle_deg_clockwise, 240.0, "120° to the left");
        assert_eq!(
            d.actions,
            [
                RobotAction::TurnLeft(30.0),
                RobotAction::TurnLeft(30.0),
                RobotAction::TurnLeft(30.0),
                RobotAction::TurnLeft(30.0),
                RobotAction::MoveAhead(0.25),
                RobotAction::MoveAhead(0.25),
                RobotAction::MoveAhead(0.25),
                RobotAction::Stop
            ]
        );
    }

    #[test]
    fn found_but_far_walks_on_without_stopping() {
        let m = scene_model(2, "far", |_| {
            r#"{"direction": 2, "found": true, "reason": "a sofa far away"}"#.into()
        });
        let mut a = agent(m, RobotConfig::default());
        let d = a.step(views(6)).unwrap();
        assert!(d.found && !d.near);
        assert!(!d.actions.contains(&RobotAction::Stop));
        assert_eq!(d.actions.len(), 2 + 6);
    }

    #[derive(Default)]
    struct Recorder {
        done: Vec<RobotAction>,
        /// Indices (over all actions) at which a MoveAhead is blocked.
        block: Vec<usize>,
    }

    impl MotionExecutor for Recorder {
        fn execute(&mut self, a: &RobotAction) -> Result<bool, BoxError> {
            let blocked =
                matches!(a, RobotAction::MoveAhead(_)) && self.block.contains(&self.done.len());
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
    fn run_executes_each_plan_until_stop() {
        // explore ahead twice, then the sofa in direction 2 is found near
        let m = scene_model(2, "near", |n| {
            if n < 3 {
                r#"{"direction": 1, "found": false, "reason": "onwards"}"#.into()
            } else {
                r#"{"direction": 2, "found": true, "reason": "sofa"}"#.into()
            }
        });
        let mut a = agent(m, RobotConfig::default());
        let (mut cams, mut rec) = (Cameras(0), Recorder::default());
        let run = a.run(&mut cams, &mut rec, 10).unwrap();
        assert!(run.stopped);
        assert_eq!(run.decisions.len(), 3);
        assert_eq!(cams.0, 3);
        let planned: Vec<RobotAction> = run
            .decisions
            .iter()
            .flat_map(|d| d.actions.iter().copied())
            .collect();
        assert_eq!(rec.done, planned, "nothing blocked: the plans, in order");
        assert_eq!(rec.done.last(), Some(&RobotAction::Stop));
        assert_eq!(a.memory().len(), 3);
        assert!(run.executed.iter().all(|(_, blocked)| !blocked));
    }

    #[test]
    fn a_blocked_first_step_sidesteps_and_a_later_block_ends_the_walk() {
        let m = scene_model(1, "far", |_| {
            r#"{"direction": 1, "found": false, "reason": "ahead"}"#.into()
        });
        let mut a = agent(m, RobotConfig::default());
        // decision 1: the first step is blocked, and so is the step after turning right
        let mut rec = Recorder {
            block: vec![0, 2],
            ..Default::default()
        };
        a.run(&mut Cameras(0), &mut rec, 1).unwrap();
        use RobotAction::*;
        assert_eq!(
            rec.done,
            [
                MoveAhead(0.25),
                TurnRight(30.0),
                MoveAhead(0.25),
                TurnLeft(30.0),
                TurnLeft(30.0),
                MoveAhead(0.25)
            ]
        );
        // a block on the third step: two steps, then the plan's walking ends
        let mut rec = Recorder {
            block: vec![2],
            ..Default::default()
        };
        let run = a.run(&mut Cameras(0), &mut rec, 1).unwrap();
        assert_eq!(rec.done, [MoveAhead(0.25); 3]);
        assert_eq!(run.executed[2], (MoveAhead(0.25), true));
        assert!(!run.stopped);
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
        assert_eq!(d.actions, [RobotAction::MoveAhead(0.25); 6]);
        assert_eq!(a.memory().len(), 0, "nothing to remember");
        assert_eq!(m.purposes().iter().filter(|p| *p == "decision").count(), 0);
    }

    #[test]
    fn wrong_views_are_refused_before_any_model_call() {
        let m = scene_model(1, "far", |_| String::new());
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
        let m = scene_model(6, "far", |_| {
            r#"{"direction": 6, "found": false, "reason": "left"}"#.into()
        });
        let config = RobotConfig {
            views: ViewSet::Three,
            ..Default::default()
        };
        let mut a = agent(m.clone(), config);
        let d = a.step(views(3)).unwrap();
        assert_eq!(d.angle_deg_clockwise, 300.0);
        assert_eq!(&d.actions[..2], [RobotAction::TurnLeft(30.0); 2]);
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
    fn camera_and_motor_errors_surface() {
        let m = scene_model(1, "far", |_| {
            r#"{"direction": 1, "found": false, "reason": "ahead"}"#.into()
        });
        let mut a = agent(m, RobotConfig::default());
        let e = a.run(&mut Broken, &mut Recorder::default(), 3).unwrap_err();
        assert!(e.to_string().contains("camera 4 disconnected"), "{e}");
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
        assert!(e.to_string().contains("motor driver fault"));
    }

    #[test]
    fn bad_configs_are_refused() {
        let m = scene_model(1, "far", |_| String::new());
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
