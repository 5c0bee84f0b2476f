//! Every command-line definition of `panonav`, in one place.

use clap::{Args, Parser, Subcommand};
use panonav_sim::GridLimits;
use std::path::PathBuf;

/// PanoNav: mapless, RGB-only, zero-shot object navigation.
///
/// Loads a mesh scene, renders six views per step, parses them into local descriptions and a
/// global summary, keeps a bounded memory of past places, decides a direction, moves with
/// collision-checked discrete actions and reports SR/SPL. With no model endpoint configured the
/// offline default runs (ground-truth parser + heuristic planner), so every command works.
#[derive(Parser, Debug)]
#[command(name = "panonav", version, about, long_about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run one navigation episode and print success, SPL and the rest.
    Run(RunArgs),
    /// Generate or inspect scenes.
    #[command(subcommand)]
    Scene(SceneCommand),
    /// Apply actions to an agent and print pose, collision and geodesic distance after each.
    Sim(SimArgs),
    /// Render the views at a pose to image files.
    Render(RenderArgs),
    /// Draw the SCAFFOLD dot matrix over an image.
    Dots(DotsArgs),
    /// Top-down map of an episode log: navigable area, path, start, target, decision points.
    Plot(PlotArgs),
    /// Make episode sets on generated houses, or convert a set to Habitat's format.
    #[command(subcommand)]
    Episodes(EpisodesCommand),
    /// Evaluate an episode set: `panonav eval EPISODES [options]`, or `eval merge`, `eval report`.
    Eval(EvalCommand),
}

#[derive(Subcommand, Debug)]
pub enum EpisodesCommand {
    /// Generate seeded houses and episodes into a folder (OUT/episodes.json, OUT/scenes/).
    Gen {
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Procedural houses (4, 5, 6, 4, ... rooms).
        #[arg(long, default_value_t = 5)]
        houses: usize,
        #[arg(long, default_value_t = 10)]
        episodes_per_house: usize,
        /// Add one house furnished with the GLB furniture in this folder.
        #[arg(long, value_name = "DIR")]
        furnished: Option<PathBuf>,
        /// Minimum geodesic start-to-goal distance (m).
        #[arg(long, default_value_t = 3.0)]
        min_distance: f32,
        /// Make the Deadlock Avoidance Test's deceptive episodes instead (5 episodes: start in
        /// the room where the target usually is but is not, or at the house's boundary).
        #[arg(long)]
        deadlock: bool,
        /// Also write the set in Habitat's ObjectNav format into this folder.
        #[arg(long, value_name = "DIR")]
        habitat: Option<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Write an episode set in Habitat's ObjectNav format (SPLIT.json.gz + content/).
    ToHabitat {
        episodes: PathBuf,
        /// Scene ids are written relative to this folder [default: the set's folder].
        #[arg(long)]
        scenes_dir: Option<PathBuf>,
        #[arg(long, default_value = "val")]
        split: String,
        #[arg(short, long)]
        output: PathBuf,
    },
}

#[derive(Args, Debug)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct EvalCommand {
    #[command(subcommand)]
    pub sub: Option<EvalSub>,
    #[command(flatten)]
    pub run: EvalRunArgs,
}

