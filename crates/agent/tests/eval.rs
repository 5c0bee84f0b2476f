//! Evaluation at scale: generated sets, the Habitat format giving the same numbers as the
//! native one, resume, shards + merge equal to one run, workers equal to one worker, Habitat's
//! sampling, deceptive episodes, summaries and the report; a stop-now with workers waiting on
//! a hanging model ends every episode at once and finishes every log.

mod common;
use common::xdg;
use panonav_agent::eval::{
    merge_results, read_results, run_eval, summarize, summarize_by, write_report, EpisodeRecord,
    EvalOptions, Shard,
};
use panonav_agent::setup::{Backends, RunOptions};
use panonav_sim::episodes::generate::{generate_deadlock_set, generate_set, SetSpec};
use panonav_sim::episodes::sample::HabitatSampling;
use panonav_sim::episodes::{habitat, load_episode_set, native, EpisodeSet};
use panonav_sim::{load_scene, LoadOptions, SuccessCriterion, SuccessProtocol, ViewPointSource};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// A small set: 2 houses × 2 episodes, written into `dir`.
fn small_set(dir: &Path) -> EpisodeSet {
    let set = generate_set(
        &SetSpec {
            seed: 7,
            houses: 2,
            episodes_per_house: 2,
            ..Default::default()
        },
        dir,
    )
    .unwrap();
    native::save(&set, &dir.join("episodes.json")).unwrap();
    set
}

fn options(out: &Path) -> EvalOptions {
    EvalOptions {
        run: RunOptions {
            max_steps: 150,
            ..Default::default()
        },
        out_dir: out.to_path_buf(),
        ..Default::default()
    }
}

