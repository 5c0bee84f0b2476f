//! The commands that are not episodes: `scene`, `sim`, `render`, `episodes`. Each maps its
//! flags to library calls and prints what they return.

use crate::cli::{self, SceneSource};
use anyhow::{anyhow, Context, Result};
use panonav_sim::house::{generate_house, write_house, HouseSpec};
use panonav_sim::render::{capture_panorama, image_io, CameraIntrinsics, Renderer, ViewLayout};
use panonav_sim::{parse_actions, Embodiment, Scene, Simulator, SuccessCriterion};
use std::sync::Arc;

/// The scene of a source and its simulator (the navigable surface over every storey, within
/// `--max-extent`); what the loader and the grid repaired or left out is printed as warnings.
pub fn simulator(source: &SceneSource, e: Embodiment) -> Result<(Arc<Scene>, Simulator)> {
    let (scene, sim) = source.to_source().simulator(e)?;
    for w in sim.warnings() {
        eprintln!("warning: {w}");
    }
    Ok((scene, sim))
}

/// `scene gen`.
pub fn scene_gen(
    seed: u64,
    rooms: usize,
    storeys: usize,
    furniture: Option<std::path::PathBuf>,
    output: &std::path::Path,
) -> Result<i32> {
    let scene = generate_house(&HouseSpec {
        seed,
        rooms,
        furniture_dir: furniture,
        relocate: None,
        storeys,
    })?;
    write_house(&scene, output)?;
    eprintln!(
        "wrote {} ({} rooms, {} objects, {} triangles) and its objects sidecar",
        output.display(),
        scene.rooms.len(),
        scene.objects.len(),
        scene.triangle_count()
    );
    Ok(0)
}

/// Whether every storey's largest component is one and the same (stairs or a ramp join them).
fn storeys_joined(levels: &[panonav_sim::Level]) -> bool {
    let mut firsts = levels.iter().filter_map(|l| l.components.first());
    match firsts.next() {
        Some(c) => firsts.all(|d| d == c),
        None => false,
    }
}

