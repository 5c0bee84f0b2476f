//! Tables of results: overall and per category (or per variant), with SR, SPL, DTS (all and
//! failures only), escape rate, steps, model calls and tokens, and wall time; printed as
//! Markdown, written as JSON and CSV.

use super::record::{dedup, float, EpisodeRecord};
use crate::episode::ModelFailureCounts;
use std::collections::BTreeMap;

/// Whether a parser or decider name is the simulator's ground truth (the offline default's
/// parser, `ground-truth`).
pub fn is_ground_truth(backend: &str) -> bool {
    backend.starts_with("ground-truth")
}

/// Whether a decider name is the hand-written heuristic planner (not a model).
pub fn is_heuristic(backend: &str) -> bool {
    backend.starts_with("heuristic")
}

/// A backend as tables print it: ground truth marked GROUND TRUTH, the heuristic planner
/// named as the hand-written planner it is, models by name.
pub fn backend_label(backend: &str) -> String {
    if backend.is_empty() {
        "–".into()
    } else if is_ground_truth(backend) {
        format!("{backend} (GROUND TRUTH)")
    } else if is_heuristic(backend) {
        "heuristic (hand-written planner, not a model)".into()
    } else {
        backend.to_string()
    }
}

/// The distinct non-empty values of `names`, in first-seen order, joined with " + ".
fn distinct<'a>(names: impl Iterator<Item = &'a str>) -> String {
    let mut seen: Vec<&str> = Vec::new();
    for n in names {
        if !n.is_empty() && !seen.contains(&n) {
            seen.push(n);
        }
    }
    seen.join(" + ")
}

/// One row of a results table. Rates and means of no episodes are NaN, written as "NaN" (see
/// [`float`]) so that the JSON reads back.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SummaryRow {
    pub label: String,
    pub episodes: usize,
    /// Episodes that could not run (counted as failures).
    pub errors: usize,
    #[serde(with = "float::scalar")]
    pub success_rate: f64,
    #[serde(with = "float::scalar")]
    pub spl: f64,
    /// Mean distance to goal (m): geodesic to the nearest view point where the episode ended
    /// (Habitat's `distance_to_goal`), over the episodes with a finite one.
    #[serde(with = "float::scalar")]
    pub dts: f64,
    /// The same over the failures: DTS (f).
    #[serde(with = "float::scalar")]
    pub dts_failures: f64,
    /// Mean horizontal distance (m) to the nearest goal box over the failures: the paper's
    /// DTS (f) ("the distance between the robot's stopping position and the object").
    #[serde(default = "nan", with = "float::scalar")]
    pub dto_failures: f64,
    /// How many episodes each mean above averages: those with a finite distance (an episode
    /// whose goal is out of reach has none). The failures are `failures`.
    #[serde(default)]
    pub averaged: Averaged,
    /// Share of episodes that escaped (each record says by which rule: left the start room,
    /// or ended beyond the escape radius).
    #[serde(with = "float::scalar")]
    pub escape_rate: f64,
    #[serde(with = "float::scalar")]
    pub mean_steps: f64,
    /// Of the mean steps, the turns spent capturing panoramas.
    #[serde(default = "nan", with = "float::scalar")]
    pub mean_capture_turns: f64,
    pub model_calls: usize,
    pub prompt_tokens: u64,
    pub completion_tokens: u64,
    /// Sum of the episodes' wall times (s).
    #[serde(with = "float::scalar")]
    pub wall_seconds: f64,
    /// The parser backends of the row's records (`"ground-truth"`, `"mllm:<model>"`), " + "
    /// between several.
    #[serde(default)]
    pub parser: String,
    /// The decider backends ("heuristic (...)", the hand-written planner; `"llm:<model>"`).
    #[serde(default)]
    pub decider: String,
    /// Some record's parser or decider is the simulator's ground truth (GROUND TRUTH).
    #[serde(default)]
    pub ground_truth: bool,
    /// The records' model failure counts, summed.
    #[serde(default)]
    pub model_failures: ModelFailureCounts,
}

/// The episodes behind [`SummaryRow`]'s distance means.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Averaged {
    /// Episodes with a finite distance to goal (of `episodes`): DTS.
    pub dts: usize,
    /// Failures, and of them those with a finite distance to goal (DTS (f)) and to the object
    /// (DTO (f)).
    pub failures: usize,
    pub dts_failures: usize,
    pub dto_failures: usize,
}

