//! [`EpisodeLog`]: one episode written as an MCAP file (chunked, zstd) with Foxglove Protobuf
//! messages (images, transforms, poses, calibration, text logs) and JSON records with their JSON
//! Schema, readable by Foxglove, Rerun and the `mcap` tools. Dropping it unfinished still writes
//! the summary and footer, so an early return or a panic leaves a valid file. The current chunk
//! is closed and the file flushed every [`EpisodeLog::FLUSH_INTERVAL`] of writing, after each
//! metadata record and on [`EpisodeLog::flush`] (the episode loop calls it before each wait for a
//! model), so a process killed outright (SIGKILL) loses at most the records of the last
//! interval: [`crate::mcap_log::read_log`] reads such a file up to its last whole chunk.

use super::descriptors::file_descriptor_set_bytes;
use super::error::LogError;
use super::foxglove::{
    timestamp_from_ns, CameraCalibration, CompressedImage, FrameTransform, Log, LogLevel, Pose,
    PoseInFrame, PosesInFrame, Quaternion, Vector3,
};
use prost::Message as _;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The image formats Foxglove's CompressedImage displays.
const IMAGE_FORMATS: &[&str] = &["png", "jpeg", "webp", "avif"];

/// A pinhole camera without distortion, as written to `foxglove.CameraCalibration`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCalibration {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl PinholeCalibration {
    /// A camera of `width` x `height` pixels and horizontal field of view `hfov_rad`, with
    /// square pixels and the principal point at the image centre.
    pub fn from_hfov(width: u32, height: u32, hfov_rad: f64) -> Self {
        let fx = width as f64 / 2.0 / (hfov_rad / 2.0).tan();
        Self {
            width,
            height,
            fx,
            fy: fx,
            cx: width as f64 / 2.0,
            cy: height as f64 / 2.0,
        }
    }
}

/// What a finished log holds.
#[derive(Debug, Clone, PartialEq)]
pub struct LogSummary {
    pub path: PathBuf,
    pub messages_per_topic: BTreeMap<String, u64>,
    pub total_messages: u64,
    /// Size of the file.
    pub bytes: u64,
}

struct Channel {
    id: u16,
    schema: String,
    sequence: u32,
    /// The live view's channel, when a tap is attached.
    live: Option<u32>,
}

/// An episode's MCAP log. Each topic gets one channel and schema on its first message.
/// `Send`, not `Sync`: it belongs to the episode loop's thread.
pub struct EpisodeLog {
    path: PathBuf,
    /// `None` once finished, or from the start for a log that only feeds the live view.
    writer: Option<mcap::Writer<BufWriter<File>>>,
    /// Whether there is a file (false: [`EpisodeLog::live_only`]).
    file: bool,
    /// Every message written is also published here (the live view).
    live: Option<crate::live::LiveTap>,
    /// (schema name, encoding) → id and the schema data it was registered with.
    schemas: HashMap<(String, &'static str), (u16, Vec<u8>)>,
    channels: HashMap<String, Channel>,
    counts: BTreeMap<String, u64>,
    /// When the last chunk was closed and the file flushed.
    last_flush: Instant,
    flush_interval: Duration,
}

impl EpisodeLog {
    /// Longest stretch of writing before the open chunk is closed and the file flushed.
    pub const FLUSH_INTERVAL: Duration = Duration::from_secs(1);
    /// Target uncompressed chunk size (the mcap crate's default): a chunk also closes when
    /// it holds this much.
    pub const CHUNK_SIZE: u64 = 1024 * 1024;

