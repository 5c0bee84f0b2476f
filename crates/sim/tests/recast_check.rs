//! PanoNav's shortest paths against an independent navmesh: a generated two-storey set's every
//! episode, same-floor and cross-floor, within 5 % of the path Detour finds on a Recast navmesh
//! of the same triangles (recast-navigation-js 0.43, the C++ Recast and Detour compiled to
//! WebAssembly, run by `scripts/recast-check.mjs` in Node). The npm packages are installed by
//! `bash scripts/install-deps.sh --test` in `target/node-viewer` (`PANONAV_NODE_MODULES`
//! points elsewhere); the input is written by the `navmesh_input` example, which `cargo test`
//! builds.

use panonav_sim::episodes::generate::{generate_into, SetSpec};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn node_modules() -> PathBuf {
    let dir = std::env::var_os("PANONAV_NODE_MODULES")
        .map(PathBuf::from)
        .unwrap_or_else(|| repo().join("target/node-viewer/node_modules"));
    assert!(
        dir.join("@recast-navigation/generators/package.json")
            .is_file(),
        "recast-navigation-js is not installed in {}: run `bash scripts/install-deps.sh --test`, \
         or set PANONAV_NODE_MODULES",
        dir.display()
    );
    dir
}

/// The `navmesh_input` example beside this test's binary (target/PROFILE/examples).
fn navmesh_input() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(Path::parent).unwrap();
    let p = profile_dir
        .join("examples")
        .join(format!("navmesh_input{}", std::env::consts::EXE_SUFFIX));
    assert!(
        p.is_file(),
        "{} is missing: `cargo test` builds the examples",
        p.display()
    );
    p
}

/// `navmesh_input EPISODES INPUT ARGS...`, then `recast-check.mjs INPUT CHECK_ARGS...`: its
/// table (the run must succeed).
fn check(episodes: &Path, input: &Path, args: &[&str], check_args: &[&str]) -> String {
    let out = Command::new(navmesh_input())
        .arg(episodes)
        .arg(input)
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = Command::new("node")
        .arg(repo().join("scripts/recast-check.mjs"))
        .arg(input)
        .args(check_args)
        .env("NODE_PATH", node_modules())
        .output()
        .expect("node (installed by scripts/install-deps.sh --test)");
    let table = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{table}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    table
}

/// The generated two-storey set both tests check (one house, six episodes).
fn two_storey_set(dir: &Path) -> (panonav_sim::episodes::EpisodeSet, PathBuf) {
    let spec = SetSpec {
        seed: 3,
        houses: 1,
        episodes_per_house: 6,
        storeys: 2,
        ..Default::default()
    };
    generate_into(&spec, false, dir).unwrap()
}

#[test]
fn navmeshes_cross_between_panonav_and_detour() {
    let dir = tempfile::tempdir().unwrap();
    let (set, path) = two_storey_set(dir.path());
    let scene = &set.episodes[0].scene;
    let exported = dir.path().join("detour");
    let ours = dir.path().join("ours");
    std::fs::create_dir_all(&exported).unwrap();
    std::fs::create_dir_all(&ours).unwrap();
    // 1. Detour's navmesh, written by recast-navigation-js, read by PanoNav (beside the scene,
    //    `--navmesh auto`): PanoNav's distances on its polygons within 5 % of Detour's own
    let input = dir.path().join("input.json");
    let export_arg = format!("--export-dir={}", exported.display());
    check(&path, &input, &[], &[&export_arg]);
    let name = scene.with_extension("navmesh");
    let name = name.file_name().unwrap();
    std::fs::copy(exported.join(name), scene.with_extension("navmesh")).unwrap();
    let table = check(&path, &input, &["--navmesh", "auto"], &[]);
    assert!(table.contains("6 of 6 episodes within 5 %"), "{table}");
    std::fs::remove_file(scene.with_extension("navmesh")).unwrap();
    // 2. PanoNav's Recast navmesh (rerecast, the file `episodes to-hm3d` writes), imported by
    //    Detour: Detour's paths on it within 5 % of PanoNav's built surface
    let ours_arg = ours.display().to_string();
    let import_arg = format!("--import-dir={}", ours.display());
    let table = check(
        &path,
        &input,
        &["--write-navmesh", &ours_arg],
        &[&import_arg],
    );
    assert!(table.contains("6 of 6 episodes within 5 %"), "{table}");
    assert!(table.contains("imported"), "{table}");
}

#[test]
fn every_shortest_path_of_a_two_storey_set_is_within_5_percent_of_detours() {
    let dir = tempfile::tempdir().unwrap();
    let (set, path) = two_storey_set(dir.path());
    let cross = set
        .episodes
        .iter()
        .filter(|e| e.tags.iter().any(|t| t == "cross-floor"))
        .count();
    assert!(cross >= 1, "the set has no cross-floor episode");
    let input = dir.path().join("input.json");
    let table = check(&path, &input, &[], &[]);
    assert!(table.contains("6 of 6 episodes within 5 %"), "{table}");
    // the cross-floor rows are there, with finite paths on both sides
    let rows: Vec<&str> = table
        .lines()
        .filter(|l| l.contains("cross-floor"))
        .collect();
    assert_eq!(rows.len(), cross, "{table}");
    assert!(rows.iter().all(|r| !r.contains('∞')), "{table}");
}