fn nan() -> f64 {
    f64::NAN
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    if n == 0 {
        f64::NAN
    } else {
        s / n as f64
    }
}

/// The mean of the finite values of `v`, and how many there are.
fn mean_of_finite(v: impl Iterator<Item = Option<f32>>) -> (f64, usize) {
    let x: Vec<f64> = finite(v).collect();
    (mean(x.iter().copied()), x.len())
}

/// The finite values of `v`, as f64.
fn finite(v: impl Iterator<Item = Option<f32>>) -> impl Iterator<Item = f64> {
    v.flatten().filter(|x| x.is_finite()).map(f64::from)
}

/// The protocols of `records`, described: one line when they agree, each with its count when
/// they do not (a table over mixed protocols says so).
pub fn protocol_of(records: &[&EpisodeRecord]) -> String {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    for r in records {
        let d = r
            .protocol
            .map(|p| p.describe())
            .unwrap_or_else(|| "unknown (results written before protocols were recorded)".into());
        *seen.entry(d).or_default() += 1;
    }
    match seen.len() {
        0 => "none (no episodes)".into(),
        1 => seen.into_keys().next().unwrap_or_default(),
        _ => format!(
            "MIXED: {}",
            seen.iter()
                .map(|(d, n)| format!("{n} episodes {d}"))
                .collect::<Vec<_>>()
                .join("; ")
        ),
    }
}

/// What the records' navigable surfaces were made from, with counts: "built from the scene
/// (24 episodes)", or each kind with its count when they differ (a record of an episode that
/// did not reach its scene has none).
pub fn surface_of(records: &[&EpisodeRecord]) -> String {
    let mut seen: BTreeMap<&str, usize> = BTreeMap::new();
    for r in records {
        let kind = match &r.surface {
            Some(panonav_sim::NavMeshOrigin::Built) => "built from the scene",
            Some(panonav_sim::NavMeshOrigin::File { .. }) => "the scene's .navmesh",
            Some(panonav_sim::NavMeshOrigin::Recast { .. }) => "a Recast navmesh built at load",
            None => "none (the scene did not load, or written before surfaces were recorded)",
        };
        *seen.entry(kind).or_default() += 1;
    }
    seen.iter()
        .map(|(k, n)| format!("{k} ({n} episodes)"))
        .collect::<Vec<_>>()
        .join("; ")
}

/// The row of `records` (already deduplicated).
pub fn row(label: &str, records: &[&EpisodeRecord]) -> SummaryRow {
    let n = records.len();
    let rate = |f: &dyn Fn(&EpisodeRecord) -> bool| {
        if n == 0 {
            f64::NAN
        } else {
            records.iter().filter(|r| f(r)).count() as f64 / n as f64
        }
    };
    let failures: Vec<&EpisodeRecord> = records.iter().copied().filter(|r| !r.success).collect();
    let dts = mean_of_finite(records.iter().map(|r| r.distance_to_goal));
    let dts_failures = mean_of_finite(failures.iter().map(|r| r.distance_to_goal));
    let dto_failures = mean_of_finite(failures.iter().map(|r| r.distance_to_object));
    SummaryRow {
        label: label.to_string(),
        episodes: n,
        errors: records.iter().filter(|r| r.error.is_some()).count(),
        success_rate: rate(&|r| r.success),
        spl: mean(records.iter().map(|r| r.spl as f64)),
        dts: dts.0,
        dts_failures: dts_failures.0,
        dto_failures: dto_failures.0,
        averaged: Averaged {
            dts: dts.1,
            failures: failures.len(),
            dts_failures: dts_failures.1,
            dto_failures: dto_failures.1,
        },
        escape_rate: rate(&|r| r.escaped),
        mean_steps: mean(records.iter().map(|r| r.steps as f64)),
        mean_capture_turns: mean(records.iter().map(|r| r.capture_turns as f64)),
        model_calls: records.iter().map(|r| r.model_calls).sum(),
        prompt_tokens: records.iter().map(|r| r.prompt_tokens).sum(),
        completion_tokens: records.iter().map(|r| r.completion_tokens).sum(),
        wall_seconds: records.iter().map(|r| r.wall_seconds).sum(),
        parser: distinct(records.iter().map(|r| r.parser.as_str())),
        decider: distinct(records.iter().map(|r| r.decider.as_str())),
        ground_truth: records
            .iter()
            .any(|r| is_ground_truth(&r.parser) || is_ground_truth(&r.decider)),
        model_failures: records
            .iter()
            .fold(ModelFailureCounts::default(), |mut c, r| {
                c.add(&r.model_failures);
                c
            }),
    }
}

