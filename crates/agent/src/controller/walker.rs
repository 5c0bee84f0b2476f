//! Closed-loop walking to a floor goal with a bump sensor: aim at the goal (re-aimed after every
//! motion from the dead-reckoned pose), walk, and go around what is in the way by following it
//! (a discrete Bug2: on a bump, turn away and keep the obstacle on one side, probing back
//! towards it every few steps; leave it once nearer the goal than where it was hit and the goal
//! no longer lies behind it). Gives the goal back when arrived, blocked all round, or over its
//! step budget.

use super::motion::Motion;
use super::odometry::Pose2;
use serde::Serialize;

/// Forward steps along an obstacle between two probes back towards it.
const PROBE_EVERY: usize = 2;
/// A follow ends once this much nearer the goal than the hit point (m).
const LEAVE_GAIN_M: f32 = 0.1;
/// Walk on while the goal is within this share of a turn of the heading; turn beyond it. Over
/// half a turn, so that one turn always brings the goal inside (no zigzag of a turn per step
/// when the goal lies between two headings).
pub const AIM_TOLERANCE: f32 = 0.75;
/// Following an obstacle this many motions without getting nearer the goal than where it was
/// hit gives the goal back (the long way round a big obstacle: a new decision does better).
pub const MAX_FOLLOW_MOTIONS: usize = 24;

/// Why a walk ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum WalkEnd {
    Arrived,
    /// Every heading bumped (a full circle of turns without a step).
    Blocked,
    /// Bumped after walking (an exploration walk that does not go round obstacles).
    Obstacle,
    OverBudget,
}

/// Which side of the agent an obstacle being followed is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    /// The turn towards this side.
    fn towards(self) -> Motion {
        match self {
            Side::Left => Motion::TurnLeft,
            Side::Right => Motion::TurnRight,
        }
    }
    fn away(self) -> Motion {
        match self {
            Side::Left => Motion::TurnRight,
            Side::Right => Motion::TurnLeft,
        }
    }
    fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize)]
struct Follow {
    /// The side the obstacle is on.
    wall: Side,
    /// Distance to the goal where the obstacle was hit.
    hit_distance: f32,
    forwards: usize,
    /// Turns away since the last step that moved.
    away_turns: usize,
    turn_away: bool,
    probe: bool,
    /// Motions since the obstacle was hit.
    motions: usize,
}

/// A walk to one floor goal (odometry frame).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Walker {
    pub goal: [f32; 2],
    pub arrive_m: f32,
    pub budget: usize,
    pub used: usize,
    pub bumps: usize,
    turn_deg: f32,
    follow: Option<Follow>,
    /// The side to keep an obstacle on when the goal lies straight ahead of it; alternates.
    default_wall: Side,
    /// End at a bump (instead of going round) once this many steps moved.
    pub end_on_bump_after: Option<usize>,
    moved_steps: usize,
    ended: bool,
}

impl Walker {
    pub fn new(goal: [f32; 2], arrive_m: f32, budget: usize, turn_deg: f32) -> Self {
        Self {
            goal,
            arrive_m,
            budget,
            used: 0,
            bumps: 0,
            turn_deg,
            follow: None,
            default_wall: Side::Left,
            end_on_bump_after: None,
            moved_steps: 0,
            ended: false,
        }
    }

    /// Whether an obstacle is being followed.
    pub fn following(&self) -> bool {
        self.follow.is_some()
    }

    /// The next motion from `pose`, or why the walk is over.
    pub fn next(&mut self, pose: &Pose2) -> Result<Motion, WalkEnd> {
        if self.ended {
            return Err(WalkEnd::Obstacle);
        }
        let d = pose.distance_to(self.goal);
        if d <= self.arrive_m {
            return Err(WalkEnd::Arrived);
        }
        let e = pose.bearing_to(self.goal);
        // stepped past it (or beside it) by less than a step: as near as steps get
        if self.arrive_m > 0.0 && d < 2.0 * self.arrive_m && e.abs() > 90.0 {
            return Err(WalkEnd::Arrived);
        }
        if self.used >= self.budget {
            return Err(WalkEnd::OverBudget);
        }
        let half = self.turn_deg * 0.5;
        let aim = self.turn_deg * AIM_TOLERANCE;
        if let Some(f) = &mut self.follow {
            if f.motions >= MAX_FOLLOW_MOTIONS && d >= f.hit_distance - LEAVE_GAIN_M {
                return Err(WalkEnd::Obstacle);
            }
            if f.turn_away {
                f.turn_away = false;
                return Ok(f.wall.away());
            }
            if f.away_turns >= (360.0 / self.turn_deg).round() as usize {
                return Err(WalkEnd::Blocked);
            }
            // leave once nearer than the hit point with the goal not behind the obstacle
            let goal_on_wall_side = match f.wall {
                Side::Left => e < -half,
                Side::Right => e > half,
            };
            if d < f.hit_distance - LEAVE_GAIN_M && !goal_on_wall_side {
                self.follow = None;
            } else if f.probe {
                f.probe = false;
                return Ok(f.wall.towards());
            } else {
                return Ok(Motion::Forward);
            }
        }
        if e > aim {
            Ok(Motion::TurnRight)
        } else if e < -aim {
            Ok(Motion::TurnLeft)
        } else {
            Ok(Motion::Forward)
        }
    }

