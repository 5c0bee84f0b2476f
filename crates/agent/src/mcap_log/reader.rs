//! Reading an episode log back (tests, tools, the CLI's summaries): every message with its
//! topic and schema, the metadata records, and the statistics of the summary section. A log
//! cut short (its writer killed, a copy in progress: no footer, a chunk half written) is read
//! up to its last complete record, with [`ReadLog::truncated`] saying so.

use super::error::LogError;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One message as stored.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedMessage {
    pub topic: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub message_encoding: String,
    pub sequence: u32,
    pub log_time: u64,
    pub data: Vec<u8>,
}

/// A whole log in memory.
#[derive(Debug, Clone, Default)]
pub struct ReadLog {
    pub messages: Vec<LoggedMessage>,
    /// Metadata records by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Schema data by schema name.
    pub schemas: BTreeMap<String, Vec<u8>>,
    /// `message_count` of the summary's statistics record; None if the file has no summary.
    pub summary_message_count: Option<u64>,
    /// Set when the file ends early (no footer): where and why reading stopped. The messages
    /// and metadata are then those of the complete records before that point.
    pub truncated: Option<String>,
}

impl ReadLog {
    pub fn counts(&self) -> BTreeMap<String, u64> {
        let mut out = BTreeMap::new();
        for m in &self.messages {
            *out.entry(m.topic.clone()).or_insert(0) += 1;
        }
        out
    }

    pub fn on_topic<'a>(&'a self, topic: &'a str) -> impl Iterator<Item = &'a LoggedMessage> + 'a {
        self.messages.iter().filter(move |m| m.topic == topic)
    }
}

impl LoggedMessage {
    /// Decodes a Protobuf message.
    pub fn decode<M: prost::Message + Default>(&self) -> Result<M, LogError> {
        M::decode(self.data.as_slice()).map_err(|e| LogError::Decode {
            topic: self.topic.clone(),
            schema: self.schema_name.clone(),
            source: e.into(),
        })
    }

    /// Parses a JSON message.
    pub fn json(&self) -> Result<serde_json::Value, LogError> {
        serde_json::from_slice(&self.data).map_err(|e| LogError::Decode {
            topic: self.topic.clone(),
            schema: self.schema_name.clone(),
            source: e.into(),
        })
    }
}

/// Reads every message and metadata record of the MCAP file at `path`. A file without its
/// footer is read up to its last complete chunk or record ([`ReadLog::truncated`] says where it
/// stopped); a whole file that fails to read is an error.
pub fn read_log(path: impl AsRef<Path>) -> Result<ReadLog, LogError> {
    let path: PathBuf = path.as_ref().to_path_buf();
    let buf = std::fs::read(&path).map_err(|source| LogError::Read {
        path: path.clone(),
        source,
    })?;
    let mcap_err = |source| LogError::Mcap {
        path: path.clone(),
        source,
    };
    // a finished file ends with a readable footer and the magic; anything else was cut short
    let whole = mcap::read::footer(&buf).is_ok();
    let mut out = ReadLog::default();
    let mut stopped: Option<mcap::McapError> = None;
    for m in mcap::MessageStream::new(&buf).map_err(mcap_err)? {
        let m = match m {
            Ok(m) => m,
            Err(e) if !whole => {
                stopped = Some(e);
                break;
            }
            Err(e) => return Err(mcap_err(e)),
        };
        let (schema_name, schema_encoding) = match &m.channel.schema {
            Some(s) => {
                out.schemas
                    .entry(s.name.clone())
                    .or_insert_with(|| s.data.to_vec());
                (s.name.clone(), s.encoding.clone())
            }
            None => (String::new(), String::new()),
        };
        out.messages.push(LoggedMessage {
            topic: m.channel.topic.clone(),
            schema_name,
            schema_encoding,
            message_encoding: m.channel.message_encoding.clone(),
            sequence: m.sequence,
            log_time: m.log_time,
            data: m.data.into_owned(),
        });
    }
    if whole {
        if let Some(summary) = mcap::Summary::read(&buf).map_err(mcap_err)? {
            out.summary_message_count = summary.stats.as_ref().map(|s| s.message_count);
            for index in &summary.metadata_indexes {
                let md = mcap::read::metadata(&buf, index).map_err(mcap_err)?;
                out.metadata.insert(md.name, md.metadata);
            }
        }
        return Ok(out);
    }
    // no summary to index the metadata: they are records of the data section
    let options = mcap::read::Options::IgnoreEndMagic.into();
    for record in mcap::read::LinearReader::new_with_options(&buf, options).map_err(mcap_err)? {
        match record {
            Ok(mcap::records::Record::Metadata(md)) => {
                out.metadata.insert(md.name, md.metadata);
            }
            Ok(_) => {}
            Err(_) => break, // the cut: reported below
        }
    }
    out.truncated = Some(format!(
        "{} ends after {} bytes without its summary and footer ({}); read {} messages from the \
         complete chunks before the cut",
        path.display(),
        buf.len(),
        stopped.map_or_else(|| "no end record".to_string(), |e| e.to_string()),
        out.messages.len()
    ));
    Ok(out)
}
