//! The simulator facade: a scene with its collision world and navigable grid, an agent, and
//! the current episode's target with its distance field and metrics.

use crate::collision::CollisionWorld;
use crate::extent::{grid_extent, GridExtent, GridLimits};
use crate::metrics::{spl, EpisodeMetrics, ShortestPathSource, SuccessCriterion};
use crate::motion::{apply_action, Action, AgentState, StepOutcome};
use crate::navgrid::{DistanceField, NavGrid, NavGridOptions};
use crate::navmesh::{NavMesh, NavMeshChoice, NavMeshError, NavMeshOrigin};
use crate::scene::{canonical_category, Aabb, Scene};
use crate::view_points::{view_point_cells, GoalObject, VIEW_POINT_RADIUS};
use crate::{Embodiment, NavError, SceneError};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use std::sync::Arc;

/// The goal of an episode: a target category, its objects and its view points (the goal region
/// every metric measures to, see [`crate::view_points`]).
#[derive(Debug, Clone)]
pub struct Goal {
    pub category: String,
    /// Ids of the target instances in the scene (empty when an episode set gives the goal's
    /// boxes or view points without scene objects).
    pub instance_ids: Vec<u32>,
    /// The goal objects' boxes (the paper's distance to the object measures to them).
    pub boxes: Vec<Aabb>,
    /// The goal region: the navigable cells of the view points (the episode's own, snapped to
    /// the grid, or computed from the objects), as positions on the floor.
    pub view_points: Vec<Point3<f32>>,
    /// Where the view points came from.
    pub view_point_source: ViewPointSource,
    pub criterion: SuccessCriterion,
    /// The episode set's start-to-goal geodesic (Habitat's `info.geodesic_distance`), kept in
    /// the metrics beside SPL's shortest path (which is the distance to goal at reset).
    pub episode_geodesic: Option<f32>,
    pub field: Arc<DistanceField>,
}

/// Why a simulator could not be set up on the surface asked for ([`Simulator::on_choice`]).
#[derive(Debug, thiserror::Error)]
pub enum SurfaceError {
    /// The grid over the scene (its extent, the cell size).
    #[error(transparent)]
    Nav(#[from] NavError),
    /// The `.navmesh` asked for or found beside the scene, or the Recast build.
    #[error(transparent)]
    NavMesh(#[from] NavMeshError),
}

/// Where a goal's view points came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ViewPointSource {
    /// The episode set's (a Habitat dataset's `view_points`, or a generated set's).
    Episode,
    /// Computed here from the objects' boxes and the scene (line of sight, same storey).
    Computed,
}

/// A scene ready for navigation: collision world and navigable grid built once.
pub struct Simulator {
    pub scene: Arc<Scene>,
    pub world: Arc<CollisionWorld>,
    pub grid: Arc<NavGrid>,
    pub embodiment: Embodiment,
    /// What the navigable grid covers (outlier vertices left out).
    pub extent: GridExtent,
    /// What the navigable surface was made from (built, or a `.navmesh` file).
    pub surface: NavMeshOrigin,
    warnings: Vec<String>,
    state: AgentState,
    goal: Option<Goal>,
    start: AgentState,
    path_length: f32,
    steps: usize,
    collisions: usize,
    called_stop: bool,
    shortest: f32,
}

impl std::fmt::Debug for Simulator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulator")
            .field("state", &self.state)
            .field("steps", &self.steps)
            .finish()
    }
}

/// Estimates the main floor height: the median height of the lowest surface under a lattice of
/// points (rays cast upwards from below the scene).
pub fn estimate_floor_y(world: &CollisionWorld, bounds: &Aabb) -> f32 {
    let b = *bounds;
    let mut hs = Vec::new();
    for i in 1..12 {
        for j in 1..12 {
            let x = b.min.x + (b.max.x - b.min.x) * i as f32 / 12.0;
            let z = b.min.z + (b.max.z - b.min.z) * j as f32 / 12.0;
            if let Some(y) = world.surface_above(x, z, b.min.y - 1.0, b.max.y - b.min.y + 2.0) {
                hs.push(y);
            }
        }
    }
    if hs.is_empty() {
        return b.min.y;
    }
    hs.sort_by(f32::total_cmp);
    hs[hs.len() / 2]
}

