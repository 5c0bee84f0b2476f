//! Dead reckoning from the commanded motions: the pose a robot knows without any sensor but
//! its bump switch. A turn turns by the turn angle; a forward step moves by the step length
//! unless it bumped (a blocked move does not move: the simulator's rule without sliding, and
//! the safe assumption on a robot).
//!
//! Frame: the agent's pose when the odometry started; `x` to its right, `y` ahead, headings
//! clockwise from its heading, in degrees (the directions' convention).

use crate::controller::motion::Motion;
use serde::Serialize;

/// A planar pose in the odometry frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Pose2 {
    /// Metres to the right of the start.
    pub x: f32,
    /// Metres ahead of the start.
    pub y: f32,
    /// Clockwise from the start heading, degrees in (-180, 180].
    pub heading_deg: f32,
}

/// An angle wrapped into (-180, 180].
pub fn wrap_deg(a: f32) -> f32 {
    let a = a.rem_euclid(360.0);
    if a > 180.0 {
        a - 360.0
    } else {
        a
    }
}

impl Pose2 {
    /// A point given in this pose's frame (`[right, ahead]`, metres) in the odometry frame.
    pub fn to_odometry(&self, offset: [f32; 2]) -> [f32; 2] {
        let (s, c) = self.heading_deg.to_radians().sin_cos();
        let [r, f] = offset;
        [self.x + r * c + f * s, self.y - r * s + f * c]
    }

    /// Horizontal distance to an odometry-frame point.
    pub fn distance_to(&self, p: [f32; 2]) -> f32 {
        (p[0] - self.x).hypot(p[1] - self.y)
    }

    /// The clockwise angle (degrees, (-180, 180]) from the heading to an odometry-frame point.
    pub fn bearing_to(&self, p: [f32; 2]) -> f32 {
        let world = (p[0] - self.x).atan2(p[1] - self.y).to_degrees();
        wrap_deg(world - self.heading_deg)
    }
}

/// The dead-reckoned pose and the distance walked.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Odometry {
    pub pose: Pose2,
    pub turn_deg: f32,
    pub step_m: f32,
    /// Forward steps that moved, times the step length.
    pub walked_m: f32,
}

impl Odometry {
    pub fn new(turn_deg: f32, step_m: f32) -> Self {
        Self {
            pose: Pose2::default(),
            turn_deg,
            step_m,
            walked_m: 0.0,
        }
    }

    /// The pose after `m` was carried out (`bumped`: the bump signal of a forward step).
    pub fn apply(&mut self, m: Motion, bumped: bool) {
        match m {
            Motion::TurnLeft => {
                self.pose.heading_deg = wrap_deg(self.pose.heading_deg - self.turn_deg)
            }
            Motion::TurnRight => {
                self.pose.heading_deg = wrap_deg(self.pose.heading_deg + self.turn_deg)
            }
            Motion::Forward if !bumped => {
                let p = self.pose.to_odometry([0.0, self.step_m]);
                self.pose.x = p[0];
                self.pose.y = p[1];
                self.walked_m += self.step_m;
            }
            Motion::Forward | Motion::Stop => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_of_turns_and_steps_comes_back_to_the_start() {
        let mut o = Odometry::new(30.0, 0.25);
        for _ in 0..4 {
            for _ in 0..4 {
                o.apply(Motion::Forward, false);
            }
            for _ in 0..3 {
                o.apply(Motion::TurnRight, false);
            }
        }
        assert!(
            o.pose.x.abs() < 1e-4 && o.pose.y.abs() < 1e-4,
            "{:?}",
            o.pose
        );
        assert!(o.pose.heading_deg.abs() < 1e-3);
        assert!((o.walked_m - 4.0).abs() < 1e-5);
        // a bumped step does not move
        o.apply(Motion::Forward, true);
        assert!(o.pose.y.abs() < 1e-4);
    }

    #[test]
    fn points_and_bearings_follow_the_heading() {
        let p = Pose2 {
            x: 1.0,
            y: 2.0,
            heading_deg: 90.0,
        };
        // facing +x: one metre ahead is x + 1; one metre right is y - 1
        let a = p.to_odometry([0.0, 1.0]);
        assert!(
            (a[0] - 2.0).abs() < 1e-5 && (a[1] - 2.0).abs() < 1e-5,
            "{a:?}"
        );
        let r = p.to_odometry([1.0, 0.0]);
        assert!(
            (r[0] - 1.0).abs() < 1e-5 && (r[1] - 1.0).abs() < 1e-5,
            "{r:?}"
        );
        assert!(p.bearing_to(a).abs() < 1e-3);
        assert!((p.bearing_to(r) - 90.0).abs() < 1e-3);
        assert!((p.bearing_to([1.0, 3.0]) + 90.0).abs() < 1e-3);
    }
}
