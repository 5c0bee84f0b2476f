//! The episode loop in the simulator: capture the panorama, parse it, decide with memory, move
//! with the geometric controller, log everything, stop, measure.

use super::controller::{capture_turns, turns_to, Turn};
use super::decide::{Decider, DecisionMode, DecisionOutcome};
use super::failures::{ModelFailureCounts, OnModelFailure};
use super::observation::panorama_input;
use crate::client::request::encode_image;
use crate::client::ImageFormat;
use crate::mcap_log::{EpisodeLog, LogError, PinholeCalibration};
use crate::stop::StopSignal;
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::answer::{Distance, GlobalSummary, LocalDescription};
use panonav_panorama::ask::CallFailure;
use panonav_panorama::categories::same_category;
use panonav_panorama::parser::{CallRecord, ParsedPanorama, SceneParseError, SceneParser};
use panonav_panorama::DotGrid;
use panonav_sim::render::{capture_panorama, Renderer, ViewLayout};
use panonav_sim::{Action, AgentState, EpisodeMetrics, Simulator, SuccessCriterion};
use serde_json::json;
use std::collections::BTreeMap;
use std::time::Instant;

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
    /// MoveAhead steps per decision while not blocked.
    pub forward_steps: usize,
    /// Extra MoveAhead steps once the target is near, before Stop.
    pub approach_steps: usize,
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
            target: "sofa".into(),
            layout: ViewLayout::Full(6),
            memory_capacity: 5,
            memory_policy: MemoryPolicy::WhenFull,
            mode: DecisionMode::Decoupled,
            max_steps: 500,
            forward_steps: 6,
            approach_steps: 3,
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

/// A parse and decision slower than this counts as waiting for a model (see `waits`).
const SLOW_WAIT: std::time::Duration = std::time::Duration::from_millis(200);

/// Progress lines for the caller (stderr in the CLI).
pub type Progress<'a> = &'a mut dyn FnMut(&str);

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

