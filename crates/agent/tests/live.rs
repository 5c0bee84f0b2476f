//! The live view as a viewer sees it: a Foxglove WebSocket client connected while an episode
//! runs receives the views, dot images, transforms, poses, parses, decisions and memory; a
//! viewer that connects late gets the latched calibrations and transforms; a viewer that never
//! reads does not slow the episode (measured).

mod common;

use common::live::{episode, serial, server, world};
use panonav_agent::live::{LiveOptions, LiveServer};
use panonav_agent::mcap_log::foxglove::{CameraCalibration, CompressedImage, FrameTransform};
use panonav_agent::mcap_log::EpisodeLog;
use panonav_agent::testing::{LiveClient, Received};
use panonav_sim::Embodiment;
use std::collections::BTreeSet;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[test]
fn a_viewer_receives_views_dots_poses_decisions_and_memory_while_the_episode_runs() {
    let _serial = serial();
    let mut w = world();
    let server = server();
    // Lichtblick's and the npm ws-protocol client's subprotocol
    let mut client = LiveClient::connect(server.addr(), "foxglove.websocket.v1").unwrap();
    assert_eq!(client.subprotocol, "foxglove.websocket.v1");
    assert!(server.wait_for_client(Duration::from_secs(5)));
    let done = AtomicBool::new(false);
    let tap = server.tap();
    let mut during: Vec<Received> = Vec::new();
    let report = std::thread::scope(|s| {
        let h = s.spawn(|| {
            let mut log = EpisodeLog::live_only(tap);
            let (r, _) = episode(&mut w, Some(&mut log));
            log.finish().unwrap();
            done.store(true, Ordering::SeqCst);
            r
        });
        while !done.load(Ordering::SeqCst) {
            if let Some(m) = client
                .next_message(Duration::from_millis(50), true)
                .unwrap()
            {
                // only what came while the episode was still running counts
                if !done.load(Ordering::SeqCst) {
                    during.push(m);
                }
            }
        }
        h.join().unwrap()
    });
    assert_eq!(
        client.server_info.as_ref().unwrap()["name"],
        "panonav",
        "serverInfo first"
    );
    let topics: BTreeSet<&str> = during.iter().map(|m| m.topic.as_str()).collect();
    for t in [
        "/camera/1/image",
        "/camera/6/dots",
        "/tf",
        "/agent/pose",
        "/panonav/parse",
        "/panonav/decision",
        "/panonav/memory",
        "/panonav/action",
        "/map/topdown",
        "/agent/path",
    ] {
        assert!(
            topics.contains(t),
            "{t} not received during the episode: {topics:?}"
        );
    }
    // a real image, in Foxglove's CompressedImage, in the view's frame
    let img = during
        .iter()
        .find(|m| m.topic == "/camera/1/image")
        .unwrap();
    assert_eq!(img.schema_name, "foxglove.CompressedImage");
    let img: CompressedImage = img.decode().unwrap();
    assert_eq!(img.frame_id, "camera_1");
    assert!(
        img.format == "png" || img.format == "jpeg",
        "{}",
        img.format
    );
    let decoded = image::load_from_memory(&img.data).unwrap();
    let e = Embodiment::default();
    assert_eq!(
        (decoded.width(), decoded.height()),
        (e.image_width, e.image_height)
    );
    // decisions as the log has them: direction 1..6, position
    let decisions: Vec<serde_json::Value> = during
        .iter()
        .filter(|m| m.topic == "/panonav/decision")
        .map(|m| m.json().unwrap())
        .collect();
    assert!(!decisions.is_empty());
    let d = decisions[0]["direction"].as_u64().unwrap();
    assert!((1..=6).contains(&d), "{d}");
    assert_eq!(decisions[0]["position"].as_array().unwrap().len(), 3);
    // the image channel's schema is the Protobuf descriptor set, base64, as the protocol wants
    let ch = client
        .channels
        .values()
        .find(|c| c.topic == "/camera/1/image")
        .unwrap();
    assert_eq!(
        (ch.encoding.as_str(), ch.schema_encoding.as_str()),
        ("protobuf", "protobuf")
    );
    use base64::Engine as _;
    let fds = base64::engine::general_purpose::STANDARD
        .decode(&ch.schema)
        .expect("base64 schema");
    assert!(fds.windows(15).any(|w| w == b"CompressedImage"));
    assert!(report.decisions >= 2);
    let stats = server.shutdown();
    assert_eq!(stats.clients, 1);
    assert!(stats.sent > 0 && stats.published >= stats.sent, "{stats:?}");
}

