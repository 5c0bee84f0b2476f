//! Episode sets: which scene, where the agent starts, what it looks for and where the goals
//! are. Two formats are read:
//!
//! - the project's own JSON ([`native`]): `{"format": "panonav-episodes", "version": 2,
//!   "episodes": [...]}`, scene paths relative to the file;
//! - Habitat's ObjectNav datasets ([`habitat`], `objectnav_hm3d_v1/v2`): a split file or
//!   folder with `content/*.json.gz`, `goals_by_category`, view points, `start_rotation`
//!   quaternions, scene ids resolved against a scenes folder, and Habitat's seeded episode
//!   sampling ([`sample`]).
//!
//! [`generate`] makes seeded sets on generated houses.

pub mod generate;
pub mod habitat;
pub mod hm3d;
mod io;
pub mod native;
pub mod sample;

use crate::metrics::SuccessCriterion;
use crate::scene::{canonical_category, Aabb};
use crate::simulator::{Goal, Simulator};
use crate::view_points::GoalObject;
use crate::AgentState;
use nalgebra::{Point3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};

/// Why an episode set could not be read or used.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeSetError {
    #[error("cannot read episode set {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: crate::BoxError,
    },
    #[error("episode set {path} is not valid: {detail}")]
    Invalid { path: PathBuf, detail: String },
    #[error("episode set {path} is not valid JSON of an episode set")]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("cannot write episode set {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: crate::BoxError,
    },
    #[error("episode {episode}: {detail}")]
    Episode { episode: String, detail: String },
    /// Generating a set: the house, its file or its target.
    #[error("episode generation: the scene")]
    GenerateScene(#[from] crate::SceneError),
    /// Generating a set: the navigable grid or a start.
    #[error("episode generation: the navigable grid")]
    GenerateNav(#[from] crate::NavError),
}

/// A box given by its corners.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoxSpec {
    pub min: [f32; 3],
    pub max: [f32; 3],
}

/// One goal object of an episode.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct GoalSpec {
    /// The object's id: a scene instance id for generated houses and sidecars; Habitat's
    /// semantic object id for Habitat files.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object_id: Option<String>,
    /// The object's centre.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f32; 3]>,
    /// The object's box (view points are computed from it when the goal lists none; the
    /// paper's distance to the object measures to it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bbox: Option<BoxSpec>,
    /// Navigable positions from which the object is in view: the goal region (Habitat's
    /// `view_points[].agent_state.position`). Empty: computed from the box.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub view_points: Vec<[f32; 3]>,
}

/// One episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeSpec {
    /// Unique within the set; results and resumes key on it.
    pub episode_id: String,
    /// The scene file, as resolved when the set was loaded.
    pub scene: PathBuf,
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub z_up: bool,
    /// Start position on the floor (x, y, z), metres.
    pub start_position: [f32; 3],
    /// Start rotation as a quaternion (x, y, z, w), Habitat's order; only its yaw about +Y is
    /// used (yaw 0 looks along −Z).
    pub start_rotation: [f32; 4],
    /// The target category.
    pub object_category: String,
    /// The goal objects; empty means every object of the category in the scene.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub goals: Vec<GoalSpec>,
    /// The geodesic start-to-goal distance the set was made with (Habitat's
    /// `info.geodesic_distance`): SPL's shortest path when given (Habitat's SPL), the record
    /// keeps the simulator's own beside it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub geodesic_distance: Option<f32>,
    /// Free labels: "deceptive-room", "boundary", a house name, ...
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tags: Vec<String>,
}

/// A list of episodes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct EpisodeSet {
    pub name: String,
    /// The format it was read from, which picks the default success protocol.
    pub format: SetFormat,
    pub episodes: Vec<EpisodeSpec>,
    /// What reading the set changed (an older version's view points recomputed, ...): shown
    /// to the user.
    pub warnings: Vec<String>,
}

/// The format an episode set was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SetFormat {
    /// PanoNav's own JSON (generated houses, hand-written sets).
    #[default]
    Native,
    /// A Habitat ObjectNav dataset.
    Habitat,
}

impl SetFormat {
    /// The success protocol when the user names none: Habitat's own (0.1 m) on Habitat
    /// datasets, so that numbers compare with Habitat ObjectNav results; PixNav's (1.0 m) on
    /// native sets, the setting of the baseline the paper compares with.
    pub fn default_criterion(self) -> SuccessCriterion {
        match self {
            SetFormat::Habitat => SuccessCriterion::habitat(),
            SetFormat::Native => SuccessCriterion::pixnav(),
        }
    }
}

/// The quaternion (x, y, z, w) of a yaw about +Y.
pub fn yaw_to_quaternion(yaw: f32) -> [f32; 4] {
    let h = yaw / 2.0;
    [0.0, h.sin(), 0.0, h.cos()]
}

