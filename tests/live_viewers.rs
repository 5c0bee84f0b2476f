//! `panonav run --live` as viewers the project did not write see it: Foxglove's own npm client
//! (`@foxglove/ws-protocol` over `ws`, installed by `scripts/install-deps.sh --test`) receives
//! every image the episode logs and a normal Close; a handshake that never completes and a
//! viewer that never reads do not keep the process from exiting.

mod common;

use common::{live_address, panonav, stderr_lines};
use std::io::Write;
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::Stdio;
use std::time::{Duration, Instant};

/// Where the npm packages are: `PANONAV_NODE_MODULES`, else `target/node-viewer/node_modules`.
fn node_modules() -> PathBuf {
    let dir = std::env::var_os("PANONAV_NODE_MODULES")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/node-viewer/node_modules")
        });
    assert!(
        dir.join("@foxglove/ws-protocol/package.json").is_file()
            && dir.join("ws/package.json").is_file(),
        "the npm viewer is not installed in {}: run `bash scripts/install-deps.sh --test` (it \
         installs @foxglove/ws-protocol and ws there), or set PANONAV_NODE_MODULES",
        dir.display()
    );
    dir
}

/// One `run --live` episode watched by the npm viewer offering `protocols`: the viewer's
/// report, the episode log's message count per topic and schema, and the live summary line.
fn npm_viewer_episode(
    protocols: &str,
) -> (
    serde_json::Value,
    std::collections::BTreeMap<String, (String, u64)>,
    String,
) {
    let modules = node_modules();
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("episode.mcap");
    let mut child = panonav()
        .args(["run", "--target", "sofa", "--seed", "2", "--quiet"])
        .arg("--log")
        .arg(&log)
        .args(["--live", "127.0.0.1:0", "--live-wait", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = stderr_lines(&mut child);
    let addr = live_address(&mut child, &lines);
    let viewer = std::process::Command::new("node")
        .arg(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/foxglove_ws_client.js"))
        .arg(addr.to_string())
        .arg("120")
        .arg(protocols)
        .env("NODE_PATH", &modules)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("node (scripts/install-deps.sh --test installs it)");
    assert_eq!(child.wait().unwrap().code(), Some(0));
    let out = viewer.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&out.stdout).expect("the viewer's JSON line");
    let read = panonav_agent::mcap_log::read_log(&log).unwrap();
    let counts = read.counts();
    let logged = read
        .messages
        .iter()
        .map(|m| (m.topic.clone(), (m.schema_name.clone(), counts[&m.topic])))
        .collect();
    std::thread::sleep(Duration::from_millis(100));
    let l = lines.lock().unwrap();
    let summary = l
        .iter()
        .find(|s| s.starts_with("live     ") && s.contains("published"))
        .unwrap_or_else(|| panic!("no live summary: {l:?}"))
        .clone();
    (report, logged, summary)
}

#[test]
fn foxglove_npm_client_receives_every_image_of_the_episode_and_a_normal_close() {
    for protocols in [
        "foxglove.websocket.v1",
        "foxglove.sdk.v1,foxglove.websocket.v1",
    ] {
        let (report, logged, summary) = npm_viewer_episode(protocols);
        assert_eq!(report["errors"], serde_json::json!([]), "{report}");
        assert_eq!(report["server"], "panonav");
        // the server picks the newer name when it is offered
        let want = if protocols.contains("sdk") {
            "foxglove.sdk.v1"
        } else {
            "foxglove.websocket.v1"
        };
        assert_eq!(report["subprotocol"], want, "{report}");
        assert_eq!(report["close"]["code"], 1000, "{report}");
        let images: Vec<(&String, u64)> = logged
            .iter()
            .filter(|(_, (schema, _))| schema == "foxglove.CompressedImage")
            .map(|(t, (_, n))| (t, *n))
            .collect();
        assert!(images.len() >= 12, "{images:?}");
        for (topic, n) in images {
            assert_eq!(
                report["received"][topic].as_u64(),
                Some(n),
                "{topic}: the viewer got {} of the {n} images the log holds ({report})",
                report["received"][topic]
            );
        }
        assert!(summary.contains("0 superseded and 0 dropped"), "{summary}");
    }
}

#[test]
fn a_stuck_handshake_and_a_viewer_that_never_reads_do_not_hold_the_exit() {
    use panonav_agent::testing::LiveClient;
    // the same episode without --live, for its time
    let t0 = Instant::now();
    let alone = panonav()
        .args([
            "run", "--target", "sofa", "--seed", "2", "--quiet", "--json",
        ])
        .output()
        .unwrap();
    let alone_wall = t0.elapsed();
    assert!(alone.status.success());
    let mut child = panonav()
        .args([
            "run", "--target", "sofa", "--seed", "2", "--quiet", "--json",
        ])
        .args(["--live", "127.0.0.1:0", "--live-wait", "60"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let lines = stderr_lines(&mut child);
    let addr = live_address(&mut child, &lines);
    // a handshake that sends a byte every 2 s, and a viewer that subscribes and stops reading
    let mut slow = TcpStream::connect(addr).unwrap();
    slow.write_all(b"G").unwrap();
    let drip = std::thread::spawn(move || {
        for b in b"ET / HTTP/1.1\r\n".iter() {
            std::thread::sleep(Duration::from_secs(2));
            if slow.write_all(&[*b]).is_err() {
                break;
            }
        }
    });
    let t0 = Instant::now();
    let mut stalled = LiveClient::connect(addr, "foxglove.websocket.v1").unwrap();
    while stalled.channels.is_empty() && t0.elapsed() < Duration::from_secs(30) {
        stalled
            .next_message(Duration::from_millis(50), false)
            .unwrap();
    }
    stalled.subscribe_all().unwrap();
    let out = child.wait_with_output().unwrap();
    let wall = t0.elapsed();
    assert!(out.status.success());
    // the same result as without the live view
    let strip = |b: &[u8]| {
        let mut v: serde_json::Value = serde_json::from_slice(b).unwrap();
        for k in ["wall_seconds", "model_seconds", "renderer"] {
            v.as_object_mut().unwrap().remove(k);
        }
        v
    };
    assert_eq!(strip(&out.stdout), strip(&alone.stdout));
    // the episode, then at most the live view's shutdown bound (2 s) and the stalled
    // handshake's deadline (3 s), not the minute the drip would take
    assert!(
        wall < alone_wall + Duration::from_secs(6),
        "exited {wall:?} after the viewers connected (alone: {alone_wall:?})"
    );
    drop(drip);
}
