//! An ObjectNav HM3D v2 split over HM3D v0.2 scenes, in exactly the files of a download
//! (written by `panonav episodes to-hm3d` from a generated house: Z-up `.basis.glb` with
//! Basis textures, `.semantic.glb` + `.semantic.txt`, the scene dataset config, episodes with
//! HM3D object ids and view points), evaluated as a user with HM3D would: no conversion.

mod common;

use common::panonav;
use std::io::Read;
use std::path::Path;

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).to_string()
}

fn gz_json(path: &Path) -> serde_json::Value {
    let mut s = String::new();
    flate2::read::GzDecoder::new(std::fs::File::open(path).unwrap())
        .read_to_string(&mut s)
        .unwrap();
    serde_json::from_str(&s).unwrap()
}

#[test]
fn an_objectnav_hm3d_v2_split_evaluates_end_to_end_and_scene_info_lists_its_semantics() {
    let dir = tempfile::tempdir().unwrap();
    let set = dir.path().join("set");
    let out = panonav()
        .args([
            "episodes",
            "gen",
            "--seed",
            "3",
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
    let hm3d = dir.path().join("data");
    let out = panonav()
        .args(["episodes", "to-hm3d"])
        .arg(set.join("episodes.json"))
        .arg("-o")
        .arg(&hm3d)
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("panonav eval"), "{err}");
    // the layout and names of a download
    let root = hm3d.join("scene_datasets").join("hm3d_v0.2");
    assert!(root
        .join("hm3d_annotated_basis.scene_dataset_config.json")
        .is_file());
    let scene_dir = std::fs::read_dir(root.join("val"))
        .unwrap()
        .next()
        .unwrap()
        .unwrap()
        .path();
    let folder = scene_dir.file_name().unwrap().to_string_lossy().to_string();
    let hash = folder.split_once('-').unwrap().1.to_string();
    assert_eq!(hash.len(), 11);
    let stage = scene_dir.join(format!("{hash}.basis.glb"));
    for f in [
        &stage,
        &scene_dir.join(format!("{hash}.semantic.glb")),
        &scene_dir.join(format!("{hash}.semantic.txt")),
    ] {
        assert!(f.is_file(), "{}", f.display());
    }
    let split = hm3d.join("objectnav_hm3d_v2").join("val");
    let content = gz_json(&split.join("content").join(format!("{hash}.json.gz")));
    let ep = &content["episodes"][0];
    assert_eq!(
        ep["scene_id"],
        format!("hm3d_v0.2/val/{folder}/{hash}.basis.glb")
    );
    let goals = content["goals_by_category"].as_object().unwrap();
    assert!(
        goals
            .keys()
            .all(|k| k.starts_with(&format!("{hash}.basis.glb_"))),
        "{goals:?}"
    );
    let cats = ["chair", "bed", "plant", "toilet", "tv_monitor", "sofa"];
    assert!(content["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .all(|e| cats.contains(&e["object_category"].as_str().unwrap())));
    // the evaluation, with the offline default (ground-truth parser, heuristic planner)
    let res = dir.path().join("res");
    let out = panonav()
        .arg("eval")
        .arg(&split)
        .arg("--scenes-dir")
        .arg(hm3d.join("scene_datasets"))
        .arg("--out")
        .arg(&res)
        .args(["--max-steps", "300", "-q"])
        .output()
        .unwrap();
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(0), "{err}");
    let table = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        table.contains("Success protocol: habitat: Stop within 0.10 m"),
        "{table}"
    );
    assert!(
        table.contains("SR") && table.contains("SPL") && table.contains("GROUND TRUTH"),
        "{table}"
    );
    let recs: Vec<serde_json::Value> = std::fs::read_to_string(res.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(recs.len(), 3);
    assert!(recs.iter().all(|r| r["error"].is_null()), "{recs:?}");
    assert!(
        recs.iter()
            .all(|r| r["view_point_source"] == "episode" && r["shortest_path_source"] == "episode"),
        "{recs:?}"
    );
    // scene info reads the config above the file: semantics, categories, regions
    let out = panonav()
        .args(["scene", "info"])
        .arg(&stage)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    let info = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        info.contains("semantics  HM3D:") && info.contains("couch"),
        "{info}"
    );
    assert!(info.contains("rooms      region 0"), "{info}");
    assert!(
        info.contains("  sofa\n") && info.contains("(annotated 'couch', id "),
        "{info}"
    );
    assert!(!stderr(&out).contains("warning"), "{}", stderr(&out));
    let out = panonav()
        .args(["scene", "info", "--json"])
        .arg(&stage)
        .output()
        .unwrap();
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["semantics"]["annotated_instances"].as_u64().unwrap() > 10);
    assert!(v["objects"]
        .as_array()
        .unwrap()
        .iter()
        .all(|o| o["source_id"].is_u64() && o["raw_category"].is_string()));
}
