//! Render speed: milliseconds per six-view 640x480 panorama, per backend, against pyrender.
//!
//! Run: `cargo bench -p panonav-sim --bench render` (release). The bench writes the furnished
//! house (needs `../shared/assets/furniture/catalog`), the bundled house and a ~200k-triangle
//! version of it as GLB files, then runs itself once per wgpu
//! backend as a child process (`WGPU_BACKEND=vulkan`, then `WGPU_BACKEND=gl`) so that each
//! backend gets a fresh process; with `WGPU_BACKEND` already set it measures only that one.
//! Each child renders the same six camera poses (median of 20 panoramas after 3 warm-up
//! panoramas), RGB only and with the ground-truth passes (instance ids + depth) on, the two
//! alternating; the ground truth's ratio is the median of the 20 per-pair ratios.
//! Then it runs `benches/pyrender_panorama.py` on the same GLBs and poses (pyrender's
//! OffscreenRenderer, `PYOPENGL_PLATFORM=egl` unless set, falling back to osmesa) and prints
//! pyrender_ms / panonav_ms. Needs `pip install pyrender trimesh PyOpenGL`; without it the
//! bench still prints panonav's figures and says why pyrender did not run.
//! `PANONAV_PYTHON` picks the interpreter (default `python3`).
//!
//! Goals (issue 16), each printed beside its figure: on the furnished 34k-triangle house
//! (photo-textured furniture) RGB ≥ 40x faster than pyrender in the same run and the
//! ground-truth passes ≤ 1.3x the RGB time; the 200k-triangle house ≤ 100 ms RGB. habitat-sim's
//! figure on this CPU kind (28 ms, 27x pyrender, on a 38k-triangle house) is printed as a
//! reference; it cannot run in this bench.

mod common;