/// Runs one episode. The simulator must have been `reset` with the goal.
///
/// `stop` is polled at check points: a requested stop ends the episode when the current step
/// is done (`interrupted`); a stop "now" also abandons the step after the panorama, the parse,
/// the decision, or an approach move (the model clients return [`panonav_panorama::ModelError::Interrupted`]
/// at once when they share its [`crate::Cancel`]). Either way the trajectory, the result record
/// and metadata are still written to the log. A plain `&AtomicBool` is a stop after the step.
#[allow(clippy::too_many_arguments)]
pub fn run_episode(
    sim: &mut Simulator,
    renderer: &mut Renderer,
    parser: &dyn SceneParser,
    decider: &dyn Decider,
    config: &EpisodeConfig,
    mut log: Option<&mut EpisodeLog>,
    stop: &dyn StopSignal,
    progress: Progress,
) -> Result<EpisodeReport, crate::AgentError> {
    let t0 = Instant::now();
    let mut memory: MemoryQueue<GlobalSummary> = MemoryQueue::new(config.memory_capacity.max(1))
        .map_err(|e| crate::AgentError::Config(e.to_string()))?;
    let mut trajectory = vec![pos3(sim.state())];
    let mut decision_points = Vec::new();
    let mut decisions = 0;
    let mut usage = ModelUsage::default();
    let mut tally = Tally {
        policy: config.on_model_failure,
        counts: ModelFailureCounts::default(),
        aborted: None,
    };
    let needs_gt = parser.needs_ground_truth();
    let e = sim.embodiment.clone();
    let ns = |t: &Instant| t.elapsed().as_nanos() as u64;
    let start = *sim.start_state();
    let mut interrupted = false;
    // whether the parser and decider wait (for a model): the log is then flushed before each
    // wait, so that a process killed during one loses nothing written before it; instant ones
    // (the offline default) leave the chunks to the log's own interval, which compresses better.
    // A model parser always counts as waiting; otherwise the last step's wait is the guess.
    let model_parser = !needs_gt;
    let mut waits = true;
    let act = |sim: &mut Simulator,
               a: Action,
               log: &mut Option<&mut EpisodeLog>,
               traj: &mut Vec<[f32; 3]>|
     -> Result<bool, crate::AgentError> {
        if sim.steps() >= config.max_steps {
            return Ok(true); // the step budget is spent: nothing moves any more
        }
        let out = sim.step(a);
        traj.push(pos3(&out.state));
        if let Some(l) = log.as_deref_mut() {
            let t = ns(&t0);
            log_pose(l, t, &out.state, e.camera_height)?;
            l.log_json(
                "/panonav/action",
                t,
                "panonav.Action",
                &action_schema(),
                &json!({
                    "step": sim.steps(), "action": a.to_string(), "collided": out.collided,
                    "geodesic_to_goal_m": finite(sim.geodesic_to_goal(&out.state.position)),
                }),
            )?;
        }
        Ok(out.collided)
    };
    if let Some(l) = log.as_deref_mut() {
        log_cameras(l, config.layout, &e)?;
        log_pose(l, 0, sim.state(), e.camera_height)?;
    }
    // the step count when the last decision began: a decision that moved nothing would repeat
    // itself forever (a 360° rig's panorama costs no steps, so a "found" on the last step, with
    // no room left to approach, came round again)
    let mut steps_at_last_decision = None;
    // the turns spent capturing panoramas (the cost of the views, counted in the steps)
    let mut capture_turn_count = 0;
    'episode: while sim.steps() < config.max_steps {
        if steps_at_last_decision == Some(sim.steps()) {
            break;
        }
        steps_at_last_decision = Some(sim.steps());
        if stop.stop_requested() {
            interrupted = true;
            break;
        }
        if waits {
            if let Some(l) = log.as_deref_mut() {
                // what is logged so far reaches the file before the next (long) wait
                l.flush()?;
            }
        }
        // 1. panorama (a single-camera robot turns a full circle for it)
        if !config.rig_360 {
            for t in capture_turns(config.layout, e.turn_deg) {
                if sim.steps() >= config.max_steps {
                    break 'episode; // the budget ran out while turning
                }
                sim.step(match t {
                    Turn::Left => Action::TurnLeft,
                    Turn::Right => Action::TurnRight,
                });
                capture_turn_count += 1;
            }
        }
        let pano = capture_panorama(renderer, sim.state(), &e, config.layout, needs_gt)
            .map_err(|e| crate::AgentError::Render(e.to_string()))?;
        let room = sim
            .scene
            .room_at(&sim.state().position)
            .map(|r| r.name.clone());
        let input = panorama_input(&sim.scene, &pano, &config.target, config.grid, room);
        if stop.stop_now() {
            interrupted = true;
            break;
        }
        // 2-3. parse (decoupled mode): a failed part is left out (a view unavailable, no
        // global summary), counted and logged as a fallback event
        let wait = Instant::now();
        let parsed: Option<ParsedPanorama> = match config.mode {
            DecisionMode::Decoupled => match parser.parse(&input) {
                Ok(p) => Some(p),
                Err(err) if stop.stop_now() => {
                    // cancelled calls are not a model failure: count them, and stop
                    usage.add(err.calls());
                    interrupted = true;
                    break 'episode;
                }
                Err(err) => {
                    progress(&format!(
                        "parse failed, the decision is the fallback: {err}"
                    ));
                    // the failed parse's calls (prompts, raw answers, errors) count and are logged
                    usage.add(err.calls());
                    tally.counts.parse_fallbacks += 1;
                    let model_failure = parse_error_failure(&err);
                    if model_failure.is_some() {
                        tally.counts.failed_calls += 1;
                    }
                    if let Some(l) = log.as_deref_mut() {
                        let t = ns(&t0);
                        log_calls(l, t, err.calls())?;
                        l.log_json(
                            "/panonav/error",
                            t,
                            "panonav.Error",
                            &json!({"type": "object", "properties": {
                                "step": {"type": "integer"}, "error": {"type": "string"}}}),
                            &json!({"step": sim.steps(), "error": err.to_string()}),
                        )?;
                        log_fallback(
                            l,
                            t,
                            &fallback_event(
                                sim.steps(),
                                "no_parse",
                                model_failure.as_ref().map(|f| f.purpose.as_str()),
                                None,
                                &err.to_string(),
                                tally.policy,
                            ),
                        )?;
                    }
                    if let Some(f) = model_failure.and_then(|f| tally.abort_on(&[f])) {
                        if let Some(l) = log.as_deref_mut() {
                            log_fallback(l, ns(&t0), &abort_event(sim.steps(), &f))?;
                        }
                        progress(&format!(
                            "--on-model-failure abort: the model call {} failed: {}",
                            f.purpose, f.error
                        ));
                        break 'episode;
                    }
                    None
                }
            },
            DecisionMode::OneStep => None,
        };
        if let Some(p) = &parsed {
            let events = tally.parse(sim.steps(), p, false);
            if p.is_partial() {
                progress(&partial_parse_line(p));
            }
            if let Some(l) = log.as_deref_mut() {
                let t = ns(&t0);
                for e in &events {
                    log_fallback(l, t, e)?;
                }
            }
            if let Some(f) = tally.abort_on(&p.failures) {
                usage.add(p.calls.iter());
                if let Some(l) = log.as_deref_mut() {
                    let t = ns(&t0);
                    log_calls(l, t, &p.calls)?;
                    log_fallback(l, t, &abort_event(sim.steps(), &f))?;
                }
                progress(&format!(
                    "--on-model-failure abort: the model call {} failed: {}",
                    f.purpose, f.error
                ));
                break 'episode;
            }
        }
        // 4-5. decide
        let outcome: DecisionOutcome = decider.decide(
            &config.target,
            &input,
            parsed.as_ref(),
            &memory,
            config.memory_policy,
        );
        waits = model_parser || wait.elapsed() > SLOW_WAIT;
        if stop.stop_now() {
            // the decision may be a fallback after cancelled calls: not carried out
            usage.add(parsed.iter().flat_map(|p| p.calls.iter()));
            usage.add(outcome.calls.iter());
            interrupted = true;
            break;
        }
        decisions += 1;
        let events = tally.decision(sim.steps(), &outcome);
        let all_calls = parsed
            .iter()
            .flat_map(|p| p.calls.iter())
            .chain(outcome.calls.iter());
        usage.add(all_calls);
        decision_points.push(pos3(sim.state()));
        if let Some(l) = log.as_deref_mut() {
            let t = ns(&t0);
            log_step(
                l,
                t,
                sim,
                &input,
                parsed.as_ref(),
                &outcome,
                &memory,
                config,
            )?;
            log_progress(l, t, sim, config, &trajectory, &decision_points)?;
            for e in &events {
                log_fallback(l, t, e)?;
            }
        }
        if let Some(f) = tally.abort_on(&outcome.failures) {
            if let Some(l) = log.as_deref_mut() {
                log_fallback(l, ns(&t0), &abort_event(sim.steps(), &f))?;
            }
            progress(&format!(
                "--on-model-failure abort: the model call {} failed: {}",
                f.purpose, f.error
            ));
            break;
        }
        // 6. memory (a step without a global summary adds nothing)
        if let Some(g) = parsed.as_ref().and_then(|p| p.global.as_ref()) {
            memory.push(g.clone());
        }
        let d = outcome.decision.direction;
        let angle = input
            .views
            .iter()
            .find(|v| v.direction == d)
            .map(|v| v.angle_deg)
            .unwrap_or(0.0);
        progress(&format!(
            "step {:>3}  decision {:>2}  direction {d} ({})  found {}  geodesic {:.2} m{}\n          {}",
            sim.steps(),
            decisions,
            panonav_panorama::Direction::new(d)
                .map(|x| x.angle_text())
                .unwrap_or_default(),
            outcome.decision.found,
            sim.geodesic_to_goal(&sim.state().position),
            if outcome.fallback.is_some() {
                "  [fallback]"
            } else {
                ""
            },
            outcome.decision.reason
        ));
        // 7. controller: turn to the direction (clockwise angle → right turns)
        let (a, k) = match turns_to(angle, e.turn_deg) {
            (Turn::Right, k) => (Action::TurnRight, k),
            (Turn::Left, k) => (Action::TurnLeft, k),
        };
        for _ in 0..k {
            act(sim, a, &mut log, &mut trajectory)?;
        }
        if outcome.decision.found {
            // approach: keep the target's dot column centred until it is near, then a few steps
            let mut near_steps = 0;
            let mut lost = 0;
            let mut sidesteps = 0;
            while sim.steps() + 1 < config.max_steps {
                // each approach move is a step of its own: a requested stop ends it here
                if stop.stop_requested() {
                    interrupted = true;
                    break 'episode;
                }
                if waits {
                    if let Some(l) = log.as_deref_mut() {
                        l.flush()?;
                    }
                }
                let ahead =
                    capture_panorama(renderer, sim.state(), &e, ViewLayout::Full(1), needs_gt)
                        .map_err(|e| crate::AgentError::Render(e.to_string()))?;
                let room = sim
                    .scene
                    .room_at(&sim.state().position)
                    .map(|r| r.name.clone());
                let one = panorama_input(&sim.scene, &ahead, &config.target, config.grid, room);
                let wait = Instant::now();
                if config.mode == DecisionMode::OneStep {
                    // one-step mode never uses the decoupled parser: the one-step decider is
                    // asked about the forward view; ahead while it still sees the target, Stop
                    // when it does and the way ahead is blocked (it is right in front)
                    let out =
                        decider.decide(&config.target, &one, None, &memory, config.memory_policy);
                    waits = model_parser || wait.elapsed() > SLOW_WAIT;
                    usage.add(out.calls.iter());
                    if stop.stop_now() {
                        interrupted = true;
                        break 'episode;
                    }
                    let events = tally.decision(sim.steps(), &out);
                    if let Some(l) = log.as_deref_mut() {
                        let t = ns(&t0);
                        log_calls(l, t, &out.calls)?;
                        l.log_json(
                            "/panonav/approach",
                            t,
                            "panonav.Approach",
                            &approach_schema(),
                            &json!({"step": sim.steps(), "local": null, "error": out.fallback,
                                "found": out.decision.found, "reason": out.decision.reason}),
                        )?;
                        for e in &events {
                            log_fallback(l, t, e)?;
                        }
                    }
                    if let Some(f) = tally.abort_on(&out.failures) {
                        if let Some(l) = log.as_deref_mut() {
                            log_fallback(l, ns(&t0), &abort_event(sim.steps(), &f))?;
                        }
                        break 'episode;
                    }
                    if !out.decision.found {
                        lost += 1;
                        if lost > 2 {
                            break; // lost it: back to exploring
                        }
                        act(sim, Action::TurnLeft, &mut log, &mut trajectory)?;
                        continue;
                    }
                    lost = 0;
                    if act(sim, Action::MoveAhead, &mut log, &mut trajectory)? {
                        act(sim, Action::Stop, &mut log, &mut trajectory)?;
                        break 'episode;
                    }
                    continue;
                }
                let parsed_one = parser.parse(&one);
                waits = model_parser || wait.elapsed() > SLOW_WAIT;
                let one_calls = match &parsed_one {
                    Ok(p) => p.calls.as_slice(),
                    Err(e) => e.calls(),
                };
                usage.add(one_calls);
                if stop.stop_now() {
                    interrupted = true;
                    break 'episode;
                }
                let (events, failed) = match &parsed_one {
                    Ok(p) => (
                        tally.parse(sim.steps(), p, true),
                        tally.abort_on(&p.failures),
                    ),
                    Err(e) => {
                        tally.counts.parse_fallbacks += 1;
                        let f = parse_error_failure(e);
                        if f.is_some() {
                            tally.counts.failed_calls += 1;
                        }
                        let event = fallback_event(
                            sim.steps(),
                            "no_parse",
                            f.as_ref().map(|f| f.purpose.as_str()),
                            None,
                            &e.to_string(),
                            tally.policy,
                        );
                        (vec![event], f.and_then(|f| tally.abort_on(&[f])))
                    }
                };
                if let Some(l) = log.as_deref_mut() {
                    let t = ns(&t0);
                    log_calls(l, t, one_calls)?;
                    let (local, error) = match &parsed_one {
                        Ok(p) => (
                            p.locals.first(),
                            p.failures
                                .iter()
                                .find(|f| f.purpose.starts_with("local:") && !f.retried)
                                .map(|f| f.error.clone()),
                        ),
                        Err(e) => (None, Some(e.to_string())),
                    };
                    l.log_json(
                        "/panonav/approach",
                        t,
                        "panonav.Approach",
                        &approach_schema(),
                        &json!({"step": sim.steps(), "local": local, "error": error}),
                    )?;
                    for e in &events {
                        log_fallback(l, t, e)?;
                    }
                    if let Some(f) = &failed {
                        log_fallback(l, t, &abort_event(sim.steps(), f))?;
                    }
                }
                if failed.is_some() {
                    break 'episode;
                }
                let local = parsed_one.ok().and_then(|p| p.locals.into_iter().next());
                let seen = local.as_ref().and_then(|l| {
                    l.objects
                        .iter()
                        .find(|o| same_category(&o.name, &config.target))
                        .cloned()
                });
                let Some(obj) = seen else {
                    lost += 1;
                    if lost > 2 {
                        break; // lost it: back to exploring
                    }
                    act(sim, Action::TurnLeft, &mut log, &mut trajectory)?;
                    continue;
                };
                lost = 0;
                let col = obj
                    .dot
                    .map(|d| d.col)
                    .unwrap_or(config.grid.cols.div_ceil(2));
                let near = matches!(obj.distance, Some(Distance::Near));
                if near_steps == 0 && col == 1 {
                    act(sim, Action::TurnLeft, &mut log, &mut trajectory)?;
                    continue;
                }
                if near_steps == 0 && col == config.grid.cols {
                    act(sim, Action::TurnRight, &mut log, &mut trajectory)?;
                    continue;
                }
                let blocked = act(sim, Action::MoveAhead, &mut log, &mut trajectory)?;
                if near {
                    near_steps += 1;
                }
                if near && (blocked || near_steps >= config.approach_steps) {
                    act(sim, Action::Stop, &mut log, &mut trajectory)?;
                    break 'episode;
                }
                if blocked {
                    // something in the way before the target: step around it (right, else left)
                    sidesteps += 1;
                    if sidesteps > 4 {
                        break; // back to exploring
                    }
                    let (first, back) = if sidesteps % 2 == 1 {
                        (Action::TurnRight, Action::TurnLeft)
                    } else {
                        (Action::TurnLeft, Action::TurnRight)
                    };
                    // a quarter turn, up to three steps along the obstacle, and back
                    for _ in 0..3 {
                        act(sim, first, &mut log, &mut trajectory)?;
                    }
                    let mut moved = 0;
                    for _ in 0..3 {
                        if act(sim, Action::MoveAhead, &mut log, &mut trajectory)? {
                            break;
                        }
                        moved += 1;
                    }
                    for _ in 0..3 {
                        act(sim, back, &mut log, &mut trajectory)?;
                    }
                    if moved == 0 {
                        continue;
                    }
                }
            }
            continue;
        }
        for k in 0..config.forward_steps {
            if sim.steps() >= config.max_steps {
                break;
            }
            if act(sim, Action::MoveAhead, &mut log, &mut trajectory)? {
                if k == 0 {
                    // blocked at once: sidestep by turning 30° right, else 30° left of it
                    act(sim, Action::TurnRight, &mut log, &mut trajectory)?;
                    if act(sim, Action::MoveAhead, &mut log, &mut trajectory)? {
                        act(sim, Action::TurnLeft, &mut log, &mut trajectory)?;
                        act(sim, Action::TurnLeft, &mut log, &mut trajectory)?;
                        act(sim, Action::MoveAhead, &mut log, &mut trajectory)?;
                    }
                }
                break;
            }
        }
    }
    let metrics = sim.metrics();
    let report = EpisodeReport {
        target: config.target.clone(),
        protocol: sim.goal().map(|g| g.criterion),
        metrics,
        decisions,
        capture_turns: capture_turn_count,
        fallbacks: tally.counts.decision_fallbacks,
        model_failures: {
            let mut c = tally.counts.clone();
            c.repaired_answers = usage.repaired;
            c
        },
        aborted: tally.aborted.clone(),
        interrupted,
        wall_seconds: t0.elapsed().as_secs_f64(),
        model_seconds: usage.seconds,
        model_calls: usage.calls,
        prompt_tokens: usage.prompt_tokens,
        completion_tokens: usage.completion_tokens,
        parser: parser.name(),
        decider: decider.name(),
        renderer: renderer.adapter_description(),
        start,
        trajectory,
        decision_points,
    };
    if let Some(l) = log {
        let t = ns(&t0);
        l.log_poses_in_frame(
            "/agent/trajectory",
            t,
            "world",
            &path_poses(&report.trajectory),
        )?;
        l.log_json(
            "/panonav/result",
            t,
            "panonav.EpisodeReport",
            &json!({"type": "object"}),
            &report,
        )?;
        let mut md = std::collections::BTreeMap::new();
        md.insert("success".into(), report.metrics.success.to_string());
        md.insert("spl".into(), format!("{:.4}", report.metrics.spl));
        md.insert(
            "distance_to_goal_m".into(),
            format!("{:.3}", report.metrics.distance_to_goal),
        );
        md.insert(
            "distance_to_object_m".into(),
            format!("{:.3}", report.metrics.distance_to_object),
        );
        if let Some(p) = &report.protocol {
            md.insert("protocol".into(), p.describe());
        }
        md.insert("steps".into(), report.metrics.steps.to_string());
        md.insert(
            "path_length_m".into(),
            format!("{:.3}", report.metrics.path_length),
        );
        md.insert("interrupted".into(), report.interrupted.to_string());
        md.insert(
            "model_failures".into(),
            serde_json::to_string(&report.model_failures).unwrap_or_default(),
        );
        if let Some(a) = &report.aborted {
            md.insert("aborted".into(), a.clone());
        }
        l.write_metadata("result", md)?;
    }
    Ok(report)
}