/// Within this distance (m) of a view point the straight line is the way to it: less than the
/// body's diameter plus a wall, so nothing the agent could not cross lies between.
const DIRECT_REACH: f32 = 0.3;

impl Simulator {
    /// Builds the collision world and the navigable surface over every storey (default
    /// [`GridLimits`]). `floor_y` is the floor the agent stands on until [`Simulator::reset`]
    /// (None: the main floor, estimated).
    pub fn new(
        scene: Arc<Scene>,
        embodiment: Embodiment,
        cell_size: f32,
        floor_y: Option<f32>,
    ) -> Result<Self, NavError> {
        Self::with_limits(
            scene,
            embodiment,
            cell_size,
            floor_y,
            &GridLimits::default(),
        )
    }

    /// [`Simulator::new`] with explicit grid limits. A scene too large for them is an error
    /// naming its extent; isolated outlier vertices are left out of the grid with a warning
    /// (in [`Simulator::warnings`]).
    pub fn with_limits(
        scene: Arc<Scene>,
        embodiment: Embodiment,
        cell_size: f32,
        floor_y: Option<f32>,
        limits: &GridLimits,
    ) -> Result<Self, NavError> {
        Self::with_surface(scene, embodiment, cell_size, floor_y, limits, None)
    }

    /// The simulator of `scene` (read from `path`; `None`: a generated scene) on the surface
    /// `choice` gives: the scene's `.navmesh`, a Recast build, or built from the scene
    /// ([`NavMeshChoice`]). The one setup of `run`, `eval`, the wheel, `plot` and the examples.
    pub fn on_choice(
        scene: Arc<Scene>,
        path: Option<&std::path::Path>,
        embodiment: Embodiment,
        (cell_size, floor_y, limits): (f32, Option<f32>, &GridLimits),
        choice: &NavMeshChoice,
    ) -> Result<Self, SurfaceError> {
        let max = crate::scene::LoadLimits::default().max_file_bytes;
        let mesh = choice.surface(&scene, path, &embodiment, max)?;
        let navmesh = mesh.as_ref().map(|(m, o)| (m, o.clone()));
        Ok(Self::with_surface(
            scene, embodiment, cell_size, floor_y, limits, navmesh,
        )?)
    }

    /// [`Simulator::with_limits`] on the polygons of `navmesh` (with what to call it in
    /// headers and records) instead of a surface built from the scene, when given.
    pub fn with_surface(
        scene: Arc<Scene>,
        embodiment: Embodiment,
        cell_size: f32,
        floor_y: Option<f32>,
        limits: &GridLimits,
        navmesh: Option<(&NavMesh, NavMeshOrigin)>,
    ) -> Result<Self, NavError> {
        if !(NavGridOptions::MIN_CELL_SIZE..=NavGridOptions::MAX_CELL_SIZE).contains(&cell_size) {
            return Err(NavError::BadCellSize {
                size: cell_size,
                min: NavGridOptions::MIN_CELL_SIZE,
                max: NavGridOptions::MAX_CELL_SIZE,
                default: NavGridOptions::DEFAULT_CELL_SIZE,
            });
        }
        let extent = grid_extent(&scene, cell_size, limits)?;
        let world = Arc::new(CollisionWorld::new(&scene));
        let floor = match floor_y {
            Some(y) if y.is_finite() => y,
            _ => estimate_floor_y(&world, &extent.bounds),
        };
        let options = NavGridOptions { cell_size };
        let (grid, surface) = match navmesh {
            Some((mesh, origin)) => (
                NavGrid::from_navmesh(mesh, &world, &extent.bounds, &embodiment, &options),
                origin,
            ),
            None => (
                NavGrid::build(&world, &extent.bounds, &embodiment, &options),
                NavMeshOrigin::Built,
            ),
        };
        let mut sim = Self::on_world(
            scene,
            world,
            extent,
            embodiment,
            (Arc::new(grid), surface),
            floor,
        );
        if let NavMeshOrigin::File {
            file,
            agent: Some([h, r, c]),
            ..
        } = &sim.surface
        {
            let e = &sim.embodiment;
            // Recast rounds the radius up to its cell (0.05 m in Habitat's settings), the
            // height up and the climb down to its cell height (0.2 m)
            if (r - e.radius).abs() > 0.05
                || (c - e.max_step_height).abs() > 0.2
                || (h - e.height).abs() > 0.2
            {
                sim.warnings.push(format!(
                    "the navmesh {file} was built for an agent of radius {r:.2} m, height \
                     {h:.2} m and climb {c:.2} m; this agent's are {:.2}, {:.2} and {:.2} m: the \
                     navmesh decides where it may stand and the distances, collisions are checked \
                     with its own body (rebuild the navmesh for it, or pass --navmesh build)",
                    e.radius, e.height, e.max_step_height
                ));
            }
        }
        Ok(sim)
    }

