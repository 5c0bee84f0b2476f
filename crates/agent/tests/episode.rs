//! Whole episodes on generated houses: the offline default reaches the sofa reproducibly and
//! logs every topic; the MLLM leg over HTTP (request shapes, recorded-style answers) replays the
//! ground-truth episode; garbage answers, a dead, slow or failing server, Ctrl-C and API keys
//! are handled without losing the log; the trajectory plot shows the run.

use base64::Engine as _;
use panonav_agent::client::{ModelConfig, OpenAiClient};
use panonav_agent::episode::{
    episode_metadata, run_episode, Decider, DecisionInput, DecisionMode, DecisionOutcome,
    EpisodeConfig, EpisodeReport, HeuristicPlanner, LlmDecider,
};
use panonav_agent::mcap_log::{read_log, EpisodeLog, ReadLog};
use panonav_agent::testing::{RecordedRequest, ScriptedReply, ScriptedServer};
use panonav_agent::{Stop, StopSignal};
use panonav_panorama::parser::{
    GroundTruthParser, MllmParser, PanoramaInput, ParsedPanorama, SceneParseError, SceneParser,
};
use panonav_panorama::prompts::PromptSet;
use panonav_panorama::{ChatModel, Decision, DotGrid, GlobalSummary, LocalDescription};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{CameraIntrinsics, Renderer};
use panonav_sim::{Embodiment, Scene, Simulator, SuccessCriterion};
use serde_json::Value;
use std::collections::HashMap;
use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// The offline episode: house seed 1 with 3 rooms, start seed 0 at least 2 m from the sofa
/// (5.5 m shortest path, six decisions). Checked to succeed when chosen.
const HOUSE: (u64, usize) = (1, 3);
const START_SEED: u64 = 0;
/// A shorter episode for the HTTP tests (two decisions, 4.2 m).
const SMALL_HOUSE: (u64, usize) = (1, 2);

struct World {
    sim: Simulator,
    renderer: Renderer,
}

const KEY_VAR: &str = "PANONAV_EPISODE_TEST_API_KEY";
const SECRET: &str = "sk-panonav-test-6f1d2c9a8b7e4d3c";

/// The environment, set once before any test thread starts a renderer or a client (setting
/// variables while other threads read them is not safe).
fn test_env() {
    static ONCE: OnceLock<()> = OnceLock::new();
    ONCE.get_or_init(|| {
        panonav_sim::render::ensure_runtime_dir();
        std::env::set_var(KEY_VAR, SECRET);
    });
}

fn world(house: (u64, usize), start_seed: u64) -> World {
    test_env();
    let scene: Arc<Scene> = Arc::new(
        generate_house(&HouseSpec {
            seed: house.0,
            rooms: house.1,
            furniture_dir: None,
            relocate: None,
            storeys: 1,
        })
        .unwrap(),
    );
    let e = Embodiment::default();
    let mut sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let goal = sim.make_goal("sofa", SuccessCriterion::default()).unwrap();
    let start = sim.sample_start(start_seed, Some(&goal), 2.0).unwrap();
    sim.reset(start, Some(goal)).unwrap();
    let renderer = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: e.image_width,
            height: e.image_height,
            hfov_deg: e.hfov_deg,
        },
    )
    .expect("a renderer (Mesa lavapipe); rendering is not optional in these tests");
    World { sim, renderer }
}

fn config(max_steps: usize) -> EpisodeConfig {
    EpisodeConfig {
        max_steps,
        rig_360: true,
        ..Default::default()
    }
}

/// Runs an episode, with a log at `log_path` (metadata "episode" written first) if given.
fn run(
    w: &mut World,
    parser: &dyn SceneParser,
    decider: &dyn Decider,
    config: &EpisodeConfig,
    log_path: Option<&Path>,
    stop: &dyn StopSignal,
    progress: &mut dyn FnMut(&str),
) -> EpisodeReport {
    let mut log = log_path.map(|p| {
        let mut l = EpisodeLog::create(p).unwrap();
        l.write_metadata("episode", episode_metadata(&w.sim, config, parser, decider))
            .unwrap();
        l
    });
    let report = run_episode(
        &mut w.sim,
        &mut w.renderer,
        parser,
        decider,
        config,
        log.as_mut(),
        stop,
        progress,
    )
    .unwrap();
    if let Some(l) = log {
        l.finish().unwrap();
    }
    report
}

fn model(url: &str, tune: impl FnOnce(&mut ModelConfig)) -> Arc<dyn ChatModel> {
    let mut c = ModelConfig::new(url, "scripted-vl");
    c.retry_base_delay_s = 0.01;
    c.retry_max_delay_s = 0.05;
    c.connect_timeout_s = 2.0;
    tune(&mut c);
    Arc::new(OpenAiClient::new(c).unwrap())
}

fn llm_decider(m: Arc<dyn ChatModel>) -> LlmDecider {
    LlmDecider {
        model: m,
        prompts: PromptSet::builtin(),
        mode: DecisionMode::Decoupled,
        grid: DotGrid::default(),
        retries: 0,
    }
}

fn json_of(log: &ReadLog, topic: &str) -> Vec<Value> {
    log.on_topic(topic).map(|m| m.json().unwrap()).collect()
}

// ---- requests as the server sees them -----------------------------------------------------

/// What kind of call a request is, from its structured-output schema name.
fn kind(body: &Value) -> String {
    body["response_format"]["json_schema"]["name"]
        .as_str()
        .unwrap_or("")
        .to_string()
}

/// The data URLs of every image part of every message.
fn image_urls(body: &Value) -> Vec<String> {
    let mut out = Vec::new();
    for m in body["messages"].as_array().into_iter().flatten() {
        for p in m["content"].as_array().into_iter().flatten() {
            if p["type"] == "image_url" {
                out.push(p["image_url"]["url"].as_str().unwrap_or("").to_string());
            }
        }
    }
    out
}

fn is_repair(body: &Value) -> bool {
    body.to_string().contains("You fix malformed answers")
}

fn decode_image(url: &str) -> image::RgbImage {
    let b64 = url
        .strip_prefix("data:image/png;base64,")
        .expect("PNG data URL");
    let bytes = base64::engine::general_purpose::STANDARD
        .decode(b64)
        .unwrap();
    image::load_from_memory(&bytes).unwrap().to_rgb8()
}

fn image_key(img: &image::RgbImage) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (img.width(), img.height()).hash(&mut h);
    img.as_raw().hash(&mut h);
    h.finish()
}