use common::{bundled_house, cores, densified, furnished_house, median, percentile, verdict};
use nalgebra::Point3;
use panonav_sim::house::write_house;
use panonav_sim::render::{capture_panorama, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::scene::write_glb;
use panonav_sim::{load_scene, AgentState, Embodiment, LoadOptions, Scene, Simulator};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Arc;
use std::time::Instant;

const RUNS: usize = 20;
const WARMUP: usize = 3;

fn intrinsics(e: &Embodiment) -> CameraIntrinsics {
    CameraIntrinsics {
        width: e.image_width,
        height: e.image_height,
        hfov_deg: e.hfov_deg,
    }
}

/// Child mode: measure every scene (`label=path=x,y,z,yaw|...`) with this process's backend,
/// print `RESULT {json}` lines.
fn child(scenes: &str) {
    let e = Embodiment::default();
    for item in scenes.split('|') {
        let mut parts = item.split('=');
        let (label, path, pose) = (
            parts.next().unwrap(),
            parts.next().unwrap(),
            parts.next().unwrap(),
        );
        let v: Vec<f32> = pose.split(',').map(|x| x.parse().unwrap()).collect();
        let state = AgentState::new(Point3::new(v[0], v[1], v[2]), v[3]);
        let t = Instant::now();
        let scene = load_scene(Path::new(path), &LoadOptions::default()).unwrap();
        let load_ms = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        let mut r = match Renderer::new(&scene, intrinsics(&e)) {
            Ok(r) => r,
            Err(err) => {
                println!(
                    "RESULT {}",
                    json!({"scene": label, "error": err.to_string()})
                );
                continue;
            }
        };
        let init_ms = t.elapsed().as_secs_f64() * 1e3;
        // RGB and ground-truth panoramas alternate (which comes first alternates too), so that
        // the ratio compares panoramas taken moments apart on this shared, noisy machine: the
        // ratio printed is the median of the per-pair ratios
        let mut render = |gt: bool| {
            let t = Instant::now();
            let p = capture_panorama(&mut r, &state, &e, ViewLayout::Full(6), gt).unwrap();
            (t.elapsed().as_secs_f64() * 1e3, p)
        };
        for _ in 0..WARMUP {
            render(false);
            render(true);
        }
        let (mut rgb_ms, mut gt_ms) = (Vec::new(), Vec::new());
        let (mut rgb, mut gt) = (None, None);
        for k in 0..RUNS {
            for gt_pass in [k % 2 == 1, k % 2 == 0] {
                let (ms, p) = render(gt_pass);
                if gt_pass {
                    gt_ms.push(ms);
                    gt = Some(p);
                } else {
                    rgb_ms.push(ms);
                    rgb = Some(p);
                }
            }
        }
        let (rgb, gt) = (rgb.unwrap(), gt.unwrap());
        let pair_ratios: Vec<f64> = gt_ms.iter().zip(&rgb_ms).map(|(g, c)| g / c).collect();
        let (w, h) = (e.image_width as usize, e.image_height as usize);
        let centre_depth: Vec<f32> = gt
            .views
            .iter()
            .map(|v| v.view.depth.as_ref().unwrap()[(h / 2) * w + w / 2])
            .collect();
        let covered: Vec<f64> = gt
            .views
            .iter()
            .map(|v| {
                let d = v.view.depth.as_ref().unwrap();
                d.iter().filter(|&&x| x > 0.0).count() as f64 / d.len() as f64
            })
            .collect();
        let mean_rgb: Vec<f64> = rgb
            .views
            .iter()
            .map(|v| {
                v.view.rgb.as_raw().iter().map(|&b| b as f64).sum::<f64>() / (w * h * 3) as f64
            })
            .collect();
        println!(
            "RESULT {}",
            json!({
                "scene": label,
                "backend": r.backend(),
                "adapter": r.adapter_description(),
                "triangles": scene.triangle_count(),
                "load_ms": load_ms,
                "init_ms": init_ms,
                "rgb_ms_median": median(&rgb_ms),
                "rgb_ms_p90": percentile(&rgb_ms, 0.9),
                "gt_ms_median": median(&gt_ms),
                "gt_ms_p90": percentile(&gt_ms, 0.9),
                "gt_ratio_median": median(&pair_ratios),
                "runs": RUNS,
                "centre_depth_m": centre_depth,
                "covered_fraction": covered,
                "mean_rgb": mean_rgb,
            })
        );
    }
}

/// Runs this binary as a child with `WGPU_BACKEND=backend`; its RESULT lines, or why it failed.
fn run_backend(backend: &str, scenes: &str) -> Result<Vec<Value>, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let out = Command::new(exe)
        .env("WGPU_BACKEND", backend)
        .env("PANONAV_RENDER_CHILD_SCENES", scenes)
        .output()
        .map_err(|e| format!("cannot start the child: {e}"))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let results: Vec<Value> = stdout
        .lines()
        .filter_map(|l| l.strip_prefix("RESULT "))
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    if !out.status.success() || results.is_empty() {
        let err = String::from_utf8_lossy(&out.stderr);
        // the panic message (the lines after "panicked at"), not the backtrace
        let lines: Vec<&str> = err.lines().collect();
        let at = lines.iter().position(|l| l.contains("panicked at"));
        let tail = match at {
            Some(i) => lines[i..]
                .iter()
                .take_while(|l| !l.starts_with("stack backtrace"))
                .copied()
                .collect::<Vec<_>>()
                .join(" / "),
            None => lines
                .iter()
                .rev()
                .take(4)
                .copied()
                .collect::<Vec<_>>()
                .join(" / "),
        };
        return Err(format!("child exited with {}: {tail}", out.status));
    }
    Ok(results)
}