fn run(set: &EpisodeSet, opts: &EvalOptions) -> Vec<EpisodeRecord> {
    run_eval(
        set,
        opts,
        &Backends::default(),
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap()
}

/// The figures that must agree between two runs of the same episodes.
fn outcome(r: &EpisodeRecord) -> (String, bool, u32, usize, u32, Vec<[u32; 2]>) {
    (
        r.episode_id.clone(),
        r.success,
        (r.spl * 1e4).round() as u32,
        r.steps,
        (r.path_length * 1e3).round() as u32,
        r.trajectory
            .iter()
            .map(|p| [(p[0] * 1e3).round() as u32, (p[1] * 1e3).round() as u32])
            .collect(),
    )
}

#[test]
fn generated_sets_are_seeded_and_every_goal_is_reachable() {
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let sa = small_set(a.path());
    let sb = small_set(b.path());
    assert_eq!(sa.episodes.len(), 4);
    for (x, y) in sa.episodes.iter().zip(&sb.episodes) {
        assert_eq!(x.start_position, y.start_position);
        assert_eq!(x.object_category, y.object_category);
        let d = x.geodesic_distance.unwrap();
        assert!(d.is_finite() && d >= 3.0, "{}: geodesic {d}", x.episode_id);
        assert!(!x.goals.is_empty() && x.goals.iter().all(|g| g.bbox.is_some()));
        assert!(x.goals.iter().any(|g| !g.view_points.is_empty()));
    }
    // the native file reads back as written
    let back = native::load(&a.path().join("episodes.json")).unwrap();
    assert_eq!(back.episodes, sa.episodes);
}

#[test]
fn habitat_format_evaluates_with_the_same_numbers_as_the_native_file() {
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let hab = dir.path().join("habitat_val");
    habitat::save(&set, &hab, "val", dir.path()).unwrap();
    // read back as Habitat would order it unsampled and unshuffled: the same episodes
    let read = load_episode_set(
        &hab.join("val.json.gz"),
        Some(dir.path()),
        &HabitatSampling {
            shuffle: false,
            group_by_scene: false,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(read.episodes.len(), set.episodes.len());
    for (h, n) in read.episodes.iter().zip(&set.episodes) {
        assert_eq!(h.episode_id, n.episode_id);
        assert_eq!(
            h.scene.canonicalize().unwrap(),
            n.scene.canonicalize().unwrap()
        );
        assert_eq!(h.object_category, n.object_category);
        assert!(
            h.goals.iter().all(|g| g.bbox.is_none()),
            "boxes are not Habitat's"
        );
    }
    // under each protocol, named, the two formats give the same numbers
    let under = |set: &EpisodeSet, protocol: Option<SuccessProtocol>, out: &str| {
        let mut o = options(&dir.path().join(out));
        o.run.success = protocol;
        run(set, &o)
    };
    for p in [SuccessProtocol::Pixnav, SuccessProtocol::Habitat] {
        let a: Vec<_> = under(&set, Some(p), &format!("native_{p:?}"))
            .iter()
            .map(outcome)
            .collect();
        let b: Vec<_> = under(&read, Some(p), &format!("habitat_{p:?}"))
            .iter()
            .map(outcome)
            .collect();
        assert_eq!(a, b, "{p:?}");
    }
    // unnamed, each set kind has its default, and every record says which
    let native_default = under(&set, None, "native_default");
    let habitat_default = under(&read, None, "habitat_default");
    assert!(native_default
        .iter()
        .all(|r| r.protocol == Some(SuccessCriterion::pixnav())));
    assert!(habitat_default
        .iter()
        .all(|r| r.protocol == Some(SuccessCriterion::habitat())));
    // the stricter protocol never succeeds more often, and every record is a real run
    let sr = |recs: &[EpisodeRecord]| recs.iter().filter(|r| r.success).count();
    assert!(sr(&habitat_default) <= sr(&under(&read, Some(SuccessProtocol::Pixnav), "hp")));
    assert!(habitat_default.iter().all(|r| r.error.is_none()));
    assert!(habitat_default
        .iter()
        .all(|r| r.view_point_source == Some(ViewPointSource::Episode) && r.view_points > 0));
    let s = summarize(&habitat_default);
    assert!(s
        .to_markdown()
        .starts_with("Success protocol: habitat: Stop within 0.10 m"));
}

#[test]
fn resume_skips_done_episodes_and_shards_merge_into_the_whole_run() {
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let whole = run(&set, &options(&dir.path().join("whole")));
    assert_eq!(whole.len(), 4);
    // the step budget (150) holds, the panorama turns included
    assert!(
        whole.iter().all(|r| r.steps <= 150),
        "{:?}",
        whole.iter().map(|r| r.steps).collect::<Vec<_>>()
    );
    // resume: a second run of the same folder runs nothing and the file keeps 4 records
    let again = run(&set, &options(&dir.path().join("whole")));
    assert!(again.is_empty());
    assert_eq!(read_results(&dir.path().join("whole")).unwrap().len(), 4);
    // two shards, merged, are the whole run
    for i in 0..2 {
        let mut o = options(&dir.path().join(format!("shard{i}")));
        o.shard = Some(Shard { index: i, count: 2 });
        assert_eq!(run(&set, &o).len(), 2);
    }
    let mut merged =
        merge_results(&[dir.path().join("shard0"), dir.path().join("shard1")]).unwrap();
    merged.sort_by(|a, b| a.episode_id.cmp(&b.episode_id));
    let mut w = whole.clone();
    w.sort_by(|a, b| a.episode_id.cmp(&b.episode_id));
    assert_eq!(
        merged.iter().map(outcome).collect::<Vec<_>>(),
        w.iter().map(outcome).collect::<Vec<_>>()
    );
    // two workers give the same records as one
    let mut o = options(&dir.path().join("two_workers"));
    o.workers = 2;
    let two = run(&set, &o);
    assert_eq!(
        two.iter().map(outcome).collect::<Vec<_>>(),
        whole.iter().map(outcome).collect::<Vec<_>>()
    );
    // the summary counts every episode once and its SR is the records' share of successes
    let s = summarize(&whole);
    assert_eq!(s.overall.episodes, 4);
    let sr = whole.iter().filter(|r| r.success).count() as f64 / 4.0;
    assert!((s.overall.success_rate - sr).abs() < 1e-9);
    assert_eq!(s.rows.iter().map(|r| r.episodes).sum::<usize>(), 4);
    assert!(s.to_csv().lines().count() == 1 + 1 + s.rows.len());
}

#[test]
fn a_missing_scene_is_an_error_record_not_a_crash() {
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let mut set = small_set(dir.path());
    set.episodes.truncate(1);
    set.episodes[0].scene = dir.path().join("no_such_house.glb");
    let recs = run(&set, &options(&dir.path().join("res")));
    assert_eq!(recs.len(), 1);
    let e = recs[0].error.as_deref().unwrap();
    assert!(e.contains("no_such_house.glb"), "{e}");
    assert!(!recs[0].success);
    assert_eq!(summarize(&recs).overall.errors, 1);
}

#[test]
fn habitat_sampling_picks_episodes_as_habitat_does() {
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let hab = dir.path().join("hab");
    habitat::save(&set, &hab, "val", dir.path()).unwrap();
    let sampled = load_episode_set(
        &hab,
        Some(dir.path()),
        &HabitatSampling {
            num_episode_sample: Some(3),
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(sampled.episodes.len(), 3);
    // the same as the sampling function applied to the file order (content files sorted)
    let ids: Vec<&str> = set
        .episodes
        .iter()
        .map(|e| e.scene.to_str().unwrap())
        .collect();
    let order = panonav_sim::episodes::sample::habitat_order(
        &ids,
        &HabitatSampling {
            num_episode_sample: Some(3),
            ..Default::default()
        },
    );
    let expect: Vec<&str> = order
        .iter()
        .map(|&i| set.episodes[i].episode_id.as_str())
        .collect();
    let got: Vec<&str> = sampled
        .episodes
        .iter()
        .map(|e| e.episode_id.as_str())
        .collect();
    assert_eq!(got, expect);
    // an unknown scene folder is an error that says what to pass
    let err = load_episode_set(
        &hab,
        Some(Path::new("/nonexistent")),
        &HabitatSampling::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("--scenes-dir"), "{err}");
}

#[test]
fn deceptive_episodes_start_where_the_target_usually_is_but_is_not() {
    let dir = tempfile::tempdir().unwrap();
    let set = generate_deadlock_set(3, dir.path(), 0.05).unwrap();
    assert_eq!(set.episodes.len(), 5);
    for e in &set.episodes {
        let scene = load_scene(&e.scene, &LoadOptions::default()).unwrap();
        let start = e.start_state().unwrap().position;
        if e.tags.iter().any(|t| t == "deceptive-room") {
            let room = scene.room_at(&start).expect("starts in a room");
            let usual = match e.object_category.as_str() {
                "sofa" => "living room",
                "bed" => "bedroom",
                _ => "bathroom",
            };
            assert_eq!(room.name, usual, "{}", e.episode_id);
            // the target exists in the house, but not in the start's room
            let targets: Vec<_> = scene
                .objects
                .iter()
                .filter(|o| o.category == e.object_category)
                .collect();
            assert!(!targets.is_empty());
            assert!(targets.iter().all(|o| o.room.as_deref() != Some(usual)));
        } else {
            assert!(e.tags.iter().any(|t| t == "boundary"));
            let b = scene.bounds();
            let m = (start.x - b.min.x)
                .min(b.max.x - start.x)
                .min(start.z - b.min.z)
                .min(b.max.z - start.z);
            assert!(m < 0.6, "{}: {m} m from the outer wall", e.episode_id);
        }
        assert!(e.geodesic_distance.unwrap() > 2.0);
    }
}

#[test]
fn report_has_the_tables_and_one_figure_per_episode() {
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let out = dir.path().join("res");
    let mut o = options(&out);
    run(&set, &o);
    o.variant = "w/o memory".into();
    o.run.memory_policy = panonav_memory::MemoryPolicy::Never;
    run(&set, &o);
    let recs = read_results(&out).unwrap();
    assert_eq!(recs.len(), 8);
    let by = summarize_by(&recs, "configuration", |r| r.variant.clone());
    assert_eq!(by.rows.len(), 2);
    let md_path = dir.path().join("report").join("report.md");
    std::fs::create_dir_all(md_path.parent().unwrap()).unwrap();
    let r = write_report(&out, &md_path).unwrap();
    assert_eq!(r.figures, 8);
    let md = std::fs::read_to_string(&md_path).unwrap();
    assert!(md.contains("## Configurations (ablation)"));
    assert!(md.contains("GROUND TRUTH") || md.contains("ground truth"));
    for rec in recs.iter().take(2) {
        assert!(md.contains(&rec.episode_id));
    }
    let pngs = walk_pngs(&dir.path().join("report").join("trajectories"));
    assert_eq!(
        pngs,
        8 + 2,
        "a figure per episode and a grid per configuration"
    );
    // the grid of each configuration: its 4 episodes side by side, each with the goal region
    // (cyan view points), the target (red) and a caption (green success / red failure)
    let style = panonav_agent::plot::PlotStyle::default();
    for (v, stem) in [("default", "default"), ("w/o memory", "w_o_memory")] {
        assert!(md.contains(&format!("### Figure grid: {v}")), "{md}");
        let grid_path = dir
            .path()
            .join("report/trajectories")
            .join(stem)
            .join("grid.png");
        assert!(md.contains(&format!("trajectories/{stem}/grid.png")));
        let g = image::open(&grid_path).unwrap().to_rgb8();
        assert_eq!(g.width(), 8 + 4 * (360 + 8), "4 cells in a row");
        let count = |c: image::Rgb<u8>| g.pixels().filter(|p| **p == c).count();
        assert!(count(style.view_point) > 20, "view points in {v}'s grid");
        assert!(count(style.target) > 20);
        assert!(count(image::Rgb([0, 130, 0])) + count(image::Rgb([200, 0, 0])) > 20);
    }
}

fn walk_pngs(dir: &Path) -> usize {
    let mut n = 0;
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            n += walk_pngs(&p);
        } else if p.extension().is_some_and(|x| x == "png") {
            let img = image::open(&p).unwrap();
            assert!(img.width() > 50 && img.height() > 50);
            n += 1;
        }
    }
    n
}

#[test]
fn stop_now_ends_every_workers_episode_and_finishes_its_log() {
    use panonav_agent::client::{ModelConfig, OpenAiClient};
    use panonav_agent::testing::{ScriptedReply, ScriptedServer};
    use panonav_agent::{Stop, StopSignal};
    use std::sync::Arc;
    use std::time::{Duration, Instant};
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    // an MLLM that holds every request for a minute
    let server =
        ScriptedServer::start(|_| ScriptedReply::chat("{}").with_delay(Duration::from_secs(60)));
    let stop = Stop::new();
    let mut c = ModelConfig::new(server.url(), "scripted-vl");
    c.timeout_s = 120.0;
    let backends = Backends {
        mllm: Some(Arc::new(
            OpenAiClient::new(c)
                .unwrap()
                .with_cancel(stop.cancel_token()),
        )),
        llm: None,
    };
    let mut opts = options(&dir.path().join("res"));
    opts.workers = 2;
    opts.write_logs = true;
    let logs = dir.path().join("res").join("logs").join("default");
    let count_logs = || std::fs::read_dir(&logs).map(|d| d.count()).unwrap_or(0);
    let (recs, latency) = std::thread::scope(|s| {
        let aborted = s.spawn(|| {
            // both workers are in their first episode, waiting on the model
            let t0 = Instant::now();
            while (count_logs() < 2 || server.request_count() < 2)
                && t0.elapsed() < Duration::from_secs(120)
            {
                std::thread::sleep(Duration::from_millis(10));
            }
            std::thread::sleep(Duration::from_millis(300));
            stop.abort();
            Instant::now()
        });
        let recs = run_eval(&set, &opts, &backends, &stop, &|_| {}).unwrap();
        let done = Instant::now();
        (recs, done - aborted.join().unwrap())
    });
    eprintln!("eval with 2 workers stopped {latency:?} after the abort");
    assert!(latency < Duration::from_millis(1500), "{latency:?}");
    assert!(stop.stop_now());
    assert!(recs.is_empty(), "interrupted episodes are not records");
    let files: Vec<_> = std::fs::read_dir(&logs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 2, "{files:?}");
    for f in files {
        let log = panonav_agent::mcap_log::read_log(&f).unwrap();
        assert!(log.truncated.is_none(), "{}", f.display());
        assert_eq!(log.summary_message_count, Some(log.messages.len() as u64));
        assert_eq!(log.metadata["result"]["interrupted"], "true");
    }
}

#[test]
fn a_results_folder_takes_one_eval_at_a_time_and_a_killed_holder_does_not_block() {
    use panonav_agent::eval::{EvalError, LockError, ResultsLock};
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    let out = dir.path().join("res");
    // another evaluation holds the folder: refused at once, naming it, nothing written
    let held = ResultsLock::acquire(&out).unwrap();
    let e = run_eval(
        &set,
        &options(&out),
        &Backends::default(),
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap_err();
    let msg = e.to_string();
    assert!(
        matches!(e, EvalError::Lock(LockError::Busy { .. })),
        "{msg}"
    );
    assert!(
        msg.contains(&format!("pid {}", std::process::id())) && msg.contains("another --out"),
        "{msg}"
    );
    assert!(read_results(&out).unwrap().is_empty());
    drop(held);
    #[cfg(unix)]
    {
        // a holder killed with SIGKILL: the OS drops its lock, the file (with the dead holder's
        // details) stays and does not block
        let lock = out.join(".lock");
        std::fs::write(
            &lock,
            r#"{"pid":999999,"host":"gone","started":"2026-01-01T00:00:00Z","started_unix":0}"#,
        )
        .unwrap();
        let mut child = std::process::Command::new("sh")
            .arg("-c")
            // `-w`, not `-n`: this test's own probe below holds the lock for an instant each
            // time round, and a child that tried once could meet it (seen under load)
            .arg(r#"exec 9>>"$0"; flock -w 10 9 || exit 3; exec sleep 60"#)
            .arg(&lock)
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        while ResultsLock::acquire(&out).is_ok() {
            assert!(t0.elapsed().as_secs() < 20, "the child never took the lock");
            assert!(
                child.try_wait().unwrap().is_none(),
                "the child could not lock"
            );
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        child.kill().unwrap(); // SIGKILL
        child.wait().unwrap();
    }
    let recs = run(&set, &options(&out));
    assert_eq!(recs.len(), 4);
    assert_eq!(read_results(&out).unwrap().len(), 4);
    let holder = std::fs::read_to_string(out.join(".lock")).unwrap();
    assert!(
        holder.contains(&format!("\"pid\":{}", std::process::id())),
        "{holder}"
    );
}

#[test]
fn unusable_starts_are_error_records_that_read_back_summarise_merge_and_report() {
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = small_set(dir.path());
    // the set as JSON, with a zero quaternion, an infinite one (1e39 is inf as f32) and an
    // infinite start position: the file loads, the three episodes are error records
    let path = dir.path().join("episodes.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    let eps = v["episodes"].as_array_mut().unwrap();
    eps[0]["start_rotation"] = serde_json::json!([0, 0, 0, 0]);
    eps[1]["start_rotation"] = serde_json::json!([0, 1e39, 0, 1]);
    eps[2]["start_position"] = serde_json::json!([1.0, -1e39, 2.0]);
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, v.to_string()).unwrap();
    let set2 = load_episode_set(&bad, None, &HabitatSampling::default()).unwrap();
    assert_eq!(set2.episodes.len(), set.episodes.len());
    let out = dir.path().join("res");
    let recs = run(&set2, &options(&out));
    assert_eq!(recs.len(), 4);
    let by_id = |i: usize| {
        recs.iter()
            .find(|r| r.episode_id == set.episodes[i].episode_id)
            .unwrap()
    };
    let e0 = by_id(0).error.as_deref().unwrap();
    assert!(e0.contains("zero quaternion"), "{e0}");
    let e1 = by_id(1).error.as_deref().unwrap();
    assert!(e1.contains("non-finite component"), "{e1}");
    let e2 = by_id(2).error.as_deref().unwrap();
    assert!(e2.contains("start_position"), "{e2}");
    assert!(by_id(3).error.is_none());
    for i in 0..3 {
        assert!(!by_id(i).success);
    }
    // every record reads back (NaN and inf were written as strings, not null)
    let text = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    assert!(text.contains("\"start_yaw_deg\":\"NaN\""), "{text}");
    assert!(
        text.contains("\"inf\"") || text.contains("\"-inf\""),
        "{text}"
    );
    let back = read_results(&out).unwrap();
    assert_eq!(back.len(), 4);
    let b2 = back
        .iter()
        .find(|r| r.episode_id == set.episodes[2].episode_id)
        .unwrap();
    assert!(b2.start[1].is_infinite() && b2.start_yaw_deg.is_nan());
    // what was written comes back, NaN included
    let written = by_id(2).shortest_path;
    assert!(
        (written.is_nan() && b2.shortest_path.is_nan()) || written == b2.shortest_path,
        "{written} came back as {}",
        b2.shortest_path
    );
    // summary, resume (the error records are rerun, the good one skipped), merge, report
    let s = summarize(&back);
    assert_eq!((s.overall.episodes, s.overall.errors), (4, 3));
    let json = serde_json::to_string(&s).unwrap();
    let s2: panonav_agent::eval::Summary = serde_json::from_str(&json).unwrap();
    assert_eq!(s2.overall.errors, 3);
    let again = run(&set2, &options(&out));
    assert_eq!(again.len(), 3);
    let merged = merge_results(std::slice::from_ref(&out)).unwrap();
    assert_eq!(merged.len(), 4);
    let md = dir.path().join("report.md");
    let r = write_report(&out, &md).unwrap();
    assert_eq!((r.records, r.figures), (4, 1));
    assert!(r.markdown.contains("could not run"), "{}", r.markdown);
}

#[test]
fn merge_refuses_an_input_that_is_not_there() {
    let dir = tempfile::tempdir().unwrap();
    let e = merge_results(&[dir.path().join("no_such_shard")]).unwrap_err();
    assert!(e.to_string().contains("no_such_shard"), "{e}");
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert!(merge_results(&[empty]).is_err());
}

#[test]
fn a_hostile_scene_in_the_set_is_an_error_record_and_the_rest_runs() {
    // once, a meshopt count that wrapped crashed eval with 0 records on every resume
    xdg();
    let repro = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/repro/hostile-scenes/meshopt-count-wraps.glb");
    assert!(
        repro.is_file(),
        "{} is missing: this test needs the project's shared/ folder",
        repro.display()
    );
    let dir = tempfile::tempdir().unwrap();
    let mut set = small_set(dir.path());
    let hostile = dir.path().join("scenes").join("hostile.glb");
    std::fs::copy(&repro, &hostile).unwrap();
    set.episodes[0].scene = hostile;
    let out = dir.path().join("res");
    let recs = run(&set, &options(&out));
    assert_eq!(recs.len(), set.episodes.len());
    let bad = recs
        .iter()
        .find(|r| r.episode_id == set.episodes[0].episode_id)
        .unwrap();
    let e = bad.error.as_deref().unwrap_or_default();
    assert!(e.contains("overflows") && e.contains("hostile.glb"), "{e}");
    assert_eq!(
        recs.iter().filter(|r| r.error.is_none()).count(),
        recs.len() - 1
    );
    // and the folder reads back, resumes (only the error record reruns) and summarises
    assert_eq!(read_results(&out).unwrap().len(), recs.len());
    assert_eq!(run(&set, &options(&out)).len(), 1);
    assert!(summarize(&read_results(&out).unwrap()).overall.errors >= 1);
}

#[test]
fn a_small_step_budget_with_a_360_rig_ends_every_episode() {
    // this set with max_steps 40 and rig_360 looped forever on its last step (the panorama
    // costs no steps; found, the approach had no room left, and the loop went round again)
    xdg();
    let dir = tempfile::tempdir().unwrap();
    let set = generate_set(
        &SetSpec {
            seed: 0,
            houses: 1,
            episodes_per_house: 2,
            min_distance: 2.0,
            ..Default::default()
        },
        dir.path(),
    )
    .unwrap();
    let mut o = options(&dir.path().join("res"));
    o.run.max_steps = 40;
    o.run.rig_360 = true;
    let recs = run(&set, &o);
    assert_eq!(recs.len(), 2);
    assert!(recs.iter().all(|r| r.steps <= 40));
}
