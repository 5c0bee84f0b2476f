//! Running an episode set: jobs (episode × repeat) split into shards, run by worker threads
//! in one process (each with its own simulator and renderer per scene), every result appended
//! to `results.jsonl` as it ends, episodes already there skipped on resume.

use super::lock::{LockError, ResultsLock};
use super::record::{
    file_stem, read_results, EpisodeRecord, EscapeRule, ResultsError, ResultsWriter,
};
use super::scene_cache::SceneCache;
use crate::job::{run_prepared, JobError, LogTarget};
use crate::live::LiveTap;
use crate::setup::{build_agent, load_scene_source, make_renderer, Backends, RunOptions};
use crate::stop::StopSignal;
use crate::AgentError;
use nalgebra::Point3;
use panonav_sim::episodes::{EpisodeSet, EpisodeSpec};
use panonav_sim::render::Renderer;
use panonav_sim::InvalidValue;
use panonav_sim::{Embodiment, GridLimits, NavMeshChoice, Simulator, SuccessCriterion};
use std::collections::{BTreeMap, HashSet};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error(transparent)]
    Agent(#[from] AgentError),
    #[error(transparent)]
    Lock(#[from] LockError),
    #[error("bad evaluation options: {0}")]
    Options(String),
    #[error("bad evaluation options")]
    Option(#[from] crate::limits::LimitError),
    /// An episode's setup (not an episode's own scene or start: those are error records).
    #[error(transparent)]
    Job(crate::job::JobError),
    #[error("cannot write {}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{} exists; merge into an empty folder", path.display())]
    NotEmpty { path: PathBuf },
}

/// Which part of the jobs this process runs: jobs `j` with `j % count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = InvalidValue;
    /// `i/N` with `0 <= i < N`.
    fn from_str(s: &str) -> Result<Self, InvalidValue> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("'{s}': use i/N, e.g. 0/4 for the first of four shards"))?;
        let index: usize = i
            .trim()
            .parse()
            .map_err(|_| format!("'{s}': i is not a number"))?;
        let count: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("'{s}': N is not a number"))?;
        if count == 0 || index >= count {
            return Err(InvalidValue(format!("'{s}': need 0 <= i < N")));
        }
        Ok(Shard { index, count })
    }
}

/// How an episode set is evaluated.
#[derive(Debug, Clone)]
pub struct EvalOptions {
    /// The agent and episode options (`panonav run`'s).
    pub run: RunOptions,
    /// The configuration's label in the records.
    pub variant: String,
    /// Runs of each episode. Repeat `r` of `R` starts with the heading turned by r·360°/R, so
    /// that a deterministic agent does not repeat itself; model sampling adds its own variety.
    pub repeats: usize,
    /// Worker threads in this process.
    pub workers: usize,
    pub shard: Option<Shard>,
    /// Where `results.jsonl` (and `logs/`) go.
    pub out_dir: PathBuf,
    /// Write one MCAP per episode under `out_dir/logs/`.
    pub write_logs: bool,
    /// Skip episodes whose record is already in `results.jsonl` (errored ones are rerun).
    pub resume: bool,
    /// An escape is unsuccessful if the agent ends within this distance (m) of its start, where
    /// the start is in no annotated room (with rooms: if it ends in the room it started in).
    pub escape_radius: f32,
    /// Navigable-grid cell size (m).
    pub cell: f32,
    /// Bounds of each scene's navigable grid.
    pub grid_limits: GridLimits,
    /// Where each scene's navigable surface comes from.
    pub navmesh: NavMeshChoice,
    /// The live view (`eval --live`): the first worker publishes its episodes to it, one
    /// after the other (one stream, so that episodes do not mix on its channels).
    pub live: Option<LiveTap>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        Self {
            run: RunOptions::default(),
            variant: crate::defaults::VARIANT.into(),
            repeats: crate::defaults::REPEATS,
            workers: crate::defaults::WORKERS,
            shard: None,
            out_dir: PathBuf::from(crate::defaults::OUT_DIR),
            write_logs: false,
            resume: true,
            escape_radius: crate::defaults::ESCAPE_RADIUS,
            cell: crate::defaults::CELL,
            grid_limits: GridLimits::default(),
            navmesh: NavMeshChoice::Auto,
            live: None,
        }
    }
}