#[test]
fn a_late_viewer_gets_the_calibrations_static_transforms_and_last_views() {
    let _serial = serial();
    let mut w = world();
    let server = server();
    let mut log = EpisodeLog::live_only(server.tap());
    let (report, _) = episode(&mut w, Some(&mut log));
    log.finish().unwrap();
    // the episode is over; a viewer connects now and subscribes to everything
    let mut client = LiveClient::connect(server.addr(), "foxglove.sdk.v1").unwrap();
    let mut got: Vec<Received> = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(3) {
        if let Some(m) = client
            .next_message(Duration::from_millis(200), true)
            .unwrap()
        {
            got.push(m);
        }
    }
    let cal = got
        .iter()
        .find(|m| m.topic == "/camera/3/calibration")
        .expect("the calibration, latched");
    let cal: CameraCalibration = cal.decode().unwrap();
    assert_eq!(cal.frame_id, "camera_3");
    let frames: BTreeSet<String> = got
        .iter()
        .filter(|m| m.topic == "/tf")
        .map(|m| m.decode::<FrameTransform>().unwrap().child_frame_id)
        .collect();
    for f in ["base_link", "camera", "camera_1", "camera_6"] {
        assert!(frames.contains(f), "/tf to {f}: {frames:?}");
    }
    // the last decision, not the first
    let last: Vec<serde_json::Value> = got
        .iter()
        .filter(|m| m.topic == "/panonav/decision")
        .map(|m| m.json().unwrap())
        .collect();
    assert_eq!(last.len(), 1, "one latched decision");
    assert_eq!(
        last[0]["position"][0].as_f64().unwrap() as f32,
        report.decision_points.last().unwrap()[0]
    );
    assert!(got.iter().any(|m| m.topic == "/camera/1/image"));
    // the shipped layout shows only topics an episode publishes, and every view and dot image
    let advertised: BTreeSet<String> = client.channels.values().map(|c| c.topic.clone()).collect();
    // the topics are named in one place: everything an episode publishes is there
    let named_once = panonav_agent::episode::topics::all(&[1, 2, 3, 4, 5, 6]);
    for t in &advertised {
        assert!(named_once.contains(t), "{t} is not in episode::topics");
    }
    let layout: serde_json::Value =
        serde_json::from_str(panonav_agent::live::LAYOUT_JSON).expect("the layout is JSON");
    let mut named = BTreeSet::new();
    fn walk(v: &serde_json::Value, out: &mut BTreeSet<String>) {
        match v {
            serde_json::Value::String(s) if s.starts_with('/') => {
                // a message path: the topic, then .field
                out.insert(s.split('.').next().unwrap().to_string());
            }
            serde_json::Value::Array(a) => a.iter().for_each(|x| walk(x, out)),
            serde_json::Value::Object(o) => o.values().for_each(|x| walk(x, out)),
            _ => {}
        }
    }
    walk(&layout["configById"], &mut named);
    for t in &named {
        assert!(
            advertised.contains(t),
            "the layout names {t}, which no episode publishes"
        );
    }
    for d in 1..=6 {
        for k in ["image", "dots"] {
            assert!(
                named.contains(&format!("/camera/{d}/{k}")),
                "/camera/{d}/{k}"
            );
        }
    }
    for t in ["/map/topdown", "/panonav/decision", "/panonav/memory"] {
        assert!(named.contains(t), "{t}");
    }
    // every panel of the layout tree has a config
    let ids: Vec<String> = {
        let mut v = BTreeSet::new();
        fn panels(x: &serde_json::Value, out: &mut BTreeSet<String>) {
            match x {
                serde_json::Value::String(s) if s.contains('!') => {
                    out.insert(s.clone());
                }
                serde_json::Value::Object(o) => o.values().for_each(|y| panels(y, out)),
                serde_json::Value::Array(a) => a.iter().for_each(|y| panels(y, out)),
                _ => {}
            }
        }
        panels(&layout["layout"], &mut v);
        for tab in layout["configById"].as_object().unwrap().values() {
            if let Some(tabs) = tab.get("tabs") {
                panels(tabs, &mut v);
            }
        }
        v.into_iter().collect()
    };
    assert!(ids.len() > 15, "{ids:?}");
    for id in ids {
        assert!(
            layout["configById"].get(&id).is_some(),
            "no config for {id}"
        );
    }
}

