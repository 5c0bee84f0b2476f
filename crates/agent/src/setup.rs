//! From run options to the pieces of an episode: the scene parser, the decider and the episode
//! config. The CLI (`panonav run`, `panonav eval`) and the Python wheel build their agents here,
//! so the same options mean the same agent everywhere.

use crate::client::{AgentModelsConfig, ModelConfig, OpenAiClient};
use crate::episode::{
    Decider, DecisionMode, EpisodeConfig, HeuristicPlanner, LlmDecider, OnModelFailure,
};
use crate::stop::Cancel;
use crate::AgentError;
use nalgebra::Point3;
use panonav_memory::MemoryPolicy;
use panonav_panorama::parser::{GroundTruthParser, MllmParser, SceneParser};
use panonav_panorama::prompts::PromptSet;
use panonav_panorama::{ChatModel, DotGrid};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::ViewLayout;
use panonav_sim::scene::UpAxis;
use panonav_sim::{
    load_scene, CameraIntrinsics, Embodiment, LoadOptions, Renderer, Scene, SceneError, Simulator,
    SuccessCriterion, SuccessProtocol,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The options of `panonav run` that shape the agent and the episode (not the scene or the
/// start). Deserialises from JSON/TOML with every field optional.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunOptions {
    /// Views per panorama: 6 (the paper) or 3 (left, ahead, right: the ablation).
    pub views: u8,
    /// Memory queue capacity n.
    pub memory: usize,
    pub memory_policy: MemoryPolicy,
    /// Decide straight from the images (needs an MLLM).
    pub one_step: bool,
    /// Step budget; panorama turns count unless `rig_360`.
    pub max_steps: usize,
    pub rig_360: bool,
    /// The success protocol by name (habitat: 0.1 m, pixnav: 1.0 m geodesic to a view point);
    /// `None` (and no `success_distance`): the episode set's default (habitat on Habitat
    /// datasets, pixnav on native sets and for `run`).
    pub success: Option<SuccessProtocol>,
    /// A success distance (m), geodesic to a view point (the `custom` protocol); exclusive
    /// with `success`.
    pub success_distance: Option<f32>,
    /// Slide along obstacles on a blocked move (Habitat's `allow_sliding`, on in Habitat's
    /// default config and in PixNav's evaluation); off: a blocked move stops at contact.
    pub sliding: bool,
    /// Folder of prompt overrides.
    pub prompts: Option<PathBuf>,
    /// What a failed model call does: `skip` (the default: its part is left out, counted and
    /// logged), `retry:N` (asked again up to N more times, then skipped) or `abort` (the
    /// episode ends at the failure). Written as that string in JSON/TOML.
    pub on_model_failure: OnModelFailure,
    /// The controller's motions per exploration goal (PixNav's 64 per pixel goal).
    pub goal_steps: usize,
    /// The controller's motions per approach to a found target.
    pub approach_steps: usize,
    /// Forward steps towards a view that shows no free floor.
    pub forward_steps: usize,
    /// Stop this near the target's floor point (m).
    pub stop_distance: f32,
    /// Exploration goals are brought in to this distance (m).
    pub max_goal: f32,
}

impl Default for RunOptions {
    fn default() -> Self {
        let c = EpisodeConfig::default();
        Self {
            views: crate::defaults::VIEWS,
            memory: c.memory_capacity,
            memory_policy: c.memory_policy,
            one_step: false,
            max_steps: c.max_steps,
            rig_360: c.rig_360,
            success: None,
            success_distance: None,
            sliding: false,
            prompts: None,
            on_model_failure: OnModelFailure::Skip,
            goal_steps: c.controller.goal_steps,
            approach_steps: c.controller.approach_steps,
            forward_steps: c.controller.forward_steps,
            stop_distance: c.controller.stop_distance_m,
            max_goal: c.controller.max_goal_m,
        }
    }
}

impl RunOptions {
    /// The panorama layout of `views`.
    pub fn layout(&self) -> Result<ViewLayout, AgentError> {
        match self.views {
            6 => Ok(ViewLayout::Full(6)),
            3 => Ok(ViewLayout::ForwardThree),
            n => Err(AgentError::Config(format!(
                "views = {n}: use 6 (panorama) or 3 (left, ahead, right)"
            ))),
        }
    }

    pub fn mode(&self) -> DecisionMode {
        if self.one_step {
            DecisionMode::OneStep
        } else {
            DecisionMode::Decoupled
        }
    }

    /// The success criterion: `success_distance` (custom) or the named protocol when set,
    /// else `fallback` (the episode set's default).
    pub fn criterion(&self, fallback: SuccessCriterion) -> SuccessCriterion {
        match (self.success_distance, self.success) {
            (Some(d), _) => SuccessCriterion::custom(d),
            (None, Some(SuccessProtocol::Habitat)) => SuccessCriterion::habitat(),
            (None, Some(SuccessProtocol::Pixnav)) => SuccessCriterion::pixnav(),
            (None, Some(SuccessProtocol::Custom)) | (None, None) => fallback,
        }
    }

    /// `base` with the options' motion settings (sliding).
    pub fn embodiment(&self, base: Embodiment) -> Embodiment {
        Embodiment {
            allow_sliding: self.sliding,
            ..base
        }
    }

    /// Checks every numeric option against its range ([`crate::limits`], the CLI's flags check
    /// the same): views 6 or 3, memory, max_steps, success_distance.
    pub fn validate(&self) -> Result<(), AgentError> {
        use crate::limits::{self, named};
        if self.memory == 0 {
            return Err(AgentError::Config(
                "memory = 0: the memory queue holds at least one summary; use \
                 memory_policy = never (--memory-policy never) for a memory-less agent"
                    .into(),
            ));
        }
        let ok = |r: Result<(), crate::limits::LimitError>| r.map_err(AgentError::Option);
        ok(named(
            "views",
            self.views,
            limits::agent_views(self.views as u64).map(drop),
        ))?;
        ok(named(
            "memory",
            self.memory,
            limits::MEMORY.check(self.memory as u64).map(drop),
        ))?;
        ok(named(
            "max_steps",
            self.max_steps,
            limits::MAX_STEPS.check(self.max_steps as u64).map(drop),
        ))?;
        for (name, v) in [
            ("goal_steps", self.goal_steps),
            ("approach_steps", self.approach_steps),
        ] {
            ok(named(name, v, limits::GOAL_STEPS.check(v as u64).map(drop)))?;
        }
        ok(named(
            "forward_steps",
            self.forward_steps,
            limits::FORWARD_STEPS
                .check(self.forward_steps as u64)
                .map(drop),
        ))?;
        ok(named(
            "stop_distance",
            self.stop_distance,
            limits::STOP_DISTANCE.check(self.stop_distance).map(drop),
        ))?;
        ok(named(
            "max_goal",
            self.max_goal,
            limits::MAX_GOAL.check(self.max_goal).map(drop),
        ))?;
        if self.success.is_some() && self.success_distance.is_some() {
            return Err(AgentError::Config(
                "both a success protocol and a success distance are given: use --success \
                 habitat|pixnav or --success-distance D, not both"
                    .into(),
            ));
        }
        if self.success == Some(SuccessProtocol::Custom) {
            return Err(AgentError::Config(
                "success = custom needs a distance: give success_distance (--success-distance D) \
                 instead"
                    .into(),
            ));
        }
        if let Some(d) = self.success_distance {
            ok(named(
                "success_distance",
                d,
                limits::SUCCESS_DISTANCE.check(d).map(drop),
            ))?;
        }
        Ok(())
    }

    /// The episode config for `target`.
    pub fn episode_config(&self, target: &str) -> Result<EpisodeConfig, AgentError> {
        self.validate()?;
        Ok(EpisodeConfig {
            target: target.to_string(),
            layout: self.layout()?,
            memory_capacity: self.memory,
            memory_policy: self.memory_policy,
            mode: self.mode(),
            max_steps: self.max_steps,
            rig_360: self.rig_360,
            grid: DotGrid::default(),
            on_model_failure: self.on_model_failure,
            controller: self.controller(),
            ..Default::default()
        })
    }

    /// The controller's budgets and distances from these options.
    pub fn controller(&self) -> crate::controller::ControllerConfig {
        crate::controller::ControllerConfig {
            goal_steps: self.goal_steps,
            approach_steps: self.approach_steps,
            forward_steps: self.forward_steps,
            stop_distance_m: self.stop_distance,
            max_goal_m: self.max_goal,
            ..Default::default()
        }
    }

    fn prompt_set(&self) -> Result<PromptSet, AgentError> {
        match &self.prompts {
            Some(d) => Ok(PromptSet::load_dir(d)?),
            None => Ok(PromptSet::builtin()),
        }
    }
}

/// The chat models an agent may use: a multimodal one for parsing (and one-step decisions) and
/// a text one for decisions. Either may be missing; with neither the offline default runs.
#[derive(Clone, Default)]
pub struct Backends {
    pub mllm: Option<Arc<dyn ChatModel>>,
    pub llm: Option<Arc<dyn ChatModel>>,
}

impl std::fmt::Debug for Backends {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Backends")
            .field("mllm", &self.mllm.as_ref().map(|m| m.name()))
            .field("llm", &self.llm.as_ref().map(|m| m.name()))
            .finish()
    }
}

