//! The closed-loop controller in the simulator: a pixel goal behind a table is reached around
//! it in one decision, and the robot API drives the same controller to the same actions as
//! the simulator loop for the same observations.

#[path = "../../sim/tests/common/boxes.rs"]
mod boxes;
mod common;

use boxes::BoxScene;
use image::RgbImage;
use nalgebra::Point3;
use panonav_agent::controller::{
    CameraModel, Command, Controller, ControllerConfig, GoalKind, Motion, MoveEnd,
};
use panonav_agent::episode::{run_episode, EpisodeConfig, HeuristicPlanner};
use panonav_agent::robot::{
    BoxError, MotionExecutor, PanoramaSource, RobotAction, RobotAgent, RobotConfig,
};
use panonav_panorama::parser::{
    GroundTruthParser, PanoramaInput, ParsedPanorama, SceneParseError, SceneParser,
};
use panonav_panorama::{DotGrid, ViewSet};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{CameraIntrinsics, Renderer};
use panonav_sim::{Action, AgentState, Embodiment, Simulator, SuccessCriterion};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

fn action(m: Motion) -> Action {
    match m {
        Motion::TurnLeft => Action::TurnLeft,
        Motion::TurnRight => Action::TurnRight,
        Motion::Forward => Action::MoveAhead,
        Motion::Stop => Action::Stop,
    }
}

#[test]
fn a_floor_goal_3_m_ahead_behind_a_table_is_reached_around_the_table_in_one_decision() {
    // a 6 x 6 m room; a 1.2 m wide, 0.75 m high table across the way, 1.2 to 1.8 m ahead of
    // the agent (which starts at the origin facing -Z)
    let scene = BoxScene::new()
        .wall([-3.0, -0.1, -4.5], [3.0, 0.0, 1.5])
        .wall([-3.1, 0.0, -4.5], [-3.0, 2.5, 1.5])
        .wall([3.0, 0.0, -4.5], [3.1, 2.5, 1.5])
        .wall([-3.0, 0.0, -4.6], [3.0, 2.5, -4.5])
        .wall([-3.0, 0.0, 1.5], [3.0, 2.5, 1.6])
        .object("table", [-0.6, 0.0, -1.8], [0.6, 0.75, -1.2])
        .build();
    let table = scene.objects[0].bounds;
    let e = Embodiment::default();
    let mut sim = Simulator::new(Arc::new(scene), e.clone(), 0.05, Some(0.0)).unwrap();
    sim.reset(AgentState::new(Point3::new(0.0, 0.0, 0.0), 0.0), None)
        .unwrap();
    // the pixel of the floor 3 m ahead, by the camera model: 0.88 m below the eye at 3 m
    let (w, h) = (e.image_width, e.image_height);
    let fx = w as f32 * 0.5 / (e.hfov_deg.to_radians() * 0.5).tan();
    let pixel = [w as f32 * 0.5, h as f32 * 0.5 + fx * e.camera_height / 3.0];
    let mut c = Controller::new(
        ControllerConfig::default(),
        CameraModel::of(&e),
        DotGrid::default(),
        e.turn_deg,
        e.forward_step,
    );
    let plan = c.goto_pixel(pixel, 0.0, (w, h)).expect("below the horizon");
    assert_eq!(plan.kind, GoalKind::Pixel);
    assert!(
        plan.offset[0].abs() < 1e-3 && (plan.offset[1] - 3.0).abs() < 1e-3,
        "{plan:?}"
    );
    let goal = Point3::new(0.0, 0.0, -3.0);
    let mut bumps = 0;
    let report = loop {
        match c.next_command() {
            Command::Move(m) => {
                let out = sim.step(action(m));
                bumps += out.collided as usize;
                c.moved(m, out.collided);
                // never through the table: the agent's centre stays a radius outside it
                let p = out.state.position;
                let inside = p.x > table.min.x - e.radius + 1e-3
                    && p.x < table.max.x + e.radius - 1e-3
                    && p.z > table.min.z - e.radius + 1e-3
                    && p.z < table.max.z + e.radius - 1e-3;
                assert!(!inside, "the agent at {p:?} overlaps the table {table:?}");
            }
            Command::Decide(r) => break r,
            other => panic!("a pixel goal neither looks nor stops: {other:?}"),
        }
    };
    assert_eq!(report.end, MoveEnd::Arrived, "{report:?}");
    let p = sim.state().position;
    let off = ((p.x - goal.x).powi(2) + (p.z - goal.z).powi(2)).sqrt();
    assert!(off <= 0.2, "ended {off:.2} m from the goal, at {p:?}");
    assert!(
        bumps >= 1,
        "the table is in the way: it must have been bumped into"
    );
    assert!(report.motions <= ControllerConfig::default().goal_steps);
    // around it, not through: the path is longer than the straight 3 m
    assert!(report.walked_m > 3.2, "{report:?}");
}

