//! Habitat's `.navmesh` files: a Recast navmesh of a two-storey house survives its own file
//! (version 2 with habitat-sim's settings, version 1 without), the surface rasterised from it
//! joins the storeys through the stairs and measures what the built surface measures, and a
//! malformed file is an error naming the field, never a panic. (A navmesh written by another
//! implementation, recast-navigation-js, is read in `recast_check.rs`.)

use panonav_sim::episodes::hm3d::navmesh_settings;
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::navmesh::{build_recast, parse_navmesh, read_navmesh, NavMesh, NavMeshOrigin};
use panonav_sim::{
    format_chain, Embodiment, GridLimits, NavMeshChoice, NavMeshError, Scene, Simulator,
    SuccessCriterion,
};
use std::sync::Arc;

fn two_storeys() -> Scene {
    generate_house(&HouseSpec {
        seed: 3,
        rooms: 4,
        storeys: 2,
        ..Default::default()
    })
    .unwrap()
}

fn on(scene: &Scene, mesh: Option<&NavMesh>) -> Simulator {
    let origin = NavMeshOrigin::File {
        file: "test.navmesh".into(),
        polygons: mesh.map_or(0, NavMesh::walkable_polys),
        agent: None,
    };
    Simulator::with_surface(
        Arc::new(scene.clone()),
        Embodiment::default(),
        0.05,
        Some(0.0),
        &GridLimits::default(),
        mesh.map(|m| (m, origin)),
    )
    .unwrap()
}

#[test]
fn a_recast_navmesh_reads_back_as_written_and_joins_the_storeys() {
    let scene = two_storeys();
    let mesh = build_recast(&scene, &navmesh_settings()).unwrap();
    assert!(mesh.walkable_polys() > 20, "{}", mesh.walkable_polys());
    let v2 = parse_navmesh(&mesh.to_bytes(2)).unwrap();
    assert_eq!(v2, mesh);
    let v1 = parse_navmesh(&mesh.to_bytes(1)).unwrap();
    assert_eq!(v1.settings, None);
    assert_eq!(v1.tiles, mesh.tiles);

    let sim = on(&scene, Some(&v2));
    let levels = sim.grid.levels();
    assert_eq!(levels.len(), 2, "{levels:?}");
    assert!(
        (levels[1].floor_y - levels[0].floor_y - 2.7).abs() < 0.1,
        "{levels:?}"
    );
    assert_eq!(
        levels[0].components.first(),
        levels[1].components.first(),
        "the stairs do not join the storeys on the navmesh's surface: {levels:?}"
    );
    // its spans stand on the scene's floors (not on Recast's cell-height steps)
    let built = on(&scene, None);
    let area = |s: &Simulator| s.grid.largest_area();
    assert!(
        (area(&sim) - area(&built)).abs() / area(&built) < 0.15,
        "navmesh {} m², built {} m²",
        area(&sim),
        area(&built)
    );
}

#[test]
fn distances_on_the_navmesh_agree_with_the_built_surface_on_both_storeys() {
    let scene = two_storeys();
    let mesh = build_recast(&scene, &navmesh_settings()).unwrap();
    let mut on_mesh = on(&scene, Some(&mesh));
    let mut built = on(&scene, None);
    // beds are upstairs only, the sofa downstairs only: starts on both storeys reach both
    let mut compared = 0;
    for target in ["bed", "sofa"] {
        for seed in 0..4u64 {
            let goal = built
                .make_goal(target, SuccessCriterion::habitat())
                .unwrap();
            let start = built.sample_start(seed, Some(&goal), 1.0).unwrap();
            built.reset(start, Some(goal)).unwrap();
            let want = built.metrics().shortest_path;
            let goal = on_mesh
                .make_goal(target, SuccessCriterion::habitat())
                .unwrap();
            on_mesh.reset(start, Some(goal)).unwrap();
            let got = on_mesh.metrics().shortest_path;
            assert!(
                (got - want).abs() / want < 0.08,
                "{target} from {:?}: navmesh {got:.2} m, built {want:.2} m",
                start.position
            );
            compared += 1;
        }
    }
    assert_eq!(compared, 8);
}