fn fenced(prose: &str, v: &impl serde::Serialize) -> String {
    format!(
        "{prose}\n\n```json\n{}\n```\n",
        serde_json::to_string_pretty(v).unwrap()
    )
}

const LOCAL_ANSWER: &str = r#"Here is what I see in this direction.

```json
{
  "objects": [
    {"name": "chair", "dot": [4, 2], "distance": "mid", "confidence": 0.8},
    {"name": "table", "dot": [4, 4], "distance": "mid"}
  ],
  "relations": [{"subject": "chair", "relation": "left of", "object": "table"}],
  "room_type": "dining room",
  "target_likelihood": 0.2,
  "information_richness": 0.5,
  "explorable": true,
  "notes": "a doorway at the right edge"
}
```"#;

const GLOBAL_ANSWER: &str = r#"{"objects": ["chair", "table", "door"], "room_type": "dining room", "description": "A dining room with a table and chairs; a doorway leads to a hallway."}"#;

const DECISION_AHEAD: &str = r#"```json
{"direction": 1, "found": false, "reason": "The doorway ahead leads to rooms not yet explored."}
```"#;

/// A server-side answer for any call by its kind (generic scene, always straight ahead).
fn generic_answer(r: &RecordedRequest) -> ScriptedReply {
    let body = r.json().unwrap_or_default();
    ScriptedReply::chat(match kind(&body).as_str() {
        "local_description" => LOCAL_ANSWER,
        "global_summary" => GLOBAL_ANSWER,
        _ => DECISION_AHEAD,
    })
}

// ---- (a) and (g): the offline default ------------------------------------------------------

struct OfflineRun {
    _dir: tempfile::TempDir,
    log: PathBuf,
    report: EpisodeReport,
}

/// The offline episode with a log, run once for the tests that look at it.
fn offline_run() -> &'static OfflineRun {
    static RUN: OnceLock<OfflineRun> = OnceLock::new();
    RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("offline.mcap");
        let mut w = world(HOUSE, START_SEED);
        let report = run(
            &mut w,
            &GroundTruthParser::default(),
            &HeuristicPlanner::default(),
            &config(200),
            Some(&log),
            &AtomicBool::new(false),
            &mut |_| {},
        );
        OfflineRun {
            _dir: dir,
            log,
            report,
        }
    })
}

#[test]
fn offline_default_reaches_the_sofa() {
    let r = &offline_run().report;
    let m = &r.metrics;
    assert!(m.success, "{r:#?}");
    assert!(m.called_stop);
    assert!(m.spl > 0.0 && m.spl <= 1.0, "{}", m.spl);
    assert!(m.path_length >= m.shortest_path * 0.95, "{m:?}");
    assert!(m.steps <= 200);
    assert!(r.decisions >= 2, "a real search, not one step: {r:?}");
    assert_eq!(r.fallbacks, 0);
    assert_eq!(r.model_calls, 0, "the offline default calls no model");
    assert!(!r.interrupted);
    assert_eq!(r.decision_points.len(), r.decisions);
    assert_eq!(r.trajectory.len(), m.steps + 1);
}

#[test]
fn the_same_seed_twice_gives_the_same_episode() {
    let first = &offline_run().report;
    let mut w = world(HOUSE, START_SEED);
    let second = run(
        &mut w,
        &GroundTruthParser::default(),
        &HeuristicPlanner::default(),
        &config(200),
        None,
        &AtomicBool::new(false),
        &mut |_| {},
    );
    assert_eq!(first.metrics, second.metrics);
    assert_eq!(first.trajectory, second.trajectory);
    assert_eq!(first.decision_points, second.decision_points);
    assert_eq!(first.start, second.start);
}

#[test]
fn offline_log_has_every_topic_with_its_schema() {
    let run = offline_run();
    let r = &run.report;
    let log = read_log(&run.log).unwrap();
    let counts = log.counts();
    let n = r.decisions as u64;
    for d in 1..=6 {
        for kind in ["image", "dots"] {
            let topic = format!("/camera/{d}/{kind}");
            assert_eq!(counts.get(&topic), Some(&n), "{topic}");
            assert!(log
                .on_topic(&topic)
                .all(|m| m.schema_name == "foxglove.CompressedImage"));
        }
        let cal = format!("/camera/{d}/calibration");
        assert_eq!(counts.get(&cal), Some(&1), "{cal}");
    }
    for (topic, schema) in [
        ("/tf", "foxglove.FrameTransform"),
        ("/agent/pose", "foxglove.PoseInFrame"),
        ("/agent/trajectory", "foxglove.PosesInFrame"),
        ("/camera/1/calibration", "foxglove.CameraCalibration"),
    ] {
        let m = log
            .on_topic(topic)
            .next()
            .unwrap_or_else(|| panic!("{topic}"));
        assert_eq!(m.schema_name, schema, "{topic}");
    }
    for (topic, schema) in [
        ("/panonav/parse", "panonav.ParsedPanorama"),
        ("/panonav/decision", "panonav.Decision"),
        ("/panonav/memory", "panonav.MemoryQueue"),
        ("/panonav/action", "panonav.Action"),
        ("/panonav/result", "panonav.EpisodeReport"),
    ] {
        let m = log
            .on_topic(topic)
            .next()
            .unwrap_or_else(|| panic!("{topic}"));
        assert_eq!(
            (m.schema_name.as_str(), m.message_encoding.as_str()),
            (schema, "json"),
            "{topic}"
        );
        let s: Value = serde_json::from_slice(&log.schemas[schema]).unwrap();
        assert_eq!(s["type"], "object", "{schema} has a JSON Schema");
    }
    assert_eq!(counts["/panonav/parse"], n);
    assert_eq!(counts["/panonav/decision"], n);
    assert_eq!(counts["/panonav/memory"], n);
    assert_eq!(counts["/panonav/action"], r.metrics.steps as u64);
    assert_eq!(counts["/agent/trajectory"], 1);
    // decisions carry where they were taken, matching the report
    let decisions = json_of(&log, "/panonav/decision");
    for (d, p) in decisions.iter().zip(&r.decision_points) {
        let pos: Vec<f32> = serde_json::from_value(d["position"].clone()).unwrap();
        assert_eq!(pos, p.to_vec());
    }
    assert_eq!(decisions.last().unwrap()["found"], true);
    // the trajectory message is the report's path
    let traj: panonav_agent::mcap_log::foxglove::PosesInFrame = log
        .on_topic("/agent/trajectory")
        .next()
        .unwrap()
        .decode()
        .unwrap();
    assert_eq!(traj.poses.len(), r.trajectory.len());
    // memory fills up step by step
    let mem = json_of(&log, "/panonav/memory");
    assert_eq!(mem[0]["entries"].as_array().unwrap().len(), 0);
    assert_eq!(mem[1]["entries"].as_array().unwrap().len(), 1);
    // metadata: the episode's configuration and its result
    let ep = &log.metadata["episode"];
    assert_eq!(ep["scene"], "generated:house-seed1-rooms3");
    assert_eq!(ep["target"], "sofa");
    let cfg: Value = serde_json::from_str(&ep["config"]).unwrap();
    assert_eq!(cfg["max_steps"], 200);
    assert!(ep.contains_key("start") && ep.contains_key("cell_size"));
    let res = &log.metadata["result"];
    assert_eq!(res["success"], "true");
    assert_eq!(res["steps"], r.metrics.steps.to_string());
}

#[test]
fn offline_log_passes_the_official_python_reader() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    let run = offline_run();
    let n = run.report.decisions;
    let steps = run.report.metrics.steps;
    let out = check_mcap(
        python,
        &run.log,
        &[
            format!("/camera/1/image={n}"),
            format!("/camera/6/dots={n}"),
            format!("/panonav/decision={n}"),
            format!("/panonav/parse={n}"),
            format!("/panonav/memory={n}"),
            format!("/panonav/action={steps}"),
            "/camera/3/calibration=1".into(),
            "/agent/trajectory=1".into(),
            "/panonav/result=1".into(),
        ],
    );
    for needle in [
        "[foxglove.CompressedImage, protobuf/protobuf]",
        "[foxglove.FrameTransform, protobuf/protobuf]",
        "[foxglove.PoseInFrame, protobuf/protobuf]",
        "[foxglove.PosesInFrame, protobuf/protobuf]",
        "[foxglove.CameraCalibration, protobuf/protobuf]",
        "/panonav/parse  [panonav.ParsedPanorama, jsonschema/json]",
        "/panonav/decision  [panonav.Decision, jsonschema/json]",
        "/panonav/memory  [panonav.MemoryQueue, jsonschema/json]",
        "metadata episode:",
        "metadata result:",
    ] {
        assert!(out.contains(needle), "missing {needle:?} in:\n{out}");
    }
}

#[test]
fn the_plot_shows_start_path_and_target() {
    use panonav_agent::plot::{plot_episode, PlotStyle};
    let run = offline_run();
    let png = run.log.with_extension("png");
    let info = plot_episode(&run.log, &png).unwrap();
    let img = image::open(&png).unwrap().to_rgb8();
    assert_eq!((img.width(), img.height()), (info.width, info.height));
    let near = |(px, py): (u32, u32), colour: image::Rgb<u8>, r: i64| -> bool {
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                let (x, y) = (px as i64 + dx, py as i64 + dy);
                x >= 0
                    && y >= 0
                    && (x as u32) < img.width()
                    && (y as u32) < img.height()
                    && *img.get_pixel(x as u32, y as u32) == colour
            })
        })
    };
    let style = PlotStyle::default();
    let s = run.report.start.position;
    let start_px = info.pixel_of(s.x, s.z);
    assert!(
        near(start_px, style.start, 2),
        "green start at {start_px:?}"
    );
    // a target box's outline is red
    assert!(!info.target_boxes_px.is_empty());
    let [x0, y0, _, _] = info.target_boxes_px[0];
    assert!(
        near((x0, y0), style.target, 2),
        "red target corner at ({x0}, {y0})"
    );
    // the end of the path is drawn, the decision points are blue, free floor is light
    let end = run.report.trajectory.last().unwrap();
    assert!(near(info.pixel_of(end[0], end[2]), style.path, 3));
    let d = run.report.decision_points[1];
    assert!(near(info.pixel_of(d[0], d[2]), style.decision, 2));
    assert!(img.pixels().filter(|p| **p == style.free).count() > 1000);
    assert!(img.pixels().filter(|p| **p == style.blocked).count() > 1000);
}

#[test]
fn the_figure_shows_objects_goal_region_markers_numbers_and_legend() {
    use panonav_agent::mcap_log::read_log;
    use panonav_agent::plot::{plot_episode, PlotGoal, PlotStyle};
    let run = offline_run();
    let png = run.log.with_file_name("figure.png");
    let info = plot_episode(&run.log, &png).unwrap();
    let img = image::open(&png).unwrap().to_rgb8();
    let style = PlotStyle::default();
    let near = |(px, py): (u32, u32), colour: image::Rgb<u8>, r: i64| -> bool {
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                let (x, y) = (px as i64 + dx, py as i64 + dy);
                x >= 0
                    && y >= 0
                    && (x as u32) < img.width()
                    && (y as u32) < img.height()
                    && *img.get_pixel(x as u32, y as u32) == colour
            })
        })
    };
    let in_box = |[x0, y0, x1, y1]: [u32; 4], colour: image::Rgb<u8>| -> usize {
        (y0..=y1.min(img.height() - 1))
            .flat_map(|y| (x0..=x1.min(img.width() - 1)).map(move |x| (x, y)))
            .filter(|&(x, y)| *img.get_pixel(x, y) == colour)
            .count()
    };
    // the goal region: the log carries the episode's view points, and they are drawn cyan
    let log = read_log(&run.log).unwrap();
    let goal: PlotGoal =
        serde_json::from_str(&log.metadata["episode"]["goal"]).expect("goal metadata");
    assert!(goal.view_points.len() > 10, "{}", goal.view_points.len());
    assert_eq!(info.view_points, goal.view_points.len());
    let hit = goal
        .view_points
        .iter()
        .filter(|p| near(info.pixel_of(p[0], p[1]), style.view_point, 1))
        .count();
    assert!(
        hit * 2 > goal.view_points.len(),
        "{hit} of {} view points visible",
        goal.view_points.len()
    );
    // the target's boxes are red, with the category written in red above the first
    assert_eq!(info.target_boxes_px.len(), goal.boxes.len());
    let [x0, y0, x1, _] = info.target_boxes_px[0];
    assert!(near((x0, y0), style.target, 1));
    let label = [
        x0,
        y0.saturating_sub(20),
        x1.max(x0 + 60),
        y0.saturating_sub(2),
    ];
    assert!(in_box(label, style.target) > 15, "the target's label");
    // the other objects: brown boxes, each labelled
    assert!(
        info.object_boxes_px.len() >= 3,
        "{:?}",
        info.object_boxes_px
    );
    for (b, name) in &info.object_boxes_px {
        assert!(!name.is_empty());
        assert!(in_box(*b, style.object) > 0, "{name}'s box at {b:?}");
    }
    // start (green) and end (purple X) markers
    let s = run.report.start.position;
    assert!(near(info.pixel_of(s.x, s.z), style.start, 2));
    let end = run.report.trajectory.last().unwrap();
    assert_eq!(info.end_px, info.pixel_of(end[0], end[2]));
    assert!(near(info.end_px, style.end, 2));
    // the decisions, numbered 1.. in blue next to their points
    assert_eq!(info.decision_labels_px.len(), run.report.decisions);
    for (i, (text, (x, y))) in info.decision_labels_px.iter().enumerate() {
        assert_eq!(text, &(i + 1).to_string());
        let w = 12 * text.len() as u32;
        assert!(
            in_box([*x, *y, x + w, y + 14], style.decision) > 5,
            "decision {text}'s number at ({x}, {y})"
        );
    }
    // the legend under the map names each element and shows its colour
    for entry in [
        "path",
        "start",
        "end",
        "decision points, in order",
        "target: sofa",
        "other objects",
    ] {
        assert!(
            info.legend.iter().any(|e| e == entry),
            "{entry}: {:?}",
            info.legend
        );
    }
    assert!(info.legend.iter().any(|e| e.starts_with("goal region (")));
    let strip = info.legend_px.expect("a legend");
    assert!(strip[1] >= info.map_height);
    for c in [
        style.path,
        style.start,
        style.end,
        style.decision,
        style.target,
        style.view_point,
        style.object,
        style.ink,
    ] {
        assert!(in_box(strip, c) > 0, "{c:?} in the legend");
    }
}

#[test]
fn the_svg_figure_is_well_formed_xml_with_every_element() {
    use panonav_agent::plot::plot_episode;
    let run = offline_run();
    let svg_path = run.log.with_file_name("figure.svg");
    let info = plot_episode(&run.log, &svg_path).unwrap();
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let mut reader = quick_xml::Reader::from_str(&svg);
    let (mut texts, mut circles, mut rects, mut images) = (Vec::new(), 0, 0, 0);
    let mut in_text = false;
    loop {
        match reader.read_event() {
            Ok(quick_xml::events::Event::Eof) => break,
            Ok(quick_xml::events::Event::Start(e)) | Ok(quick_xml::events::Event::Empty(e)) => {
                match e.name().as_ref() {
                    b"text" => in_text = true,
                    b"circle" => circles += 1,
                    b"rect" => rects += 1,
                    b"image" => images += 1,
                    _ => {}
                }
            }
            Ok(quick_xml::events::Event::Text(t)) if in_text => {
                texts.push(t.decode().unwrap().into_owned());
                in_text = false;
            }
            Ok(_) => {}
            Err(e) => panic!("not well-formed XML at {}: {e}", reader.buffer_position()),
        }
    }
    assert_eq!(images, 1, "the floor raster");
    assert!(circles > info.view_points + info.decision_points);
    assert!(rects >= info.target_boxes_px.len() + info.object_boxes_px.len());
    assert!(texts.iter().any(|t| t == "sofa"), "{texts:?}");
    for i in 1..=info.decision_points {
        assert!(texts.contains(&i.to_string()), "decision {i}");
    }
    for entry in ["path", "start", "end", "target: sofa"] {
        assert!(
            texts.iter().any(|t| t == entry),
            "legend entry {entry}: {texts:?}"
        );
    }
}

// ---- (b): the MLLM leg over HTTP -----------------------------------------------------------

/// The ground-truth parser and planner, remembering their answers keyed by the image they saw,
/// so that a scripted server can answer what the ground truth says.
#[derive(Default)]
struct Recorder {
    locals: Mutex<HashMap<u64, LocalDescription>>,
    globals: Mutex<HashMap<Vec<u64>, GlobalSummary>>,
    decisions: Mutex<Vec<Decision>>,
}

struct RecordingParser(Arc<Recorder>);

impl SceneParser for RecordingParser {
    fn name(&self) -> String {
        "ground-truth (recorded)".into()
    }
    fn needs_ground_truth(&self) -> bool {
        true
    }
    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        let p = GroundTruthParser::default().parse(input)?;
        let keys: Vec<u64> = input.views.iter().map(|v| image_key(&v.rgb)).collect();
        let mut locals = self.0.locals.lock().unwrap();
        for (k, l) in keys.iter().zip(&p.locals) {
            locals.insert(*k, l.clone());
        }
        if let Some(g) = &p.global {
            self.0.globals.lock().unwrap().insert(keys, g.clone());
        }
        Ok(p)
    }
}

struct RecordingDecider(Arc<Recorder>);

impl Decider for RecordingDecider {
    fn name(&self) -> String {
        "heuristic (recorded)".into()
    }
    fn decide(&self, d: &DecisionInput) -> DecisionOutcome {
        let o = HeuristicPlanner::default().decide(d);
        self.0.decisions.lock().unwrap().push(o.decision.clone());
        o
    }
}

#[derive(Default)]
struct Seen {
    local: usize,
    global_6: usize,
    global_1: usize,
    decision: usize,
    problems: Vec<String>,
}

#[test]
fn mllm_leg_over_http_replays_the_ground_truth_episode() {
    // 1. the ground-truth run, recording what a perfect model would answer
    let rec = Arc::new(Recorder::default());
    let mut w = world(SMALL_HOUSE, START_SEED);
    let truth = run(
        &mut w,
        &RecordingParser(rec.clone()),
        &RecordingDecider(rec.clone()),
        &config(120),
        None,
        &AtomicBool::new(false),
        &mut |_| {},
    );
    assert!(truth.metrics.success, "{truth:?}");

    // 2. a server that answers those descriptions for the images it is shown, in the forms
    //    models write (some fenced with prose around), and checks every request's shape
    let seen = Arc::new(Mutex::new(Seen::default()));
    let server = replaying_server(rec.clone(), seen.clone());

    // 3. the same episode with the MLLM parser and the LLM decider over HTTP
    let mllm = model(&server.url(), |_| {});
    let llm = model(&server.url(), |c| c.model = "scripted-llm".into());
    let parser = MllmParser::new(mllm).with_prompts(PromptSet::builtin());
    let decider = llm_decider(llm);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mllm.mcap");
    let mut w = world(SMALL_HOUSE, START_SEED);
    let report = run(
        &mut w,
        &parser,
        &decider,
        &config(120),
        Some(&path),
        &AtomicBool::new(false),
        &mut |_| {},
    );

    let seen = seen.lock().unwrap();
    assert!(seen.problems.is_empty(), "{:?}", seen.problems);
    assert_eq!(seen.decision, report.decisions);
    assert_eq!(
        seen.global_6, report.decisions,
        "one 6-image summary per decision"
    );
    assert!(seen.local >= 6 * report.decisions);
    // an approach's look parses the forward view alone: its local description, no summary
    assert_eq!(seen.global_1, 0, "a look asks for no global summary");
    let looks = seen.local - 6 * report.decisions;
    eprintln!(
        "model calls: {} ({} decisions x (6 local + 1 global + 1 decision) + {looks} looks x 1 local; \
         with a summary per look as before: {})",
        report.model_calls,
        report.decisions,
        report.model_calls + looks
    );
    assert_eq!(report.fallbacks, 0);
    // the model answered what the ground truth says: the same episode, to the step
    assert_eq!(report.metrics, truth.metrics);
    assert_eq!(report.trajectory, truth.trajectory);
    assert!(report.parser.starts_with("mllm:") && report.decider.starts_with("llm:"));
    assert_eq!(report.model_calls, server.request_count());
    assert_eq!(report.prompt_tokens, 10 * server.request_count() as u64);

    the_log_keeps_every_prompt_and_answer(&path, &report, looks);
}

/// A server that answers the recorded ground-truth descriptions and decisions for the images
/// it is shown, in the forms models write (some fenced with prose around), and notes in
/// `seen` every request whose shape is wrong.
fn replaying_server(rec: Arc<Recorder>, seen_all: Arc<Mutex<Seen>>) -> ScriptedServer {
    ScriptedServer::start(move |r| {
        let body = r.json().expect("a JSON body");
        let images = image_urls(&body);
        let mut seen = seen_all.lock().unwrap();
        if r.path != "/v1/chat/completions" || r.method != "POST" {
            seen.problems.push(format!("{} {}", r.method, r.path));
        }
        if body["response_format"]["type"] != "json_schema" {
            seen.problems.push(format!(
                "no json_schema response_format: {}",
                body["response_format"]
            ));
        }
        if images
            .iter()
            .any(|u| !u.starts_with("data:image/png;base64,"))
        {
            seen.problems
                .push("an image that is not a PNG data URL".into());
        }
        match kind(&body).as_str() {
            "local_description" => {
                seen.local += 1;
                if images.len() != 2 {
                    seen.problems
                        .push(format!("local request with {} images", images.len()));
                    return ScriptedReply::new(400, "want 2 images");
                }
                let key = image_key(&decode_image(&images[0]));
                let Some(l) = rec.locals.lock().unwrap().get(&key).cloned() else {
                    seen.problems
                        .push("a local view the ground truth never saw".into());
                    return ScriptedReply::chat(LOCAL_ANSWER);
                };
                let text = if seen.local.is_multiple_of(2) {
                    fenced("Here is my analysis of this direction:", &l)
                } else {
                    serde_json::to_string(&l).unwrap()
                };
                ScriptedReply::chat(&text)
            }
            "global_summary" => {
                match images.len() {
                    6 => seen.global_6 += 1,
                    1 => seen.global_1 += 1,
                    n => seen
                        .problems
                        .push(format!("global request with {n} images")),
                }
                let keys: Vec<u64> = images.iter().map(|u| image_key(&decode_image(u))).collect();
                let Some(g) = rec.globals.lock().unwrap().get(&keys).cloned() else {
                    seen.problems
                        .push("a panorama the ground truth never saw".into());
                    return ScriptedReply::chat(GLOBAL_ANSWER);
                };
                ScriptedReply::chat(&fenced("Summary of the panorama:", &g))
            }
            "decision" => {
                if !images.is_empty() {
                    seen.problems
                        .push(format!("decision request with {} images", images.len()));
                }
                if is_repair(&body) {
                    seen.problems.push("an unexpected repair request".into());
                }
                let i = seen.decision;
                seen.decision += 1;
                let Some(d) = rec.decisions.lock().unwrap().get(i).cloned() else {
                    seen.problems
                        .push(format!("decision {i} beyond the recorded run"));
                    return ScriptedReply::chat(DECISION_AHEAD);
                };
                ScriptedReply::chat(&if i.is_multiple_of(2) {
                    fenced("Sure! Here is my decision:", &d)
                } else {
                    serde_json::to_string(&d).unwrap()
                })
            }
            other => {
                seen.problems
                    .push(format!("unknown request kind {other:?}"));
                ScriptedReply::new(400, "unknown")
            }
        }
    })
}

/// The MLLM episode's log keeps every prompt and raw answer, each parse, and the approach's
/// forward views (`global_1` of them).
fn the_log_keeps_every_prompt_and_answer(path: &Path, report: &EpisodeReport, looks: usize) {
    let log = read_log(path).unwrap();
    let calls = json_of(&log, "/panonav/model_call");
    assert_eq!(calls.len(), report.model_calls);
    let decision_calls: Vec<_> = calls
        .iter()
        .filter(|c| c["purpose"] == "decision")
        .collect();
    assert_eq!(decision_calls.len(), report.decisions);
    assert!(decision_calls[0]["prompt"]
        .as_str()
        .unwrap()
        .contains("sofa"));
    assert!(decision_calls[0]["raw_answer"]
        .as_str()
        .unwrap()
        .starts_with("Sure! Here is my decision:\n\n```json"));
    let local3 = calls.iter().find(|c| c["purpose"] == "local:3").unwrap();
    assert!(local3["prompt"].as_str().unwrap().contains("<image"));
    assert!(!local3["raw_answer"].as_str().unwrap().is_empty());
    assert!(calls.iter().any(|c| c["purpose"] == "global"));
    let parses = json_of(&log, "/panonav/parse");
    assert_eq!(parses.len(), report.decisions);
    assert_eq!(parses[0]["source"]["kind"], "mllm");
    // the approach to the sofa parsed the forward view each step, and logged it
    assert!(looks > 0, "the episode approached the sofa");
    let approach = json_of(&log, "/panonav/approach");
    assert_eq!(approach.len(), looks);
    assert!(approach.iter().any(|a| a["local"]["objects"]
        .as_array()
        .is_some_and(|o| o.iter().any(|o| o["name"] == "sofa"))));
    assert_eq!(parses[0]["locals"].as_array().unwrap().len(), 6);
}

