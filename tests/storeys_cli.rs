//! Two-storey houses end to end through the CLI: a generated house's storeys are one navigable
//! surface joined by its stairs (`scene info`), its episode set holds cross-floor episodes, and
//! the evaluation runs every one of them (no error record), the cross-floor ones walking
//! distances that climb the stairs.

mod common;

use common::panonav;

fn ok(args: &[&str]) -> String {
    let out = panonav().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "panonav {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A generated set of `episodes` episodes in one two-storey house under `d`: its folder.
fn two_storey_set(d: &str, episodes: usize) -> String {
    let set = format!("{d}/set");
    let n = episodes.to_string();
    ok(&[
        "episodes",
        "gen",
        "--seed",
        "3",
        "--houses",
        "1",
        "--episodes-per-house",
        &n,
        "--storeys",
        "2",
        "-o",
        &set,
    ]);
    set
}

#[test]
fn a_two_storey_house_is_one_surface_and_its_cross_floor_episodes_all_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let set = two_storey_set(d, 6);
    // the house: two storeys, joined
    let info: serde_json::Value = serde_json::from_str(&ok(&[
        "scene",
        "info",
        &format!("{set}/scenes/house_00.glb"),
        "--json",
    ]))
    .unwrap();
    let storeys = info["storeys"].as_array().unwrap();
    assert_eq!(storeys.len(), 2, "{storeys:?}");
    let upper = storeys[1]["floor_y"].as_f64().unwrap();
    assert!((upper - 2.7).abs() < 0.05, "{storeys:?}");
    assert_eq!(info["storeys_joined"], true);
    assert!(info["objects"]
        .as_array()
        .unwrap()
        .iter()
        .any(|o| o["category"] == "stairs"));
    // the set: episodes on both storeys, some whose goal is only on the other
    let episodes: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(format!("{set}/episodes.json")).unwrap())
            .unwrap();
    let tags: Vec<Vec<String>> = episodes["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| serde_json::from_value(e["tags"].clone()).unwrap())
        .collect();
    let cross = tags
        .iter()
        .filter(|t| t.iter().any(|t| t == "cross-floor"))
        .count();
    assert!(cross >= 1, "{tags:?}");
    assert!(
        tags.iter().any(|t| t.iter().any(|t| t == "storey-1")),
        "{tags:?}"
    );
    // every episode runs: no error record; a cross-floor one's shortest path climbs the stairs
    let out = format!("{d}/eval");
    ok(&[
        "eval",
        &format!("{set}/episodes.json"),
        "--out",
        &out,
        "--success",
        "habitat",
        "--max-steps",
        "60",
        "-q",
    ]);
    let recs: Vec<serde_json::Value> = std::fs::read_to_string(format!("{out}/results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(recs.len(), 6);
    for r in &recs {
        assert!(r["error"].is_null(), "{r}");
        let shortest = r["computed_shortest_path"].as_f64().unwrap();
        assert!(shortest.is_finite() && shortest > 0.0, "{r}");
        if r["tags"]
            .as_array()
            .unwrap()
            .iter()
            .any(|t| t == "cross-floor")
        {
            // at least the flight's run and rise (3.4 m along, 2.7 m up)
            assert!(shortest > 4.3, "{r}");
        }
    }
}

#[test]
fn the_hm3d_export_ships_a_navmesh_that_run_and_eval_use_and_say_so() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let set = two_storey_set(d, 3);
    let hm3d = format!("{d}/hm3d");
    ok(&[
        "episodes",
        "to-hm3d",
        &format!("{set}/episodes.json"),
        "--textures",
        "png",
        "-o",
        &hm3d,
    ]);
    let stage = glob_one(
        &format!("{hm3d}/scene_datasets/hm3d_v0.2/val"),
        ".basis.glb",
    );
    let navmesh = stage.replace(".basis.glb", ".basis.navmesh");
    assert!(std::path::Path::new(&navmesh).is_file(), "{navmesh}");
    // scene info reads it beside the scene, and the stairs join the storeys on it too
    let info: serde_json::Value =
        serde_json::from_str(&ok(&["scene", "info", &stage, "--json"])).unwrap();
    assert_eq!(info["surface"]["kind"], "file", "{}", info["surface"]);
    assert_eq!(info["storeys_joined"], true);
    let built: serde_json::Value = serde_json::from_str(&ok(&[
        "scene",
        "info",
        &stage,
        "--json",
        "--navmesh",
        "build",
    ]))
    .unwrap();
    assert_eq!(built["surface"]["kind"], "built");
    // a Recast navmesh of the scene built at load joins them too
    let recast: serde_json::Value = serde_json::from_str(&ok(&[
        "scene",
        "info",
        &stage,
        "--json",
        "--navmesh",
        "recast",
    ]))
    .unwrap();
    assert_eq!(recast["surface"]["kind"], "recast");
    assert_eq!(recast["storeys_joined"], true);
    // eval: each record and the summary say which surface
    let out = format!("{d}/eval");
    let out_err = panonav()
        .args([
            "eval",
            &format!("{hm3d}/objectnav_hm3d_v2/val"),
            "--scenes-dir",
            &format!("{hm3d}/scene_datasets"),
            "--out",
            &out,
            "--max-steps",
            "30",
            "-q",
        ])
        .output()
        .unwrap();
    assert!(
        out_err.status.success(),
        "{}",
        String::from_utf8_lossy(&out_err.stderr)
    );
    let summary = std::fs::read_to_string(format!("{out}/summary.json")).unwrap();
    assert!(
        summary.contains("the scene's .navmesh (3 episodes)"),
        "{summary}"
    );
    let recs = std::fs::read_to_string(format!("{out}/results.jsonl")).unwrap();
    assert!(
        recs.lines()
            .all(|l| l.contains(r#""surface":{"kind":"file""#)),
        "{recs}"
    );
    // a broken navmesh is an error naming it and what to do, not a panic
    std::fs::write(&navmesh, b"MSET but not really").unwrap();
    let bad = panonav().args(["scene", "info", &stage]).output().unwrap();
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success());
    assert!(
        err.contains(".basis.navmesh")
            && err.contains("--navmesh build")
            && !err.contains("panicked"),
        "{err}"
    );
}

/// The one file under `dir` (recursively) whose name ends with `suffix`.
fn glob_one(dir: &str, suffix: &str) -> String {
    let mut found = Vec::new();
    let mut stack = vec![std::path::PathBuf::from(dir)];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.to_string_lossy().ends_with(suffix) {
                found.push(p.to_string_lossy().into_owned());
            }
        }
    }
    assert_eq!(found.len(), 1, "{found:?}");
    found.remove(0)
}
