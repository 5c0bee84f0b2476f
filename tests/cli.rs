//! End-to-end tests of the `panonav` command line, as a user runs it.

use std::path::PathBuf;
mod common;

use common::{live_address, panonav, stderr_lines, wait_until};

fn shared(rel: &str) -> PathBuf {
    let p = PathBuf::from(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../shared/assets/furniture"
    ))
    .join(rel);
    assert!(
        p.exists(),
        "shared asset {} is missing: these tests need ../shared (read-only) beside the checkout",
        p.display()
    );
    p
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success() || out.status.code() == Some(1),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("not JSON ({e}): {}", String::from_utf8_lossy(&out.stdout)))
}

#[test]
fn run_on_the_bundled_house_reaches_the_sofa_and_writes_a_log() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("episode.mcap");
    let out = panonav()
        .args([
            "run", "--target", "sofa", "--seed", "2", "--json", "--quiet", "--log",
        ])
        .arg(&log)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "exit 0 on success; stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v = json(&out);
    assert_eq!(v["metrics"]["success"], true);
    // six decisions, 11 m for a 3.17 m shortest path: the heuristic's first direction is a
    // poor one and each exploration walk goes 2.5 m (SPL 0.29; 0.91 with the earlier
    // open-loop controller's 1.5 m walks, which were worse over the 60-episode set)
    assert!(v["metrics"]["spl"].as_f64().unwrap() > 0.25);
    assert!(v["parser"].as_str().unwrap().contains("ground-truth"));
    let bytes = std::fs::read(&log).unwrap();
    assert!(
        bytes.starts_with(b"\x89MCAP0\r\n") && bytes.ends_with(b"\x89MCAP0\r\n"),
        "a finished MCAP file"
    );
    // the same seed gives the same episode
    let again = json(
        &panonav()
            .args([
                "run", "--target", "sofa", "--seed", "2", "--json", "--quiet",
            ])
            .output()
            .unwrap(),
    );
    assert_eq!(v["metrics"], again["metrics"]);
}

#[test]
fn an_unknown_target_is_an_error_listing_the_categories() {
    let out = panonav()
        .args(["run", "--target", "grand piano", "--quiet"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("unknown target 'grand piano'")
            && err.contains("sofa")
            && err.contains("toilet"),
        "{err}"
    );
}

#[test]
fn a_broken_glb_is_a_clear_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("broken.glb");
    let good = std::fs::read(shared("kenney/loungeSofa.glb")).unwrap();
    std::fs::write(&p, &good[..good.len() / 2]).unwrap();
    let out = panonav().arg("scene").arg("info").arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("broken.glb") && err.contains("truncated"),
        "{err}"
    );
    assert!(!err.contains("panicked"));
}