impl EvalOptions {
    /// Checks the options' ranges (the same checks as the CLI's flags and the wheel's
    /// arguments: [`crate::limits`]).
    pub fn validate(&self) -> Result<(), EvalError> {
        use crate::limits::{self, named};
        let ok = |r: Result<(), crate::limits::LimitError>| r.map_err(EvalError::Option);
        ok(named(
            "repeats",
            self.repeats,
            limits::REPEATS.check(self.repeats as u64).map(drop),
        ))?;
        ok(named(
            "workers",
            self.workers,
            limits::WORKERS.check(self.workers as u64).map(drop),
        ))?;
        ok(named(
            "escape_radius",
            self.escape_radius,
            limits::ESCAPE_RADIUS.check(self.escape_radius).map(drop),
        ))?;
        ok(named(
            "cell",
            self.cell,
            limits::CELL.check(self.cell).map(drop),
        ))?;
        self.run.validate()?;
        Ok(())
    }

    /// The results file.
    pub fn results_path(&self) -> PathBuf {
        self.out_dir.join("results.jsonl")
    }
}

/// Where an evaluation stands, after each episode.
#[derive(Debug, Clone)]
pub struct EvalProgress<'a> {
    /// Episodes finished in this run (records written) and to run in total (without skips).
    pub done: usize,
    pub total: usize,
    /// Jobs skipped because their record was already there.
    pub skipped: usize,
    /// Success rate and SPL over the episodes finished in this run.
    pub success_rate: f64,
    pub spl: f64,
    pub elapsed_seconds: f64,
    pub eta_seconds: f64,
    pub last: &'a EpisodeRecord,
}

/// One job: an episode and a repeat.
#[derive(Debug, Clone, Copy)]
struct Job {
    episode: usize,
    repeat: usize,
}

/// A worker's scene: the renderer and the simulator (one surface over every storey) of the
/// last scene it ran.
struct Loaded {
    scene: PathBuf,
    sim: Simulator,
    renderer: Renderer,
}

fn load_for(
    ep: &EpisodeSpec,
    cell: f32,
    (limits, navmesh): (&GridLimits, &NavMeshChoice),
    run: &RunOptions,
    scenes: &SceneCache,
) -> Result<Loaded, String> {
    let scene = scenes.get(&ep.scene, ep.z_up, || {
        load_scene_source(Some(&ep.scene), ep.z_up)
            .map(|(s, _)| s)
            .map_err(|e| panonav_sim::format_chain(&e))
    })?;
    let e = run.embodiment(Embodiment::default());
    let renderer = make_renderer(&scene, &e).map_err(|e| panonav_sim::format_chain(&e))?;
    let sim = Simulator::on_choice(scene, Some(&ep.scene), e, (cell, None, limits), navmesh)
        .map_err(|e| panonav_sim::format_chain(&e))?;
    Ok(Loaded {
        scene: ep.scene.clone(),
        sim,
        renderer,
    })
}

/// An episode's record before it runs: what the episode says, no outcome yet (an error record
/// is this with `error` set).
fn blank_record(
    ep: &EpisodeSpec,
    criterion: SuccessCriterion,
    repeat: usize,
    opts: &EvalOptions,
    start_position: [f32; 3],
    start_yaw_deg: f32,
) -> EpisodeRecord {
    EpisodeRecord {
        episode_id: ep.episode_id.clone(),
        repeat,
        variant: opts.variant.clone(),
        scene: ep.scene.display().to_string(),
        category: ep.object_category.clone(),
        tags: ep.tags.clone(),
        protocol: Some(criterion),
        success: false,
        spl: 0.0,
        distance_to_goal: None,
        distance_to_object: None,
        shortest_path: f32::NAN,
        shortest_path_source: None,
        dataset_geodesic: ep.geodesic_distance,
        surface: None,
        computed_shortest_path: f32::NAN,
        view_points: 0,
        view_point_source: None,
        path_length: 0.0,
        steps: 0,
        capture_turns: 0,
        decisions: 0,
        collisions: 0,
        fallbacks: 0,
        model_failures: Default::default(),
        called_stop: false,
        distance_from_start: 0.0,
        escaped: false,
        escape_rule: None,
        start_room: None,
        escape_radius: opts.escape_radius,
        model_calls: 0,
        prompt_tokens: 0,
        completion_tokens: 0,
        model_seconds: 0.0,
        wall_seconds: 0.0,
        parser: String::new(),
        decider: String::new(),
        start: start_position,
        start_yaw_deg,
        trajectory: Vec::new(),
        decision_points: Vec::new(),
        log: None,
        error: None,
    }
}

