//! The robot API's closed loop with everything scripted, offline: a small 2D world (a room, a
//! table in the way, a sofa beyond it), a scripted perception model that describes each view
//! from the robot's true pose (what a perfect multimodal model would say, in SCAFFOLD dots and
//! distance classes: no pixels, no depth), the offline heuristic planner, and a motion executor
//! with a bump sensor. [`RobotAgent::run`] explores, goes round the table, approaches the sofa
//! with looks at the forward view and stops by it.
//!
//!     cargo run -p panonav-agent --example robot_scripted

use image::RgbImage;
use panonav_agent::episode::HeuristicPlanner;
use panonav_agent::robot::{
    BoxError, MotionExecutor, PanoramaSource, RobotAction, RobotAgent, RobotConfig,
};
use panonav_panorama::{
    ChatModel, ChatRequest, ChatResponse, DotGrid, MllmParser, ModelError, ViewSet,
};
use std::sync::{Arc, Mutex};

/// The robot's true pose: x right, y ahead of the start, heading clockwise (degrees).
#[derive(Debug, Clone, Copy)]
struct Pose {
    x: f32,
    y: f32,
    heading: f32,
}

const RADIUS: f32 = 0.2;
const HFOV: f32 = 79.0;
/// (x0, y0, x1, y1): the room's walls are at |x| = 3, y = -1 and y = 6.
const TABLE: [f32; 4] = [-0.8, 1.5, 0.8, 2.1];
const SOFA: [f32; 4] = [-0.5, 4.0, 0.5, 4.8];

fn blocked(x: f32, y: f32) -> bool {
    let hits = |b: [f32; 4]| {
        let dx = (b[0] - x).max(x - b[2]).max(0.0);
        let dy = (b[1] - y).max(y - b[3]).max(0.0);
        dx.hypot(dy) < RADIUS
    };
    x.abs() > 3.0 - RADIUS
        || !(-1.0 + RADIUS..6.0 - RADIUS).contains(&y)
        || hits(TABLE)
        || hits(SOFA)
}

/// The scripted perception model: describes view `local:N` from the true pose.
struct World(Arc<Mutex<Pose>>);

impl ChatModel for World {
    fn name(&self) -> String {
        "scripted world".into()
    }
    fn chat(&self, r: &ChatRequest) -> Result<ChatResponse, ModelError> {
        let p = *self.0.lock().unwrap();
        let text = if r.purpose == "global" {
            r#"{"objects": ["table", "sofa"], "room_type": "living room", "description": "a living room"}"#.to_string()
        } else {
            let d: f32 = r
                .purpose
                .trim_start_matches("local:")
                .parse()
                .unwrap_or(1.0);
            let view = p.heading + (d - 1.0) * 60.0;
            let (cx, cy) = ((SOFA[0] + SOFA[2]) / 2.0, SOFA[1]);
            let bearing = ((cx - p.x).atan2(cy - p.y).to_degrees() - view + 540.0) % 360.0 - 180.0;
            let range = (cx - p.x).hypot(cy - p.y);
            let objects = if bearing.abs() < HFOV / 2.0 {
                // the column of the sofa's dot; its distance class
                let col = (3.5 + bearing / (HFOV / 2.0) * 3.0).round().clamp(1.0, 6.0);
                let class = if range < 1.5 {
                    "near"
                } else if range < 3.5 {
                    "mid"
                } else {
                    "far"
                };
                format!(r#"{{"name": "sofa", "dot": [4, {col}], "distance": "{class}"}}"#)
            } else {
                String::new()
            };
            format!(
                r#"{{"objects": [{objects}], "relations": [], "room_type": "living room",
                "target_likelihood": {}, "information_richness": 0.5, "explorable": true,
                "walkable": null}}"#,
                if objects.is_empty() { 0.3 } else { 1.0 }
            )
        };
        Ok(ChatResponse {
            text,
            prompt_tokens: None,
            completion_tokens: None,
            seconds: 0.0,
        })
    }
}

/// Blank cameras (the scripted model reads the world, not the images).
struct Cameras;

impl PanoramaSource for Cameras {
    fn capture(&mut self) -> Result<Vec<RgbImage>, BoxError> {
        Ok(vec![RgbImage::new(160, 120); 6])
    }
    fn capture_ahead(&mut self) -> Result<Option<RgbImage>, BoxError> {
        Ok(Some(RgbImage::new(160, 120)))
    }
}

/// Moves the true pose; a step into the table, the sofa or a wall is blocked.
struct Base(Arc<Mutex<Pose>>);

impl MotionExecutor for Base {
    fn execute(&mut self, a: &RobotAction) -> Result<bool, BoxError> {
        let mut p = self.0.lock().unwrap();
        let blocked = match *a {
            RobotAction::TurnLeft(d) => {
                p.heading -= d;
                false
            }
            RobotAction::TurnRight(d) => {
                p.heading += d;
                false
            }
            RobotAction::MoveAhead(m) => {
                let h = p.heading.to_radians();
                let (x, y) = (p.x + m * h.sin(), p.y + m * h.cos());
                let b = blocked(x, y);
                if !b {
                    (p.x, p.y) = (x, y);
                }
                b
            }
            RobotAction::Stop => false,
        };
        println!(
            "  {a:?}{}  -> at ({:.2}, {:.2}) heading {:.0}°",
            if blocked { " BUMP" } else { "" },
            p.x,
            p.y,
            p.heading
        );
        Ok(blocked)
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let pose = Arc::new(Mutex::new(Pose {
        x: 0.0,
        y: 0.0,
        heading: 0.0,
    }));
    let mut agent = RobotAgent::new(
        Box::new(MllmParser::new(Arc::new(World(pose.clone())))),
        Box::new(HeuristicPlanner::default()),
        RobotConfig {
            target: "sofa".into(),
            views: ViewSet::Six,
            grid: DotGrid::default(),
            ..Default::default()
        },
    )?;
    let run = agent.run(&mut Cameras, &mut Base(pose.clone()), 10)?;
    for (i, (d, r)) in run.decisions.iter().zip(&run.reports).enumerate() {
        println!(
            "decision {}: direction {}, found {}, goal {:?} -> {:?} ({:.2} m walked, {} bumps)",
            i + 1,
            d.direction,
            d.found,
            d.goal.kind,
            r.end,
            r.walked_m,
            r.bumps
        );
    }
    let p = *pose.lock().unwrap();
    let dx = (SOFA[0] - p.x).max(p.x - SOFA[2]).max(0.0);
    let dy = (SOFA[1] - p.y).max(p.y - SOFA[3]).max(0.0);
    println!(
        "{} after {} decisions, {} motions and {} looks; {:.2} m from the sofa",
        if run.stopped {
            "stopped"
        } else {
            "did not stop"
        },
        run.decisions.len(),
        run.executed.len(),
        run.looks,
        dx.hypot(dy)
    );
    if !run.stopped {
        std::process::exit(1);
    }
    Ok(())
}
