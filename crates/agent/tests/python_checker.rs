//! The official Python MCAP reader (`tests/check_mcap.py`) accepts the episode logs: a finished
//! one and one dropped without `finish`; and the Foxglove schemas in them match Foxglove's own
//! (`tests/check_foxglove_schemas.py`, against PyPI's `foxglove-schemas-protobuf`). Needs `pip
//! install mcap mcap-protobuf-support foxglove-schemas-protobuf`; without them the tests print a
//! notice and pass, except under CI (env CI set), where they fail.

mod common;

use panonav_agent::mcap_log::{EpisodeLog, LogLevel, PinholeCalibration};
use serde_json::json;
use std::path::Path;
use std::process::Command;

fn python_with_mcap() -> Option<&'static str> {
    python_with("import mcap, mcap_protobuf, jsonschema")
}

/// `python3` where `imports` succeed; `None` (a notice) without them, a failure under CI.
fn python_with(imports: &str) -> Option<&'static str> {
    let ok = Command::new("python3")
        .args(["-c", imports])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if ok {
        return Some("python3");
    }
    if std::env::var_os("CI").is_some() {
        panic!(
            "python3 with the test packages is missing under CI (`{imports}` failed): \
             scripts/install-deps.sh --test must install mcap, mcap-protobuf-support, \
             jsonschema and foxglove-schemas-protobuf"
        );
    }
    eprintln!("notice: `{imports}` fails in python3; skipping");
    None
}

fn write(log: &mut EpisodeLog) {
    let img = image::RgbImage::from_fn(32, 24, |x, y| image::Rgb([x as u8 * 8, y as u8 * 10, 50]));
    for step in 0..4u64 {
        let t = 1_000_000_000 + step * 500_000_000;
        log.log_rgb_image("/panorama/view1", t, "camera_optical", &img, None)
            .unwrap();
        log.log_rgb_image("/panorama/view2", t, "camera_optical", &img, Some(75))
            .unwrap();
        log.log_frame_transform(
            "/tf",
            t,
            "world",
            "agent",
            [step as f64, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        )
        .unwrap();
        log.log_pose_in_frame(
            "/agent/pose",
            t,
            "world",
            [step as f64, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        )
        .unwrap();
        log.log_poses_in_frame(
            "/agent/trajectory",
            t,
            "world",
            &[([0.0; 3], [0.0, 0.0, 0.0, 1.0])],
        )
        .unwrap();
        log.log_text("/log", t, LogLevel::Info, "agent", "step")
            .unwrap();
        log.log_json(
            "/decision",
            t,
            "panonav.Decision",
            &json!({"type": "object", "properties": {"direction": {"type": "integer"}}}),
            &json!({"direction": 1 + step}),
        )
        .unwrap();
    }
    log.log_camera_calibration(
        "/camera/calibration",
        0,
        "camera_optical",
        &PinholeCalibration::from_hfov(32, 24, 1.0),
    )
    .unwrap();
}

/// Runs the checker script `script` (in `tests/`) on `file` with `args`: whether it passed,
/// and its stdout and stderr.
fn run_checker(python: &str, script: &str, file: &Path, args: &[&str]) -> (bool, String) {
    let out = Command::new(python)
        .arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("tests")
                .join(script),
        )
        .arg(file)
        .args(args)
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

fn check(python: &str, file: &Path) {
    let (ok, text) = run_checker(
        python,
        "check_mcap.py",
        file,
        &[
            "--expect",
            "/tf=4",
            "--expect",
            "/decision=4",
            "--expect",
            "/camera/calibration=1",
        ],
    );
    assert!(ok, "check_mcap.py failed on {}:\n{text}", file.display());
    assert!(
        text.contains("OK: 29 messages in 8 topics decoded"),
        "{text}"
    );
}

#[test]
fn official_python_reader_decodes_every_message() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let finished = dir.path().join("finished.mcap");
    let mut log = EpisodeLog::create(&finished).unwrap();
    write(&mut log);
    log.finish().unwrap();
    check(python, &finished);

    let dropped = dir.path().join("dropped.mcap");
    {
        let mut log = EpisodeLog::create(&dropped).unwrap();
        write(&mut log);
    }
    check(python, &dropped);
}

#[test]
fn every_json_message_of_an_episode_log_matches_the_schema_it_declares() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    // the offline episode of the live tests (house seed 1, six decisions), logged to a file
    let _serial = common::live::serial();
    let mut w = common::live::world();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    common::live::episode(&mut w, Some(&mut log));
    log.finish().unwrap();
    let (ok, text) = run_checker(python, "check_mcap.py", &path, &[]);
    assert!(ok, "check_mcap.py failed on the episode's log:\n{text}");
    // the JSON topics of an episode were there to validate
    for topic in [
        "/panonav/decision",
        "/panonav/parse",
        "/panonav/memory",
        "/panonav/goal",
    ] {
        assert!(
            text.lines()
                .any(|l| l.contains(&format!(" {topic}  [")) && l.contains("jsonschema/json")),
            "{topic} not in the log: {text}"
        );
    }
}

#[test]
fn the_checker_rejects_a_json_message_its_schema_does_not_allow() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    let schema = json!({"type": "object", "required": ["direction"],
                        "properties": {"direction": {"type": "integer"}}});
    log.log_json(
        "/decision",
        1,
        "panonav.Decision",
        &schema,
        &json!({"direction": 3}),
    )
    .unwrap();
    log.log_json(
        "/decision",
        2,
        "panonav.Decision",
        &schema,
        &json!({"direction": "left"}),
    )
    .unwrap();
    log.finish().unwrap();
    let (ok, text) = run_checker(python, "check_mcap.py", &path, &[]);
    assert!(
        !ok,
        "a message against its schema must fail the check: {text}"
    );
    assert!(
        text.contains("/decision #2") && text.contains("is not of type 'integer'"),
        "{text}"
    );
    assert!(!text.contains("/decision #1"), "{text}");
}

#[test]
fn the_checker_rejects_a_cut_file() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let full = dir.path().join("full.mcap");
    let mut log = EpisodeLog::create(&full).unwrap();
    write(&mut log);
    log.finish().unwrap();
    let bytes = std::fs::read(&full).unwrap();
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (ok, _) = run_checker(python, "check_mcap.py", &cut, &[]);
    assert!(!ok, "a half file must fail the check");
}

#[test]
fn the_foxglove_descriptors_match_upstream() {
    let Some(python) = python_with("import mcap, foxglove_schemas_protobuf") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("schemas.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    write(&mut log);
    log.finish().unwrap();
    let (ok, text) = run_checker(python, "check_foxglove_schemas.py", &path, &[]);
    assert!(ok, "{text}");
    // every Foxglove type the log's descriptors describe (those it writes and the ones they
    // nest); google.protobuf.Timestamp is not Foxglove's to compare
    let foxglove = panonav_agent::mcap_log::descriptors::SCHEMAS
        .iter()
        .filter(|t| t.starts_with("foxglove."));
    assert_eq!(foxglove.clone().count(), 9, "the nine Foxglove types");
    for t in foxglove {
        assert!(text.contains(t), "{t} was not compared: {text}");
    }
}
