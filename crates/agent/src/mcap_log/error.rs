//! Why writing or reading an episode log failed.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("cannot create the episode log {} (check that the folder exists and is writable)", path.display())]
    Create {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("cannot read the episode log {}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("the episode log {} failed", path.display())]
    Mcap {
        path: PathBuf,
        #[source]
        source: mcap::McapError,
    },
    #[error("topic {topic} already carries {existing} messages; log {requested} on another topic")]
    TopicSchemaMismatch {
        topic: String,
        existing: String,
        requested: String,
    },
    #[error("the JSON schema {name} was registered with different content; give a changed record a new schema name")]
    SchemaConflict { name: String },
    #[error("cannot encode the image for {topic}")]
    Image {
        topic: String,
        #[source]
        source: crate::image_encoding::EncodeError,
    },
    #[error("cannot serialise the record for topic {topic}")]
    Json {
        topic: String,
        #[source]
        source: serde_json::Error,
    },
    #[error("{0}")]
    BadInput(String),
    #[error("cannot decode the {schema} message on {topic}")]
    Decode {
        topic: String,
        schema: String,
        #[source]
        source: panonav_sim::BoxError,
    },
}
