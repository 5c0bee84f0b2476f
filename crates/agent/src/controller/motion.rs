//! The motion vocabulary, and its one conversion each way: the controller's [`Motion`] (one
//! turn or one step of the embodiment), a robot's [`RobotAction`] (the same with its angle or
//! distance) and the simulator's [`Action`] (Habitat's discrete actions). Capture turns
//! ([`Turn`]) are motions too.

use crate::controller::turns::Turn;
use panonav_sim::Action;
use serde::Serialize;

/// One motion command, in the embodiment's units (one turn, one forward step).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, serde::Deserialize)]
pub enum Motion {
    TurnLeft,
    TurnRight,
    Forward,
    Stop,
}

/// One motion of a robot. Angles in degrees, distances in metres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum RobotAction {
    TurnLeft(f32),
    TurnRight(f32),
    MoveAhead(f32),
    /// The target is reached: the episode ends.
    Stop,
}

impl Motion {
    /// The robot's action for this motion: a turn of `turn_deg`, a step of `step_m`.
    pub fn robot_action(self, turn_deg: f32, step_m: f32) -> RobotAction {
        match self {
            Motion::TurnLeft => RobotAction::TurnLeft(turn_deg),
            Motion::TurnRight => RobotAction::TurnRight(turn_deg),
            Motion::Forward => RobotAction::MoveAhead(step_m),
            Motion::Stop => RobotAction::Stop,
        }
    }
}

impl From<&RobotAction> for Motion {
    /// The motion a robot's action carries out (its magnitude is the embodiment's).
    fn from(a: &RobotAction) -> Self {
        match a {
            RobotAction::TurnLeft(_) => Motion::TurnLeft,
            RobotAction::TurnRight(_) => Motion::TurnRight,
            RobotAction::MoveAhead(_) => Motion::Forward,
            RobotAction::Stop => Motion::Stop,
        }
    }
}

impl From<Turn> for Motion {
    fn from(t: Turn) -> Self {
        match t {
            Turn::Left => Motion::TurnLeft,
            Turn::Right => Motion::TurnRight,
        }
    }
}

impl From<Motion> for Action {
    /// The simulator's action of a motion.
    fn from(m: Motion) -> Self {
        match m {
            Motion::TurnLeft => Action::TurnLeft,
            Motion::TurnRight => Action::TurnRight,
            Motion::Forward => Action::MoveAhead,
            Motion::Stop => Action::Stop,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_motion_goes_to_the_robot_and_back_and_to_the_simulator() {
        for m in [
            Motion::TurnLeft,
            Motion::TurnRight,
            Motion::Forward,
            Motion::Stop,
        ] {
            assert_eq!(Motion::from(&m.robot_action(30.0, 0.25)), m);
        }
        assert_eq!(
            Motion::Forward.robot_action(30.0, 0.25),
            RobotAction::MoveAhead(0.25)
        );
        assert_eq!(Action::from(Motion::Forward), Action::MoveAhead);
        assert_eq!(Action::from(Motion::from(Turn::Left)), Action::TurnLeft);
        assert_eq!(Action::from(Motion::from(Turn::Right)), Action::TurnRight);
    }
}
