//! `panonav.Simulator`: the simulator step by step for people building their own agents:
//! reset, discrete actions, panoramas as numpy arrays (with depth and instance ids on request),
//! geodesic distance to the goal and the episode metrics. Rendering and grid building run
//! without the GIL.

use crate::convert::{plane_to_array, point_from_py, rgb_to_array, to_py, xyz};
use crate::episode::start_from_py;
use crate::errors::{agent_err, job_err, nav_err, render_err, scene_err, value_err};
use nalgebra::Point3;
use panonav_agent::job::SceneSource;
use panonav_agent::limits;
use panonav_agent::setup::floor_at;
use panonav_agent::setup::{make_renderer, RunOptions};
use panonav_sim::render::{capture_panorama, ViewLayout};
use panonav_sim::{
    Action, Embodiment, Goal, Renderer, Simulator, SuccessCriterion, SuccessProtocol,
};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::str::FromStr;

/// A scene with its collision world and navigable grid, an agent and an optional target.
///
/// scene: a .glb/.gltf path, or None for the bundled generated house. target: the category
/// whose distance and success are measured (None: no goal). The agent is placed at `start`
/// ((x, z) or (x, y, z), metres) or at a random navigable start drawn with `seed` (at least
/// `min_distance` m geodesic from the target). yaw is in degrees (0 looks along -Z, positive
/// turns left). embodiment: a dict of Embodiment fields (radius, height, camera_height,
/// image_width, image_height, hfov_deg, forward_step, turn_deg, ...).
#[pyclass(name = "Simulator", module = "panonav")]
pub struct PySimulator {
    sim: Simulator,
    goal: Option<Goal>,
    renderer: Option<Renderer>,
    seed: u64,
    min_distance: f32,
    target: Option<String>,
}

fn parse_action(a: &str) -> PyResult<Action> {
    Action::from_str(a).map_err(value_err)
}

fn finite_or_none(x: f32) -> Option<f32> {
    x.is_finite().then_some(x)
}

impl PySimulator {
    /// The point a goal query is about: `point` ((x, z) or (x, y, z)) or the agent's position;
    /// ValueError without a target.
    fn goal_query_point(&self, point: Option<&Bound<'_, PyAny>>) -> PyResult<Point3<f32>> {
        if self.sim.goal().is_none() {
            return Err(value_err(
                "this simulator has no target: pass target=... to Simulator()",
            ));
        }
        match point.filter(|p| !p.is_none()) {
            Some(p) => point_from_py(p, "point", |x, z| floor_at(&self.sim, x, z)),
            None => Ok(self.sim.state().position),
        }
    }

    fn pose_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let s = self.sim.state();
        let d = PyDict::new(py);
        d.set_item("position", xyz(&s.position).to_vec())?;
        d.set_item("yaw_deg", s.yaw.to_degrees())?;
        d.set_item("pitch_deg", s.pitch.to_degrees())?;
        Ok(d)
    }

    fn place(
        &mut self,
        py: Python<'_>,
        seed: Option<u64>,
        start: Option<&Bound<'_, PyAny>>,
        yaw: Option<f32>,
    ) -> PyResult<()> {
        if let Some(y) = yaw {
            limits::named("yaw", y, limits::YAW_DEG.check(y)).map_err(value_err)?;
        }
        let start = start
            .filter(|s| !s.is_none())
            .map(|s| start_from_py(s, "start"))
            .transpose()?;
        let seed = seed.unwrap_or(self.seed);
        let min_distance = self.min_distance;
        let (sim, goal) = (&mut self.sim, self.goal.clone());
        py.detach(move || {
            let state = match start {
                Some(s) => s.state(sim, yaw.unwrap_or(0.0)),
                None => {
                    let mut s = sim
                        .sample_start(seed, goal.as_ref(), min_distance)
                        .map_err(nav_err)?;
                    if let Some(y) = yaw {
                        s.yaw = y.to_radians();
                    }
                    s
                }
            };
            sim.reset(state, goal).map_err(nav_err)
        })
    }
}