fn finite(x: f32) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

fn pos3(s: &AgentState) -> [f32; 3] {
    [s.position.x, s.position.y, s.position.z]
}

fn quat(s: &AgentState) -> [f64; 4] {
    let q = s.world_from_agent().rotation;
    [q.i as f64, q.j as f64, q.k as f64, q.w as f64]
}

fn action_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"}, "action": {"type": "string"}, "collided": {"type": "boolean"},
        "geodesic_to_goal_m": {"type": ["number", "null"]}}})
}

fn log_pose(
    l: &mut EpisodeLog,
    t: u64,
    s: &AgentState,
    camera_height: f32,
) -> Result<(), crate::AgentError> {
    let p = [
        s.position.x as f64,
        s.position.y as f64,
        s.position.z as f64,
    ];
    l.log_frame_transform("/tf", t, "world", "base_link", p, quat(s))?;
    let cam = s.world_from_camera(camera_height, 0.0);
    let q = cam.rotation;
    l.log_frame_transform(
        "/tf",
        t,
        "world",
        "camera",
        [
            cam.translation.x as f64,
            cam.translation.y as f64,
            cam.translation.z as f64,
        ],
        [q.i as f64, q.j as f64, q.k as f64, q.w as f64],
    )?;
    l.log_pose_in_frame("/agent/pose", t, "world", p, quat(s))?;
    Ok(())
}

