//! How lenient the success rule is: stops are tried around the goal view points of an episode
//! set (from every 7th view point, along 8 directions, 1 cm apart, up to 0.5 m, on free floor),
//! and of those that succeed the largest straight distance to the nearest view point is
//! printed. Habitat's rule (`--success habitat`) is 0.1 m geodesic to a view point, so nothing
//! farther than 0.1 m should succeed.
//!
//! `cargo run --release -p panonav-sim --example leniency -- EPISODES [habitat|pixnav]`

use panonav_sim::episodes::load_episode_set;
use panonav_sim::{AgentState, Embodiment, Simulator, SuccessCriterion};
use std::sync::Arc;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(episodes) = args.first() else {
        return Err("usage: leniency EPISODES [habitat|pixnav]".into());
    };
    let criterion = match args.get(1).map(String::as_str) {
        Some("pixnav") => SuccessCriterion::pixnav(),
        _ => SuccessCriterion::habitat(),
    };
    let set = load_episode_set(std::path::Path::new(episodes), None, &Default::default())?;
    let mut loaded: Option<(std::path::PathBuf, Simulator)> = None;
    let mut largest: Vec<f32> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for ep in &set.episodes {
        if loaded.as_ref().is_none_or(|(p, _)| *p != ep.scene) {
            let scene = ep.load_scene()?;
            let sim = Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, None)?;
            loaded = Some((ep.scene.clone(), sim));
        }
        let (_, sim) = loaded.as_mut().expect("loaded above");
        let goal = ep.goal(sim, criterion)?;
        if !seen.insert((ep.scene.clone(), ep.object_category.clone())) {
            continue;
        }
        let start = ep.start_state()?;
        if sim.reset(start, Some(goal.clone())).is_err() {
            continue;
        }
        let nearest = |p: &nalgebra::Point3<f32>| {
            goal.view_points
                .iter()
                .map(|v| (v - p).norm())
                .fold(f32::INFINITY, f32::min)
        };
        for v in goal.view_points.iter().step_by(7) {
            let mut best = 0.0f32;
            for k in 0..8 {
                let a = k as f32 * std::f32::consts::FRAC_PI_4;
                for cm in 1..=50 {
                    let d = cm as f32 / 100.0;
                    let p = nalgebra::Point3::new(v.x + d * a.cos(), v.y, v.z + d * a.sin());
                    if sim.grid.cell_of(&p).is_none() {
                        break;
                    }
                    if sim.is_success_position(&AgentState::new(p, 0.0).position) {
                        best = best.max(nearest(&p));
                    }
                }
            }
            largest.push(best);
        }
    }
    largest.sort_by(f32::total_cmp);
    let n = largest.len();
    if n == 0 {
        return Err("no view point measured".into());
    }
    println!(
        "{}: {n} view points: the largest distance to the nearest view point of a stop that \
         succeeds {:.3} m (per view point's surroundings: median {:.3} m, 99th percentile {:.3} m)",
        criterion.describe(),
        largest[n - 1],
        largest[n / 2],
        largest[(n * 99 / 100).min(n - 1)]
    );
    Ok(())
}
