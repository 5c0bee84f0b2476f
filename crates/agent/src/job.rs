//! One episode from its setup, written once: the scene source, the target, the start, the seed,
//! the log and the agent options. `panonav run` and the wheel's `run_episode` fill an
//! [`EpisodeJob`] and run it; [`EpisodeJob::prepare`] builds the simulator, goal, start, agent
//! and renderer (so that the CLI can print them before the episode), and
//! [`PreparedEpisode::run`] opens the log, writes its metadata, runs the episode and closes the
//! log on every path.

use crate::defaults;
use crate::episode::{episode_metadata, run_episode, EpisodeReport, Progress};
use crate::live::LiveTap;
use crate::mcap_log::{EpisodeLog, LogError, LogSummary};
use crate::setup::{build_agent, floor_at, load_scene_source, make_renderer, AgentParts};
use crate::setup::{Backends, RunOptions};
use crate::stop::StopSignal;
use crate::AgentError;
use nalgebra::Point3;
use panonav_sim::InvalidValue;
use panonav_sim::{
    AgentState, Embodiment, GridLimits, NavError, Renderer, Scene, SceneError, Simulator,
    SuccessCriterion,
};
use panonav_sim::{NavMeshChoice, NavMeshError, SurfaceError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why an episode job could not run. Each variant keeps its cause.
#[derive(Debug, thiserror::Error)]
pub enum JobError {
    /// The scene file, or the target in it.
    #[error(transparent)]
    Scene(#[from] SceneError),
    /// The navigable grid, the start or the goal's reachability.
    #[error(transparent)]
    Nav(#[from] NavError),
    /// The options, the renderer or the episode itself.
    #[error(transparent)]
    Agent(#[from] AgentError),
    /// Creating, writing or closing the log.
    #[error(transparent)]
    Log(#[from] LogError),
    /// The `.navmesh` file asked for or found beside the scene.
    #[error(transparent)]
    NavMesh(#[from] NavMeshError),
}

/// Where a scene comes from and how its navigable grid is built.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSource {
    /// A .glb/.gltf file; `None`: the bundled generated house (seed 0, 4 rooms).
    pub path: Option<PathBuf>,
    /// The file is Z-up.
    pub z_up: bool,
    /// Navigable-grid cell size (m).
    pub cell: f32,
    /// Bounds of the navigable grid.
    pub grid_limits: GridLimits,
    /// Where the navigable surface comes from (the scene's `.navmesh` if present, by default).
    pub navmesh: NavMeshChoice,
}

impl Default for SceneSource {
    fn default() -> Self {
        Self {
            path: None,
            z_up: false,
            cell: defaults::CELL,
            grid_limits: GridLimits::default(),
            navmesh: NavMeshChoice::Auto,
        }
    }
}

impl SceneSource {
    /// Checks the cell size against its range ([`crate::limits::CELL`]).
    pub fn validate(&self) -> Result<(), AgentError> {
        use crate::limits::{self, named};
        named("cell", self.cell, limits::CELL.check(self.cell))
            .map(drop)
            .map_err(AgentError::Option)
    }

    /// The scene and the height of its main floor (0 for the bundled house, `None`: estimated,
    /// for files).
    pub fn load(&self) -> Result<(Arc<Scene>, Option<f32>), SceneError> {
        load_scene_source(self.path.as_deref(), self.z_up)
    }

    /// The scene and its simulator with `embodiment`. What the loader and the grid repaired or
    /// left out is in [`Simulator::warnings`].
    pub fn simulator(&self, embodiment: Embodiment) -> Result<(Arc<Scene>, Simulator), JobError> {
        self.validate()?;
        let (scene, floor) = self.load()?;
        let sim = Simulator::on_choice(
            scene.clone(),
            self.path.as_deref(),
            embodiment,
            (self.cell, floor, &self.grid_limits),
            &self.navmesh,
        )?;
        Ok((scene, sim))
    }
}

impl From<SurfaceError> for JobError {
    fn from(e: SurfaceError) -> Self {
        match e {
            SurfaceError::Nav(e) => JobError::Nav(e),
            SurfaceError::NavMesh(e) => JobError::NavMesh(e),
        }
    }
}

/// A start position given as `x,z` (on the floor there) or `x,y,z`, in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartSpec {
    Xz(f32, f32),
    Xyz(f32, f32, f32),
}

impl std::str::FromStr for StartSpec {
    type Err = InvalidValue;
    fn from_str(s: &str) -> Result<Self, InvalidValue> {
        let v: Vec<f32> = s
            .split(',')
            .map(|x| x.trim().parse::<f32>())
            .collect::<Result<_, _>>()
            .map_err(|_| format!("'{s}' is not x,z or x,y,z in metres"))?;
        if v.iter().any(|c| !c.is_finite()) {
            return Err(InvalidValue(format!(
                "'{s}': the coordinates must be finite numbers of metres"
            )));
        }
        match v.as_slice() {
            [x, z] => Ok(StartSpec::Xz(*x, *z)),
            [x, y, z] => Ok(StartSpec::Xyz(*x, *y, *z)),
            _ => Err(InvalidValue(format!("'{s}' is not x,z or x,y,z"))),
        }
    }
}

impl StartSpec {
    /// The point in `sim`'s scene: `x,z` is put on the floor of the nearest navigable cell
    /// ([`floor_at`]).
    pub fn point(&self, sim: &Simulator) -> Point3<f32> {
        match *self {
            StartSpec::Xz(x, z) => Point3::new(x, floor_at(sim, x, z), z),
            StartSpec::Xyz(x, y, z) => Point3::new(x, y, z),
        }
    }

    /// The agent state at this point with heading `yaw_deg` (degrees).
    pub fn state(&self, sim: &Simulator, yaw_deg: f32) -> AgentState {
        AgentState::new(self.point(sim), yaw_deg.to_radians())
    }
}

/// One navigation episode: `panonav run`'s flags, `panonav.run_episode`'s arguments.
#[derive(Debug, Clone)]
pub struct EpisodeJob {
    pub source: SceneSource,
    /// The object category to find (synonyms work).
    pub target: String,
    /// The start; `None`: a random one from `seed`, at least `min_distance` from the goal.
    pub start: Option<StartSpec>,
    /// The start heading (degrees) with `start`.
    pub yaw_deg: f32,
    pub seed: u64,
    pub min_distance: f32,
    /// Write the episode to this MCAP file.
    pub log: Option<PathBuf>,
    pub options: RunOptions,
}

impl Default for EpisodeJob {
    fn default() -> Self {
        Self {
            source: SceneSource::default(),
            target: defaults::TARGET.into(),
            start: None,
            yaw_deg: 0.0,
            seed: 0,
            min_distance: defaults::MIN_DISTANCE,
            log: None,
            options: RunOptions::default(),
        }
    }
}

impl EpisodeJob {
    /// Checks every option against its range ([`crate::limits`]): the agent options, the cell
    /// size, the yaw and the minimum start distance.
    pub fn validate(&self) -> Result<(), AgentError> {
        use crate::limits::{self, named};
        self.options.validate()?;
        self.source.validate()?;
        named("yaw", self.yaw_deg, limits::YAW_DEG.check(self.yaw_deg))
            .and_then(|_| {
                named(
                    "min_distance",
                    self.min_distance,
                    limits::MIN_DISTANCE.check(self.min_distance),
                )
            })
            .map(drop)
            .map_err(AgentError::Option)
    }

    /// Builds the episode: scene, simulator, goal, start, the agent of `backends` and the
    /// renderer. Nothing is written yet.
    pub fn prepare(&self, backends: &Backends) -> Result<PreparedEpisode, JobError> {
        self.validate()?;
        let embodiment = self.options.embodiment(Embodiment::default());
        let (scene, mut sim) = self.source.simulator(embodiment.clone())?;
        let criterion = self.options.criterion(SuccessCriterion::default());
        let goal = sim.make_goal(&self.target, criterion)?;
        let start = match &self.start {
            Some(s) => s.state(&sim, self.yaw_deg),
            None => sim.sample_start(self.seed, Some(&goal), self.min_distance)?,
        };
        sim.reset(start, Some(goal))?;
        let parts = build_agent(&self.options, backends, &self.target)?;
        let renderer = make_renderer(&scene, &embodiment)?;
        Ok(PreparedEpisode {
            scene,
            sim,
            renderer,
            parts,
            start,
            criterion,
            log: self.log.clone(),
            z_up: self.source.z_up,
        })
    }

    /// [`Self::prepare`], then [`PreparedEpisode::run`] without a live view.
    pub fn run(
        &self,
        backends: &Backends,
        stop: &dyn StopSignal,
        progress: Progress,
    ) -> Result<EpisodeOutcome, JobError> {
        self.prepare(backends)?.run(None, stop, progress)
    }
}

/// An episode ready to run: what [`EpisodeJob::prepare`] built.
pub struct PreparedEpisode {
    pub scene: Arc<Scene>,
    pub sim: Simulator,
    pub renderer: Renderer,
    pub parts: AgentParts,
    pub start: AgentState,
    pub criterion: SuccessCriterion,
    log: Option<PathBuf>,
    z_up: bool,
}

/// What an episode job gives back.
#[derive(Debug)]
pub struct EpisodeOutcome {
    pub report: EpisodeReport,
    /// The log file written (with `log`).
    pub log: Option<LogSummary>,
}

impl PreparedEpisode {
    /// Runs the episode, logging it to the job's file and to `live`; the log is closed on every
    /// path (an episode error wins over an error closing the log).
    pub fn run(
        mut self,
        live: Option<LiveTap>,
        stop: &dyn StopSignal,
        progress: Progress,
    ) -> Result<EpisodeOutcome, JobError> {
        let log = LogTarget {
            path: self.log.as_deref(),
            live,
            start: self.start,
            z_up: self.z_up,
            extra: BTreeMap::new(),
        };
        run_prepared(
            &mut self.sim,
            &mut self.renderer,
            &self.parts,
            log,
            stop,
            progress,
        )
    }
}

/// Where an episode's log goes, and what its `episode` record says besides the simulator's
/// and the agent's metadata.
pub struct LogTarget<'a> {
    /// The MCAP file, if any.
    pub path: Option<&'a Path>,
    /// The live view, if any.
    pub live: Option<LiveTap>,
    /// The start as given (the simulator has put it on the floor).
    pub start: AgentState,
    /// The scene was read Z-up.
    pub z_up: bool,
    /// More metadata (an evaluation's episode id and variant).
    pub extra: BTreeMap<String, String>,
}

/// The one road of every episode once its simulator is reset to a start and a goal and its
/// agent is built ([`EpisodeJob`], `panonav eval`, the wheel and the tests take it): the
/// `episode` metadata (the simulator's, the agent's, the start, `log.extra`), the log, the
/// episode, the log closed on every path.
pub fn run_prepared(
    sim: &mut Simulator,
    renderer: &mut Renderer,
    parts: &AgentParts,
    log: LogTarget<'_>,
    stop: &dyn StopSignal,
    progress: Progress,
) -> Result<EpisodeOutcome, JobError> {
    let mut md = episode_metadata(
        sim,
        &parts.config,
        parts.parser.as_ref(),
        parts.decider.as_ref(),
    );
    md.insert(
        "start".into(),
        serde_json::to_string(&log.start).unwrap_or_default(),
    );
    if log.z_up {
        md.insert("z_up".into(), "true".into());
    }
    md.extend(log.extra);
    let file = log.path.is_some();
    let opened = open_log(log.path, log.live, md)?;
    let (report, summary) = run_logged(sim, renderer, parts, opened, stop, progress)?;
    Ok(EpisodeOutcome {
        report,
        log: summary.filter(|_| file),
    })
}

/// The log of an episode: the file at `path` (with `metadata` as its `episode` record) and/or
/// the live view; `None` with neither.
pub fn open_log(
    path: Option<&Path>,
    live: Option<LiveTap>,
    metadata: BTreeMap<String, String>,
) -> Result<Option<EpisodeLog>, LogError> {
    match (path, live) {
        (Some(p), live) => {
            let mut l = EpisodeLog::create(p)?;
            if let Some(tap) = live {
                l = l.with_live(tap);
            }
            l.write_metadata("episode", metadata)?;
            Ok(Some(l))
        }
        (None, Some(tap)) => Ok(Some(EpisodeLog::live_only(tap))),
        (None, None) => Ok(None),
    }
}

/// Runs an episode of `parts` into `log` and closes the log whatever happened: the episode's
/// error first, then the log's.
pub fn run_logged(
    sim: &mut Simulator,
    renderer: &mut Renderer,
    parts: &AgentParts,
    mut log: Option<EpisodeLog>,
    stop: &dyn StopSignal,
    progress: Progress,
) -> Result<(EpisodeReport, Option<LogSummary>), JobError> {
    let result = run_episode(
        sim,
        renderer,
        parts.parser.as_ref(),
        parts.decider.as_ref(),
        &parts.config,
        log.as_mut(),
        stop,
        progress,
    );
    let closed = log.map(EpisodeLog::finish).transpose();
    let report = result?;
    Ok((report, closed?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn start_specs_parse_two_or_three_finite_coordinates() {
        assert_eq!("1.5, -2".parse::<StartSpec>(), Ok(StartSpec::Xz(1.5, -2.0)));
        assert_eq!(
            "1,0.2,3".parse::<StartSpec>(),
            Ok(StartSpec::Xyz(1.0, 0.2, 3.0))
        );
        let e = "nan,2".parse::<StartSpec>().unwrap_err().0;
        assert!(e.contains("finite"), "{e}");
        let e = "1".parse::<StartSpec>().unwrap_err().0;
        assert!(e.contains("x,z or x,y,z"), "{e}");
        let e = "a,b".parse::<StartSpec>().unwrap_err().0;
        assert!(e.contains("in metres"), "{e}");
    }

    #[test]
    fn a_job_checks_what_the_flags_check() {
        let bad_cell = EpisodeJob {
            source: SceneSource {
                cell: f32::NAN,
                ..Default::default()
            },
            ..Default::default()
        };
        let e = panonav_sim::format_chain(&bad_cell.validate().unwrap_err());
        assert!(e.contains("cell"), "{e}");
        let bad_yaw = EpisodeJob {
            yaw_deg: 720.0,
            ..Default::default()
        };
        assert!(panonav_sim::format_chain(&bad_yaw.validate().unwrap_err()).contains("yaw"));
        assert!(EpisodeJob::default().validate().is_ok());
    }
}
