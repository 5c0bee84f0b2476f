//! Evaluation at benchmark scale: run an episode set (native or Habitat format) with any
//! backend, one JSONL record per episode, resume, worker threads, shards and merging, summary
//! tables (overall and per category: SR, SPL, DTS, escape rate, steps, model calls, tokens,
//! time), ablation presets and the Deadlock Avoidance Test, and a Markdown report.

pub mod ablation;
pub mod lock;
pub mod record;
pub mod report;
pub mod run;
mod scene_cache;
pub mod suite;
pub mod summary;

pub use ablation::{variants, Ablation, Variant};
pub use lock::{LockError, LockHolder, ResultsLock};
pub use record::{
    dedup, read_results, read_results_checked, results_files, EpisodeRecord, ResultsError,
    ResultsWriter, SkippedLine,
};
pub use report::{write_report, ReportError, ReportSummary};
pub use run::{run_eval, run_eval_locked, EvalError, EvalOptions, EvalProgress, Shard};
pub use suite::{merge_into, EvalSuite, MergeOutcome, SuiteObserver, SuiteSummary};
pub use summary::{
    backend_label, is_ground_truth, is_heuristic, protocol_of, summarize, summarize_by, Summary,
    SummaryRow,
};

/// Merges the records of several results files or folders (shards) into one list, the last
/// record of each (configuration, episode, repeat) winning. Every input must exist and hold a
/// results file: a mistyped shard folder is an error, not a silently smaller merge.
pub fn merge_results(paths: &[std::path::PathBuf]) -> Result<Vec<EpisodeRecord>, ResultsError> {
    let mut all = Vec::new();
    for p in paths {
        if results_files(p)?.is_empty() {
            return Err(ResultsError::NoResults { path: p.clone() });
        }
        all.extend(read_results(p)?);
    }
    Ok(dedup(&all))
}