impl Backends {
    /// OpenAI-compatible clients for the configured endpoints.
    pub fn from_config(cfg: &AgentModelsConfig) -> Result<Self, AgentError> {
        Self::make(cfg, None)
    }

    /// [`Self::from_config`] with clients that observe `cancel` (a [`crate::Stop`]'s "now"):
    /// their calls end with `ModelError::Interrupted` within a poll of it.
    pub fn from_config_cancellable(
        cfg: &AgentModelsConfig,
        cancel: Cancel,
    ) -> Result<Self, AgentError> {
        Self::make(cfg, Some(cancel))
    }

    fn make(cfg: &AgentModelsConfig, cancel: Option<Cancel>) -> Result<Self, AgentError> {
        let make = |c: &Option<ModelConfig>| -> Result<Option<Arc<dyn ChatModel>>, AgentError> {
            match c {
                Some(c) => {
                    let mut client = OpenAiClient::new(c.clone())?;
                    if let Some(cancel) = &cancel {
                        client = client.with_cancel(cancel.clone());
                    }
                    Ok(Some(Arc::new(client) as Arc<dyn ChatModel>))
                }
                None => Ok(None),
            }
        };
        Ok(Self {
            mllm: make(&cfg.mllm)?,
            llm: make(&cfg.llm)?,
        })
    }

