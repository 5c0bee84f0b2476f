//! `panonav.run_episode`: one episode with the options of `panonav run`, built exactly as the
//! CLI builds it (`panonav_agent::setup`), run without the GIL, the report returned as a dict.

use crate::convert::{point_from_py, to_py};
use crate::errors::{agent_err, log_err, nav_err, scene_err, value_err};
use crate::model::{backend_from_py, CallbackState};
use panonav_agent::episode::{episode_metadata, run_episode as run_loop};
use panonav_agent::limits;
use panonav_agent::mcap_log::EpisodeLog;
use panonav_agent::setup::{self, build_agent, make_renderer, AgentParts, Backends, RunOptions};
use panonav_sim::{AgentState, Embodiment, Scene, Simulator};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The scene of a `scene=` argument: a file, or the bundled generated house (seed 0, 4 rooms)
/// when None. Returns the scene and the floor-height hint (known for the bundled house).
pub fn load_source(scene: Option<&Path>, z_up: bool) -> PyResult<(Arc<Scene>, Option<f32>)> {
    setup::load_scene_source(scene, z_up).map_err(scene_err)
}

/// The floor height under (x, z), as `panonav run --start x,z` takes it.
pub use panonav_agent::setup::floor_at;

/// A start given as (x, z) or (x, y, z), resolved once the grid exists.
#[derive(Clone, Copy)]
pub enum StartSpec {
    Xz(f32, f32),
    Xyz(f32, f32, f32),
}

impl StartSpec {
    pub fn from_py(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Self> {
        // NaN marks "height from the floor"; point_from_py checks the rest
        let p = point_from_py(obj, what, |_, _| f32::NAN)?;
        Ok(if p.y.is_nan() {
            StartSpec::Xz(p.x, p.z)
        } else {
            StartSpec::Xyz(p.x, p.y, p.z)
        })
    }

    pub fn point(self, sim: &Simulator) -> nalgebra::Point3<f32> {
        match self {
            StartSpec::Xz(x, z) => nalgebra::Point3::new(x, floor_at(sim, x, z), z),
            StartSpec::Xyz(x, y, z) => nalgebra::Point3::new(x, y, z),
        }
    }
}

/// Runs one navigation episode and returns its report as a dict.
///
/// scene: a .glb/.gltf path, or None for the bundled generated house (seed 0, 4 rooms).
/// target: the object category to find ("sofa", "bed", "tv", ...; synonyms work).
/// seed: seed of the random start (ignored with start); start: (x, z) or (x, y, z) in metres;
/// yaw: start heading in degrees with start (0 looks along -Z, positive turns left).
/// log: write the whole episode to this MCAP file (closed on every exit path).
/// mllm / llm: None (offline: ground-truth parser / heuristic planner), an OpenAI-compatible
/// endpoint (a base URL string, or a dict of ModelConfig fields: base_url, model, api_key_env,
/// timeout_s, ...), or a Python callable taking a panonav.ModelRequest and returning the answer
/// text (str; a dict is sent as JSON), or an object with such a `chat` method.
/// min_distance: minimum geodesic distance (m) of a random start from the goal.
/// z_up: the scene file is Z-up. cell: navigable-grid cell size (m).
/// progress: None, or a callable receiving each progress line (str).
/// options: the agent options of `panonav run`: views (6 or 3), memory (queue capacity),
/// memory_policy ("when-full", "always", "never"), one_step, max_steps, rig_360, success
/// ("habitat": 0.1 m, "pixnav": 1.0 m geodesic to a view point; default pixnav),
/// success_distance (m, instead of success), sliding (Habitat's allow_sliding), prompts (a
/// folder of prompt overrides), on_model_failure ("skip", the default: a failed model call's
/// part is left out, counted in the report's model_failures; "retry:N": asked again up to N
/// more times, 1 to 10; "abort": the episode ends there, the report's "aborted" names the
/// call); the controller's goal_steps (motions per exploration goal, 64), approach_steps
/// (24), forward_steps (6), stop_distance (m, 0.6) and max_goal (m, 2.5).
///
/// An exception raised by a model callable (or Ctrl-C) ends the episode at its next step; the
/// log is closed and the exception re-raised. Bad input raises ValueError (unknown target or
/// option, bad start), OSError (unreadable files), panonav.SceneError (broken scene files).
#[pyfunction]
#[pyo3(signature = (scene=None, target="sofa", seed=0, start=None, yaw=0.0, log=None, mllm=None,
    llm=None, *, min_distance=3.0, z_up=false, cell=0.05, progress=None, **options))]
