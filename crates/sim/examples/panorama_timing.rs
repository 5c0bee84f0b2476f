//! Renders a panorama repeatedly and prints the time per panorama (RGB, and with the
//! ground-truth passes), for the bundled house or a GLB given as the first argument.
//! `cargo run --release -p panonav-sim --example panorama_timing [-- scene.glb [runs [rgb|gt|both
//! [poses|walk]]]]` (`WGPU_BACKEND=gl|vulkan` picks the backend). `poses` (the default) cycles
//! through 4 sampled start poses; `walk` renders as an episode does, a panorama every 4
//! collision-checked random steps (moves and turns) from the first start.
//! `PANONAV_OCCLUSION=off` turns the occlusion culling of large scenes off (to compare).

mod common;

use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{capture_panorama, ViewLayout};
use panonav_sim::{load_scene, Embodiment, LoadOptions, Simulator};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

fn main() {
    panonav_sim::render::ensure_runtime_dir();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let scene = match args.first() {
        Some(p) => load_scene(Path::new(p), &LoadOptions::default()).expect("scene"),
        None => generate_house(&HouseSpec::default()).expect("house"),
    };
    let runs: usize = args.get(1).and_then(|r| r.parse().ok()).unwrap_or(15);
    let scene = Arc::new(scene);
    let e = Embodiment::default();
    let mut sim = Simulator::new(scene.clone(), e.clone(), 0.05, None).expect("simulator");
    let starts: Vec<_> = (0..4)
        .map(|k| sim.sample_start(k + 1, None, 0.0).expect("start"))
        .collect();
    let mut r = common::renderer(&scene);
    println!(
        "{} triangles, {}",
        scene.triangle_count(),
        r.adapter_description()
    );
    let modes: &[bool] = match args.get(2).map(String::as_str) {
        Some("rgb") => &[false],
        Some("gt") => &[true],
        _ => &[false, true],
    };
    let walk = args.get(3).map(String::as_str) == Some("walk");
    let mut walker = common::Walk::new();
    for &gt in modes {
        let mut times = Vec::new();
        let c0 = cpu_ms();
        for k in 0..runs + 2 {
            let s = if walk {
                if k == 0 {
                    sim.reset(starts[0], None).expect("start");
                }
                walker.next(&mut sim)
            } else {
                starts[k % starts.len()]
            };
            let t = Instant::now();
            let p = capture_panorama(&mut r, &s, &e, ViewLayout::Full(6), gt).expect("render");
            if k >= 2 {
                times.push(t.elapsed().as_secs_f64() * 1e3);
            }
            assert_eq!(p.views.len(), 6);
        }
        times.sort_by(|a, b| a.total_cmp(b));
        let cpu = (cpu_ms() - c0) / (runs + 2) as f64;
        println!(
            "ground truth {gt}: median {:.1} ms, min {:.1} ms, max {:.1} ms over {runs} panoramas {}; cpu {cpu:.1} ms per panorama (all threads)",
            times[times.len() / 2],
            times[0],
            times[times.len() - 1],
            if walk { "along a random walk" } else { "at 4 poses" }
        );
    }
}

/// CPU time of this process so far (all threads, user + system), ms.
fn cpu_ms() -> f64 {
    let s = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let f: Vec<&str> = s
        .rsplit(')')
        .next()
        .unwrap_or("")
        .split_whitespace()
        .collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) * 10.0
}
