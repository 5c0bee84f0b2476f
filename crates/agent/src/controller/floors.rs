//! Which floor the agent is on, from its own height (the robot's odometry height, the
//! simulator's pose): floors are counted from the start's (0), up positive. A floor change is a
//! climb or descent of more than [`FLOOR_CHANGE_M`] from the height the current floor was
//! entered at (moved on while that climb goes on), so that a staircase half climbed is still
//! the floor it started from. Memory entries carry the floor they were made on, and a place
//! remembered on another floor does not count against this floor's directions.

use serde::Serialize;

/// A height change (m) from where a floor was entered that makes it another floor: over half
/// a storey (HM3D's storeys are 2.5 to 3.5 m; a flight's landing is about half way).
pub const FLOOR_CHANGE_M: f32 = 1.5;

/// What a decision knows of the floor it is made on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FloorContext {
    /// The floor, counted from the start's (0), up positive.
    pub floor: i32,
}

/// Follows the agent's height across floors.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct FloorTracker {
    context: FloorContext,
    /// The height (m) of the current floor; `None` before the first height.
    entered_y: Option<f32>,
    /// +1 or -1 while the move that changed the floor goes on (until the next decision).
    settling: i32,
}

impl FloorTracker {
    pub fn context(&self) -> FloorContext {
        self.context
    }

    /// Takes the agent's height (m, up positive); whether the floor changed.
    pub fn observe_height(&mut self, y: f32) -> bool {
        if !y.is_finite() {
            return false;
        }
        let Some(entered) = self.entered_y else {
            self.entered_y = Some(y);
            return false;
        };
        let dy = y - entered;
        if self.settling as f32 * dy > 0.0 {
            // still climbing (or descending) the flight that changed the floor
            self.entered_y = Some(y);
            return false;
        }
        if dy.abs() <= FLOOR_CHANGE_M {
            return false;
        }
        let dir = if dy > 0.0 { 1 } else { -1 };
        self.context.floor += dir;
        self.entered_y = Some(y);
        self.settling = dir;
        true
    }

    /// A decision was made: the move that changed the floor is over.
    pub fn decided(&mut self) {
        self.settling = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flight_changes_the_floor_once_past_half_way_up_and_down() {
        let mut f = FloorTracker::default();
        assert!(!f.observe_height(0.0));
        // up a 2.7 m flight in 0.19 m risers: one change, past half way
        let mut changes = 0;
        for i in 0..=14 {
            changes += f.observe_height(i as f32 * 2.7 / 14.0) as usize;
        }
        assert_eq!(changes, 1);
        assert_eq!(f.context().floor, 1);
        // a step onto a 0.19 m landing or a rug is no floor
        f.decided();
        assert!(!f.observe_height(2.7 + 0.19));
        assert!(!f.observe_height(2.7));
        // down again: the change comes past half way down too
        let mut at = None;
        for i in (0..=14).rev() {
            if f.observe_height(i as f32 * 2.7 / 14.0) {
                at = Some(i);
            }
        }
        assert_eq!(f.context().floor, 0);
        assert!(at.is_some_and(|i| i < 7), "{at:?}");
        assert!(!f.observe_height(f32::NAN));
    }
}
