//! `panonav eval report`: a Markdown report of a results folder: the overall and per-category
//! table of each configuration, the ablation table (configurations side by side), the
//! Deadlock Avoidance Test table when deceptive episodes are present, and a top-down
//! trajectory figure per episode (the plot of `panonav plot`, drawn from the records: path,
//! numbered decision points, start and end, the target's boxes and goal region, the other
//! objects) and a grid of those figures per configuration (`trajectories/<config>/grid.png`).

use super::record::{dedup, file_stem, read_results, EpisodeRecord, ResultsError};
use super::summary::{
    backend_label, is_ground_truth, is_heuristic, protocol_of, summarize, summarize_by,
};
use crate::mcap_log::read_log;
use crate::plot::{
    draw_plot, figure_grid, rebuilt_simulator, scene_of, GoalMarks, GridCell, PlotGoal, PlotStyle,
};
use panonav_sim::{Embodiment, Simulator};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(transparent)]
    Results(#[from] ResultsError),
    #[error("no results under {0}: run `panonav eval` first")]
    Empty(PathBuf),
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: panonav_sim::BoxError,
    },
}

/// Columns of a configuration's figure grid, and the side (px) of each cell.
pub const GRID_COLUMNS: usize = 4;
pub const GRID_CELL: u32 = 360;

/// Tags of the Deadlock Avoidance Test's episodes.
pub const DEADLOCK_TAGS: &[&str] = &["deceptive-room", "boundary"];

/// What the report wrote.
#[derive(Debug, Clone)]
pub struct ReportSummary {
    pub records: usize,
    pub figures: usize,
    pub markdown: String,
}

/// Writes the report of the results below `results` to `out_md`, figures into
/// `out_md`'s folder under `trajectories/`.
pub fn write_report(results: &Path, out_md: &Path) -> Result<ReportSummary, ReportError> {
    let records = dedup(&read_results(results)?);
    if records.is_empty() {
        return Err(ReportError::Empty(results.to_path_buf()));
    }
    let werr = |path: &Path, source: panonav_sim::BoxError| ReportError::Write {
        path: path.to_path_buf(),
        source,
    };
    let base = out_md.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut variants: Vec<String> = Vec::new();
    for r in &records {
        if !variants.contains(&r.variant) {
            variants.push(r.variant.clone());
        }
    }
    let mut md = report_header(&records, results, &variants);
    md += &report_tables(&records, &variants);
    // figures: one per episode and configuration (the first repeat), and a grid of them per
    // configuration
    md += "## Trajectories\n\n";
    md += "Each figure: the navigable floor (light) and obstacles (dark); orange: path; green \
           disk: start; purple X: end; blue: decision points, numbered in order; red boxes: \
           the target's objects; cyan: the goal region (its view points); brown boxes: the \
           scene's other objects with their categories. A figure's view points are the \
           episode's own when its log was written (`--logs`), else computed again from the \
           scene (the caption says so).\n\n";
    let mut sims: Sims = BTreeMap::new();
    let mut goals: Goals = BTreeMap::new();
    let mut figures = 0;
    let dir = base.join("trajectories");
    let mut cells: BTreeMap<String, Vec<GridCell>> = BTreeMap::new();
    let mut details = String::new();
    for r in records.iter().filter(|r| r.repeat == 0) {
        if let Some(e) = &r.error {
            details += &format!(
                "- {} ({}): could not run, no figure: {}\n",
                r.episode_id,
                r.variant,
                e.replace('\n', " ")
            );
            continue;
        }
        let (img, goal) = match episode_figure(r, &mut sims, &mut goals) {
            Ok(f) => f,
            Err(why) => {
                details += &why;
                continue;
            }
        };
        let vdir = dir.join(file_stem(&r.variant));
        std::fs::create_dir_all(&vdir).map_err(|e| werr(&vdir, e.into()))?;
        let png = vdir.join(format!("{}.png", file_stem(&r.episode_id)));
        img.save_with_format(&png, image::ImageFormat::Png)
            .map_err(|e| werr(&png, e.into()))?;
        figures += 1;
        cells.entry(r.variant.clone()).or_default().push(GridCell {
            image: img,
            caption: format!(
                "{} {} SPL {:.2}",
                r.episode_id,
                if r.success { "S" } else { "F" },
                r.spl
            ),
            colour: if r.success {
                image::Rgb([0, 130, 0])
            } else {
                image::Rgb([200, 0, 0])
            },
        });
        let rel = png
            .strip_prefix(&base)
            .unwrap_or(&png)
            .display()
            .to_string();
        details += &format!(
            "### {} — {} ({})\n\n{} · SPL {:.2} · {} steps · DTS {} · {} view points{}\n\n![{}]({})\n\n",
            r.episode_id,
            r.category,
            r.variant,
            if r.success { "success" } else { "failure" },
            r.spl,
            r.steps,
            r.distance_to_goal
                .map(|d| format!("{d:.2} m"))
                .unwrap_or_else(|| "–".into()),
            goal.view_points.len(),
            if goal.view_point_source == "recomputed" {
                " (computed again from the scene)"
            } else {
                ""
            },
            r.episode_id,
            rel
        );
    }
    for v in &variants {
        let Some(cs) = cells.get(v) else { continue };
        let grid = figure_grid(cs, GRID_COLUMNS, GRID_CELL, GRID_CELL);
        let vdir = dir.join(file_stem(v));
        let png = vdir.join("grid.png");
        grid.save_with_format(&png, image::ImageFormat::Png)
            .map_err(|e| werr(&png, e.into()))?;
        let rel = png
            .strip_prefix(&base)
            .unwrap_or(&png)
            .display()
            .to_string();
        md += &format!(
            "### Figure grid: {v}\n\n{} episodes (first repeat); caption: episode, S(uccess) or \
             F(ailure), SPL.\n\n![figure grid, {v}]({rel})\n\n",
            cs.len()
        );
    }
    md += &details;
    std::fs::write(out_md, &md).map_err(|e| werr(out_md, e.into()))?;
    Ok(ReportSummary {
        records: records.len(),
        figures,
        markdown: md,
    })
}

