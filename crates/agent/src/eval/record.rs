//! One result record per episode run, written as a line of JSONL the moment the episode ends
//! (so that an interrupted evaluation loses nothing and resumes where it stopped).

use crate::episode::{EpisodeReport, ModelFailureCounts};
use panonav_sim::{NavMeshOrigin, ShortestPathSource, SuccessCriterion, ViewPointSource};
use std::collections::BTreeMap;
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Floats that may be NaN or infinite, written so that they read back: a finite value is a JSON
/// number, NaN and the infinities are the strings `"NaN"`, `"inf"` and `"-inf"` (JSON has no
/// number for them, and serde_json would write `null`). Reading takes numbers, those strings,
/// and `null` as NaN (files written before this format).
pub mod float {
    use serde::de::{self, Deserializer, Visitor};
    use serde::ser::Serializer;
    use serde::{Deserialize, Serialize};

    /// A float (f32 or f64) that serialises losslessly, non-finite values included.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct Lossless<T>(pub T);

    /// What [`Lossless`] needs of a float type.
    pub trait Float: Copy {
        fn is_finite(self) -> bool;
        fn is_nan(self) -> bool;
        fn is_sign_positive(self) -> bool;
        fn from_f64(v: f64) -> Self;
        fn serialize_finite<S: Serializer>(self, s: S) -> Result<S::Ok, S::Error>;
    }

    macro_rules! impl_float {
        ($t:ty, $ser:ident) => {
            impl Float for $t {
                fn is_finite(self) -> bool {
                    <$t>::is_finite(self)
                }
                fn is_nan(self) -> bool {
                    <$t>::is_nan(self)
                }
                fn is_sign_positive(self) -> bool {
                    <$t>::is_sign_positive(self)
                }
                fn from_f64(v: f64) -> Self {
                    v as $t
                }
                fn serialize_finite<S: Serializer>(self, s: S) -> Result<S::Ok, S::Error> {
                    s.$ser(self)
                }
            }
        };
    }
    impl_float!(f32, serialize_f32);
    impl_float!(f64, serialize_f64);

    impl<T: Float> Serialize for Lossless<T> {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let v = self.0;
            if v.is_finite() {
                v.serialize_finite(s)
            } else if v.is_nan() {
                s.serialize_str("NaN")
            } else if v.is_sign_positive() {
                s.serialize_str("inf")
            } else {
                s.serialize_str("-inf")
            }
        }
    }

    struct FloatVisitor;

    impl Visitor<'_> for FloatVisitor {
        type Value = f64;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a number, or \"NaN\", \"inf\", \"-inf\"")
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
            Ok(v)
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
            Ok(v as f64)
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
            match v.trim().to_ascii_lowercase().as_str() {
                "nan" => Ok(f64::NAN),
                "inf" | "+inf" | "infinity" | "+infinity" => Ok(f64::INFINITY),
                "-inf" | "-infinity" => Ok(f64::NEG_INFINITY),
                _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
            }
        }
        fn visit_unit<E: de::Error>(self) -> Result<f64, E> {
            Ok(f64::NAN)
        }
        fn visit_none<E: de::Error>(self) -> Result<f64, E> {
            Ok(f64::NAN)
        }
    }

    impl<'de, T: Float> Deserialize<'de> for Lossless<T> {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            d.deserialize_any(FloatVisitor)
                .map(|v| Lossless(T::from_f64(v)))
        }
    }

    /// `#[serde(with = "float::scalar")]` for an f32 or f64 field.
    pub mod scalar {
        use super::{Float, Lossless};
        use serde::{Deserialize, Deserializer, Serialize, Serializer};
        pub fn serialize<T: Float, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
            Lossless(*v).serialize(s)
        }
        pub fn deserialize<'de, T: Float, D: Deserializer<'de>>(d: D) -> Result<T, D::Error> {
            Lossless::<T>::deserialize(d).map(|v| v.0)
        }
    }

    /// `#[serde(with = "float::option")]` for an `Option<f32>`/`Option<f64>` field: `None` is
    /// `null`, a non-finite value its string.
    pub mod option {
        use super::{Float, Lossless};
        use serde::{Deserialize, Deserializer, Serialize, Serializer};
        pub fn serialize<T: Float, S: Serializer>(v: &Option<T>, s: S) -> Result<S::Ok, S::Error> {
            v.map(Lossless).serialize(s)
        }
        pub fn deserialize<'de, T: Float, D: Deserializer<'de>>(
            d: D,
        ) -> Result<Option<T>, D::Error> {
            Option::<Lossless<T>>::deserialize(d).map(|v| v.map(|v| v.0))
        }
    }

    /// `#[serde(with = "float::array")]` for an `[f32; N]` field.
    pub mod array {
        use super::{Float, Lossless};
        use serde::{Deserialize, Deserializer, Serializer};
        pub fn serialize<T: Float, S: Serializer, const N: usize>(
            v: &[T; N],
            s: S,
        ) -> Result<S::Ok, S::Error> {
            s.collect_seq(v.iter().map(|x| Lossless(*x)))
        }
        pub fn deserialize<'de, T: Float, D: Deserializer<'de>, const N: usize>(
            d: D,
        ) -> Result<[T; N], D::Error> {
            let v = Vec::<Lossless<T>>::deserialize(d)?;
            let n = v.len();
            let v: Vec<T> = v.into_iter().map(|x| x.0).collect();
            v.try_into()
                .map_err(|_| serde::de::Error::invalid_length(n, &format!("{N} numbers").as_str()))
        }
    }

    /// `#[serde(with = "float::points")]` for a `Vec<[f32; 2]>` field (a path).
    pub mod points {
        use super::Lossless;
        use serde::{Deserialize, Deserializer, Serializer};
        pub fn serialize<S: Serializer>(v: &[[f32; 2]], s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(v.iter().map(|p| [Lossless(p[0]), Lossless(p[1])]))
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f32; 2]>, D::Error> {
            let v = Vec::<[Lossless<f32>; 2]>::deserialize(d)?;
            Ok(v.into_iter().map(|p| [p[0].0, p[1].0]).collect())
        }
    }
}