/// Once per episode: each view's pinhole calibration and the transform from the agent's frame
/// to that view's optical frame (`camera_<d>`: +x right, +y down, +z forward), so that viewers
/// can place the logged images.
fn log_cameras(
    l: &mut EpisodeLog,
    layout: ViewLayout,
    e: &panonav_sim::Embodiment,
) -> Result<(), crate::AgentError> {
    use nalgebra::{UnitQuaternion, Vector3};
    let cal = PinholeCalibration::from_hfov(
        e.image_width,
        e.image_height,
        (e.hfov_deg as f64).to_radians(),
    );
    for (d, angle) in layout.directions() {
        let frame = format!("camera_{d}");
        l.log_camera_calibration(&format!("/camera/{d}/calibration"), 0, &frame, &cal)?;
        // clockwise is a negative yaw; the glTF camera (y up, -z forward) to the optical frame
        // is half a turn about x
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -(angle as f64).to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        l.log_frame_transform(
            "/tf",
            0,
            "base_link",
            &frame,
            [0.0, e.camera_height as f64, 0.0],
            [q.i, q.j, q.k, q.w],
        )?;
    }
    Ok(())
}

fn parse_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"},
        "source": {"type": "object"},
        "locals": {"type": "array", "items": LocalDescription::json_schema(),
            "description": "the available views' local descriptions"},
        "global": {"anyOf": [GlobalSummary::json_schema(), {"type": "null"}],
            "description": "null when the global summary's model call failed"},
        "unavailable": {"type": "array", "items": {"type": "integer"},
            "description": "directions whose local description failed"}}})
}

