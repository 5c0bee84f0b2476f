//! Protobuf descriptors of the Foxglove schemas, built in code (no `protoc`): for each schema
//! the serialized `FileDescriptorSet` of its `.proto` file and the files it imports, which is
//! what an MCAP `protobuf` schema record holds. File names, packages and fields follow
//! Foxglove's published `foxglove/*.proto`.

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{
    DescriptorProto, EnumDescriptorProto, EnumValueDescriptorProto, FieldDescriptorProto,
    FileDescriptorProto, FileDescriptorSet,
};

/// The schema names (full Protobuf message names) this module describes.
pub const SCHEMAS: &[&str] = &[
    "foxglove.CompressedImage",
    "foxglove.FrameTransform",
    "foxglove.PoseInFrame",
    "foxglove.PosesInFrame",
    "foxglove.CameraCalibration",
    "foxglove.Log",
    "foxglove.Pose",
    "foxglove.Vector3",
    "foxglove.Quaternion",
    "google.protobuf.Timestamp",
];

/// The serialized `FileDescriptorSet` for `schema` (imports first), or None for an unknown name.
pub fn file_descriptor_set_bytes(schema: &str) -> Option<Vec<u8>> {
    file_descriptor_set(schema).map(|s| s.encode_to_vec())
}

/// The `FileDescriptorSet` for `schema`: its file and, before it, every file it imports.
pub fn file_descriptor_set(schema: &str) -> Option<FileDescriptorSet> {
    let file = proto_file_of(schema)?;
    let mut files = Vec::new();
    collect(file, &mut files);
    Some(FileDescriptorSet { file: files })
}

/// Depth-first, imports before importers, each file once.
fn collect(name: &str, out: &mut Vec<FileDescriptorProto>) {
    if out.iter().any(|f| f.name.as_deref() == Some(name)) {
        return;
    }
    let file = proto_file(name);
    for dep in &file.dependency {
        collect(dep, out);
    }
    out.push(file);
}

fn proto_file_of(schema: &str) -> Option<&'static str> {
    Some(match schema {
        "google.protobuf.Timestamp" => TIMESTAMP,
        "foxglove.Vector3" => "foxglove/Vector3.proto",
        "foxglove.Quaternion" => "foxglove/Quaternion.proto",
        "foxglove.Pose" => "foxglove/Pose.proto",
        "foxglove.CompressedImage" => "foxglove/CompressedImage.proto",
        "foxglove.FrameTransform" => "foxglove/FrameTransform.proto",
        "foxglove.PoseInFrame" => "foxglove/PoseInFrame.proto",
        "foxglove.PosesInFrame" => "foxglove/PosesInFrame.proto",
        "foxglove.CameraCalibration" => "foxglove/CameraCalibration.proto",
        "foxglove.Log" => "foxglove/Log.proto",
        _ => return None,
    })
}

const TIMESTAMP: &str = "google/protobuf/timestamp.proto";
const TS: &str = ".google.protobuf.Timestamp";

