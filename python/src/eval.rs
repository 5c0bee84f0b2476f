//! Benchmark-scale evaluation from Python (`panonav_agent::eval`): `evaluate` runs an episode
//! set (native or Habitat) with workers, shards and resume into `results.jsonl` and returns the
//! records as dicts; `merge_results`, `read_results` and `summarize` work on those files and
//! records; `generate_episodes` writes a set of generated houses (as `panonav episodes gen`).

use crate::convert::{from_py, to_py};
use crate::episode::run_options;
use crate::errors::{agent_err, format_chain, job_err, value_err};
use crate::model::{backend_from_py, CallbackState};
use panonav_agent::eval::LockError;
use panonav_agent::eval::{
    self, Ablation, EpisodeRecord, EvalError, EvalOptions, EvalProgress, EvalSuite, ResultsError,
    Shard, SuiteObserver, Variant,
};
use panonav_agent::setup::Backends;
use panonav_sim::episodes::sample::HabitatSampling;
use panonav_sim::episodes::{generate, load_episode_set, EpisodeSetError};
use pyo3::exceptions::{PyBlockingIOError, PyOSError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};
use std::path::PathBuf;

fn results_err(e: ResultsError) -> PyErr {
    match e {
        ResultsError::Parse { .. } => value_err(format_chain(&e)),
        _ => PyOSError::new_err(format_chain(&e)),
    }
}

fn set_err(e: EpisodeSetError) -> PyErr {
    match e {
        EpisodeSetError::Read { .. } | EpisodeSetError::Write { .. } => {
            PyOSError::new_err(format_chain(&e))
        }
        _ => value_err(format_chain(&e)),
    }
}

fn eval_err(e: EvalError) -> PyErr {
    match e {
        EvalError::Results(r) => results_err(r),
        EvalError::Agent(a) => agent_err(a),
        EvalError::Options(_) | EvalError::Option(_) => value_err(format_chain(&e)),
        // another evaluation writes into out_dir: BlockingIOError, as for a held lock
        EvalError::Lock(l @ LockError::Busy { .. }) => PyBlockingIOError::new_err(format_chain(&l)),
        EvalError::Lock(l) => PyOSError::new_err(format_chain(&l)),
        EvalError::Job(j) => job_err(j),
        EvalError::Write { .. } => PyOSError::new_err(format_chain(&e)),
        EvalError::NotEmpty { .. } => value_err(format_chain(&e)),
    }
}

fn parse_shard(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Option<Shard>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(None);
    };
    if let Ok(s) = obj.cast::<PyString>() {
        return s
            .to_string()
            .parse::<Shard>()
            .map(Some)
            .map_err(|e| value_err(format!("shard {e}")));
    }
    let (index, count): (usize, usize) = obj
        .extract()
        .map_err(|_| value_err("shard must be \"i/N\" or a tuple (i, N)"))?;
    format!("{index}/{count}")
        .parse::<Shard>()
        .map(Some)
        .map_err(|e| value_err(format!("shard {e}")))
}

fn records_from_py(records: &Bound<'_, PyAny>) -> PyResult<Vec<EpisodeRecord>> {
    serde_json::from_value(from_py(records)?).map_err(|e| {
        value_err(format!(
            "records must be a list of the dicts evaluate/read_results return: {e}"
        ))
    })
}