#[derive(Subcommand, Debug)]
pub enum EvalSub {
    /// Combine the results of shards (files or folders) into one folder with its summary.
    Merge {
        #[arg(required = true)]
        inputs: Vec<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// A Markdown report of a results folder: tables and a trajectory figure per episode.
    Report {
        results: PathBuf,
        #[arg(short, long)]
        output: PathBuf,
    },
}

#[derive(Args, Debug)]
pub struct EvalRunArgs {
    /// The episode set: a PanoNav episodes.json, or a Habitat ObjectNav split (.json.gz, or its
    /// folder with content/).
    #[arg(required = true)]
    pub episodes: Option<PathBuf>,
    /// Where results.jsonl, summary.{json,csv} and logs/ go.
    #[arg(long, default_value = "eval-results")]
    pub out: PathBuf,
    /// Worker threads (each renders and steps its own episodes).
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Run only shard i of N (0-based), e.g. --shard 0/4; merge with `panonav eval merge`.
    #[arg(long, value_name = "i/N")]
    pub shard: Option<String>,
    /// Runs per episode (repeat r starts turned by r·360°/R).
    #[arg(long, default_value_t = 1)]
    pub repeats: usize,
    /// Write one MCAP log per episode under OUT/logs/.
    #[arg(long)]
    pub logs: bool,
    /// Rerun episodes that already have a record (default: skip them, i.e. resume).
    #[arg(long)]
    pub no_resume: bool,
    /// Ablation presets, comma-separated: views, decoupling, memory (each adds a variant with
    /// that component taken out, beside the full method).
    #[arg(long, value_delimiter = ',')]
    pub ablation: Vec<String>,
    /// The Deadlock Avoidance Test: memory on vs off, 10 repeats unless --repeats is given.
    #[arg(long)]
    pub deadlock_test: bool,
    /// An escape is unsuccessful if the agent ends within this distance (m) of its start.
    #[arg(long, default_value_t = 2.0)]
    pub escape_radius: f32,
    /// Habitat's strict success: stop within 0.1 m of a goal view point.
    #[arg(long)]
    pub habitat_success: bool,
    /// Folder that Habitat scene ids are relative to [default: the split's folder].
    #[arg(long)]
    pub scenes_dir: Option<PathBuf>,
    /// Habitat's num_episode_sample: evaluate this many episodes, chosen as Habitat does.
    #[arg(long)]
    pub num_episode_sample: Option<usize>,
    /// Habitat's seed (habitat.seed) for the episode sampling and order.
    #[arg(long, default_value_t = 100)]
    pub habitat_seed: u64,
    /// Keep Habitat's file order (no shuffle, no grouping by scene).
    #[arg(long)]
    pub habitat_file_order: bool,
    /// Largest horizontal side (m) of a scene's navigable grid (see `run --help`).
    #[arg(long, default_value_t = GridLimits::DEFAULT_MAX_EXTENT)]
    pub max_extent: f32,
    /// Navigable-grid cell size (m).
    #[arg(long, default_value_t = 0.05)]
    pub cell: f32,
    #[command(flatten)]
    pub agent: AgentArgs,
    /// No progress line.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// An episode log written by `panonav run --log`.
    pub log: PathBuf,
    /// The PNG to write.
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args, Debug, Clone)]
pub struct SceneSource {
    /// A .glb/.gltf scene. Without it: the bundled generated house (seed 0, 4 rooms).
    pub scene: Option<PathBuf>,
    /// The scene file is Z-up (rotated so that +Z becomes +Y).
    #[arg(long)]
    pub z_up: bool,
    /// Largest horizontal side (m) the navigable grid may cover; isolated outlier vertices
    /// beyond it are left out with a warning, a larger scene is an error.
    #[arg(long, default_value_t = GridLimits::DEFAULT_MAX_EXTENT)]
    pub max_extent: f32,
    /// Navigable-grid cell size (m).
    #[arg(long, default_value_t = 0.05)]
    pub cell: f32,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub source: SceneSource,
    /// The object category to find (synonyms work: couch = sofa, television = tv).
    #[arg(long, default_value = "sofa")]
    pub target: String,
    /// Seed of the random start pose (ignored with --start).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Start position x,z (or x,y,z) in metres, instead of a random start.
    #[arg(long, value_name = "X,Z")]
    pub start: Option<String>,
    /// Start heading in degrees (0 looks along -Z, positive turns left).
    #[arg(long, default_value_t = 0.0)]
    pub yaw: f32,
    /// Minimum geodesic distance (m) of a random start from the goal.
    #[arg(long, default_value_t = 3.0)]
    pub min_distance: f32,
    /// Write the whole episode to this MCAP file (open it in Foxglove or Rerun).
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub agent: AgentArgs,
    /// No progress lines on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The agent and episode options shared by `run` and `eval`.
#[derive(Args, Debug, Clone)]
pub struct AgentArgs {
    /// Views per panorama: 6 (the paper) or 3 (left, ahead, right: the ablation).
    #[arg(long, default_value_t = 6)]
    pub views: u8,
    /// Memory queue capacity n.
    #[arg(long, default_value_t = 5)]
    pub memory: usize,
    /// When memory enters the decision: when-full (the paper), always, never.
    #[arg(long, default_value = "when-full")]
    pub memory_policy: String,
    /// Decide straight from the images (the paper's one-step ablation; needs an MLLM).
    #[arg(long)]
    pub one_step: bool,
    /// Step budget; panorama turns count unless --rig-360.
    #[arg(long, default_value_t = 500)]
    pub max_steps: usize,
    /// The camera rig sees 360° at once (panorama capture costs no turns).
    #[arg(long)]
    pub rig_360: bool,
    /// Success distance (m) to the target's bounding box [default: 1.0; episode sets with
    /// Habitat view points use those unless this is given].
    #[arg(long)]
    pub success_distance: Option<f32>,
    /// TOML file with [mllm] and [llm] model settings (see README).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// OpenAI-compatible base URL of the multimodal model (e.g. http://127.0.0.1:8000/v1).
    #[arg(long)]
    pub mllm_url: Option<String>,
    #[arg(long)]
    pub mllm_model: Option<String>,
    /// OpenAI-compatible base URL of the decision LLM.
    #[arg(long)]
    pub llm_url: Option<String>,
    #[arg(long)]
    pub llm_model: Option<String>,
    /// Name of the environment variable that holds the API key (never logged).
    #[arg(long)]
    pub api_key_env: Option<String>,
    /// Folder of prompt overrides (files named as in crates/panorama/prompts).
    #[arg(long)]
    pub prompts: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum SceneCommand {
    /// Generate a multi-room house as GLB (+ NAME.objects.json with objects and rooms).
    Gen {
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long, default_value_t = 4)]
        rooms: usize,
        /// Furnish with the GLB assets in this folder where a file name gives the category.
        #[arg(long)]
        furniture: Option<PathBuf>,
        #[arg(short, long)]
        output: PathBuf,
    },
    /// Objects by category with boxes, bounds, triangles, navigable area.
    Info {
        #[command(flatten)]
        source: SceneSource,
        #[arg(long)]
        json: bool,
    },
}

