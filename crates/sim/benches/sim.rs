//! Simulator speed: collision checks, navigable-grid builds, geodesic queries, scene loading.
//!
//! Run: `cargo bench -p panonav-sim --bench sim` (release). Prints one table; every line has
//! its goal and PASS/MISS. Ratios are against the bundled house measured in the same process.
//! Goals marked [brief] are the project's; those marked [own] were fixed before measuring:
//! an episode reset (goal field) well under a second, a per-step metric query far below a
//! render, and a scene load that does not dominate startup.

mod common;

use common::{bundled_house, cores, densified, furnished_house, median, percentile, verdict};
use nalgebra::Point3;
use panonav_sim::house::{generate_house, write_house, HouseSpec};
use panonav_sim::motion::apply_action;
use panonav_sim::scene::write_glb;
use panonav_sim::{
    load_scene, Action, AgentState, CollisionWorld, Embodiment, LoadOptions, NavGrid,
    NavGridOptions, Scene, Simulator, SuccessCriterion,
};
use rand::{Rng, SeedableRng};
use std::sync::Arc;
use std::time::Instant;

struct Row {
    what: String,
    value: String,
    goal: String,
    pass: Option<bool>,
}

fn row(
    rows: &mut Vec<Row>,
    what: &str,
    value: String,
    goal: &str,
    pass: Option<bool>,
    note: String,
) {
    println!("  {what}: {value}  {note}");
    rows.push(Row {
        what: what.into(),
        value,
        goal: goal.into(),
        pass,
    });
}

/// Random free floor poses (body clear, floor level) with random headings.
fn free_poses(sim: &Simulator, n: usize, seed: u64) -> Vec<AgentState> {
    let cells: Vec<usize> = (0..sim.grid.free.len())
        .filter(|&c| sim.grid.free[c] && sim.grid.ground[c].abs() < 0.05)
        .collect();
    assert!(!cells.is_empty(), "no free floor cells");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let cs = sim.grid.cell_size;
    (0..n)
        .map(|_| {
            let c = sim
                .grid
                .cell_center(cells[rng.random_range(0..cells.len())]);
            let p = Point3::new(
                c.x + rng.random_range(-0.4..0.4) * cs,
                c.y,
                c.z + rng.random_range(-0.4..0.4) * cs,
            );
            AgentState::new(
                p,
                rng.random_range(-std::f32::consts::PI..std::f32::consts::PI),
            )
        })
        .filter(|s| sim.world.body_is_clear(&s.position, &sim.embodiment))
        .collect()
}

/// Mean µs per call of `f` over `items`, the median of `rounds` rounds after one warm-up.
fn per_call_us<T>(items: &[T], rounds: usize, mut f: impl FnMut(&T) -> bool) -> (f64, usize) {
    let mut hits = 0;
    for it in items {
        hits += f(it) as usize;
    }
    let mut means = Vec::new();
    for _ in 0..rounds {
        let t = Instant::now();
        for it in items {
            std::hint::black_box(f(it));
        }
        means.push(t.elapsed().as_secs_f64() * 1e6 / items.len() as f64);
    }
    (median(&means), hits)
}

struct Collision {
    move_us: f64,
    clear_us: f64,
}