fn call_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "purpose": {"type": "string"}, "prompt": {"type": "string"},
        "raw_answer": {"type": "string"}, "seconds": {"type": "number"},
        "prompt_tokens": {"type": ["integer", "null"]},
        "completion_tokens": {"type": ["integer", "null"]},
        "repaired": {"type": "boolean"}, "error": {"type": ["string", "null"]}}})
}

fn approach_schema() -> serde_json::Value {
    json!({"type": "object", "description": "the forward view parsed (decoupled mode) or asked about (one-step mode: found, reason) while approaching the target",
        "properties": {
        "step": {"type": "integer"},
        "local": {"anyOf": [LocalDescription::json_schema(), {"type": "null"}]},
        "error": {"type": ["string", "null"]},
        "found": {"type": "boolean"},
        "reason": {"type": "string"}}})
}

fn fallback_schema() -> serde_json::Value {
    json!({"type": "object",
        "description": "a model failure and what was done instead (--on-model-failure)",
        "properties": {
        "step": {"type": "integer"},
        "event": {"type": "string", "enum": ["retry", "view_unavailable", "no_global_summary",
            "no_parse", "decision_fallback", "abort"]},
        "purpose": {"type": ["string", "null"],
            "description": "the failed call: local:<direction>, global, decision, onestep"},
        "direction": {"type": ["integer", "null"],
            "description": "the unavailable view, or the fallback decision's direction"},
        "error": {"type": "string"},
        "policy": {"type": "string", "description": "skip, retry:N or abort"}}})
}