/// A results table: the overall row, then one row per group.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Summary {
    /// The success protocol of the records ([`protocol_of`]).
    #[serde(default)]
    pub protocol: String,
    /// What the navigable surfaces of the records were made from ([`surface_of`]).
    #[serde(default)]
    pub surface: String,
    /// What the rows after the first are grouped by ("category", "variant").
    pub grouped_by: String,
    pub overall: SummaryRow,
    pub rows: Vec<SummaryRow>,
}

/// Summarises records grouped by `key` (the last record of each episode run counts).
pub fn summarize_by(
    records: &[EpisodeRecord],
    grouped_by: &str,
    key: impl Fn(&EpisodeRecord) -> String,
) -> Summary {
    let recs = dedup(records);
    let all: Vec<&EpisodeRecord> = recs.iter().collect();
    let mut groups: BTreeMap<String, Vec<&EpisodeRecord>> = BTreeMap::new();
    for r in &recs {
        groups.entry(key(r)).or_default().push(r);
    }
    Summary {
        protocol: protocol_of(&all),
        surface: surface_of(&all),
        grouped_by: grouped_by.to_string(),
        overall: row("all", &all),
        rows: groups.iter().map(|(k, v)| row(k, v)).collect(),
    }
}

/// Overall and per category.
pub fn summarize(records: &[EpisodeRecord]) -> Summary {
    summarize_by(records, "category", |r| r.category.clone())
}