/// The report's opening: what was evaluated, under which protocol, the columns, the ground-truth
/// label where it applies, and the model failures.
fn report_header(records: &[EpisodeRecord], results: &Path, variants: &[String]) -> String {
    let mut md = String::from("# PanoNav evaluation report\n\n");
    md += &format!(
        "{} episode runs from `{}`; configurations: {}. Backends: {}.\n\n",
        records.len(),
        results.display(),
        variants.join(", "),
        backends_line(records)
    );
    let all: Vec<&EpisodeRecord> = records.iter().collect();
    md += &format!("Success protocol: {}.\n\n", protocol_of(&all));
    md += "SR and SPL in %; DTS is the distance to goal (Habitat's `distance_to_goal`: geodesic \
           from where the episode ended to the nearest view point, m), DTS (f) its mean over \
           failures, DTO (f) the paper's distance to the object (horizontal, to the nearest \
           goal box) over failures; ER is the escape rate: an escape is unsuccessful if the \
           agent ends in the annotated room it started in, or, where the start is in no \
           annotated room, within the escape radius of its start";
    if let Some(r) = records.first() {
        md += &format!(" ({:.1} m here)", r.escape_radius);
    }
    md += ".\n\n";
    if records
        .iter()
        .any(|r| is_ground_truth(&r.parser) || is_ground_truth(&r.decider))
    {
        md += "**GROUND TRUTH: the parser is the simulator's ground truth** (the offline \
               default's, or chosen): it reads the simulator's annotations, not the images, so \
               these figures measure the navigation loop, not a model";
        if records
            .iter()
            .any(|r| is_ground_truth(&r.parser) && !is_heuristic(&r.decider))
        {
            md += ", even where a model decides";
        }
        md += ".\n\n";
    }
    let failures = summarize(records).overall;
    let f = &failures.model_failures;
    if failures.model_calls > 0 || f.decision_fallbacks > 0 || f.parse_fallbacks > 0 {
        md += &format!(
            "Model failures in {} model calls: {f}.\n\n",
            failures.model_calls
        );
    }
    md
}