/// Runs an episode set and returns the records written in this run (dicts).
///
/// episodes: an episode set file (native `episodes.json`, or a Habitat ObjectNav split
/// `.json`/`.json.gz` or folder; Habitat scene ids resolve against `scenes_dir`). out_dir:
/// where `results.jsonl` (and `logs/` with write_logs) go; with resume, episodes already
/// recorded there are skipped. mllm / llm: as in run_episode (None, an endpoint, or a Python
/// callable; callables are called from every worker thread). variant: the configuration's
/// label in the records. repeats: runs per episode. workers: threads. shard: "i/N" or (i, N)
/// to run every N-th job from i. The success protocol is an agent option (success="habitat"
/// or "pixnav", or success_distance=D); without one, the set's default (habitat on Habitat
/// datasets, pixnav on native sets).
/// num_episode_sample / habitat_seed / habitat_file_order: Habitat's iterator options.
/// out_dir is locked for the run: another evaluation writing there raises BlockingIOError at
/// once, naming its pid, host and start time.
/// progress: a callable receiving a dict after each episode (done, total, skipped,
/// success_rate, spl, elapsed_seconds, eta_seconds, last). **options: the agent options of
/// run_episode (views, memory, memory_policy, one_step, max_steps, rig_360, success,
/// success_distance, sliding, prompts, on_model_failure: "skip", "retry:N" or "abort", where
/// an aborted episode is an error record naming the failed call; goal_steps, approach_steps,
/// forward_steps, stop_distance, max_goal). Each record's
/// model_failures counts failed, repaired and retried calls and parse and decision fallbacks.
/// ablation: presets as in `panonav eval --ablation` ("views", "decoupling", "memory"; a
/// comma-separated str or a list): the full method and one configuration per preset, each
/// labelled in the records' variant; a configuration the backends cannot run is skipped with a
/// warning. deadlock_test: the Deadlock Avoidance Test (the memory ablation), with 10 repeats
/// unless repeats is given (repeats: runs per episode, default 1). The progress dict names its
/// configuration in "variant".
#[pyfunction]
#[pyo3(signature = (episodes, out_dir, *, mllm=None, llm=None, variant="default", repeats=None,
    workers=1, shard=None, write_logs=false, resume=true,
    escape_radius=2.0, cell=0.05, navmesh=None, scenes_dir=None, num_episode_sample=None, habitat_seed=100,
    habitat_file_order=false, ablation=None, deadlock_test=false, progress=None, **options))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    py: Python<'_>,
    episodes: PathBuf,
    out_dir: PathBuf,
    mllm: Option<&Bound<'_, PyAny>>,
    llm: Option<&Bound<'_, PyAny>>,
    variant: &str,
    repeats: Option<usize>,
    workers: usize,
    shard: Option<&Bound<'_, PyAny>>,
    write_logs: bool,
    resume: bool,
    escape_radius: f32,
    cell: f32,
    navmesh: Option<PathBuf>,
    scenes_dir: Option<PathBuf>,
    num_episode_sample: Option<usize>,
    habitat_seed: u64,
    habitat_file_order: bool,
    ablation: Option<&Bound<'_, PyAny>>,
    deadlock_test: bool,
    progress: Option<Py<PyAny>>,
    options: Option<&Bound<'_, PyDict>>,
) -> PyResult<Py<PyAny>> {
    let base = EvalOptions {
        run: run_options(options)?,
        variant: variant.to_string(),
        workers,
        shard: parse_shard(shard)?,
        out_dir,
        write_logs,
        resume,
        escape_radius,
        cell,
        navmesh: crate::convert::navmesh_choice(navmesh)?,
        ..Default::default()
    };
    let suite = EvalSuite::new(base, parse_ablations(ablation)?, deadlock_test, repeats);
    suite.base.validate().map_err(eval_err)?;
    let sampling = HabitatSampling {
        num_episode_sample,
        seed: habitat_seed,
        shuffle: !habitat_file_order,
        group_by_scene: !habitat_file_order,
    };
    let state = std::sync::Arc::new(CallbackState::default());
    let backends = Backends {
        mllm: backend_from_py(mllm, &state, "mllm")?,
        llm: backend_from_py(llm, &state, "llm")?,
    };
    let st = state.clone();
    let result = py.detach(move || -> PyResult<Vec<EpisodeRecord>> {
        let set = load_episode_set(&episodes, scenes_dir.as_deref(), &sampling).map_err(set_err)?;
        if set.episodes.is_empty() {
            return Err(value_err(format!("{} has no episodes", episodes.display())));
        }
        std::fs::create_dir_all(&suite.base.out_dir).map_err(|e| {
            PyOSError::new_err(format!(
                "cannot create {}: {e}",
                suite.base.out_dir.display()
            ))
        })?;
        let observer = PyProgress {
            callback: progress,
            state: &st,
        };
        suite
            .run(&set, &backends, &st.stop, &observer)
            .map_err(eval_err)
    });
    if let Some(e) = state.take_error() {
        return Err(e);
    }
    to_py(py, &result?)
}

/// `ablation=`: None, "views,memory" or a list of names.
fn parse_ablations(obj: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<Ablation>> {
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok(Vec::new());
    };
    let names: Vec<String> = match obj.cast::<PyString>() {
        Ok(s) => s.to_string().split(',').map(str::to_string).collect(),
        Err(_) => obj.extract().map_err(|_| {
            value_err("ablation must be a str such as \"views,memory\" or a list of names")
        })?,
    };
    names
        .iter()
        .map(|n| {
            n.parse::<Ablation>()
                .map_err(|e| value_err(format!("ablation: {e}")))
        })
        .collect()
}

