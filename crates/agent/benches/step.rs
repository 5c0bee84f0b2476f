//! One decision step's cost: its model calls against a scripted server that answers every call
//! after a fixed delay d (the six local parses and the global summary in parallel, then the
//! decision; goal ≤ 2.3 d) next to the same eight calls one after another (~8 d), and the time
//! a step spends outside model calls (render, dots, ground truth, parse bookkeeping, logging;
//! goal < 150 ms on 2 CPU cores).
//!
//!     cargo bench -p panonav-agent --bench step            # full (about a minute)
//!     cargo bench -p panonav-agent --bench step -- --quick # fewer repetitions

use panonav_agent::client::{ModelConfig, OpenAiClient};
use panonav_agent::episode::observation::panorama_input;
use panonav_agent::episode::{
    episode_metadata, run_episode, Decider, DecisionInput, DecisionMode, EpisodeConfig,
    HeuristicPlanner, LlmDecider,
};
use panonav_agent::mcap_log::EpisodeLog;
use panonav_agent::testing::{RecordedRequest, ScriptedReply, ScriptedServer};
use panonav_memory::{MemoryPolicy, MemoryQueue};
use panonav_panorama::parser::{GroundTruthParser, PanoramaInput, SceneParser};
use panonav_panorama::prompts::PromptSet;
use panonav_panorama::requests::{decision_request, global_request, local_request};
use panonav_panorama::{ChatModel, DotGrid, GlobalSummary, MllmParser};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{capture_panorama, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::{AgentState, Embodiment, Simulator, SuccessCriterion};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

const LOCAL: &str = r#"```json
{"objects": [{"name": "chair", "dot": [4, 2], "distance": "mid"}, {"name": "table", "dot": [4, 4], "distance": "mid"}],
 "relations": [{"subject": "chair", "relation": "left of", "object": "table"}],
 "room_type": "dining room", "target_likelihood": 0.2, "information_richness": 0.5, "explorable": true}
```"#;
const GLOBAL: &str = r#"{"objects": ["chair", "table"], "room_type": "dining room", "description": "A dining room."}"#;
const DECISION: &str = r#"{"direction": 1, "found": false, "reason": "unexplored rooms ahead"}"#;

fn answer(r: &RecordedRequest) -> ScriptedReply {
    let body = r.json().unwrap_or_default();
    ScriptedReply::chat(
        match body["response_format"]["json_schema"]["name"].as_str() {
            Some("local_description") => LOCAL,
            Some("global_summary") => GLOBAL,
            _ => DECISION,
        },
    )
}

/// The same views in new images: clients cache encodings by image identity, and every real
/// step brings new images.
fn fresh(input: &PanoramaInput) -> PanoramaInput {
    let mut out = input.clone();
    for v in &mut out.views {
        v.rgb = Arc::new((*v.rgb).clone());
        v.dots = Arc::new((*v.dots).clone());
    }
    out
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(|a, b| a.total_cmp(b));
    xs[xs.len() / 2]
}

fn time<T>(n: usize, mut f: impl FnMut() -> T) -> f64 {
    median(
        (0..n)
            .map(|_| {
                let t = Instant::now();
                std::hint::black_box(f());
                t.elapsed().as_secs_f64()
            })
            .collect(),
    )
}

fn verdict(ok: bool) -> &'static str {
    if ok {
        "ok"
    } else {
        "MISSED"
    }
}

struct Models {
    _server: ScriptedServer,
    model: Arc<dyn ChatModel>,
}

fn models(delay: Duration) -> Models {
    let server = ScriptedServer::start(move |r| answer(r).with_delay(delay));
    let model: Arc<dyn ChatModel> =
        Arc::new(OpenAiClient::new(ModelConfig::new(server.url(), "bench")).unwrap());
    Models {
        _server: server,
        model,
    }
}

/// One decision step's model work: parse (7 calls in parallel), then the decision.
fn parallel_step(m: &Arc<dyn ChatModel>, input: &PanoramaInput) {
    let parser = MllmParser::new(m.clone());
    let decider = LlmDecider {
        model: m.clone(),
        prompts: PromptSet::builtin(),
        mode: DecisionMode::Decoupled,
        grid: DotGrid::default(),
        retries: 0,
    };
    let memory = MemoryQueue::<GlobalSummary>::new(5).unwrap();
    let parsed = parser.parse(input).expect("the scripted answers parse");
    let out = decider.decide(&DecisionInput {
        target: "sofa",
        input,
        parsed: Some(&parsed),
        memory: &memory,
        policy: MemoryPolicy::WhenFull,
        feedback: None,
        floor: Default::default(),
    });
    assert!(out.fallback.is_none());
}

/// The same eight calls one after another.
fn sequential_step(m: &Arc<dyn ChatModel>, input: &PanoramaInput) -> Duration {
    let prompts = PromptSet::builtin();
    let grid = DotGrid::default();
    let parser = MllmParser::new(m.clone());
    let parsed = parser.parse(input).unwrap(); // only for the decision request's content
    let memory = MemoryQueue::<GlobalSummary>::new(5).unwrap();
    let mut reqs: Vec<_> = input
        .views
        .iter()
        .map(|v| local_request(&prompts, "sofa", v, grid).unwrap())
        .collect();
    reqs.push(global_request(&prompts, "sofa", &input.views).unwrap());
    reqs.push(
        decision_request(
            &prompts,
            "sofa",
            &parsed.locals,
            parsed.global.as_ref(),
            &memory,
            MemoryPolicy::WhenFull,
        )
        .unwrap(),
    );
    let t = Instant::now();
    for r in &reqs {
        m.chat(r).unwrap();
    }
    t.elapsed()
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let reps = if quick { 2 } else { 5 };
    panonav_sim::render::ensure_runtime_dir();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let scene = Arc::new(
        generate_house(&HouseSpec {
            seed: 1,
            rooms: 3,
            furniture_dir: None,
            relocate: None,
            storeys: 1,
        })
        .unwrap(),
    );
    let e = Embodiment::default();
    let mut sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let goal = sim.make_goal("sofa", SuccessCriterion::default()).unwrap();
    let start = sim.sample_start(0, Some(&goal), 2.0).unwrap();
    sim.reset(start, Some(goal)).unwrap();
    let mut renderer = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: e.image_width,
            height: e.image_height,
            hfov_deg: e.hfov_deg,
        },
    )
    .unwrap();
    println!(
        "PanoNav step benchmark: {}x{} views, renderer {}, {cores} CPU cores, {reps} repetitions (median)",
        e.image_width,
        e.image_height,
        renderer.adapter_description()
    );
    let layout = ViewLayout::Full(6);
    let pano = capture_panorama(&mut renderer, sim.state(), &e, layout, false).unwrap();
    let input = panorama_input(&scene, &pano, "sofa", DotGrid::default(), None);

    // 1. model calls: parallel step against sequential calls
    let d0 = model_call_rows(&input, reps);

    // 2. what a step costs outside model calls
    println!("\nper-step work outside model calls:");
    let r_rgb = time(reps, || {
        capture_panorama(&mut renderer, sim.state(), &e, layout, false).unwrap()
    });
    let r_gt = time(reps, || {
        capture_panorama(&mut renderer, sim.state(), &e, layout, true).unwrap()
    });
    let pano_gt = capture_panorama(&mut renderer, sim.state(), &e, layout, true).unwrap();
    let dots_gt = time(reps, || {
        panorama_input(&scene, &pano_gt, "sofa", DotGrid::default(), None)
    });
    let input_gt = panorama_input(&scene, &pano_gt, "sofa", DotGrid::default(), None);
    let gt = GroundTruthParser::default();
    let memory = MemoryQueue::<GlobalSummary>::new(5).unwrap();
    let parse_decide = time(reps, || {
        let p = gt.parse(&input_gt).unwrap();
        HeuristicPlanner::default().decide(&DecisionInput {
            target: "sofa",
            input: &input_gt,
            parsed: Some(&p),
            memory: &memory,
            policy: MemoryPolicy::WhenFull,
            feedback: None,
            floor: Default::default(),
        })
    });
    println!(
        "  render 6 views (RGB only, MLLM path)      {:6.1} ms",
        r_rgb * 1e3
    );
    println!(
        "  render 6 views + depth + instance ids     {:6.1} ms",
        r_gt * 1e3
    );
    println!(
        "  dot matrices + ground truth (6 views)     {:6.1} ms",
        dots_gt * 1e3
    );
    println!(
        "  ground-truth parse + heuristic decision   {:6.1} ms",
        parse_decide * 1e3
    );

    // whole offline episodes, with and without the log: the per-decision cost of the loop
    let (no_log, with_log) = episode_rows(&mut sim, &mut renderer, start, quick);
    let log_share = (with_log - no_log).max(0.0);
    println!(
        "    logging share                           {:6.1} ms (difference of the two; noisy)",
        (with_log - no_log) * 1e3
    );
    let gt_step = r_gt + dots_gt + parse_decide + log_share;
    println!(
        "  offline decision step (render + depth/ids, dots, ground truth, parse, decision, log): {:6.1} ms (goal < 150 ms: {})",
        gt_step * 1e3,
        verdict(gt_step < 0.150)
    );
    println!(
        "  MLLM-path step overhead (render RGB + d=0 model work): {:6.1} ms (goal < 150 ms: {})",
        (r_rgb + d0) * 1e3,
        verdict(r_rgb + d0 < 0.150)
    );
}

/// One decision step's model calls with a scripted delay d: in parallel (the episode's way)
/// against one after the other. The d = 0 step time.
fn model_call_rows(input: &PanoramaInput, reps: usize) -> f64 {
    println!(
        "\nmodel calls of one decision step (6 local + 1 global in parallel, then 1 decision):"
    );
    let zero = models(Duration::ZERO);
    parallel_step(&zero.model, &fresh(input)); // warm up (connections, encoders)
    let d0 = time(reps, || parallel_step(&zero.model, &fresh(input)));
    println!(
        "  d =   0 ms: step {:6.1} ms  (requests, image encoding, HTTP, answer parsing)",
        d0 * 1e3
    );
    for d_ms in [200u64, 500] {
        let m = models(Duration::from_millis(d_ms));
        let d = d_ms as f64 / 1e3;
        let par = time(reps.min(3), || parallel_step(&m.model, &fresh(input)));
        let seq = median(
            (0..reps.min(2))
                .map(|_| sequential_step(&m.model, &fresh(input)).as_secs_f64())
                .collect(),
        );
        println!(
            "  d = {d_ms:3} ms: step {:6.1} ms = {:.2} d (goal <= 2.30 d: {})   sequential {:6.1} ms = {:.2} d (~8 d)   speed-up {:.1}x",
            par * 1e3,
            par / d,
            verdict(par / d <= 2.3),
            seq * 1e3,
            seq / d,
            seq / par
        );
    }

    d0
}

/// Whole offline episodes, with and without the log: the per-decision cost of the loop
/// (without, with).
fn episode_rows(
    sim: &mut Simulator,
    renderer: &mut Renderer,
    start: AgentState,
    quick: bool,
) -> (f64, f64) {
    let gt = GroundTruthParser::default();
    let dir = std::env::temp_dir().join(format!("panonav-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = EpisodeConfig {
        max_steps: 200,
        rig_360: true,
        ..Default::default()
    };
    let mut episode = |log: bool| {
        let g = sim.goal().cloned();
        sim.reset(start, g).unwrap();
        let mut l = log.then(|| {
            let mut l = EpisodeLog::create(dir.join("bench.mcap")).unwrap();
            l.write_metadata(
                "episode",
                episode_metadata(sim, &config, &gt, &HeuristicPlanner::default()),
            )
            .unwrap();
            l
        });
        let r = run_episode(
            sim,
            renderer,
            &gt,
            &HeuristicPlanner::default(),
            &config,
            l.as_mut(),
            &AtomicBool::new(false),
            &mut |_| {},
        )
        .unwrap();
        if let Some(l) = l {
            l.finish().unwrap();
        }
        r
    };
    let runs = if quick { 1 } else { 3 };
    let mut per = |log: bool| {
        let mut xs = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let r = episode(log);
            xs.push(r.wall_seconds / r.decisions as f64);
            last = Some(r);
        }
        (median(xs), last.unwrap())
    };
    let (no_log, r) = per(false);
    let (with_log, _) = per(true);
    println!(
        "  offline episode ({} decisions, {} steps, success {}):",
        r.decisions, r.metrics.steps, r.metrics.success
    );
    println!(
        "    per decision without log                {:6.1} ms (its moves and approach included)",
        no_log * 1e3
    );
    println!(
        "    per decision with the MCAP log          {:6.1} ms",
        with_log * 1e3
    );
    let _ = std::fs::remove_dir_all(&dir);
    (no_log, with_log)
}
