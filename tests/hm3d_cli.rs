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
    let d = written_split(dir.path());
    evaluated_as_the_native_set(dir.path(), &d);
    scene_info_lists_the_semantics(&d.stage);
}

/// What `episodes to-hm3d` wrote from a generated 3-episode set.
struct Hm3dSplit {
    set: std::path::PathBuf,
    hm3d: std::path::PathBuf,
    split: std::path::PathBuf,
    stage: std::path::PathBuf,
}

/// A generated set written as HM3D's files, with a download's layout and names checked.
fn written_split(dir: &Path) -> Hm3dSplit {
    let set = dir.join("set");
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
    let hm3d = dir.join("data");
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
    Hm3dSplit {
        set,
        hm3d,
        split,
        stage,
    }
}

/// The records of `eval` with `args` into `dir/name`.
fn eval_records(
    dir: &Path,
    name: &str,
    args: &[&std::ffi::OsStr],
) -> (Vec<serde_json::Value>, String) {
    let res = dir.join(name);
    let out = panonav()
        .arg("eval")
        .args(args)
        .arg("--out")
        .arg(&res)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let recs = std::fs::read_to_string(res.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    (recs, String::from_utf8_lossy(&out.stdout).to_string())
}

/// The split evaluates with the offline default under Habitat's protocol, with the episodes'
/// own view points and shortest paths, and walks exactly as the native set does.
fn evaluated_as_the_native_set(dir: &Path, d: &Hm3dSplit) {
    let scenes = d.hm3d.join("scene_datasets");
    let (recs, table) = eval_records(
        dir,
        "res",
        &[
            d.split.as_os_str(),
            "--scenes-dir".as_ref(),
            scenes.as_os_str(),
            "--max-steps".as_ref(),
            "300".as_ref(),
            "-q".as_ref(),
        ],
    );
    assert!(
        table.contains("Success protocol: habitat: Stop within 0.10 m"),
        "{table}"
    );
    assert!(
        table.contains("SR") && table.contains("SPL") && table.contains("GROUND TRUTH"),
        "{table}"
    );
    assert_eq!(recs.len(), 3);
    assert!(recs.iter().all(|r| r["error"].is_null()), "{recs:?}");
    // SPL's shortest path is the distance at reset (habitat-lab #352); the split's own
    // geodesic is kept beside it
    assert!(
        recs.iter().all(|r| r["view_point_source"] == "episode"
            && r["shortest_path_source"] == "computed"
            && r["dataset_geodesic"].as_f64().is_some_and(|d| d > 0.0)),
        "{recs:?}"
    );
    // the same episodes on the native house under the same protocol: the same walks
    let native_set = d.set.join("episodes.json");
    let (native, _) = eval_records(
        dir,
        "native",
        &[
            native_set.as_os_str(),
            "--success".as_ref(),
            "habitat".as_ref(),
            "--max-steps".as_ref(),
            "300".as_ref(),
            "-q".as_ref(),
        ],
    );
    for r in &recs {
        let n = native
            .iter()
            .find(|n| n["episode_id"] == r["episode_id"])
            .unwrap();
        for k in ["success", "steps", "trajectory"] {
            assert_eq!(r[k], n[k], "{k}: HM3D {r} vs native {n}");
        }
        // SPL's shortest path is each one's own distance at reset: the HM3D scene's on its
        // .navmesh, the native's on the built surface; the same walk, within 2 %
        let spl = |x: &serde_json::Value| x["spl"].as_f64().unwrap();
        assert!(
            (spl(r) - spl(n)).abs() <= 0.02 * spl(n).max(1e-6),
            "spl: HM3D {r} vs native {n}"
        );
    }
}

/// `scene info` reads the config above the file: semantics, categories, regions.
fn scene_info_lists_the_semantics(stage: &Path) {
    let out = panonav()
        .args(["scene", "info"])
        .arg(stage)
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
        .arg(stage)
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

/// `house` and a copy of it `dy` metres above: a two-storey house (objects and rooms of both).
fn two_storeys(house: &panonav_sim::Scene, dy: f32) -> panonav_sim::Scene {
    let mut s = house.clone();
    let n = house.objects.len() as u32;
    for (p, &o) in house.primitives.iter().zip(&house.primitive_object) {
        let mut q = p.clone();
        for v in &mut q.positions {
            v.y += dy;
        }
        s.primitives.push(q);
        s.primitive_object.push(if o > 0 { o + n } else { 0 });
    }
    let up = |b: &panonav_sim::scene::Aabb| {
        panonav_sim::scene::Aabb::new(
            b.min + nalgebra::Vector3::y() * dy,
            b.max + nalgebra::Vector3::y() * dy,
        )
    };
    for o in &house.objects {
        let mut c = o.clone();
        c.id += n;
        c.bounds = up(&o.bounds);
        s.objects.push(c);
    }
    for r in &house.rooms {
        s.rooms.push(panonav_sim::scene::Room {
            name: format!("{} upstairs", r.name),
            bounds: up(&r.bounds),
        });
    }
    s
}

#[test]
fn a_two_storey_hm3d_house_runs_each_episode_on_its_own_floor() {
    use panonav_sim::episodes::{generate, habitat, EpisodeSet, SetFormat};
    use panonav_sim::scene::basisu::BasisCodec;
    use panonav_sim::scene::hm3d::export::{
        texture_structure, tile_texture, write_dataset_config, write_hm3d_scene, SemanticPaint,
    };
    use panonav_sim::scene::{load_scene, LoadOptions, TextureEncoding};
    let dir = tempfile::tempdir().unwrap();
    let set = generate::generate_set(
        &generate::SetSpec {
            seed: 4,
            houses: 1,
            episodes_per_house: 2,
            ..Default::default()
        },
        &dir.path().join("gen"),
    )
    .unwrap();
    let house = load_scene(
        &set.episodes[0].scene,
        &LoadOptions {
            ignore_dataset_config: true,
            ..Default::default()
        },
    )
    .unwrap();
    let dy = 3.0;
    let mut both = two_storeys(&house, dy);
    texture_structure(&mut both, tile_texture(1));
    let scenes = dir.path().join("scene_datasets");
    let root = scenes.join("hm3d_v0.2");
    let w = write_hm3d_scene(
        &both,
        &root.join("val").join("00801-TwoStorey00"),
        "TwoStorey00",
        TextureEncoding::Basis(BasisCodec::Etc1s),
        SemanticPaint::Texture,
    )
    .unwrap();
    write_dataset_config(&root, &["val/*/*.basis.glb".to_string()]).unwrap();
    // each episode downstairs and its copy upstairs, goals named by HM3D id
    let n = house.objects.len();
    let mut episodes = Vec::new();
    for storey in 0..2 {
        for e in &set.episodes {
            let mut e = e.clone();
            e.episode_id = format!("{}-{storey}", e.episode_id);
            e.scene = w.stage.clone();
            e.start_position[1] += dy * storey as f32;
            if e.object_category == "tv" {
                e.object_category = "tv_monitor".into();
            }
            for g in &mut e.goals {
                let id: usize = g.object_id.as_deref().unwrap().parse().unwrap();
                g.object_id = Some(w.object_ids[id - 1 + storey * n].to_string());
                if let Some(p) = g.position.as_mut() {
                    p[1] += dy * storey as f32;
                }
                if let Some(b) = g.bbox.as_mut() {
                    b.min[1] += dy * storey as f32;
                    b.max[1] += dy * storey as f32;
                }
                for v in &mut g.view_points {
                    v[1] += dy * storey as f32;
                }
            }
            episodes.push(e);
        }
    }
    // as in Habitat, a category's goals are all its objects in the scene, on both floors: each
    // episode's grid keeps the view points on its own floor
    let k = set.episodes.len();
    for i in 0..k {
        let (lower, upper) = (episodes[i].goals.clone(), episodes[i + k].goals.clone());
        episodes[i].goals.extend(upper);
        let mut all = lower;
        all.extend(std::mem::take(&mut episodes[i + k].goals));
        episodes[i + k].goals = all;
    }
    let split = dir.path().join("objectnav_hm3d_v2").join("val");
    habitat::save(
        &EpisodeSet {
            name: "two".into(),
            format: SetFormat::Habitat,
            episodes,
            warnings: vec![],
        },
        &split,
        "val",
        &scenes,
    )
    .unwrap();
    let res = dir.path().join("res");
    let out = panonav()
        .arg("eval")
        .arg(&split)
        .arg("--scenes-dir")
        .arg(&scenes)
        .arg("--out")
        .arg(&res)
        .args(["--max-steps", "200", "-q", "--habitat-file-order"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", stderr(&out));
    let recs: Vec<serde_json::Value> = std::fs::read_to_string(res.join("results.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(recs.len(), 4);
    for r in &recs {
        assert!(r["error"].is_null(), "{r}");
        let upstairs = r["episode_id"].as_str().unwrap().ends_with("-1");
        assert!(r["distance_to_goal"].is_number(), "{r}");
        // the same walk on both floors: the storeys are the same house, each episode on its own
        let twin = recs
            .iter()
            .find(|o| {
                o["episode_id"].as_str().unwrap()
                    == r["episode_id"].as_str().unwrap().replace("-1", "-0")
            })
            .unwrap();
        if upstairs {
            for k in ["success", "steps", "trajectory"] {
                assert_eq!(r[k], twin[k], "{k}: {r} vs {twin}");
            }
        }
    }
}

#[test]
fn one_surface_holds_both_storeys_and_a_start_with_a_height_stands_on_its_own() {
    use panonav_agent::job::{SceneSource, StartSpec};
    use panonav_sim::house::{generate_house, write_house, HouseSpec};
    use panonav_sim::Embodiment;
    let dy = 3.0;
    let house = generate_house(&HouseSpec::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("two-storeys.glb");
    write_house(&two_storeys(&house, dy), &path).unwrap();
    let source = SceneSource {
        path: Some(path),
        ..Default::default()
    };
    let (_, mut sim) = source.simulator(Embodiment::default()).unwrap();
    // a free place downstairs, and the free place right above it upstairs: two cells
    let c = (0..sim.grid.free.len())
        .find(|&c| sim.grid.free[c] && sim.grid.ground[c].abs() < 0.05 && c % 7 == 0)
        .unwrap();
    let p = sim.grid.cell_center(c);
    let above = sim
        .grid
        .cell_of(&nalgebra::Point3::new(p.x, dy, p.z))
        .unwrap();
    assert!(sim.grid.free[above] && above != c);
    assert!((sim.grid.ground[above] - dy).abs() < 0.05);
    // without stairs the storeys are apart: no path from one to the other
    assert_ne!(sim.grid.component[c], sim.grid.component[above]);
    // x,z: the ground floor; x,y,z upstairs: the upper floor
    let mut stand = |spec: StartSpec| {
        let start = spec.state(&sim, 0.0);
        let cell = sim.grid.cell_of(&start.position).unwrap();
        assert!(sim.grid.free[cell], "the start's cell is navigable");
        sim.reset(start, None).unwrap();
        (sim.grid.ground[cell], sim.state().position.y)
    };
    let (ground, y) = stand(StartSpec::Xz(p.x, p.z));
    assert!(
        ground.abs() < 0.05 && y.abs() < 0.05,
        "floor {ground}, start at {y} m"
    );
    let (upper, y) = stand(StartSpec::Xyz(p.x, dy, p.z));
    assert!(
        (upper - dy).abs() < 0.05,
        "floor {upper} under a start at {dy} m"
    );
    assert!((y - dy).abs() < 0.05, "the start stands at {y} m");
}