#[pymethods]
impl PySimulator {
    #[new]
    #[pyo3(signature = (scene=None, target=None, seed=0, start=None, yaw=None, *,
        min_distance=0.0, success=None, success_distance=None, z_up=false, cell=0.05, embodiment=None, navmesh=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scene: Option<PathBuf>,
        target: Option<String>,
        seed: u64,
        start: Option<&Bound<'_, PyAny>>,
        yaw: Option<f32>,
        min_distance: f32,
        success: Option<String>,
        success_distance: Option<f32>,
        z_up: bool,
        cell: f32,
        embodiment: Option<&Bound<'_, PyDict>>,
        navmesh: Option<PathBuf>,
    ) -> PyResult<Self> {
        let source = SceneSource {
            path: scene,
            z_up,
            cell,
            navmesh: crate::convert::navmesh_choice(navmesh)?,
            ..Default::default()
        };
        source.validate().map_err(agent_err)?;
        let protocol = RunOptions {
            success: success
                .as_deref()
                .map(str::parse::<SuccessProtocol>)
                .transpose()
                .map_err(value_err)?,
            success_distance,
            ..Default::default()
        };
        protocol.validate().map_err(|e| value_err(e.to_string()))?;
        let e: Embodiment = match embodiment {
            Some(d) => serde_json::from_value(crate::convert::from_py(d.as_any())?)
                .map_err(|e| value_err(format!("bad embodiment: {e}")))?,
            None => Embodiment::default(),
        };
        if e.image_width == 0
            || e.image_height == 0
            || e.image_width > 8192
            || e.image_height > 8192
        {
            return Err(value_err(format!(
                "embodiment image size {}x{} is out of range (1..=8192)",
                e.image_width, e.image_height
            )));
        }
        let criterion = protocol.criterion(SuccessCriterion::default());
        let (sim, goal) = py.detach(|| -> PyResult<_> {
            let (_, sim) = source.simulator(e).map_err(job_err)?;
            let goal = target
                .as_deref()
                .map(|t| sim.make_goal(t, criterion))
                .transpose()
                .map_err(scene_err)?;
            Ok((sim, goal))
        })?;
        let mut me = Self {
            sim,
            goal,
            renderer: None,
            seed,
            min_distance,
            target,
        };
        me.place(py, Some(seed), start, yaw)?;
        Ok(me)
    }

    /// Starts a new episode: at `start` ((x, z) or (x, y, z), metres) facing `yaw` degrees, or
    /// at a random start drawn with `seed` (default: the constructor's). Resets steps, path
    /// length and metrics. Returns the pose.
    #[pyo3(signature = (seed=None, start=None, yaw=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        start: Option<&Bound<'py, PyAny>>,
        yaw: Option<f32>,
    ) -> PyResult<Bound<'py, PyDict>> {
        self.place(py, seed, start, yaw)?;
        self.pose_dict(py)
    }

    /// Applies one action: "move_ahead", "turn_left", "turn_right", "look_up", "look_down",
    /// "stop" (or F, L, R, U, D, S). Returns {"action", "position", "yaw_deg", "pitch_deg",
    /// "collided", "moved_m", "steps", "geodesic_to_goal_m"} (the keys of `panonav sim --json`
    /// plus the distance moved and the step count; the geodesic is None without a reachable
    /// goal).
    fn step<'py>(&mut self, py: Python<'py>, action: &str) -> PyResult<Bound<'py, PyDict>> {
        let a = parse_action(action)?;
        let out = self.sim.step(a);
        let d = self.pose_dict(py)?;
        d.set_item("action", a.to_string())?;
        d.set_item("collided", out.collided)?;
        d.set_item("moved_m", out.moved)?;
        d.set_item("steps", self.sim.steps())?;
        d.set_item(
            "geodesic_to_goal_m",
            finite_or_none(self.sim.geodesic_to_goal(&out.state.position)),
        )?;
        Ok(d)
    }

    /// Applies several actions ("F F L R" or a list of names); returns one step dict each.
    fn run_actions<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyList>> {
        let names: Vec<String> = if let Ok(s) = actions.extract::<String>() {
            panonav_sim::parse_actions(&s)
                .map_err(value_err)?
                .into_iter()
                .map(|a| a.to_string())
                .collect()
        } else {
            actions.extract().map_err(|_| {
                value_err("actions must be a string like \"F F L\" or a list of action names")
            })?
        };
        // validate all before moving at all
        for n in &names {
            parse_action(n)?;
        }
        let out = PyList::empty(py);
        for n in &names {
            out.append(self.step(py, n)?)?;
        }
        Ok(out)
    }

    /// Renders `views` views at equal yaw steps from the heading (view 1 ahead, the next ones
    /// clockwise: 6 views are 60° apart). Returns a list of uint8 arrays (height, width, 3),
    /// RGB order; with ground_truth=True a list of dicts {"direction", "angle_deg", "rgb",
    /// "depth" (float32 (height, width), metres along the optical axis, 0 where nothing was
    /// hit), "instance" (uint32 (height, width), 0 = no object, else index into `objects` + 1)}.
    #[pyo3(signature = (views=6, ground_truth=false))]
    fn panorama<'py>(
        &mut self,
        py: Python<'py>,
        views: u32,
        ground_truth: bool,
    ) -> PyResult<Bound<'py, PyList>> {
        limits::named("views", views, limits::RENDER_VIEWS.check(views as u64))
            .map_err(value_err)?;
        let (sim, renderer) = (&self.sim, &mut self.renderer);
        let pano = py.detach(|| -> PyResult<_> {
            if renderer.is_none() {
                *renderer = Some(make_renderer(&sim.scene, &sim.embodiment).map_err(agent_err)?);
            }
            let r = renderer.as_mut().expect("set above");
            capture_panorama(
                r,
                sim.state(),
                &sim.embodiment,
                ViewLayout::Full(views as u8),
                ground_truth,
            )
            .map_err(render_err)
        })?;
        let out = PyList::empty(py);
        let (w, h) = (
            self.sim.embodiment.image_width,
            self.sim.embodiment.image_height,
        );
        for v in &pano.views {
            let rgb = rgb_to_array(py, &v.view.rgb);
            if !ground_truth {
                out.append(rgb)?;
                continue;
            }
            let d = PyDict::new(py);
            d.set_item("direction", v.direction)?;
            d.set_item("angle_deg", v.angle_deg)?;
            d.set_item("rgb", rgb)?;
            match &v.view.depth {
                Some(depth) => d.set_item("depth", plane_to_array(py, depth, w, h))?,
                None => d.set_item("depth", py.None())?,
            }
            match &v.view.instance {
                Some(ids) => d.set_item("instance", plane_to_array(py, ids, w, h))?,
                None => d.set_item("instance", py.None())?,
            }
            out.append(d)?;
        }
        Ok(out)
    }

    /// The agent's pose: {"position": [x, y, z], "yaw_deg", "pitch_deg"}.
    #[getter]
    fn pose<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.pose_dict(py)
    }

    /// Actions taken since the last reset.
    #[getter]
    fn steps(&self) -> usize {
        self.sim.steps()
    }

    /// The target category (canonical, e.g. "sofa" for "couch"), or None.
    #[getter]
    fn target(&self) -> Option<String> {
        self.sim
            .goal()
            .map(|g| g.category.clone())
            .or_else(|| self.target.clone())
    }

    /// Geodesic distance (m) from `point` ((x, z) or (x, y, z); default: the agent) to the
    /// goal set (navigable cells within the success distance of a target); inf when
    /// unreachable. ValueError without a target.
    #[pyo3(signature = (point=None))]
    fn geodesic_distance(&self, point: Option<&Bound<'_, PyAny>>) -> PyResult<f32> {
        let p = self.goal_query_point(point)?;
        Ok(self.sim.geodesic_to_goal(&p))
    }

    /// Horizontal distance (m) from `point` (default: the agent) to the nearest target box.
    #[pyo3(signature = (point=None))]
    fn distance_to_target(&self, point: Option<&Bound<'_, PyAny>>) -> PyResult<f32> {
        let p = self.goal_query_point(point)?;
        Ok(self.sim.distance_to_target(&p))
    }

    /// The episode's metrics so far: {"success", "spl", "distance_to_goal" (geodesic to the
    /// nearest view point), "distance_to_object", "shortest_path", "shortest_path_source",
    /// "computed_shortest_path", "path_length", "steps", "collisions", "called_stop"} (success
    /// needs a "stop" within the protocol's success distance of a view point).
    fn metrics(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.sim.metrics())
    }

    /// Sorted object categories of the scene.
    #[getter]
    fn categories(&self) -> Vec<String> {
        self.sim.scene.categories()
    }

    /// The scene's objects: dicts with id, category, name, bounds {min, max}, room.
    #[getter]
    fn objects(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.sim.scene.objects)
    }

    /// The annotated rooms: dicts with name and bounds {min, max}.
    #[getter]
    fn rooms(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.sim.scene.rooms)
    }

    /// The scene's bounding box: {"min": [x, y, z], "max": [x, y, z]}.
    #[getter]
    fn bounds<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let b = self.sim.scene.bounds();
        let d = PyDict::new(py);
        d.set_item("min", xyz(&b.min).to_vec())?;
        d.set_item("max", xyz(&b.max).to_vec())?;
        Ok(d)
    }

    /// The agent's body and camera (radius, height, camera_height, image size, hfov_deg, step
    /// and turn sizes, ...).
    #[getter]
    fn embodiment(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        to_py(py, &self.sim.embodiment)
    }

    /// The renderer in use ("Gl llvmpipe (...)"), starting it if needed.
    #[getter]
    fn renderer(&mut self, py: Python<'_>) -> PyResult<String> {
        let (sim, renderer) = (&self.sim, &mut self.renderer);
        py.detach(|| -> PyResult<String> {
            if renderer.is_none() {
                *renderer = Some(make_renderer(&sim.scene, &sim.embodiment).map_err(agent_err)?);
            }
            Ok(renderer.as_ref().expect("set above").adapter_description())
        })
    }

    fn __repr__(&self) -> String {
        let s = self.sim.state();
        format!(
            "Simulator(scene={:?}, target={}, position=({:.2}, {:.2}, {:.2}), yaw_deg={:.1}, steps={})",
            self.sim.scene.source.display().to_string(),
            self.target()
                .map(|t| format!("{t:?}"))
                .unwrap_or_else(|| "None".into()),
            s.position.x,
            s.position.y,
            s.position.z,
            s.yaw.to_degrees(),
            self.sim.steps()
        )
    }
}