    /// No model at all: the offline default (ground-truth parser, heuristic planner).
    pub fn is_offline(&self) -> bool {
        self.mllm.is_none() && self.llm.is_none()
    }
}

/// What an episode runs with.
pub struct AgentParts {
    pub parser: Box<dyn SceneParser>,
    pub decider: Box<dyn Decider>,
    pub config: EpisodeConfig,
}

/// Builds the parser and the decider for `options` from `backends`: the MLLM parser when there
/// is a multimodal model (else the ground-truth parser), the LLM decider when there is a
/// decision model (the MLLM for one-step decisions), else the heuristic planner.
pub fn build_agent(
    options: &RunOptions,
    backends: &Backends,
    target: &str,
) -> Result<AgentParts, AgentError> {
    let config = options.episode_config(target)?;
    let prompts = options.prompt_set()?;
    let parser: Box<dyn SceneParser> = match &backends.mllm {
        Some(m) => Box::new(
            MllmParser::new(m.clone())
                .with_grid(config.grid)
                .with_prompts(prompts.clone())
                .with_retries(options.on_model_failure.retries()),
        ),
        None => Box::new(GroundTruthParser::default()),
    };
    let mode = options.mode();
    let llm_decider = |model: &Arc<dyn ChatModel>| -> Box<dyn Decider> {
        Box::new(LlmDecider {
            model: model.clone(),
            prompts: prompts.clone(),
            mode,
            grid: config.grid,
            retries: options.on_model_failure.retries(),
        })
    };
    let decider = match (mode, &backends.llm, &backends.mllm) {
        (DecisionMode::OneStep, _, Some(m)) => llm_decider(m),
        (DecisionMode::OneStep, _, None) => {
            return Err(AgentError::Config(
                "one-step decisions need a multimodal model: configure an MLLM \
                 (--mllm-url or [mllm] in --config)"
                    .into(),
            ))
        }
        (_, Some(l), _) => llm_decider(l),
        _ => Box::new(HeuristicPlanner::default()),
    };
    Ok(AgentParts {
        parser,
        decider,
        config,
    })
}