/// Runs one job; scene, start and goal problems become a record with `error`.
#[allow(clippy::too_many_arguments)]
fn run_job(
    ep: &EpisodeSpec,
    criterion: SuccessCriterion,
    repeat: usize,
    opts: &EvalOptions,
    backends: &Backends,
    loaded: &mut Option<Loaded>,
    scenes: &SceneCache,
    stop: &dyn StopSignal,
    live: Option<&LiveTap>,
) -> Result<Option<EpisodeRecord>, EvalError> {
    let t0 = Instant::now();
    // an unusable start (zero or non-finite quaternion, non-finite position) is this episode's
    // error record, with the start as the episode gave it
    let start = ep.start_state().map(|mut s| {
        if opts.repeats > 1 {
            s.yaw += repeat as f32 * std::f32::consts::TAU / opts.repeats as f32;
        }
        s
    });
    let (start_position, start_yaw_deg) = match &start {
        Ok(s) => (s.position.into(), s.yaw.to_degrees()),
        Err(_) => (ep.start_position, f32::NAN),
    };
    let mut record = blank_record(ep, criterion, repeat, opts, start_position, start_yaw_deg);
    let fail = |mut r: EpisodeRecord, e: String| {
        r.error = Some(e);
        r.wall_seconds = t0.elapsed().as_secs_f64();
        Ok(Some(r))
    };
    let start = match start {
        Ok(s) => s,
        Err(e) => return fail(record, panonav_sim::format_chain(&e)),
    };
    if loaded.as_ref().is_none_or(|l| l.scene != ep.scene) {
        *loaded = None;
        match load_for(
            ep,
            opts.cell,
            (&opts.grid_limits, &opts.navmesh),
            &opts.run,
            scenes,
        ) {
            Ok(l) => *loaded = Some(l),
            Err(e) => return fail(record, e),
        }
    }
    let Some(l) = loaded.as_mut() else {
        return fail(record, "the scene did not load".into());
    };
    let Loaded { sim, renderer, .. } = l;
    record.surface = Some(sim.surface.clone());
    let goal = match ep.goal(sim, criterion) {
        Ok(g) => g,
        Err(e) => return fail(record, panonav_sim::format_chain(&e)),
    };
    record.view_points = goal.view_points.len();
    record.view_point_source = Some(goal.view_point_source);
    if let Err(e) = sim.reset(start, Some(goal)) {
        return fail(record, panonav_sim::format_chain(&e));
    }
    let parts = build_agent(&opts.run, backends, &ep.object_category)?;
    let mut path = None;
    if opts.write_logs {
        let dir = opts.out_dir.join("logs").join(file_stem(&opts.variant));
        std::fs::create_dir_all(&dir).map_err(|source| EvalError::Write {
            path: dir.clone(),
            source,
        })?;
        path = Some(dir.join(format!("{}_r{repeat}.mcap", file_stem(&ep.episode_id))));
    }
    let log = LogTarget {
        path: path.as_deref(),
        live: live.cloned(),
        start,
        z_up: ep.z_up,
        extra: BTreeMap::from([
            ("episode_id".to_string(), ep.episode_id.clone()),
            ("variant".to_string(), opts.variant.clone()),
        ]),
    };
    let mut quiet = |_: &str| {};
    let outcome =
        run_prepared(sim, renderer, &parts, log, stop, &mut quiet).map_err(|e| match e {
            JobError::Agent(a) => EvalError::Agent(a),
            JobError::Log(l) => EvalError::Agent(l.into()),
            other => EvalError::Job(other),
        })?;
    record.log = path.map(|p| p.display().to_string());
    let report = outcome.report;
    if report.interrupted {
        return Ok(None); // not a result: the rerun (resume) runs it again
    }
    let end = report.trajectory.last().copied().unwrap_or(record.start);
    let escape = escape_of(
        sim,
        &sim.start_state().position,
        &end.into(),
        opts.escape_radius,
    );
    record.apply_report(&report);
    record.distance_from_start = escape.distance_from_start;
    record.escaped = escape.escaped;
    record.escape_rule = Some(escape.rule);
    record.start_room = escape.start_room;
    record.wall_seconds = t0.elapsed().as_secs_f64();
    if let Some(why) = &report.aborted {
        // --on-model-failure abort: the episode is a failure, its record says which call failed
        record.success = false;
        record.error = Some(format!("--on-model-failure abort: {why}"));
    }
    Ok(Some(record))
}