/// Why results could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum ResultsError {
    #[error("cannot read results {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "results {path}, line {line} is not a record (is this a results.jsonl of `panonav eval`?)"
    )]
    Parse {
        path: PathBuf,
        line: usize,
        #[source]
        source: serde_json::Error,
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: panonav_sim::BoxError,
    },
    #[error("no results at {path}: it does not exist, or holds no *.jsonl results file")]
    NoResults { path: PathBuf },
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

fn nan() -> f32 {
    f32::NAN
}

/// How an episode's escape was decided (the paper: "an escape is unsuccessful if the robot
/// stops near its starting point").
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EscapeRule {
    /// Rooms are annotated (generated houses, sidecar rooms): escaped = ended outside the room
    /// it started in.
    StartRoom,
    /// No annotated room at the start: escaped = ended farther than the escape radius from it.
    Radius,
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
    /// The success protocol the episode was judged by (`None` in files written before
    /// protocols were recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub protocol: Option<SuccessCriterion>,
    pub success: bool,
    #[serde(with = "float::scalar")]
    pub spl: f32,
    /// Geodesic distance (m) from where the episode ended to the nearest view point (Habitat's
    /// `distance_to_goal`, the tables' DTS); `None` when unreachable or the episode could not
    /// run.
    #[serde(with = "float::option", alias = "distance_to_success")]
    pub distance_to_goal: Option<f32>,
    /// Horizontal distance (m) from where the episode ended to the nearest goal box (the
    /// paper's "distance to the object").
    #[serde(default, with = "float::option")]
    pub distance_to_object: Option<f32>,
    /// The shortest path (m) SPL used; NaN when unknown (an episode that could not run).
    #[serde(with = "float::scalar")]
    pub shortest_path: f32,
    /// Where `shortest_path` came from: computed (the distance to goal at reset, habitat-lab's
    /// SPL); records written before may say the episode's `info.geodesic_distance`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shortest_path_source: Option<ShortestPathSource>,
    /// The episode set's `info.geodesic_distance` (m), when it gives one, beside SPL's.
    #[serde(
        default,
        with = "float::option",
        skip_serializing_if = "Option::is_none"
    )]
    pub dataset_geodesic: Option<f32>,
    /// What the navigable surface was made from: built from the scene, or its `.navmesh`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<NavMeshOrigin>,
    /// The simulator's geodesic (m) from the start to the nearest view point.
    #[serde(default = "nan", with = "float::scalar")]
    pub computed_shortest_path: f32,
    /// View points of the goal region, and where they came from.
    #[serde(default)]
    pub view_points: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub view_point_source: Option<ViewPointSource>,
    #[serde(with = "float::scalar")]
    pub path_length: f32,
    pub steps: usize,
    /// Of the steps, the turns spent capturing panoramas.
    #[serde(default)]
    pub capture_turns: usize,
    pub decisions: usize,
    pub collisions: usize,
    /// Decisions that were the decider's fallback (= `model_failures.decision_fallbacks`).
    pub fallbacks: usize,
    /// Failed, repaired and retried model calls; parse and decision fallbacks (all 0 in records
    /// written before they were counted).
    #[serde(default)]
    pub model_failures: ModelFailureCounts,
    pub called_stop: bool,
    /// Horizontal distance (m) from the start to where the agent ended.
    #[serde(with = "float::scalar")]
    pub distance_from_start: f32,
    /// Whether the agent escaped (see `escape_rule`).
    pub escaped: bool,
    /// How `escaped` was decided: ended outside the annotated room it started in, or (no
    /// annotated room there) farther than `escape_radius` from the start.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub escape_rule: Option<EscapeRule>,
    /// The annotated room the episode started in, when the scene has rooms.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start_room: Option<String>,
    #[serde(with = "float::scalar")]
    pub escape_radius: f32,
    pub model_calls: usize,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    #[serde(with = "float::scalar")]
    pub model_seconds: f64,
    #[serde(with = "float::scalar")]
    pub wall_seconds: f64,
    pub parser: String,
    pub decider: String,
    /// The start as the episode gave it (non-finite values kept: they are why it errored).
    #[serde(with = "float::array")]
    pub start: [f32; 3],
    #[serde(with = "float::scalar")]
    pub start_yaw_deg: f32,
    /// The walked path (x, z), one point per step.
    #[serde(with = "float::points")]
    pub trajectory: Vec<[f32; 2]>,
    #[serde(with = "float::points")]
    pub decision_points: Vec<[f32; 2]>,
    /// The episode's MCAP log, when logs were written.
    pub log: Option<String>,
    /// Why the episode could not run (scene, start, goal) or was ended (`--on-model-failure
    /// abort`: the failed call); it counts as a failure.
    pub error: Option<String>,
}

