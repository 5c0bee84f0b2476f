//! ObjectNav metrics: success, SPL, distance to success, path length.
//!
//! SPL = S · ℓ / max(ρ, ℓ) with ℓ the geodesic shortest path from the start to the goal set and
//! ρ the path the agent walked (Anderson et al. 2018, as the paper's equation).

/// How success is judged.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SuccessCriterion {
    /// Stop within `distance` metres (horizontal) of a target's bounding box: 1.0 m as PixNav
    /// and WMNav use.
    Distance { distance: f32 },
    /// Habitat's strict setting: stop within `tolerance` (0.1 m) geodesic of a view point, view
    /// points being navigable cells within `radius` (1.0 m) of a target's box.
    ViewPoints { radius: f32, tolerance: f32 },
}

impl Default for SuccessCriterion {
    fn default() -> Self {
        SuccessCriterion::Distance { distance: 1.0 }
    }
}

impl SuccessCriterion {
    /// The radius around target boxes whose navigable cells form the goal set.
    pub fn goal_radius(&self) -> f32 {
        match *self {
            SuccessCriterion::Distance { distance } => distance,
            SuccessCriterion::ViewPoints { radius, .. } => radius,
        }
    }
}

/// The outcome of one episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    pub success: bool,
    pub spl: f32,
    /// Geodesic distance left to the goal set when the episode ended (0 on success).
    pub distance_to_success: f32,
    /// Geodesic shortest path from the start to the goal set.
    pub shortest_path: f32,
    /// Length of the path the agent walked.
    pub path_length: f32,
    pub steps: usize,
    pub collisions: usize,
    /// The agent called Stop (rather than running out of steps or being interrupted).
    pub called_stop: bool,
}

/// SPL of one episode.
pub fn spl(success: bool, shortest: f32, walked: f32) -> f32 {
    if !success || !shortest.is_finite() {
        return 0.0;
    }
    if shortest <= 0.0 {
        return 1.0;
    }
    shortest / walked.max(shortest)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spl_is_one_for_the_shortest_path_and_lower_for_a_detour() {
        assert_eq!(spl(true, 5.0, 5.0), 1.0);
        assert!((spl(true, 5.0, 10.0) - 0.5).abs() < 1e-6);
        assert_eq!(spl(false, 5.0, 5.0), 0.0);
        // walking less than the geodesic (e.g. a grid-rounded shortest path) still caps at 1
        assert_eq!(spl(true, 5.0, 4.9), 1.0);
    }
}