/// One renderer for `scene` with the camera of `embodiment` (one device and one upload per
/// scene).
pub fn make_renderer(scene: &Scene, embodiment: &Embodiment) -> Result<Renderer, AgentError> {
    Renderer::new(
        scene,
        CameraIntrinsics {
            width: embodiment.image_width,
            height: embodiment.image_height,
            hfov_deg: embodiment.hfov_deg,
        },
    )
    .map_err(AgentError::from)
}

/// The scene of a command or call: the file at `path` (`z_up` for Z-up files), or the bundled
/// generated house (seed 0, 4 rooms) without one. Also returns the floor height to build the
/// navigable grid at: 0 for the bundled house, `None` (estimate it) for files.
pub fn load_scene_source(
    path: Option<&Path>,
    z_up: bool,
) -> Result<(Arc<Scene>, Option<f32>), SceneError> {
    match path {
        Some(p) => {
            let options = LoadOptions {
                up_axis: UpAxis::of(z_up),
                ..Default::default()
            };
            Ok((Arc::new(load_scene(p, &options)?), None))
        }
        None => Ok((Arc::new(generate_house(&HouseSpec::default())?), Some(0.0))),
    }
}

/// The floor height under (x, z): the ground of the nearest navigable cell within 0.5 m, else 0
/// (how `--start x,z` and `--at x,z` are put on the floor).
pub fn floor_at(sim: &Simulator, x: f32, z: f32) -> f32 {
    sim.grid
        .nearest_free(&Point3::new(x, 0.0, z), 0.5)
        .map(|c| sim.grid.ground[c])
        .unwrap_or(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_options_are_config_errors_that_say_what_to_use() {
        let zero = RunOptions {
            memory: 0,
            ..Default::default()
        };
        let e = build_agent(&zero, &Backends::default(), "sofa")
            .err()
            .unwrap();
        assert!(e.to_string().contains("memory-policy never"), "{e}");
        let four = RunOptions {
            views: 4,
            ..Default::default()
        };
        let e = build_agent(&four, &Backends::default(), "sofa")
            .err()
            .unwrap();
        assert!(panonav_sim::format_chain(&e).contains("use 6"), "{e}");
        let one_step = RunOptions {
            one_step: true,
            ..Default::default()
        };
        let e = build_agent(&one_step, &Backends::default(), "sofa")
            .err()
            .unwrap();
        assert!(e.to_string().contains("multimodal"), "{e}");
        // the defaults build the offline agent
        let ok = build_agent(&RunOptions::default(), &Backends::default(), "sofa").unwrap();
        assert!(ok.parser.needs_ground_truth());
        assert_eq!(ok.config.memory_capacity, 5);
    }
}