/// The yaw about +Y of a rotation quaternion (x, y, z, w): the heading of its −Z axis. NaN for
/// a quaternion that is no rotation (zero or non-finite; [`checked_yaw`] says which).
pub fn quaternion_to_yaw(q: [f32; 4]) -> f32 {
    checked_yaw(q).unwrap_or(f32::NAN)
}

/// [`quaternion_to_yaw`], or why `q` is no rotation: a non-finite component, or all zeros. Any
/// other quaternion is normalised (scaled first, so that huge components do not overflow).
pub fn checked_yaw(q: [f32; 4]) -> Result<f32, crate::error::InvalidValue> {
    if q.iter().any(|c| !c.is_finite()) {
        return Err(crate::error::InvalidValue(format!(
            "start_rotation {q:?} has a non-finite component; give a rotation quaternion \
             (x, y, z, w), e.g. [0, 0, 0, 1] for yaw 0"
        )));
    }
    let scale = q.iter().fold(0.0f32, |m, c| m.max(c.abs()));
    if scale < 1e-30 {
        return Err(crate::error::InvalidValue(format!(
            "start_rotation {q:?} is the zero quaternion, which is no rotation; give a unit \
             quaternion (x, y, z, w), e.g. [0, 0, 0, 1] for yaw 0"
        )));
    }
    let q = q.map(|c| c / scale);
    let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[3], q[0], q[1], q[2]));
    let f = q * Vector3::new(0.0, 0.0, -1.0);
    let yaw = (-f.x).atan2(-f.z);
    if yaw.is_finite() {
        Ok(yaw)
    } else {
        Err(crate::error::InvalidValue(format!(
            "start_rotation {q:?} gives no finite heading"
        )))
    }
}

impl EpisodeSpec {
    /// The episode's scene, loaded in its frame (`z_up`).
    pub fn load_scene(&self) -> Result<crate::Scene, crate::SceneError> {
        let options = crate::LoadOptions {
            up_axis: crate::scene::UpAxis::of(self.z_up),
            ..Default::default()
        };
        crate::load_scene(&self.scene, &options)
    }

    /// The start pose, or why the episode's start is unusable: a non-finite start position, a
    /// zero or non-finite rotation quaternion. An evaluation turns the error into the episode's
    /// error record (a failure), never a NaN pose.
    pub fn start_state(&self) -> Result<AgentState, EpisodeSetError> {
        let err = |detail: String| EpisodeSetError::Episode {
            episode: self.episode_id.clone(),
            detail,
        };
        let p = self.start_position;
        if p.iter().any(|c| !c.is_finite()) {
            return Err(err(format!(
                "start_position {p:?} is not a finite position (x, y, z) in metres"
            )));
        }
        let yaw = checked_yaw(self.start_rotation).map_err(|e| err(e.0))?;
        Ok(AgentState::new(Point3::new(p[0], p[1], p[2]), yaw))
    }

    /// The goal objects: the goals' boxes (with the scene instance they are, when the goal's
    /// object id names one of the category), else the scene instances the goals' object ids
    /// name, else, with no goals listed, every instance of the category.
    pub fn goal_objects(&self, sim: &Simulator) -> Vec<GoalObject> {
        let cat = canonical_category(&self.object_category);
        // an object id names a scene instance only when the category matches and the goal's
        // centre (if given) lies in the instance's box: ids of other datasets do not collide
        let instance = |g: &GoalSpec| -> Option<&crate::scene::ObjectInstance> {
            let id: u32 = g.object_id.as_deref()?.parse().ok()?;
            let o = sim
                .scene
                .objects
                .iter()
                // HM3D's objects keep their semantic id, which the goals name
                .find(|o| o.source_id.unwrap_or(o.id) == id && o.category == cat)?;
            let inside = g.position.is_none_or(|p| {
                let b = &o.bounds;
                (0..3).all(|k| p[k] >= b.min[k] - 0.05 && p[k] <= b.max[k] + 0.05)
            });
            inside.then_some(o)
        };
        if self.goals.is_empty() {
            return sim
                .scene
                .find_target(&self.object_category)
                .map(|os| {
                    os.iter()
                        .map(|o| GoalObject {
                            bounds: o.bounds,
                            instance: Some(o.id),
                        })
                        .collect()
                })
                .unwrap_or_default();
        }
        self.goals
            .iter()
            .filter_map(|g| {
                let scene_object = instance(g);
                let bounds = g
                    .bbox
                    .map(|b| Aabb::new(Point3::from(b.min), Point3::from(b.max)))
                    .or(scene_object.map(|o| o.bounds))?;
                // the instance's triangles are the object only when the box is the instance's
                let instance = scene_object
                    .filter(|o| o.bounds == bounds || g.bbox.is_none())
                    .map(|o| o.id);
                Some(GoalObject { bounds, instance })
            })
            .collect()
    }

