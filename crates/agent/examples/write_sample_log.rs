//! Writes a sample episode log with every message kind the agent logs: a 6-view panorama per
//! step, camera calibration, transforms, poses, the trajectory, prompts, answers, memory and
//! decisions as JSON, text lines and run metadata.
//!
//!     cargo run -p panonav-agent --example write_sample_log -- [OUT.mcap]
//!     python crates/agent/tests/check_mcap.py OUT.mcap

use panonav_agent::mcap_log::{EpisodeLog, LogLevel, PinholeCalibration};
use serde_json::json;
use std::collections::BTreeMap;

const STEPS: u64 = 3;
const VIEWS: u32 = 6;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "sample_episode.mcap".into());
    let mut log = EpisodeLog::create(&path)?;
    log.write_metadata(
        "episode",
        BTreeMap::from([
            ("scene".to_string(), "sample-house".to_string()),
            ("goal".to_string(), "bed".to_string()),
            (
                "mllm".to_string(),
                "openai:qwen2.5-vl@http://127.0.0.1:8000/v1".to_string(),
            ),
        ]),
    )?;
    let cal = PinholeCalibration::from_hfov(160, 120, 60f64.to_radians());
    log.log_camera_calibration("/camera/calibration", 0, "camera_optical", &cal)?;
    // glTF camera (y up, looking along -Z) to the optical frame: 180° about x.
    log.log_frame_transform(
        "/tf",
        0,
        "camera",
        "camera_optical",
        [0.0; 3],
        [1.0, 0.0, 0.0, 0.0],
    )?;

    let decision_schema = json!({
        "type": "object",
        "properties": {
            "step": {"type": "integer"},
            "direction": {"type": "integer", "minimum": 1, "maximum": 6},
            "found": {"type": "boolean"},
            "reason": {"type": "string"}
        },
        "required": ["step", "direction", "found", "reason"]
    });
    let prompt_schema = json!({
        "type": "object",
        "properties": {"purpose": {"type": "string"}, "prompt": {"type": "string"}, "answer": {"type": "string"}},
        "required": ["purpose", "prompt", "answer"]
    });
    let memory_schema = json!({
        "type": "object",
        "properties": {"entries": {"type": "array", "items": {"type": "string"}}},
        "required": ["entries"]
    });

    let mut trajectory = Vec::new();
    let mut memory: Vec<String> = Vec::new();
    for step in 0..STEPS {
        let t = step * 1_000_000_000;
        let position = [step as f64 * 0.5, 0.0, -(step as f64) * 0.25];
        let yaw = step as f64 * 60f64.to_radians();
        let q = [0.0, (yaw / 2.0).sin(), 0.0, (yaw / 2.0).cos()];
        trajectory.push((position, q));
        log.log_frame_transform("/tf", t, "world", "agent", position, q)?;
        log.log_pose_in_frame("/agent/pose", t, "world", position, q)?;
        log.log_poses_in_frame("/agent/trajectory", t, "world", &trajectory)?;
        for view in 1..=VIEWS {
            let img = image::RgbImage::from_fn(cal.width, cal.height, |x, y| {
                image::Rgb([
                    (x * 255 / cal.width) as u8,
                    (y * 255 / cal.height) as u8,
                    (view * 40) as u8,
                ])
            });
            let quality = if view % 2 == 0 { Some(85) } else { None };
            log.log_rgb_image(
                &format!("/panorama/view{view}"),
                t,
                "camera_optical",
                &img,
                quality,
            )?;
            log.log_json(
                "/mllm/local",
                t,
                "panonav.PromptRecord",
                &prompt_schema,
                &json!({"purpose": format!("local:{view}"), "prompt": "Describe direction ...", "answer": "{\"objects\":[\"door\"]}"}),
            )?;
        }
        memory.push(format!("step {step}: a hallway with a door ahead"));
        log.log_json(
            "/memory",
            t,
            "panonav.Memory",
            &memory_schema,
            &json!({"entries": memory}),
        )?;
        log.log_json(
            "/decision",
            t,
            "panonav.Decision",
            &decision_schema,
            &json!({"step": step, "direction": 1 + step % 6, "found": step + 1 == STEPS, "reason": "the door leads on"}),
        )?;
        log.log_text(
            "/log",
            t,
            LogLevel::Info,
            "agent",
            &format!("step {step} done"),
        )?;
    }
    let summary = log.finish()?;
    println!(
        "wrote {} ({} bytes, {} messages)",
        summary.path.display(),
        summary.bytes,
        summary.total_messages
    );
    for (topic, n) in &summary.messages_per_topic {
        println!("{n:6}  {topic}");
    }
    Ok(())
}
