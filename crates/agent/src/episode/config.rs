//! What an episode runs with and what it reports: [`EpisodeConfig`] (target, views, memory,
//! decision mode, budgets, controller, logging), [`EpisodeReport`] (metrics under their
//! protocol, model use, the path) and the log's `episode` metadata record.

use super::decide::{Decider, DecisionMode};
use super::failures::{ModelFailureCounts, OnModelFailure};
use crate::client::ImageFormat;
use crate::controller::ControllerConfig;
use panonav_memory::MemoryPolicy;
use panonav_panorama::parser::SceneParser;
use panonav_panorama::DotGrid;
use panonav_sim::render::ViewLayout;
use panonav_sim::{AgentState, EpisodeMetrics, Simulator, SuccessCriterion};
use std::collections::BTreeMap;

/// Options of one episode.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeConfig {
    pub target: String,
    pub layout: ViewLayout,
    pub memory_capacity: usize,
    pub memory_policy: MemoryPolicy,
    pub mode: DecisionMode,
    /// Step budget (every action counts, panorama turns included unless `rig_360`).
    pub max_steps: usize,
    /// The motion controller's budgets and stop distance.
    pub controller: ControllerConfig,
    /// The camera rig sees 360° at once: panorama capture costs no turns.
    pub rig_360: bool,
    pub grid: DotGrid,
    /// Format of the logged views and dot images: PNG (lossless; small and fast for rendered
    /// views) or JPEG with `jpeg_quality`.
    pub log_image_format: ImageFormat,
    /// JPEG quality of the logged images when `log_image_format` is JPEG.
    pub jpeg_quality: u8,
    /// What a failed model call does. The loop applies `Abort`; the re-asks of `Retry(N)` are
    /// the parser's and decider's ([`crate::setup::build_agent`] gives them N).
    pub on_model_failure: OnModelFailure,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            target: crate::defaults::TARGET.into(),
            layout: ViewLayout::Full(crate::defaults::VIEWS),
            memory_capacity: crate::defaults::MEMORY,
            memory_policy: crate::defaults::MEMORY_POLICY,
            mode: DecisionMode::Decoupled,
            max_steps: crate::defaults::MAX_STEPS,
            controller: ControllerConfig::default(),
            rig_360: false,
            grid: DotGrid::default(),
            log_image_format: ImageFormat::Png,
            jpeg_quality: 80,
            on_model_failure: OnModelFailure::Skip,
        }
    }
}

/// What happened, for the summary and `--json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EpisodeReport {
    pub target: String,
    /// The success protocol the metrics were measured under.
    pub protocol: Option<SuccessCriterion>,
    pub metrics: EpisodeMetrics,
    pub decisions: usize,
    /// Steps spent turning to capture panoramas (0 with a 360° rig).
    pub capture_turns: usize,
    /// Decisions whose motion the controller found blocked or going nowhere (reported to the
    /// next decision).
    pub stuck_moves: usize,
    /// Decisions that were the decider's fallback (= `model_failures.decision_fallbacks`).
    pub fallbacks: usize,
    /// Failed, repaired and retried model calls, parse and decision fallbacks.
    pub model_failures: ModelFailureCounts,
    /// Set when `--on-model-failure abort` ended the episode: the failed call and its error.
    pub aborted: Option<String>,
    pub interrupted: bool,
    pub wall_seconds: f64,
    pub model_seconds: f64,
    pub model_calls: usize,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    pub parser: String,
    pub decider: String,
    pub renderer: String,
    pub start: AgentState,
    pub trajectory: Vec<[f32; 3]>,
    pub decision_points: Vec<[f32; 3]>,
}

/// The `episode` metadata record of a log: scene source, target, parser, decider, the config,
/// start and embodiment as JSON, and the navigable grid's cell size and floor height (what
/// [`crate::plot::plot_episode`] needs to rebuild the map), and the goal's boxes and view
/// points (`goal`, a [`crate::plot::PlotGoal`]). Call after `reset`.
pub fn episode_metadata(
    sim: &Simulator,
    config: &EpisodeConfig,
    parser: &dyn SceneParser,
    decider: &dyn Decider,
) -> BTreeMap<String, String> {
    let mut md = BTreeMap::new();
    md.insert("scene".into(), sim.scene.source.display().to_string());
    md.insert("target".into(), config.target.clone());
    md.insert("parser".into(), parser.name());
    md.insert("decider".into(), decider.name());
    // these types always serialise
    let json = |r: Result<String, serde_json::Error>| r.unwrap_or_default();
    md.insert("config".into(), json(serde_json::to_string(config)));
    md.insert(
        "start".into(),
        json(serde_json::to_string(sim.start_state())),
    );
    md.insert(
        "embodiment".into(),
        json(serde_json::to_string(&sim.embodiment)),
    );
    md.insert("cell_size".into(), sim.grid.cell_size.to_string());
    md.insert("surface".into(), json(serde_json::to_string(&sim.surface)));
    md.insert("floor_y".into(), sim.start_state().position.y.to_string());
    // the goal's boxes and view points, for figures (`panonav plot`, `eval report`)
    if let Some(goal) = sim.goal() {
        md.insert(
            "goal".into(),
            json(serde_json::to_string(&crate::plot::PlotGoal::of(goal))),
        );
    }
    md
}
