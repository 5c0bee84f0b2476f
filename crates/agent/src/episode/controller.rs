//! The geometric controller's rule, shared by the simulator loop and the robot API: turn to the
//! chosen direction the shorter way in steps of the turn angle, then walk ahead.

/// Which way to turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Turn {
    Left,
    Right,
}

/// The turns that face a direction `angle_deg_clockwise` from the heading: `(Right, k)` for up
/// to half a circle clockwise, otherwise `(Left, k)` the other way round; `k` steps of
/// `turn_deg` (rounded to the nearest step).
pub fn turns_to(angle_deg_clockwise: f32, turn_deg: f32) -> (Turn, usize) {
    let turn_deg = if turn_deg > 0.0 { turn_deg } else { 30.0 };
    let n = (360.0 / turn_deg).round() as i64;
    let turns = ((angle_deg_clockwise.rem_euclid(360.0)) / turn_deg).round() as i64 % n.max(1);
    if turns <= n / 2 {
        (Turn::Right, turns as usize)
    } else {
        (Turn::Left, (n - turns) as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_six_directions_turn_the_shorter_way_in_30_degree_steps() {
        let got: Vec<_> = (0..6).map(|d| turns_to(d as f32 * 60.0, 30.0)).collect();
        assert_eq!(
            got,
            [
                (Turn::Right, 0),
                (Turn::Right, 2),
                (Turn::Right, 4),
                (Turn::Right, 6),
                (Turn::Left, 4),
                (Turn::Left, 2)
            ]
        );
    }

    #[test]
    fn angles_round_to_the_nearest_step_and_wrap() {
        assert_eq!(turns_to(-60.0, 30.0), (Turn::Left, 2));
        assert_eq!(turns_to(359.0, 30.0), (Turn::Right, 0));
        assert_eq!(turns_to(100.0, 45.0), (Turn::Right, 2));
    }
}
