//! The `panonav` command line.

mod cli;
mod signals;

use anyhow::{anyhow, bail, Context, Result};
use clap::Parser;
use cli::{AgentArgs, Cli, Command, EvalSub, RunArgs, SceneCommand, SceneSource};
use nalgebra::Point3;
use panonav_agent::client::{AgentModelsConfig, ModelConfig};
use panonav_agent::episode::run_episode;
use panonav_agent::live::{LiveOptions, LiveServer};
use panonav_agent::mcap_log::EpisodeLog;
use panonav_agent::setup::{
    build_agent, floor_at, load_scene_source, make_renderer, AgentParts, Backends, RunOptions,
};
use panonav_agent::{Stop, StopSignal};
use panonav_panorama::{draw_dot_matrix, DotGrid};
use panonav_sim::house::{generate_house, write_house, HouseSpec};
use panonav_sim::render::{capture_panorama, image_io, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::{
    parse_actions, AgentState, Embodiment, GridLimits, Scene, Simulator, SuccessCriterion,
};
use std::sync::Arc;

/// Exit codes scripts can rely on.
const EXIT_FAILURE: i32 = 1; // the episode ran but did not succeed
const EXIT_INPUT: i32 = 2; // bad input: scene, target, options
const EXIT_MODEL_FAILURE: i32 = 3; // --on-model-failure abort ended the episode at a failed call
const EXIT_INTERRUPTED: i32 = 130; // SIGINT; SIGTERM gives 143, SIGHUP 129 (128 + the signal)

fn main() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        // Mesa warns without it; a private folder keeps the output clean
        let dir = std::env::temp_dir().join(format!("panonav-xdg-{}", std::process::id()));
        if std::fs::create_dir_all(&dir).is_ok() {
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700));
            }
            std::env::set_var("XDG_RUNTIME_DIR", &dir);
        }
    }
    let cli = Cli::parse();
    let code = match dispatch(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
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
            furniture,
            output,
        }) => {
            let scene = generate_house(&HouseSpec {
                seed,
                rooms,
                furniture_dir: furniture,
                relocate: None,
            })?;
            write_house(&scene, &output)?;
            eprintln!(
                "wrote {} ({} rooms, {} objects, {} triangles) and its objects sidecar",
                output.display(),
                scene.rooms.len(),
                scene.objects.len(),
                scene.triangle_count()
            );
            Ok(0)
        }
        Command::Scene(SceneCommand::Info { source, json }) => scene_info(&source, json),
        Command::Sim(args) => sim_cmd(args),
        Command::Render(args) => render_cmd(args),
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
        Command::Episodes(cmd) => episodes_cmd(cmd),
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

fn load(source: &SceneSource) -> Result<Arc<Scene>> {
    Ok(load_scene_source(source.scene.as_deref(), source.z_up)?.0)
}

fn floor_hint(source: &SceneSource) -> Option<f32> {
    source.scene.is_none().then_some(0.0)
}

/// The simulator of a scene source (grid within `--max-extent`); what the loader and the grid
/// repaired or left out is printed as warnings.
fn simulator(source: &SceneSource, scene: Arc<Scene>, e: Embodiment) -> Result<Simulator> {
    let limits = GridLimits::with_max_extent(source.max_extent);
    let sim = Simulator::with_limits(scene, e, source.cell, floor_hint(source), &limits)?;
    for w in sim.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(sim)
}

fn parse_point(s: &str, sim: &Simulator) -> Result<Point3<f32>> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow!("'{s}' is not x,z or x,y,z in metres"))?;
    if v.iter().any(|c| !c.is_finite()) {
        bail!("'{s}': the coordinates must be finite numbers of metres");
    }
    match v.as_slice() {
        [x, z] => Ok(Point3::new(*x, floor_at(sim, *x, *z), *z)),
        [x, y, z] => Ok(Point3::new(*x, *y, *z)),
        _ => bail!("'{s}' is not x,z or x,y,z"),
    }
}