// ---- (c): garbage answers, then the fallback -----------------------------------------------

#[test]
fn garbage_decisions_fall_back_and_the_episode_goes_on() {
    let server = ScriptedServer::start(|r| match r.index {
        0 => ScriptedReply::chat(
            "I'm sorry, I cannot determine a direction from the descriptions alone. \
             The rooms all look similar to me.",
        ),
        1 => ScriptedReply::chat("<html><body>Bad Gateway</body></html>"),
        _ => ScriptedReply::chat(DECISION_AHEAD),
    });
    let decider = llm_decider(model(&server.url(), |_| {}));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("garbage.mcap");
    let mut w = world(HOUSE, START_SEED);
    let mut lines = Vec::new();
    let report = run(
        &mut w,
        &GroundTruthParser::default(),
        &decider,
        &config(30),
        Some(&path),
        &AtomicBool::new(false),
        &mut |s| lines.push(s.to_string()),
    );
    assert_eq!(report.fallbacks, 1, "{report:?}");
    assert!(report.decisions >= 2, "the episode went on: {report:?}");
    assert!(lines[0].contains("[fallback]"), "{}", lines[0]);
    assert!(!lines[1].contains("[fallback]"), "{}", lines[1]);
    let log = read_log(&path).unwrap();
    let decisions = json_of(&log, "/panonav/decision");
    assert!(decisions[0]["fallback"].is_string(), "{}", decisions[0]);
    assert!(decisions[0]["reason"]
        .as_str()
        .unwrap()
        .starts_with("fallback:"));
    assert_eq!(
        decisions[0]["found"], false,
        "a fallback never claims the target"
    );
    assert!(decisions[1]["fallback"].is_null());
    assert_eq!(decisions[1]["direction"], 1);
    let calls = json_of(&log, "/panonav/model_call");
    assert_eq!(calls[0]["repaired"], false);
    assert_eq!(calls[1]["repaired"], true, "the second call is the repair");
    assert!(calls[1]["prompt"].as_str().unwrap().contains("I'm sorry"));
    assert_eq!(
        calls[1]["raw_answer"],
        "<html><body>Bad Gateway</body></html>"
    );
}

