//! Discrete turns: facing a direction the shorter way in steps of the turn angle, and the turns
//! that capture a panorama with one camera.

use panonav_sim::render::ViewLayout;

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

/// The turns a single-camera robot makes to capture `layout`'s views and face its heading
/// again, the fewer of two ways: a full circle (the panorama's views lie on the way), or for
/// views within an arc, left to the leftmost, right to the rightmost and back (the forward
/// three views at -60°, 0°, +60° take 8 turns of 30° where six views take 12).
pub fn capture_turns(layout: ViewLayout, turn_deg: f32) -> Vec<Turn> {
    let turn_deg = if turn_deg > 0.0 { turn_deg } else { 30.0 };
    let steps = |deg: f32| (deg / turn_deg).round() as usize;
    let full = steps(360.0);
    // signed clockwise angles in (-180, 180]
    let angles: Vec<f32> = layout
        .directions()
        .iter()
        .map(|&(_, a)| {
            let a = a.rem_euclid(360.0);
            if a > 180.0 {
                a - 360.0
            } else {
                a
            }
        })
        .collect();
    let left = steps(-angles.iter().copied().fold(0.0, f32::min));
    let right = steps(angles.iter().copied().fold(0.0, f32::max));
    if left == 0 && right == 0 {
        return Vec::new(); // one view, straight ahead
    }
    if 2 * (left + right) >= full {
        return vec![Turn::Left; full];
    }
    let mut out = vec![Turn::Left; left];
    out.extend(std::iter::repeat_n(Turn::Right, left + right));
    out.extend(std::iter::repeat_n(Turn::Left, right));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_forward_views_cost_fewer_turns_than_six() {
        let six = capture_turns(ViewLayout::Full(6), 30.0);
        assert_eq!(six, vec![Turn::Left; 12]);
        let three = capture_turns(ViewLayout::ForwardThree, 30.0);
        assert_eq!(three.len(), 8);
        // it ends facing the heading it started with
        let net: i32 = three
            .iter()
            .map(|t| if *t == Turn::Left { 1 } else { -1 })
            .sum();
        assert_eq!(net, 0);
        assert!(capture_turns(ViewLayout::Full(1), 30.0).is_empty());
    }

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