    /// What `m` did (`bumped`: a forward step that did not move); `pose` is the pose after it.
    pub fn outcome(&mut self, m: Motion, bumped: bool, pose: &Pose2) {
        self.used += 1;
        if let Some(f) = &mut self.follow {
            f.motions += 1;
        }
        match (m, bumped) {
            (Motion::Forward, true) => {
                self.bumps += 1;
                if self
                    .end_on_bump_after
                    .is_some_and(|n| self.moved_steps >= n)
                {
                    self.ended = true;
                    return;
                }
                match &mut self.follow {
                    Some(f) => f.turn_away = true,
                    None => {
                        // turn away towards the goal's side: the obstacle stays on the other
                        let e = pose.bearing_to(self.goal);
                        let wall = if e > 1.0 {
                            Side::Left
                        } else if e < -1.0 {
                            Side::Right
                        } else {
                            let w = self.default_wall;
                            self.default_wall = w.other();
                            w
                        };
                        self.follow = Some(Follow {
                            wall,
                            hit_distance: pose.distance_to(self.goal),
                            forwards: 0,
                            away_turns: 0,
                            turn_away: true,
                            probe: false,
                            motions: 0,
                        });
                    }
                }
            }
            (Motion::Forward, false) => {
                self.moved_steps += 1;
                if let Some(f) = &mut self.follow {
                    f.away_turns = 0;
                    f.forwards += 1;
                    if f.forwards.is_multiple_of(PROBE_EVERY) {
                        f.probe = true;
                    }
                }
            }
            (turn, _) => {
                if let Some(f) = &mut self.follow {
                    if turn == f.wall.away() {
                        f.away_turns += 1;
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::odometry::Odometry;
    use super::*;

    /// Walks in a world of axis-aligned blocked boxes (x0, y0, x1, y1) with a point agent.
    fn walk(goal: [f32; 2], boxes: &[[f32; 4]], budget: usize) -> (WalkEnd, Odometry, usize) {
        let mut odo = Odometry::new(30.0, 0.25);
        let mut w = Walker::new(goal, 0.2, budget, 30.0);
        loop {
            match w.next(&odo.pose) {
                Err(end) => return (end, odo, w.used),
                Ok(m) => {
                    let mut bumped = false;
                    if m == Motion::Forward {
                        let p = odo.pose.to_odometry([0.0, 0.25]);
                        bumped = boxes
                            .iter()
                            .any(|b| p[0] > b[0] && p[0] < b[2] && p[1] > b[1] && p[1] < b[3]);
                    }
                    odo.apply(m, bumped);
                    w.outcome(m, bumped, &odo.pose);
                }
            }
        }
    }

    #[test]
    fn an_open_goal_is_reached_straight() {
        let (end, odo, used) = walk([0.0, 3.0], &[], 100);
        assert_eq!(end, WalkEnd::Arrived);
        assert!(odo.pose.distance_to([0.0, 3.0]) <= 0.2);
        assert_eq!(used, 12, "twelve steps of 0.25 m, no turn");
    }

    #[test]
    fn an_obstacle_in_the_way_is_walked_around() {
        // a 1.2 m wide table across the way, 1 m ahead
        let table = [-0.6, 1.0, 0.6, 1.8];
        let (end, odo, used) = walk([0.0, 3.0], &[table], 200);
        assert_eq!(
            end,
            WalkEnd::Arrived,
            "after {used} motions at {:?}",
            odo.pose
        );
        assert!(used < 80, "{used} motions");
    }

    #[test]
    fn a_closed_box_gives_the_goal_back_and_a_small_budget_ends_over_budget() {
        let walls = [
            [-1.0, 0.5, 1.0, 1.0],
            [-1.0, -1.0, 1.0, -0.5],
            [-1.0, -1.0, -0.5, 1.0],
            [0.5, -1.0, 1.0, 1.0],
        ];
        // boxed in: it follows the walls round without getting nearer and gives the goal back
        let (end, _, used) = walk([0.0, 3.0], &walls, 400);
        assert_eq!(end, WalkEnd::Obstacle);
        // two steps and the bump before the follow, then its 24 motions
        assert_eq!(used, 3 + MAX_FOLLOW_MOTIONS, "{used} motions");
        let (end, _, used) = walk([0.0, 30.0], &[], 10);
        assert_eq!((end, used), (WalkEnd::OverBudget, 10));
    }
}