/// `f` applied to a copy of `bytes`, then parsed: the error's text.
fn broken(bytes: &[u8], f: impl FnOnce(&mut Vec<u8>)) -> String {
    let mut b = bytes.to_vec();
    f(&mut b);
    format!("{}", parse_navmesh(&b).unwrap_err())
}

fn put(b: &mut [u8], at: usize, v: i32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn a_malformed_navmesh_is_an_error_naming_the_field() {
    let mesh = build_recast(&two_storeys(), &navmesh_settings()).unwrap();
    let bytes = mesh.to_bytes(2);
    // the set header: 40 bytes, the settings 56, the tile record 8, then the tile's header
    let tile = 40 + 56 + 8;
    let cases: Vec<(String, &str)> = vec![
        (broken(&bytes, |b| b[0] = b'X'), "set header magic"),
        (broken(&bytes, |b| put(b, 4, 3)), "set header version"),
        (broken(&bytes, |b| put(b, 8, -1)), "numTiles"),
        (broken(&bytes, |b| b.truncate(30)), "numTiles"),
        (broken(&bytes, |b| put(b, 36, -1)), "params.maxPolys"),
        (broken(&bytes, |b| b.truncate(tile + 50)), "tile 0 data"),
        (broken(&bytes, |b| b[tile] = 0), "tile 0 magic"),
        (broken(&bytes, |b| put(b, tile + 4, 6)), "tile 0 version"),
        (
            broken(&bytes, |b| put(b, tile + 24, i32::MAX)),
            "tile 0 polyCount",
        ),
        (
            broken(&bytes, |b| put(b, tile + 28, -5)),
            "tile 0 vertCount",
        ),
        (
            broken(&bytes, |b| {
                // the first polygon's first vertex index, past the tile's vertices
                let verts = u32::from_le_bytes(b[tile + 28..tile + 32].try_into().unwrap());
                let at = tile + 100 + 12 * verts as usize + 4;
                b[at..at + 2].copy_from_slice(&u16::MAX.to_le_bytes());
            }),
            "tile 0 polys[0] verts",
        ),
        (
            broken(&bytes, |b| {
                let at = tile + 100;
                b[at..at + 4].copy_from_slice(&f32::NAN.to_le_bytes());
            }),
            "tile 0 verts",
        ),
    ];
    for (message, field) in &cases {
        assert!(message.contains(field), "{field}: {message}");
        assert!(message.contains("at byte"), "{message}");
    }
    // through the file: the path, the field, and what to do
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.navmesh");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let e = format_chain(&read_navmesh(&path, u64::MAX).unwrap_err());
    assert!(
        e.contains("bad.navmesh") && e.contains("--navmesh build") && e.contains("tile 0"),
        "{e}"
    );
    assert!(matches!(
        read_navmesh(&path, 100),
        Err(NavMeshError::TooLarge { .. })
    ));
    let e = NavMeshChoice::File(dir.path().join("missing.navmesh"))
        .load(None, u64::MAX)
        .unwrap_err();
    assert!(matches!(e, NavMeshError::Io { .. }), "{e}");
    // auto without a file beside the scene builds
    let scene = dir.path().join("house.glb");
    assert!(NavMeshChoice::Auto
        .load(Some(&scene), u64::MAX)
        .unwrap()
        .is_none());
    std::fs::write(dir.path().join("house.navmesh"), mesh.to_bytes(2)).unwrap();
    let (_, origin) = NavMeshChoice::Auto
        .load(Some(&scene), u64::MAX)
        .unwrap()
        .unwrap();
    assert!(
        origin.to_string().starts_with("house.navmesh ("),
        "{origin}"
    );
}