fn fallback_event(
    step: usize,
    event: &str,
    purpose: Option<&str>,
    direction: Option<u8>,
    error: &str,
    policy: OnModelFailure,
) -> serde_json::Value {
    json!({"step": step, "event": event, "purpose": purpose, "direction": direction,
        "error": error, "policy": policy.to_string()})
}

fn abort_event(step: usize, f: &CallFailure) -> serde_json::Value {
    fallback_event(
        step,
        "abort",
        Some(&f.purpose),
        None,
        &f.error,
        OnModelFailure::Abort,
    )
}

fn log_fallback(
    l: &mut EpisodeLog,
    t: u64,
    event: &serde_json::Value,
) -> Result<(), crate::AgentError> {
    l.log_json(
        "/panonav/fallback",
        t,
        "panonav.Fallback",
        &fallback_schema(),
        event,
    )?;
    Ok(())
}

fn log_calls(l: &mut EpisodeLog, t: u64, calls: &[CallRecord]) -> Result<(), crate::AgentError> {
    for c in calls {
        l.log_json(
            "/panonav/model_call",
            t,
            "panonav.CallRecord",
            &call_schema(),
            c,
        )?;
    }
    Ok(())
}

/// A parse error that is a model failure (a custom parser's model or answer error), as the
/// failure it is; `None` for the others (no views, no ground truth, a prompt error).
fn parse_error_failure(e: &SceneParseError) -> Option<CallFailure> {
    use panonav_panorama::ask::FailureKind;
    let (purpose, kind) = match e {
        SceneParseError::Model { purpose, .. } => (purpose, FailureKind::Model),
        SceneParseError::Answer { purpose, .. } => (purpose, FailureKind::Answer),
        _ => return None,
    };
    Some(CallFailure {
        purpose: purpose.clone(),
        kind,
        error: e.to_string(),
        attempt: 0,
        retried: false,
    })
}