    /// Creates (or truncates) the file at `path`.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, LogError> {
        let path = path.as_ref().to_path_buf();
        let file = File::create(&path).map_err(|source| LogError::Create {
            path: path.clone(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(Self::CHUNK_SIZE))
            .profile("")
            .library(concat!("panonav-agent ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(|source| LogError::Mcap {
                path: path.clone(),
                source,
            })?;
        Ok(Self {
            path,
            writer: Some(writer),
            file: true,
            live: None,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            last_flush: Instant::now(),
            flush_interval: Self::FLUSH_INTERVAL,
        })
    }

    /// A log with no file that only publishes to the live view (`panonav run --live` without
    /// `--log`): the same channels and messages, nothing written; metadata is dropped.
    pub fn live_only(tap: crate::live::LiveTap) -> Self {
        Self {
            path: PathBuf::new(),
            writer: None,
            file: false,
            live: Some(tap),
            schemas: HashMap::new(),
            channels: HashMap::new(),
            counts: BTreeMap::new(),
            last_flush: Instant::now(),
            flush_interval: Self::FLUSH_INTERVAL,
        }
    }

    /// Also publishes every message to the live view (from the next channel on: attach it
    /// before the first message).
    pub fn with_live(mut self, tap: crate::live::LiveTap) -> Self {
        self.live = Some(tap);
        self
    }

    /// Changes the flush interval ([`Self::FLUSH_INTERVAL`] by default; `Duration::ZERO`
    /// closes a chunk after every message).
    pub fn with_flush_interval(mut self, interval: Duration) -> Self {
        self.flush_interval = interval;
        self
    }

    /// Closes the open chunk (if any) and flushes the file to the operating system, so that
    /// everything written so far survives the process being killed.
    pub fn flush(&mut self) -> Result<(), LogError> {
        let path = self.path.clone();
        if let Some(w) = self.writer.as_mut() {
            w.flush()
                .map_err(|source| LogError::Mcap { path, source })?;
        }
        self.last_flush = Instant::now();
        Ok(())
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far, per topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// An already-compressed image (`format`: png, jpeg, webp or avif).
    pub fn log_compressed_image(
        &mut self,
        topic: &str,
        t_ns: u64,
        frame_id: &str,
        format: &str,
        data: &[u8],
    ) -> Result<(), LogError> {
        if !IMAGE_FORMATS.contains(&format) {
            return Err(LogError::BadInput(format!(
                "image format {format:?} on {topic}; use one of {IMAGE_FORMATS:?}"
            )));
        }
        let msg = CompressedImage {
            timestamp: Some(timestamp_from_ns(t_ns)),
            frame_id: frame_id.into(),
            data: data.to_vec(),
            format: format.into(),
        };
        self.write_protobuf(
            topic,
            "foxglove.CompressedImage",
            t_ns,
            &msg.encode_to_vec(),
        )
    }

    /// An RGB image, encoded as PNG (`jpeg_quality` None) or JPEG.
    pub fn log_rgb_image(
        &mut self,
        topic: &str,
        t_ns: u64,
        frame_id: &str,
        image: &image::RgbImage,
        jpeg_quality: Option<u8>,
    ) -> Result<(), LogError> {
        use crate::image_encoding::{encode_image, ImageFormat};
        let (format, quality) = match jpeg_quality {
            None => (ImageFormat::Png, 100),
            Some(q) => (ImageFormat::Jpeg, q),
        };
        let (mime, bytes) =
            encode_image(image, format, quality).map_err(|source| LogError::Image {
                topic: topic.to_string(),
                source,
            })?;
        let format = mime.trim_start_matches("image/");
        self.log_compressed_image(topic, t_ns, frame_id, format, &bytes)
    }

    /// The pose of `child` in `parent`: translation, rotation as `[x, y, z, w]`.
    pub fn log_frame_transform(
        &mut self,
        topic: &str,
        t_ns: u64,
        parent: &str,
        child: &str,
        translation: [f64; 3],
        rotation: [f64; 4],
    ) -> Result<(), LogError> {
        let msg = FrameTransform {
            timestamp: Some(timestamp_from_ns(t_ns)),
            parent_frame_id: parent.into(),
            child_frame_id: child.into(),
            translation: Some(Vector3::from_array(translation)),
            rotation: Some(Quaternion::from_array(rotation)),
        };
        self.write_protobuf(topic, "foxglove.FrameTransform", t_ns, &msg.encode_to_vec())
    }

    /// One pose in `frame`; orientation as `[x, y, z, w]`.
    pub fn log_pose_in_frame(
        &mut self,
        topic: &str,
        t_ns: u64,
        frame: &str,
        position: [f64; 3],
        orientation: [f64; 4],
    ) -> Result<(), LogError> {
        let msg = PoseInFrame {
            timestamp: Some(timestamp_from_ns(t_ns)),
            frame_id: frame.into(),
            pose: Some(Pose::from_arrays(position, orientation)),
        };
        self.write_protobuf(topic, "foxglove.PoseInFrame", t_ns, &msg.encode_to_vec())
    }

    /// Several poses in `frame` (a trajectory, waypoints); each `(position, [x, y, z, w])`.
    pub fn log_poses_in_frame(
        &mut self,
        topic: &str,
        t_ns: u64,
        frame: &str,
        poses: &[([f64; 3], [f64; 4])],
    ) -> Result<(), LogError> {
        let msg = PosesInFrame {
            timestamp: Some(timestamp_from_ns(t_ns)),
            frame_id: frame.into(),
            poses: poses
                .iter()
                .map(|(p, q)| Pose::from_arrays(*p, *q))
                .collect(),
        };
        self.write_protobuf(topic, "foxglove.PosesInFrame", t_ns, &msg.encode_to_vec())
    }

    /// A pinhole calibration for the images in `frame_id`. Foxglove's camera frame is the
    /// optical one (+x right, +y down, +z forward): log a transform to it from a glTF camera
    /// frame (y up, looking along -Z) as a rotation of 180° about x.
    pub fn log_camera_calibration(
        &mut self,
        topic: &str,
        t_ns: u64,
        frame_id: &str,
        cal: &PinholeCalibration,
    ) -> Result<(), LogError> {
        let PinholeCalibration { fx, fy, cx, cy, .. } = *cal;
        if !(fx > 0.0 && fy > 0.0 && cal.width > 0 && cal.height > 0) {
            return Err(LogError::BadInput(format!(
                "calibration on {topic} needs positive size and focal lengths, got {cal:?}"
            )));
        }
        let msg = CameraCalibration {
            timestamp: Some(timestamp_from_ns(t_ns)),
            frame_id: frame_id.into(),
            width: cal.width,
            height: cal.height,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: vec![fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0],
            r: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: vec![fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        };
        self.write_protobuf(
            topic,
            "foxglove.CameraCalibration",
            t_ns,
            &msg.encode_to_vec(),
        )
    }

    /// A text line for Foxglove's log panel.
    pub fn log_text(
        &mut self,
        topic: &str,
        t_ns: u64,
        level: LogLevel,
        name: &str,
        message: &str,
    ) -> Result<(), LogError> {
        let msg = Log {
            timestamp: Some(timestamp_from_ns(t_ns)),
            level: level as i32,
            message: message.into(),
            name: name.into(),
            file: String::new(),
            line: 0,
        };
        self.write_protobuf(topic, "foxglove.Log", t_ns, &msg.encode_to_vec())
    }

    /// A structured record as JSON, with `schema` (a JSON Schema) registered under
    /// `schema_name` on first use. One name, one schema: a changed record needs a new name.
    pub fn log_json(
        &mut self,
        topic: &str,
        t_ns: u64,
        schema_name: &str,
        schema: &serde_json::Value,
        record: &impl Serialize,
    ) -> Result<(), LogError> {
        let data = serde_json::to_vec(record).map_err(|source| LogError::Json {
            topic: topic.into(),
            source,
        })?;
        let schema_bytes = serde_json::to_vec(schema).map_err(|source| LogError::Json {
            topic: topic.into(),
            source,
        })?;
        let channel = self.channel(topic, schema_name, "jsonschema", || schema_bytes, "json")?;
        self.write(topic, channel, t_ns, &data)
    }

    /// A named metadata record (run configuration, scene, model names, ...).
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        let path = self.path.clone();
        let Some(w) = self.writer.as_mut() else {
            return Ok(()); // a live-only log keeps no metadata
        };
        w.write_metadata(&mcap::records::Metadata {
            name: name.into(),
            metadata,
        })
        .map_err(|source| LogError::Mcap { path, source })?;
        self.flush()
    }

    /// Writes the summary and footer and closes the file.
    pub fn finish(mut self) -> Result<LogSummary, LogError> {
        self.finish_inner()?;
        let bytes = if self.file {
            std::fs::metadata(&self.path)
                .map(|m| m.len())
                .map_err(|source| LogError::Read {
                    path: self.path.clone(),
                    source,
                })?
        } else {
            0
        };
        Ok(LogSummary {
            path: self.path.clone(),
            total_messages: self.counts.values().sum(),
            messages_per_topic: std::mem::take(&mut self.counts),
            bytes,
        })
    }

    fn finish_inner(&mut self) -> Result<(), LogError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        let mcap_err = |source| LogError::Mcap {
            path: self.path.clone(),
            source,
        };
        writer.finish().map_err(mcap_err)?;
        let buf = writer.into_inner();
        let file = buf.into_inner().map_err(|e| LogError::Mcap {
            path: self.path.clone(),
            source: mcap::McapError::Io(e.into_error()),
        })?;
        file.sync_all().map_err(|e| LogError::Mcap {
            path: self.path.clone(),
            source: mcap::McapError::Io(e),
        })
    }

    fn write_protobuf(
        &mut self,
        topic: &str,
        schema: &'static str,
        t_ns: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        let channel = self.channel(
            topic,
            schema,
            "protobuf",
            || {
                file_descriptor_set_bytes(schema)
                    .expect("every schema the log writes has a descriptor")
            },
            "protobuf",
        )?;
        self.write(topic, channel, t_ns, data)
    }

    /// The channel id for `topic`, registering schema and channel on first use.
    fn channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema_encoding: &'static str,
        schema_data: impl FnOnce() -> Vec<u8>,
        message_encoding: &str,
    ) -> Result<u16, LogError> {
        if let Some(ch) = self.channels.get(topic) {
            if ch.schema != schema_name {
                return Err(LogError::TopicSchemaMismatch {
                    topic: topic.into(),
                    existing: ch.schema.clone(),
                    requested: schema_name.into(),
                });
            }
            if schema_encoding == "jsonschema" {
                let data = schema_data();
                let (_, registered) = &self.schemas[&(schema_name.to_string(), schema_encoding)];
                if *registered != data {
                    return Err(LogError::SchemaConflict {
                        name: schema_name.into(),
                    });
                }
            }
            return Ok(ch.id);
        }
        let path = self.path.clone();
        let key = (schema_name.to_string(), schema_encoding);
        let schema_id = match self.schemas.get(&key) {
            Some((id, registered)) => {
                if schema_encoding == "jsonschema" && *registered != schema_data() {
                    return Err(LogError::SchemaConflict {
                        name: schema_name.into(),
                    });
                }
                *id
            }
            None => {
                let data = schema_data();
                let id = match self.writer.as_mut() {
                    Some(w) => {
                        w.add_schema(schema_name, schema_encoding, &data)
                            .map_err(|source| LogError::Mcap {
                                path: path.clone(),
                                source,
                            })?
                    }
                    None => self.schemas.len() as u16 + 1,
                };
                self.schemas.insert(key.clone(), (id, data));
                id
            }
        };
        let id = match self.writer.as_mut() {
            Some(w) => w
                .add_channel(schema_id, topic, message_encoding, &BTreeMap::new())
                .map_err(|source| LogError::Mcap { path, source })?,
            None => self.channels.len() as u16 + 1,
        };
        let live = self.live.as_ref().map(|tap| {
            let (_, data) = &self.schemas[&key];
            tap.advertise(topic, schema_name, schema_encoding, data, message_encoding)
        });
        self.channels.insert(
            topic.into(),
            Channel {
                id,
                schema: schema_name.into(),
                sequence: 0,
                live,
            },
        );
        Ok(id)
    }