impl EpisodeRecord {
    /// Takes an episode's outcome from its report: metrics, counts, model use, backends, the
    /// path (x, z) and decision points. The escape, the wall time and an abort's error are the
    /// evaluation's to set.
    pub(crate) fn apply_report(&mut self, report: &EpisodeReport) {
        let m = &report.metrics;
        self.success = m.success;
        self.spl = m.spl;
        let finite = |x: f32| x.is_finite().then_some(x);
        self.distance_to_goal = finite(m.distance_to_goal);
        self.distance_to_object = finite(m.distance_to_object);
        self.shortest_path = m.shortest_path;
        self.shortest_path_source = Some(m.shortest_path_source);
        self.dataset_geodesic = m.dataset_geodesic;
        self.computed_shortest_path = m.computed_shortest_path;
        self.path_length = m.path_length;
        self.steps = m.steps;
        self.decisions = report.decisions;
        self.capture_turns = report.capture_turns;
        self.collisions = m.collisions;
        self.fallbacks = report.fallbacks;
        self.model_failures = report.model_failures.clone();
        self.called_stop = m.called_stop;
        self.model_calls = report.model_calls;
        self.prompt_tokens = report.prompt_tokens;
        self.completion_tokens = report.completion_tokens;
        self.model_seconds = report.model_seconds;
        self.parser = report.parser.clone();
        self.decider = report.decider.clone();
        self.trajectory = report.trajectory.iter().map(|p| [p[0], p[2]]).collect();
        self.decision_points = report
            .decision_points
            .iter()
            .map(|p| [p[0], p[2]])
            .collect();
    }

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
    /// Opens `path` for appending (created if missing). A last line cut off by a crash is
    /// ended first, so that the next record starts on a line of its own.
    pub fn append(path: &Path) -> Result<Self, ResultsError> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| ResultsError::Write {
                path: dir.to_path_buf(),
                source: e.into(),
            })?;
        }
        let err = |e: std::io::Error| ResultsError::Write {
            path: path.to_path_buf(),
            source: e.into(),
        };
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .read(true)
            .append(true)
            .open(path)
            .map_err(err)?;
        let len = file.metadata().map_err(err)?.len();
        if len > 0 {
            let mut last = [0u8; 1];
            file.seek(SeekFrom::Start(len - 1)).map_err(err)?;
            file.read_exact(&mut last).map_err(err)?;
            if last[0] != b'\n' {
                file.write_all(b"\n").map_err(err)?;
            }
        }
        Ok(Self {
            path: path.to_path_buf(),
            file,
        })
    }

    pub fn write(&mut self, r: &EpisodeRecord) -> Result<(), ResultsError> {
        let err = |e: panonav_sim::BoxError| ResultsError::Write {
            path: self.path.clone(),
            source: e,
        };
        let mut line = serde_json::to_string(r).map_err(|e| err(e.into()))?;
        line.push('\n');
        // one write per record: a crash leaves at most the last line cut off
        self.file
            .write_all(line.as_bytes())
            .map_err(|e| err(e.into()))?;
        self.file.flush().map_err(|e| err(e.into()))
    }
}