    /// The simulator around its navigable surface (every storey), standing at
    /// (0, `floor_y`, 0) until reset.
    fn on_world(
        scene: Arc<Scene>,
        world: Arc<CollisionWorld>,
        extent: GridExtent,
        embodiment: Embodiment,
        (grid, surface): (Arc<NavGrid>, NavMeshOrigin),
        floor_y: f32,
    ) -> Self {
        let mut warnings = scene.warnings.clone();
        warnings.extend(extent.warning.clone());
        let start = AgentState::new(Point3::new(0.0, floor_y, 0.0), 0.0);
        Self {
            scene,
            world,
            grid,
            embodiment,
            extent,
            surface,
            warnings,
            state: start,
            goal: None,
            start,
            path_length: 0.0,
            steps: 0,
            collisions: 0,
            called_stop: false,
            shortest: f32::INFINITY,
        }
    }

    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    pub fn state(&self) -> &AgentState {
        &self.state
    }
    pub fn start_state(&self) -> &AgentState {
        &self.start
    }
    pub fn goal(&self) -> Option<&Goal> {
        self.goal.as_ref()
    }
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The goal for a target word (synonyms and open vocabulary as [`Scene::find_target`]):
    /// every instance of it, with view points computed from the scene.
    pub fn make_goal(&self, target: &str, criterion: SuccessCriterion) -> Result<Goal, SceneError> {
        let found = self.scene.find_target(target)?;
        let category = found
            .first()
            .map(|o| o.category.clone())
            .unwrap_or_else(|| canonical_category(target));
        let objects: Vec<GoalObject> = found
            .iter()
            .map(|o| GoalObject {
                bounds: o.bounds,
                instance: Some(o.id),
            })
            .collect();
        let mut goal = self.goal_from(&category, &objects, &[], criterion);
        goal.instance_ids = found.iter().map(|o| o.id).collect();
        Ok(goal)
    }

    /// The view-point cells of one object (see [`crate::view_points`]).
    pub fn view_point_cells(&self, object: &GoalObject) -> Vec<usize> {
        view_point_cells(
            &self.grid,
            &self.world,
            &self.embodiment,
            object,
            VIEW_POINT_RADIUS,
        )
    }

    /// A goal from objects and, optionally, the view points an episode set gives. Given view
    /// points are the goal region as they are (snapped to the navigable cell under each, on
    /// its storey); without them the region is computed from the objects.
    pub fn goal_from(
        &self,
        category: &str,
        objects: &[GoalObject],
        view_points: &[Point3<f32>],
        criterion: SuccessCriterion,
    ) -> Goal {
        if view_points.is_empty() {
            let mut cells: Vec<usize> = objects
                .iter()
                .flat_map(|o| self.view_point_cells(o))
                .collect();
            cells.sort_unstable();
            cells.dedup();
            return Goal {
                category: canonical_category(category),
                instance_ids: Vec::new(),
                boxes: objects.iter().map(|o| o.bounds).collect(),
                view_points: cells.iter().map(|&c| self.grid.cell_center(c)).collect(),
                view_point_source: ViewPointSource::Computed,
                criterion,
                episode_geodesic: None,
                field: Arc::new(DistanceField::new(&self.grid, &cells)),
            };
        }
        // a dataset's view points stay where they are: each starts the field at the free cell
        // under it (within 2 cells) with its distance from that cell's centre
        let (points, goals): (Vec<Point3<f32>>, Vec<(usize, f32)>) = view_points
            .iter()
            .filter_map(|v| {
                let c = self.grid.nearest_free(v, 2.0 * self.grid.cell_size)?;
                Some((*v, (c, (self.grid.cell_center(c) - v).norm())))
            })
            .unzip();
        Goal {
            category: canonical_category(category),
            instance_ids: Vec::new(),
            boxes: objects.iter().map(|o| o.bounds).collect(),
            view_points: points,
            view_point_source: ViewPointSource::Episode,
            criterion,
            episode_geodesic: None,
            field: Arc::new(DistanceField::to_points(&self.grid, &goals)),
        }
    }

