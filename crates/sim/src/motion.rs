//! Discrete, collision-checked motion: the six ObjectNav actions on a floor-following agent.
//!
//! Frames: world is glTF's (+Y up, metres). The agent stands at `position` (on the floor) with
//! `yaw` about +Y; yaw 0 looks along -Z and TurnLeft increases yaw (Habitat's convention).

use crate::collision::CollisionWorld;
use crate::Embodiment;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::fmt;
use std::str::FromStr;

/// The six discrete actions of ObjectNav.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum Action {
    Stop,
    MoveAhead,
    TurnLeft,
    TurnRight,
    LookUp,
    LookDown,
}

impl Action {
    pub const ALL: [Action; 6] = [
        Action::Stop,
        Action::MoveAhead,
        Action::TurnLeft,
        Action::TurnRight,
        Action::LookUp,
        Action::LookDown,
    ];
    /// One-letter code: S F L R U D.
    pub fn letter(self) -> char {
        match self {
            Action::Stop => 'S',
            Action::MoveAhead => 'F',
            Action::TurnLeft => 'L',
            Action::TurnRight => 'R',
            Action::LookUp => 'U',
            Action::LookDown => 'D',
        }
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            Action::Stop => "stop",
            Action::MoveAhead => "move_ahead",
            Action::TurnLeft => "turn_left",
            Action::TurnRight => "turn_right",
            Action::LookUp => "look_up",
            Action::LookDown => "look_down",
        };
        f.write_str(s)
    }
}

impl FromStr for Action {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "s" | "stop" => Ok(Action::Stop),
            "f" | "forward" | "move_ahead" | "moveahead" | "move_forward" => Ok(Action::MoveAhead),
            "l" | "left" | "turn_left" | "turnleft" => Ok(Action::TurnLeft),
            "r" | "right" | "turn_right" | "turnright" => Ok(Action::TurnRight),
            "u" | "up" | "look_up" | "lookup" => Ok(Action::LookUp),
            "d" | "down" | "look_down" | "lookdown" => Ok(Action::LookDown),
            other => Err(format!(
                "unknown action '{other}': use F (move ahead), L/R (turn left/right), U/D (look up/down), S (stop)"
            )),
        }
    }
}

/// Parses a space- or comma-separated action list like `"F F L R U D S"`.
pub fn parse_actions(s: &str) -> Result<Vec<Action>, String> {
    s.split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .map(Action::from_str)
        .collect()
}

/// Where the agent is.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AgentState {
    /// Base position on the floor, world frame.
    pub position: Point3<f32>,
    /// Heading about +Y in radians; 0 looks along -Z.
    pub yaw: f32,
    /// Camera pitch in radians, up positive.
    pub pitch: f32,
}

impl AgentState {
    pub fn new(position: Point3<f32>, yaw: f32) -> Self {
        Self {
            position,
            yaw,
            pitch: 0.0,
        }
    }
    /// Unit vector the agent faces, in the horizontal plane.
    pub fn forward(&self) -> Vector3<f32> {
        forward_from_yaw(self.yaw)
    }
    pub fn world_from_agent(&self) -> Isometry3<f32> {
        Isometry3::from_parts(
            Translation3::from(self.position.coords),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.yaw),
        )
    }
    /// The camera pose (glTF camera: x right, y up, looking along -Z) for a view turned
    /// `yaw_offset` radians to the left of the heading.
    pub fn world_from_camera(&self, camera_height: f32, yaw_offset: f32) -> Isometry3<f32> {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), self.yaw + yaw_offset)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.pitch);
        Isometry3::from_parts(
            Translation3::new(
                self.position.x,
                self.position.y + camera_height,
                self.position.z,
            ),
            rot,
        )
    }
}

/// Horizontal unit vector for a yaw (0 → -Z, +90° → -X).
pub fn forward_from_yaw(yaw: f32) -> Vector3<f32> {
    Vector3::new(-yaw.sin(), 0.0, -yaw.cos())
}

/// What one action did.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepOutcome {
    pub action: Action,
    pub state: AgentState,
    /// The move was blocked (fully, or partly when sliding).
    pub collided: bool,
    /// Metres actually travelled.
    pub moved: f32,
}

