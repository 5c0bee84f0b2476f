//! Every command-line definition of `panonav`, in one place.

use clap::{Args, Parser, Subcommand};
use panonav_agent::defaults;
use panonav_agent::episode::OnModelFailure;
use panonav_agent::eval::{Ablation, Shard};
use panonav_agent::job::StartSpec;
use panonav_agent::limits;
use panonav_agent::plot::PlotFormat;
use panonav_memory::MemoryPolicy;
use panonav_panorama::DotGrid;
use panonav_sim::{GridLimits, InvalidValue, NavMeshChoice, SuccessProtocol};
use std::net::SocketAddr;
use std::path::PathBuf;

// Every numeric flag is read by one of these parsers: a value out of range is refused by clap
// (exit 2) with the range in the message, before anything runs. The ranges live in
// `panonav_agent::limits`, which the library and the Python wheel check too. Numeric flags
// take negative values (`--yaw -90`): `allow_negative_numbers` on each.

fn seed(s: &str) -> Result<u64, limits::LimitError> {
    limits::SEED.parse(s)
}
fn habitat_seed(s: &str) -> Result<u64, limits::LimitError> {
    limits::HABITAT_SEED.parse(s)
}
fn houses(s: &str) -> Result<usize, limits::LimitError> {
    limits::HOUSES.parse_usize(s)
}
fn episodes_per_house(s: &str) -> Result<usize, limits::LimitError> {
    limits::EPISODES_PER_HOUSE.parse_usize(s)
}
fn storeys(s: &str) -> Result<usize, limits::LimitError> {
    limits::STOREYS.parse_usize(s)
}
fn rooms(s: &str) -> Result<usize, limits::LimitError> {
    limits::ROOMS.parse_usize(s)
}
fn episode_sample(s: &str) -> Result<usize, limits::LimitError> {
    limits::EPISODE_SAMPLE.parse_usize(s)
}
fn workers(s: &str) -> Result<usize, limits::LimitError> {
    limits::WORKERS.parse_usize(s)
}
fn repeats(s: &str) -> Result<usize, limits::LimitError> {
    limits::REPEATS.parse_usize(s)
}
fn memory(s: &str) -> Result<usize, limits::LimitError> {
    limits::MEMORY.parse_usize(s)
}
fn max_steps(s: &str) -> Result<usize, limits::LimitError> {
    limits::MAX_STEPS.parse_usize(s)
}
fn goal_steps(s: &str) -> Result<usize, limits::LimitError> {
    limits::GOAL_STEPS.parse_usize(s)
}
fn forward_steps(s: &str) -> Result<usize, limits::LimitError> {
    limits::FORWARD_STEPS.parse_usize(s)
}
fn stop_distance(s: &str) -> Result<f32, limits::LimitError> {
    limits::STOP_DISTANCE.parse(s)
}
fn max_goal(s: &str) -> Result<f32, limits::LimitError> {
    limits::MAX_GOAL.parse(s)
}
fn agent_views(s: &str) -> Result<u8, limits::LimitError> {
    limits::parse_agent_views(s)
}
fn render_views(s: &str) -> Result<u8, limits::LimitError> {
    limits::RENDER_VIEWS.parse(s).map(|v| v as u8)
}
fn cell(s: &str) -> Result<f32, limits::LimitError> {
    limits::CELL.parse(s)
}
fn max_extent(s: &str) -> Result<f32, limits::LimitError> {
    limits::MAX_EXTENT.parse(s)
}
fn yaw(s: &str) -> Result<f32, limits::LimitError> {
    limits::YAW_DEG.parse(s)
}
fn hfov(s: &str) -> Result<f32, limits::LimitError> {
    limits::HFOV_DEG.parse(s)
}
fn min_distance(s: &str) -> Result<f32, limits::LimitError> {
    limits::MIN_DISTANCE.parse(s)
}
fn success_distance(s: &str) -> Result<f32, limits::LimitError> {
    limits::SUCCESS_DISTANCE.parse(s)
}
/// habitat or pixnav (`custom` is `--success-distance`).
fn success_protocol(s: &str) -> Result<SuccessProtocol, InvalidValue> {
    s.parse()
}
fn escape_radius(s: &str) -> Result<f32, limits::LimitError> {
    limits::ESCAPE_RADIUS.parse(s)
}
fn on_model_failure(s: &str) -> Result<OnModelFailure, InvalidValue> {
    s.parse()
}
fn shard(s: &str) -> Result<Shard, InvalidValue> {
    s.parse()
}
fn ablation(s: &str) -> Result<Ablation, InvalidValue> {
    s.parse()
}
fn start_spec(s: &str) -> Result<StartSpec, InvalidValue> {
    s.parse()
}
fn memory_policy(s: &str) -> Result<MemoryPolicy, String> {
    s.parse()
        .map_err(|e: <MemoryPolicy as std::str::FromStr>::Err| e.to_string())
}
fn live_addr(s: &str) -> Result<SocketAddr, InvalidValue> {
    panonav_agent::live::parse_addr(s)
}
fn live_wait(s: &str) -> Result<f32, limits::LimitError> {
    limits::LIVE_WAIT_SECS.parse(s)
}
fn live_max_viewers(s: &str) -> Result<usize, limits::LimitError> {
    limits::LIVE_MAX_VIEWERS.parse_usize(s)
}
fn plot_format(s: &str) -> Result<PlotFormat, InvalidValue> {
    s.parse()
}
fn dot_grid(s: &str) -> Result<DotGrid, String> {
    s.parse()
        .map_err(|e: panonav_panorama::DotGridError| e.to_string())
}

