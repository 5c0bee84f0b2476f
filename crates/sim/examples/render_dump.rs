//! Renders the six-view panoramas (with ground truth) of a scene at sampled start poses and
//! writes each view's raw bytes (`NNN-V.rgb`, `.ids` u32, `.depth` f32, little-endian) to a
//! folder, so that two builds of the renderer can be compared pixel by pixel.
//! `cargo run --release -p panonav-sim --example render_dump -- scene.glb POSES OUT_DIR [walk]`
//! (`WGPU_BACKEND=gl|vulkan` picks the backend); `walk`: the poses are a collision-checked
//! random walk from the first start, a panorama every 4 steps (as an episode renders), instead
//! of sampled starts. `PANONAV_OCCLUSION=off` turns the occlusion culling of large scenes off.

mod common;

use panonav_sim::render::{capture_panorama, ViewLayout};
use panonav_sim::{load_scene, Embodiment, LoadOptions, Simulator};
use std::path::Path;
use std::sync::Arc;

fn main() {
    panonav_sim::render::ensure_runtime_dir();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (glb, poses, out, walk) = match &args[..] {
        [g, p, o] => (g, p, o, false),
        [g, p, o, w] if w == "walk" => (g, p, o, true),
        _ => {
            eprintln!("usage: render_dump SCENE.glb POSES OUT_DIR [walk]");
            std::process::exit(2);
        }
    };
    let poses: u64 = poses.parse().expect("POSES is a number");
    let scene = Arc::new(load_scene(Path::new(glb), &LoadOptions::default()).expect("scene"));
    let e = Embodiment::default();
    let mut sim = Simulator::new(scene.clone(), e.clone(), 0.05, None).expect("simulator");
    let mut r = common::renderer(&scene);
    let out = Path::new(out);
    std::fs::create_dir_all(out).expect("output folder");
    let mut walker = common::Walk::new();
    for k in 0..poses {
        let s = if walk {
            if k == 0 {
                let start = sim.sample_start(1, None, 0.0).expect("start");
                sim.reset(start, None).expect("start");
            }
            walker.next(&mut sim)
        } else {
            sim.sample_start(k + 1, None, 0.0).expect("start")
        };
        let p = capture_panorama(&mut r, &s, &e, ViewLayout::Full(6), true).expect("render");
        for (v, pv) in p.views.iter().enumerate() {
            let view = &pv.view;
            let name = |ext: &str| out.join(format!("{k:03}-{v}.{ext}"));
            std::fs::write(name("rgb"), view.rgb.as_raw()).expect("write");
            let ids = view.instance.iter().flatten().map(|i| i.to_le_bytes());
            let depth = view.depth.iter().flatten().map(|d| d.to_le_bytes());
            std::fs::write(name("ids"), ids.flatten().collect::<Vec<u8>>()).expect("write");
            std::fs::write(name("depth"), depth.flatten().collect::<Vec<u8>>()).expect("write");
        }
    }
    println!("{poses} panoramas of {glb} written to {}", out.display());
}
