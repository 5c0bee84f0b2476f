//! One PanoNav decision for a robot from six photos: reads `view_1.png` .. `view_6.png` from a
//! folder (direction 1 along the heading, then 60° steps clockwise), parses them with a
//! multimodal model, decides (with a language model, or the offline heuristic planner on the
//! model's descriptions) and prints what the closed-loop controller would have the robot do
//! for that decision: its floor goal, every motion (none blocked: there is no robot), and each
//! look at the forward view (`view_1.png` again: the photos do not change).
//!
//!     cargo run -p panonav-agent --example robot_from_images -- DIR \
//!         --mllm-url http://127.0.0.1:8080/v1 [--mllm-model NAME] \
//!         [--llm-url URL] [--llm-model NAME] [--api-key-env VAR] [--target sofa]
//!
//! There is no ground truth outside the simulator: without `--mllm-url` the example explains
//! that a model endpoint is required and exits with status 2.

use panonav_agent::client::{ModelConfig, OpenAiClient};
use panonav_agent::episode::{Decider, DecisionMode, HeuristicPlanner, LlmDecider};
use panonav_agent::robot::{
    BoxError, MotionExecutor, PanoramaSource, RobotAction, RobotAgent, RobotCommand, RobotConfig,
};
use panonav_panorama::prompts::PromptSet;
use panonav_panorama::{ChatModel, DotGrid, MllmParser};
use std::path::PathBuf;
use std::sync::Arc;

const USAGE: &str = "usage: robot_from_images DIR --mllm-url URL [--mllm-model NAME] \
[--llm-url URL] [--llm-model NAME] [--api-key-env VAR] [--target CATEGORY]";

/// The six photos of a folder, as one panorama.
struct Folder(PathBuf);

impl PanoramaSource for Folder {
    fn capture(&mut self) -> Result<Vec<image::RgbImage>, BoxError> {
        (1..=6)
            .map(|d| {
                let p = self.0.join(format!("view_{d}.png"));
                image::open(&p)
                    .map(|i| i.to_rgb8())
                    .map_err(|e| format!("cannot read {}: {e}", p.display()).into())
            })
            .collect()
    }
}

/// Prints each motion instead of moving; never blocked.
struct Print;

impl MotionExecutor for Print {
    fn execute(&mut self, a: &RobotAction) -> Result<bool, BoxError> {
        match a {
            RobotAction::TurnLeft(d) => println!("  turn left  {d:.0}°"),
            RobotAction::TurnRight(d) => println!("  turn right {d:.0}°"),
            RobotAction::MoveAhead(m) => println!("  move ahead {m:.2} m"),
            RobotAction::Stop => println!("  stop (target reached)"),
        }
        Ok(false)
    }
}

fn main() {
    match run() {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(1);
        }
    }
}

fn run() -> Result<i32, BoxError> {
    let mut args = std::env::args().skip(1);
    let (mut dir, mut target) = (None, "sofa".to_string());
    let (mut mllm_url, mut mllm_model, mut llm_url, mut llm_model, mut key) = (
        None,
        "default".to_string(),
        None,
        "default".to_string(),
        None,
    );
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .ok_or_else(|| format!("{name} needs a value\n{USAGE}"))
        };
        match a.as_str() {
            "--mllm-url" => mllm_url = Some(value("--mllm-url")?),
            "--mllm-model" => mllm_model = value("--mllm-model")?,
            "--llm-url" => llm_url = Some(value("--llm-url")?),
            "--llm-model" => llm_model = value("--llm-model")?,
            "--api-key-env" => key = Some(value("--api-key-env")?),
            "--target" => target = value("--target")?,
            "-h" | "--help" => {
                println!("{USAGE}");
                return Ok(0);
            }
            s if s.starts_with('-') => {
                eprintln!("unknown option {s}\n{USAGE}");
                return Ok(2);
            }
            s => dir = Some(PathBuf::from(s)),
        }
    }
    let Some(dir) = dir else {
        eprintln!("{USAGE}");
        return Ok(2);
    };
    let Some(mllm_url) = mllm_url else {
        eprintln!(
            "a model endpoint is required: on a robot there is no simulator ground truth, so \
             the views must be parsed by a multimodal model. Start an OpenAI-compatible server \
             (llama.cpp, vLLM, Ollama, ...) and pass --mllm-url http://HOST:PORT/v1\n{USAGE}"
        );
        return Ok(2);
    };
    let client = |url: String, model: String| -> Result<Arc<dyn ChatModel>, BoxError> {
        let mut c = ModelConfig::new(url, model);
        c.api_key_env = key.clone();
        Ok(Arc::new(OpenAiClient::new(c)?))
    };
    let mllm = client(mllm_url, mllm_model)?;
    let decider: Box<dyn Decider> = match llm_url {
        Some(u) => Box::new(LlmDecider {
            model: client(u, llm_model)?,
            prompts: PromptSet::builtin(),
            mode: DecisionMode::Decoupled,
            grid: DotGrid::default(),
            retries: 0,
        }),
        None => Box::new(HeuristicPlanner::default()),
    };
    println!("decider: {}", decider.name());
    let mut agent = RobotAgent::new(
        Box::new(MllmParser::new(mllm)),
        decider,
        RobotConfig {
            target: target.clone(),
            ..Default::default()
        },
    )?;
    let views = Folder(dir.clone()).capture()?;
    let d = agent.step(views)?;
    if let Some(e) = &d.parse_error {
        println!("parse failed (decided without it): {e}");
    }
    println!(
        "decision: direction {} ({:.0}° clockwise), found {}: {}",
        d.direction, d.angle_deg_clockwise, d.found, d.reason
    );
    if let Some(f) = &d.fallback {
        println!("fallback: {f}");
    }
    println!(
        "goal: {:?} at [{:.2} m right, {:.2} m ahead]{}",
        d.goal.kind,
        d.goal.offset[0],
        d.goal.offset[1],
        d.goal
            .pixel
            .map(|p| format!(" (pixel {:.0}, {:.0})", p[0], p[1]))
            .unwrap_or_default()
    );
    println!("{} model calls; the robot would now:", d.calls.len());
    drive(&mut agent, Folder(dir), &target)?;
    Ok(0)
}

/// Follows the controller's commands for the decision: the moves printed, the looks ahead
/// from the folder's forward view, until Stop or the decision is over.
fn drive(agent: &mut RobotAgent, folder: Folder, target: &str) -> Result<(), BoxError> {
    let mut folder = folder;
    for _ in 0..200 {
        match agent.next_command() {
            RobotCommand::Move(a) => {
                let blocked = Print.execute(&a)?;
                agent.moved(&a, blocked);
            }
            RobotCommand::LookAhead => {
                let ahead = folder.capture()?.swap_remove(0);
                let (seen, _) = agent.look(ahead)?;
                println!(
                    "  look ahead: {}",
                    match seen.first() {
                        Some(s) => format!("{target} at {:.0}° (near: {})", s.bearing_deg, s.near),
                        None => format!("no {target}"),
                    }
                );
            }
            RobotCommand::Stop => {
                Print.execute(&RobotAction::Stop)?;
                break;
            }
            RobotCommand::Decide(r) => {
                println!(
                    "  decision over ({:?}: {:.2} m walked, {} bumps): capture the next panorama",
                    r.end, r.walked_m, r.bumps
                );
                break;
            }
        }
    }
    Ok(())
}