/// Whether an episode that started at `start` and ended at `end` escaped, and by which rule.
struct Escape {
    escaped: bool,
    rule: EscapeRule,
    start_room: Option<String>,
    distance_from_start: f32,
}

fn escape_of(sim: &Simulator, start: &Point3<f32>, end: &Point3<f32>, radius: f32) -> Escape {
    let distance_from_start = ((end.x - start.x).powi(2) + (end.z - start.z).powi(2)).sqrt();
    match sim.scene.room_at(start) {
        Some(room) => Escape {
            // rooms are boxes that may share walls: "left" means not inside it any more
            escaped: sim.scene.room_at(end).is_none_or(|r| r != room),
            rule: EscapeRule::StartRoom,
            start_room: Some(room.name.clone()),
            distance_from_start,
        },
        None => Escape {
            escaped: distance_from_start > radius,
            rule: EscapeRule::Radius,
            start_room: None,
            distance_from_start,
        },
    }
}

/// Runs the set's jobs of this shard that have no record yet, `workers` at a time, appending
/// each record to `results.jsonl`. Returns the records written in this run, in job order.
/// Stops early (records so far kept) when `stop` asks: each worker ends its running episode as
/// [`crate::episode::run_episode`] does (after the step, or at once) and finishes that episode's log; the
/// interrupted episodes get no record, so a resumed run runs them again.
///
/// The results folder is locked for the run ([`ResultsLock`]): while another evaluation
/// (another process, or another lock in this one) writes there, this fails at once with
/// [`EvalError::Lock`] naming the holder.
pub fn run_eval(
    set: &EpisodeSet,
    opts: &EvalOptions,
    backends: &Backends,
    stop: &dyn StopSignal,
    progress: &(dyn Fn(&EvalProgress) + Sync),
) -> Result<Vec<EpisodeRecord>, EvalError> {
    // before the lock creates the folder: bad options leave nothing behind
    opts.validate()?;
    let lock = ResultsLock::acquire(&opts.out_dir)?;
    run_eval_locked(set, opts, backends, stop, progress, &lock)
}

/// The jobs (episode x repeat) of this shard that the results file does not hold yet, and
/// how many it does.
fn pending_jobs(set: &EpisodeSet, opts: &EvalOptions) -> Result<(Vec<Job>, usize), EvalError> {
    let done: HashSet<(String, String, usize)> = if opts.resume {
        read_results(&opts.results_path())?
            .into_iter()
            .filter(|r| r.error.is_none())
            .map(|r| r.key())
            .collect()
    } else {
        HashSet::new()
    };
    let mut jobs = Vec::new();
    let mut skipped = 0;
    let mut j = 0usize;
    for (i, ep) in set.episodes.iter().enumerate() {
        for repeat in 0..opts.repeats {
            let mine = opts.shard.is_none_or(|s| j % s.count == s.index);
            j += 1;
            if !mine {
                continue;
            }
            if done.contains(&(opts.variant.clone(), ep.episode_id.clone(), repeat)) {
                skipped += 1;
                continue;
            }
            jobs.push(Job { episode: i, repeat });
        }
    }
    Ok((jobs, skipped))
}