/// A line of a results file that was skipped: a record cut off by a crash mid-write.
#[derive(Debug, Clone, PartialEq)]
pub struct SkippedLine {
    pub path: PathBuf,
    pub line: usize,
    pub detail: String,
}

impl std::fmt::Display for SkippedLine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}, line {}: a record cut off mid-write (a run killed while writing?), skipped: {}",
            self.path.display(),
            self.line,
            self.detail
        )
    }
}

/// Reads a results file, or every `*.jsonl` below a folder (shards, variants), in path order.
/// A missing file reads as no records. A record cut off by a crash mid-write (a line that
/// ends before its JSON does) is skipped, and reported on stderr as a warning; any other
/// unreadable line is an error.
pub fn read_results(path: &Path) -> Result<Vec<EpisodeRecord>, ResultsError> {
    let (records, skipped) = read_results_checked(path)?;
    for s in skipped {
        eprintln!("warning: results {s}");
    }
    Ok(records)
}

/// [`read_results`], returning the skipped (cut-off) lines instead of printing them.
pub fn read_results_checked(
    path: &Path,
) -> Result<(Vec<EpisodeRecord>, Vec<SkippedLine>), ResultsError> {
    let mut files = Vec::new();
    collect_jsonl(path, &mut files)?;
    files.sort();
    let mut out = Vec::new();
    let mut skipped = Vec::new();
    for f in files {
        let bytes = std::fs::read(&f).map_err(|source| ResultsError::Read {
            path: f.clone(),
            source,
        })?;
        // a cut can fall inside a multi-byte character: read lossily, the line is skipped
        let text = String::from_utf8_lossy(&bytes);
        for (i, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            match serde_json::from_str::<EpisodeRecord>(line) {
                Ok(r) => out.push(r),
                // the line ends before its JSON does: a torn write
                Err(e) if e.is_eof() => skipped.push(SkippedLine {
                    path: f.clone(),
                    line: i + 1,
                    detail: e.to_string(),
                }),
                Err(source) => {
                    return Err(ResultsError::Parse {
                        path: f.clone(),
                        line: i + 1,
                        source,
                    })
                }
            }
        }
    }
    Ok((out, skipped))
}

/// The results files at `path`: the file itself, or the `*.jsonl` files below a folder.
pub fn results_files(path: &Path) -> Result<Vec<PathBuf>, ResultsError> {
    let mut files = Vec::new();
    collect_jsonl(path, &mut files)?;
    files.sort();
    Ok(files)
}