/// The progress line of a partial parse.
fn partial_parse_line(p: &ParsedPanorama) -> String {
    let mut parts = Vec::new();
    let why = |purpose: &str| {
        p.failures
            .iter()
            .rev()
            .find(|f| f.purpose == purpose)
            .map(|f| f.error.clone())
            .unwrap_or_default()
    };
    for d in &p.unavailable {
        parts.push(format!(
            "direction {d} unavailable ({})",
            why(&format!("local:{d}"))
        ));
    }
    if p.global.is_none() {
        parts.push(format!(
            "no global summary ({}; memory not updated)",
            why("global")
        ));
    }
    format!(
        "parse partial: {}; deciding from {} of {} directions",
        parts.join("; "),
        p.locals.len(),
        p.locals.len() + p.unavailable.len()
    )
}

/// The episode's failure counts and the `--on-model-failure` verdicts.
struct Tally {
    policy: OnModelFailure,
    counts: ModelFailureCounts,
    aborted: Option<String>,
}

impl Tally {
    fn failures(&mut self, failures: &[CallFailure]) {
        self.counts.failed_calls += failures.len();
        self.counts.retried_calls += failures.iter().filter(|f| f.retried).count();
    }

    fn retry_events(&self, step: usize, failures: &[CallFailure]) -> Vec<serde_json::Value> {
        failures
            .iter()
            .filter(|f| f.retried)
            .map(|f| fallback_event(step, "retry", Some(&f.purpose), None, &f.error, self.policy))
            .collect()
    }

    /// Counts a parse; its fallback events. `approach`: the forward view's parse while
    /// approaching, where only the view counts (its global summary is not used).
    fn parse(&mut self, step: usize, p: &ParsedPanorama, approach: bool) -> Vec<serde_json::Value> {
        self.failures(&p.failures);
        let mut events = self.retry_events(step, &p.failures);
        let last = |purpose: &str| {
            p.failures
                .iter()
                .rev()
                .find(|f| f.purpose == purpose)
                .map(|f| f.error.clone())
                .unwrap_or_default()
        };
        for &d in &p.unavailable {
            let purpose = format!("local:{d}");
            events.push(fallback_event(
                step,
                "view_unavailable",
                Some(&purpose),
                Some(d),
                &last(&purpose),
                self.policy,
            ));
        }
        self.counts.unavailable_views += p.unavailable.len();
        if !approach && p.global.is_none() {
            self.counts.missing_summaries += 1;
            events.push(fallback_event(
                step,
                "no_global_summary",
                Some("global"),
                None,
                &last("global"),
                self.policy,
            ));
        }
        if !p.unavailable.is_empty() || (!approach && p.global.is_none()) {
            self.counts.parse_fallbacks += 1;
        }
        events
    }

    /// Counts a decision; its fallback events.
    fn decision(&mut self, step: usize, o: &DecisionOutcome) -> Vec<serde_json::Value> {
        self.failures(&o.failures);
        let mut events = self.retry_events(step, &o.failures);
        if let Some(why) = &o.fallback {
            self.counts.decision_fallbacks += 1;
            events.push(fallback_event(
                step,
                "decision_fallback",
                o.failures.last().map(|f| f.purpose.as_str()),
                Some(o.decision.direction),
                why,
                self.policy,
            ));
        }
        events
    }

    /// Under `abort`, the first failure among `failures` ends the episode: it is returned
    /// (and kept as the reason).
    fn abort_on(&mut self, failures: &[CallFailure]) -> Option<CallFailure> {
        if self.policy != OnModelFailure::Abort {
            return None;
        }
        let f = failures.first()?.clone();
        self.abort(&f);
        Some(f)
    }

    fn abort(&mut self, f: &CallFailure) {
        self.aborted
            .get_or_insert_with(|| format!("the model call {} failed: {}", f.purpose, f.error));
    }
}

fn memory_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"}, "capacity": {"type": "integer"}, "full": {"type": "boolean"},
        "used_in_decision": {"type": "boolean"},
        "entries": {"type": "array", "items": GlobalSummary::json_schema()}}})
}

fn decision_schema() -> serde_json::Value {
    json!({"type": "object", "properties": {
        "step": {"type": "integer"},
        "direction": {"type": "integer", "minimum": 1, "maximum": 6},
        "found": {"type": "boolean"}, "reason": {"type": "string"},
        "fallback": {"type": ["string", "null"]},
        "position": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3,
            "description": "agent position (x, y, z) in the world frame, metres"},
        "yaw_rad": {"type": "number"},
        "geodesic_to_goal_m": {"type": ["number", "null"]}}})
}