// ---- (d): a dead, slow or failing server ---------------------------------------------------

fn closed_port_url() -> String {
    let l = std::net::TcpListener::bind(("127.0.0.1", 0)).unwrap();
    let port = l.local_addr().unwrap().port();
    drop(l);
    format!("http://127.0.0.1:{port}/v1")
}

#[test]
fn a_dead_server_leaves_every_view_unavailable_and_the_episode_ends_cleanly() {
    let parser = MllmParser::new(model(&closed_port_url(), |c| c.retries = 1));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dead.mcap");
    let mut w = world(HOUSE, START_SEED);
    let mut lines = Vec::new();
    let report = run(
        &mut w,
        &parser,
        &HeuristicPlanner::default(),
        &config(20),
        Some(&path),
        &AtomicBool::new(false),
        &mut |s| lines.push(s.to_string()),
    );
    assert!(report.decisions >= 2, "{report:?}");
    assert_eq!(report.fallbacks, report.decisions);
    assert!(!report.metrics.success);
    let f = &report.model_failures;
    assert_eq!(f.decision_fallbacks, report.decisions);
    assert_eq!(f.parse_fallbacks, report.decisions);
    assert_eq!(f.failed_calls, 7 * report.decisions);
    assert_eq!(f.unavailable_views, 6 * report.decisions);
    assert_eq!(f.missing_summaries, report.decisions);
    assert!(lines[0].starts_with("parse partial:"), "{}", lines[0]);
    assert!(
        lines[0].contains("cannot reach the model server"),
        "{}",
        lines[0]
    );
    let log = read_log(&path).unwrap();
    let events = json_of(&log, "/panonav/fallback");
    // per decision: six views unavailable, no global summary, the decision's fallback
    assert_eq!(events.len(), 8 * report.decisions);
    assert!(events[0]["error"]
        .as_str()
        .unwrap()
        .contains("cannot reach the model server"));
    assert_eq!(
        events
            .iter()
            .filter(|e| e["event"] == "decision_fallback")
            .count(),
        report.decisions
    );
    let parses = json_of(&log, "/panonav/parse");
    assert_eq!(
        parses[0]["unavailable"],
        serde_json::json!([1, 2, 3, 4, 5, 6])
    );
    assert!(parses[0]["global"].is_null());
    // the failed calls are logged with their error
    let calls = json_of(&log, "/panonav/model_call");
    assert!(!calls.is_empty());
    assert!(calls.iter().all(|c| c["error"].is_string()));
    assert_eq!(log.metadata["result"]["success"], "false");
    assert_eq!(log.summary_message_count, Some(log.messages.len() as u64));
}

