//! `panonav.run_episode`: one episode with the options of `panonav run`, the same
//! `panonav_agent::job::EpisodeJob` the CLI runs, run without the GIL, the report returned as
//! a dict.

use crate::convert::{point_from_py, to_py};
use crate::errors::{agent_err, job_err, value_err};
use crate::model::{backend_from_py, CallbackState};
use panonav_agent::job::{EpisodeJob, SceneSource, StartSpec};
use panonav_agent::setup::{Backends, RunOptions};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;

/// A start given as (x, z) or (x, y, z), resolved once the grid exists.
pub fn start_from_py(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<StartSpec> {
    // NaN marks "height from the floor"; point_from_py checks the rest
    let p = point_from_py(obj, what, |_, _| f32::NAN)?;
    Ok(if p.y.is_nan() {
        StartSpec::Xz(p.x, p.z)
    } else {
        StartSpec::Xyz(p.x, p.y, p.z)
    })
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
    llm=None, *, min_distance=3.0, z_up=false, cell=0.05, navmesh=None, progress=None, **options))]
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
    navmesh: Option<PathBuf>,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let start = start
        .filter(|s| !s.is_none())
        .map(|s| start_from_py(s, "start"))
        .transpose()?;
    let job = EpisodeJob {
        source: SceneSource {
            path: scene,
            z_up,
            cell,
            navmesh: crate::convert::navmesh_choice(navmesh)?,
            ..Default::default()
        },
        target: target.to_string(),
        start,
        yaw_deg: yaw,
        seed,
        min_distance,
        log,
        options: run_options(options)?,
    };
    job.validate().map_err(agent_err)?;
    let state = Arc::new(CallbackState::default());
    let backends = Backends {
        mllm: backend_from_py(mllm, &state, "mllm")?,
        llm: backend_from_py(llm, &state, "llm")?,
    };
    let st = state.clone();
    let result = py.detach(move || {
        let mut on_progress = |line: &str| {
            Python::attach(|py| {
                // Ctrl-C while the loop ran without the GIL: stop at the next step
                if let Err(e) = py.check_signals() {
                    st.fail(e);
                    return;
                }
                if let Some(cb) = &progress {
                    if let Err(e) = cb.bind(py).call1((line,)) {
                        st.fail(e);
                    }
                }
            })
        };
        job.run(&backends, &st.stop, &mut on_progress)
    });
    // a callable's exception (or Ctrl-C) wins over what the loop made of it
    if let Some(e) = state.take_error() {
        return Err(e);
    }
    to_py(py, &result.map_err(job_err)?.report)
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
