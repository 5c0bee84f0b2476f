//! An evaluation as `panonav eval` and `panonav.evaluate` run it: base options, ablation
//! presets and the Deadlock Avoidance Test (the memory ablation, 10 repeats unless given), one
//! [`run_eval_locked`] per variant under one lock, then the summaries; and merging shards.

use super::ablation::{variants, Ablation, Variant};
use super::lock::ResultsLock;
use super::record::{dedup, read_results, EpisodeRecord, ResultsWriter};
use super::run::{run_eval_locked, EvalError, EvalOptions, EvalProgress};
use super::summary::{summarize, summarize_by, Summary};
use crate::defaults;
use crate::setup::Backends;
use crate::stop::StopSignal;
use panonav_sim::episodes::EpisodeSet;
use std::path::{Path, PathBuf};

/// What an evaluation of several variants tells its caller as it goes. Every method does
/// nothing by default.
pub trait SuiteObserver: Sync {
    /// A variant that cannot run with the backends (no records for it).
    fn skipped(&self, _variant: &Variant, _why: &str) {}
    /// A variant's episodes start.
    fn started(&self, _variant: &Variant) {}
    /// After each episode of `variant`.
    fn progress(&self, _variant: &Variant, _progress: &EvalProgress) {}
    /// A variant's episodes are done (or stopped).
    fn finished(&self, _variant: &Variant, _records: &[EpisodeRecord]) {}
}

/// An observer that is told nothing.
impl SuiteObserver for () {}

/// Base options, ablations and the Deadlock Avoidance Test.
#[derive(Debug, Clone)]
pub struct EvalSuite {
    /// The options of every variant; `base.run` is the full method's, `base.variant` labels
    /// the evaluation without ablations.
    pub base: EvalOptions,
    pub ablations: Vec<Ablation>,
    /// The Deadlock Avoidance Test: memory on vs off.
    pub deadlock_test: bool,
}

impl EvalSuite {
    /// The suite with `repeats` runs per episode; `None`: 1, or the Deadlock Avoidance Test's
    /// [`defaults::DEADLOCK_REPEATS`].
    pub fn new(
        mut base: EvalOptions,
        ablations: Vec<Ablation>,
        deadlock_test: bool,
        repeats: Option<usize>,
    ) -> Self {
        base.repeats = repeats.unwrap_or(if deadlock_test {
            defaults::DEADLOCK_REPEATS
        } else {
            defaults::REPEATS
        });
        Self {
            base,
            ablations,
            deadlock_test,
        }
    }

    /// The ablations run: the given ones, and memory for the Deadlock Avoidance Test.
    pub fn ablations(&self) -> Vec<Ablation> {
        let mut a = self.ablations.clone();
        if self.deadlock_test && !a.contains(&Ablation::Memory) {
            a.push(Ablation::Memory);
        }
        a
    }

    /// The configurations evaluated: the base one alone, or the full method and one per
    /// ablation.
    pub fn variants(&self, backends: &Backends) -> Vec<Variant> {
        let ablations = self.ablations();
        if ablations.is_empty() {
            vec![Variant {
                label: self.base.variant.clone(),
                options: self.base.run.clone(),
                unavailable: None,
            }]
        } else {
            variants(&ablations, &self.base.run, backends)
        }
    }

    /// Runs every available variant under `lock` (on `base.out_dir`); returns the records
    /// written in this run. Stops after the variant during which `stop` asked.
    pub fn run_locked(
        &self,
        set: &EpisodeSet,
        backends: &Backends,
        stop: &dyn StopSignal,
        lock: &ResultsLock,
        observer: &dyn SuiteObserver,
    ) -> Result<Vec<EpisodeRecord>, EvalError> {
        self.base.validate()?;
        let mut all = Vec::new();
        for v in &self.variants(backends) {
            if let Some(why) = &v.unavailable {
                observer.skipped(v, why);
                continue;
            }
            let opts = EvalOptions {
                run: v.options.clone(),
                variant: v.label.clone(),
                ..self.base.clone()
            };
            observer.started(v);
            let progress = |p: &EvalProgress| observer.progress(v, p);
            let records = run_eval_locked(set, &opts, backends, stop, &progress, lock)?;
            observer.finished(v, &records);
            all.extend(records);
            if stop.stop_requested() {
                break;
            }
        }
        Ok(all)
    }

    /// [`Self::run_locked`] under a lock taken now.
    pub fn run(
        &self,
        set: &EpisodeSet,
        backends: &Backends,
        stop: &dyn StopSignal,
        observer: &dyn SuiteObserver,
    ) -> Result<Vec<EpisodeRecord>, EvalError> {
        // before the lock creates the folder: bad options leave nothing behind
        self.base.validate()?;
        let lock = ResultsLock::acquire(&self.base.out_dir)?;
        self.run_locked(set, backends, stop, &lock, observer)
    }

    /// The summaries of every record in the results file (this run's and resumed ones),
    /// written as `summary.{json,csv}` and, with ablations, `summary_by_configuration`.
    pub fn summarize(&self) -> Result<SuiteSummary, EvalError> {
        let dir = &self.base.out_dir;
        let records = dedup(&read_results(&self.base.results_path())?);
        let summary = summarize(&records);
        write_summary(&summary, dir, "summary")?;
        let by_configuration = if self.ablations().is_empty() {
            None
        } else {
            let s = summarize_by(&records, "configuration", |r| r.variant.clone());
            write_summary(&s, dir, "summary_by_configuration")?;
            Some(s)
        };
        Ok(SuiteSummary {
            records: records.len(),
            summary,
            by_configuration,
        })
    }
}

/// The summaries an evaluation wrote.
#[derive(Debug, Clone)]
pub struct SuiteSummary {
    /// Records summarised (one per configuration, episode and repeat).
    pub records: usize,
    pub summary: Summary,
    /// Per configuration, with ablations.
    pub by_configuration: Option<Summary>,
}

fn write_summary(s: &Summary, dir: &Path, name: &str) -> Result<(), EvalError> {
    s.write(dir, name).map_err(|source| EvalError::Write {
        path: dir.join(name),
        source,
    })
}

/// What [`merge_into`] wrote.
#[derive(Debug, Clone)]
pub struct MergeOutcome {
    pub records: Vec<EpisodeRecord>,
    pub summary: Summary,
    /// The merged `results.jsonl`.
    pub path: PathBuf,
}

/// Merges the results of shards (files or folders) into the empty folder `output`: its
/// `results.jsonl` and summary. No evaluation may write into `output` meanwhile (its lock is
/// held).
pub fn merge_into(inputs: &[PathBuf], output: &Path) -> Result<MergeOutcome, EvalError> {
    let records = super::merge_results(inputs)?;
    let _lock = ResultsLock::acquire(output)?;
    let path = output.join("results.jsonl");
    if path.exists() {
        return Err(EvalError::NotEmpty { path });
    }
    let mut w = ResultsWriter::append(&path)?;
    for r in &records {
        w.write(r)?;
    }
    let summary = summarize(&records);
    write_summary(&summary, output, "summary")?;
    Ok(MergeOutcome {
        records,
        summary,
        path,
    })
}