/// The tables: per configuration (an ablation), the Deadlock Avoidance Test's episodes, and
/// each configuration by category.
fn report_tables(records: &[EpisodeRecord], variants: &[String]) -> String {
    let mut md = String::new();
    if variants.len() > 1 {
        md += "## Configurations (ablation)\n\n";
        md += &summarize_by(records, "configuration", |r| r.variant.clone()).to_markdown();
        md += "\n";
    }
    let deadlock: Vec<EpisodeRecord> = records
        .iter()
        .filter(|r| r.tags.iter().any(|t| DEADLOCK_TAGS.contains(&t.as_str())))
        .cloned()
        .collect();
    if !deadlock.is_empty() {
        md += "## Deadlock Avoidance Test\n\n";
        md += &format!(
            "{} deceptive episode runs (tags: {}).\n\n",
            deadlock.len(),
            DEADLOCK_TAGS.join(", ")
        );
        md += &summarize_by(&deadlock, "configuration", |r| r.variant.clone()).to_markdown();
        md += "\n";
    }
    for v in variants {
        let recs: Vec<EpisodeRecord> = records
            .iter()
            .filter(|r| &r.variant == v)
            .cloned()
            .collect();
        md += &format!("## {v}: by category\n\n");
        md += &summarize(&recs).to_markdown();
        md += "\n";
    }
    md
}

/// Simulators by scene, and computed goals by scene and category, shared by the figures.
type Sims = BTreeMap<String, Option<Simulator>>;
type Goals = BTreeMap<(String, String), Option<PlotGoal>>;

/// The figure of one record and the goal it shows (the episode's own from its log, else the
/// category's computed again); a line for the report when there can be none.
fn episode_figure(
    r: &EpisodeRecord,
    sims: &mut Sims,
    goals: &mut Goals,
) -> Result<(image::RgbImage, PlotGoal), String> {
    let sim = sims.entry(r.scene.clone()).or_insert_with(|| {
        let scene = scene_of(&r.scene, false).ok()?;
        rebuilt_simulator(
            Arc::new(scene),
            &r.scene,
            r.surface.as_ref(),
            Embodiment::default(),
            (crate::defaults::CELL, None),
        )
        .ok()
    });
    let Some(sim) = sim.as_ref() else {
        return Err(format!(
            "- {} ({}): scene {} not readable, no figure\n",
            r.episode_id, r.variant, r.scene
        ));
    };
    // the episode's own goal from its log, else the category's computed again
    let logged = r
        .log
        .as_ref()
        .and_then(|l| read_log(Path::new(l)).ok())
        .and_then(|log| {
            let j = log.metadata.get("episode")?.get("goal")?.clone();
            serde_json::from_str::<PlotGoal>(&j).ok()
        });
    let goal = match logged {
        Some(g) => Some(g),
        None => goals
            .entry((r.scene.clone(), r.category.clone()))
            .or_insert_with(|| PlotGoal::recompute(sim, &r.category))
            .clone(),
    }
    .unwrap_or_default();
    let marks = GoalMarks::new(&sim.scene, &goal);
    let path: Vec<(f32, f32)> = r.trajectory.iter().map(|p| (p[0], p[1])).collect();
    let path = if path.is_empty() {
        vec![(r.start[0], r.start[2])]
    } else {
        path
    };
    let decisions: Vec<(f32, f32)> = r.decision_points.iter().map(|p| (p[0], p[1])).collect();
    let (img, _) = draw_plot(
        &marks.input(
            &sim.grid,
            &path,
            (r.start[0], r.start[2]),
            &decisions,
            r.scene.clone(),
            r.category.clone(),
        ),
        &PlotStyle {
            pixels_per_metre: 30.0,
            ..Default::default()
        },
    );
    Ok((img, goal))
}

fn backends_line(records: &[EpisodeRecord]) -> String {
    let mut seen: Vec<String> = Vec::new();
    for r in records {
        let s = format!(
            "parser {}, decider {}",
            backend_label(&r.parser),
            backend_label(&r.decider)
        );
        if !r.parser.is_empty() && !seen.contains(&s) {
            seen.push(s);
        }
    }
    if seen.is_empty() {
        "none recorded".into()
    } else {
        seen.join("; ")
    }
}