    /// The simulator goal of this episode under `criterion`: the episode's view points when it
    /// lists any, else view points computed from its goal objects; SPL's shortest path is the
    /// episode's `geodesic_distance` when given.
    pub fn goal(
        &self,
        sim: &Simulator,
        criterion: SuccessCriterion,
    ) -> Result<Goal, EpisodeSetError> {
        let objects = self.goal_objects(sim);
        let view_points: Vec<Point3<f32>> = self
            .goals
            .iter()
            .flat_map(|g| g.view_points.iter().map(|v| Point3::from(*v)))
            .collect();
        if objects.is_empty() && view_points.is_empty() {
            return Err(EpisodeSetError::Episode {
                episode: self.episode_id.clone(),
                detail: format!(
                    "no '{}' goal: the episode lists neither view points nor boxes, and the \
                     scene has no such object",
                    self.object_category
                ),
            });
        }
        let mut goal = sim.goal_from(&self.object_category, &objects, &view_points, criterion);
        goal.instance_ids = objects.iter().filter_map(|o| o.instance).collect();
        goal.episode_geodesic = self
            .geodesic_distance
            .filter(|d| d.is_finite() && *d >= 0.0);
        Ok(goal)
    }
}

/// Reads an episode set: the native format, or Habitat's (a `.json`/`.json.gz` split file, or a
/// folder with `content/`), told apart by content. Habitat scene ids are resolved against
/// `scenes_dir` (default: the set's folder).
pub fn load_episode_set(
    path: &Path,
    scenes_dir: Option<&Path>,
    sampling: &sample::HabitatSampling,
) -> Result<EpisodeSet, EpisodeSetError> {
    if path.is_dir() {
        return habitat::load(path, scenes_dir, sampling);
    }
    let value = io::read_json(path)?;
    if value.get("format").and_then(|f| f.as_str()) == Some(native::FORMAT) {
        native::from_value(path, value)
    } else if value.get("episodes").is_some() {
        habitat::load(path, scenes_dir, sampling)
    } else {
        Err(EpisodeSetError::Invalid {
            path: path.to_path_buf(),
            detail: format!(
                "neither a PanoNav episode set (\"format\": \"{}\") nor a Habitat dataset \
                 (\"episodes\")",
                native::FORMAT
            ),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaw_survives_the_quaternion_round_trip() {
        for deg in [-170.0f32, -90.0, -30.0, 0.0, 45.0, 90.0, 179.0] {
            let y = deg.to_radians();
            let back = quaternion_to_yaw(yaw_to_quaternion(y));
            assert!((back - y).abs() < 1e-5, "{deg}: {back}");
        }
        // Habitat's identity rotation looks along -Z: yaw 0
        assert!(quaternion_to_yaw([0.0, 0.0, 0.0, 1.0]).abs() < 1e-6);
        // not normalised, even huge: the same heading
        let q = yaw_to_quaternion(0.5).map(|c| c * 3e37);
        assert!((quaternion_to_yaw(q) - 0.5).abs() < 1e-5);
    }

    fn episode(position: [f32; 3], rotation: [f32; 4]) -> EpisodeSpec {
        EpisodeSpec {
            episode_id: "e1".into(),
            scene: "s.glb".into(),
            z_up: false,
            start_position: position,
            start_rotation: rotation,
            object_category: "sofa".into(),
            goals: Vec::new(),
            geodesic_distance: None,
            tags: Vec::new(),
        }
    }

    #[test]
    fn unusable_starts_are_errors_naming_the_cause_never_a_nan_pose() {
        let ok = episode([1.0, 0.0, 2.0], [0.0, 0.0, 0.0, 1.0])
            .start_state()
            .unwrap();
        assert!(ok.yaw.abs() < 1e-6);
        let zero = episode([1.0, 0.0, 2.0], [0.0; 4])
            .start_state()
            .unwrap_err();
        assert!(zero.to_string().contains("e1") && zero.to_string().contains("zero quaternion"));
        for bad in [f32::NAN, f32::INFINITY] {
            let e = episode([1.0, 0.0, 2.0], [0.0, bad, 0.0, 1.0])
                .start_state()
                .unwrap_err();
            assert!(e.to_string().contains("non-finite component"), "{e}");
            let e = episode([1.0, bad, 2.0], [0.0, 0.0, 0.0, 1.0])
                .start_state()
                .unwrap_err();
            assert!(e.to_string().contains("start_position"), "{e}");
        }
        assert!(quaternion_to_yaw([0.0; 4]).is_nan());
    }
}