    fn write(
        &mut self,
        topic: &str,
        channel_id: u16,
        t_ns: u64,
        data: &[u8],
    ) -> Result<(), LogError> {
        let ch = self
            .channels
            .get_mut(topic)
            .expect("channel registered before write");
        ch.sequence = ch.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id,
            sequence: ch.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        if let (Some(tap), Some(live)) = (&self.live, ch.live) {
            tap.publish(live, t_ns, data);
        }
        let path = self.path.clone();
        if let Some(w) = self.writer.as_mut() {
            w.write_to_known_channel(&header, data)
                .map_err(|source| LogError::Mcap { path, source })?;
        }
        *self.counts.entry(topic.to_string()).or_insert(0) += 1;
        if self.last_flush.elapsed() >= self.flush_interval {
            self.flush()?;
        }
        Ok(())
    }
}

impl Drop for EpisodeLog {
    fn drop(&mut self) {
        if self.writer.is_some() {
            if let Err(e) = self.finish_inner() {
                eprintln!("warning: the episode log could not be completed: {e}");
            }
        }
    }
}

impl std::fmt::Debug for EpisodeLog {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("EpisodeLog")
            .field("path", &self.path)
            .field("open", &self.writer.is_some())
            .field("live", &self.live.is_some())
            .field("counts", &self.counts)
            .finish()
    }
}