/// Applies an action to a state against the collision world.
pub fn apply_action(
    world: &CollisionWorld,
    e: &Embodiment,
    state: &AgentState,
    action: Action,
) -> StepOutcome {
    let mut s = *state;
    let mut collided = false;
    let mut moved = 0.0;
    match action {
        Action::Stop => {}
        Action::TurnLeft => s.yaw = wrap_angle(s.yaw + e.turn_deg.to_radians()),
        Action::TurnRight => s.yaw = wrap_angle(s.yaw - e.turn_deg.to_radians()),
        Action::LookUp | Action::LookDown => {
            let sign = if action == Action::LookUp { 1.0 } else { -1.0 };
            let max = e.max_pitch_deg.to_radians();
            let p = s.pitch + sign * e.tilt_deg.to_radians();
            collided = p.abs() > max + 1e-6;
            s.pitch = p.clamp(-max, max);
        }
        Action::MoveAhead => {
            let fwd = s.forward();
            match try_move(world, e, &s.position, &(fwd * e.forward_step)) {
                Some(p) => {
                    moved = (p - s.position).norm();
                    s.position = p;
                }
                None => {
                    collided = true;
                    if e.allow_sliding {
                        // slide: try the move turned by growing angles, shortened by the cosine
                        // (the component of the step along a wall at that angle)
                        for deg in [15.0f32, 30.0, 45.0, 60.0, 75.0] {
                            let mut best = None;
                            for sign in [1.0f32, -1.0] {
                                let a = s.yaw + sign * deg.to_radians();
                                let d =
                                    forward_from_yaw(a) * (e.forward_step * deg.to_radians().cos());
                                if let Some(p) = try_move(world, e, &s.position, &d) {
                                    best = Some(p);
                                    break;
                                }
                            }
                            if let Some(p) = best {
                                moved = (p - s.position).norm();
                                s.position = p;
                                break;
                            }
                        }
                    }
                }
            }
        }
    }
    StepOutcome {
        action,
        state: s,
        collided,
        moved,
    }
}

/// Moves the foot by `delta` (horizontal) if the body stays clear and the floor is within a step
/// up or down; returns the new foot position on the floor.
pub fn try_move(
    world: &CollisionWorld,
    e: &Embodiment,
    foot: &Point3<f32>,
    delta: &Vector3<f32>,
) -> Option<Point3<f32>> {
    let x = foot.x + delta.x;
    let z = foot.z + delta.z;
    let from = foot.y + e.max_step_height + 0.01;
    let ground = world.ground_below(x, z, from, 2.0 * e.max_step_height + 0.02)?;
    if (ground - foot.y).abs() > e.max_step_height + 1e-4 {
        return None; // a ledge down or a step up higher than the base climbs
    }
    let p = Point3::new(x, ground, z);
    // the half-way point too, so that a thin obstacle cannot be stepped over: at the floor
    // under it when that is within a step of both ends (a stair's tread between two risers:
    // the body there stands on it, not half way up the riser), else half way between them
    let (mx, mz) = (foot.x + delta.x * 0.5, foot.z + delta.z * 0.5);
    let top = foot.y.max(ground);
    let mid_y = world
        .ground_below(mx, mz, top + 0.01, top - foot.y.min(ground) + 0.02)
        .filter(|y| {
            (y - foot.y).abs() <= e.max_step_height + 1e-4
                && (y - ground).abs() <= e.max_step_height + 1e-4
        })
        .unwrap_or((foot.y + ground) * 0.5);
    let mid = Point3::new(mx, mid_y, mz);
    (world.body_is_clear(&p, e) && world.body_is_clear(&mid, e)).then_some(p)
}

/// Wraps an angle to (-π, π].
pub fn wrap_angle(a: f32) -> f32 {
    let mut a = a % std::f32::consts::TAU;
    if a <= -std::f32::consts::PI {
        a += std::f32::consts::TAU;
    } else if a > std::f32::consts::PI {
        a -= std::f32::consts::TAU;
    }
    a
}
