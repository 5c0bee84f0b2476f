//! The MCAP episode log: every message kind written, read back with the mcap reader, decoded with
//! prost and, independently, with the descriptors stored in the file; a dropped log still reads.

use panonav_agent::mcap_log::foxglove::{
    ns_from_timestamp, CameraCalibration, CompressedImage, FrameTransform, Log, PoseInFrame,
    PosesInFrame,
};
use panonav_agent::mcap_log::{read_log, EpisodeLog, LogError, LogLevel, PinholeCalibration};
use prost_reflect::{DescriptorPool, DynamicMessage, Value as PValue};
use serde_json::json;
use std::collections::BTreeMap;
use std::f64::consts::FRAC_1_SQRT_2;
use std::path::Path;

fn decision_schema() -> serde_json::Value {
    json!({
        "type": "object",
        "properties": {
            "direction": {"type": "integer", "minimum": 1, "maximum": 6},
            "found": {"type": "boolean"},
            "reason": {"type": "string"}
        },
        "required": ["direction", "found", "reason"]
    })
}

fn png_bytes() -> Vec<u8> {
    let img = image::RgbImage::from_fn(4, 3, |x, y| image::Rgb([x as u8 * 60, y as u8 * 80, 9]));
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).unwrap();
    out.into_inner()
}

/// Writes one message of each kind (two decisions); returns nothing, the file is at `path`.
fn write_sample(log: &mut EpisodeLog) {
    log.log_compressed_image(
        "/camera/pano/1",
        1_000_000_000,
        "camera",
        "png",
        &png_bytes(),
    )
    .unwrap();
    let img = image::RgbImage::from_pixel(8, 8, image::Rgb([200, 10, 10]));
    log.log_rgb_image("/camera/pano/2", 1_000_000_001, "camera", &img, Some(80))
        .unwrap();
    log.log_frame_transform(
        "/tf",
        1_500_000_000,
        "world",
        "agent",
        [1.0, 0.0, -2.5],
        [0.0, FRAC_1_SQRT_2, 0.0, FRAC_1_SQRT_2],
    )
    .unwrap();
    log.log_pose_in_frame(
        "/agent/pose",
        2_000_000_000,
        "world",
        [1.0, 0.0, -2.5],
        [0.0, 0.0, 0.0, 1.0],
    )
    .unwrap();
    log.log_poses_in_frame(
        "/agent/trajectory",
        2_000_000_000,
        "world",
        &[
            ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]),
            ([1.0, 0.0, -2.5], [0.0, 0.0, 0.0, 1.0]),
        ],
    )
    .unwrap();
    log.log_camera_calibration(
        "/camera/calibration",
        0,
        "camera_optical",
        &PinholeCalibration::from_hfov(640, 480, std::f64::consts::FRAC_PI_2),
    )
    .unwrap();
    log.log_text(
        "/log",
        3_000_000_000,
        LogLevel::Warning,
        "agent",
        "blocked after 0.4 m",
    )
    .unwrap();
    for (i, t) in [(1, 4_000_000_000u64), (3, 5_000_000_000)] {
        log.log_json(
            "/decision",
            t,
            "panonav.Decision",
            &decision_schema(),
            &json!({"direction": i, "found": false, "reason": "a doorway"}),
        )
        .unwrap();
    }
    log.write_metadata(
        "episode",
        BTreeMap::from([
            ("scene".to_string(), "house-7".to_string()),
            ("goal".into(), "bed".into()),
        ]),
    )
    .unwrap();
}

fn protobuf_pool(schema_data: &[u8]) -> DescriptorPool {
    let mut pool = DescriptorPool::new();
    pool.decode_file_descriptor_set(schema_data)
        .expect("the schema record holds a valid FileDescriptorSet");
    pool
}

fn dynamic(schema_name: &str, schema_data: &[u8], data: &[u8]) -> DynamicMessage {
    let pool = protobuf_pool(schema_data);
    let desc = pool
        .get_message_by_name(schema_name)
        .unwrap_or_else(|| panic!("{schema_name} is in its own descriptor set"));
    DynamicMessage::decode(desc, data).unwrap()
}

fn field(m: &DynamicMessage, name: &str) -> PValue {
    m.get_field_by_name(name)
        .unwrap_or_else(|| panic!("field {name} exists"))
        .into_owned()
}

