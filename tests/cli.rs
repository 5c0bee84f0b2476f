//! End-to-end tests of the `panonav` command line, as a user runs it.

use std::path::PathBuf;
use std::process::Command;

fn panonav() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_panonav"));
    let xdg = std::env::temp_dir().join("panonav-test-xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    c.env("XDG_RUNTIME_DIR", xdg);
    c
}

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
    assert!(v["metrics"]["spl"].as_f64().unwrap() > 0.3);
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