#[test]
fn a_viewer_that_never_reads_does_not_slow_the_episode() {
    let _serial = serial();
    let mut w = world();
    // a small backlog, so that the kernel's socket buffers alone cannot hide the stall
    let server = LiveServer::start(LiveOptions {
        client_backlog: 8,
        client_bytes: 2 << 20,
        ..LiveOptions::new("127.0.0.1:0".parse().unwrap())
    })
    .unwrap();
    let tap = server.tap();
    // warm up: every channel exists, caches are warm
    let mut log = EpisodeLog::live_only(tap.clone());
    episode(&mut w, Some(&mut log));
    log.finish().unwrap();
    // PANONAV_LIVE_TIMING_RUNS=21 for a longer measurement
    let runs: usize = std::env::var("PANONAV_LIVE_TIMING_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(7);
    let (mut alone, mut stalled) = (Vec::new(), Vec::new());
    let (mut dropped, mut share) = (Vec::new(), Vec::new());
    // the time the episode's thread spent publishing during one episode
    let publishing = |before: u64| Duration::from_nanos(server.stats().publish_nanos - before);
    for _ in 0..runs {
        // without a viewer
        let mut log = EpisodeLog::live_only(tap.clone());
        alone.push(episode(&mut w, Some(&mut log)).1);
        log.finish().unwrap();
        // with a viewer subscribed to everything that then never reads again
        let mut client = LiveClient::connect(server.addr(), "foxglove.websocket.v1").unwrap();
        let t0 = Instant::now();
        while client.channels.is_empty() && t0.elapsed() < Duration::from_secs(5) {
            client
                .next_message(Duration::from_millis(50), false)
                .unwrap();
        }
        client.subscribe_all().unwrap();
        assert!(client.channels.len() >= 20, "{}", client.channels.len());
        std::thread::sleep(Duration::from_millis(100)); // the subscription is in
        let left_out = |s: &panonav_agent::live::LiveStats| s.dropped + s.superseded + s.unsent;
        let (d0, p0) = (left_out(&server.stats()), server.stats().publish_nanos);
        let mut log = EpisodeLog::live_only(tap.clone());
        let wall = episode(&mut w, Some(&mut log)).1;
        log.finish().unwrap();
        stalled.push(wall);
        dropped.push(left_out(&server.stats()) - d0);
        share.push(publishing(p0).as_secs_f64() / wall.as_secs_f64());
        drop(client);
    }
    let med = |v: &mut Vec<Duration>| {
        v.sort();
        v[v.len() / 2]
    };
    let (a_med, s_med) = (med(&mut alone), med(&mut stalled));
    let worst = share.iter().cloned().fold(0.0f64, f64::max);
    eprintln!(
        "episode wall time, {runs} interleaved runs each: median {a_med:?} without a viewer, \
         {s_med:?} with a viewer that never reads (ratio {:.3}); share of the episode spent \
         publishing with that viewer: worst {:.2}% (all: {:?}); messages dropped for it per \
         run: {dropped:?}",
        s_med.as_secs_f64() / a_med.as_secs_f64(),
        100.0 * worst,
        share
            .iter()
            .map(|s| format!("{:.2}%", 100.0 * s))
            .collect::<Vec<_>>()
    );
    // it was really stalled: its backlog overflowed and was left out, not queued without bound
    // (a run can fit in the kernel's loopback socket buffers, which the server fills without
    // waiting; not all of them)
    assert!(dropped.iter().sum::<u64>() > 0, "{dropped:?}");
    // all a viewer can cost the episode is the publishing on its thread (the rest of the
    // episode is the same code with or without viewers, and the stalled viewer's writer thread
    // sleeps in its socket): under 5% of the episode, with a viewer that never reads
    assert!(
        worst < 0.05,
        "publishing took {:.1}% of an episode with a stalled viewer",
        100.0 * worst
    );
    // and the wall times agree, within this shared machine's noise
    assert!(
        s_med.as_secs_f64() <= a_med.as_secs_f64() * 1.3,
        "a stalled viewer slowed the episode: median {s_med:?} vs {a_med:?}"
    );
}
