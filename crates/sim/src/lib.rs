//! The PanoNav simulator: mesh scenes (glTF/GLB), object instances and targets, the agent's
//! embodiment, collision-checked discrete motion, navigable grids and geodesic distances,
//! ObjectNav metrics, a procedural house generator and a headless renderer.
//!
//! Knows nothing about models or prompts.

pub mod collision;
pub mod embodiment;
pub mod episodes;
mod error;
pub mod extent;
pub mod house;
pub mod metrics;
pub mod motion;
pub mod navgrid;
pub mod navmesh;
pub mod render;
pub mod scene;
pub mod simulator;
pub mod view_points;

pub use collision::CollisionWorld;
pub use embodiment::Embodiment;
pub use error::{format_chain, BoxError, EmbodimentError, InvalidValue, NavError, SceneError};
pub use extent::{GridExtent, GridLimits};
pub use metrics::{EpisodeMetrics, ShortestPathSource, SuccessCriterion, SuccessProtocol};
pub use motion::{parse_actions, Action, AgentState, StepOutcome};
pub use navgrid::{DistanceField, Level, NavGrid, NavGridOptions};
pub use navmesh::{NavMesh, NavMeshChoice, NavMeshError, NavMeshOrigin};
pub use render::{CameraIntrinsics, RenderError, Renderer};
pub use scene::{load_scene, Aabb, LoadOptions, ObjectInstance, Scene};
pub use simulator::{Goal, Simulator, SurfaceError, ViewPointSource};
pub use view_points::{GoalObject, VIEW_POINT_RADIUS};