/// The files of the timestamp and the geometry types the others nest.
fn geometry_file(name: &str) -> (&'static str, &'static [&'static str], DescriptorProto) {
    use Type::*;
    match name {
        TIMESTAMP => (
            "google.protobuf",
            &[],
            message(
                "Timestamp",
                vec![scalar("seconds", 1, Int64), scalar("nanos", 2, Int32)],
            ),
        ),
        "foxglove/Vector3.proto" => (
            "foxglove",
            &[],
            message(
                "Vector3",
                vec![
                    scalar("x", 1, Double),
                    scalar("y", 2, Double),
                    scalar("z", 3, Double),
                ],
            ),
        ),
        "foxglove/Quaternion.proto" => (
            "foxglove",
            &[],
            message(
                "Quaternion",
                vec![
                    scalar("x", 1, Double),
                    scalar("y", 2, Double),
                    scalar("z", 3, Double),
                    scalar("w", 4, Double),
                ],
            ),
        ),
        "foxglove/Pose.proto" => (
            "foxglove",
            &["foxglove/Quaternion.proto", "foxglove/Vector3.proto"],
            message(
                "Pose",
                vec![
                    msg("position", 1, ".foxglove.Vector3"),
                    msg("orientation", 2, ".foxglove.Quaternion"),
                ],
            ),
        ),
        other => unreachable!("{other} is not a geometry file"),
    }
}

/// `foxglove.Log`, with its nested `Level` enum.
fn log_message() -> DescriptorProto {
    use Type::*;
    let mut log = message(
        "Log",
        vec![
            msg("timestamp", 1, TS),
            FieldDescriptorProto {
                r#type: Some(Enum as i32),
                type_name: Some(".foxglove.Log.Level".into()),
                ..scalar("level", 2, Enum)
            },
            scalar("message", 3, String),
            scalar("name", 4, String),
            scalar("file", 5, String),
            scalar("line", 6, Fixed32),
        ],
    );
    log.enum_type.push(EnumDescriptorProto {
        name: Some("Level".into()),
        value: ["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"]
            .iter()
            .enumerate()
            .map(|(i, n)| EnumValueDescriptorProto {
                name: Some((*n).into()),
                number: Some(i as i32),
                options: None,
            })
            .collect(),
        ..Default::default()
    });
    log
}

fn proto_file(name: &str) -> FileDescriptorProto {
    use Type::*;
    let (package, deps, message): (&str, &[&str], DescriptorProto) = match name {
        TIMESTAMP
        | "foxglove/Vector3.proto"
        | "foxglove/Quaternion.proto"
        | "foxglove/Pose.proto" => geometry_file(name),
        "foxglove/CompressedImage.proto" => (
            "foxglove",
            &[TIMESTAMP],
            message(
                "CompressedImage",
                vec![
                    msg("timestamp", 1, TS),
                    scalar("frame_id", 4, String),
                    scalar("data", 2, Bytes),
                    scalar("format", 3, String),
                ],
            ),
        ),
        "foxglove/FrameTransform.proto" => (
            "foxglove",
            &[
                "foxglove/Quaternion.proto",
                "foxglove/Vector3.proto",
                TIMESTAMP,
            ],
            message(
                "FrameTransform",
                vec![
                    msg("timestamp", 1, TS),
                    scalar("parent_frame_id", 2, String),
                    scalar("child_frame_id", 3, String),
                    msg("translation", 4, ".foxglove.Vector3"),
                    msg("rotation", 5, ".foxglove.Quaternion"),
                ],
            ),
        ),
        "foxglove/PoseInFrame.proto" => (
            "foxglove",
            &["foxglove/Pose.proto", TIMESTAMP],
            message(
                "PoseInFrame",
                vec![
                    msg("timestamp", 1, TS),
                    scalar("frame_id", 2, String),
                    msg("pose", 3, ".foxglove.Pose"),
                ],
            ),
        ),
        "foxglove/PosesInFrame.proto" => (
            "foxglove",
            &["foxglove/Pose.proto", TIMESTAMP],
            message(
                "PosesInFrame",
                vec![
                    msg("timestamp", 1, TS),
                    scalar("frame_id", 2, String),
                    repeated(msg("poses", 3, ".foxglove.Pose")),
                ],
            ),
        ),
        "foxglove/CameraCalibration.proto" => (
            "foxglove",
            &[TIMESTAMP],
            message(
                "CameraCalibration",
                vec![
                    msg("timestamp", 1, TS),
                    scalar("frame_id", 9, String),
                    scalar("width", 2, Fixed32),
                    scalar("height", 3, Fixed32),
                    scalar("distortion_model", 4, String),
                    repeated(scalar("D", 5, Double)),
                    repeated(scalar("K", 6, Double)),
                    repeated(scalar("R", 7, Double)),
                    repeated(scalar("P", 8, Double)),
                ],
            ),
        ),
        "foxglove/Log.proto" => ("foxglove", &[TIMESTAMP], log_message()),
        other => unreachable!("no descriptor for {other}: proto_file_of and proto_file disagree"),
    };
    FileDescriptorProto {
        name: Some(name.into()),
        package: Some(package.into()),
        dependency: deps.iter().map(|d| (*d).to_string()).collect(),
        message_type: vec![message],
        syntax: Some("proto3".into()),
        ..Default::default()
    }
}

fn message(name: &str, field: Vec<FieldDescriptorProto>) -> DescriptorProto {
    DescriptorProto {
        name: Some(name.into()),
        field,
        ..Default::default()
    }
}

fn scalar(name: &str, number: i32, ty: Type) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        json_name: Some(json_name(name)),
        ..Default::default()
    }
}

fn msg(name: &str, number: i32, type_name: &str) -> FieldDescriptorProto {
    FieldDescriptorProto {
        type_name: Some(type_name.into()),
        ..scalar(name, number, Type::Message)
    }
}

fn repeated(f: FieldDescriptorProto) -> FieldDescriptorProto {
    FieldDescriptorProto {
        label: Some(Label::Repeated as i32),
        ..f
    }
}

/// protoc's JSON name: snake_case to lowerCamelCase.
fn json_name(name: &str) -> String {
    let mut out = String::new();
    let mut upper = false;
    for c in name.chars() {
        if c == '_' {
            upper = true;
        } else if upper {
            out.push(c.to_ascii_uppercase());
            upper = false;
        } else {
            out.push(c);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_schema_has_a_set_with_imports_first() {
        for s in SCHEMAS {
            let set = file_descriptor_set(s).unwrap();
            let names: Vec<_> = set.file.iter().map(|f| f.name.clone().unwrap()).collect();
            for (i, f) in set.file.iter().enumerate() {
                for dep in &f.dependency {
                    let at = names.iter().position(|n| n == dep).expect("import present");
                    assert!(at < i, "{s}: {dep} must come before {:?}", f.name);
                }
            }
            let last = set.file.last().unwrap();
            let (pkg, msg) = s.rsplit_once('.').unwrap();
            assert_eq!(last.package.as_deref(), Some(pkg));
            assert_eq!(last.message_type[0].name.as_deref(), Some(msg));
        }
        assert!(file_descriptor_set("foxglove.Nope").is_none());
    }

    #[test]
    fn frame_transform_set_has_four_files() {
        let set = file_descriptor_set("foxglove.FrameTransform").unwrap();
        let mut names: Vec<_> = set.file.iter().map(|f| f.name.clone().unwrap()).collect();
        names.sort();
        assert_eq!(
            names,
            [
                "foxglove/FrameTransform.proto",
                "foxglove/Quaternion.proto",
                "foxglove/Vector3.proto",
                "google/protobuf/timestamp.proto"
            ]
        );
    }

    #[test]
    fn bytes_decode_back() {
        let bytes = file_descriptor_set_bytes("foxglove.PosesInFrame").unwrap();
        let set = FileDescriptorSet::decode(bytes.as_slice()).unwrap();
        assert_eq!(set, file_descriptor_set("foxglove.PosesInFrame").unwrap());
    }

    #[test]
    fn json_names_are_lower_camel() {
        assert_eq!(json_name("parent_frame_id"), "parentFrameId");
        assert_eq!(json_name("D"), "D");
    }
}
