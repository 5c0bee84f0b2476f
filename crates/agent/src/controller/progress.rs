//! Deadlock detection: what each decision's motion achieved ([`MoveReport`]), and the
//! [`ProgressMonitor`] that notices a blocked walk or no progress over the last decisions and
//! says so to the next decision ([`MotionFeedback`]): the heading to avoid and a sentence for
//! the decision prompt and the memory.

use super::approach::ApproachEnd;
use super::odometry::{wrap_deg, Pose2};
use super::plan::GoalPlan;
use super::walker::WalkEnd;
use serde::Serialize;
use std::collections::VecDeque;

/// A walk shorter than this (m) made no progress.
pub const NO_PROGRESS_M: f32 = 0.5;
/// Decisions over which the net displacement is checked.
pub const PROGRESS_WINDOW: usize = 3;
/// Less net displacement than this (m) over the window is no progress.
pub const WINDOW_PROGRESS_M: f32 = 1.0;

/// How a decision's motion ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MoveEnd {
    Arrived,
    Blocked,
    /// Bumped after walking some way (exploration does not go round).
    Obstacle,
    OverBudget,
    /// The approach lost the target.
    Lost,
    /// No decision was begun.
    NoGoal,
}

impl From<WalkEnd> for MoveEnd {
    fn from(e: WalkEnd) -> Self {
        match e {
            WalkEnd::Arrived => MoveEnd::Arrived,
            WalkEnd::Blocked => MoveEnd::Blocked,
            WalkEnd::Obstacle => MoveEnd::Obstacle,
            WalkEnd::OverBudget => MoveEnd::OverBudget,
        }
    }
}

impl From<ApproachEnd> for MoveEnd {
    fn from(e: ApproachEnd) -> Self {
        match e {
            ApproachEnd::Lost => MoveEnd::Lost,
            ApproachEnd::Blocked => MoveEnd::Blocked,
            ApproachEnd::OverBudget => MoveEnd::OverBudget,
        }
    }
}

/// What one decision's motion did.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MoveReport {
    pub end: MoveEnd,
    /// Motions carried out (turns, steps, bumps).
    pub motions: usize,
    pub bumps: usize,
    /// Distance walked (dead reckoning).
    pub walked_m: f32,
    /// Distance from where the decision began.
    pub net_m: f32,
    pub plan: Option<GoalPlan>,
    /// The heading at the decision (odometry frame).
    pub heading_deg: f32,
}

impl MoveReport {
    /// The walk was blocked or went nowhere.
    pub fn stuck(&self) -> bool {
        self.end == MoveEnd::Blocked || (self.plan.is_some() && self.walked_m < NO_PROGRESS_M)
    }

    /// The odometry heading from the decision's pose to its goal.
    pub fn goal_heading_deg(&self) -> Option<f32> {
        let p = self.plan.as_ref()?;
        Some(wrap_deg(
            self.heading_deg + p.offset[0].atan2(p.offset[1]).to_degrees(),
        ))
    }
}

/// What the next decision is told.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MotionFeedback {
    /// For the decision prompt and the memory entry.
    pub text: String,
    /// The odometry heading that led nowhere.
    pub avoid_heading_deg: Option<f32>,
}

impl MotionFeedback {
    /// Of `views` (direction, clockwise angle from the heading at `pose`), the one that looks
    /// where the failed walk went (within 30°).
    pub fn avoid_direction(&self, pose: &Pose2, views: &[(u8, f32)]) -> Option<u8> {
        let h = self.avoid_heading_deg?;
        views
            .iter()
            .map(|&(d, a)| (d, wrap_deg(pose.heading_deg + a - h).abs()))
            .filter(|(_, e)| *e <= 30.0)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(d, _)| d)
    }
}

/// The recent decisions' reports and where they ended.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ProgressMonitor {
    recent: VecDeque<(MoveReport, Pose2)>,
    /// Decisions whose walk was stuck, over the episode.
    pub stuck_count: usize,
}

impl ProgressMonitor {
    pub fn record(&mut self, r: &MoveReport, end: &Pose2) {
        if r.stuck() {
            self.stuck_count += 1;
        }
        self.recent.push_back((r.clone(), *end));
        while self.recent.len() > PROGRESS_WINDOW + 1 {
            self.recent.pop_front();
        }
    }

    /// Feedback for the decision taken at `pose`, if the last walk was stuck or the last
    /// [`PROGRESS_WINDOW`] decisions made no progress.
    pub fn feedback(&self, pose: &Pose2) -> Option<MotionFeedback> {
        let (last, _) = self.recent.back()?;
        if last.stuck() {
            return Some(MotionFeedback {
                text: format!(
                    "the last move from here was blocked after {:.1} m ({} bumps): that way is a dead end",
                    last.walked_m, last.bumps
                ),
                avoid_heading_deg: last.goal_heading_deg(),
            });
        }
        if self.recent.len() > PROGRESS_WINDOW {
            let (_, first) = &self.recent[0];
            let net = pose.distance_to([first.x, first.y]);
            if net < WINDOW_PROGRESS_M {
                return Some(MotionFeedback {
                    text: format!(
                        "the last {PROGRESS_WINDOW} moves ended within {net:.1} m of each other: the agent is going round in circles here"
                    ),
                    avoid_heading_deg: last.goal_heading_deg(),
                });
            }
        }
        None
    }
}