/// An image size `WIDTHxHEIGHT` in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

fn image_size(s: &str) -> Result<ImageSize, String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| "use WIDTHxHEIGHT, e.g. 640x480".to_string())?;
    let side = |v: &str, which: &str| {
        limits::IMAGE_SIDE
            .parse_u32(v)
            .map_err(|e| format!("{which}: {e} (the renderer's texture limit)"))
    };
    Ok(ImageSize {
        width: side(w, "width")?,
        height: side(h, "height")?,
    })
}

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
    /// More log output on stderr: -v shows retries, fallbacks and slow model calls (info) and
    /// the libraries' warnings, -vv debug. RUST_LOG (e.g. RUST_LOG=panonav_agent=debug,wgpu=warn)
    /// replaces these levels; `run -q` and `eval -q` show errors only.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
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
    /// Top-down figure of an episode log (PNG or SVG): navigable area, objects with labels,
    /// the target and its goal region, path, start and end, numbered decisions, legend.
    Plot(PlotArgs),
    /// Make episode sets on generated houses, or convert a set to Habitat's format.
    #[command(subcommand)]
    Episodes(EpisodesCommand),
    /// Evaluate an episode set: `panonav eval EPISODES [options]`, or `eval merge`, `eval report`.
    Eval(EvalCommand),
    /// Print the Foxglove/Lichtblick layout for episode logs and the live view (JSON): the six
    /// views, dot matrices, top-down map, decision, memory and parse records, distance plot.
    Layout(LayoutArgs),
}

