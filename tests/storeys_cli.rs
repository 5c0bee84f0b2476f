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

#[test]
fn a_two_storey_house_is_one_surface_and_its_cross_floor_episodes_all_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let set = format!("{d}/set");
    ok(&[
        "episodes",
        "gen",
        "--seed",
        "3",
        "--houses",
        "1",
        "--episodes-per-house",
        "6",
        "--storeys",
        "2",
        "-o",
        &set,
    ]);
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