/// The controller's walk to its pixel goal in the simulator, the floor followed: its report
/// and the bumps on the way.
fn walk_to_goal(
    c: &mut Controller,
    sim: &mut Simulator,
) -> (panonav_agent::controller::MoveReport, usize) {
    let mut bumps = 0;
    loop {
        match c.next_command() {
            Command::Move(m) => {
                let out = sim.step(action(m));
                bumps += out.collided as usize;
                c.moved(m, out.collided);
                c.observe_height(out.state.position.y);
            }
            Command::Decide(r) => return (r, bumps),
            other => panic!("a pixel goal neither looks nor stops: {other:?}"),
        }
    }
}

#[test]
fn a_flight_of_stairs_is_walked_up_and_down_without_a_bump_and_changes_the_floor() {
    // 14 risers of 2.7/14 m (0.19 m, under the 0.2 m step) and 0.26 m treads up -Z from 0.4 m
    // ahead of the agent, to an upper floor at 2.7 m
    let rise = 2.7 / 14.0;
    let mut b = BoxScene::new().wall([-1.5, -0.1, -2.0], [1.5, 0.0, 1.5]);
    for i in 0..14 {
        let z0 = -(0.4 + i as f32 * 0.26);
        b = b.wall([-0.5, 0.0, z0 - 0.26], [0.5, (i + 1) as f32 * rise, z0]);
    }
    let top = -(0.4 + 14.0 * 0.26);
    // the upper floor, and a roof over both (an open-sky top is a roof, not a floor)
    let scene = b
        .wall([-1.5, 2.6, -9.0], [1.5, 2.7, top])
        .wall([-1.5, 5.3, -9.0], [1.5, 5.4, 1.5])
        .build();
    let e = Embodiment::default();
    let mut sim = Simulator::new(Arc::new(scene), e.clone(), 0.05, Some(0.0)).unwrap();
    sim.reset(AgentState::new(Point3::new(0.0, 0.0, 0.0), 0.0), None)
        .unwrap();
    let mut c = Controller::new(
        ControllerConfig::default(),
        CameraModel::of(&e),
        DotGrid::default(),
        e.turn_deg,
        e.forward_step,
    );
    // the goal 5.5 m ahead (on the upper floor, 1.5 m past the flight's top)
    let (w, h) = (e.image_width, e.image_height);
    let fx = w as f32 * 0.5 / (e.hfov_deg.to_radians() * 0.5).tan();
    let pixel = [w as f32 * 0.5, h as f32 * 0.5 + fx * e.camera_height / 5.5];
    c.goto_pixel(pixel, 0.0, (w, h)).expect("below the horizon");
    let (report, mut bumps) = walk_to_goal(&mut c, &mut sim);
    assert_eq!(report.end, MoveEnd::Arrived, "{report:?}");
    assert_eq!(bumps, 0, "a step up is not a bump: {report:?}");
    let up = sim.state().position;
    assert!((up.y - 2.7).abs() < 0.05, "on the upper floor: {up:?}");
    assert_eq!(c.floors.context().floor, 1);
    // and back down: turned round, a goal 5.3 m ahead, past the foot of the flight
    for _ in 0..6 {
        let out = sim.step(Action::TurnRight);
        c.moved(Motion::TurnRight, out.collided);
    }
    c.floors.decided();
    let pixel = [w as f32 * 0.5, h as f32 * 0.5 + fx * e.camera_height / 5.3];
    c.goto_pixel(pixel, 0.0, (w, h)).expect("below the horizon");
    let (report, down_bumps) = walk_to_goal(&mut c, &mut sim);
    bumps += down_bumps;
    assert_eq!(report.end, MoveEnd::Arrived, "{report:?}");
    assert_eq!(bumps, 0, "a step down is not a bump: {report:?}");
    assert!(sim.state().position.y.abs() < 0.05, "{:?}", sim.state());
    assert_eq!(c.floors.context().floor, 0);
    // and the simulator's surface joins the two floors through the flight
    let start = sim.grid.cell_of(&Point3::new(0.0, 0.0, 0.0)).unwrap();
    let end = sim.grid.cell_of(&up).unwrap();
    assert_eq!(sim.grid.component[start], sim.grid.component[end]);
}

/// A parser that answers with the ground truth and records each parse in order.
struct Recording {
    inner: GroundTruthParser,
    parses: Arc<Mutex<Vec<ParsedPanorama>>>,
}

impl SceneParser for Recording {
    fn name(&self) -> String {
        "recording ground truth".into()
    }
    fn needs_ground_truth(&self) -> bool {
        true
    }
    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        let p = self.inner.parse(input)?;
        self.parses.lock().unwrap().push(p.clone());
        Ok(p)
    }
}

