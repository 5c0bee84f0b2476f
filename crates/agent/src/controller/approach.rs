//! The approach to a found target: walk to its floor point with the target kept in view. After
//! every step that moved (and once facing it) the forward view is parsed again and the target's
//! floor point re-estimated (the bottom of its image box on the floor; when that is below the
//! image, its bearing with the dead-reckoned distance). Stop only with the target in the latest
//! view and either within the stop distance of it, or blocked in front of it while the parse
//! calls it near or the estimate puts it within the bump stop distance (whatever stands before
//! it is then part of it or too close to pass). A target lost for a few looks gives the decision back.

use super::motion::Motion;
use super::odometry::Pose2;
use super::walker::{WalkEnd, Walker};
use serde::Serialize;

/// The target as one look at the forward view saw it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sighting {
    /// Its floor point in the agent's frame (`[right, ahead]`, m), when the image shows where
    /// it stands (or the parse's distance class places it).
    pub offset: Option<[f32; 2]>,
    /// Its bearing, clockwise from the heading (degrees).
    pub bearing_deg: f32,
    /// The parse calls it near.
    pub near: bool,
    /// The image point it was placed by (floor point, else dot).
    pub pixel: [f32; 2],
}

/// Why an approach gave the decision back without stopping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ApproachEnd {
    Lost,
    Blocked,
    OverBudget,
}

/// What the approach asks for next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ApproachStep {
    Move(Motion),
    /// Parse the forward view and report the target ([`Approach::sighted`]).
    Look,
    Stop,
    GiveUp(ApproachEnd),
}

/// One approach.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Approach {
    pub walker: Walker,
    pub stop_m: f32,
    pub bump_stop_m: f32,
    /// Looks in a row without the target; more than `max_lost` ends the approach.
    pub lost: usize,
    pub max_lost: usize,
    pub looks: usize,
    look_due: bool,
    /// The latest look's target, while nothing moved since.
    last: Option<Sighting>,
    bumped: bool,
    turn_deg: f32,
}

impl Approach {
    /// An approach to `goal` (odometry frame), the target's floor point as the decision saw it.
    pub fn new(
        goal: [f32; 2],
        stop_m: f32,
        bump_stop_m: f32,
        budget: usize,
        turn_deg: f32,
    ) -> Self {
        Self {
            // the walker never "arrives": stopping is the approach's decision
            walker: Walker::new(goal, 0.0, budget, turn_deg),
            stop_m,
            bump_stop_m,
            lost: 0,
            max_lost: 2,
            looks: 0,
            look_due: false,
            last: None,
            bumped: false,
            turn_deg,
        }
    }

    fn facing(&self, pose: &Pose2) -> bool {
        pose.bearing_to(self.walker.goal).abs() <= self.turn_deg * super::walker::AIM_TOLERANCE
    }

    pub fn next(&mut self, pose: &Pose2) -> ApproachStep {
        if self.lost > self.max_lost {
            return ApproachStep::GiveUp(ApproachEnd::Lost);
        }
        if self.look_due || (self.looks == 0 && self.facing(pose)) {
            self.look_due = false;
            return ApproachStep::Look;
        }
        if let Some(s) = self.last {
            let d = pose.distance_to(self.walker.goal);
            if d <= self.stop_m || (self.bumped && s.near && d <= self.bump_stop_m) {
                return ApproachStep::Stop;
            }
        }
        if self.last.is_none() && self.lost > 0 && self.facing(pose) {
            // facing where it should be and not seeing it: search by turning
            return ApproachStep::Move(Motion::TurnLeft);
        }
        match self.walker.next(pose) {
            Ok(m) => ApproachStep::Move(m),
            // at the estimate without the target in view: look around once more
            Err(WalkEnd::Arrived) => ApproachStep::Move(Motion::TurnLeft),
            Err(WalkEnd::Blocked | WalkEnd::Obstacle) => ApproachStep::GiveUp(ApproachEnd::Blocked),
            Err(WalkEnd::OverBudget) => ApproachStep::GiveUp(ApproachEnd::OverBudget),
        }
    }

    /// The result of a [`ApproachStep::Look`] from `pose`: the objects of the target's
    /// category in the forward view. The one nearest the current estimate is the target
    /// (several chairs round a table must not trade places between looks).
    pub fn sighted(&mut self, seen: &[Sighting], pose: &Pose2) {
        self.looks += 1;
        let d = pose.distance_to(self.walker.goal);
        let place = |s: &Sighting| match s.offset {
            Some(o) => pose.to_odometry(o),
            // the bearing is seen, the distance is the estimate's
            None => {
                let b = s.bearing_deg.to_radians();
                pose.to_odometry([d * b.sin(), d * b.cos()])
            }
        };
        let best = seen.iter().map(|s| (*s, place(s))).min_by(|a, b| {
            let da = (a.1[0] - self.walker.goal[0]).hypot(a.1[1] - self.walker.goal[1]);
            let db = (b.1[0] - self.walker.goal[0]).hypot(b.1[1] - self.walker.goal[1]);
            da.total_cmp(&db)
        });
        match best {
            None => {
                self.last = None;
                self.lost += 1;
            }
            Some((s, p)) => {
                self.last = Some(s);
                self.lost = 0;
                self.walker.goal = p;
            }
        }
    }

    /// What `m` did; `pose` is the pose after it.
    pub fn outcome(&mut self, m: Motion, bumped: bool, pose: &Pose2) {
        self.walker.outcome(m, bumped, pose);
        if m == Motion::Forward {
            self.bumped = bumped;
        }
        if m == Motion::Forward && bumped {
            // nothing moved: the last look still holds (and decides a Stop at the obstacle)
            self.look_due = false;
        } else {
            // the view changed: the last look is stale; look again when facing the target
            // (going round an obstacle it may be out of view: no look, no "lost")
            self.last = None;
            self.look_due = self.facing(pose);
        }
    }
}