#[test]
fn a_slow_server_times_out_and_the_log_stays_readable() {
    let server = ScriptedServer::start(|r| generic_answer(r).with_delay(Duration::from_secs(5)));
    let parser = MllmParser::new(model(&server.url(), |c| {
        c.timeout_s = 0.4;
        c.retries = 0;
    }));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("slow.mcap");
    let mut w = world(HOUSE, START_SEED);
    let mut lines = Vec::new();
    let report = run(
        &mut w,
        &parser,
        &HeuristicPlanner::default(),
        &config(13),
        Some(&path),
        &AtomicBool::new(false),
        &mut |s| lines.push(s.to_string()),
    );
    assert!(report.decisions >= 1);
    assert!(
        lines[0].contains("did not answer within 0.4 s"),
        "{}",
        lines[0]
    );
    assert_eq!(report.model_failures.failed_calls, 7 * report.decisions);
    let log = read_log(&path).unwrap();
    let events = json_of(&log, "/panonav/fallback");
    assert!(events[0]["error"]
        .as_str()
        .unwrap()
        .contains("did not answer within"));
    assert!(log.metadata.contains_key("result"));
}

#[test]
fn server_errors_then_success_work_inside_an_episode() {
    let failures = Arc::new(AtomicUsize::new(0));
    let f = failures.clone();
    let server = ScriptedServer::start(move |r| {
        if r.index < 4 {
            f.fetch_add(1, Ordering::SeqCst);
            ScriptedReply::new(500, r#"{"error":{"message":"CUDA out of memory"}}"#)
        } else {
            generic_answer(r)
        }
    });
    let parser = MllmParser::new(model(&server.url(), |c| c.retries = 3));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("retries.mcap");
    let mut w = world(HOUSE, START_SEED);
    let report = run(
        &mut w,
        &parser,
        &HeuristicPlanner::default(),
        &config(14),
        Some(&path),
        &AtomicBool::new(false),
        &mut |_| {},
    );
    assert_eq!(failures.load(Ordering::SeqCst), 4);
    assert_eq!(report.fallbacks, 0, "{report:?}");
    assert_eq!(report.model_calls, 7 * report.decisions);
    assert_eq!(server.request_count(), report.model_calls + 4, "4 retried");
    assert_eq!(
        report.model_failures,
        Default::default(),
        "the client's own retries hid nothing: no call failed"
    );
    let log = read_log(&path).unwrap();
    assert_eq!(log.counts().get("/panonav/error"), None);
    let parses = json_of(&log, "/panonav/parse");
    assert_eq!(parses.len(), report.decisions);
    assert_eq!(parses[0]["global"]["room_type"], "dining room");
    assert_eq!(parses[0]["locals"][0]["objects"][0]["name"], "chair");
}

// ---- (e): Ctrl-C ----------------------------------------------------------------------------

#[test]
fn ctrl_c_mid_episode_leaves_a_finished_valid_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("interrupted.mcap");
    let mut w = world(HOUSE, START_SEED);
    let stop = AtomicBool::new(false);
    let mut lines = 0;
    let report = run(
        &mut w,
        &GroundTruthParser::default(),
        &HeuristicPlanner::default(),
        &config(200),
        Some(&path),
        &stop,
        // Ctrl-C arrives while the second decision is being carried out (its progress line
        // starts with "step"; the motions' lines do not count)
        &mut |l| {
            if l.starts_with("step") {
                lines += 1;
            }
            if lines == 2 {
                stop.store(true, Ordering::SeqCst);
            }
        },
    );
    assert!(report.interrupted);
    assert_eq!(report.decisions, 2);
    assert!(!report.metrics.success);
    let log = read_log(&path).unwrap();
    assert_eq!(log.metadata["result"]["interrupted"], "true");
    assert_eq!(log.counts()["/panonav/decision"], 2);
    assert_eq!(log.counts()["/agent/trajectory"], 1);
    assert_eq!(log.summary_message_count, Some(log.messages.len() as u64));
    if let Some(python) = python_with_mcap() {
        let out = check_mcap(
            python,
            &path,
            &[
                "/panonav/decision=2".into(),
                "/camera/1/image=2".into(),
                "/agent/trajectory=1".into(),
            ],
        );
        assert!(out.contains("[foxglove.CompressedImage, protobuf/protobuf]"));
        assert!(out.contains("[foxglove.PosesInFrame, protobuf/protobuf]"));
        assert!(out.contains("'interrupted': 'true'"), "{out}");
    }
}

