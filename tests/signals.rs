//! Signals as a user (or a batch system) sends them to the `panonav` binary mid-episode:
//! Ctrl-C, SIGTERM and SIGHUP still leave a finished MCAP log (summary, footer, the
//! result metadata) that the official Python reader opens, and the documented exit codes.
#![cfg(unix)]

mod common;

use common::{panonav, wait_until};

use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

fn kill(child: &Child, signal: &str) {
    let ok = Command::new("kill")
        .arg(format!("-{signal}"))
        .arg(child.id().to_string())
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{signal} failed");
}

fn size(p: &Path) -> u64 {
    std::fs::metadata(p).map(|m| m.len()).unwrap_or(0)
}

/// Waits until `ready` holds while `child` runs; panics if it exits first or after `limit`.
/// Waits for the exit; returns the status and how long it took.
fn wait_exit(child: &mut Child, limit: Duration) -> (ExitStatus, Duration) {
    let t0 = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return (status, t0.elapsed());
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            panic!("panonav did not exit within {limit:?} of the signal");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// A log file's contents as the official Python reader (`mcap` on PyPI) sees them: the
/// summary's message count, the messages it iterates, and the metadata records.
fn python_read(path: &Path) -> Option<serde_json::Value> {
    let script = r#"
import json, sys
from mcap.reader import make_reader
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    assert summary is not None, "no summary section"
    assert summary.statistics is not None, "no statistics record"
    topics = {}
    for _schema, channel, _message in reader.iter_messages():
        topics[channel.topic] = topics.get(channel.topic, 0) + 1
    metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    print(json.dumps({
        "summary_messages": summary.statistics.message_count,
        "messages": sum(topics.values()),
        "topics": topics,
        "metadata": metadata,
    }))
"#;
    let have = Command::new("python3")
        .args(["-c", "import mcap.reader"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if !have {
        if std::env::var_os("CI").is_some() {
            panic!("python3 with the mcap package is missing under CI");
        }
        eprintln!("notice: python3 with mcap not found (scripts/install-deps.sh --test); skipping the Python reader");
        return None;
    }
    let out = Command::new("python3")
        .args(["-c", script])
        .arg(path)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the official reader failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    Some(serde_json::from_slice(&out.stdout).unwrap())
}

/// The log is finished (summary, footer) and says the episode was interrupted.
fn assert_finished_interrupted(log: &Path) {
    let bytes = std::fs::read(log).unwrap();
    assert!(
        bytes.starts_with(b"\x89MCAP0\r\n") && bytes.ends_with(b"\x89MCAP0\r\n"),
        "{}: not a finished MCAP file ({} bytes)",
        log.display(),
        bytes.len()
    );
    let read = panonav_agent::mcap_log::read_log(log).unwrap();
    assert!(read.truncated.is_none());
    assert_eq!(read.summary_message_count, Some(read.messages.len() as u64));
    assert_eq!(read.metadata["result"]["interrupted"], "true");
    if let Some(v) = python_read(log) {
        let n = v["messages"].as_u64().unwrap();
        assert!(n > 10, "{v}");
        assert_eq!(v["summary_messages"].as_u64(), Some(n), "{v}");
        assert_eq!(v["metadata"]["result"]["interrupted"], "true", "{v}");
        assert!(v["metadata"]["episode"]["scene"].is_string(), "{v}");
        assert_eq!(v["topics"]["/panonav/result"], 1, "{v}");
        // an episode stopped before its first panorama (a worker that had just begun its next
        // episode) has a finished log without images; any other has its views
        if v["metadata"]["result"]["steps"] != "0" {
            assert!(v["topics"]["/camera/1/image"].as_u64() >= Some(1), "{v}");
        }
    }
}

/// Starts README's first command (the offline default on the bundled house, with a log) with
/// a target the heuristic planner does not find from this start, so that the episode runs its
/// whole default budget (500 steps, 26 decisions, ~5 MB of log, 3-5 s in a debug build;
/// README's sofa episode is over in 0.6 s), and waits until the episode is under way: the log
/// has grown past its first three steps' images.
fn start_run(dir: &Path) -> (Child, PathBuf, PathBuf) {
    let log = dir.join("episode.mcap");
    let stderr = dir.join("stderr.txt");
    let stdout = dir.join("stdout.txt");
    let mut child = panonav()
        .args(["run", "--target", "bed", "--seed", "3", "--log"])
        .arg(&log)
        .stdout(Stdio::from(std::fs::File::create(&stdout).unwrap()))
        .stderr(Stdio::from(std::fs::File::create(&stderr).unwrap()))
        .spawn()
        .unwrap();
    wait_until(
        &mut child,
        Duration::from_secs(300),
        "the first steps' log",
        || size(&log) > 600_000,
    );
    (child, log, stdout)
}

fn text(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_default()
}

#[test]
fn sigterm_and_sighup_mid_episode_finish_the_log() {
    for (signal, code) in [("TERM", 143), ("HUP", 129)] {
        let dir = tempfile::tempdir().unwrap();
        let (mut child, log, stdout) = start_run(dir.path());
        let before = size(&log);
        kill(&child, signal);
        let (status, took) = wait_exit(&mut child, Duration::from_secs(30));
        let err = text(&dir.path().join("stderr.txt"));
        eprintln!(
            "SIG{signal} at {before} bytes of log: exit {status} after {took:?}, log {} bytes",
            size(&log)
        );
        assert_eq!(status.code(), Some(code), "SIG{signal}; stderr: {err}");
        assert!(err.contains(&format!("SIG{signal}: stopping now")), "{err}");
        assert!(
            text(&stdout).contains("interrupted          yes"),
            "the summary is printed: {}",
            text(&stdout)
        );
        assert!(
            took < Duration::from_secs(5),
            "SIG{signal}: exit after {took:?}"
        );
        assert_finished_interrupted(&log);
    }
}

#[test]
fn sigint_stops_at_once_and_a_second_one_changes_nothing_the_log_is_finished() {
    let dir = tempfile::tempdir().unwrap();
    let (mut child, log, stdout) = start_run(dir.path());
    kill(&child, "INT");
    std::thread::sleep(Duration::from_millis(30));
    kill(&child, "INT");
    let (status, took) = wait_exit(&mut child, Duration::from_secs(30));
    let err = text(&dir.path().join("stderr.txt"));
    eprintln!("two SIGINTs: exit {status} after {took:?}");
    assert_eq!(status.code(), Some(130), "stderr: {err}");
    assert!(err.contains("Ctrl-C: stopping now"), "{err}");
    assert!(text(&stdout).contains("interrupted          yes"));
    assert_finished_interrupted(&log);
}

#[test]
fn a_third_signal_exits_even_while_work_that_does_not_poll_runs() {
    // an eval worker building a 10 km navigable grid (seconds, no stop check inside): the
    // first two signals ask for the stop, the third exits at once
    let repro = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/repro/hostile-scenes/one-vertex-10km-away.glb");
    assert!(
        repro.is_file(),
        "{} is missing (the project's shared/ folder)",
        repro.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("big.glb");
    std::fs::copy(&repro, &scene).unwrap();
    let set = dir.path().join("set.json");
    std::fs::write(
        &set,
        serde_json::json!({"format": "panonav-episodes", "version": 1, "episodes": [{
            "episode_id": "big", "scene": scene, "start_position": [3.0, 0.0, 3.0],
            "start_rotation": [0.0, 0.0, 0.0, 1.0], "object_category": "tv"}]})
        .to_string(),
    )
    .unwrap();
    let out = dir.path().join("res");
    let stderr = dir.path().join("stderr.txt");
    let mut child = panonav()
        .args(["eval"])
        .arg(&set)
        .args(["--out"])
        .arg(&out)
        .args(["--max-extent", "10100", "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::from(std::fs::File::create(&stderr).unwrap()))
        .spawn()
        .unwrap();
    let limit = Duration::from_secs(60);
    wait_until(&mut child, limit, "the results lock", || {
        out.join(".lock").exists()
    });
    std::thread::sleep(Duration::from_millis(300));
    kill(&child, "INT");
    wait_until(&mut child, limit, "the first signal's message", || {
        text(&stderr).contains("stopping now")
    });
    kill(&child, "INT");
    wait_until(&mut child, limit, "the second signal's message", || {
        text(&stderr).contains("Ctrl-C again")
    });
    kill(&child, "INT");
    let (status, took) = wait_exit(&mut child, Duration::from_secs(30));
    let err = text(&stderr);
    eprintln!("third SIGINT during a grid build: exit {status} after {took:?}");
    assert_eq!(status.code(), Some(130), "stderr: {err}");
    assert!(err.contains("exiting at once"), "{err}");
    assert!(took < Duration::from_secs(1), "{took:?}");
}

#[test]
fn sigterm_during_eval_finishes_every_workers_log() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let out = panonav()
        .args([
            "episodes",
            "gen",
            "--seed",
            "3",
            "--houses",
            "2",
            "--episodes-per-house",
            "2",
            "-o",
        ])
        .arg(&set)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let results = dir.path().join("results");
    let stderr = dir.path().join("stderr.txt");
    let mut child = panonav()
        .arg("eval")
        .arg(set.join("episodes.json"))
        .args(["--workers", "2", "--logs", "--out"])
        .arg(&results)
        .stdout(Stdio::null())
        .stderr(Stdio::from(std::fs::File::create(&stderr).unwrap()))
        .spawn()
        .unwrap();
    let logs = results.join("logs").join("default");
    let mcaps = || -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(&logs)
            .map(|d| d.filter_map(|e| e.ok()).map(|e| e.path()).collect())
            .unwrap_or_default();
        v.retain(|p| p.extension().is_some_and(|x| x == "mcap"));
        v.sort();
        v
    };
    // both workers are in an episode, each with a log under way (grown, not finished yet)
    let open = |p: &PathBuf| {
        size(p) > 200_000
            && !std::fs::read(p)
                .unwrap_or_default()
                .ends_with(b"\x89MCAP0\r\n")
    };
    wait_until(
        &mut child,
        Duration::from_secs(300),
        "two logs under way",
        || mcaps().iter().filter(|p| open(p)).count() >= 2,
    );
    kill(&child, "TERM");
    let (status, took) = wait_exit(&mut child, Duration::from_secs(30));
    let err = text(&stderr);
    eprintln!(
        "eval SIGTERM: exit {status} after {took:?}, {} logs",
        mcaps().len()
    );
    assert_eq!(status.code(), Some(143), "stderr: {err}");
    let mut interrupted = 0;
    for p in mcaps() {
        let read = panonav_agent::mcap_log::read_log(&p).unwrap();
        assert!(read.truncated.is_none(), "{}: not finished", p.display());
        assert_eq!(read.summary_message_count, Some(read.messages.len() as u64));
        if read.metadata["result"]["interrupted"] == "true" {
            assert_finished_interrupted(&p);
            interrupted += 1;
        }
    }
    // both workers were in an episode when the signal was sent; one of them may have ended its
    // episode in the same instant (then it has its record): every log is finished either way
    assert!(
        interrupted >= 1,
        "the workers' open logs were finished as interrupted"
    );
    // the interrupted episodes have no record: a resumed run runs them again
    let records = std::fs::read_to_string(results.join("results.jsonl")).unwrap_or_default();
    assert_eq!(records.lines().count() + interrupted, mcaps().len());
}

#[test]
fn after_kill_9_the_log_reads_and_plots_up_to_its_last_chunk() {
    use std::os::unix::process::ExitStatusExt;
    let dir = tempfile::tempdir().unwrap();
    let (mut child, log, _stdout) = start_run(dir.path());
    std::thread::sleep(Duration::from_millis(500));
    kill(&child, "KILL");
    let (status, _) = wait_exit(&mut child, Duration::from_secs(30));
    assert_eq!(status.signal(), Some(9));
    let err = text(&dir.path().join("stderr.txt"));
    // a decision is logged before its progress line is printed
    let printed = err.lines().filter(|l| l.starts_with("step ")).count();
    let read = panonav_agent::mcap_log::read_log(&log).unwrap();
    let why = read
        .truncated
        .clone()
        .expect("a killed writer leaves no footer");
    let logged = read.counts().get("/panonav/decision").copied().unwrap_or(0) as usize;
    let last_s = read.messages.iter().map(|m| m.log_time).max().unwrap_or(0) as f64 / 1e9;
    eprintln!(
        "kill -9 at {} bytes: {} messages read, last at {last_s:.2} s, {logged} of {printed} printed decisions in the log",
        size(&log),
        read.messages.len()
    );
    assert!(logged >= 3, "{why}");
    // offline steps take no model wait: chunks close every second of writing (FLUSH_INTERVAL),
    // so the decisions printed but lost are at most a second's worth, and the step in progress
    let per_decision_s = last_s / logged as f64;
    let lost_s = (printed - logged) as f64 * per_decision_s;
    eprintln!(
        "lost {} decisions ≈ {lost_s:.2} s of the episode",
        printed - logged
    );
    assert!(
        lost_s <= 1.0 + 2.0 * per_decision_s,
        "{printed} decisions printed, {logged} logged ({per_decision_s:.3} s each)"
    );
    // panonav plot reads it too, and says so
    let png = dir.path().join("plot.png");
    let out = panonav()
        .arg("plot")
        .arg(&log)
        .arg("-o")
        .arg(&png)
        .output()
        .unwrap();
    let perr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{perr}");
    assert!(perr.contains("warning: the log was truncated"), "{perr}");
    assert!(image::open(&png).is_ok());
}

/// Ctrl-C or SIGTERM while a model call hangs: the call is cancelled, the log finished.
fn signal_while_the_model_hangs_exits_within_a_second(signal: &str, code: i32) {
    use panonav_agent::testing::{ScriptedReply, ScriptedServer};
    // a model server that holds every request for a minute (a real one took 117 s)
    let server =
        ScriptedServer::start(|_| ScriptedReply::chat("{}").with_delay(Duration::from_secs(60)));
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("hang.mcap");
    let stderr = dir.path().join("stderr.txt");
    let mut child = panonav()
        .args([
            "run",
            "--target",
            "sofa",
            "--seed",
            "2",
            "--mllm-url",
            &server.url(),
            "--log",
        ])
        .arg(&log)
        .stdout(Stdio::null())
        .stderr(Stdio::from(std::fs::File::create(&stderr).unwrap()))
        .spawn()
        .unwrap();
    wait_until(
        &mut child,
        Duration::from_secs(300),
        "a model request",
        || server.request_count() > 0,
    );
    std::thread::sleep(Duration::from_millis(300));
    kill(&child, signal);
    let (status, took) = wait_exit(&mut child, Duration::from_secs(30));
    eprintln!("SIG{signal} during a hanging model call: exit {status} after {took:?}");
    assert_eq!(status.code(), Some(code), "{}", text(&stderr));
    assert!(
        took < Duration::from_secs(1),
        "exit {took:?} after SIG{signal}"
    );
    let read = panonav_agent::mcap_log::read_log(&log).unwrap();
    assert!(read.truncated.is_none());
    assert_eq!(read.metadata["result"]["interrupted"], "true");
    assert!(python_read(&log).is_none_or(|v| v["metadata"]["result"]["interrupted"] == "true"));
}

#[test]
fn ctrl_c_while_the_model_hangs_exits_within_a_second() {
    signal_while_the_model_hangs_exits_within_a_second("INT", 130);
}

#[test]
fn sigterm_while_the_model_hangs_exits_within_a_second() {
    signal_while_the_model_hangs_exits_within_a_second("TERM", 143);
}
