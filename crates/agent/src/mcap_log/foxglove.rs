//! Prost message types for the Foxglove well-known schemas the episode log writes, field for
//! field (names and numbers) as Foxglove publishes them; [`super::descriptors`] describes the
//! same messages for the MCAP schema records.

pub use prost_types::Timestamp;

/// `foxglove.Vector3`
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct Vector3 {
    #[prost(double, tag = "1")]
    pub x: f64,
    #[prost(double, tag = "2")]
    pub y: f64,
    #[prost(double, tag = "3")]
    pub z: f64,
}

/// `foxglove.Quaternion` (x, y, z, w)
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct Quaternion {
    #[prost(double, tag = "1")]
    pub x: f64,
    #[prost(double, tag = "2")]
    pub y: f64,
    #[prost(double, tag = "3")]
    pub z: f64,
    #[prost(double, tag = "4")]
    pub w: f64,
}

/// `foxglove.Pose`
#[derive(Clone, Copy, PartialEq, prost::Message)]
pub struct Pose {
    #[prost(message, optional, tag = "1")]
    pub position: Option<Vector3>,
    #[prost(message, optional, tag = "2")]
    pub orientation: Option<Quaternion>,
}

/// `foxglove.CompressedImage`
#[derive(Clone, PartialEq, prost::Message)]
pub struct CompressedImage {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "4")]
    pub frame_id: String,
    #[prost(bytes = "vec", tag = "2")]
    pub data: Vec<u8>,
    #[prost(string, tag = "3")]
    pub format: String,
}

/// `foxglove.FrameTransform`: the pose of `child_frame_id` in `parent_frame_id`.
#[derive(Clone, PartialEq, prost::Message)]
pub struct FrameTransform {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub parent_frame_id: String,
    #[prost(string, tag = "3")]
    pub child_frame_id: String,
    #[prost(message, optional, tag = "4")]
    pub translation: Option<Vector3>,
    #[prost(message, optional, tag = "5")]
    pub rotation: Option<Quaternion>,
}

/// `foxglove.PoseInFrame`
#[derive(Clone, PartialEq, prost::Message)]
pub struct PoseInFrame {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub frame_id: String,
    #[prost(message, optional, tag = "3")]
    pub pose: Option<Pose>,
}

/// `foxglove.PosesInFrame`
#[derive(Clone, PartialEq, prost::Message)]
pub struct PosesInFrame {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "2")]
    pub frame_id: String,
    #[prost(message, repeated, tag = "3")]
    pub poses: Vec<Pose>,
}

/// `foxglove.CameraCalibration` (K, R row-major 3x3; P row-major 3x4).
#[derive(Clone, PartialEq, prost::Message)]
pub struct CameraCalibration {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(string, tag = "9")]
    pub frame_id: String,
    #[prost(fixed32, tag = "2")]
    pub width: u32,
    #[prost(fixed32, tag = "3")]
    pub height: u32,
    #[prost(string, tag = "4")]
    pub distortion_model: String,
    #[prost(double, repeated, tag = "5")]
    pub d: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    pub k: Vec<f64>,
    #[prost(double, repeated, tag = "7")]
    pub r: Vec<f64>,
    #[prost(double, repeated, tag = "8")]
    pub p: Vec<f64>,
}

/// `foxglove.Log.Level`
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, prost::Enumeration)]
#[repr(i32)]
pub enum LogLevel {
    Unknown = 0,
    Debug = 1,
    Info = 2,
    Warning = 3,
    Error = 4,
    Fatal = 5,
}

/// `foxglove.Log`
#[derive(Clone, PartialEq, prost::Message)]
pub struct Log {
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<Timestamp>,
    #[prost(enumeration = "LogLevel", tag = "2")]
    pub level: i32,
    #[prost(string, tag = "3")]
    pub message: String,
    #[prost(string, tag = "4")]
    pub name: String,
    #[prost(string, tag = "5")]
    pub file: String,
    #[prost(fixed32, tag = "6")]
    pub line: u32,
}

/// A `google.protobuf.Timestamp` from nanoseconds since the log's epoch.
pub fn timestamp_from_ns(t_ns: u64) -> Timestamp {
    Timestamp {
        seconds: (t_ns / 1_000_000_000) as i64,
        nanos: (t_ns % 1_000_000_000) as i32,
    }
}

/// Nanoseconds of a timestamp (negative times clamp to 0).
pub fn ns_from_timestamp(t: &Timestamp) -> u64 {
    (t.seconds.max(0) as u64) * 1_000_000_000 + t.nanos.max(0) as u64
}

impl Vector3 {
    pub fn from_array(v: [f64; 3]) -> Self {
        Self {
            x: v[0],
            y: v[1],
            z: v[2],
        }
    }
    pub fn to_array(self) -> [f64; 3] {
        [self.x, self.y, self.z]
    }
}

impl Quaternion {
    /// From `[x, y, z, w]`.
    pub fn from_array(q: [f64; 4]) -> Self {
        Self {
            x: q[0],
            y: q[1],
            z: q[2],
            w: q[3],
        }
    }
    /// As `[x, y, z, w]`.
    pub fn to_array(self) -> [f64; 4] {
        [self.x, self.y, self.z, self.w]
    }
}

impl Pose {
    pub fn from_arrays(position: [f64; 3], orientation: [f64; 4]) -> Self {
        Self {
            position: Some(Vector3::from_array(position)),
            orientation: Some(Quaternion::from_array(orientation)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use prost::Message as _;

    #[test]
    fn timestamps_split_seconds_and_nanos() {
        let t = timestamp_from_ns(3_000_000_007);
        assert_eq!((t.seconds, t.nanos), (3, 7));
        assert_eq!(ns_from_timestamp(&t), 3_000_000_007);
    }

    #[test]
    fn compressed_image_uses_foxglove_field_numbers() {
        let m = CompressedImage {
            timestamp: None,
            frame_id: "c".into(),
            data: vec![9],
            format: "png".into(),
        };
        let bytes = m.encode_to_vec();
        // data (2, bytes), format (3, string), frame_id (4, string), in tag order.
        assert_eq!(
            bytes,
            vec![0x12, 1, 9, 0x1A, 3, b'p', b'n', b'g', 0x22, 1, b'c']
        );
    }

    #[test]
    fn camera_calibration_width_is_fixed32() {
        let m = CameraCalibration {
            width: 1,
            ..Default::default()
        };
        // field 2, wire type 5 (32-bit)
        assert_eq!(m.encode_to_vec(), vec![0x15, 1, 0, 0, 0]);
    }
}
