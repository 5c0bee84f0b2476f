//! One result record per episode run, written as a line of JSONL the moment the episode ends
//! (so that an interrupted evaluation loses nothing and resumes where it stopped).

use std::collections::BTreeMap;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

/// Why results could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("cannot read results {path}: {detail}")]
    Read { path: PathBuf, detail: String },
    #[error("results {path}, line {line}: {detail}. Is this a results.jsonl of `panonav eval`?")]
    Parse {
        path: PathBuf,
        line: usize,
        detail: String,
    },
    #[error("cannot write {path}: {detail}")]
    Write { path: PathBuf, detail: String },
}

/// `id` as a file name: anything but ASCII letters, digits, `-` and `_` becomes `_`.
pub(crate) fn file_stem(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The outcome of one run of one episode.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EpisodeRecord {
    pub episode_id: String,
    /// 0-based repetition of the episode (repeat r starts r·360°/R turned, see `EvalOptions`).
    pub repeat: usize,
    /// The configuration's label: "default", or an ablation variant ("3 views", ...).
    pub variant: String,
    pub scene: String,
    pub category: String,
    #[serde(default)]
    pub tags: Vec<String>,
    pub success: bool,
    pub spl: f32,
    /// Geodesic distance (m) from the stop position to success; `None` when unreachable.
    pub distance_to_success: Option<f32>,
    pub shortest_path: f32,
    pub path_length: f32,
    pub steps: usize,
    pub decisions: usize,
    pub collisions: usize,
    pub fallbacks: usize,
    pub called_stop: bool,
    /// Horizontal distance (m) from the start to where the agent ended.
    pub distance_from_start: f32,
    /// Whether the agent escaped: it ended farther than the escape radius from its start.
    pub escaped: bool,
    pub escape_radius: f32,
    pub model_calls: usize,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    pub model_seconds: f64,
    pub wall_seconds: f64,
    pub parser: String,
    pub decider: String,
    pub start: [f32; 3],
    pub start_yaw_deg: f32,
    /// The walked path (x, z), one point per step.
    pub trajectory: Vec<[f32; 2]>,
    pub decision_points: Vec<[f32; 2]>,
    /// The episode's MCAP log, when logs were written.
    pub log: Option<String>,
    /// Why the episode could not run (scene, start, goal); it counts as a failure.
    pub error: Option<String>,
}

impl EpisodeRecord {
    /// The key results are deduplicated and resumed by.
    pub fn key(&self) -> (String, String, usize) {
        (self.variant.clone(), self.episode_id.clone(), self.repeat)
    }
}

/// Appends records to a JSONL file, one flushed line each.
pub struct ResultsWriter {
    path: PathBuf,
    file: std::fs::File,
}

impl ResultsWriter {
    pub fn append(path: &Path) -> Result<Self, ResultsError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| ResultsError::Write {
                path: dir.to_path_buf(),
                detail: e.to_string(),
            })?;
        }
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .map_err(|e| ResultsError::Write {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })?;
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    pub fn write(&mut self, r: &EpisodeRecord) -> Result<(), ResultsError> {
        let err = |e: &dyn std::fmt::Display| ResultsError::Write {
            path: self.path.clone(),
            detail: e.to_string(),
        };
        let line = serde_json::to_string(r).map_err(|e| err(&e))?;
        writeln!(self.file, "{line}").map_err(|e| err(&e))?;
        self.file.flush().map_err(|e| err(&e))
    }
}

/// Reads a results file, or every `*.jsonl` below a folder (shards, variants), in path order.
/// A missing file reads as no records. A torn last line (a crash mid-write) is skipped.
pub fn read_results(path: &Path) -> Result<Vec<EpisodeRecord>, ResultsError> {
    let mut files = Vec::new();
    collect_jsonl(path, &mut files)?;
    files.sort();
    let mut out = Vec::new();
    for f in files {
        let file = std::fs::File::open(&f).map_err(|e| ResultsError::Read {
            path: f.clone(),
            detail: e.to_string(),
        })?;
        let lines: Vec<String> = std::io::BufReader::new(file)
            .lines()
            .collect::<Result<_, _>>()
            .map_err(|e| ResultsError::Read {
                path: f.clone(),
                detail: e.to_string(),
            })?;
        let n = lines.len();
        for (i, line) in lines.iter().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<EpisodeRecord>(line) {
                Ok(r) => out.push(r),
                Err(_) if i + 1 == n && !line.ends_with('}') => {} // torn last line
                Err(e) => {
                    return Err(ResultsError::Parse {
                        path: f.clone(),
                        line: i + 1,
                        detail: e.to_string(),
                    })
                }
            }
        }
    }
    Ok(out)
}

fn collect_jsonl(path: &Path, out: &mut Vec<PathBuf>) -> Result<(), ResultsError> {
    if path.is_dir() {
        let entries = std::fs::read_dir(path).map_err(|e| ResultsError::Read {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() || p.extension().is_some_and(|x| x == "jsonl") {
                collect_jsonl(&p, out)?;
            }
        }
    } else if path.is_file() {
        out.push(path.to_path_buf());
    }
    Ok(())
}

/// The last record of each (variant, episode, repeat): a rerun after an error replaces it.
pub fn dedup(records: &[EpisodeRecord]) -> Vec<EpisodeRecord> {
    let mut last: BTreeMap<(String, String, usize), usize> = BTreeMap::new();
    for (i, r) in records.iter().enumerate() {
        last.insert(r.key(), i);
    }
    let mut idx: Vec<usize> = last.into_values().collect();
    idx.sort_unstable();
    idx.into_iter().map(|i| records[i].clone()).collect()
}
