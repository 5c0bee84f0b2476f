//! The `panonav` command line: maps the flags (`cli.rs`) to the library's options, prints
//! what it returns and sets the exit code.

mod cli;
mod logging;
mod print;
mod signals;
mod tools;

use anyhow::{anyhow, Context, Result};
use clap::Parser;
use cli::{AgentArgs, Cli, Command, EvalSub, RunArgs, SceneCommand};
use panonav_agent::client::{AgentModelsConfig, ModelConfig};
use panonav_agent::eval::{self, EvalOptions, EvalSuite};
use panonav_agent::job::EpisodeJob;
use panonav_agent::live::{LiveOptions, LiveServer};
use panonav_agent::setup::{Backends, RunOptions};
use panonav_agent::{defaults, Stop, StopSignal};
use panonav_panorama::{draw_dot_matrix, DotGrid};
use panonav_sim::render::image_io;

/// Exit codes scripts can rely on.
const EXIT_FAILURE: i32 = 1; // the episode ran but did not succeed
const EXIT_INPUT: i32 = 2; // bad input: scene, target, options
const EXIT_MODEL_FAILURE: i32 = 3; // --on-model-failure abort ended the episode at a failed call
const EXIT_INTERRUPTED: i32 = 130; // SIGINT; SIGTERM gives 143, SIGHUP 129 (128 + the signal)

fn main() {
    // Mesa warns without it; a private folder keeps the output clean
    panonav_sim::render::ensure_runtime_dir();
    let cli = Cli::parse();
    let quiet = match &cli.command {
        Command::Run(a) => a.quiet,
        Command::Eval(e) => e.run.quiet,
        _ => false,
    };
    logging::init(cli.verbose, quiet);
    let code = match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", panonav_sim::format_chain(e.as_ref()));
            // an error on the way out of a signalled run is still that signal's exit
            signals::last_exit_code().unwrap_or(EXIT_INPUT)
        }
    };
    std::process::exit(code);
}

fn dispatch(cli: Cli) -> Result<i32> {
    match cli.command {
        Command::Run(args) => run(args),
        Command::Scene(SceneCommand::Gen {
            seed,
            rooms,
            storeys,
            furniture,
            output,
        }) => tools::scene_gen(seed, rooms, storeys, furniture, &output),
        Command::Scene(SceneCommand::Info { source, json }) => tools::scene_info(&source, json),
        Command::Sim(args) => tools::sim_cmd(args),
        Command::Render(args) => tools::render_cmd(args),
        Command::Plot(args) => {
            use panonav_agent::plot::{plot_episode_with, PlotFormat, PlotStyle};
            let format = args
                .format
                .unwrap_or_else(|| PlotFormat::from_path(&args.output));
            let style = PlotStyle {
                objects: !args.no_objects,
                ..Default::default()
            };
            let info = plot_episode_with(&args.log, &args.output, &style, format)?;
            if let Some(why) = &info.truncated {
                eprintln!("warning: the log was truncated: {why}");
            }
            eprintln!("wrote {}", args.output.display());
            Ok(0)
        }
        Command::Episodes(cmd) => tools::episodes_cmd(cmd),
        Command::Eval(cmd) => eval_cmd(cmd),
        Command::Layout(args) => {
            let json = panonav_agent::live::LAYOUT_JSON;
            match &args.output {
                Some(p) => {
                    std::fs::write(p, json)
                        .with_context(|| format!("cannot write {}", p.display()))?;
                    eprintln!("wrote {}", p.display());
                }
                None => print!("{json}"),
            }
            Ok(0)
        }
        Command::Dots(args) => {
            let grid: DotGrid = args.grid;
            let img = image::open(&args.input)
                .with_context(|| format!("cannot read image {}", args.input.display()))?
                .to_rgb8();
            let out = draw_dot_matrix(&img, grid);
            image_io::save_image(&out, &args.output)
                .with_context(|| format!("cannot write {}", args.output.display()))?;
            Ok(0)
        }
    }
}

/// The model settings from the config file and flags (flags win).
fn models_config(args: &AgentArgs) -> Result<AgentModelsConfig> {
    let mut cfg = match &args.config {
        Some(p) => AgentModelsConfig::load(p)?,
        None => AgentModelsConfig::default(),
    };
    let apply = |slot: &mut Option<ModelConfig>, url: &Option<String>, model: &Option<String>| {
        if let Some(u) = url {
            let m = model
                .clone()
                .or_else(|| slot.as_ref().map(|c| c.model.clone()))
                .unwrap_or_else(|| "default".into());
            let mut c = slot
                .take()
                .unwrap_or_else(|| ModelConfig::new(u.clone(), m.clone()));
            c.base_url = u.clone();
            c.model = m;
            *slot = Some(c);
        } else if let (Some(m), Some(c)) = (model, slot.as_mut()) {
            c.model = m.clone();
        }
    };
    apply(&mut cfg.mllm, &args.mllm_url, &args.mllm_model);
    apply(&mut cfg.llm, &args.llm_url, &args.llm_model);
    if let Some(k) = &args.api_key_env {
        for c in [cfg.mllm.as_mut(), cfg.llm.as_mut()].into_iter().flatten() {
            c.api_key_env = Some(k.clone());
        }
    }
    Ok(cfg)
}

