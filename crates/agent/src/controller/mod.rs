//! The motion controller, in PixNav's role: after each decision, a goal pixel in the chosen
//! view (the target's, when found; else the walkable dot farthest on free floor), projected
//! onto the floor with the camera model (no depth), then closed-loop walking to it with dead
//! reckoning and the bump signal, going around obstacles, re-parsing the forward view while
//! approaching a found target, and stopping only with the target in view.
//!
//! One controller for every caller: the simulator loop ([`crate::episode::run_episode`]), the
//! evaluation, the wheel and [`crate::robot::RobotAgent`] drive the same [`Controller`] through
//! its commands ([`Command`]): carry out a motion and report the bump, look ahead and report
//! the forward view's parse, stop, or take the next decision with a [`MoveReport`] (which also
//! says when the walk was blocked or made no progress, for the next decision and the memory).
//!
//! Stages of one decision's motion: [`plan`] (decision → floor goal), [`walker`] (go to a floor
//! point around obstacles), [`approach`] (walk to a found target with looks), [`progress`]
//! (deadlock detection); [`motion`] the vocabulary of motions; [`odometry`] and [`camera`] are the geometry; [`turns`] the discrete
//! turns of panorama capture; [`floors`] which floor the agent is on.

pub mod approach;
pub mod camera;
pub mod floors;
pub mod motion;
pub mod odometry;
pub mod plan;
pub mod progress;
pub mod turns;
pub mod walker;

pub use approach::{Approach, ApproachEnd, ApproachStep, Sighting};
pub use camera::CameraModel;
pub use floors::{FloorContext, FloorTracker};
pub use motion::{Motion, RobotAction};
pub use odometry::{Odometry, Pose2};
pub use plan::{sightings, GoalKind, GoalPlan};
pub use progress::{MotionFeedback, MoveEnd, MoveReport, ProgressMonitor};
pub use turns::{capture_turns, turns_to, Turn};
pub use walker::{WalkEnd, Walker};

use panonav_panorama::{Decision, DotGrid, LocalDescription};

/// The controller's budgets and distances. Defaults: [`ControllerConfig::default`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControllerConfig {
    /// Motions (turns, steps, bumps) per exploration goal before the decision is given back.
    pub goal_steps: usize,
    /// Motions of an approach to a found target.
    pub approach_steps: usize,
    /// Forward steps towards a view that shows no free floor (no walkable dot).
    pub forward_steps: usize,
    /// Stop this near the target's floor point (m).
    pub stop_distance_m: f32,
    /// Blocked while approaching with the target called near, stop when its floor point is
    /// also estimated this near (m).
    pub bump_stop_distance_m: f32,
    /// Exploration goals farther than this (m) are brought in to it along their bearing: the
    /// next panorama is better informed than a walk on into the unknown.
    pub max_goal_m: f32,
    /// An exploration walk that bumps after this many steps that moved gives the decision
    /// back instead of going round (a new panorama from there is cheaper than following an
    /// obstacle); approaches and walks to a seen target go round.
    pub explore_bump_steps: usize,
    /// An exploration goal is reached this near (m); just over half a step, so that walking
    /// straight at it always comes this near.
    pub arrive_m: f32,
    /// A walk to a target seen far away ends this near its floor point (m): the next
    /// panorama then sees it near and the approach takes over.
    pub target_reach_m: f32,
}

use crate::defaults;

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            goal_steps: defaults::GOAL_STEPS,
            approach_steps: defaults::APPROACH_STEPS,
            forward_steps: defaults::FORWARD_STEPS,
            stop_distance_m: defaults::STOP_DISTANCE,
            bump_stop_distance_m: 1.5,
            max_goal_m: defaults::MAX_GOAL,
            explore_bump_steps: 4,
            arrive_m: 0.13,
            target_reach_m: 1.5,
        }
    }
}

/// What the caller does next.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// Carry out the motion and report it with [`Controller::moved`].
    Move(Motion),
    /// Parse the forward view and report it with [`Controller::looked`].
    Look,
    /// The target is reached: carry out Stop; the episode ends.
    Stop,
    /// This decision's motion is over: capture the next panorama and decide.
    Decide(MoveReport),
}

enum Active {
    Walk(Walker, GoalPlan),
    Approach(Approach, GoalPlan),
}

/// The controller of one agent: odometry over the whole episode, one decision's motion at a
/// time.
pub struct Controller {
    pub config: ControllerConfig,
    pub camera: CameraModel,
    pub grid: DotGrid,
    pub odometry: Odometry,
    pub monitor: ProgressMonitor,
    /// The floor the agent is on, from the heights [`Controller::observe_height`] is given.
    pub floors: FloorTracker,
    active: Option<Active>,
    start_pose: Pose2,
    start_walked: f32,
}

impl Controller {
    pub fn new(
        config: ControllerConfig,
        camera: CameraModel,
        grid: DotGrid,
        turn_deg: f32,
        step_m: f32,
    ) -> Self {
        Self {
            config,
            camera,
            grid,
            odometry: Odometry::new(turn_deg, step_m),
            monitor: ProgressMonitor::default(),
            floors: FloorTracker::default(),
            active: None,
            start_pose: Pose2::default(),
            start_walked: 0.0,
        }
    }

    pub fn pose(&self) -> Pose2 {
        self.odometry.pose
    }

