//! Panorama directions and view sets.
//!
//! Directions are numbered 1..=6: direction 1 is the current heading and each next one steps 60°
//! clockwise (to the right). The angle of direction `i` is `(i - 1) * 60` degrees clockwise;
//! prompts show it as "direction 2 (60° right)" or, above 180°, as a left turn:
//! "direction 6 (60° left)". The 3-view set is directions 6, 1, 2 (left, ahead, right).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Number of views in the full panorama.
pub const N_DIRECTIONS: u8 = 6;
/// Angle between neighbouring directions, degrees.
pub const STEP_DEG: f32 = 60.0;

/// One panorama direction, 1..=6.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub struct Direction(u8);

/// A direction number outside 1..=6, or a view-set name that is not known.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DirectionError {
    #[error("direction {0} does not exist; panorama directions are numbered 1 to 6 (1 = ahead, clockwise in 60° steps)")]
    OutOfRange(i64),
    #[error("unknown view set {0:?}; use \"six\" (all six directions) or \"three\" (directions 6, 1, 2)")]
    UnknownViewSet(String),
}

impl Direction {
    /// Direction `index` (1..=6).
    pub fn new(index: u8) -> Result<Self, DirectionError> {
        if (1..=N_DIRECTIONS).contains(&index) {
            Ok(Self(index))
        } else {
            Err(DirectionError::OutOfRange(index as i64))
        }
    }

    /// The direction whose clockwise angle from the heading is closest to `deg` (any real).
    pub fn nearest_to_angle(deg_clockwise: f32) -> Self {
        let steps = (deg_clockwise / STEP_DEG).round() as i64;
        Self((steps.rem_euclid(N_DIRECTIONS as i64) + 1) as u8)
    }

    /// All six directions in order 1..=6.
    pub fn all() -> impl Iterator<Item = Direction> {
        (1..=N_DIRECTIONS).map(Direction)
    }

    /// The number, 1..=6.
    pub fn index(self) -> u8 {
        self.0
    }

    /// Clockwise angle from the current heading, 0..360 (direction 2 = 60, direction 6 = 300).
    pub fn angle_deg_clockwise(self) -> f32 {
        (self.0 - 1) as f32 * STEP_DEG
    }

    /// Signed angle in (-180, 180]: positive to the right, negative to the left
    /// (direction 2 = 60, direction 6 = -60, direction 4 = 180).
    pub fn signed_angle_deg(self) -> f32 {
        let a = self.angle_deg_clockwise();
        if a > 180.0 {
            a - 360.0
        } else {
            a
        }
    }

    /// How the angle is shown in prompts: "ahead", "60° right", "180° behind", "60° left".
    pub fn angle_text(self) -> String {
        let a = self.signed_angle_deg();
        if a == 0.0 {
            "ahead".to_string()
        } else if a == 180.0 {
            "180° behind".to_string()
        } else if a > 0.0 {
            format!("{a:.0}° right")
        } else {
            format!("{:.0}° left", -a)
        }
    }

    /// "direction 2 (60° right)", "direction 1 (ahead)", "direction 6 (60° left)".
    pub fn label(self) -> String {
        format!("direction {} ({})", self.0, self.angle_text())
    }
}

impl TryFrom<u8> for Direction {
    type Error = DirectionError;
    fn try_from(v: u8) -> Result<Self, Self::Error> {
        Direction::new(v)
    }
}

impl From<Direction> for u8 {
    fn from(d: Direction) -> u8 {
        d.0
    }
}

impl fmt::Display for Direction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.label())
    }
}

/// Which directions the agent looks at each step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ViewSet {
    /// All six directions, 1..=6 (the paper's panorama).
    #[default]
    Six,
    /// Directions 6, 1, 2: left (-60°), ahead, right (+60°).
    Three,
}

impl ViewSet {
    /// The directions of the set: `Six` in order 1..=6, `Three` from left to right (6, 1, 2).
    pub fn directions(self) -> Vec<Direction> {
        match self {
            ViewSet::Six => Direction::all().collect(),
            ViewSet::Three => vec![Direction(6), Direction(1), Direction(2)],
        }
    }

    pub fn len(self) -> usize {
        match self {
            ViewSet::Six => 6,
            ViewSet::Three => 3,
        }
    }

    pub fn is_empty(self) -> bool {
        false
    }

    /// Whether direction `index` belongs to the set.
    pub fn contains(self, index: u8) -> bool {
        self.directions().iter().any(|d| d.index() == index)
    }
}

impl FromStr for ViewSet {
    type Err = DirectionError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "six" | "6" => Ok(ViewSet::Six),
            "three" | "3" => Ok(ViewSet::Three),
            _ => Err(DirectionError::UnknownViewSet(s.to_string())),
        }
    }
}

impl fmt::Display for ViewSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            ViewSet::Six => "six",
            ViewSet::Three => "three",
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_and_labels() {
        let d = |i| Direction::new(i).unwrap();
        assert_eq!(d(1).angle_deg_clockwise(), 0.0);
        assert_eq!(d(2).angle_deg_clockwise(), 60.0);
        assert_eq!(d(6).angle_deg_clockwise(), 300.0);
        assert_eq!(d(6).signed_angle_deg(), -60.0);
        assert_eq!(d(1).label(), "direction 1 (ahead)");
        assert_eq!(d(2).label(), "direction 2 (60° right)");
        assert_eq!(d(3).label(), "direction 3 (120° right)");
        assert_eq!(d(4).label(), "direction 4 (180° behind)");
        assert_eq!(d(5).label(), "direction 5 (120° left)");
        assert_eq!(d(6).label(), "direction 6 (60° left)");
        assert!(Direction::new(0).is_err());
        assert!(Direction::new(7).is_err());
        assert_eq!(Direction::nearest_to_angle(-60.0), d(6));
        assert_eq!(Direction::nearest_to_angle(419.0), d(2));
        assert_eq!(Direction::nearest_to_angle(29.0), d(1));
    }

    #[test]
    fn view_sets() {
        let idx = |v: ViewSet| v.directions().iter().map(|d| d.index()).collect::<Vec<_>>();
        assert_eq!(idx(ViewSet::Six), vec![1, 2, 3, 4, 5, 6]);
        assert_eq!(idx(ViewSet::Three), vec![6, 1, 2]);
        assert!(ViewSet::Three.contains(6) && !ViewSet::Three.contains(3));
        assert_eq!("three".parse::<ViewSet>().unwrap(), ViewSet::Three);
        assert!("four".parse::<ViewSet>().is_err());
        assert_eq!(
            serde_json::to_string(&Direction::new(3).unwrap()).unwrap(),
            "3"
        );
        assert!(serde_json::from_str::<Direction>("9").is_err());
    }
}
