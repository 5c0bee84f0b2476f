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
/// Step budget of an episode (Habitat ObjectNav's 500).
pub const MAX_STEPS: usize = 500;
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
/// What a model call that still fails after its repair retry does: `skip` (its part is left
/// out of the parse, or the decision falls back), `retry:N` or `abort`.
pub const ON_MODEL_FAILURE: &str = "skip";
/// Largest horizontal side (m) a navigable grid may cover.
pub const MAX_EXTENT: f32 = panonav_sim::GridLimits::DEFAULT_MAX_EXTENT;

// The controller's budgets (`crate::controller::ControllerConfig`).

/// Motions per floor goal. PixNav's released policy (`Policy_Agent.step`, Pixel-Navigator)
/// keeps a 64-frame history but ends a pixel goal after 32 predictions (`early_stop`); this
/// budget is PanoNav's own, 64 motions, chosen on the generated houses.
pub const GOAL_STEPS: usize = 64;
/// An approach that has not stopped after this many motions (going round furniture that
/// hides the target) gives the decision back: a new panorama from there does better.
pub const APPROACH_STEPS: usize = 24;
/// Forward steps towards a view that shows no free floor.
pub const FORWARD_STEPS: usize = 6;
/// 0.6 m from the front of the object: inside Habitat's 1.0 m view-point radius with room for
/// the estimate's error.
pub const STOP_DISTANCE: f32 = 0.6;
/// Exploration goals are brought in to 2.5 m (about ten steps): tried at 2, 2.5, 3, 4 and 6 m
/// on the 60-episode generated set, 2.5 m gave the best SPL (see the README's controller
/// section for the figures and the held-out set).
pub const MAX_GOAL: f32 = 2.5;

/// The defaults above by the option names of the wheel (`panonav.DEFAULTS`).
pub fn table() -> Vec<(&'static str, serde_json::Value)> {
    use serde_json::json;
    // an f32 as the decimal it was written as (0.05, not 0.05000000074505806)
    let f = |x: f32| json!(x.to_string().parse::<f64>().unwrap_or(f64::NAN));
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
        ("goal_steps", json!(GOAL_STEPS)),
        ("approach_steps", json!(APPROACH_STEPS)),
        ("forward_steps", json!(FORWARD_STEPS)),
        ("stop_distance", f(STOP_DISTANCE)),
        ("max_goal", f(MAX_GOAL)),
    ]
}