#[derive(Args, Debug)]
pub struct SimArgs {
    #[command(flatten)]
    pub source: SceneSource,
    /// Start position x,y,z (or x,z).
    #[arg(long)]
    pub start: Option<String>,
    #[arg(long, default_value_t = 0.0)]
    pub yaw: f32,
    /// Actions: F (ahead), L, R (turn), U, D (look), S (stop), separated by spaces.
    #[arg(long, default_value = "")]
    pub actions: String,
    /// Target for the geodesic distance.
    #[arg(long)]
    pub target: Option<String>,
    /// Slide along obstacles instead of stopping.
    #[arg(long)]
    pub sliding: bool,
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub source: SceneSource,
    /// Camera position x,z on the floor.
    #[arg(long, value_name = "X,Z")]
    pub at: Option<String>,
    #[arg(long, default_value_t = 0.0)]
    pub yaw: f32,
    #[arg(long, default_value_t = 6)]
    pub views: u8,
    #[arg(long, default_value_t = 79.0)]
    pub hfov: f32,
    #[arg(long, default_value = "640x480")]
    pub size: String,
    /// Also write depth images.
    #[arg(long)]
    pub depth: bool,
    /// Also write instance-id images.
    #[arg(long)]
    pub instances: bool,
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct DotsArgs {
    pub input: PathBuf,
    #[arg(short, long)]
    pub output: PathBuf,
    /// Rows x columns of the lattice.
    #[arg(long, default_value = "6x6")]
    pub grid: String,
}