fn scene_info(source: &SceneSource, json: bool) -> Result<i32> {
    let scene = load(source)?;
    let sim = simulator(source, scene.clone(), Embodiment::default())?;
    let b = scene.bounds();
    let mut by_cat: std::collections::BTreeMap<String, Vec<&panonav_sim::ObjectInstance>> =
        Default::default();
    for o in &scene.objects {
        by_cat.entry(o.category.clone()).or_default().push(o);
    }
    let area = sim.grid.largest_area();
    if json {
        let v = serde_json::json!({
            "source": scene.source, "triangles": scene.triangle_count(),
            "bounds": {"min": [b.min.x, b.min.y, b.min.z], "max": [b.max.x, b.max.y, b.max.z]},
            "navigable_area_m2": area, "objects": scene.objects, "rooms": scene.rooms,
            "semantics": scene.semantics,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(0);
    }
    println!("scene      {}", scene.source.display());
    println!("triangles  {}", scene.triangle_count());
    println!(
        "bounds     ({:.2}, {:.2}, {:.2}) .. ({:.2}, {:.2}, {:.2}) m",
        b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
    );
    println!(
        "navigable  {area:.1} m² (largest connected area, agent radius {} m)",
        sim.embodiment.radius
    );
    if let Some(sem) = &scene.semantics {
        println!(
            "semantics  HM3D: {} annotated instances from {} (config {}); {} raw categories: {}",
            sem.annotated_instances,
            sem.descriptor.display(),
            sem.config.display(),
            sem.raw_categories.len(),
            sem.raw_categories.join(", ")
        );
    }
    if !scene.rooms.is_empty() {
        println!(
            "rooms      {}",
            scene
                .rooms
                .iter()
                .map(|r| r.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    println!(
        "objects    {} in {} categories",
        scene.objects.len(),
        by_cat.len()
    );
    for (cat, objs) in by_cat {
        println!("  {cat}");
        for o in objs {
            let (mn, mx) = (o.bounds.min, o.bounds.max);
            println!(
                "    #{:<3} {:<28} ({:.2}, {:.2}, {:.2}) .. ({:.2}, {:.2}, {:.2}){}{}",
                o.id,
                o.name,
                mn.x,
                mn.y,
                mn.z,
                mx.x,
                mx.y,
                mx.z,
                o.room
                    .as_ref()
                    .map(|r| format!("  [{r}]"))
                    .unwrap_or_default(),
                match (&o.raw_category, o.source_id) {
                    (Some(raw), Some(id)) => format!("  (annotated '{raw}', id {id})"),
                    _ => String::new(),
                }
            );
        }
    }
    Ok(0)
}

fn sim_cmd(args: cli::SimArgs) -> Result<i32> {
    let scene = load(&args.source)?;
    let e = Embodiment {
        allow_sliding: args.sliding,
        ..Default::default()
    };
    let mut sim = simulator(&args.source, scene, e)?;
    let actions = parse_actions(&args.actions).map_err(|e| anyhow!(e))?;
    let goal = match &args.target {
        Some(t) => Some(sim.make_goal(t, SuccessCriterion::default())?),
        None => None,
    };
    let start = match &args.start {
        Some(s) => AgentState::new(parse_point(s, &sim)?, args.yaw.to_radians()),
        None => {
            let mut s = sim.sample_start(0, None, 0.0)?;
            s.yaw = args.yaw.to_radians();
            s
        }
    };
    sim.reset(start, goal)?;
    let row = |sim: &Simulator, action: &str, collided: bool| {
        let s = sim.state();
        let g = sim.geodesic_to_goal(&s.position);
        serde_json::json!({
            "action": action, "position": [s.position.x, s.position.y, s.position.z],
            "yaw_deg": s.yaw.to_degrees(), "pitch_deg": s.pitch.to_degrees(), "collided": collided,
            "geodesic_to_goal_m": if g.is_finite() { serde_json::json!(g) } else { serde_json::Value::Null },
        })
    };
    let mut rows = vec![row(&sim, "start", false)];
    for a in actions {
        let out = sim.step(a);
        rows.push(row(&sim, &a.to_string(), out.collided));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        for r in rows {
            let p = &r["position"];
            println!(
                "{:<11} pos ({:>6.2}, {:>5.2}, {:>6.2})  yaw {:>7.1}°  pitch {:>5.1}°  {}{}",
                r["action"].as_str().unwrap_or(""),
                p[0].as_f64().unwrap_or(0.0),
                p[1].as_f64().unwrap_or(0.0),
                p[2].as_f64().unwrap_or(0.0),
                r["yaw_deg"].as_f64().unwrap_or(0.0),
                r["pitch_deg"].as_f64().unwrap_or(0.0),
                if r["collided"].as_bool() == Some(true) {
                    "COLLIDED"
                } else {
                    ""
                },
                r["geodesic_to_goal_m"]
                    .as_f64()
                    .map(|g| format!("  geodesic {g:.2} m"))
                    .unwrap_or_default()
            );
        }
    }
    Ok(0)
}

fn render_cmd(args: cli::RenderArgs) -> Result<i32> {
    let scene = load(&args.source)?;
    let (w, h) = (args.size.width, args.size.height);
    let mut e = Embodiment {
        image_width: w,
        image_height: h,
        hfov_deg: args.hfov,
        ..Default::default()
    };
    e.hfov_deg = args.hfov;
    let sim = simulator(&args.source, scene.clone(), e.clone())?;
    let state = match &args.at {
        Some(s) => AgentState::new(parse_point(s, &sim)?, args.yaw.to_radians()),
        None => {
            let mut s = sim.sample_start(0, None, 0.0)?;
            s.yaw = args.yaw.to_radians();
            s
        }
    };
    let mut r = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: w,
            height: h,
            hfov_deg: args.hfov,
        },
    )?;
    let gt = args.depth || args.instances;
    let pano = capture_panorama(&mut r, &state, &e, ViewLayout::Full(args.views), gt)?;
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    for v in &pano.views {
        let name = format!("view_{}_{:03.0}deg", v.direction, v.angle_deg);
        image_io::save_image(&v.view.rgb, &args.output.join(format!("{name}.png")))?;
        if args.depth {
            if let Some(d) = &v.view.depth {
                image_io::save_image(
                    &image_io::depth_image(d, w, h, 8.0),
                    &args.output.join(format!("{name}_depth.png")),
                )?;
            }
        }
        if args.instances {
            if let Some(ids) = &v.view.instance {
                image_io::save_image(
                    &image_io::instance_image(ids, w, h),
                    &args.output.join(format!("{name}_instances.png")),
                )?;
            }
        }
    }
    let sheet = image_io::contact_sheet(
        &pano.views.iter().map(|v| &v.view.rgb).collect::<Vec<_>>(),
        3,
    );
    image_io::save_image(&sheet, &args.output.join("contact_sheet.png"))?;
    eprintln!(
        "rendered {} views at ({:.2}, {:.2}) yaw {:.0}° with {} into {}",
        pano.views.len(),
        state.position.x,
        state.position.z,
        args.yaw,
        r.adapter_description(),
        args.output.display()
    );
    Ok(0)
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
fn run_options(a: &AgentArgs) -> Result<RunOptions> {
    Ok(RunOptions {
        views: a.views,
        memory: a.memory,
        memory_policy: a
            .memory_policy
            .parse()
            .map_err(|e| anyhow!("--memory-policy: {e}"))?,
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
    })
}

/// The live view of `--live`, bound now (a bad or busy address is an error before any work),
/// after waiting `--live-wait` for a viewer.
fn start_live(a: &cli::LiveArgs, quiet: bool) -> Result<Option<LiveServer>> {
    let Some(addr) = a.live else {
        return Ok(None);
    };
    let server = LiveServer::start(LiveOptions::new(addr))?;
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
    let scene = load(&args.source)?;
    let options = run_options(&args.agent)?;
    let e = options.embodiment(Embodiment::default());
    let mut sim = simulator(&args.source, scene.clone(), e.clone())?;
    let criterion = options.criterion(SuccessCriterion::default());
    let goal = sim.make_goal(&args.target, criterion)?;
    let start = match &args.start {
        Some(s) => AgentState::new(parse_point(s, &sim)?, args.yaw.to_radians()),
        None => sim.sample_start(args.seed, Some(&goal), args.min_distance)?,
    };
    sim.reset(start, Some(goal))?;
    let backends =
        Backends::from_config_cancellable(&models_config(&args.agent)?, stop.cancel_token())?;
    let AgentParts {
        parser,
        decider,
        config,
    } = build_agent(&options, &backends, &args.target)?;
    let mut renderer = make_renderer(&scene, &e)?;
    if !args.quiet {
        eprintln!(
            "scene    {} ({} triangles)",
            scene.source.display(),
            scene.triangle_count()
        );
        eprintln!(
            "target   {}   start ({:.2}, {:.2}) yaw {:.0}°   shortest path {:.2} m",
            args.target,
            start.position.x,
            start.position.z,
            start.yaw.to_degrees(),
            sim.metrics().shortest_path
        );
        eprintln!(
            "protocol {} ({} view points)",
            criterion.describe(),
            sim.goal().map(|g| g.view_points.len()).unwrap_or(0)
        );
        eprintln!(
            "parser   {}{}",
            parser.name(),
            if backends.mllm.is_none() {
                "  [offline default: GROUND TRUTH from the simulator, not a model]"
            } else {
                ""
            }
        );
        eprintln!(
            "decider  {}",
            panonav_agent::eval::backend_label(&decider.name())
        );
        eprintln!("renderer {}", renderer.adapter_description());
        eprintln!("on model failure {}", options.on_model_failure);
    }
    // the live view: bound before the episode so that a bad or busy address is an error now
    let live = start_live(&args.live, args.quiet)?;
    // from here a signal only stops the episode: the log is finished, the summary printed
    signals.protect();
    let mut log = match &args.log {
        Some(p) => {
            let mut l = EpisodeLog::create(p)?;
            if let Some(server) = &live {
                l = l.with_live(server.tap());
            }
            let mut md = panonav_agent::episode::episode_metadata(
                &sim,
                &config,
                parser.as_ref(),
                decider.as_ref(),
            );
            md.insert("start".into(), serde_json::to_string(&start)?);
            if args.source.z_up {
                md.insert("z_up".into(), "true".into());
            }
            l.write_metadata("episode", md)?;
            Some(l)
        }
        None => live
            .as_ref()
            .map(|server| EpisodeLog::live_only(server.tap())),
    };
    let quiet = args.quiet;
    let mut progress = |s: &str| {
        if !quiet {
            eprintln!("{s}");
        }
    };
    let result = run_episode(
        &mut sim,
        &mut renderer,
        parser.as_ref(),
        decider.as_ref(),
        &config,
        log.as_mut(),
        &stop,
        &mut progress,
    );
    // the log is closed whatever happened
    let log_summary = match log {
        Some(l) => Some(l.finish()?),
        None => None,
    };
    let report = result?;
    let m = &report.metrics;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "protocol             {}",
            report
                .protocol
                .map(|p| p.describe())
                .unwrap_or_else(|| "none (no goal)".into())
        );
        println!("success              {}", m.success);
        println!("spl                  {:.3}", m.spl);
        println!(
            "distance to goal     {:.2} m (geodesic to the nearest view point; to the object {:.2} m)",
            m.distance_to_goal, m.distance_to_object
        );
        println!(
            "steps                {} ({} decisions, {} fallbacks, {} collisions)",
            m.steps, report.decisions, report.fallbacks, m.collisions
        );
        println!("model failures       {}", report.model_failures);
        println!(
            "path length          {:.2} m (shortest {:.2} m)",
            m.path_length, m.shortest_path
        );
        println!(
            "wall time            {:.2} s ({:.2} s in {} model calls)",
            report.wall_seconds, report.model_seconds, report.model_calls
        );
        println!(
            "backends             parser: {}; decider: {}",
            panonav_agent::eval::backend_label(&report.parser),
            panonav_agent::eval::backend_label(&report.decider)
        );
        if report.interrupted {
            println!("interrupted          yes (a signal): the figures are for the steps so far");
        }
    }
    if let Some(server) = live {
        eprintln!("live     {}", server.shutdown());
    }
    if let Some(s) = log_summary.filter(|_| args.log.is_some()) {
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
    } else if m.success {
        0
    } else {
        EXIT_FAILURE
    })
}

fn episodes_cmd(cmd: cli::EpisodesCommand) -> Result<i32> {
    use panonav_sim::episodes::{generate, habitat, native};
    match cmd {
        cli::EpisodesCommand::Gen {
            seed,
            houses,
            episodes_per_house,
            furnished,
            min_distance,
            deadlock,
            habitat: habitat_dir,
            output,
        } => {
            let (set, path) = generate::generate_into(
                &generate::SetSpec {
                    seed,
                    houses,
                    episodes_per_house,
                    furnished,
                    min_distance,
                    ..Default::default()
                },
                deadlock,
                &output,
            )?;
            eprintln!(
                "wrote {} ({} episodes, scenes in {})",
                path.display(),
                set.episodes.len(),
                output.join("scenes").display()
            );
            if let Some(dir) = habitat_dir {
                habitat::save(&set, &dir, "val", &output)?;
                eprintln!(
                    "wrote the Habitat ObjectNav split {} (scene ids relative to {})",
                    dir.display(),
                    output.display()
                );
            }
            Ok(0)
        }
        cli::EpisodesCommand::ToHabitat {
            episodes,
            scenes_dir,
            split,
            output,
        } => {
            let set = native::load(&episodes)?;
            let base = scenes_dir.unwrap_or_else(|| {
                episodes
                    .parent()
                    .unwrap_or(std::path::Path::new("."))
                    .to_path_buf()
            });
            habitat::save(&set, &output, &split, &base)?;
            eprintln!(
                "wrote {} episodes as Habitat split '{split}' into {}; evaluate with --scenes-dir {}",
                set.episodes.len(),
                output.display(),
                base.display()
            );
            Ok(0)
        }
        cli::EpisodesCommand::ToHm3d {
            episodes,
            split,
            textures,
            output,
        } => {
            use panonav_sim::scene::{basisu::BasisCodec, TextureEncoding};
            let set = native::load(&episodes)?;
            let encoding = match textures.as_str() {
                "basis" => TextureEncoding::Basis(BasisCodec::Etc1s),
                "basis-uastc" => TextureEncoding::Basis(BasisCodec::Uastc),
                "ktx2" => TextureEncoding::Ktx2(BasisCodec::Etc1s),
                "ktx2-uastc" => TextureEncoding::Ktx2(BasisCodec::Uastc),
                _ => TextureEncoding::Png,
            };
            let out =
                panonav_sim::episodes::hm3d::export_objectnav_v2(&set, &output, &split, encoding)?;
            eprintln!(
                "wrote {} scenes and {} episodes as HM3D v0.2 + ObjectNav HM3D v2 '{split}'; evaluate with:\n  panonav eval {} --scenes-dir {}",
                out.stages.len(),
                set.episodes.len(),
                out.split_dir.display(),
                out.scenes_dir.display()
            );
            Ok(0)
        }
    }
}

fn fmt_secs(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

fn eval_cmd(cmd: cli::EvalCommand) -> Result<i32> {
    use panonav_agent::eval::{self, EvalOptions, EvalProgress};
    use panonav_sim::episodes::{load_episode_set, sample::HabitatSampling};
    use std::io::IsTerminal;
    match cmd.sub {
        Some(EvalSub::Merge { inputs, output }) => {
            let records = eval::merge_results(&inputs)?;
            // no evaluation may write into the merged folder meanwhile
            let _lock = eval::ResultsLock::acquire(&output)?;
            let path = output.join("results.jsonl");
            if path.exists() {
                bail!("{} exists; merge into an empty folder", path.display());
            }
            let mut w = eval::ResultsWriter::append(&path)?;
            for r in &records {
                w.write(r)?;
            }
            let summary = eval::summarize(&records);
            summary.write(&output, "summary")?;
            println!("{}", summary.to_markdown());
            eprintln!(
                "merged {} records from {} inputs into {}",
                records.len(),
                inputs.len(),
                path.display()
            );
            return Ok(0);
        }
        Some(EvalSub::Report { results, output }) => {
            let r = eval::write_report(&results, &output)?;
            eprintln!(
                "wrote {} ({} records, {} trajectory figures)",
                output.display(),
                r.records,
                r.figures
            );
            return Ok(0);
        }
        None => {}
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
        bail!("{} has no episodes", episodes.display());
    }
    let base = run_options(&a.agent)?;
    let backends =
        Backends::from_config_cancellable(&models_config(&a.agent)?, stop.cancel_token())?;
    let mut ablations = a.ablation.clone();
    if a.deadlock_test && !ablations.iter().any(|x| x == "memory") {
        ablations.push("memory".into());
    }
    let variants = if ablations.is_empty() {
        vec![eval::Variant {
            label: "default".into(),
            options: base.clone(),
            unavailable: None,
        }]
    } else {
        eval::variants(&ablations, &base, &backends).map_err(|e| anyhow!("--ablation: {e}"))?
    };
    // the Deadlock Avoidance Test's 10 runs unless --repeats says otherwise
    let repeats = a.repeats.unwrap_or(if a.deadlock_test { 10 } else { 1 });
    let shard = a.shard;
    // one evaluation at a time in a results folder: refused at once, naming the holder, while
    // another one runs there; held until the summary is written
    let lock = eval::ResultsLock::acquire(&a.out)?;
    if !a.quiet {
        eprintln!(
            "episodes {} ({} episodes × {repeats} runs{}), {} configuration(s), {} worker(s)",
            episodes.display(),
            set.episodes.len(),
            shard
                .map(|s| format!(", shard {}/{}", s.index, s.count))
                .unwrap_or_default(),
            variants.len(),
            a.workers
        );
        if backends.is_offline() {
            eprintln!(
                "backends offline default: GROUND-TRUTH parser + heuristic planner (not a model)"
            );
        }
        eprintln!("on model failure {}", base.on_model_failure);
    }
    // a model decides from the simulator's ground truth: say so, whatever --quiet says
    if backends.mllm.is_none() && backends.llm.is_some() {
        eprintln!(
            "warning: the parser is the simulator's GROUND TRUTH (no --mllm-url / [mllm]) while \
             a model decides: these results measure the decision model on perfect scene \
             descriptions, not PanoNav's perception"
        );
    }
    // bound before any episode: a bad or busy address is an error now
    let live = start_live(&a.live, a.quiet)?;
    let tty = std::io::stderr().is_terminal();
    let quiet = a.quiet;
    let mut all = Vec::new();
    let t0 = std::time::Instant::now();
    // from here a signal stops the workers, which finish their logs; the summary is written
    signals.protect();
    for v in &variants {
        if let Some(why) = &v.unavailable {
            eprintln!("skipping '{}': {why}", v.label);
            continue;
        }
        let opts = EvalOptions {
            run: v.options.clone(),
            variant: v.label.clone(),
            repeats,
            workers: a.workers,
            shard,
            out_dir: a.out.clone(),
            write_logs: a.logs,
            resume: !a.no_resume,
            escape_radius: a.escape_radius,
            cell: a.cell,
            grid_limits: GridLimits::with_max_extent(a.max_extent),
            live: live.as_ref().map(LiveServer::tap),
        };
        let label = v.label.clone();
        let progress = move |p: &EvalProgress| {
            if quiet {
                return;
            }
            let f = &p.last.model_failures;
            let failures = if f.failed_calls + f.parse_fallbacks + f.decision_fallbacks > 0 {
                format!(
                    " ({} failed calls, {} parse / {} decision fallbacks)",
                    f.failed_calls, f.parse_fallbacks, f.decision_fallbacks
                )
            } else {
                String::new()
            };
            let line = format!(
                "[{label}] {}/{} ({:.0}%)  SR {:.1}%  SPL {:.1}%  elapsed {}  ETA {}  last {} {}{failures}",
                p.done,
                p.total,
                100.0 * p.done as f64 / p.total.max(1) as f64,
                100.0 * p.success_rate,
                100.0 * p.spl,
                fmt_secs(p.elapsed_seconds),
                fmt_secs(p.eta_seconds),
                p.last.episode_id,
                match (&p.last.error, p.last.success) {
                    (Some(e), _) => format!("ERROR {e}"),
                    (None, true) => "success".into(),
                    (None, false) => "failure".into(),
                }
            );
            if tty {
                eprint!("\r\x1b[2K{line}");
            } else {
                eprintln!("{line}");
            }
        };
        let recs = eval::run_eval_locked(&set, &opts, &backends, &stop, &progress, &lock)?;
        if tty && !quiet {
            eprintln!();
        }
        all.extend(recs);
        if stop.stop_requested() {
            break;
        }
    }
    // the summary covers every record in the results file (this run's and resumed ones)
    let records = eval::read_results(&a.out.join("results.jsonl"))?;
    let records = eval::dedup(&records);
    let summary = eval::summarize(&records);
    summary.write(&a.out, "summary")?;
    if variants.len() > 1 {
        let by_variant = eval::summarize_by(&records, "configuration", |r| r.variant.clone());
        by_variant.write(&a.out, "summary_by_configuration")?;
        println!("{}", by_variant.to_markdown());
    }
    println!("{}", summary.to_markdown());
    if let Some(server) = live {
        eprintln!("live     {}", server.shutdown());
    }
    let hours = t0.elapsed().as_secs_f64() / 3600.0;
    eprintln!(
        "{} episode runs in this invocation in {} ({:.0} episodes/hour); {} records in {}; summary.json/.csv written",
        all.len(),
        fmt_secs(t0.elapsed().as_secs_f64()),
        if hours > 0.0 { all.len() as f64 / hours } else { 0.0 },
        records.len(),
        a.out.join("results.jsonl").display()
    );
    Ok(if stop.stop_requested() {
        signals.exit_code().unwrap_or(EXIT_INTERRUPTED)
    } else {
        0
    })
}