#[test]
fn every_kind_round_trips_through_the_mcap_reader() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("episode.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    write_sample(&mut log);
    let summary = log.finish().unwrap();
    assert_eq!(summary.total_messages, 9);
    assert_eq!(summary.messages_per_topic["/decision"], 2);
    assert_eq!(summary.messages_per_topic["/tf"], 1);
    assert_eq!(summary.bytes, std::fs::metadata(&path).unwrap().len());

    let buf = std::fs::read(&path).unwrap();
    let mut seen = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let schema = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        *seen.entry(m.channel.topic.clone()).or_insert(0u64) += 1;
        let (name, enc, msg_enc) = (
            schema.name.as_str(),
            schema.encoding.as_str(),
            m.channel.message_encoding.as_str(),
        );
        if m.channel.topic == "/decision" {
            assert_eq!(
                (name, enc, msg_enc),
                ("panonav.Decision", "jsonschema", "json")
            );
            let s: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            assert_eq!(s, decision_schema());
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert_eq!(v["reason"], "a doorway");
            continue;
        }
        assert_eq!(
            (enc, msg_enc),
            ("protobuf", "protobuf"),
            "{}",
            m.channel.topic
        );
        let data = m.data.as_ref();
        let dynm = dynamic(name, &schema.data, data);
        match m.channel.topic.as_str() {
            "/camera/pano/1" => {
                assert_eq!(name, "foxglove.CompressedImage");
                let img: CompressedImage = prost::Message::decode(data).unwrap();
                assert_eq!(img.format, "png");
                assert_eq!(img.frame_id, "camera");
                assert_eq!(img.data, png_bytes());
                assert_eq!(ns_from_timestamp(&img.timestamp.unwrap()), 1_000_000_000);
                assert_eq!(m.log_time, 1_000_000_000);
                assert_eq!(field(&dynm, "frame_id"), PValue::String("camera".into()));
                assert_eq!(field(&dynm, "format"), PValue::String("png".into()));
            }
            "/camera/pano/2" => {
                let img: CompressedImage = prost::Message::decode(data).unwrap();
                assert_eq!(img.format, "jpeg");
                let decoded = image::load_from_memory(&img.data).unwrap();
                assert_eq!((decoded.width(), decoded.height()), (8, 8));
            }
            "/tf" => check_tf(name, data, &dynm),
            "/agent/pose" => {
                assert_eq!(name, "foxglove.PoseInFrame");
                let p: PoseInFrame = prost::Message::decode(data).unwrap();
                assert_eq!(p.frame_id, "world");
                let pose = p.pose.unwrap();
                assert_eq!(pose.position.unwrap().to_array(), [1.0, 0.0, -2.5]);
                assert_eq!(pose.orientation.unwrap().to_array(), [0.0, 0.0, 0.0, 1.0]);
                let PValue::Message(pm) = field(&dynm, "pose") else {
                    panic!()
                };
                let PValue::Message(pos) = field(&pm, "position") else {
                    panic!()
                };
                assert_eq!(field(&pos, "x"), PValue::F64(1.0));
            }
            "/agent/trajectory" => {
                assert_eq!(name, "foxglove.PosesInFrame");
                let p: PosesInFrame = prost::Message::decode(data).unwrap();
                assert_eq!(p.poses.len(), 2);
                assert_eq!(p.poses[1].position.unwrap().to_array(), [1.0, 0.0, -2.5]);
                let PValue::List(poses) = field(&dynm, "poses") else {
                    panic!()
                };
                assert_eq!(poses.len(), 2);
            }
            "/camera/calibration" => check_calibration(name, data, &dynm),
            "/log" => {
                assert_eq!(name, "foxglove.Log");
                let l: Log = prost::Message::decode(data).unwrap();
                assert_eq!(l.level, LogLevel::Warning as i32);
                assert_eq!(l.message, "blocked after 0.4 m");
                assert_eq!(field(&dynm, "level"), PValue::EnumNumber(3));
                assert_eq!(field(&dynm, "name"), PValue::String("agent".into()));
            }
            other => panic!("unexpected topic {other}"),
        }
    }
    assert_eq!(seen, summary.messages_per_topic);

    let read = read_log(&path).unwrap();
    assert_eq!(read.counts(), summary.messages_per_topic);
    assert_eq!(read.summary_message_count, Some(9));
    assert_eq!(read.metadata["episode"]["scene"], "house-7");
    let seqs: Vec<u32> = read.on_topic("/decision").map(|m| m.sequence).collect();
    assert_eq!(seqs, [1, 2]);
    assert_eq!(
        read.on_topic("/decision").nth(1).unwrap().json().unwrap()["direction"],
        3
    );
}