/// Runs the pyrender script on one GLB; its JSON, or why it could not run.
fn run_pyrender(glb: &Path, poses: &Path, yfov: f32, platform: &str) -> Result<Value, String> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/pyrender_panorama.py");
    let python = std::env::var("PANONAV_PYTHON").unwrap_or_else(|_| "python3".into());
    let out = Command::new(&python)
        .arg(script)
        .arg("--glb")
        .arg(glb)
        .arg("--poses")
        .arg(poses)
        .arg("--yfov")
        .arg(yfov.to_string())
        .arg("--runs")
        .arg("10")
        .arg("--warmup")
        .arg("3")
        .env("PYOPENGL_PLATFORM", platform)
        .output()
        .map_err(|e| format!("cannot run {python}: {e}"))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    let v: Value = stdout
        .lines()
        .rev()
        .find_map(|l| serde_json::from_str(l).ok())
        .ok_or_else(|| {
            format!(
                "{python} {script} printed no JSON (exit {}): {}",
                out.status,
                String::from_utf8_lossy(&out.stderr)
                    .lines()
                    .rev()
                    .take(4)
                    .collect::<Vec<_>>()
                    .join(" | ")
            )
        })?;
    if v["ok"].as_bool() != Some(true) {
        return Err(format!(
            "pyrender failed with PYOPENGL_PLATFORM={platform}: {}",
            v["error"].as_str().unwrap_or("unknown error")
        ));
    }
    Ok(v)
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or(f64::NAN)
}