/// The agent options of the flags.
fn run_options(a: &AgentArgs) -> RunOptions {
    RunOptions {
        views: a.views,
        memory: a.memory,
        memory_policy: a.memory_policy,
        one_step: a.one_step,
        max_steps: a.max_steps,
        rig_360: a.rig_360,
        success: a.success,
        success_distance: a.success_distance,
        sliding: a.sliding,
        prompts: a.prompts.clone(),
        on_model_failure: a.on_model_failure,
        goal_steps: a.goal_steps,
        approach_steps: a.approach_steps,
        forward_steps: a.forward_steps,
        stop_distance: a.stop_distance,
        max_goal: a.max_goal,
    }
}

/// The live view of `--live`, bound now (a bad or busy address is an error before any work),
/// after waiting `--live-wait` for a viewer.
fn start_live(a: &cli::LiveArgs, quiet: bool) -> Result<Option<LiveServer>> {
    let Some(addr) = a.live else {
        return Ok(None);
    };
    let server = LiveServer::start(LiveOptions {
        max_viewers: a.live_max_viewers,
        ..LiveOptions::new(addr)
    })?;
    let a_ = server.addr();
    // printed even with --quiet: the viewer needs it
    eprintln!("live     ws://{a_}  (Foxglove or Lichtblick: Open connection, Foxglove WebSocket)");
    if !a_.ip().is_loopback() {
        eprintln!(
            "warning: the live view on {a_} is reachable from other machines, without \
             authentication: it shows the episode's images, prompts and answers"
        );
    }
    if let Some(secs) = a.live_wait {
        if !quiet {
            eprintln!("live     waiting up to {secs} s for a viewer");
        }
        if !server.wait_for_client(std::time::Duration::from_secs_f32(secs)) {
            eprintln!("live     no viewer connected within {secs} s; starting anyway");
        }
    }
    Ok(Some(server))
}

fn run(args: RunArgs) -> Result<i32> {
    let stop = Stop::new();
    let signals = signals::install(stop.clone(), "The summary follows.");
    let job = EpisodeJob {
        source: args.source.to_source(),
        target: args.target.clone(),
        start: args.start,
        yaw_deg: args.yaw,
        seed: args.seed,
        min_distance: args.min_distance,
        log: args.log.clone(),
        options: run_options(&args.agent),
    };
    let backends =
        Backends::from_config_cancellable(&models_config(&args.agent)?, stop.cancel_token())?;
    let episode = job.prepare(&backends)?;
    for w in episode.sim.warnings() {
        eprintln!("warning: {w}");
    }
    if !args.quiet {
        print::episode_setup(&episode, &job.target, &backends);
        eprintln!("on model failure {}", job.options.on_model_failure);
    }
    // the live view: bound before the episode so that a bad or busy address is an error now
    let live = start_live(&args.live, args.quiet)?;
    // from here a signal only stops the episode: the log is finished, the summary printed
    signals.protect();
    let quiet = args.quiet;
    let mut progress = |s: &str| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let outcome = episode.run(live.as_ref().map(LiveServer::tap), &stop, &mut progress)?;
    let report = &outcome.report;
    if args.json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        print::episode_report(report);
    }
    if let Some(server) = live {
        // a signal now cuts the viewers' drain short
        eprintln!(
            "live     {}",
            server.shutdown_unless(&|| stop.stop_requested())
        );
    }
    if let Some(s) = &outcome.log {
        eprintln!(
            "log      {} ({} messages, {} bytes)",
            s.path.display(),
            s.total_messages,
            s.bytes
        );
    }
    if let Some(why) = &report.aborted {
        eprintln!(
            "error: --on-model-failure abort ended the episode: {why}; the figures are for the \
             steps before it"
        );
    }
    Ok(if report.interrupted {
        signals.exit_code().unwrap_or(EXIT_INTERRUPTED)
    } else if report.aborted.is_some() {
        EXIT_MODEL_FAILURE
    } else if report.metrics.success {
        0
    } else {
        EXIT_FAILURE
    })
}

/// `eval merge` and `eval report`.
fn eval_tool(sub: EvalSub) -> Result<i32> {
    match sub {
        EvalSub::Merge { inputs, output } => {
            let merged = eval::merge_into(&inputs, &output)?;
            println!("{}", merged.summary.to_markdown());
            eprintln!(
                "merged {} records from {} inputs into {}",
                merged.records.len(),
                inputs.len(),
                merged.path.display()
            );
            Ok(0)
        }
        EvalSub::Report { results, output } => {
            let r = eval::write_report(&results, &output)?;
            eprintln!(
                "wrote {} ({} records, {} trajectory figures)",
                output.display(),
                r.records,
                r.figures
            );
            Ok(0)
        }
    }
}