#[test]
fn ctrl_c_from_another_thread_stops_the_episode() {
    let mut w = world(HOUSE, START_SEED);
    let stop = Arc::new(AtomicBool::new(false));
    let s = stop.clone();
    // a "signal handler" thread: Ctrl-C pressed shortly after the start
    let t = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        s.store(true, Ordering::SeqCst);
    });
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("signal.mcap");
    // an MLLM that takes 2 s per answer: the episode cannot end before the signal
    let server = ScriptedServer::start(|r| generic_answer(r).with_delay(Duration::from_secs(2)));
    let parser = MllmParser::new(model(&server.url(), |_| {}));
    let report = run(
        &mut w,
        &parser,
        &HeuristicPlanner::default(),
        &config(200),
        Some(&path),
        &stop,
        &mut |_| {},
    );
    t.join().unwrap();
    assert!(report.interrupted);
    assert_eq!(
        report.decisions, 1,
        "the step in progress finishes, then it stops"
    );
    let log = read_log(&path).unwrap();
    assert_eq!(log.metadata["result"]["interrupted"], "true");
}

// ---- (f): the API key never reaches the log -------------------------------------------------

#[test]
fn the_api_key_is_sent_but_never_logged() {
    test_env();
    let server = ScriptedServer::start(generic_answer);
    let m = model(&server.url(), |c| c.api_key_env = Some(KEY_VAR.into()));
    let parser = MllmParser::new(m.clone());
    let decider = llm_decider(m);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("secret.mcap");
    let mut w = world(HOUSE, START_SEED);
    let mut lines = String::new();
    let report = run(
        &mut w,
        &parser,
        &decider,
        &config(8),
        Some(&path),
        &AtomicBool::new(false),
        &mut |s| lines.push_str(s),
    );
    assert!(report.model_calls >= 8);
    let reqs = server.requests();
    assert!(!reqs.is_empty());
    for r in &reqs {
        assert_eq!(
            r.header("authorization"),
            Some(format!("Bearer {SECRET}").as_str())
        );
    }
    // not in the file, not in any decompressed message, schema or metadata, nor the output
    let bytes = std::fs::read(&path).unwrap();
    assert!(!contains(&bytes, SECRET.as_bytes()));
    let log = read_log(&path).unwrap();
    assert!(log.messages.len() > 50);
    for m in &log.messages {
        assert!(!contains(&m.data, SECRET.as_bytes()), "in {}", m.topic);
        assert!(!contains(&m.data, b"sk-panonav"), "in {}", m.topic);
    }
    for (name, md) in &log.metadata {
        for (k, v) in md {
            assert!(!v.contains(SECRET), "metadata {name}.{k}");
        }
    }
    for s in log.schemas.values() {
        assert!(!contains(s, SECRET.as_bytes()));
    }
    assert!(!lines.contains(SECRET));
    assert!(!serde_json::to_string(&report).unwrap().contains(SECRET));
}

fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

// ---- the official Python reader -------------------------------------------------------------

fn python_with_mcap() -> Option<&'static str> {
    let ok = Command::new("python3")
        .args(["-c", "import mcap, mcap_protobuf"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if ok {
        return Some("python3");
    }
    if std::env::var_os("CI").is_some() {
        panic!("python3 with mcap and mcap-protobuf-support is missing under CI");
    }
    eprintln!("notice: python3 with mcap and mcap-protobuf-support not found; skipping");
    None
}

/// Runs `tests/check_mcap.py` and returns its output; fails the test if the check fails.
fn check_mcap(python: &str, file: &Path, expect: &[String]) -> String {
    let mut cmd = Command::new(python);
    cmd.arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/check_mcap.py"))
        .arg(file);
    for e in expect {
        cmd.args(["--expect", e]);
    }
    let out = cmd.output().unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "check_mcap.py failed:\n{text}");
    text
}

// ---- stop now: a hanging model call is cancelled, the log still finished --------------------

#[test]
fn stop_now_cancels_a_hanging_call_and_the_log_is_finished() {
    let mut w = world(HOUSE, START_SEED);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("abort.mcap");
    // a server that holds every request for a minute
    let server = ScriptedServer::start(|r| generic_answer(r).with_delay(Duration::from_secs(60)));
    let stop = Stop::new();
    let mut c = ModelConfig::new(server.url(), "scripted-vl");
    c.timeout_s = 120.0;
    let m: Arc<dyn ChatModel> = Arc::new(
        OpenAiClient::new(c)
            .unwrap()
            .with_cancel(stop.cancel_token()),
    );
    let parser = MllmParser::new(m);
    let (report, latency) = std::thread::scope(|s| {
        let aborted = s.spawn(|| {
            // once the first step's calls are in flight: SIGTERM, as the CLI sees it
            while server.request_count() == 0 {
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_millis(300));
            stop.abort();
            Instant::now()
        });
        let report = run(
            &mut w,
            &parser,
            &HeuristicPlanner::default(),
            &config(200),
            Some(&path),
            &stop,
            &mut |_| {},
        );
        let done = Instant::now();
        (report, done - aborted.join().unwrap())
    });
    eprintln!("episode stopped {latency:?} after the abort");
    assert!(
        latency < Duration::from_millis(1500),
        "the episode ended {latency:?} after the abort"
    );
    assert!(report.interrupted);
    assert_eq!(report.decisions, 0, "the step in progress is abandoned");
    let log = read_log(&path).unwrap();
    assert!(log.truncated.is_none());
    assert_eq!(log.summary_message_count, Some(log.messages.len() as u64));
    assert_eq!(log.metadata["result"]["interrupted"], "true");
    assert_eq!(log.counts()["/panonav/result"], 1);
    assert!(!log.counts().contains_key("/panonav/decision"));
}