/// The recorded parses again, in order, whatever the images.
struct Replay(Mutex<VecDeque<ParsedPanorama>>);

impl SceneParser for Replay {
    fn name(&self) -> String {
        "replay".into()
    }
    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        let p = self
            .0
            .lock()
            .unwrap()
            .pop_front()
            .expect("the robot asked for more parses than the simulator loop made");
        assert_eq!(p.locals.len(), input.views.len(), "the same kind of parse");
        Ok(p)
    }
}

/// The robot's body: a second simulator in the same world, moved by the robot's actions (its
/// bump signal is the simulator's collision).
struct SimBody {
    sim: Simulator,
    actions: Vec<Action>,
    path: Vec<[f32; 3]>,
}

impl MotionExecutor for SimBody {
    fn execute(&mut self, a: &RobotAction) -> Result<bool, BoxError> {
        let act = match a {
            RobotAction::TurnLeft(_) => Action::TurnLeft,
            RobotAction::TurnRight(_) => Action::TurnRight,
            RobotAction::MoveAhead(_) => Action::MoveAhead,
            RobotAction::Stop => Action::Stop,
        };
        self.actions.push(act);
        let out = self.sim.step(act);
        let p = out.state.position;
        self.path.push([p.x, p.y, p.z]);
        Ok(out.collided)
    }
}

/// Blank cameras: the observations are the replayed parses and the bump signals.
struct Blank;

impl PanoramaSource for Blank {
    fn capture(&mut self) -> Result<Vec<RgbImage>, BoxError> {
        Ok(vec![RgbImage::new(640, 480); 6])
    }
    fn capture_ahead(&mut self) -> Result<Option<RgbImage>, BoxError> {
        Ok(Some(RgbImage::new(640, 480)))
    }
}

#[test]
fn the_robot_api_and_the_simulator_loop_take_the_same_actions_for_the_same_observations() {
    common::xdg();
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
    let new_sim = || {
        let mut sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).unwrap();
        let goal = sim.make_goal("sofa", SuccessCriterion::pixnav()).unwrap();
        let start = sim.sample_start(0, Some(&goal), 2.0).unwrap();
        sim.reset(start, Some(goal)).unwrap();
        sim
    };
    // 1. the simulator loop, with a 360° rig (capture costs no turns, as for the robot's
    // cameras), recording every parse
    let mut sim = new_sim();
    let mut renderer = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: e.image_width,
            height: e.image_height,
            hfov_deg: e.hfov_deg,
        },
    )
    .unwrap();
    let parses = Arc::new(Mutex::new(Vec::new()));
    let parser = Recording {
        inner: GroundTruthParser::default(),
        parses: parses.clone(),
    };
    let config = EpisodeConfig {
        target: "sofa".into(),
        rig_360: true,
        ..Default::default()
    };
    let stop = std::sync::atomic::AtomicBool::new(false);
    let report = run_episode(
        &mut sim,
        &mut renderer,
        &parser,
        &HeuristicPlanner::default(),
        &config,
        None,
        &stop,
        &mut |_| {},
    )
    .unwrap();
    assert!(
        report.metrics.called_stop,
        "the episode ends with Stop: {report:?}"
    );
    assert!(report.decisions >= 2, "{} decisions", report.decisions);
    let recorded = parses.lock().unwrap().clone();
    assert!(
        recorded.iter().any(|p| p.locals.len() == 1),
        "the approach looked at the forward view"
    );
    // 2. the robot API over the same parses, moving a second simulator
    let body_sim = new_sim();
    let p0 = body_sim.state().position;
    let mut body = SimBody {
        sim: body_sim,
        actions: Vec::new(),
        path: vec![[p0.x, p0.y, p0.z]],
    };
    let mut robot = RobotAgent::new(
        Box::new(Replay(Mutex::new(recorded.into()))),
        Box::new(HeuristicPlanner::default()),
        RobotConfig {
            target: "sofa".into(),
            views: ViewSet::Six,
            turn_deg: e.turn_deg,
            step_m: e.forward_step,
            camera: CameraModel::of(&e),
            ..Default::default()
        },
    )
    .unwrap();
    let run = robot
        .run(&mut Blank, &mut body, report.decisions + 5)
        .unwrap();
    assert!(run.stopped);
    assert_eq!(run.decisions.len(), report.decisions);
    // the same path, step by step, and the same end
    assert_eq!(body.path.len(), report.trajectory.len(), "as many actions");
    for (i, (a, b)) in body.path.iter().zip(&report.trajectory).enumerate() {
        let d = ((a[0] - b[0]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        assert!(
            d < 1e-4,
            "step {i}: robot at {a:?}, simulator loop at {b:?}"
        );
    }
    assert_eq!(body.actions.last(), Some(&Action::Stop));
    assert_eq!(body.sim.state().yaw, sim.state().yaw);
}