/// At each decision: the path so far (`/agent/path`, for the 3D panel) and the top-down map
/// with it (`/map/topdown`, the figure of `panonav plot`), so that a viewer watching live or
/// replaying the log sees where the agent has been.
/// A walked path as poses for `PosesInFrame` (positions; identity orientations).
fn path_poses(trajectory: &[[f32; 3]]) -> Vec<([f64; 3], [f64; 4])> {
    trajectory
        .iter()
        .map(|p| {
            (
                [p[0] as f64, p[1] as f64, p[2] as f64],
                [0.0, 0.0, 0.0, 1.0],
            )
        })
        .collect()
}

fn log_progress(
    l: &mut EpisodeLog,
    t: u64,
    sim: &Simulator,
    config: &EpisodeConfig,
    trajectory: &[[f32; 3]],
    decision_points: &[[f32; 3]],
) -> Result<(), crate::AgentError> {
    l.log_poses_in_frame("/agent/path", t, "world", &path_poses(trajectory))?;
    let map = crate::plot::progress_map(sim, &config.target, trajectory, decision_points);
    l.log_rgb_image("/map/topdown", t, "map", &map, None)?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
fn log_step(
    l: &mut EpisodeLog,
    t: u64,
    sim: &Simulator,
    input: &panonav_panorama::parser::PanoramaInput,
    parsed: Option<&ParsedPanorama>,
    outcome: &DecisionOutcome,
    memory: &MemoryQueue<GlobalSummary>,
    config: &EpisodeConfig,
) -> Result<(), crate::AgentError> {
    log_pose(l, t, sim.state(), sim.embodiment.camera_height)?;
    // encoding the twelve images is most of the logging work: one thread per view
    let (format, quality) = (config.log_image_format, config.jpeg_quality);
    let encoded = std::thread::scope(|s| {
        let jobs: Vec<_> = input
            .views
            .iter()
            .map(|v| {
                s.spawn(move || {
                    let rgb = encode_image(&v.rgb, format, quality)?;
                    let dots = encode_image(&v.dots, format, quality)?;
                    Ok::<_, panonav_panorama::ModelError>((v.direction, rgb, dots))
                })
            })
            .collect();
        jobs.into_iter()
            .map(|j| j.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect::<Result<Vec<_>, _>>()
    })
    .map_err(|e| LogError::BadInput(format!("a view for the log: {e}")))?;
    for (d, (mime, rgb), (_, dots)) in encoded {
        let frame = format!("camera_{d}");
        let fmt = mime.trim_start_matches("image/");
        l.log_compressed_image(&format!("/camera/{d}/image"), t, &frame, fmt, &rgb)?;
        l.log_compressed_image(&format!("/camera/{d}/dots"), t, &frame, fmt, &dots)?;
    }
    if let Some(p) = parsed {
        l.log_json(
            "/panonav/parse",
            t,
            "panonav.ParsedPanorama",
            &parse_schema(),
            &json!({
            "step": sim.steps(), "source": p.source, "locals": p.locals, "global": p.global,
            "unavailable": p.unavailable}),
        )?;
    }
    for c in parsed
        .iter()
        .flat_map(|p| p.calls.iter())
        .chain(outcome.calls.iter())
    {
        l.log_json(
            "/panonav/model_call",
            t,
            "panonav.CallRecord",
            &call_schema(),
            c,
        )?;
    }
    let entries: Vec<&GlobalSummary> = memory.iter().collect();
    l.log_json(
        "/panonav/memory",
        t,
        "panonav.MemoryQueue",
        &memory_schema(),
        &json!({
        "step": sim.steps(), "capacity": memory.capacity(), "full": memory.is_full(),
        "used_in_decision": outcome.used_memory, "entries": entries}),
    )?;
    let s = sim.state();
    l.log_json(
        "/panonav/decision",
        t,
        "panonav.Decision",
        &decision_schema(),
        &json!({
        "step": sim.steps(), "direction": outcome.decision.direction, "found": outcome.decision.found,
        "reason": outcome.decision.reason, "fallback": outcome.fallback,
        "position": pos3(s), "yaw_rad": s.yaw,
        "geodesic_to_goal_m": finite(sim.geodesic_to_goal(&s.position))}),
    )?;
    Ok(())
}

/// Model calls, time and tokens of an episode so far.
#[derive(Debug, Default)]
struct ModelUsage {
    calls: usize,
    /// Repair calls whose answer was read.
    repaired: usize,
    seconds: f64,
    prompt_tokens: u64,
    completion_tokens: u64,
}

impl ModelUsage {
    fn add<'a>(&mut self, calls: impl IntoIterator<Item = &'a CallRecord>) {
        for c in calls {
            self.calls += 1;
            if c.repaired && c.error.is_none() {
                self.repaired += 1;
            }
            self.seconds += c.seconds;
            self.prompt_tokens += c.prompt_tokens.unwrap_or(0);
            self.completion_tokens += c.completion_tokens.unwrap_or(0);
        }
    }
}