#[test]
fn a_key_echoed_in_successful_answers_never_reaches_the_log() {
    test_env();
    // every answer is valid and carries the key it was sent: in prose and in a parsed field
    let server = ScriptedServer::start(|r| {
        let auth = r.header("authorization").unwrap_or("").to_string();
        let key = auth.trim_start_matches("Bearer ").to_string();
        let body = r.json().unwrap_or_default();
        ScriptedReply::chat(&match kind(&body).as_str() {
            "local_description" => format!("{LOCAL_ANSWER}\n(request authorised by {auth})"),
            "global_summary" => GLOBAL_ANSWER.replace("hallway.", &format!("hallway {key}.")),
            _ => format!(
                r#"{{"direction": 1, "found": false, "reason": "ahead; your key is {key}"}}"#
            ),
        })
    });
    let m = model(&server.url(), |c| c.api_key_env = Some(KEY_VAR.into()));
    let parser = MllmParser::new(m.clone());
    let decider = llm_decider(m);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("echo.mcap");
    let mut w = world(HOUSE, START_SEED);
    let mut lines = String::new();
    let report = run(
        &mut w,
        &parser,
        &decider,
        &config(8),
        Some(&path),
        &AtomicBool::new(false),
        &mut |s| lines.push_str(s),
    );
    assert!(report.model_calls >= 8);
    assert_eq!(report.fallbacks, 0, "the answers were usable");
    let bytes = std::fs::read(&path).unwrap();
    assert!(!contains(&bytes, SECRET.as_bytes()));
    let log = read_log(&path).unwrap();
    let mut redacted = 0;
    for m in &log.messages {
        assert!(!contains(&m.data, SECRET.as_bytes()), "in {}", m.topic);
        redacted += contains(&m.data, b"<redacted>") as usize;
    }
    assert!(
        redacted > 0,
        "the echoed key was replaced, not the answers dropped"
    );
    assert!(!lines.contains(SECRET), "progress lines");
    assert!(lines.contains("your key is <redacted>"), "{lines}");
    assert!(!serde_json::to_string(&report).unwrap().contains(SECRET));
}

#[test]
fn while_a_model_call_hangs_the_steps_before_it_are_on_disk() {
    let mut w = world(SMALL_HOUSE, START_SEED);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("hang.mcap");
    // the first step's seven calls answer at once; from the second step on the server hangs
    let server = ScriptedServer::start(|r| {
        let reply = generic_answer(r);
        if r.index >= 7 {
            reply.with_delay(Duration::from_secs(60))
        } else {
            reply
        }
    });
    let stop = Stop::new();
    let mut c = ModelConfig::new(server.url(), "scripted-vl");
    c.timeout_s = 120.0;
    let m: Arc<dyn ChatModel> = Arc::new(
        OpenAiClient::new(c)
            .unwrap()
            .with_cancel(stop.cancel_token()),
    );
    let parser = MllmParser::new(m);
    let seen = std::thread::scope(|s| {
        let reader = s.spawn(|| {
            while server.request_count() <= 7 {
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_millis(200));
            // what a kill -9 now would leave: the file as it is, no footer
            let read = read_log(&path).unwrap();
            stop.abort();
            read
        });
        run(
            &mut w,
            &parser,
            &HeuristicPlanner::default(),
            &config(200),
            Some(&path),
            &stop,
            &mut |_| {},
        );
        reader.join().unwrap()
    });
    assert!(seen.truncated.is_some(), "the log was still open");
    assert_eq!(seen.metadata["episode"]["target"], "sofa");
    let c = seen.counts();
    assert_eq!(c.get("/panonav/decision"), Some(&1), "{c:?}");
    assert_eq!(c.get("/panonav/model_call"), Some(&7), "{c:?}");
    assert!(c.contains_key("/camera/1/image"), "{c:?}");
    // and the first step's moves, logged after the decision, before the next wait
    assert!(c.get("/panonav/action").is_some_and(|n| *n >= 1), "{c:?}");
    let done = read_log(&path).unwrap();
    assert!(done.truncated.is_none());
    assert_eq!(done.metadata["result"]["interrupted"], "true");
}
