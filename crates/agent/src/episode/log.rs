//! What an episode writes to its log: poses and the camera frames, the views and dot images,
//! parses, model calls, memory, decisions, fallbacks, the goal of each decision and what its
//! motion did, and the map of the path so far. The topics and their schemas are named in
//! `topics.rs`.

use super::config::{EpisodeConfig, EpisodeReport};
use super::decide::{DecisionFeedback, DecisionOutcome};
use super::topics::{self, camera_calibration, camera_dots, camera_image};
use crate::controller::{GoalPlan, MoveReport};
use crate::image_encoding::{encode_image, EncodeError};
use crate::mcap_log::{EpisodeLog, LogError, PinholeCalibration};
use panonav_memory::MemoryQueue;
use panonav_panorama::answer::GlobalSummary;
use panonav_panorama::parser::{CallRecord, ParsedPanorama};
use panonav_sim::render::ViewLayout;
use panonav_sim::{AgentState, Simulator};
use serde_json::json;

pub(super) fn finite(x: f32) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        serde_json::Value::Null
    }
}

pub(super) fn pos3(s: &AgentState) -> [f32; 3] {
    [s.position.x, s.position.y, s.position.z]
}

pub(super) fn quat(s: &AgentState) -> [f64; 4] {
    let q = s.world_from_agent().rotation;
    [q.i as f64, q.j as f64, q.k as f64, q.w as f64]
}

pub(super) fn log_pose(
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
    l.log_frame_transform(topics::TF, t, "world", "base_link", p, quat(s))?;
    let cam = s.world_from_camera(camera_height, 0.0);
    let q = cam.rotation;
    l.log_frame_transform(
        topics::TF,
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
    l.log_pose_in_frame(topics::AGENT_POSE, t, "world", p, quat(s))?;
    Ok(())
}

/// Once per episode: each view's pinhole calibration and the transform from the agent's frame
/// to that view's optical frame (`camera_<d>`: +x right, +y down, +z forward), so that viewers
/// can place the logged images.
pub(super) fn log_cameras(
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
        l.log_camera_calibration(&camera_calibration(d), 0, &frame, &cal)?;
        // clockwise is a negative yaw; the glTF camera (y up, -z forward) to the optical frame
        // is half a turn about x
        let q = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -(angle as f64).to_radians())
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI);
        l.log_frame_transform(
            topics::TF,
            0,
            "base_link",
            &frame,
            [0.0, e.camera_height as f64, 0.0],
            [q.i, q.j, q.k, q.w],
        )?;
    }
    Ok(())
}

pub(super) fn log_fallback(
    l: &mut EpisodeLog,
    t: u64,
    event: &serde_json::Value,
) -> Result<(), crate::AgentError> {
    topics::FALLBACK.log(l, t, event)?;
    Ok(())
}

pub(super) fn log_calls(
    l: &mut EpisodeLog,
    t: u64,
    calls: &[CallRecord],
) -> Result<(), crate::AgentError> {
    for c in calls {
        topics::MODEL_CALL.log(l, t, c)?;
    }
    Ok(())
}

/// At each decision: the path so far (`/agent/path`, for the 3D panel) and the top-down map
/// with it (`/map/topdown`, the figure of `panonav plot`), so that a viewer watching live or
/// replaying the log sees where the agent has been.
/// A walked path as poses for `PosesInFrame` (positions; identity orientations).
pub(super) fn path_poses(trajectory: &[[f32; 3]]) -> Vec<([f64; 3], [f64; 4])> {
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

pub(super) fn log_progress(
    l: &mut EpisodeLog,
    t: u64,
    sim: &Simulator,
    config: &EpisodeConfig,
    trajectory: &[[f32; 3]],
    decision_points: &[[f32; 3]],
) -> Result<(), crate::AgentError> {
    l.log_poses_in_frame(topics::AGENT_PATH, t, "world", &path_poses(trajectory))?;
    let map = crate::plot::progress_map(sim, &config.target, trajectory, decision_points);
    l.log_rgb_image(topics::MAP_TOPDOWN, t, "map", &map, None)?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
pub(super) fn log_step(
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
                    Ok::<_, EncodeError>((v.direction, rgb, dots))
                })
            })
            .collect();
        jobs.into_iter()
            .map(|j| j.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect::<Result<Vec<_>, _>>()
    })
    .map_err(|source| LogError::Image {
        topic: "/camera".into(),
        source,
    })?;
    for (d, (mime, rgb), (_, dots)) in encoded {
        let frame = format!("camera_{d}");
        let fmt = mime.trim_start_matches("image/");
        l.log_compressed_image(&camera_image(d), t, &frame, fmt, &rgb)?;
        l.log_compressed_image(&camera_dots(d), t, &frame, fmt, &dots)?;
    }
    if let Some(p) = parsed {
        topics::PARSE.log(
            l,
            t,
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
        topics::MODEL_CALL.log(l, t, c)?;
    }
    let entries: Vec<&GlobalSummary> = memory.iter().collect();
    topics::MEMORY.log(
        l,
        t,
        &json!({
        "step": sim.steps(), "capacity": memory.capacity(), "full": memory.is_full(),
        "used_in_decision": outcome.used_memory, "entries": entries}),
    )?;
    let s = sim.state();
    topics::DECISION.log(l, t, &json!({
        "step": sim.steps(), "direction": outcome.decision.direction, "found": outcome.decision.found,
        "reason": outcome.decision.reason, "fallback": outcome.fallback,
        "position": pos3(s), "yaw_rad": s.yaw,
        "geodesic_to_goal_m": finite(sim.geodesic_to_goal(&s.position))}),
    )?;
    Ok(())
}

/// The goal the controller took from a decision (`/panonav/goal`).
pub(super) fn log_goal(
    l: &mut EpisodeLog,
    t: u64,
    step: usize,
    plan: &GoalPlan,
) -> Result<(), crate::AgentError> {
    topics::GOAL.log(l, t, &json!({"step": step, "plan": plan}))?;
    Ok(())
}

/// What a decision's motion did (`/panonav/motion`).
pub(super) fn log_motion(
    l: &mut EpisodeLog,
    t: u64,
    step: usize,
    report: &MoveReport,
) -> Result<(), crate::AgentError> {
    topics::MOTION.log(
        l,
        t,
        &json!({"step": step, "report": report, "stuck": report.stuck()}),
    )?;
    Ok(())
}

/// The controller's feedback given to a decision (`/panonav/feedback`).
pub(super) fn log_feedback(
    l: &mut EpisodeLog,
    t: u64,
    step: usize,
    f: &DecisionFeedback,
) -> Result<(), crate::AgentError> {
    topics::FEEDBACK.log(
        l,
        t,
        &json!({"step": step, "text": f.text, "avoid": f.avoid}),
    )?;
    Ok(())
}

/// The end of an episode: the trajectory, the result record and the `result` metadata.
pub(super) fn log_result(
    l: &mut EpisodeLog,
    t: u64,
    report: &EpisodeReport,
) -> Result<(), crate::AgentError> {
    l.log_poses_in_frame(
        topics::AGENT_TRAJECTORY,
        t,
        "world",
        &path_poses(&report.trajectory),
    )?;
    topics::RESULT.log(l, t, report)?;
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
    Ok(())
}