#[test]
fn each_topic_gets_one_channel_and_each_schema_one_record() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("e.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    for i in 0..5u64 {
        log.log_pose_in_frame("/a", i, "world", [i as f64, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
            .unwrap();
        log.log_pose_in_frame("/b", i, "world", [0.0; 3], [0.0, 0.0, 0.0, 1.0])
            .unwrap();
    }
    log.finish().unwrap();
    let buf = std::fs::read(&path).unwrap();
    let summary = mcap::Summary::read(&buf)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.channels.len(), 2);
    assert_eq!(
        summary.schemas.len(),
        1,
        "two topics share the PoseInFrame schema"
    );
    let stats = summary.stats.unwrap();
    assert_eq!(stats.message_count, 10);
    assert!(!summary.chunk_indexes.is_empty(), "messages are chunked");
    assert_eq!(summary.chunk_indexes[0].compression, "zstd");
}

#[test]
fn a_log_dropped_without_finish_still_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("dropped.mcap");
    {
        let mut log = EpisodeLog::create(&path).unwrap();
        write_sample(&mut log);
        // dropped here, never finished
    }
    assert_valid_with(&path, 9);
}

#[test]
fn a_panic_mid_episode_still_leaves_a_valid_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("panicked.mcap");
    let p = path.clone();
    let outcome = std::thread::spawn(move || {
        let mut log = EpisodeLog::create(&p).unwrap();
        log.log_text("/log", 1, LogLevel::Info, "agent", "step 1")
            .unwrap();
        log.log_text("/log", 2, LogLevel::Error, "agent", "about to fail")
            .unwrap();
        panic!("the episode loop failed");
    })
    .join();
    assert!(outcome.is_err(), "the thread panicked");
    assert_valid_with(&path, 2);
}

fn assert_valid_with(path: &Path, messages: usize) {
    let buf = std::fs::read(path).unwrap();
    assert_eq!(
        &buf[buf.len() - 8..],
        b"\x89MCAP0\r\n",
        "ends with the magic"
    );
    mcap::read::footer(&buf).expect("a footer");
    let summary = mcap::Summary::read(&buf)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.stats.unwrap().message_count, messages as u64);
    assert_eq!(mcap::MessageStream::new(&buf).unwrap().count(), messages);
}

#[test]
fn misuse_gets_errors_that_say_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let mut log = EpisodeLog::create(dir.path().join("m.mcap")).unwrap();
    log.log_pose_in_frame("/pose", 0, "world", [0.0; 3], [0.0, 0.0, 0.0, 1.0])
        .unwrap();
    let err = log
        .log_frame_transform("/pose", 1, "a", "b", [0.0; 3], [0.0, 0.0, 0.0, 1.0])
        .unwrap_err();
    assert!(matches!(err, LogError::TopicSchemaMismatch { .. }));
    assert!(err.to_string().contains("another topic"), "{err}");

    log.log_json("/j", 0, "rec", &json!({"type": "object"}), &json!({}))
        .unwrap();
    let err = log
        .log_json("/j", 1, "rec", &json!({"type": "array"}), &json!([]))
        .unwrap_err();
    assert!(matches!(err, LogError::SchemaConflict { .. }), "{err}");
    let err = log
        .log_json("/j2", 1, "rec", &json!({"type": "array"}), &json!([]))
        .unwrap_err();
    assert!(
        matches!(err, LogError::SchemaConflict { .. }),
        "same name on a new topic: {err}"
    );

    let err = log
        .log_compressed_image("/img", 0, "camera", "bmp", &[1, 2])
        .unwrap_err();
    assert!(err.to_string().contains("png"), "{err}");
    let bad_cal = PinholeCalibration {
        fx: 0.0,
        ..PinholeCalibration::from_hfov(10, 10, 1.0)
    };
    assert!(log
        .log_camera_calibration("/cal", 0, "c", &bad_cal)
        .is_err());
    let summary = log.finish().unwrap();
    assert_eq!(summary.total_messages, 2, "failed calls write nothing");

    let err = EpisodeLog::create("/nonexistent-folder-panonav/x.mcap").unwrap_err();
    assert!(err.to_string().contains("folder exists"), "{err}");
}

