//! Renders the six-view panoramas (with ground truth) of a scene at sampled start poses and
//! writes each view's raw bytes (`NNN-V.rgb`, `.ids` u32, `.depth` f32, little-endian) to a
//! folder, so that two builds of the renderer can be compared pixel by pixel.
//! `cargo run --release -p panonav-sim --example render_dump -- scene.glb POSES OUT_DIR`
//! (`WGPU_BACKEND=gl|vulkan` picks the backend).

use panonav_sim::render::{capture_panorama, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::{load_scene, Embodiment, LoadOptions, Simulator};
use std::path::Path;
use std::sync::Arc;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [glb, poses, out] = &args[..] else {
        eprintln!("usage: render_dump SCENE.glb POSES OUT_DIR");
        std::process::exit(2);
    };
    let poses: u64 = poses.parse().expect("POSES is a number");
    let scene = Arc::new(load_scene(Path::new(glb), &LoadOptions::default()).expect("scene"));
    let e = Embodiment::default();
    let sim = Simulator::new(scene.clone(), e.clone(), 0.05, None).expect("simulator");
    let mut r = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: 640,
            height: 480,
            hfov_deg: 79.0,
        },
    )
    .expect("renderer");
    let out = Path::new(out);
    std::fs::create_dir_all(out).expect("output folder");
    for k in 0..poses {
        let s = sim.sample_start(k + 1, None, 0.0).expect("start");
        let p = capture_panorama(&mut r, &s, &e, ViewLayout::Full(6), true).expect("render");
        for (v, pv) in p.views.iter().enumerate() {
            let view = &pv.view;
            let name = |ext: &str| out.join(format!("{k:03}-{v}.{ext}"));
            std::fs::write(name("rgb"), view.rgb.as_raw()).expect("write");
            let ids: Vec<u8> = view
                .instance
                .iter()
                .flatten()
                .flat_map(|i| i.to_le_bytes())
                .collect();
            let depth: Vec<u8> = view
                .depth
                .iter()
                .flatten()
                .flat_map(|d| d.to_le_bytes())
                .collect();
            std::fs::write(name("ids"), ids).expect("write");
            std::fs::write(name("depth"), depth).expect("write");
        }
    }
    println!("{poses} panoramas of {glb} written to {}", out.display());
}