/// A CSV field: quoted, quotes doubled (RFC 4180).
fn csv_field(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

fn pct(x: f64) -> String {
    if x.is_nan() {
        "–".into()
    } else {
        format!("{:.1}", 100.0 * x)
    }
}

/// Each of the " + "-joined backends of a row as [`backend_label`] prints it.
fn labels(backends: &str) -> String {
    if backends.is_empty() {
        return "–".into();
    }
    backends
        .split(" + ")
        .map(backend_label)
        .collect::<Vec<_>>()
        .join(" + ")
        .replace('|', "/")
}

fn metres(x: f64) -> String {
    if x.is_nan() {
        "–".into()
    } else {
        format!("{x:.2}")
    }
}

/// A mean distance, and "(n of m)" when it averages fewer than all `of` episodes it is over
/// (the others have no finite distance): an unreachable goal does not vanish from the column.
fn averaged(mean: f64, over: usize, of: usize) -> String {
    if over == of {
        metres(mean)
    } else {
        format!("{} ({over} of {of})", metres(mean))
    }
}

impl Summary {
    /// All rows, the overall one first.
    pub fn all_rows(&self) -> Vec<&SummaryRow> {
        std::iter::once(&self.overall).chain(&self.rows).collect()
    }

    /// A Markdown table, the protocol above it, then a line marking GROUND TRUTH when a row
    /// has it. DTS is Habitat's distance to goal (geodesic to the nearest view point), DTO the
    /// paper's distance to the object.
    pub fn to_markdown(&self) -> String {
        let mut s = format!(
            "Success protocol: {}\nNavigable surface: {}\n\n| {} | episodes | SR (%) | SPL (%) | DTS (m) | DTS (f) (m) | DTO (f) (m) | ER (%) | mean steps (capture turns) | model calls | failed calls | repaired answers | parse fallbacks | decision fallbacks | tokens (prompt/completion) | wall (s) | parser | decider |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|---|\n",
            self.protocol, self.surface, self.grouped_by
        );
        for r in self.all_rows() {
            let f = &r.model_failures;
            s += &format!(
                "| {}{} | {} | {} | {} | {} | {} | {} | {} | {:.1} ({:.1}) | {} | {} | {} | {} | {} | {}/{} | {:.1} | {} | {} |\n",
                r.label,
                if r.errors > 0 {
                    format!(" ({} errors)", r.errors)
                } else {
                    String::new()
                },
                r.episodes,
                pct(r.success_rate),
                pct(r.spl),
                averaged(r.dts, r.averaged.dts, r.episodes),
                averaged(r.dts_failures, r.averaged.dts_failures, r.averaged.failures),
                averaged(r.dto_failures, r.averaged.dto_failures, r.averaged.failures),
                pct(r.escape_rate),
                r.mean_steps,
                r.mean_capture_turns,
                r.model_calls,
                f.failed_calls,
                f.repaired_answers,
                f.parse_fallbacks,
                f.decision_fallbacks,
                r.prompt_tokens,
                r.completion_tokens,
                r.wall_seconds,
                labels(&r.parser),
                labels(&r.decider),
            );
        }
        if self.all_rows().iter().any(|r| r.ground_truth) {
            s += "\nGROUND TRUTH: the parser reads the simulator's annotations (visible objects, \
                  depths, rooms), not the images; these figures measure the navigation loop, \
                  not a model.\n";
        }
        s
    }

    /// CSV with a header line.
    pub fn to_csv(&self) -> String {
        let mut s = format!("{},episodes,errors,success_rate,spl,dts,dts_failures,dto_failures,escape_rate,mean_steps,mean_capture_turns,model_calls,prompt_tokens,completion_tokens,wall_seconds,failed_calls,repaired_answers,retried_calls,parse_fallbacks,unavailable_views,missing_summaries,decision_fallbacks,parser,decider,ground_truth,protocol,failures,dts_over,dts_failures_over,dto_failures_over\n", self.grouped_by);
        for r in self.all_rows() {
            let f = &r.model_failures;
            s += &format!(
                "{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4},{:.2},{:.2},{},{},{},{:.2},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}\n",
                csv_field(&r.label),
                r.episodes,
                r.errors,
                r.success_rate,
                r.spl,
                r.dts,
                r.dts_failures,
                r.dto_failures,
                r.escape_rate,
                r.mean_steps,
                r.mean_capture_turns,
                r.model_calls,
                r.prompt_tokens,
                r.completion_tokens,
                r.wall_seconds,
                f.failed_calls,
                f.repaired_answers,
                f.retried_calls,
                f.parse_fallbacks,
                f.unavailable_views,
                f.missing_summaries,
                f.decision_fallbacks,
                csv_field(&r.parser),
                csv_field(&r.decider),
                r.ground_truth,
                csv_field(&self.protocol),
                r.averaged.failures,
                r.averaged.dts,
                r.averaged.dts_failures,
                r.averaged.dto_failures,
            );
        }
        s
    }

    /// Writes `NAME.json` and `NAME.csv` into `dir`.
    pub fn write(&self, dir: &std::path::Path, name: &str) -> std::io::Result<()> {
        std::fs::create_dir_all(dir)?;
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(dir.join(format!("{name}.json")), json)?;
        std::fs::write(dir.join(format!("{name}.csv")), self.to_csv())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_with_nan_cells_reads_back() {
        let s = summarize(&[]);
        assert!(s.overall.success_rate.is_nan());
        let json = serde_json::to_string(&s).unwrap();
        assert!(json.contains("\"success_rate\":\"NaN\""), "{json}");
        let back: Summary = serde_json::from_str(&json).unwrap();
        assert!(back.overall.success_rate.is_nan() && back.overall.dts.is_nan());
    }

    #[test]
    fn a_distance_column_says_how_many_episodes_it_averages() {
        use crate::eval::record::tests::record;
        let (mut far, mut lost) = (record("a"), record("b"));
        far.distance_to_goal = Some(3.0);
        // a goal out of reach: no finite distance to goal
        lost.distance_to_goal = None;
        let s = summarize(&[far.clone(), lost]);
        assert_eq!(s.overall.averaged.dts, 1);
        assert_eq!(s.overall.averaged.failures, 2);
        let table = s.to_markdown();
        assert!(
            table.contains("| 3.00 (1 of 2) | 3.00 (1 of 2) | 2.00 |"),
            "{table}"
        );
        // all finite: no count
        let table = summarize(&[far]).to_markdown();
        assert!(table.contains("| 3.00 | 3.00 | 2.00 |"), "{table}");
    }

    #[test]
    fn csv_fields_double_their_quotes() {
        assert_eq!(
            csv_field(r#"3 "views", forward"#),
            r#""3 ""views"", forward""#
        );
        let mut s = summarize(&[]);
        s.overall.label = "a \"b\", c".into();
        let line = s.to_csv().lines().nth(1).unwrap().to_string();
        assert!(line.starts_with(r#""a ""b"", c","#), "{line}");
    }
}