    /// Starts an episode at `start` (snapped to the floor under it) with an optional goal.
    pub fn reset(&mut self, start: AgentState, goal: Option<Goal>) -> Result<(), NavError> {
        let e = &self.embodiment;
        let y = self.world.ground_below(
            start.position.x,
            start.position.z,
            start.position.y + e.height,
            e.height + 1.0,
        );
        let not_nav = || NavError::StartNotNavigable {
            x: start.position.x,
            y: start.position.y,
            z: start.position.z,
            radius: e.radius,
        };
        let y = y.ok_or_else(not_nav)?;
        let p = Point3::new(start.position.x, y, start.position.z);
        if !self.world.body_is_clear(&p, e) {
            return Err(not_nav());
        }
        self.state = AgentState {
            position: p,
            ..start
        };
        self.start = self.state;
        self.path_length = 0.0;
        self.steps = 0;
        self.collisions = 0;
        self.called_stop = false;
        self.shortest = match &goal {
            Some(g) => {
                let d = self.geodesic_with(g, &p);
                if !d.is_finite() {
                    self.goal = goal.clone();
                    return Err(if g.view_points.is_empty() {
                        NavError::NoViewPoints {
                            target: g.category.clone(),
                            radius: VIEW_POINT_RADIUS,
                        }
                    } else {
                        NavError::Unreachable {
                            target: g.category.clone(),
                            view_points: g.view_points.len(),
                        }
                    });
                }
                d
            }
            None => f32::INFINITY,
        };
        self.goal = goal;
        Ok(())
    }

    /// Applies one action, counting steps, collisions and path length.
    pub fn step(&mut self, action: Action) -> StepOutcome {
        let out = apply_action(&self.world, &self.embodiment, &self.state, action);
        self.state = out.state;
        self.steps += 1;
        self.path_length += out.moved;
        if out.collided && action == Action::MoveAhead {
            self.collisions += 1;
        }
        if action == Action::Stop {
            self.called_stop = true;
        }
        out
    }

    /// Geodesic distance (m) from `p` to the goal set; infinite if unreachable or no goal.
    pub fn geodesic_to_goal(&self, p: &Point3<f32>) -> f32 {
        match &self.goal {
            Some(g) => self.geodesic_with(g, p),
            None => f32::INFINITY,
        }
    }

    fn geodesic_with(&self, g: &Goal, p: &Point3<f32>) -> f32 {
        let Some(c) = self
            .grid
            .nearest_free(p, self.embodiment.radius + 2.0 * self.grid.cell_size)
        else {
            return f32::INFINITY;
        };
        // from the point itself to the first corner of the cell's path (no snapping error); in
        // a goal cell, to that cell's view point (its centre, or the dataset's point it holds)
        let Some(path) = g.field.path(&self.grid, c) else {
            return f32::INFINITY;
        };
        let corner = path.get(1).copied().unwrap_or(c);
        let q = self.grid.cell_center(corner);
        let d = g.field.at(corner) + (q - p).norm();
        if d > DIRECT_REACH {
            return d;
        }
        // near the goal: straight to the nearest view point itself (Habitat measures to the
        // point, not to the cell that holds it)
        g.view_points
            .iter()
            .map(|v| (v - p).norm())
            .filter(|&x| x <= DIRECT_REACH)
            .fold(d, f32::min)
    }

    /// Horizontal distance from `p` to the nearest goal box (the paper's distance to the
    /// object); infinite without boxes.
    pub fn distance_to_target(&self, p: &Point3<f32>) -> f32 {
        let Some(g) = &self.goal else {
            return f32::INFINITY;
        };
        g.boxes
            .iter()
            .map(|b| b.horizontal_distance(p))
            .fold(f32::INFINITY, f32::min)
    }

    /// Whether stopping here would succeed: within the protocol's success distance, geodesic,
    /// of a view point.
    pub fn is_success_position(&self, p: &Point3<f32>) -> bool {
        match &self.goal {
            Some(g) => self.geodesic_with(g, p) <= g.criterion.success_distance,
            None => false,
        }
    }