fn collect_jsonl(path: &Path, out: &mut Vec<PathBuf>) -> Result<(), ResultsError> {
    if path.is_dir() {
        let entries = std::fs::read_dir(path).map_err(|source| ResultsError::Read {
            path: path.to_path_buf(),
            source,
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

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A failed episode's record with finite distances (the tests of this and other modules).
    pub(crate) fn record(id: &str) -> EpisodeRecord {
        EpisodeRecord {
            episode_id: id.into(),
            repeat: 0,
            variant: "default".into(),
            scene: "s.glb".into(),
            category: "sofa".into(),
            tags: Vec::new(),
            protocol: Some(SuccessCriterion::pixnav()),
            success: false,
            spl: 0.0,
            distance_to_goal: Some(1.5),
            distance_to_object: Some(2.0),
            shortest_path: 4.25,
            shortest_path_source: Some(ShortestPathSource::Computed),
            dataset_geodesic: None,
            surface: None,
            computed_shortest_path: 4.25,
            view_points: 12,
            view_point_source: Some(ViewPointSource::Computed),
            path_length: 2.0,
            steps: 10,
            capture_turns: 0,
            decisions: 2,
            collisions: 0,
            fallbacks: 0,
            model_failures: Default::default(),
            called_stop: false,
            distance_from_start: 1.0,
            escaped: false,
            escape_rule: Some(EscapeRule::Radius),
            start_room: None,
            escape_radius: 2.0,
            model_calls: 0,
            prompt_tokens: 0,
            completion_tokens: 0,
            model_seconds: 0.0,
            wall_seconds: 0.5,
            parser: "ground-truth".into(),
            decider: "heuristic".into(),
            start: [1.0, 0.0, 2.0],
            start_yaw_deg: 30.0,
            trajectory: vec![[1.0, 2.0], [1.25, 2.0]],
            decision_points: vec![[1.0, 2.0]],
            log: None,
            error: None,
        }
    }

    #[test]
    fn non_finite_floats_are_written_as_strings_and_read_back() {
        let mut r = record("e1");
        r.spl = f32::NAN;
        r.shortest_path = f32::INFINITY;
        r.start = [f32::NAN, 0.0, f32::NEG_INFINITY];
        r.start_yaw_deg = f32::NAN;
        r.distance_to_goal = Some(f32::INFINITY);
        r.wall_seconds = f64::NAN;
        r.trajectory = vec![[f32::NAN, 1.0]];
        r.error = Some("start_rotation is the zero quaternion".into());
        let line = serde_json::to_string(&r).unwrap();
        assert!(
            !line.replace(r#""log":null"#, "").contains("null"),
            "{line}"
        );
        assert!(line.contains(r#""shortest_path":"inf""#), "{line}");
        assert!(line.contains(r#""start":["NaN",0.0,"-inf"]"#), "{line}");
        let back: EpisodeRecord = serde_json::from_str(&line).unwrap();
        assert!(back.spl.is_nan() && back.start_yaw_deg.is_nan() && back.wall_seconds.is_nan());
        assert_eq!(back.shortest_path, f32::INFINITY);
        assert_eq!(back.start[2], f32::NEG_INFINITY);
        assert_eq!(back.distance_to_goal, Some(f32::INFINITY));
        assert!(back.trajectory[0][0].is_nan());
        // finite values are plain numbers, exactly as before (f32 stays short)
        let plain = serde_json::to_string(&record("e2")).unwrap();
        assert!(plain.contains(r#""shortest_path":4.25"#) && plain.contains(r#""spl":0.0"#));
        assert_eq!(
            serde_json::from_str::<EpisodeRecord>(&plain).unwrap(),
            record("e2")
        );
        // files of the old writer, which wrote NaN as null, read back (null is NaN)
        let old = plain.replace(r#""shortest_path":4.25"#, r#""shortest_path":null"#);
        let back: EpisodeRecord = serde_json::from_str(&old).unwrap();
        assert!(back.shortest_path.is_nan());
        assert_eq!(
            serde_json::from_str::<EpisodeRecord>(&plain)
                .unwrap()
                .distance_to_goal,
            Some(1.5)
        );
    }

    #[test]
    fn a_record_cut_off_mid_write_is_skipped_with_a_warning_and_appending_goes_on() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("results.jsonl");
        let mut w = ResultsWriter::append(&path).unwrap();
        w.write(&record("a")).unwrap();
        w.write(&record("b")).unwrap();
        drop(w);
        // killed mid-write: half of the third line, no newline
        let third = serde_json::to_string(&record("c")).unwrap();
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .unwrap();
        f.write_all(&third.as_bytes()[..third.len() / 2]).unwrap();
        drop(f);
        let (recs, skipped) = read_results_checked(&path).unwrap();
        assert_eq!(recs.len(), 2);
        assert_eq!(skipped.len(), 1);
        assert_eq!(skipped[0].line, 3);
        assert!(skipped[0].to_string().contains("cut off"), "{}", skipped[0]);
        // resume appends after it on a line of its own: nothing is lost
        let mut w = ResultsWriter::append(&path).unwrap();
        w.write(&record("c")).unwrap();
        w.write(&record("d")).unwrap();
        drop(w);
        let (recs, skipped) = read_results_checked(&path).unwrap();
        assert_eq!(
            recs.iter()
                .map(|r| r.episode_id.as_str())
                .collect::<Vec<_>>(),
            ["a", "b", "c", "d"]
        );
        assert_eq!(skipped.len(), 1);
        assert_eq!(read_results(&path).unwrap().len(), 4);
        // a line that is complete JSON but not a record is still an error, not skipped
        std::fs::write(&path, "{\"episode_id\": 3}\n").unwrap();
        assert!(matches!(
            read_results(&path),
            Err(ResultsError::Parse { line: 1, .. })
        ));
    }
}
