//! What `run` and `eval` print: the episode's setup and summary, the evaluation's progress
//! (a bar on a terminal, plain lines otherwise).

use panonav_agent::episode::EpisodeReport;
use panonav_agent::eval::{backend_label, EvalProgress, SuiteObserver, Variant};
use panonav_agent::job::PreparedEpisode;
use panonav_agent::setup::Backends;

/// The setup of an episode, on stderr, before it runs.
pub fn episode_setup(ep: &PreparedEpisode, target: &str, backends: &Backends) {
    let (scene, start) = (&ep.scene, &ep.start);
    eprintln!(
        "scene    {} ({} triangles)",
        scene.source.display(),
        scene.triangle_count()
    );
    eprintln!(
        "target   {}   start ({:.2}, {:.2}) yaw {:.0}°   shortest path {:.2} m",
        target,
        start.position.x,
        start.position.z,
        start.yaw.to_degrees(),
        ep.sim.metrics().shortest_path
    );
    eprintln!("surface  {}", ep.sim.surface);
    eprintln!(
        "protocol {} ({} view points)",
        ep.criterion.describe(),
        ep.sim.goal().map(|g| g.view_points.len()).unwrap_or(0)
    );
    eprintln!(
        "parser   {}{}",
        ep.parts.parser.name(),
        if backends.mllm.is_none() {
            "  [offline default: GROUND TRUTH from the simulator, not a model]"
        } else {
            ""
        }
    );
    eprintln!("decider  {}", backend_label(&ep.parts.decider.name()));
    eprintln!("renderer {}", ep.renderer.adapter_description());
}

/// The summary of an episode, on stdout.
pub fn episode_report(report: &EpisodeReport) {
    let m = &report.metrics;
    println!(
        "protocol             {}",
        report
            .protocol
            .map(|p| p.describe())
            .unwrap_or_else(|| "none (no goal)".into())
    );
    println!("success              {}", m.success);
    println!("spl                  {:.3}", m.spl);
    println!(
        "distance to goal     {:.2} m (geodesic to the nearest view point; to the object {:.2} m)",
        m.distance_to_goal, m.distance_to_object
    );
    println!(
        "steps                {} ({} decisions, {} fallbacks, {} collisions)",
        m.steps, report.decisions, report.fallbacks, m.collisions
    );
    println!("model failures       {}", report.model_failures);
    println!(
        "path length          {:.2} m (shortest {:.2} m)",
        m.path_length, m.shortest_path
    );
    println!(
        "wall time            {:.2} s ({:.2} s in {} model calls)",
        report.wall_seconds, report.model_seconds, report.model_calls
    );
    println!(
        "backends             parser: {}; decider: {}",
        backend_label(&report.parser),
        backend_label(&report.decider)
    );
    if report.interrupted {
        println!("interrupted          yes (a signal): the figures are for the steps so far");
    }
}

/// Seconds as `1m05s` or `2h03m`.
pub fn fmt_secs(s: f64) -> String {
    if !s.is_finite() {
        return "?".into();
    }
    let s = s.round() as u64;
    if s >= 3600 {
        format!("{}h{:02}m", s / 3600, (s % 3600) / 60)
    } else {
        format!("{}m{:02}s", s / 60, s % 60)
    }
}

/// One progress line of an evaluation after an episode of configuration `label` (where
/// stderr is not a terminal).
pub fn progress_line(label: &str, p: &EvalProgress) -> String {
    format!(
        "[{label}] {}/{} ({:.0}%)  {}",
        p.done,
        p.total,
        100.0 * p.done as f64 / p.total.max(1) as f64,
        progress_stats(p)
    )
}

/// The running figures of an evaluation: SR, SPL, times and the last episode.
pub fn progress_stats(p: &EvalProgress) -> String {
    let f = &p.last.model_failures;
    let failures = if f.failed_calls + f.parse_fallbacks + f.decision_fallbacks > 0 {
        format!(
            " ({} failed calls, {} parse / {} decision fallbacks)",
            f.failed_calls, f.parse_fallbacks, f.decision_fallbacks
        )
    } else {
        String::new()
    };
    format!(
        "SR {:.1}%  SPL {:.1}%  elapsed {}  ETA {}  last {} {}{failures}",
        100.0 * p.success_rate,
        100.0 * p.spl,
        fmt_secs(p.elapsed_seconds),
        fmt_secs(p.eta_seconds),
        p.last.episode_id,
        match (&p.last.error, p.last.success) {
            (Some(e), _) => format!("ERROR {e}"),
            (None, true) => "success".into(),
            (None, false) => "failure".into(),
        }
    )
}

/// The progress of `eval`: a bar per configuration on a terminal (indicatif), else one plain
/// line per episode.
pub struct EvalLines {
    quiet: bool,
    tty: bool,
    bar: std::sync::Mutex<Option<indicatif::ProgressBar>>,
}

impl EvalLines {
    pub fn new(quiet: bool) -> Self {
        use std::io::IsTerminal;
        Self {
            quiet,
            tty: std::io::stderr().is_terminal(),
            bar: std::sync::Mutex::new(None),
        }
    }

    fn bar(&self) -> std::sync::MutexGuard<'_, Option<indicatif::ProgressBar>> {
        self.bar.lock().unwrap_or_else(|e| e.into_inner())
    }
}

impl SuiteObserver for EvalLines {
    fn skipped(&self, v: &Variant, why: &str) {
        eprintln!("skipping '{}': {why}", v.label);
    }
    fn progress(&self, v: &Variant, p: &EvalProgress) {
        if self.quiet {
            return;
        }
        if !self.tty {
            eprintln!("{}", progress_line(&v.label, p));
            return;
        }
        let mut bar = self.bar();
        let bar = bar.get_or_insert_with(|| {
            let style = indicatif::ProgressStyle::with_template(
                "[{prefix}] {bar:24} {pos}/{len} ({percent}%)  {wide_msg}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
            indicatif::ProgressBar::new(p.total as u64)
                .with_style(style)
                .with_prefix(v.label.clone())
        });
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
        bar.set_message(progress_stats(p));
    }
    fn finished(&self, _: &Variant, _: &[panonav_agent::eval::EpisodeRecord]) {
        if let Some(bar) = self.bar().take() {
            bar.finish();
        }
    }
}
