//! Renders the bundled house's panorama repeatedly and prints the time per panorama.
//! `cargo run --release -p panonav-sim --example panorama_timing` (WGPU_BACKEND=gl|vulkan).

use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{capture_panorama, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::{Embodiment, Simulator};
use std::sync::Arc;
use std::time::Instant;

fn main() {
    let scene = Arc::new(generate_house(&HouseSpec::default()).expect("house"));
    let e = Embodiment::default();
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let s = sim.sample_start(1, None, 0.0).expect("start");
    let mut r = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: 640,
            height: 480,
            hfov_deg: 79.0,
        },
    )
    .expect("renderer");
    for gt in [false, true] {
        let mut times = Vec::new();
        for _ in 0..15 {
            let t = Instant::now();
            let p = capture_panorama(&mut r, &s, &e, ViewLayout::Full(6), gt).expect("render");
            times.push(t.elapsed().as_secs_f64() * 1e3);
            assert_eq!(p.views.len(), 6);
        }
        times.sort_by(|a, b| a.total_cmp(b));
        println!(
            "{}  ground truth {gt}: median {:.1} ms, min {:.1} ms",
            r.adapter_description(),
            times[times.len() / 2],
            times[0]
        );
    }
}