/// What `eval` is about to run, and the ground-truth warning (printed whatever --quiet says).
fn eval_header(
    a: &cli::EvalRunArgs,
    episodes: &std::path::Path,
    n_episodes: usize,
    suite: &EvalSuite,
    backends: &Backends,
) {
    if !a.quiet {
        eprintln!(
            "episodes {} ({} episodes × {} runs{}), {} configuration(s), {} worker(s)",
            episodes.display(),
            n_episodes,
            suite.base.repeats,
            a.shard
                .map(|s| format!(", shard {}/{}", s.index, s.count))
                .unwrap_or_default(),
            suite.variants(backends).len(),
            a.workers
        );
        if backends.is_offline() {
            eprintln!(
                "backends offline default: GROUND-TRUTH parser + heuristic planner (not a model)"
            );
        }
        eprintln!("on model failure {}", suite.base.run.on_model_failure);
        eprintln!(
            "surface  --navmesh {}{}",
            a.grid.navmesh,
            match a.grid.navmesh {
                panonav_sim::NavMeshChoice::Auto =>
                    " (each scene's .navmesh where one lies beside it, else built)",
                panonav_sim::NavMeshChoice::Build => " (built from each scene)",
                panonav_sim::NavMeshChoice::Recast =>
                    " (a Recast navmesh of each scene, built at load)",
                panonav_sim::NavMeshChoice::File(_) => " (this file for every scene)",
            }
        );
    }
    // a model decides from the simulator's ground truth: say so, whatever --quiet says
    if backends.mllm.is_none() && backends.llm.is_some() {
        eprintln!(
            "warning: the parser is the simulator's GROUND TRUTH (no --mllm-url / [mllm]) while \
             a model decides: these results measure the decision model on perfect scene \
             descriptions, not PanoNav's perception"
        );
    }
}

fn eval_cmd(cmd: cli::EvalCommand) -> Result<i32> {
    use panonav_sim::episodes::{load_episode_set, sample::HabitatSampling};
    if let Some(sub) = cmd.sub {
        return eval_tool(sub);
    }
    let a = cmd.run;
    let episodes = a
        .episodes
        .clone()
        .ok_or_else(|| anyhow!("give the episode set: panonav eval EPISODES"))?;
    let stop = Stop::new();
    let signals = signals::install(
        stop.clone(),
        "Results so far are kept; the interrupted episodes get no record (run again to \
         resume).",
    );
    let sampling = HabitatSampling {
        num_episode_sample: a.num_episode_sample,
        seed: a.habitat_seed,
        shuffle: !a.habitat_file_order,
        group_by_scene: !a.habitat_file_order,
    };
    let set = load_episode_set(&episodes, a.scenes_dir.as_deref(), &sampling)?;
    for w in &set.warnings {
        eprintln!("warning: {w}");
    }
    if set.episodes.is_empty() {
        anyhow::bail!("{} has no episodes", episodes.display());
    }
    let base = EvalOptions {
        run: run_options(&a.agent),
        variant: defaults::VARIANT.into(),
        repeats: defaults::REPEATS,
        workers: a.workers,
        shard: a.shard,
        out_dir: a.out.clone(),
        write_logs: a.logs,
        resume: !a.no_resume,
        escape_radius: a.escape_radius,
        cell: a.grid.cell,
        grid_limits: a.grid.limits(),
        navmesh: a.grid.navmesh.clone(),
        live: None,
    };
    let mut suite = EvalSuite::new(base, a.ablation.clone(), a.deadlock_test, a.repeats);
    let backends =
        Backends::from_config_cancellable(&models_config(&a.agent)?, stop.cancel_token())?;
    // one evaluation at a time in a results folder: refused at once, naming the holder, while
    // another one runs there; held until the summary is written
    let lock = eval::ResultsLock::acquire(&a.out)?;
    eval_header(&a, &episodes, set.episodes.len(), &suite, &backends);
    // bound before any episode: a bad or busy address is an error now
    let live = start_live(&a.live, a.quiet)?;
    suite.base.live = live.as_ref().map(LiveServer::tap);
    let t0 = std::time::Instant::now();
    // from here a signal stops the workers, which finish their logs; the summary is written
    signals.protect();
    let lines = print::EvalLines::new(a.quiet);
    let all = suite.run_locked(&set, &backends, &stop, &lock, &lines)?;
    let summaries = suite.summarize()?;
    if let Some(by) = &summaries.by_configuration {
        println!("{}", by.to_markdown());
    }
    println!("{}", summaries.summary.to_markdown());
    if let Some(server) = live {
        eprintln!(
            "live     {}",
            server.shutdown_unless(&|| stop.stop_requested())
        );
    }
    let secs = t0.elapsed().as_secs_f64();
    let hours = secs / 3600.0;
    eprintln!(
        "{} episode runs in this invocation in {} ({:.0} episodes/hour); {} records in {}; summary.json/.csv written",
        all.len(),
        print::fmt_secs(secs),
        if hours > 0.0 { all.len() as f64 / hours } else { 0.0 },
        summaries.records,
        a.out.join("results.jsonl").display()
    );
    Ok(if stop.stop_requested() {
        signals.exit_code().unwrap_or(EXIT_INTERRUPTED)
    } else {
        0
    })
}