/// The `progress=` callable of `evaluate`, called with a dict after each episode.
struct PyProgress<'a> {
    callback: Option<Py<PyAny>>,
    state: &'a CallbackState,
}

impl SuiteObserver for PyProgress<'_> {
    fn skipped(&self, v: &Variant, why: &str) {
        Python::attach(|py| {
            let msg = format!("skipping '{}': {why}", v.label);
            let warn = py
                .import("warnings")
                .and_then(|w| w.call_method1("warn", (msg,)));
            if let Err(e) = warn {
                self.state.fail(e);
            }
        })
    }

    fn progress(&self, v: &Variant, p: &EvalProgress) {
        Python::attach(|py| {
            if let Err(e) = py.check_signals() {
                self.state.fail(e);
                return;
            }
            let Some(cb) = &self.callback else { return };
            let call = || -> PyResult<()> {
                let d = PyDict::new(py);
                d.set_item("variant", &v.label)?;
                d.set_item("done", p.done)?;
                d.set_item("total", p.total)?;
                d.set_item("skipped", p.skipped)?;
                d.set_item("success_rate", p.success_rate)?;
                d.set_item("spl", p.spl)?;
                d.set_item("elapsed_seconds", p.elapsed_seconds)?;
                d.set_item("eta_seconds", p.eta_seconds)?;
                d.set_item("last", to_py(py, p.last)?)?;
                cb.bind(py).call1((d,))?;
                Ok(())
            };
            if let Err(e) = call() {
                self.state.fail(e);
            }
        })
    }
}

/// Merges results files or folders (shards) into one list of records (dicts): the last record
/// of each (variant, episode, repeat) wins.
#[pyfunction]
pub fn merge_results(py: Python<'_>, paths: Vec<PathBuf>) -> PyResult<Py<PyAny>> {
    let records = py
        .detach(|| eval::merge_results(&paths))
        .map_err(results_err)?;
    to_py(py, &records)
}

/// The records of a `results.jsonl` (or of a folder holding one), as dicts.
#[pyfunction]
pub fn read_results(py: Python<'_>, path: PathBuf) -> PyResult<Py<PyAny>> {
    let records = py
        .detach(|| eval::read_results(&path))
        .map_err(results_err)?;
    to_py(py, &records)
}

/// The summary table of records (dicts from evaluate/read_results/merge_results): overall and
/// per category (SR, SPL, DTS, escape rate, steps, model calls, tokens, time), as a dict; with
/// by="variant" grouped by configuration instead.
#[pyfunction]
#[pyo3(signature = (records, by="category"))]
pub fn summarize(py: Python<'_>, records: &Bound<'_, PyAny>, by: &str) -> PyResult<Py<PyAny>> {
    let records = records_from_py(records)?;
    let s = match by {
        "category" => eval::summarize(&records),
        "variant" => eval::summarize_by(&records, "configuration", |r| r.variant.clone()),
        other => {
            return Err(value_err(format!(
                "by = {other:?}: summarise by \"category\" or \"variant\""
            )))
        }
    };
    to_py(py, &s)
}

/// Generates an episode set of procedural houses into `out_dir` (houses under `scenes/`, the
/// set as `episodes.json`), as `panonav episodes gen`; returns the set's path. deadlock=True
/// writes the Deadlock Avoidance Test's deceptive episodes instead.
#[pyfunction]
#[pyo3(signature = (out_dir, *, seed=0, houses=1, episodes_per_house=5, min_distance=3.0,
    furnished=None, deadlock=false))]
#[allow(clippy::too_many_arguments)]
pub fn generate_episodes(
    py: Python<'_>,
    out_dir: PathBuf,
    seed: u64,
    houses: usize,
    episodes_per_house: usize,
    min_distance: f32,
    furnished: Option<PathBuf>,
    deadlock: bool,
) -> PyResult<String> {
    py.detach(move || {
        let spec = generate::SetSpec {
            seed,
            houses,
            episodes_per_house,
            furnished,
            min_distance,
            ..Default::default()
        };
        let (_, path) = generate::generate_into(&spec, deadlock, &out_dir).map_err(set_err)?;
        Ok(path.display().to_string())
    })
}