    /// Metrics of the episode so far (success needs a Stop at a success position); see
    /// [`crate::metrics`] for their definitions.
    pub fn metrics(&self) -> EpisodeMetrics {
        let p = &self.state.position;
        let success = self.called_stop && self.is_success_position(p);
        let dataset_geodesic = self
            .goal
            .as_ref()
            .and_then(|g| g.episode_geodesic)
            .filter(|d| d.is_finite() && *d >= 0.0);
        EpisodeMetrics {
            success,
            spl: spl(success, self.shortest, self.path_length),
            distance_to_goal: self.geodesic_to_goal(p),
            distance_to_object: self.distance_to_target(p),
            shortest_path: self.shortest,
            shortest_path_source: ShortestPathSource::Computed,
            dataset_geodesic,
            computed_shortest_path: self.shortest,
            path_length: self.path_length,
            steps: self.steps,
            collisions: self.collisions,
            called_stop: self.called_stop,
        }
    }

    /// Why no start at least `min_geodesic` from `g` exists: the actual cause, checked in
    /// order (the distance asked for, the goal's numbers, no view point, no floor, then the
    /// distance itself).
    fn why_no_start(&self, g: &Goal, min_geodesic: f32) -> String {
        let farthest = (0..self.grid.free.len())
            .map(|c| g.field.at(c))
            .filter(|d| d.is_finite())
            .fold(f32::NEG_INFINITY, f32::max);
        let bad_box = g
            .boxes
            .iter()
            .any(|b| !(b.min.coords.iter().chain(b.max.coords.iter())).all(|c| c.is_finite()));
        if !min_geodesic.is_finite() || min_geodesic < 0.0 {
            format!("the minimum distance {min_geodesic} m is not a distance (give a number >= 0)")
        } else if bad_box {
            format!(
                "a '{}' box has non-finite coordinates (NaN or infinite geometry in the scene or \
                 the episode's goals)",
                g.category
            )
        } else if g.boxes.is_empty() && g.view_points.is_empty() {
            format!(
                "no '{}' box or view point is known: nothing to reach",
                g.category
            )
        } else if g.view_points.is_empty() {
            NavError::NoViewPoints {
                target: g.category.clone(),
                radius: VIEW_POINT_RADIUS,
            }
            .to_string()
        } else if self.grid.free.iter().all(|f| !f) {
            "the scene has no navigable floor for this agent".into()
        } else {
            format!(
                "no navigable cell is at least {min_geodesic:.1} m from '{}' (the farthest is \
                 {farthest:.1} m); lower the minimum distance",
                g.category
            )
        }
    }

    /// A random navigable start in the largest component (or the one that reaches the goal),
    /// at least `min_geodesic` from the goal when one is given; seeded and reproducible.
    pub fn sample_start(
        &self,
        seed: u64,
        goal: Option<&Goal>,
        min_geodesic: f32,
    ) -> Result<AgentState, NavError> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let comps = self.grid.components_by_size();
        let candidates: Vec<usize> = match goal {
            Some(g) => (0..self.grid.free.len())
                .filter(|&c| g.field.at(c).is_finite() && g.field.at(c) >= min_geodesic)
                .collect(),
            None => comps
                .first()
                .map(|&(c, _)| self.grid.cells_of_component(c))
                .unwrap_or_default(),
        };
        // keep cells with some clearance margin (not the outermost ring), when there are any
        let inner: Vec<usize> = candidates
            .iter()
            .copied()
            .filter(|&c| {
                let p = self.grid.cell_center(c);
                [(0.1f32, 0.0f32), (-0.1, 0.0), (0.0, 0.1), (0.0, -0.1)]
                    .iter()
                    .all(|(dx, dz)| {
                        self.grid
                            .cell_of(&Point3::new(p.x + dx, p.y, p.z + dz))
                            .is_some_and(|n| self.grid.free[n])
                    })
            })
            .collect();
        let pool = if inner.is_empty() { candidates } else { inner };
        if pool.is_empty() {
            return Err(NavError::Sampling(match goal {
                Some(g) => self.why_no_start(g, min_geodesic),
                None => "the scene has no navigable floor for this agent".into(),
            }));
        }
        let c = pool[rng.random_range(0..pool.len())];
        let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        Ok(AgentState::new(self.grid.cell_center(c), yaw))
    }
}