fn bench_collision(
    rows: &mut Vec<Row>,
    label: &str,
    scene: Scene,
    base: Option<&Collision>,
) -> Collision {
    let tris = scene.triangle_count();
    let t = Instant::now();
    let world = CollisionWorld::new(&scene);
    let bvh_s = t.elapsed().as_secs_f64();
    println!(
        "{label}: {tris} triangles ({} in the collision mesh), BVH built in {:.1} ms",
        world.triangle_count(),
        bvh_s * 1e3
    );
    let e = Embodiment::default();
    let sim = Simulator::new(Arc::new(scene), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let poses = free_poses(&sim, 5000, 7);
    let (move_us, blocked) = per_call_us(&poses, 7, |s| {
        apply_action(&sim.world, &e, s, Action::MoveAhead).collided
    });
    let ratio = |v: f64, b: Option<f64>| match b {
        Some(b) => format!("({:.2}x the bundled house)", v / b),
        None => "(baseline)".to_string(),
    };
    row(
        rows,
        &format!("MoveAhead collision check, {label}"),
        format!("{move_us:.2} µs"),
        "≤ 15 µs [brief]",
        Some(move_us <= 15.0),
        format!(
            "{} random free poses, {:.0}% blocked {}",
            poses.len(),
            100.0 * blocked as f64 / poses.len() as f64,
            ratio(move_us, base.map(|b| b.move_us))
        ),
    );
    let (clear_us, clear) = per_call_us(&poses, 7, |s| sim.world.body_is_clear(&s.position, &e));
    assert_eq!(clear, poses.len(), "poses are free");
    row(
        rows,
        &format!("body_is_clear query, {label}"),
        format!("{clear_us:.2} µs"),
        "≤ 15 µs [brief]",
        Some(clear_us <= 15.0),
        ratio(clear_us, base.map(|b| b.clear_us)),
    );
    // the query where it touches geometry: poses pushed 0.1 m into the nearest wall direction
    // would need a search; instead time the blocked subset of MoveAhead (the costly case)
    let blocked_poses: Vec<AgentState> = poses
        .iter()
        .copied()
        .filter(|s| apply_action(&sim.world, &e, s, Action::MoveAhead).collided)
        .collect();
    if !blocked_poses.is_empty() {
        let (b_us, _) = per_call_us(&blocked_poses, 7, |s| {
            apply_action(&sim.world, &e, s, Action::MoveAhead).collided
        });
        row(
            rows,
            &format!("MoveAhead into an obstacle, {label}"),
            format!("{b_us:.2} µs"),
            "≤ 15 µs [brief]",
            Some(b_us <= 15.0),
            format!("{} blocked poses", blocked_poses.len()),
        );
    }
    Collision { move_us, clear_us }
}

/// A generated house whose extent is closest to 10 m x 8 m.
fn house_10x8() -> (HouseSpec, Scene) {
    let mut best: Option<(f32, HouseSpec, Scene)> = None;
    for rooms in [4usize, 5, 6] {
        for seed in 0..40u64 {
            let spec = HouseSpec {
                seed,
                rooms,
                furniture_dir: None,
                relocate: None,
                storeys: 1,
            };
            let s = generate_house(&spec).unwrap();
            let e = s.bounds().extents();
            let err = (e.x - 10.0).abs() + (e.z - 8.0).abs();
            if best.as_ref().is_none_or(|b| err < b.0) {
                best = Some((err, spec, s));
            }
        }
    }
    let (_, spec, s) = best.unwrap();
    (spec, s)
}

fn main() {
    if cfg!(debug_assertions) {
        eprintln!(
            "warning: built without optimisations; run `cargo bench -p panonav-sim --bench sim`"
        );
    }
    println!(
        "panonav-sim bench (sim): {} cores available, release={}",
        cores(),
        !cfg!(debug_assertions)
    );
    let mut rows = Vec::new();

    // 1. collision checks
    let house = bundled_house();
    let dense = densified(&house, 200_000);
    let base = bench_collision(&mut rows, "bundled house", house.clone(), None);
    bench_collision(&mut rows, "200k-triangle house", dense.clone(), Some(&base));

    // 2. navigable grid of a 10 x 8 m house
    let (spec, h108) = house_10x8();
    let e = Embodiment::default();
    grid_rows(&mut rows, &spec, &h108, &e);
    // 3. geodesics on the 10 x 8 m house
    geodesic_rows(&mut rows, &h108, &e);
    // 3b. the surface from a Habitat .navmesh: Recast build (rerecast), read, rasterise
    navmesh_rows(&mut rows, &h108, &e);
    // 4. loading the written GLB
    let dir = tempfile::tempdir().unwrap();
    load_rows(&mut rows, &house, &dense, dir.path());
    // 5. episode set-up on the speed goals' furnished house: load + simulator + goal
    furnished_rows(&mut rows, dir.path(), &e);
    print_rows(&rows);
}

/// The navigable grid of the 10 x 8 m house (and the same house at 200k triangles).
fn grid_rows(rows: &mut Vec<Row>, spec: &HouseSpec, h108: &Scene, e: &Embodiment) {
    let ext = h108.bounds().extents();
    println!(
        "10x8 house: seed {} rooms {}: {:.2} m x {:.2} m, {} triangles",
        spec.seed,
        spec.rooms,
        ext.x,
        ext.z,
        h108.triangle_count()
    );
    let opts = NavGridOptions { cell_size: 0.05 };
    let mut nav_times = Vec::new();
    let mut world_times = Vec::new();
    let mut grid = None;
    for _ in 0..5 {
        let t = Instant::now();
        let w = CollisionWorld::new(h108);
        world_times.push(t.elapsed().as_secs_f64());
        let t = Instant::now();
        grid = Some(NavGrid::build(&w, &h108.bounds(), e, &opts));
        nav_times.push(t.elapsed().as_secs_f64());
    }
    let grid = grid.unwrap();
    let nav_s = median(&nav_times);
    row(
        rows,
        &format!(
            "NavGrid build, {:.1} x {:.1} m house, 5 cm cells",
            ext.x, ext.z
        ),
        format!("{:.0} ms", nav_s * 1e3),
        "≤ 20 ms [issue 16]",
        Some(nav_s <= 0.020),
        format!(
            "{} x {} cells, {:.1} m² navigable, {} threads; + collision BVH {:.1} ms; habitat-sim's navmesh: 17 ms on this CPU kind (not in this run)",
            grid.nx,
            grid.nz,
            grid.largest_area(),
            cores().min(8),
            median(&world_times) * 1e3
        ),
    );
    let dense108 = densified(h108, 200_000);
    let t = Instant::now();
    let w = CollisionWorld::new(&dense108);
    let bvh = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let _ = NavGrid::build(&w, &dense108.bounds(), e, &opts);
    let dn = t.elapsed().as_secs_f64();
    row(
        rows,
        "NavGrid build, same house at 200k triangles",
        format!("{:.0} ms", dn * 1e3),
        "< 1 s [brief]",
        Some(dn < 1.0),
        format!(
            "{:.2}x the plain house; + collision BVH {:.0} ms",
            dn / nav_s,
            bvh * 1e3
        ),
    );
}

/// A `.navmesh` of the 10 x 8 m house (and of the same house densified to HM3D's 1.33M
/// triangles): its Recast build with rerecast, reading the file and rasterising its polygons
/// into the simulator's surface, beside the surface built from the scene.
fn navmesh_rows(rows: &mut Vec<Row>, h108: &Scene, e: &Embodiment) {
    use panonav_sim::episodes::hm3d::navmesh_settings;
    use panonav_sim::navmesh::{build_recast, parse_navmesh};
    let opts = NavGridOptions { cell_size: 0.05 };
    let dense = densified(h108, 1_330_000);
    for (label, scene) in [
        ("10x8 house", h108),
        ("same house at 1.33M triangles", &dense),
    ] {
        let (mut build, mut read, mut raster, mut grid) = (vec![], vec![], vec![], vec![]);
        let w = CollisionWorld::new(scene);
        let mut bytes = Vec::new();
        let mut polys = 0;
        for _ in 0..3 {
            let t = Instant::now();
            let mesh = build_recast(scene, &navmesh_settings()).unwrap();
            build.push(t.elapsed().as_secs_f64() * 1e3);
            bytes = mesh.to_bytes(2);
            let t = Instant::now();
            let mesh = parse_navmesh(&bytes).unwrap();
            read.push(t.elapsed().as_secs_f64() * 1e3);
            polys = mesh.walkable_polys();
            let t = Instant::now();
            let _ = NavGrid::from_navmesh(&mesh, &w, &scene.bounds(), e, &opts);
            raster.push(t.elapsed().as_secs_f64() * 1e3);
            let t = Instant::now();
            let _ = NavGrid::build(&w, &scene.bounds(), e, &opts);
            grid.push(t.elapsed().as_secs_f64() * 1e3);
        }
        row(
            rows,
            &format!("Surface from its .navmesh (read + rasterise), {label}"),
            format!(
                "{:.1} ms (read {:.2} ms)",
                median(&read) + median(&raster),
                median(&read)
            ),
            "– [issue 26: report]",
            None,
            format!(
                "{polys} polygons, {:.0} kB file, median of 3; the built surface {:.0} ms in the same run ({:.1}x); the Recast build of the navmesh (rerecast, cell height 0.05 m) {:.0} ms",
                bytes.len() as f64 / 1e3,
                median(&grid),
                median(&grid) / (median(&read) + median(&raster)),
                median(&build)
            ),
        );
    }
}

/// Goal set-up and geodesic queries on the 10 x 8 m house.
fn geodesic_rows(rows: &mut Vec<Row>, h108: &Scene, e: &Embodiment) {
    let mut sim =
        Simulator::new(Arc::new(h108.clone()), e.clone(), 0.05, Some(0.0)).expect("simulator");
    let mut field_ms = Vec::new();
    let mut goals = Vec::new();
    for cat in ["sofa", "chair", "bed", "toilet", "tv", "plant"] {
        let t = Instant::now();
        let g = sim.make_goal(cat, SuccessCriterion::default()).unwrap();
        field_ms.push(t.elapsed().as_secs_f64() * 1e3);
        let cells: Vec<usize> = g
            .view_points
            .iter()
            .filter_map(|p| sim.grid.cell_of(p))
            .collect();
        let t = Instant::now();
        let _f = panonav_sim::DistanceField::new(&sim.grid, &cells);
        println!(
            "  EXP {cat}: field only {:.1} ms, {} goal cells",
            t.elapsed().as_secs_f64() * 1e3,
            cells.len()
        );
        goals.push(g);
    }
    let worst = field_ms.iter().cloned().fold(0.0, f64::max);
    row(
        rows,
        "Goal set-up (make_goal: view points + distance field), 10x8 house",
        format!("{:.1} ms median, {:.1} ms worst", median(&field_ms), worst),
        "≤ 20 ms [issue 16]",
        Some(median(&field_ms) <= 20.0),
        "six categories, any-angle Lazy Theta*, 5 cm cells".into(),
    );
    let points: Vec<Point3<f32>> = free_poses(&sim, 3000, 11)
        .into_iter()
        .map(|s| s.position)
        .collect();
    let mut per_point = Vec::new();
    let mut finite = 0;
    for g in &goals {
        let start = sim.sample_start(1, Some(g), 0.0).unwrap();
        sim.reset(start, Some(g.clone())).unwrap();
        let (us, f) = per_call_us(&points, 5, |p| sim.geodesic_to_goal(p).is_finite());
        finite += f;
        per_point.push(us);
    }
    let pp = median(&per_point);
    row(
        rows,
        "Simulator::geodesic_to_goal per point, 10x8 house",
        format!(
            "{pp:.2} µs (p100 over goals {:.2} µs)",
            percentile(&per_point, 1.0)
        ),
        "≤ 50 µs [own]",
        Some(percentile(&per_point, 1.0) <= 50.0),
        format!(
            "{} random free points x 6 goals, {:.1}% reachable",
            points.len(),
            100.0 * finite as f64 / (points.len() * goals.len()) as f64
        ),
    );
}

/// Loading the written GLBs of the bundled and the 200k-triangle house.
fn load_rows(rows: &mut Vec<Row>, house: &Scene, dense: &Scene, dir: &std::path::Path) {
    let hp = dir.join("house.glb");
    write_house(house, &hp).unwrap();
    let dp = dir.join("dense.glb");
    write_glb(dense, &dp).unwrap();
    for (label, path, goal_ms) in [
        ("bundled house", &hp, 200.0),
        ("200k-triangle house", &dp, 1000.0),
    ] {
        let mut ts = Vec::new();
        let mut tris = 0;
        for _ in 0..7 {
            let t = Instant::now();
            let s = load_scene(path, &LoadOptions::default()).unwrap();
            ts.push(t.elapsed().as_secs_f64() * 1e3);
            tris = s.triangle_count();
        }
        let ms = median(&ts);
        row(
            rows,
            &format!("load_scene of the written GLB, {label}"),
            format!("{ms:.1} ms"),
            &format!("≤ {goal_ms:.0} ms [own]"),
            Some(ms <= goal_ms),
            format!(
                "{:.1} MB, {tris} triangles, median of 7",
                std::fs::metadata(path).unwrap().len() as f64 / 1e6
            ),
        );
    }
}

/// Episode set-up (load + simulator + goal) on the speed goals' furnished house.
fn furnished_rows(rows: &mut Vec<Row>, dir: &std::path::Path, e: &Embodiment) {
    match furnished_house(dir) {
        Err(why) => println!("  furnished house: not measured: {why}"),
        Ok((house, glb)) => {
            let mut ts = Vec::new();
            let mut parts = (0.0, 0.0, 0.0);
            for _ in 0..5 {
                let t = Instant::now();
                let scene = load_scene(&glb, &LoadOptions::default()).unwrap();
                let loaded = t.elapsed().as_secs_f64();
                let sim = Simulator::new(Arc::new(scene), e.clone(), 0.05, None).unwrap();
                let built = t.elapsed().as_secs_f64();
                sim.make_goal("sofa", SuccessCriterion::default()).unwrap();
                let total = t.elapsed().as_secs_f64();
                ts.push(total * 1e3);
                parts = (loaded * 1e3, (built - loaded) * 1e3, (total - built) * 1e3);
            }
            // the surface alone: built from the scene, and as a Recast navmesh (--navmesh recast)
            let scene = Arc::new(load_scene(&glb, &LoadOptions::default()).unwrap());
            let w = CollisionWorld::new(&scene);
            let opts = NavGridOptions { cell_size: 0.05 };
            let (mut built, mut recast) = (Vec::new(), Vec::new());
            let mut polys = 0;
            for _ in 0..5 {
                let t = Instant::now();
                let _ = NavGrid::build(&w, &scene.bounds(), e, &opts);
                built.push(t.elapsed().as_secs_f64() * 1e3);
                let t = Instant::now();
                let mesh = panonav_sim::navmesh::build_recast(
                    &scene,
                    &panonav_sim::navmesh::NavMeshSettings::for_body(e),
                )
                .unwrap();
                let _ = NavGrid::from_navmesh(&mesh, &w, &scene.bounds(), e, &opts);
                recast.push(t.elapsed().as_secs_f64() * 1e3);
                polys = mesh.walkable_polys();
            }
            row(
                rows,
                "Surface of the furnished house: --navmesh recast (Recast build + rasterise)",
                format!("{:.0} ms", median(&recast)),
                "≤ 17 ms [issue 26: habitat-sim's navmesh]",
                Some(median(&recast) <= 17.0),
                format!(
                    "{polys} polygons, median of 5; the built surface (--navmesh build) {:.0} ms in the same run ({:.1}x); habitat-sim's navmesh build: 17 ms on this CPU kind (not in this run)",
                    median(&built),
                    median(&built) / median(&recast)
                ),
            );
            let ms = median(&ts);
            row(
                rows,
                "Scene load with a goal (load + simulator + sofa goal), furnished house",
                format!("{ms:.0} ms"),
                "≤ 200 ms [issue 16]",
                Some(ms <= 200.0),
                format!(
                    "{} triangles, {:.1} MB GLB, median of 5; last run: load {:.0} ms, collision + grid {:.0} ms, goal {:.0} ms; habitat-sim's load: 470 ms on this CPU kind (not in this run)",
                    house.triangle_count(),
                    std::fs::metadata(&glb).unwrap().len() as f64 / 1e6,
                    parts.0,
                    parts.1,
                    parts.2
                ),
            );
        }
    }
}

fn print_rows(rows: &[Row]) {
    println!();
    println!("{:<62} {:>30}  {:<16} verdict", "measure", "figure", "goal");
    println!("{}", "-".repeat(118));
    for r in rows {
        println!(
            "{:<62} {:>30}  {:<16} {}",
            r.what,
            r.value,
            r.goal,
            r.pass.map(verdict).unwrap_or("-")
        );
    }
}