#[derive(Args, Debug)]
pub struct LayoutArgs {
    /// Write it to this file instead of stdout (import it in the viewer: Layouts, Import).
    #[arg(short, long)]
    pub output: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum EpisodesCommand {
    /// Generate seeded houses and episodes into a folder (OUT/episodes.json, OUT/scenes/).
    Gen {
        /// Seed of the houses and episodes, 0 to 18446744073709551615.
        #[arg(long, default_value_t = 0, value_parser = seed, allow_negative_numbers = true)]
        seed: u64,
        /// Procedural houses (4, 5, 6, 4, ... rooms), 1 to 1000.
        #[arg(long, default_value_t = 5, value_parser = houses, allow_negative_numbers = true)]
        houses: usize,
        /// Episodes per house, 1 to 10000.
        #[arg(long, default_value_t = 10, value_parser = episodes_per_house, allow_negative_numbers = true)]
        episodes_per_house: usize,
        /// Add one house furnished with the GLB furniture in this folder.
        #[arg(long, value_name = "DIR")]
        furnished: Option<PathBuf>,
        /// Storeys of the houses, 1 to 2: with 2 a staircase joins them and many goals are on
        /// the other floor (episodes tagged storey-N and cross-floor).
        #[arg(long, default_value_t = 1, value_parser = storeys, allow_negative_numbers = true)]
        storeys: usize,
        /// Minimum geodesic start-to-goal distance (m), 0 to 1000.
        #[arg(long, default_value_t = defaults::MIN_DISTANCE, value_parser = min_distance, allow_negative_numbers = true)]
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
    /// Write a native set as an HM3D v0.2 dataset (Z-up `.basis.glb` with Basis or KTX2
    /// textures, `.semantic.glb` + `.semantic.txt`, the scene dataset config) and an ObjectNav
    /// HM3D v2 split: OUT/scene_datasets/hm3d_v0.2/, OUT/objectnav_hm3d_v2/SPLIT/.
    ToHm3d {
        episodes: PathBuf,
        #[arg(long, default_value = "val")]
        split: String,
        /// Texture encoding of the `.basis.glb`: basis (GOOGLE_texture_basis, ETC1S, as HM3D
        /// ships), basis-uastc, ktx2 (KHR_texture_basisu, ETC1S), ktx2-uastc, png.
        #[arg(long, default_value = "basis", value_parser = ["basis", "basis-uastc", "ktx2", "ktx2-uastc", "png"])]
        textures: String,
        /// Do not write each scene's Recast navmesh (`<hash>.basis.navmesh`) beside it.
        #[arg(long)]
        no_navmesh: bool,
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
    #[arg(long, default_value = defaults::OUT_DIR)]
    pub out: PathBuf,
    /// Worker threads (each renders and steps its own episodes), 1 to 256.
    #[arg(long, default_value_t = defaults::WORKERS, value_parser = workers, allow_negative_numbers = true)]
    pub workers: usize,
    /// Run only shard i of N (0-based), e.g. --shard 0/4; merge with `panonav eval merge`.
    #[arg(long, value_name = "i/N", value_parser = shard)]
    pub shard: Option<Shard>,
    /// Runs per episode, 1 to 1000 (repeat r starts turned by r·360°/R) [default: 1; 10 with
    /// --deadlock-test].
    #[arg(long, value_parser = repeats, allow_negative_numbers = true)]
    pub repeats: Option<usize>,
    /// Write one MCAP log per episode under OUT/logs/.
    #[arg(long)]
    pub logs: bool,
    /// Rerun episodes that already have a record (default: skip them, i.e. resume).
    #[arg(long)]
    pub no_resume: bool,
    /// Ablation presets, comma-separated: views, decoupling, memory (each adds a variant with
    /// that component taken out, beside the full method).
    #[arg(long, value_delimiter = ',', value_parser = ablation)]
    pub ablation: Vec<Ablation>,
    /// The Deadlock Avoidance Test: memory on vs off, 10 repeats unless --repeats is given.
    #[arg(long)]
    pub deadlock_test: bool,
    /// Escape Rate where the start is in no annotated room: an escape is unsuccessful if the
    /// agent ends within this distance (m) of its start (with rooms: in its start room), 0 to
    /// 1000.
    #[arg(long, default_value_t = defaults::ESCAPE_RADIUS, value_parser = escape_radius, allow_negative_numbers = true)]
    pub escape_radius: f32,
    /// Folder that Habitat scene ids are relative to [default: the split's folder].
    #[arg(long)]
    pub scenes_dir: Option<PathBuf>,
    /// Habitat's num_episode_sample: evaluate this many episodes, chosen as Habitat does, 1 to
    /// 4294967295.
    #[arg(long, value_parser = episode_sample, allow_negative_numbers = true)]
    pub num_episode_sample: Option<usize>,
    /// Habitat's seed (habitat.seed) for the episode sampling and order, 0 to 4294967295
    /// (2^32-1).
    #[arg(long, default_value_t = defaults::HABITAT_SEED, value_parser = habitat_seed, allow_negative_numbers = true)]
    pub habitat_seed: u64,
    /// Keep Habitat's file order (no shuffle, no grouping by scene).
    #[arg(long)]
    pub habitat_file_order: bool,
    #[command(flatten)]
    pub grid: GridArgs,
    #[command(flatten)]
    pub agent: AgentArgs,
    #[command(flatten)]
    pub live: LiveArgs,
    /// No progress line.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct PlotArgs {
    /// An episode log written by `panonav run --log` (or `eval --logs`).
    pub log: PathBuf,
    /// The figure to write: PNG, or SVG when the name ends in .svg (see --format).
    #[arg(short, long)]
    pub output: PathBuf,
    /// png or svg [default: from the output's extension, .svg is SVG, else PNG].
    #[arg(long, value_name = "png|svg", value_parser = plot_format)]
    pub format: Option<PlotFormat>,
    /// Leave out the scene's other objects (their boxes and category labels).
    #[arg(long)]
    pub no_objects: bool,
}

#[derive(Args, Debug, Clone)]
pub struct SceneSource {
    /// A .glb/.gltf scene. Without it: the bundled generated house (seed 0, 4 rooms).
    pub scene: Option<PathBuf>,
    /// The scene file is Z-up (rotated so that +Z becomes +Y).
    #[arg(long)]
    pub z_up: bool,
    #[command(flatten)]
    pub grid: GridArgs,
}

/// The navigable grid's flags, shared by every command that builds one.
#[derive(Args, Debug, Clone)]
pub struct GridArgs {
    /// Largest horizontal side (m) the navigable grid may cover, 1 to 100000; isolated outlier
    /// vertices beyond it are left out with a warning, a larger scene is an error.
    #[arg(
        long,
        default_value_t = defaults::MAX_EXTENT,
        value_parser = max_extent,
        allow_negative_numbers = true
    )]
    pub max_extent: f32,
    /// Navigable-grid cell size (m), 0.01 to 1.
    #[arg(long, default_value_t = defaults::CELL, value_parser = cell, allow_negative_numbers = true)]
    pub cell: f32,
    /// The navigable surface: auto (the scene's own Habitat navmesh, X.navmesh beside X.glb,
    /// when present; else built from the scene), build, recast (a Recast navmesh of the scene
    /// built at load, as habitat-sim builds one), or a .navmesh file.
    #[arg(long, default_value = "auto", value_name = "auto|build|recast|FILE")]
    pub navmesh: NavMeshChoice,
}

impl GridArgs {
    /// The grid's limits of these flags.
    pub fn limits(&self) -> GridLimits {
        GridLimits::with_max_extent(self.max_extent)
    }
}

impl SceneSource {
    /// The library's scene source of these flags.
    pub fn to_source(&self) -> panonav_agent::job::SceneSource {
        panonav_agent::job::SceneSource {
            path: self.scene.clone(),
            z_up: self.z_up,
            cell: self.grid.cell,
            grid_limits: self.grid.limits(),
            navmesh: self.grid.navmesh.clone(),
        }
    }
}

/// The live view of `run` and `eval`.
#[derive(Args, Debug, Clone)]
pub struct LiveArgs {
    /// Serve the episode live while it runs, over the Foxglove WebSocket protocol: open
    /// ws://ADDR in Foxglove or Lichtblick (the same channels as --log; `panonav layout`
    /// prints a layout for them); `eval` streams the episodes of its first worker, one after
    /// the other. ADDR is HOST:PORT or PORT [default: 127.0.0.1:8765, this machine only]. A
    /// slow or stalled viewer never slows the episode: while it is behind, messages that a
    /// newer one of the same topic replaces are left out for it (the latest view of every
    /// camera stays), counted per viewer in the summary. Viewers get a Close frame (1000) when
    /// the run ends; the live view shuts down within 2 s.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = panonav_agent::live::DEFAULT_ADDR,
        value_parser = live_addr
    )]
    pub live: Option<SocketAddr>,
    /// With --live: wait up to SECS (0 to 3600) for a viewer to connect before the first
    /// episode starts.
    #[arg(long, value_name = "SECS", requires = "live", value_parser = live_wait, allow_negative_numbers = true)]
    pub live_wait: Option<f32>,
    /// With --live: connections served at once, handshaking or connected (1 to 1000); more
    /// are answered HTTP 503 with the reason.
    #[arg(long, value_name = "N", requires = "live", value_parser = live_max_viewers,
          default_value_t = panonav_agent::live::DEFAULT_MAX_VIEWERS)]
    pub live_max_viewers: usize,
}