#[allow(clippy::too_many_arguments)]
pub fn run_episode(
    py: Python<'_>,
    scene: Option<PathBuf>,
    target: &str,
    seed: u64,
    start: Option<&Bound<'_, PyAny>>,
    yaw: f32,
    log: Option<PathBuf>,
    mllm: Option<&Bound<'_, PyAny>>,
    llm: Option<&Bound<'_, PyAny>>,
    min_distance: f32,
    z_up: bool,
    cell: f32,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let options = run_options(options)?;
    options.validate().map_err(|e| value_err(e.to_string()))?;
    limits::named("cell", cell, limits::CELL.check(cell)).map_err(value_err)?;
    limits::named("yaw", yaw, limits::YAW_DEG.check(yaw)).map_err(value_err)?;
    limits::named(
        "min_distance",
        min_distance,
        limits::MIN_DISTANCE.check(min_distance),
    )
    .map_err(value_err)?;
    let start = start
        .filter(|s| !s.is_none())
        .map(|s| StartSpec::from_py(s, "start"))
        .transpose()?;
    let state = Arc::new(CallbackState::default());
    let backends = Backends {
        mllm: backend_from_py(mllm, &state, "mllm")?,
        llm: backend_from_py(llm, &state, "llm")?,
    };
    let target = target.to_string();
    let job = EpisodeJob {
        scene,
        z_up,
        cell,
        target,
        seed,
        start,
        yaw,
        min_distance,
        log,
        options,
        backends,
    };
    let st = state.clone();
    let result = py.detach(move || job.run(&st, progress));
    // a callable's exception (or Ctrl-C) wins over what the loop made of it
    if let Some(e) = state.take_error() {
        return Err(e);
    }
    let report = result?;
    to_py(py, &report)
}

/// The agent options from `**options` (the fields of `RunOptions`; unknown names are errors).
pub fn run_options(options: Option<&Bound<'_, PyDict>>) -> PyResult<RunOptions> {
    match options {
        None => Ok(RunOptions::default()),
        Some(d) => {
            let v = crate::convert::from_py(d.as_any())?;
            serde_json::from_value(v).map_err(|e| {
                value_err(format!(
                    "bad agent option: {e}. The options are views, memory, memory_policy, \
                     one_step, max_steps, rig_360, success, success_distance, sliding, prompts, \
                     on_model_failure (\"skip\", \"retry:N\" or \"abort\"), goal_steps, \
                     approach_steps, forward_steps, stop_distance, max_goal"
                ))
            })
        }
    }
}

/// Everything an episode needs, movable to a thread without the GIL.
struct EpisodeJob {
    scene: Option<PathBuf>,
    z_up: bool,
    cell: f32,
    target: String,
    seed: u64,
    start: Option<StartSpec>,
    yaw: f32,
    min_distance: f32,
    log: Option<PathBuf>,
    options: RunOptions,
    backends: Backends,
}

impl EpisodeJob {
    fn run(
        self,
        state: &CallbackState,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<panonav_agent::episode::EpisodeReport> {
        let (scene, floor) = load_source(self.scene.as_deref(), self.z_up)?;
        let e = self.options.embodiment(Embodiment::default());
        let mut sim =
            Simulator::new(scene.clone(), e.clone(), self.cell, floor).map_err(nav_err)?;
        let criterion = self
            .options
            .criterion(panonav_sim::SuccessCriterion::default());
        let goal = sim.make_goal(&self.target, criterion).map_err(scene_err)?;
        let start = match self.start {
            Some(s) => AgentState::new(s.point(&sim), self.yaw.to_radians()),
            None => sim
                .sample_start(self.seed, Some(&goal), self.min_distance)
                .map_err(nav_err)?,
        };
        sim.reset(start, Some(goal)).map_err(nav_err)?;
        let AgentParts {
            parser,
            decider,
            config,
        } = build_agent(&self.options, &self.backends, &self.target).map_err(agent_err)?;
        let mut renderer = make_renderer(&scene, &e).map_err(agent_err)?;
        let mut log = match &self.log {
            Some(p) => {
                let mut l = EpisodeLog::create(p).map_err(log_err)?;
                let mut md = episode_metadata(&sim, &config, parser.as_ref(), decider.as_ref());
                md.insert(
                    "start".into(),
                    serde_json::to_string(&start).unwrap_or_default(),
                );
                if self.z_up {
                    md.insert("z_up".into(), "true".into());
                }
                l.write_metadata("episode", md).map_err(log_err)?;
                Some(l)
            }
            None => None,
        };
        let mut on_progress = |line: &str| {
            Python::attach(|py| {
                // Ctrl-C while the loop ran without the GIL: stop at the next step
                if let Err(e) = py.check_signals() {
                    state.fail(e);
                    return;
                }
                if let Some(cb) = &progress {
                    if let Err(e) = cb.bind(py).call1((line,)) {
                        state.fail(e);
                    }
                }
            })
        };
        let result = run_loop(
            &mut sim,
            &mut renderer,
            parser.as_ref(),
            decider.as_ref(),
            &config,
            log.as_mut(),
            &state.stop,
            &mut on_progress,
        );
        // the log is closed whatever happened
        let closed = log.map(|l| l.finish()).transpose();
        let report = result.map_err(agent_err)?;
        closed.map_err(log_err)?;
        Ok(report)
    }
}