    /// Starts the motion of `decision`. `local` is the parse of the chosen view (if any),
    /// `view_angle_cw_deg` its angle and `size` its image size. Returns the plan (for logs).
    pub fn begin(
        &mut self,
        decision: &Decision,
        local: Option<&LocalDescription>,
        target: &str,
        view_angle_cw_deg: f32,
        size: (u32, u32),
    ) -> GoalPlan {
        let plan = plan::plan(
            decision,
            local,
            target,
            view_angle_cw_deg,
            size,
            &self.camera,
            self.grid,
            &self.config,
            self.odometry.step_m,
            &self.odometry.pose,
        );
        self.start(plan.clone());
        plan
    }

    /// The agent's height (m, up positive) after a motion: follows the floor
    /// ([`FloorTracker`]). The episode loop gives the simulator's; `RobotAgent` gives none yet,
    /// so a robot's floor stays 0.
    pub fn observe_height(&mut self, y: f32) {
        self.floors.observe_height(y);
    }

    /// Starts a walk to the floor point seen at `pixel` of a view turned `view_angle_cw_deg`
    /// (PixNav's pixel goal): the same closed loop as every walk, going round obstacles until
    /// it arrives, without the exploration goals' distance cap. `None` when the pixel is at or
    /// above the horizon (it shows no floor).
    pub fn goto_pixel(
        &mut self,
        pixel: [f32; 2],
        view_angle_cw_deg: f32,
        size: (u32, u32),
    ) -> Option<GoalPlan> {
        let offset = self.camera.floor_offset(size, view_angle_cw_deg, pixel)?;
        let plan = GoalPlan {
            kind: GoalKind::Pixel,
            direction: 0,
            offset,
            goal: self.odometry.pose.to_odometry(offset),
            pixel: Some(pixel),
            dot: None,
        };
        self.start(plan.clone());
        Some(plan)
    }

    /// Begins the motion of `plan`: an approach for a found target, else a walk (to within
    /// `target_reach_m` of a target seen far away; an exploration walk gives the goal back at
    /// a bump after `explore_bump_steps`; a caller's pixel goal goes round like a target walk).
    fn start(&mut self, plan: GoalPlan) {
        let turn = self.odometry.turn_deg;
        self.start_pose = self.odometry.pose;
        self.start_walked = self.odometry.walked_m;
        let c = &self.config;
        self.active = Some(match plan.kind {
            GoalKind::Approach => Active::Approach(
                Approach::new(
                    plan.goal,
                    c.stop_distance_m,
                    c.bump_stop_distance_m,
                    c.approach_steps,
                    turn,
                ),
                plan,
            ),
            kind => {
                let arrive = if kind == GoalKind::Target {
                    c.target_reach_m
                } else {
                    c.arrive_m
                };
                let mut w = Walker::new(plan.goal, arrive, c.goal_steps, turn);
                if matches!(kind, GoalKind::Walkable | GoalKind::Ahead) {
                    w.end_on_bump_after = Some(c.explore_bump_steps);
                }
                Active::Walk(w, plan)
            }
        });
    }

    /// The next command. Without a decision begun it is [`Command::Decide`] at once.
    pub fn next_command(&mut self) -> Command {
        let pose = self.odometry.pose;
        let step = match &mut self.active {
            None => return Command::Decide(self.report(MoveEnd::NoGoal, 0, 0, None)),
            Some(Active::Walk(w, _)) => match w.next(&pose) {
                Ok(m) => return Command::Move(m),
                Err(end) => MoveEnd::from(end),
            },
            Some(Active::Approach(a, _)) => match a.next(&pose) {
                ApproachStep::Move(m) => return Command::Move(m),
                ApproachStep::Look => return Command::Look,
                ApproachStep::Stop => {
                    self.active = None;
                    return Command::Stop;
                }
                ApproachStep::GiveUp(end) => MoveEnd::from(end),
            },
        };
        let (used, bumps, plan) = match self.active.take() {
            Some(Active::Walk(w, p)) => (w.used, w.bumps, Some(p)),
            Some(Active::Approach(a, p)) => (a.walker.used, a.walker.bumps, Some(p)),
            None => (0, 0, None),
        };
        Command::Decide(self.report(step, used, bumps, plan))
    }

    fn report(
        &mut self,
        end: MoveEnd,
        motions: usize,
        bumps: usize,
        plan: Option<GoalPlan>,
    ) -> MoveReport {
        let pose = self.odometry.pose;
        let report = MoveReport {
            end,
            motions,
            bumps,
            walked_m: self.odometry.walked_m - self.start_walked,
            net_m: pose.distance_to([self.start_pose.x, self.start_pose.y]),
            plan,
            heading_deg: self.start_pose.heading_deg,
        };
        // only a motion that was begun counts for progress
        if report.plan.is_some() {
            self.monitor.record(&report, &pose);
        }
        report
    }

    /// Reports what a [`Command::Move`] did.
    pub fn moved(&mut self, m: Motion, bumped: bool) {
        self.odometry.apply(m, bumped);
        let pose = self.odometry.pose;
        match &mut self.active {
            Some(Active::Walk(w, _)) => w.outcome(m, bumped, &pose),
            Some(Active::Approach(a, _)) => a.outcome(m, bumped, &pose),
            None => {}
        }
    }

    /// Reports what a [`Command::Look`] saw: the objects of the target's category in the
    /// forward view ([`sightings`] of its parse; empty when none).
    pub fn looked(&mut self, seen: &[Sighting]) {
        let pose = self.odometry.pose;
        if let Some(Active::Approach(a, _)) = &mut self.active {
            a.sighted(seen, &pose);
        }
    }

    /// The feedback for the next decision: set when the last motion was blocked or the agent
    /// made no progress over the last decisions.
    pub fn feedback(&self) -> Option<MotionFeedback> {
        self.monitor.feedback(&self.odometry.pose)
    }
}