#[derive(Args, Debug)]
pub struct RunArgs {
    #[command(flatten)]
    pub source: SceneSource,
    /// The object category to find (synonyms work: couch = sofa, television = tv).
    #[arg(long, default_value = defaults::TARGET)]
    pub target: String,
    /// Seed of the random start pose (ignored with --start), 0 to 18446744073709551615.
    #[arg(long, default_value_t = 0, value_parser = seed, allow_negative_numbers = true)]
    pub seed: u64,
    /// Start position x,z (or x,y,z) in metres, instead of a random start; with a height, on
    /// the storey at that height.
    #[arg(long, value_name = "X,Z", allow_hyphen_values = true, value_parser = start_spec)]
    pub start: Option<StartSpec>,
    /// Start heading in degrees, -360 to 360 (0 looks along -Z, positive turns left).
    #[arg(long, default_value_t = 0.0, value_parser = yaw, allow_negative_numbers = true)]
    pub yaw: f32,
    /// Minimum geodesic distance (m) of a random start from the goal, 0 to 1000.
    #[arg(long, default_value_t = defaults::MIN_DISTANCE, value_parser = min_distance, allow_negative_numbers = true)]
    pub min_distance: f32,
    /// Write the whole episode to this MCAP file (open it in Foxglove or Rerun).
    #[arg(long, value_name = "FILE")]
    pub log: Option<PathBuf>,
    /// Print the summary as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub live: LiveArgs,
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
    #[arg(long, default_value_t = defaults::VIEWS, value_parser = agent_views, allow_negative_numbers = true)]
    pub views: u8,
    /// Memory queue capacity n, 1 to 1000.
    #[arg(long, default_value_t = defaults::MEMORY, value_parser = memory, allow_negative_numbers = true)]
    pub memory: usize,
    /// When memory enters the decision: when-full (the paper), always, never.
    #[arg(long, default_value_t = defaults::MEMORY_POLICY, value_parser = memory_policy)]
    pub memory_policy: MemoryPolicy,
    /// Decide straight from the images (the paper's one-step ablation; needs an MLLM).
    #[arg(long)]
    pub one_step: bool,
    /// Step budget, 1 to 100000; panorama turns count unless --rig-360.
    #[arg(long, default_value_t = defaults::MAX_STEPS, value_parser = max_steps, allow_negative_numbers = true)]
    pub max_steps: usize,
    /// The camera rig sees 360° at once (panorama capture costs no turns).
    #[arg(long)]
    pub rig_360: bool,
    /// The controller's motions (turns, steps, bumps) per exploration goal, 1 to 10000
    /// (PixNav's policy: 64 per pixel goal).
    #[arg(long, default_value_t = defaults::GOAL_STEPS, value_parser = goal_steps, allow_negative_numbers = true)]
    pub goal_steps: usize,
    /// The controller's motions per approach to a found target, 1 to 10000.
    #[arg(long, default_value_t = defaults::APPROACH_STEPS, value_parser = goal_steps, allow_negative_numbers = true)]
    pub approach_steps: usize,
    /// Forward steps towards a view that shows no free floor, 1 to 1000.
    #[arg(long, default_value_t = defaults::FORWARD_STEPS, value_parser = forward_steps, allow_negative_numbers = true)]
    pub forward_steps: usize,
    /// Stop this near (m) the found target's floor point (the bottom of its image box
    /// projected onto the floor), above 0 and at most 5.
    #[arg(long, default_value_t = defaults::STOP_DISTANCE, value_parser = stop_distance, allow_negative_numbers = true)]
    pub stop_distance: f32,
    /// Exploration goals (a view's farthest free floor) are brought in to this distance (m),
    /// 0.25 to 100.
    #[arg(long, default_value_t = defaults::MAX_GOAL, value_parser = max_goal, allow_negative_numbers = true)]
    pub max_goal: f32,
    /// Success protocol: habitat (Stop within 0.1 m geodesic of a view point, Habitat's
    /// ObjectNav) or pixnav (within 1.0 m, PixNav's evaluation) [default: habitat on Habitat
    /// datasets, pixnav on native sets and for `run`]. View points: navigable places within
    /// 1.0 m of the object that see it, on its storey.
    #[arg(long, value_name = "PROTOCOL", value_parser = success_protocol, conflicts_with = "success_distance")]
    pub success: Option<SuccessProtocol>,
    /// Success distance (m), geodesic to a view point, instead of a named protocol; above 0
    /// and at most 100.
    #[arg(long, value_parser = success_distance, allow_negative_numbers = true)]
    pub success_distance: Option<f32>,
    /// Slide along obstacles on a blocked move (Habitat's allow_sliding, which PixNav's
    /// evaluation uses) [default: off, a blocked move stops at contact].
    #[arg(long)]
    pub sliding: bool,
    /// TOML file with `[mllm]` and `[llm]` model settings (see README).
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
    /// What a failed model call (an error, or an answer unreadable after its repair retry)
    /// does: skip (its part is left out: the view is unavailable, the step has no global
    /// summary, or the decision is the fallback; counted and logged), retry:N (asked again up
    /// to N more times, 1 to 10, then skip) or abort (the episode ends there: an error record in
    /// eval, exit 3 in run).
    #[arg(long, value_name = "skip|retry:N|abort", default_value = defaults::ON_MODEL_FAILURE, value_parser = on_model_failure)]
    pub on_model_failure: OnModelFailure,
}

