//! The default of every option that the CLI (`src/cli.rs`), the library's option structs
//! ([`crate::setup::RunOptions`], [`crate::job::EpisodeJob`], [`crate::eval::EvalOptions`]) and
//! the Python wheel share, defined once. The CLI's flags take their `default_value_t` from here;
//! the wheel exports them as `panonav.DEFAULTS`, and its tests check its signatures and stubs
//! against that dict.

/// Navigable-grid cell size (m).
pub const CELL: f32 = panonav_sim::NavGridOptions::DEFAULT_CELL_SIZE;
/// Memory queue capacity n.
pub const MEMORY: usize = panonav_memory::DEFAULT_CAPACITY;
/// When memory enters the decision (the paper's: when the queue is full).
pub const MEMORY_POLICY: panonav_memory::MemoryPolicy = panonav_memory::MemoryPolicy::WhenFull;
/// Step budget of an episode.
pub const MAX_STEPS: usize = crate::episode::DEFAULT_MAX_STEPS;
/// Views per panorama (the paper's six).
pub const VIEWS: u8 = 6;
/// The object category `run` looks for.
pub const TARGET: &str = "sofa";
/// Minimum geodesic distance (m) of a random start from the goal.
pub const MIN_DISTANCE: f32 = 3.0;
/// Escape Rate radius (m) where the start is in no annotated room.
pub const ESCAPE_RADIUS: f32 = 2.0;
/// Habitat's `habitat.seed` for the episode sampling and order.
pub const HABITAT_SEED: u64 = 100;
/// Runs per episode of the Deadlock Avoidance Test (unless repeats are given).
pub const DEADLOCK_REPEATS: usize = 10;
/// Runs per episode otherwise.
pub const REPEATS: usize = 1;
/// Worker threads of an evaluation.
pub const WORKERS: usize = 1;
/// The results folder of `eval`.
pub const OUT_DIR: &str = "eval-results";
/// The label of a configuration evaluated without ablations.
pub const VARIANT: &str = "default";

/// The defaults above by the option names of the wheel (`panonav.DEFAULTS`).
pub fn table() -> Vec<(&'static str, serde_json::Value)> {
    use serde_json::json;
    // an f32 as the decimal it was written as (0.05, not 0.05000000074505806)
    let f = |x: f32| json!(x.to_string().parse::<f64>().unwrap_or(f64::NAN));
    let c = crate::controller::ControllerConfig::default();
    vec![
        ("cell", f(CELL)),
        ("memory", json!(MEMORY)),
        ("memory_policy", json!(MEMORY_POLICY.as_str())),
        ("max_steps", json!(MAX_STEPS)),
        ("views", json!(VIEWS)),
        ("target", json!(TARGET)),
        ("min_distance", f(MIN_DISTANCE)),
        ("escape_radius", f(ESCAPE_RADIUS)),
        ("habitat_seed", json!(HABITAT_SEED)),
        ("workers", json!(WORKERS)),
        ("variant", json!(VARIANT)),
        ("goal_steps", json!(c.goal_steps)),
        ("approach_steps", json!(c.approach_steps)),
        ("forward_steps", json!(c.forward_steps)),
        ("stop_distance", f(c.stop_distance_m)),
        ("max_goal", f(c.max_goal_m)),
    ]
}
