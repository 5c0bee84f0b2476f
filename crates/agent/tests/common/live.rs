//! The offline episode the live-view tests publish (house seed 1 with 3 rooms, the heuristic
//! planner on the ground truth), and the live server they serve it on.

use super::xdg;
use panonav_agent::episode::{run_episode, EpisodeConfig, EpisodeReport, HeuristicPlanner};
use panonav_agent::live::{LiveOptions, LiveServer};
use panonav_agent::mcap_log::EpisodeLog;
use panonav_panorama::parser::GroundTruthParser;
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{CameraIntrinsics, Renderer};
use panonav_sim::{AgentState, Embodiment, Goal, Simulator, SuccessCriterion};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub struct World {
    pub sim: Simulator,
    pub renderer: Renderer,
    pub start: AgentState,
    pub goal: Goal,
}

/// The offline episode of the episode tests: house seed 1 with 3 rooms, six decisions.
pub fn world() -> World {
    xdg();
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
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).unwrap();
    let goal = sim.make_goal("sofa", SuccessCriterion::default()).unwrap();
    let start = sim.sample_start(0, Some(&goal), 2.0).unwrap();
    let renderer = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: e.image_width,
            height: e.image_height,
            hfov_deg: e.hfov_deg,
        },
    )
    .expect("a renderer (Mesa lavapipe)");
    World {
        sim,
        renderer,
        start,
        goal,
    }
}

/// Runs the episode from its start, publishing through `log`; its report and wall time.
pub fn episode(w: &mut World, log: Option<&mut EpisodeLog>) -> (EpisodeReport, Duration) {
    w.sim.reset(w.start, Some(w.goal.clone())).unwrap();
    let config = EpisodeConfig {
        max_steps: 200,
        rig_360: true,
        ..Default::default()
    };
    let t0 = Instant::now();
    let r = run_episode(
        &mut w.sim,
        &mut w.renderer,
        &GroundTruthParser::default(),
        &HeuristicPlanner::default(),
        &config,
        log,
        &AtomicBool::new(false),
        &mut |_| {},
    )
    .unwrap();
    (r, t0.elapsed())
}

/// The tests of this file run one at a time: the timing test measures episodes, and the others'
/// episodes on the same two cores would be what it measured.
pub fn serial() -> std::sync::MutexGuard<'static, ()> {
    static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

pub fn server() -> LiveServer {
    LiveServer::start(LiveOptions::new("127.0.0.1:0".parse().unwrap())).unwrap()
}
