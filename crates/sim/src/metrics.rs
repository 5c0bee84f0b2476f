//! ObjectNav metrics, each defined once here with its source:
//!
//! - success (Habitat): the agent called Stop within the protocol's success distance, geodesic,
//!   of a view point of a goal object ([`SuccessCriterion`]);
//! - SPL = S · ℓ / max(ρ, ℓ) (Anderson et al. 2018, the paper's equation), ρ the path walked,
//!   ℓ the distance to goal at reset (the simulator's geodesic from the start to the nearest
//!   view point), as habitat-lab's `SPL` measure takes it since habitat-lab #352 (its
//!   `_start_end_episode_distance` is `DistanceToGoal` at `reset_metric`); a set's own
//!   `info.geodesic_distance` is kept beside it (`dataset_geodesic`), not used;
//! - distance to goal (Habitat's `distance_to_goal`, the DTS of the tables): geodesic distance
//!   from where the episode ended to the nearest view point;
//! - distance to object (the paper's DTS, "the distance between the robot's stopping position
//!   and the object location"): straight-line horizontal distance to the nearest goal box.

use crate::error::InvalidValue;

/// Which evaluation protocol judges success. Every protocol measures to the goal's view points
/// (see [`crate::view_points`]); they differ in how close a Stop must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SuccessProtocol {
    /// Habitat's ObjectNav (`success_distance: 0.1`, `distance_to: VIEW_POINTS`): Stop within
    /// 0.1 m geodesic of a view point.
    Habitat,
    /// PixNav's evaluation (Habitat with `success_distance = 1.0`): Stop within 1.0 m geodesic
    /// of a view point.
    Pixnav,
    /// A success distance given by the user (`--success-distance D`), geodesic to view points.
    Custom,
}

/// How success is judged: Stop within `success_distance` metres, geodesic, of a view point.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SuccessCriterion {
    pub protocol: SuccessProtocol,
    /// Geodesic distance (m) from the stop position to the nearest view point.
    pub success_distance: f32,
}

impl Default for SuccessCriterion {
    /// PixNav's: the default of generated and native episode sets and of `panonav run`.
    fn default() -> Self {
        Self::pixnav()
    }
}

impl SuccessCriterion {
    /// Habitat's success distance (m).
    pub const HABITAT_DISTANCE: f32 = 0.1;
    /// PixNav's success distance (m).
    pub const PIXNAV_DISTANCE: f32 = 1.0;

    pub fn habitat() -> Self {
        Self {
            protocol: SuccessProtocol::Habitat,
            success_distance: Self::HABITAT_DISTANCE,
        }
    }
    pub fn pixnav() -> Self {
        Self {
            protocol: SuccessProtocol::Pixnav,
            success_distance: Self::PIXNAV_DISTANCE,
        }
    }
    /// `distance` metres geodesic to a view point.
    pub fn custom(distance: f32) -> Self {
        Self {
            protocol: SuccessProtocol::Custom,
            success_distance: distance,
        }
    }

    /// The protocol's name: "habitat", "pixnav" or "custom".
    pub fn name(&self) -> &'static str {
        match self.protocol {
            SuccessProtocol::Habitat => "habitat",
            SuccessProtocol::Pixnav => "pixnav",
            SuccessProtocol::Custom => "custom",
        }
    }

    /// What the protocol means, for tables and reports: "habitat: Stop within 0.10 m geodesic
    /// of a view point (Habitat ObjectNav)".
    pub fn describe(&self) -> String {
        let source = match self.protocol {
            SuccessProtocol::Habitat => " (Habitat ObjectNav)",
            SuccessProtocol::Pixnav => " (PixNav's evaluation)",
            SuccessProtocol::Custom => "",
        };
        format!(
            "{}: Stop within {:.2} m geodesic of a view point{source}",
            self.name(),
            self.success_distance
        )
    }
}

impl std::str::FromStr for SuccessProtocol {
    type Err = InvalidValue;
    fn from_str(s: &str) -> Result<Self, InvalidValue> {
        match s.trim().to_ascii_lowercase().as_str() {
            "habitat" => Ok(Self::Habitat),
            "pixnav" => Ok(Self::Pixnav),
            other => Err(InvalidValue(format!(
                "unknown success protocol '{other}': use habitat (0.1 m) or pixnav (1.0 m), or \
                 --success-distance D"
            ))),
        }
    }
}

/// Where SPL's shortest path came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ShortestPathSource {
    /// The episode set's `info.geodesic_distance`: what records written before SPL followed
    /// habitat-lab #352 may say; no metric is computed so now.
    Episode,
    /// The simulator's geodesic from the start to the nearest view point at reset (habitat-lab's
    /// `DistanceToGoal` at reset).
    Computed,
}

/// The outcome of one episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeMetrics {
    pub success: bool,
    pub spl: f32,
    /// Geodesic distance (m) from the end position to the nearest view point (Habitat's
    /// `distance_to_goal`; not zeroed on success); infinite when unreachable.
    pub distance_to_goal: f32,
    /// Horizontal distance (m) from the end position to the nearest goal box (the paper's
    /// "distance to the object").
    pub distance_to_object: f32,
    /// The shortest path SPL used (m): the distance to goal at reset.
    pub shortest_path: f32,
    pub shortest_path_source: ShortestPathSource,
    /// The episode set's `info.geodesic_distance` (m), when it gives one: kept beside
    /// `shortest_path` to compare, not used by SPL.
    pub dataset_geodesic: Option<f32>,
    /// The simulator's geodesic from the start to the nearest view point (m).
    pub computed_shortest_path: f32,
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