#[derive(Subcommand, Debug)]
pub enum SceneCommand {
    /// Generate a multi-room house as GLB (+ NAME.objects.json with objects and rooms).
    Gen {
        /// Seed of the house's layout and furniture, 0 to 18446744073709551615.
        #[arg(long, default_value_t = 0, value_parser = seed, allow_negative_numbers = true)]
        seed: u64,
        /// Rooms, 1 to 12.
        #[arg(long, default_value_t = 4, value_parser = rooms, allow_negative_numbers = true)]
        rooms: usize,
        /// Storeys, 1 to 2: the rooms again upstairs, joined by a staircase (beds upstairs,
        /// the sofa and the tv downstairs).
        #[arg(long, default_value_t = 1, value_parser = storeys, allow_negative_numbers = true)]
        storeys: usize,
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
    /// Start position x,y,z (or x,z: on the floor of the nearest navigable cell); with a height,
    /// on the storey at that height.
    #[arg(long, allow_hyphen_values = true, value_parser = start_spec)]
    pub start: Option<StartSpec>,
    /// Heading in degrees, -360 to 360 (0 looks along -Z, positive turns left).
    #[arg(long, default_value_t = 0.0, value_parser = yaw, allow_negative_numbers = true)]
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
    /// Camera position x,z on the floor, or x,y,z (the floor under that point: another storey).
    #[arg(long, value_name = "X,Z", allow_hyphen_values = true, value_parser = start_spec)]
    pub at: Option<StartSpec>,
    /// Heading in degrees, -360 to 360 (0 looks along -Z, positive turns left).
    #[arg(long, default_value_t = 0.0, value_parser = yaw, allow_negative_numbers = true)]
    pub yaw: f32,
    /// Views evenly spaced over 360°, 1 to 36 (view 1 ahead, the next ones clockwise).
    #[arg(long, default_value_t = 6, value_parser = render_views, allow_negative_numbers = true)]
    pub views: u8,
    /// Horizontal field of view in degrees, 1 to 179.
    #[arg(long, default_value_t = 79.0, value_parser = hfov, allow_negative_numbers = true)]
    pub hfov: f32,
    /// Image size WIDTHxHEIGHT, each 1 to 8192 px (the renderer's texture limit).
    #[arg(long, default_value = "640x480", value_parser = image_size)]
    pub size: ImageSize,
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
    /// Rows x columns of the lattice, each 1 to 30.
    #[arg(long, default_value = "6x6", value_parser = dot_grid)]
    pub grid: DotGrid,
}

#[cfg(test)]
mod tests {
    //! The help states every range of `limits`, as the flag's parser enforces it.
    use super::Cli;
    use clap::CommandFactory;
    use panonav_agent::limits::{FLOAT_LIMITS, INT_LIMITS};