/// A pose in the middle of the scene's living room, on a navigable cell, and the six
/// camera poses of its panorama as row-major `world_from_camera` matrices (for pyrender).
fn living_room_pose(house: &Scene, e: &Embodiment) -> (AgentState, Vec<Vec<f32>>) {
    let sim =
        Simulator::new(Arc::new(house.clone()), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let living = house
        .rooms
        .iter()
        .find(|r| r.name == "living room")
        .expect("a living room");
    let c = living.bounds.center();
    let cell = sim
        .grid
        .nearest_free(&Point3::new(c.x, 0.0, c.z), 2.0)
        .expect("a free cell in the living room");
    let state = AgentState::new(sim.grid.cell_center(cell), 0.3);
    let cams = ViewLayout::Full(6)
        .directions()
        .iter()
        .map(|&(_, a)| {
            let m = state
                .world_from_camera(e.camera_height, -a.to_radians())
                .to_homogeneous();
            (0..4)
                .flat_map(|r| (0..4).map(move |c| m[(r, c)]))
                .collect()
        })
        .collect();
    (state, cams)
}

/// One scene of the bench: its GLB, the pose, and the speed goals that apply to it.
struct BenchScene {
    label: &'static str,
    glb: PathBuf,
    triangles: usize,
    state: AgentState,
    poses_json: PathBuf,
    /// The issue-16 goals: pyrender / panonav RGB at least this (the furnished house).
    min_pyrender_ratio: Option<f64>,
    /// RGB at most this many ms (the 200k house).
    max_rgb_ms: Option<f64>,
    /// Ground truth at most this times RGB (the furnished house).
    max_gt_ratio: Option<f64>,
}

fn main() {
    // the children inherit it
    panonav_sim::render::ensure_runtime_dir();
    if let Ok(scenes) = std::env::var("PANONAV_RENDER_CHILD_SCENES") {
        child(&scenes);
        return;
    }
    if cfg!(debug_assertions) {
        eprintln!(
            "warning: built without optimisations; run `cargo bench -p panonav-sim --bench render`"
        );
    }
    println!(
        "panonav-sim bench (render): {} cores available, release={}, 6 views of 640x480 per panorama, median of {RUNS} after {WARMUP} warm-up",
        cores(),
        !cfg!(debug_assertions)
    );
    let e = Embodiment::default();
    let dir = tempfile::tempdir().unwrap();
    let yfov = intrinsics(&e).vfov_rad();
    let mut scenes: Vec<BenchScene> = Vec::new();
    let mut add = |label: &'static str,
                   house: &Scene,
                   glb: PathBuf,
                   min_pyrender_ratio,
                   max_rgb_ms,
                   max_gt_ratio| {
        let (state, cams) = living_room_pose(house, &e);
        let poses_json = dir.path().join(format!("{}.poses.json", scenes.len()));
        std::fs::write(&poses_json, serde_json::to_vec(&cams).unwrap()).unwrap();
        scenes.push(BenchScene {
            label,
            glb,
            triangles: house.triangle_count(),
            state,
            poses_json,
            min_pyrender_ratio,
            max_rgb_ms,
            max_gt_ratio,
        });
    };
    match furnished_house(dir.path()) {
        Ok((house, glb)) => add("furnished house", &house, glb, Some(40.0), None, Some(1.3)),
        Err(why) => println!("furnished house: not measured: {why}"),
    }
    let house = bundled_house();
    let house_glb = dir.path().join("house.glb");
    write_house(&house, &house_glb).unwrap();
    add("bundled house", &house, house_glb, None, None, None);
    let dense = densified(&house, 200_000);
    let dense_glb = dir.path().join("house200k.glb");
    write_glb(&dense, &dense_glb).unwrap();
    add("200k house", &dense, dense_glb, None, Some(100.0), None);
    for s in &scenes {
        let p = s.state.position;
        println!(
            "scene: {} {} triangles; pose ({:.2}, {:.2}, {:.2}) yaw {:.2} in the living room",
            s.label, s.triangles, p.x, p.y, p.z, s.state.yaw
        );
    }
    let spec = scenes
        .iter()
        .map(|s| {
            let p = s.state.position;
            format!(
                "{}={}={},{},{},{}",
                s.label,
                s.glb.display(),
                p.x,
                p.y,
                p.z,
                s.state.yaw
            )
        })
        .collect::<Vec<_>>()
        .join("|");
    let backends: Vec<String> = match std::env::var("WGPU_BACKEND") {
        Ok(b) => vec![b],
        Err(_) => vec!["vulkan".into(), "gl".into()],
    };
    let mut results: Vec<(String, Result<Vec<Value>, String>)> = Vec::new();
    for b in &backends {
        println!("measuring WGPU_BACKEND={b} ...");
        results.push((b.clone(), run_backend(b, &spec)));
    }
    // pyrender on the same files and poses
    let py = measure_pyrender(&scenes, yfov);
    print_panonav(&results, &scenes, &py);
    print_pyrender(&py);
    // the same poses: centre depths agree between the two renderers
    print_centre_depths(&results, &py);
}

/// pyrender's figures per scene (its label), or why it was not measured.
type Pyrender = Vec<(&'static str, Result<Value, String>)>;
/// The children's rows per backend, or why the backend was not measured.
type Backends = [(String, Result<Vec<Value>, String>)];

/// pyrender on the same files and poses: EGL, else OSMesa (or `PYOPENGL_PLATFORM`).
fn measure_pyrender(scenes: &[BenchScene], yfov: f32) -> Pyrender {
    let mut py: Pyrender = Vec::new();
    let requested = std::env::var("PYOPENGL_PLATFORM").ok();
    for s in scenes {
        println!("measuring pyrender on the {} ...", s.label);
        let platforms: Vec<String> = match &requested {
            Some(p) => vec![p.clone()],
            None => vec!["egl".into(), "osmesa".into()],
        };
        let mut errors = Vec::new();
        let mut got = None;
        for pf in &platforms {
            match run_pyrender(&s.glb, &s.poses_json, yfov, pf) {
                Ok(v) => {
                    got = Some(v);
                    break;
                }
                Err(err) => errors.push(err),
            }
        }
        py.push((s.label, got.ok_or_else(|| errors.join("; then "))));
    }

    py
}

/// The table of panonav's panoramas per backend and scene, with the goals.
fn print_panonav(results: &Backends, scenes: &[BenchScene], py: &Pyrender) {
    println!();
    println!(
        "{:<58} {:>10} {:>10} {:>9}  {:<30} verdict",
        "panorama (6 x 640x480)", "median ms", "p90 ms", "tris", "goal"
    );
    println!("{}", "-".repeat(128));
    for (b, r) in results {
        match r {
            Err(err) => println!("WGPU_BACKEND={b}: not measured: {err}"),
            Ok(rows) => {
                for v in rows {
                    let label = v["scene"].as_str().unwrap_or("?");
                    let Some(s) = scenes.iter().find(|s| s.label == label) else {
                        continue;
                    };
                    if let Some(err) = v["error"].as_str() {
                        println!("WGPU_BACKEND={b} {label}: no renderer: {err}");
                        continue;
                    }
                    let (rgb, gt) = (f(v, "rgb_ms_median"), f(v, "gt_ms_median"));
                    let pm = py
                        .iter()
                        .find(|(l, _)| *l == label)
                        .and_then(|(_, r)| r.as_ref().ok())
                        .map(|v| f(v, "panorama_ms_median"));
                    let rgb_goal = match (s.max_rgb_ms, s.min_pyrender_ratio, pm) {
                        (Some(max), _, _) => {
                            (format!("≤ {max:.0} ms [issue 16]"), verdict(rgb <= max))
                        }
                        (None, Some(min), Some(pm)) => (
                            format!("≥ {min:.0}x pyrender [issue 16]: {:.1}x", pm / rgb),
                            verdict(pm / rgb >= min),
                        ),
                        (None, Some(min), None) => {
                            (format!("≥ {min:.0}x pyrender: no pyrender"), "-")
                        }
                        _ => ("- (informative)".to_string(), "-"),
                    };
                    // the median of per-pair ratios (see `child`), not a ratio of medians
                    let ratio = f(v, "gt_ratio_median");
                    let gt_goal = match s.max_gt_ratio {
                        Some(max) => (
                            format!("≤ {max:.1}x RGB [issue 16]: {ratio:.2}x"),
                            verdict(ratio <= max),
                        ),
                        None => (format!("- ({ratio:.2}x RGB)"), "-"),
                    };
                    for (kind, m, p90, (goal, verdict_s)) in [
                        ("RGB", rgb, f(v, "rgb_ms_p90"), rgb_goal),
                        ("RGB + instance + depth", gt, f(v, "gt_ms_p90"), gt_goal),
                    ] {
                        println!(
                            "{:<58} {:>10.1} {:>10.1} {:>9}  {:<30} {}",
                            format!("{b} {label}, {kind}"),
                            m,
                            p90,
                            v["triangles"].as_u64().unwrap_or(0),
                            goal,
                            verdict_s
                        );
                    }
                }
                if let Some(v) = rows.first() {
                    println!("    adapter: {}", v["adapter"].as_str().unwrap_or("?"));
                }
            }
        }
    }
}

fn print_pyrender(py: &Pyrender) {
    println!();
    for (label, r) in py {
        match r {
            Err(err) => println!("pyrender {label}: not measured: {err}"),
            Ok(v) => {
                println!(
                    "pyrender {label}: {:.1} ms per panorama (median of {}, colour + depth read back), PYOPENGL_PLATFORM={}, {}, {} triangles",
                    f(v, "panorama_ms_median"),
                    v["runs"],
                    v["platform"].as_str().unwrap_or("?"),
                    v["gl_renderer"].as_str().unwrap_or("?"),
                    v["triangles"]
                );
            }
        }
    }
    println!("habitat-sim (measured on this CPU kind, not in this run): 28 ms per six-view panorama of a 38k-triangle textured house, 27x faster than pyrender-EGL on it");
}

/// Centre depth per view from both renderers at the same poses.
fn print_centre_depths(results: &Backends, py: &Pyrender) {
    for (b, r) in results {
        if let Ok(rows) = r {
            for v in rows {
                let label = v["scene"].as_str().unwrap_or("?");
                let theirs = py
                    .iter()
                    .find(|(l, _)| *l == label)
                    .and_then(|(_, r)| r.as_ref().ok())
                    .map(|p| p["centre_depth_m"].clone());
                let fmt = |a: &Value| {
                    a.as_array().map(|a| {
                        a.iter()
                            .map(|x| format!("{:.2}", x.as_f64().unwrap_or(0.0)))
                            .collect::<Vec<_>>()
                            .join(" ")
                    })
                };
                println!(
                    "centre depth per view (m), {label}: panonav {b} [{}], pyrender [{}]",
                    fmt(&v["centre_depth_m"]).unwrap_or_default(),
                    theirs.as_ref().and_then(fmt).unwrap_or_default()
                );
            }
        }
    }
}