#[test]
fn episode_log_is_send() {
    fn assert_send<T: Send>() {}
    assert_send::<EpisodeLog>();
}

// ---- a log cut short: killed writer, missing footer, half a chunk ---------------------------

/// A log of `steps` "steps" (a pose and a decision each), every step flushed as the episode
/// loop does before a model wait; returns the path and the finished file's bytes.
fn stepped_log(dir: &Path, steps: u64) -> (std::path::PathBuf, Vec<u8>) {
    let path = dir.join("stepped.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    let mut md = BTreeMap::new();
    md.insert(
        "scene".to_string(),
        "generated:house-seed0-rooms4".to_string(),
    );
    log.write_metadata("episode", md).unwrap();
    for s in 0..steps {
        let t = s * 1_000_000_000;
        log.log_pose_in_frame(
            "/agent/pose",
            t,
            "world",
            [s as f64, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        )
        .unwrap();
        log.log_json(
            "/panonav/decision",
            t,
            "panonav.Decision",
            &decision_schema(),
            &json!({"direction": 1 + s % 6, "found": false, "reason": format!("step {s}")}),
        )
        .unwrap();
        log.flush().unwrap();
    }
    let mut md = BTreeMap::new();
    md.insert("success".to_string(), "false".to_string());
    log.write_metadata("result", md).unwrap();
    log.finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

/// Offsets where each top-level record of a finished file starts, with its opcode.
fn record_starts(bytes: &[u8]) -> Vec<(usize, u8)> {
    let mut out = Vec::new();
    let mut at = 8; // the magic
    while at + 9 <= bytes.len() - 8 {
        let op = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        out.push((at, op));
        at += 9 + len;
    }
    out
}

const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0F;

#[test]
fn a_log_cut_anywhere_reads_up_to_its_last_complete_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let (path, bytes) = stepped_log(dir.path(), 12);
    let full = read_log(&path).unwrap();
    assert!(full.truncated.is_none());
    assert_eq!(full.messages.len(), 24);
    assert_eq!(full.summary_message_count, Some(24));
    let records = record_starts(&bytes);
    let chunks: Vec<usize> = records
        .iter()
        .filter(|(_, op)| *op == OP_CHUNK)
        .map(|(at, _)| *at)
        .collect();
    assert_eq!(chunks.len(), 12, "one chunk per flushed step");
    let data_end = records.iter().find(|(_, op)| *op == OP_DATA_END).unwrap().0;
    let cut_path = dir.path().join("cut.mcap");
    // (cut at, whole chunks before it)
    let mut cuts: Vec<(usize, usize)> = vec![
        (bytes.len() - 1, 12),  // the end magic's last byte
        (bytes.len() - 30, 12), // inside the footer
        (data_end, 12),         // the whole summary gone
        (chunks[7] + 20, 7),    // inside the 8th chunk's header
        (chunks[3] + 9, 3),     // just after the 4th chunk's opcode and length
        (chunks[1], 1),         // exactly at a record boundary
        (chunks[0] + 40, 0),    // inside the first chunk
    ];
    // and the middle of every chunk
    for (i, c) in chunks.iter().enumerate() {
        let end = chunks.get(i + 1).copied().unwrap_or(data_end);
        cuts.push(((c + end) / 2, i));
    }
    for (at, whole) in cuts {
        std::fs::write(&cut_path, &bytes[..at]).unwrap();
        let log = read_log(&cut_path).unwrap_or_else(|e| panic!("cut at {at}: {e}"));
        let why = log
            .truncated
            .as_deref()
            .unwrap_or_else(|| panic!("cut at {at}: not reported"));
        assert!(
            why.contains("cut.mcap") && why.contains(&at.to_string()),
            "{why}"
        );
        assert_eq!(log.messages.len(), 2 * whole, "cut at {at}: {why}");
        assert_eq!(
            log.messages,
            full.messages[..2 * whole],
            "cut at {at}: a prefix"
        );
        assert_eq!(log.summary_message_count, None);
        assert_eq!(
            log.metadata["episode"]["scene"], "generated:house-seed0-rooms4",
            "cut at {at}: the metadata before the cut"
        );
        // the result record is the data section's last: whole exactly when the cut is after it
        assert_eq!(
            log.metadata.contains_key("result"),
            at >= data_end,
            "cut at {at}"
        );
    }
}

#[test]
fn a_killed_writer_loses_at_most_the_last_flush_interval() {
    let dir = tempfile::tempdir().unwrap();
    // a chunk per message: everything written reaches the file at once
    let path = dir.path().join("killed.mcap");
    let mut log = EpisodeLog::create(&path)
        .unwrap()
        .with_flush_interval(std::time::Duration::ZERO);
    write_sample(&mut log);
    let written = log.counts().values().sum::<u64>() as usize;
    std::mem::forget(log); // as kill -9 would: no summary, no footer, buffers lost
    let read = read_log(&path).unwrap();
    assert!(read.truncated.is_some());
    assert_eq!(read.messages.len(), written);

    // the default interval: what was written before an explicit flush (the episode loop's,
    // before each model wait) survives; what came after within the interval may not
    let path = dir.path().join("killed2.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    assert_eq!(
        EpisodeLog::FLUSH_INTERVAL,
        std::time::Duration::from_secs(1)
    );
    write_sample(&mut log);
    log.flush().unwrap();
    let flushed = log.counts().values().sum::<u64>() as usize;
    log.log_text("/log", 9, LogLevel::Info, "test", "after the flush")
        .unwrap();
    std::mem::forget(log);
    let read = read_log(&path).unwrap();
    assert_eq!(read.messages.len(), flushed);
    assert!(read.truncated.unwrap().contains("without its summary"));

    // and the interval itself: writing for over a second closes a chunk on the way
    let path = dir.path().join("killed3.mcap");
    let mut log = EpisodeLog::create(&path).unwrap();
    let t0 = std::time::Instant::now();
    let mut n = 0;
    while t0.elapsed() < std::time::Duration::from_millis(1300) {
        log.log_text("/log", n, LogLevel::Info, "test", "tick")
            .unwrap();
        n += 1;
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    std::mem::forget(log);
    let read = read_log(&path).unwrap();
    assert!(
        !read.messages.is_empty() && read.messages.len() < n as usize,
        "{} of {n} messages in whole chunks after 1.3 s",
        read.messages.len()
    );
}

/// The sample's `/tf` message, decoded as its type and through the log's own descriptors.
fn check_tf(name: &str, data: &[u8], dynm: &DynamicMessage) {
    assert_eq!(name, "foxglove.FrameTransform");
    let tf: FrameTransform = prost::Message::decode(data).unwrap();
    assert_eq!(tf.parent_frame_id, "world");
    assert_eq!(tf.child_frame_id, "agent");
    assert_eq!(tf.translation.unwrap().to_array(), [1.0, 0.0, -2.5]);
    assert_eq!(
        tf.rotation.unwrap().to_array(),
        [0.0, FRAC_1_SQRT_2, 0.0, FRAC_1_SQRT_2]
    );
    assert_eq!(
        field(dynm, "child_frame_id"),
        PValue::String("agent".into())
    );
    let PValue::Message(t) = field(dynm, "translation") else {
        panic!()
    };
    assert_eq!(field(&t, "z"), PValue::F64(-2.5));
    let PValue::Message(r) = field(dynm, "rotation") else {
        panic!()
    };
    assert_eq!(field(&r, "w"), PValue::F64(FRAC_1_SQRT_2));
    let PValue::Message(ts) = field(dynm, "timestamp") else {
        panic!()
    };
    assert_eq!(field(&ts, "seconds"), PValue::I64(1));
    assert_eq!(field(&ts, "nanos"), PValue::I32(500_000_000));
}

/// The sample's `/camera/calibration` message, decoded as its type and through the log's own descriptors.
fn check_calibration(name: &str, data: &[u8], dynm: &DynamicMessage) {
    assert_eq!(name, "foxglove.CameraCalibration");
    let c: CameraCalibration = prost::Message::decode(data).unwrap();
    assert_eq!((c.width, c.height), (640, 480));
    assert_eq!(c.k.len(), 9);
    assert_eq!(c.p.len(), 12);
    assert!(
        (c.k[0] - 320.0).abs() < 1e-9,
        "fx for a 90° hfov: {}",
        c.k[0]
    );
    assert_eq!(c.k[2], 320.0);
    assert_eq!(c.k[5], 240.0);
    assert_eq!(field(dynm, "width"), PValue::U32(640));
    let PValue::List(k) = field(dynm, "K") else {
        panic!()
    };
    assert_eq!(k.len(), 9);
    assert_eq!(
        field(dynm, "frame_id"),
        PValue::String("camera_optical".into())
    );
}