    /// (command path and flag, its help text, the reason its parser gives for a huge value).
    fn ranged_flags(cmd: &clap::Command, path: &[String], out: &mut Vec<(String, String, String)>) {
        for a in cmd.get_arguments() {
            let Some(long) = a.get_long() else { continue };
            if !a.get_action().takes_values() {
                continue;
            }
            let help = a
                .get_long_help()
                .or(a.get_help())
                .map(|h| h.to_string())
                .unwrap_or_default();
            // a number out of every range, and the same inside the flags' compound values
            for probe in ["99999999999999999999999", "retry:99999", "99999x1"] {
                let mut argv: Vec<String> = path.to_vec();
                argv.push(format!("--{long}"));
                argv.push(probe.into());
                let Err(e) = Cli::command().try_get_matches_from(&argv) else {
                    continue;
                };
                if e.kind() != clap::error::ErrorKind::ValueValidation {
                    continue;
                }
                let e = e.to_string();
                if e.contains(" must be ") {
                    out.push((argv[..argv.len() - 1].join(" "), help.clone(), e));
                }
            }
        }
        for sub in cmd.get_subcommands() {
            let mut p = path.to_vec();
            p.push(sub.get_name().to_string());
            ranged_flags(sub, &p, out);
        }
    }

    /// How the help must state a range: "MIN to MAX", or "above MIN and at most MAX".
    fn range_in(reason: &str) -> String {
        let r = reason
            .split(" must be an integer from ")
            .nth(1)
            .or_else(|| reason.split(" must be a number from ").nth(1))
            .map(|r| r.to_string())
            .or_else(|| {
                reason
                    .split(" must be a number ")
                    .nth(1)
                    .map(|r| r.to_string())
            })
            .unwrap_or_default();
        r.trim_end_matches(|c: char| !c.is_ascii_digit())
            .to_string()
    }

    #[test]
    fn the_help_states_every_range_that_limits_defines() {
        let mut flags = Vec::new();
        ranged_flags(&Cli::command(), &["panonav".to_string()], &mut flags);
        assert!(flags.len() >= 20, "{flags:?}");
        let mut silent = Vec::new();
        for (flag, help, reason) in &flags {
            let range = range_in(reason);
            if range.is_empty() || !help.contains(&range) {
                silent.push(format!(
                    "{flag}: its help does not say `{range}`; help: {help}"
                ));
            }
        }
        assert!(silent.is_empty(), "{silent:#?}");
        let reasons: Vec<&String> = flags.iter().map(|f| &f.2).collect();
        let mut unused = Vec::new();
        for reason in INT_LIMITS
            .iter()
            .map(|l| l.reason())
            .chain(FLOAT_LIMITS.iter().map(|l| l.reason()))
        {
            if !reasons.iter().any(|r| r.contains(&reason)) {
                unused.push(reason);
            }
        }
        assert!(
            unused.is_empty(),
            "no flag checks these ranges: {unused:#?}"
        );
    }
}
