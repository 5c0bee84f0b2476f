//! Writes what an independent navmesh build needs to check PanoNav's shortest paths: the
//! scene's triangles (world frame, metres) and, per episode of a set, its start, its goal view
//! points and PanoNav's shortest path to them (the geodesic the simulator computes at reset).
//!
//! `cargo run --release -p panonav-sim --example navmesh_input -- EPISODES OUT.json
//! [--navmesh auto|build|FILE] [--write-navmesh DIR]` (a native `episodes.json` or a Habitat
//! split); `scripts/recast-check.mjs OUT.json` builds a Recast/Detour navmesh from the
//! triangles and compares. `--navmesh` picks PanoNav's surface as `run` does (default: built);
//! `--write-navmesh` also saves each scene's Recast navmesh as PanoNav builds it for
//! `episodes to-hm3d` (rerecast) as `DIR/<scene>.navmesh` (version 1, which
//! recast-navigation-js imports: `recast-check.mjs --import-dir=DIR`).

use panonav_sim::episodes::load_episode_set;
use panonav_sim::navmesh::{build_recast, NavMeshSettings};
use panonav_sim::{Embodiment, GridLimits, NavGridOptions, NavMeshChoice};
use panonav_sim::{Simulator, SuccessCriterion};
use serde_json::json;
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage = "usage: navmesh_input EPISODES OUT.json [--navmesh auto|build|FILE] \
                 [--write-navmesh DIR]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (mut positional, mut choice, mut write_dir) = (Vec::new(), NavMeshChoice::Build, None);
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--navmesh" => choice = it.next().ok_or(usage)?.parse()?,
            "--write-navmesh" => {
                write_dir = Some(std::path::PathBuf::from(it.next().ok_or(usage)?))
            }
            _ => positional.push(a.clone()),
        }
    }
    let [episodes, out] = positional.as_slice() else {
        return Err(usage.into());
    };
    let set = load_episode_set(std::path::Path::new(episodes), None, &Default::default())?;
    let mut scenes = Vec::new();
    let mut rows = Vec::new();
    let mut loaded: Option<(std::path::PathBuf, Simulator)> = None;
    for ep in &set.episodes {
        if loaded.as_ref().is_none_or(|(p, _)| *p != ep.scene) {
            let scene = ep.load_scene()?;
            let cell = NavGridOptions::DEFAULT_CELL_SIZE;
            let sim = Simulator::on_choice(
                Arc::new(scene),
                Some(&ep.scene),
                Embodiment::default(),
                (cell, None, &GridLimits::default()),
                &choice,
            )?;
            eprintln!("{}: surface {}", ep.scene.display(), sim.surface);
            if let Some(dir) = &write_dir {
                let stem = ep.scene.file_stem().unwrap_or_default().to_string_lossy();
                let settings = NavMeshSettings::for_body(&sim.embodiment);
                let bytes = build_recast(&sim.scene, &settings)?.to_bytes(1);
                std::fs::write(dir.join(format!("{stem}.navmesh")), bytes)?;
            }
            let mut positions = Vec::new();
            let mut indices = Vec::new();
            for p in &sim.scene.primitives {
                // the loader's positions are in the world frame already
                let base = (positions.len() / 3) as u32;
                for v in &p.positions {
                    positions.extend([v.x, v.y, v.z]);
                }
                indices.extend(p.indices.iter().map(|i| base + i));
            }
            scenes.push(json!({
                "scene": ep.scene.display().to_string(),
                "positions": positions,
                "indices": indices,
            }));
            loaded = Some((ep.scene.clone(), sim));
        }
        let (_, sim) = loaded.as_mut().expect("loaded above");
        let goal = ep.goal(sim, SuccessCriterion::habitat())?;
        let start = ep.start_state()?;
        let view_points: Vec<[f32; 3]> = goal.view_points.iter().map(|v| (*v).into()).collect();
        let shortest = match sim.reset(start, Some(goal)) {
            Ok(()) => sim.metrics().computed_shortest_path,
            Err(_) => f32::INFINITY,
        };
        rows.push(json!({
            "episode_id": ep.episode_id,
            "scene": scenes.len() - 1,
            "tags": ep.tags,
            "start": <[f32; 3]>::from(sim.start_state().position),
            "view_points": view_points,
            "panonav_shortest": if shortest.is_finite() { json!(shortest) } else { json!(null) },
        }));
    }
    let doc = json!({ "scenes": scenes, "episodes": rows });
    std::fs::write(out, serde_json::to_vec(&doc)?)?;
    eprintln!("wrote {out}: {} episodes", rows.len());
    Ok(())
}
