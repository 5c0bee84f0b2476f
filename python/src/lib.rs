//! The native module `panonav._panonav` of the panonav wheel: episodes with the CLI's options
//! (`run_episode`), Python callables as the multimodal and decision models (`ModelRequest`),
//! the simulator step by step (`Simulator`), the dot matrix and the memory queue, and episode-set
//! evaluation (`evaluate`, `merge_results`). The pure-Python
//! package `panonav` re-exports it; see python/README.md. Log records go to Python's `logging`
//! (pyo3-log).

mod convert;
mod episode;
mod errors;
mod eval;
mod images;
mod memory;
mod model;
mod simulator;

use pyo3::prelude::*;

#[pymodule]
fn _panonav(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    // the agent's events (retries, fallbacks, slow model calls) and its dependencies' `log`
    // records go to Python's logging (loggers named after the Rust modules, e.g.
    // "panonav_agent.client.http")
    pyo3_log::init();
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(episode::run_episode, m)?)?;
    m.add_function(wrap_pyfunction!(images::dot_matrix, m)?)?;
    m.add_function(wrap_pyfunction!(eval::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(eval::merge_results, m)?)?;
    m.add_function(wrap_pyfunction!(eval::read_results, m)?)?;
    m.add_function(wrap_pyfunction!(eval::summarize, m)?)?;
    m.add_function(wrap_pyfunction!(eval::generate_episodes, m)?)?;
    m.add_class::<model::ModelRequest>()?;
    m.add_class::<simulator::PySimulator>()?;
    m.add_class::<memory::PyMemoryQueue>()?;
    m.add("SceneError", py.get_type::<errors::SceneError>())?;
    // the defaults the CLI's flags and these functions share (panonav_agent::defaults)
    let defaults: serde_json::Map<String, serde_json::Value> = panonav_agent::defaults::table()
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    m.add("DEFAULTS", convert::to_py(py, &defaults)?)?;
    m.add("RenderError", py.get_type::<errors::RenderError>())?;
    m.add(
        "ACTIONS",
        vec![
            "move_ahead",
            "turn_left",
            "turn_right",
            "look_up",
            "look_down",
            "stop",
        ],
    )?;
    Ok(())
}