pub fn scene_info(source: &SceneSource, json: bool) -> Result<i32> {
    let (scene, sim) = simulator(source, Embodiment::default())?;
    let b = scene.bounds();
    let mut by_cat: std::collections::BTreeMap<String, Vec<&panonav_sim::ObjectInstance>> =
        Default::default();
    for o in &scene.objects {
        by_cat.entry(o.category.clone()).or_default().push(o);
    }
    let area = sim.grid.largest_area();
    let levels = sim.grid.levels();
    let joined = storeys_joined(&levels);
    if json {
        let v = serde_json::json!({
            "source": scene.source, "triangles": scene.triangle_count(),
            "bounds": {"min": [b.min.x, b.min.y, b.min.z], "max": [b.max.x, b.max.y, b.max.z]},
            "navigable_area_m2": area, "storeys": levels, "storeys_joined": joined,
            "surface": sim.surface,
            "objects": scene.objects, "rooms": scene.rooms, "semantics": scene.semantics,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(0);
    }
    println!("scene      {}", scene.source.display());
    println!("triangles  {}", scene.triangle_count());
    println!(
        "bounds     ({:.2}, {:.2}, {:.2}) .. ({:.2}, {:.2}, {:.2}) m",
        b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
    );
    println!(
        "navigable  {area:.1} m² (largest connected area, agent radius {} m)",
        sim.embodiment.radius
    );
    println!("surface    {}", sim.surface);
    if levels.len() > 1 {
        println!(
            "storeys    {}: {}; {}",
            levels.len(),
            levels
                .iter()
                .map(|l| format!("floor at {:.2} m ({:.1} m²)", l.floor_y, l.area_m2))
                .collect::<Vec<_>>()
                .join(", "),
            if joined {
                "joined (stairs or a ramp: one component on several storeys)"
            } else {
                "not joined (no way between them for this agent)"
            }
        );
    }
    if let Some(sem) = &scene.semantics {
        println!(
            "semantics  HM3D: {} annotated instances from {} (config {}); {} raw categories: {}",
            sem.annotated_instances,
            sem.descriptor.display(),
            sem.config.display(),
            sem.raw_categories.len(),
            sem.raw_categories.join(", ")
        );
    }
    if !scene.rooms.is_empty() {
        println!(
            "rooms      {}",
            scene
                .rooms
                .iter()
                .map(|r| r.name.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    println!(
        "objects    {} in {} categories",
        scene.objects.len(),
        by_cat.len()
    );
    for (cat, objs) in by_cat {
        println!("  {cat}");
        for o in objs {
            let (mn, mx) = (o.bounds.min, o.bounds.max);
            println!(
                "    #{:<3} {:<28} ({:.2}, {:.2}, {:.2}) .. ({:.2}, {:.2}, {:.2}){}{}",
                o.id,
                o.name,
                mn.x,
                mn.y,
                mn.z,
                mx.x,
                mx.y,
                mx.z,
                o.room
                    .as_ref()
                    .map(|r| format!("  [{r}]"))
                    .unwrap_or_default(),
                match (&o.raw_category, o.source_id) {
                    (Some(raw), Some(id)) => format!("  (annotated '{raw}', id {id})"),
                    _ => String::new(),
                }
            );
        }
    }
    Ok(0)
}

pub fn sim_cmd(args: cli::SimArgs) -> Result<i32> {
    let e = Embodiment {
        allow_sliding: args.sliding,
        ..Default::default()
    };
    let (_, mut sim) = simulator(&args.source, e)?;
    let actions = parse_actions(&args.actions).map_err(|e| anyhow!(e))?;
    let goal = match &args.target {
        Some(t) => Some(sim.make_goal(t, SuccessCriterion::default())?),
        None => None,
    };
    let start = match &args.start {
        Some(s) => s.state(&sim, args.yaw),
        None => {
            let mut s = sim.sample_start(0, None, 0.0)?;
            s.yaw = args.yaw.to_radians();
            s
        }
    };
    sim.reset(start, goal)?;
    let row = |sim: &Simulator, action: &str, collided: bool| {
        let s = sim.state();
        let g = sim.geodesic_to_goal(&s.position);
        serde_json::json!({
            "action": action, "position": [s.position.x, s.position.y, s.position.z],
            "yaw_deg": s.yaw.to_degrees(), "pitch_deg": s.pitch.to_degrees(), "collided": collided,
            "geodesic_to_goal_m": if g.is_finite() { serde_json::json!(g) } else { serde_json::Value::Null },
        })
    };
    let mut rows = vec![row(&sim, "start", false)];
    for a in actions {
        let out = sim.step(a);
        rows.push(row(&sim, &a.to_string(), out.collided));
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&rows)?);
    } else {
        for r in rows {
            let p = &r["position"];
            println!(
                "{:<11} pos ({:>6.2}, {:>5.2}, {:>6.2})  yaw {:>7.1}°  pitch {:>5.1}°  {}{}",
                r["action"].as_str().unwrap_or(""),
                p[0].as_f64().unwrap_or(0.0),
                p[1].as_f64().unwrap_or(0.0),
                p[2].as_f64().unwrap_or(0.0),
                r["yaw_deg"].as_f64().unwrap_or(0.0),
                r["pitch_deg"].as_f64().unwrap_or(0.0),
                if r["collided"].as_bool() == Some(true) {
                    "COLLIDED"
                } else {
                    ""
                },
                r["geodesic_to_goal_m"]
                    .as_f64()
                    .map(|g| format!("  geodesic {g:.2} m"))
                    .unwrap_or_default()
            );
        }
    }
    Ok(0)
}

pub fn render_cmd(args: cli::RenderArgs) -> Result<i32> {
    let (w, h) = (args.size.width, args.size.height);
    let e = Embodiment {
        image_width: w,
        image_height: h,
        hfov_deg: args.hfov,
        ..Default::default()
    };
    let (scene, sim) = simulator(&args.source, e.clone())?;
    let state = match &args.at {
        Some(s) => s.state(&sim, args.yaw),
        None => {
            let mut s = sim.sample_start(0, None, 0.0)?;
            s.yaw = args.yaw.to_radians();
            s
        }
    };
    let mut r = Renderer::new(
        &scene,
        CameraIntrinsics {
            width: w,
            height: h,
            hfov_deg: args.hfov,
        },
    )?;
    let gt = args.depth || args.instances;
    let pano = capture_panorama(&mut r, &state, &e, ViewLayout::Full(args.views), gt)?;
    std::fs::create_dir_all(&args.output)
        .with_context(|| format!("cannot create {}", args.output.display()))?;
    for v in &pano.views {
        let name = format!("view_{}_{:03.0}deg", v.direction, v.angle_deg);
        image_io::save_image(&v.view.rgb, &args.output.join(format!("{name}.png")))?;
        if args.depth {
            if let Some(d) = &v.view.depth {
                image_io::save_image(
                    &image_io::depth_image(d, w, h, 8.0),
                    &args.output.join(format!("{name}_depth.png")),
                )?;
            }
        }
        if args.instances {
            if let Some(ids) = &v.view.instance {
                image_io::save_image(
                    &image_io::instance_image(ids, w, h),
                    &args.output.join(format!("{name}_instances.png")),
                )?;
            }
        }
    }
    let sheet = image_io::contact_sheet(
        &pano.views.iter().map(|v| &v.view.rgb).collect::<Vec<_>>(),
        3,
    );
    image_io::save_image(&sheet, &args.output.join("contact_sheet.png"))?;
    eprintln!(
        "rendered {} views at ({:.2}, {:.2}) yaw {:.0}° with {} into {}",
        pano.views.len(),
        state.position.x,
        state.position.z,
        args.yaw,
        r.adapter_description(),
        args.output.display()
    );
    Ok(0)
}

pub fn episodes_cmd(cmd: cli::EpisodesCommand) -> Result<i32> {
    use panonav_sim::episodes::{generate, habitat, native};
    match cmd {
        cli::EpisodesCommand::Gen {
            seed,
            houses,
            episodes_per_house,
            furnished,
            storeys,
            min_distance,
            deadlock,
            habitat: habitat_dir,
            output,
        } => {
            let (set, path) = generate::generate_into(
                &generate::SetSpec {
                    seed,
                    houses,
                    episodes_per_house,
                    furnished,
                    min_distance,
                    storeys,
                    ..Default::default()
                },
                deadlock,
                &output,
            )?;
            eprintln!(
                "wrote {} ({} episodes, scenes in {})",
                path.display(),
                set.episodes.len(),
                output.join("scenes").display()
            );
            if let Some(dir) = habitat_dir {
                habitat::save(&set, &dir, "val", &output)?;
                eprintln!(
                    "wrote the Habitat ObjectNav split {} (scene ids relative to {})",
                    dir.display(),
                    output.display()
                );
            }
            Ok(0)
        }
        cli::EpisodesCommand::ToHabitat {
            episodes,
            scenes_dir,
            split,
            output,
        } => {
            let set = native::load(&episodes)?;
            let base = scenes_dir.unwrap_or_else(|| {
                episodes
                    .parent()
                    .unwrap_or(std::path::Path::new("."))
                    .to_path_buf()
            });
            habitat::save(&set, &output, &split, &base)?;
            eprintln!(
                "wrote {} episodes as Habitat split '{split}' into {}; evaluate with --scenes-dir {}",
                set.episodes.len(),
                output.display(),
                base.display()
            );
            Ok(0)
        }
        cli::EpisodesCommand::ToHm3d {
            episodes,
            split,
            textures,
            no_navmesh,
            output,
        } => {
            use panonav_sim::episodes::hm3d;
            use panonav_sim::scene::{basisu::BasisCodec, TextureEncoding};
            let set = native::load(&episodes)?;
            let encoding = match textures.as_str() {
                "basis" => TextureEncoding::Basis(BasisCodec::Etc1s),
                "basis-uastc" => TextureEncoding::Basis(BasisCodec::Uastc),
                "ktx2" => TextureEncoding::Ktx2(BasisCodec::Etc1s),
                "ktx2-uastc" => TextureEncoding::Ktx2(BasisCodec::Uastc),
                _ => TextureEncoding::Png,
            };
            let settings = (!no_navmesh).then(hm3d::navmesh_settings);
            let out =
                hm3d::export_objectnav_v2(&set, &output, &split, encoding, settings.as_ref())?;
            eprintln!(
                "wrote {} scenes ({} with a .basis.navmesh) and {} episodes as HM3D v0.2 + ObjectNav HM3D v2 '{split}'; evaluate with:\n  panonav eval {} --scenes-dir {}",
                out.stages.len(),
                out.navmeshes.len(),
                set.episodes.len(),
                out.split_dir.display(),
                out.scenes_dir.display()
            );
            Ok(0)
        }
    }
}