#[test]
fn scene_gen_info_and_sim_work_on_generated_and_third_party_files() {
    let dir = tempfile::tempdir().unwrap();
    let house = dir.path().join("house.glb");
    let out = panonav()
        .args(["scene", "gen", "--seed", "3", "--rooms", "4", "--furniture"])
        .arg(shared("catalog"))
        .arg("-o")
        .arg(&house)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(dir.path().join("house.objects.json").exists());
    let info = json(
        &panonav()
            .arg("scene")
            .arg("info")
            .arg(&house)
            .arg("--json")
            .output()
            .unwrap(),
    );
    let cats: Vec<String> = info["objects"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o["category"].as_str().unwrap().to_string())
        .collect();
    for c in ["sofa", "bed", "toilet", "chair", "plant"] {
        assert!(
            cats.iter().any(|x| x == c),
            "furnished house lacks {c}: {cats:?}"
        );
    }
    assert!(info["navigable_area_m2"].as_f64().unwrap() > 20.0);
    assert!(
        info["triangles"].as_u64().unwrap() > 10_000,
        "the catalog's real meshes are in the house"
    );
    // sim: walk into the house's outer wall: a wall blocks, nothing passes through
    let rows = json(
        &panonav()
            .arg("sim")
            .arg(&house)
            .args(["--target", "sofa", "--actions", &"F ".repeat(40), "--json"])
            .output()
            .unwrap(),
    );
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 41);
    assert!(
        rows.iter().any(|r| r["collided"] == true),
        "40 steps straight ahead in a house hit something"
    );
    assert!(rows[0]["geodesic_to_goal_m"].as_f64().is_some());
    // a plain single-object file
    let sofa = json(
        &panonav()
            .arg("scene")
            .arg("info")
            .arg(shared("catalog/sofa-3seat.glb"))
            .arg("--json")
            .output()
            .unwrap(),
    );
    assert_eq!(sofa["objects"][0]["category"], "sofa");
    // a lone object has no floor to stand on: a clear error, not a panic
    let out = panonav()
        .arg("sim")
        .arg(shared("kenney/loungeSofa.glb"))
        .args(["--start", "3,3", "--actions", "F"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not on a navigable floor"));
    let turns = json(
        &panonav()
            .arg("sim")
            .arg(&house)
            .args([
                "--yaw",
                "0",
                "--actions",
                "L L L L L L L L L L L L",
                "--json",
            ])
            .output()
            .unwrap(),
    );
    let last = turns.as_array().unwrap().last().unwrap().clone();
    assert!(
        (last["yaw_deg"].as_f64().unwrap()).abs() < 1e-3,
        "12 turns of 30° return to the start heading: {last}"
    );
}

#[test]
fn render_and_dots_write_images() {
    let dir = tempfile::tempdir().unwrap();
    let out = panonav()
        .args([
            "render",
            "--at",
            "2,2",
            "--yaw",
            "30",
            "--instances",
            "--depth",
            "-o",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    for d in 1..=6 {
        let name = format!("view_{d}_{:03}deg.png", (d - 1) * 60);
        let img = image::open(dir.path().join(&name)).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!((img.width(), img.height()), (640, 480));
    }
    assert!(dir.path().join("view_1_000deg_instances.png").exists());
    assert!(dir.path().join("contact_sheet.png").exists());
    let dots = dir.path().join("dots.png");
    let out = panonav()
        .arg("dots")
        .arg(dir.path().join("view_1_000deg.png"))
        .arg("-o")
        .arg(&dots)
        .output()
        .unwrap();
    assert!(out.status.success());
    let a = image::open(dir.path().join("view_1_000deg.png"))
        .unwrap()
        .to_rgb8();
    let b = image::open(&dots).unwrap().to_rgb8();
    // the dot of (1,1) sits at (W/7, H/7) and is pure black or white
    let p = b.get_pixel(640 / 7, 480 / 7);
    assert!(p.0 == [0, 0, 0] || p.0 == [255, 255, 255], "{p:?}");
    assert_ne!(a, b);
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Exit 2 with `want` in the message, and no panic.
fn refused(args: &[&str], want: &[&str]) {
    let out = panonav().args(args).output().unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for w in want {
        assert!(err.contains(w), "{args:?}: want {w:?} in: {err}");
    }
    assert!(!err.contains("panicked"), "{args:?}: {err}");
}

#[test]
fn numeric_flags_out_of_range_are_refused_with_their_range() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("out");
    let o = o.to_str().unwrap();
    let mem = "the memory queue's capacity must be an integer from 1 to 1000";
    for args in [
        &["run", "--memory", "18446744073709551615"][..],
        &["run", "--memory", "4294967296"],
        &["run", "--memory", "0"],
    ] {
        refused(args, &["--memory", mem]);
    }
    let side = "from 1 to 8192";
    refused(&["render", "--size", "0x0", "-o", o], &["--size", side]);
    refused(
        &["render", "--size", "16384x16384", "-o", o],
        &["--size", side],
    );
    refused(&["render", "--size", "640", "-o", o], &["WIDTHxHEIGHT"]);
    refused(&["run", "--yaw", "NaN"], &["--yaw", "not a finite number"]);
    for m in ["-5", "0", "NaN"] {
        refused(
            &["scene", "info", "--max-extent", m],
            &["--max-extent", "from 1 to 100000 m"],
        );
    }
    refused(&["sim", "--yaw", "inf"], &["--yaw", "from -360 to 360"]);
    for h in ["0", "NaN", "360"] {
        refused(
            &["render", "--hfov", h, "-o", o],
            &["--hfov", "field of view must be a number from 1 to 179"],
        );
    }
    refused(
        &["run", "--views", "0"],
        &["--views", "use 6 (panorama) or 3"],
    );
    refused(
        &["render", "--views", "0", "-o", o],
        &["--views", "from 1 to 36"],
    );
    refused(&["run", "--cell", "NaN"], &["--cell", "from 0.01 to 1 m"]);
    refused(
        &["scene", "info", "--cell", "0"],
        &["--cell", "from 0.01 to 1 m"],
    );
    refused(
        &["scene", "gen", "--rooms", "100000", "-o", o],
        &["--rooms", "from 1 to 12"],
    );
    refused(
        &["run", "--success-distance", "0"],
        &["--success-distance", "above 0"],
    );
    refused(
        &["run", "--max-steps", "0"],
        &["--max-steps", "from 1 to 100000"],
    );
    refused(
        &["run", "--seed", "-1"],
        &["--seed", "seed must be an integer"],
    );
    refused(
        &["run", "--min-distance", "-3"],
        &["--min-distance", "from 0"],
    );
    refused(
        &["eval", "x.json", "--repeats", "0"],
        &["--repeats", "from 1 to 1000"],
    );
    refused(
        &["eval", "x.json", "--workers", "0"],
        &["--workers", "from 1 to 256"],
    );
    refused(
        &["eval", "x.json", "--shard", "2/2"],
        &["--shard", "0 <= i < N"],
    );
    refused(
        &["eval", "x.json", "--habitat-seed", "4294967296"],
        &["--habitat-seed", "np.random.seed"],
    );
    refused(
        &["episodes", "gen", "--houses", "0", "-o", o],
        &["--houses", "from 1 to 1000"],
    );
    refused(
        &["dots", "in.png", "-o", o, "--grid", "0x0"],
        &["--grid", "1 to 30"],
    );
    // a start that is not a finite number
    refused(&["sim", "--start", "nan,2"], &["finite"]);
}

#[test]
fn negative_numbers_are_values() {
    let rows = json(
        &panonav()
            .args(["sim", "--yaw", "-90", "--actions", "L", "--json"])
            .output()
            .unwrap(),
    );
    let rows = rows.as_array().unwrap();
    assert!(
        (rows[0]["yaw_deg"].as_f64().unwrap() + 90.0).abs() < 1e-3,
        "{rows:?}"
    );
    assert!((rows[1]["yaw_deg"].as_f64().unwrap() + 60.0).abs() < 1e-3);
    // a negative start coordinate too
    let out = panonav()
        .args(["sim", "--start", "-1.5,2", "--yaw", "-45", "--json"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(!err.contains("unexpected argument"), "{err}");
}

#[test]
fn eval_merge_of_a_missing_input_fails_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("no_such_shard");
    let out = panonav()
        .args(["eval", "merge"])
        .arg(&missing)
        .arg("-o")
        .arg(dir.path().join("merged"))
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("no_such_shard"), "{err}");
    assert!(!dir.path().join("merged").join("results.jsonl").exists());
}

fn results_lines(dir: &std::path::Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("results.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Waits until the eval `child` has locked `out` (its pid is in the lock file).
fn wait_for_lock(child: &mut std::process::Child, out: &std::path::Path) {
    let want = format!("\"pid\":{}", child.id());
    wait_until(
        child,
        std::time::Duration::from_secs(120),
        "the first eval's lock",
        || {
            std::fs::read_to_string(out.join(".lock"))
                .unwrap_or_default()
                .contains(&want)
        },
    );
}

#[test]
fn two_evals_on_one_folder_cannot_both_write_and_a_killed_one_does_not_block() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let out = panonav()
        .args([
            "episodes",
            "gen",
            "--seed",
            "1",
            "--houses",
            "1",
            "--episodes-per-house",
            "3",
            "-o",
        ])
        .arg(&set)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let episodes = set.join("episodes.json");
    let res = dir.path().join("res");
    let eval = |extra: &[&str]| {
        let mut c = panonav();
        c.arg("eval")
            .arg(&episodes)
            .arg("--out")
            .arg(&res)
            .args(["--quiet", "--max-steps", "300"])
            .args(extra)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped());
        c
    };
    let mut first = eval(&["--repeats", "4"]).spawn().unwrap();
    wait_for_lock(&mut first, &res);
    let second = eval(&["--repeats", "4"]).output().unwrap();
    assert!(
        first.try_wait().unwrap().is_none(),
        "the first eval ended before the second one was refused: the test needs it running"
    );
    let err = stderr(&second);
    assert_eq!(second.status.code(), Some(2), "{err}");
    assert!(
        err.contains("is in use by another evaluation")
            && err.contains(&format!("pid {}", first.id()))
            && err.contains("running since")
            && err.contains("another --out"),
        "{err}"
    );
    let status = first.wait().unwrap();
    assert!(status.success(), "first eval: {status}");
    // 3 episodes × 4 repeats, each once
    let recs = results_lines(&res);
    assert_eq!(recs.len(), 12);
    let mut keys: Vec<String> = recs
        .iter()
        .map(|r| format!("{}#{}", r["episode_id"], r["repeat"]))
        .collect();
    keys.sort();
    keys.dedup();
    assert_eq!(keys.len(), 12);

    // killed with SIGKILL while holding the lock: the next eval is not blocked and resumes
    let res2 = dir.path().join("res2");
    let mut c = panonav();
    c.arg("eval")
        .arg(&episodes)
        .arg("--out")
        .arg(&res2)
        .args(["--quiet", "--max-steps", "300", "--repeats", "2"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null());
    let mut victim = c.spawn().unwrap();
    wait_for_lock(&mut victim, &res2);
    victim.kill().unwrap();
    victim.wait().unwrap();
    let after = panonav()
        .arg("eval")
        .arg(&episodes)
        .arg("--out")
        .arg(&res2)
        .args(["--quiet", "--max-steps", "300", "--repeats", "2"])
        .output()
        .unwrap();
    assert_eq!(after.status.code(), Some(0), "{}", stderr(&after));
    let recs = results_lines(&res2);
    assert_eq!(recs.len(), 6, "3 episodes × 2 repeats, once each");
}

#[test]
fn the_deadlock_test_respects_repeats() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("deadlock");
    let out = panonav()
        .args(["episodes", "gen", "--deadlock", "--seed", "1", "-o"])
        .arg(&set)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let res = dir.path().join("res");
    let out = panonav()
        .arg("eval")
        .arg(set.join("episodes.json"))
        .arg("--out")
        .arg(&res)
        .args(["--deadlock-test", "--repeats", "1", "--max-steps", "15"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("× 1 runs"), "{err}");
    // 5 deceptive episodes × 2 configurations (memory on, off) × 1 run
    assert_eq!(results_lines(&res).len(), 10);
}

/// What a scripted model answers: each call by its structured-output schema's name.
fn scripted_kind(r: &panonav_agent::testing::RecordedRequest) -> String {
    r.json().unwrap_or_default()["response_format"]["json_schema"]["name"]
        .as_str()
        .unwrap_or("")
        .to_string()
}

fn one_generated_episode(dir: &std::path::Path) -> PathBuf {
    generated_set(dir, "3", "1", &[]).join("episodes.json")
}

/// `episodes gen --seed SEED --houses 1 --episodes-per-house N [extra] -o DIR/set`: the set's
/// folder.
fn generated_set(dir: &std::path::Path, seed: &str, episodes: &str, extra: &[&str]) -> PathBuf {
    let set = dir.join("set");
    let out = panonav()
        .args(["episodes", "gen", "--seed", seed, "--houses", "1"])
        .args(["--episodes-per-house", episodes])
        .args(extra)
        .arg("-o")
        .arg(&set)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    set
}

#[test]
fn eval_labels_ground_truth_everywhere_and_warns_when_a_model_decides_on_it() {
    use panonav_agent::testing::{ScriptedReply, ScriptedServer};
    let server = ScriptedServer::start(|_| {
        ScriptedReply::chat(r#"{"direction": 1, "found": false, "reason": "ahead"}"#)
    });
    let dir = tempfile::tempdir().unwrap();
    let episodes = one_generated_episode(dir.path());
    let res = dir.path().join("res");
    let out = panonav()
        .arg("eval")
        .arg(&episodes)
        .arg("--out")
        .arg(&res)
        .args(["--llm-url", &server.url(), "--llm-model", "scripted-llm"])
        .args([
            "--max-steps",
            "12",
            "--rig-360",
            "--on-model-failure",
            "retry:2",
        ])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("warning: the parser is the simulator's GROUND TRUTH"),
        "{err}"
    );
    assert!(err.contains("on model failure retry:2"), "{err}");
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("ground-truth (GROUND TRUTH)"), "{table}");
    assert!(table.contains("llm:"), "{table}");
    assert!(
        table.contains("| parse fallbacks | decision fallbacks |"),
        "{table}"
    );
    assert!(table.contains("GROUND TRUTH: the parser reads"), "{table}");
    let csv = std::fs::read_to_string(res.join("summary.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.ends_with(
            "decision_fallbacks,parser,decider,ground_truth,protocol,failures,dts_over,\
             dts_failures_over,dto_failures_over"
        ),
        "{header}"
    );
    assert!(
        csv.lines()
            .nth(1)
            .unwrap()
            .contains(",true,\"pixnav: Stop within"),
        "{csv}"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["overall"]["parser"], "ground-truth");
    assert_eq!(summary["overall"]["ground_truth"], true);
    assert!(summary["overall"]["decider"]
        .as_str()
        .unwrap()
        .starts_with("llm:"));
    assert_eq!(summary["overall"]["model_failures"]["failed_calls"], 0);
    let rec = &results_lines(&res)[0];
    assert!(rec["model_failures"].is_object(), "{rec}");
    // the report says it too
    let report = dir.path().join("report.md");
    let out = panonav()
        .args(["eval", "report"])
        .arg(&res)
        .arg("-o")
        .arg(&report)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let md = std::fs::read_to_string(&report).unwrap();
    assert!(md.contains("GROUND TRUTH"), "{md}");
    assert!(md.contains("even where a model decides"), "{md}");
    assert!(md.contains("ground-truth (GROUND TRUTH)"), "{md}");
}

#[test]
fn run_with_abort_exits_3_naming_the_failed_call_after_finishing_the_log() {
    use panonav_agent::testing::{ScriptedReply, ScriptedServer};
    let server = ScriptedServer::start(|r| {
        let body = r.body_text();
        match scripted_kind(r).as_str() {
            "local_description" if body.contains(r#"Set \"direction\" to 3."#) => {
                ScriptedReply::new(400, "bad image")
            }
            "local_description" => ScriptedReply::chat(
                r#"{"objects": [], "relations": [], "room_type": "hallway", "target_likelihood": 0.1, "information_richness": 0.5, "explorable": true}"#,
            ),
            _ => ScriptedReply::chat(
                r#"{"objects": [], "room_type": "hallway", "description": "a hallway"}"#,
            ),
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("abort.mcap");
    let out = panonav()
        .args([
            "run",
            "--mllm-url",
            &server.url(),
            "--mllm-model",
            "scripted",
        ])
        .args([
            "--on-model-failure",
            "abort",
            "--rig-360",
            "--max-steps",
            "20",
            "-q",
        ])
        .arg("--log")
        .arg(&log)
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.contains("--on-model-failure abort ended the episode"),
        "{err}"
    );
    assert!(err.contains("local:3"), "{err}");
    let read = panonav_agent::mcap_log::read_log(&log).unwrap();
    assert!(read.truncated.is_none(), "the log was finished");
    assert!(read.metadata["result"]["aborted"].contains("local:3"));
    // a bad value is refused with the choices and N's range
    refused(&["run", "--on-model-failure", "retry:0"], &["from 1 to 10"]);
    refused(
        &["eval", "x.json", "--on-model-failure", "sometimes"],
        &["skip", "retry:N", "abort"],
    );
}

#[test]
fn an_eval_with_an_unusable_episode_writes_its_summary_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let habitat = dir.path().join("habitat");
    let habitat = habitat.to_str().unwrap();
    let set = generated_set(dir.path(), "0", "3", &["--habitat", habitat]);
    // the first episode starts far off the house's navigable floor
    let path = set.join("episodes.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    v["episodes"][0]["start_position"] = serde_json::json!([100.0, 0.0, 100.0]);
    std::fs::write(&path, v.to_string()).unwrap();
    let res = dir.path().join("res");
    let eval = |extra: &[&str]| {
        panonav()
            .arg("eval")
            .arg(&path)
            .arg("--out")
            .arg(&res)
            .args(["--max-steps", "40", "-q"])
            .args(extra)
            .output()
            .unwrap()
    };
    let out = eval(&[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let table = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        table.contains("Success protocol: pixnav: Stop within 1.00 m"),
        "{table}"
    );
    assert!(table.contains("(1 errors)"), "{table}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["overall"]["episodes"], 3);
    assert_eq!(summary["overall"]["errors"], 1);
    let recs = results_lines(&res);
    let bad = recs.iter().find(|r| !r["error"].is_null()).unwrap();
    assert!(
        bad["error"]
            .as_str()
            .unwrap()
            .contains("not on a navigable floor cell"),
        "{bad}"
    );
    assert_eq!(bad["success"], false);
    // resume: only the error record runs again, and the summary still counts three episodes
    let out = eval(&[]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("1 episode runs in this invocation"), "{err}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(res.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["overall"]["episodes"], 3);
    // the Habitat copy of the set runs under PixNav's protocol with no error record, and
    // Habitat's own protocol (its default there) succeeds no more often
    let split = dir.path().join("habitat").join("val.json.gz");
    let run_split = |protocol: &str, out_dir: &str| {
        let out = panonav()
            .arg("eval")
            .arg(&split)
            .arg("--out")
            .arg(dir.path().join(out_dir))
            .arg("--scenes-dir")
            .arg(&set)
            .args(["--success", protocol, "--max-steps", "200", "-q"])
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        results_lines(&dir.path().join(out_dir))
    };
    let pixnav = run_split("pixnav", "hab_pixnav");
    let habitat = run_split("habitat", "hab_habitat");
    assert_eq!(pixnav.len(), 3);
    assert!(pixnav.iter().all(|r| r["error"].is_null()), "{pixnav:?}");
    let wins = |rs: &[serde_json::Value]| rs.iter().filter(|r| r["success"] == true).count();
    assert!(wins(&habitat) <= wins(&pixnav));
    assert!(habitat
        .iter()
        .all(|r| r["protocol"]["protocol"] == "habitat" && r["view_point_source"] == "episode"));
}

#[test]
fn plot_writes_a_png_and_an_svg_figure_of_a_run() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("episode.mcap");
    let out = panonav()
        .args(["run", "--target", "sofa", "--seed", "2", "--quiet", "--log"])
        .arg(&log)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let png = dir.path().join("fig.png");
    let out = panonav()
        .arg("plot")
        .arg(&log)
        .arg("-o")
        .arg(&png)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let img = image::open(&png).unwrap().to_rgb8();
    let style = panonav_agent::plot::PlotStyle::default();
    for c in [
        style.view_point,
        style.target,
        style.object,
        style.end,
        style.start,
    ] {
        assert!(img.pixels().any(|p| *p == c), "{c:?} drawn");
    }
    // --no-objects leaves out the other objects' boxes, labels and legend entry
    let bare = dir.path().join("bare.png");
    let out = panonav()
        .arg("plot")
        .arg(&log)
        .arg("-o")
        .arg(&bare)
        .arg("--no-objects")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let bare = image::open(&bare).unwrap().to_rgb8();
    assert!(!bare.pixels().any(|p| *p == style.object));
    assert!(bare.pixels().any(|p| *p == style.target));
    // SVG by the name, and by --format whatever the name
    for (name, format) in [("fig.svg", None), ("fig.out", Some("svg"))] {
        let svg = dir.path().join(name);
        let mut cmd = panonav();
        cmd.arg("plot").arg(&log).arg("-o").arg(&svg);
        if let Some(f) = format {
            cmd.args(["--format", f]);
        }
        let out = cmd.output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
        let text = std::fs::read_to_string(&svg).unwrap();
        assert!(text.starts_with("<?xml") && text.trim_end().ends_with("</svg>"));
        assert!(text.contains(">sofa</text>"));
    }
    refused(
        &[
            "plot",
            log.to_str().unwrap(),
            "-o",
            "x.pdf",
            "--format",
            "pdf",
        ],
        &["png or svg"],
    );
}

#[test]
fn eval_live_streams_the_first_workers_episodes_while_they_run() {
    use panonav_agent::testing::LiveClient;
    use std::time::Duration;
    let dir = tempfile::tempdir().unwrap();
    let set = generated_set(dir.path(), "0", "3", &[]);
    let res = dir.path().join("res");
    let mut child = panonav()
        .arg("eval")
        .arg(set.join("episodes.json"))
        .arg("--out")
        .arg(&res)
        // long enough episodes that the evaluation is still running while the client reads
        // (with the closed-loop controller 60 steps ended before a decision reached it)
        .args(["--workers", "2", "--max-steps", "300", "-q"])
        .args(["--live", "127.0.0.1:0", "--live-wait", "60"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lines = stderr_lines(&mut child);
    let a = live_address(&mut child, &lines);
    let mut client = LiveClient::connect(a, "foxglove.websocket.v1").unwrap();
    let (mut images, mut decisions) = (0, 0);
    let t0 = std::time::Instant::now();
    while (images == 0 || decisions == 0) && t0.elapsed() < Duration::from_secs(120) {
        let Some(m) = client
            .next_message(Duration::from_millis(200), true)
            .unwrap()
        else {
            continue;
        };
        assert!(child.try_wait().unwrap().is_none(), "eval exited already");
        match m.topic.as_str() {
            "/camera/1/image" => images += 1,
            "/panonav/decision" => decisions += 1,
            _ => {}
        }
    }
    assert!(
        images > 0 && decisions > 0,
        "{images} images, {decisions} decisions"
    );
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    // every episode has its record: streaming took nothing from the evaluation
    assert_eq!(results_lines(&res).len(), 3);
    std::thread::sleep(Duration::from_millis(200));
    let l = lines.lock().unwrap();
    assert!(
        l.iter()
            .any(|s| s.starts_with("live     ") && s.contains("sent to 1 client")),
        "{l:?}"
    );
}

#[test]
fn run_live_serves_a_viewer_the_views_and_decisions_during_the_episode() {
    use panonav_agent::mcap_log::foxglove::CompressedImage;
    use panonav_agent::testing::LiveClient;
    use std::time::Duration;
    let mut child = panonav()
        .args([
            "run",
            "--target",
            "sofa",
            "--seed",
            "2",
            "--quiet",
            "--live",
            "127.0.0.1:0",
            "--live-wait",
            "60",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let lines = stderr_lines(&mut child);
    let a = live_address(&mut child, &lines);
    assert!(a.ip().is_loopback());
    let mut client = LiveClient::connect(a, "foxglove.websocket.v1").unwrap();
    let (mut image, mut decision) = (None, None);
    let t0 = std::time::Instant::now();
    while (image.is_none() || decision.is_none()) && t0.elapsed() < Duration::from_secs(120) {
        let Some(m) = client
            .next_message(Duration::from_millis(200), true)
            .unwrap()
        else {
            continue;
        };
        // received while the episode still runs
        assert!(
            child.try_wait().unwrap().is_none(),
            "panonav exited already"
        );
        if m.topic == "/camera/2/image" && image.is_none() {
            image = Some(m.decode::<CompressedImage>().unwrap());
        } else if m.topic == "/panonav/decision" && decision.is_none() {
            decision = Some(m.json().unwrap());
        }
    }
    let image = image.expect("a CompressedImage during the episode");
    assert_eq!(image.frame_id, "camera_2");
    assert!(image::load_from_memory(&image.data).is_ok());
    let decision = decision.expect("a decision during the episode");
    assert!(decision["direction"].as_u64().is_some(), "{decision}");
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0));
    std::thread::sleep(Duration::from_millis(200));
    let l = lines.lock().unwrap();
    assert!(
        l.iter()
            .any(|s| s.starts_with("live     ") && s.contains("sent to 1 client")),
        "{l:?}"
    );
}

#[test]
fn live_refuses_a_bad_or_busy_address_clearly() {
    refused(
        &["run", "--live", "nowhere", "--target", "sofa"],
        &["not an address", "HOST:PORT"],
    );
    refused(&["run", "--live-wait", "5"], &["--live"]);
    refused(
        &["run", "--live", "--live-max-viewers", "0"],
        &["the live view's connection cap must be an integer from 1 to 1000"],
    );
    refused(&["run", "--live", "--live-wait", "-1"], &["from 0 to 3600"]);
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port();
    let out = panonav()
        .args(["run", "--target", "sofa", "--quiet", "--live"])
        .arg(format!("127.0.0.1:{port}"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    let e = stderr(&out);
    assert!(
        e.contains(&format!("cannot serve the live view on 127.0.0.1:{port}"))
            && e.contains("--live HOST:PORT")
            && !e.contains("panicked"),
        "{e}"
    );
}

#[test]
fn verbose_logs_model_retries_with_the_servers_retry_after_ms() {
    use panonav_agent::testing::{ScriptedReply, ScriptedServer};
    use std::sync::atomic::{AtomicUsize, Ordering};
    let calls = std::sync::Arc::new(AtomicUsize::new(0));
    let seen = calls.clone();
    let server = ScriptedServer::start(move |_| {
        if seen.fetch_add(1, Ordering::SeqCst) == 0 {
            ScriptedReply::new(503, "busy").with_header("retry-after-ms", "10")
        } else {
            ScriptedReply::chat(r#"{"direction": 1, "found": false, "reason": "ahead"}"#)
        }
    });
    let run = |verbose: bool| {
        let mut cmd = panonav();
        if verbose {
            cmd.arg("-v");
        }
        cmd.args(["run", "--max-steps", "12", "--rig-360", "--llm-url"])
            .arg(server.url())
            .output()
            .unwrap()
    };
    let out = run(true);
    let err = stderr(&out);
    assert!(err.contains("retrying"), "{err}");
    // the wait is the server's retry-after-ms, not the client's backoff
    assert!(err.contains("wait_ms=10"), "{err}");
    calls.store(0, Ordering::SeqCst);
    let quiet = stderr(&run(false));
    assert!(!quiet.contains("retrying"), "{quiet}");
}