/// [`run_eval`] under a lock the caller holds on `opts.out_dir` (to keep the folder across
/// several runs, e.g. one per ablation variant, and the summary written after them).
pub fn run_eval_locked(
    set: &EpisodeSet,
    opts: &EvalOptions,
    backends: &Backends,
    stop: &dyn StopSignal,
    progress: &(dyn Fn(&EvalProgress) + Sync),
    lock: &ResultsLock,
) -> Result<Vec<EpisodeRecord>, EvalError> {
    opts.validate()?;
    if !lock.covers(&opts.out_dir) {
        return Err(EvalError::Options(format!(
            "the lock held is on {}, not on the results folder {}",
            lock.dir().display(),
            opts.out_dir.display()
        )));
    }
    let (mut jobs, skipped) = pending_jobs(set, opts)?;
    // neighbours share a scene: a worker keeps its scene loaded between jobs
    jobs.sort_by_key(|j| (set.episodes[j.episode].scene.clone(), j.episode, j.repeat));
    let writer = Mutex::new(ResultsWriter::append(&opts.results_path())?);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, EpisodeRecord)>> = Mutex::new(Vec::new());
    let first_error: Mutex<Option<EvalError>> = Mutex::new(None);
    let failed = AtomicBool::new(false);
    let scene_cache = SceneCache::default();
    let t0 = Instant::now();
    let total = jobs.len();
    std::thread::scope(|scope| {
        let mut workers = Vec::new();
        for w in 0..opts.workers.min(total.max(1)) {
            let live = if w == 0 { opts.live.as_ref() } else { None };
            let (next, writer, results, first_error, failed, jobs, scenes) = (
                &next,
                &writer,
                &results,
                &first_error,
                &failed,
                &jobs,
                &scene_cache,
            );
            workers.push(scope.spawn(move || {
                let mut loaded: Option<Loaded> = None;
                loop {
                    if stop.stop_requested() || failed.load(Ordering::SeqCst) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(job) = jobs.get(k) else { break };
                    let ep = &set.episodes[job.episode];
                    let criterion = opts.run.criterion(set.format.default_criterion());
                    match run_job(
                        ep,
                        criterion,
                        job.repeat,
                        opts,
                        backends,
                        &mut loaded,
                        scenes,
                        stop,
                        live,
                    ) {
                        Ok(Some(rec)) => {
                            let write = writer.lock().map(|mut w| w.write(&rec));
                            if let Ok(Err(e)) = write {
                                failed.store(true, Ordering::SeqCst);
                                first_error.lock().unwrap().get_or_insert(e.into());
                                break;
                            }
                            let mut res = results.lock().unwrap();
                            res.push((k, rec));
                            let n = res.len();
                            let sr =
                                res.iter().filter(|(_, r)| r.success).count() as f64 / n as f64;
                            let spl = res.iter().map(|(_, r)| r.spl as f64).sum::<f64>() / n as f64;
                            let elapsed = t0.elapsed().as_secs_f64();
                            let p = EvalProgress {
                                done: n,
                                total,
                                skipped,
                                success_rate: sr,
                                spl,
                                elapsed_seconds: elapsed,
                                eta_seconds: elapsed / n as f64 * (total - n) as f64,
                                last: &res[n - 1].1,
                            };
                            progress(&p);
                        }
                        Ok(None) => break, // interrupted
                        Err(e) => {
                            failed.store(true, Ordering::SeqCst);
                            first_error.lock().unwrap().get_or_insert(e);
                            break;
                        }
                    }
                }
            }));
        }
        // Each worker joined for real (pthread_join): the scope's own wait ends when the
        // closures return, before a thread's thread-specific data is torn down, and the GL
        // dispatch state Mesa's libglvnd keeps per thread was then freed while the process
        // exited, freeing it too (`double free or corruption` after an interrupted two-worker
        // eval, about 1 run in 75 under load).
        let panics: Vec<_> = workers.into_iter().filter_map(|w| w.join().err()).collect();
        if let Some(panic) = panics.into_iter().next() {
            std::panic::resume_unwind(panic);
        }
    });
    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e);
    }
    let mut res = results.into_inner().unwrap();
    res.sort_by_key(|(k, _)| *k);
    Ok(res.into_iter().map(|(_, r)| r).collect())
}
