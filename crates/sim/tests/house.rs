//! The shared CC0 furniture (every file loads with its category) and houses generated from it:
//! complete, connected and walkable.

mod common;

use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::{
    load_scene, Embodiment, LoadOptions, Scene, SceneError, Simulator, SuccessCriterion,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn load(path: &Path) -> Result<Scene, SceneError> {
    load_scene(path, &LoadOptions::default())
}

fn furniture_root() -> PathBuf {
    let p = common::shared_dir("assets/furniture");
    assert!(
        p.join("kenney").is_dir() && p.join("catalog").is_dir(),
        "the shared furniture assets are missing: expected {}/{{kenney,catalog}}/*.glb \
         (the CC0 furniture the project ships beside the repository). These tests need them \
         and do not skip.",
        p.display()
    );
    p
}

fn glbs(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "glb"))
        .collect();
    v.sort();
    v
}

/// The category each asset's node names give (the loader's name detection).
const EXPECTED: &[(&str, &str)] = &[
    ("catalog/armchair", "chair"),
    ("catalog/bathtub", "bathtub"),
    ("catalog/bed-double", "bed"),
    ("catalog/bed-single", "bed"),
    ("catalog/bookshelf", "bookshelf"),
    ("catalog/coffee-table", "table"),
    ("catalog/dining-chair", "chair"),
    ("catalog/dining-table", "table"),
    ("catalog/dresser", "dresser"),
    ("catalog/floor-lamp", "lamp"),
    ("catalog/fridge", "refrigerator"),
    ("catalog/kitchen-counter", "cabinet"), // node 'kitchenCabinet(Clone)'
    ("catalog/nightstand", "nightstand"),
    ("catalog/plant-potted", "plant"),
    ("catalog/rug-rect", "rug"),
    ("catalog/shower", "shower"),
    ("catalog/sink-vanity", "sink"),
    ("catalog/sofa-3seat", "sofa"),
    ("catalog/toilet", "toilet"),
    ("catalog/tv-stand", "cabinet"),
    ("catalog/wall-art", "picture"),
    ("catalog/wardrobe", "cabinet"), // node 'vintage_cabinet_01_body'
    ("catalog/washing-machine", "washing machine"),
    ("kenney/bedSingle", "bed"),
    ("kenney/bookcaseClosed", "bookshelf"),
    ("kenney/bookcaseOpen", "bookshelf"),
    ("kenney/books", "books"),
    ("kenney/cabinetTelevision", "cabinet"),
    ("kenney/cardboardBoxOpen", "box"),
    ("kenney/chairCushion", "chair"),
    ("kenney/chairDesk", "chair"),
    ("kenney/desk", "desk"),
    ("kenney/kitchenCabinet", "cabinet"),
    ("kenney/kitchenCoffeeMachine", "coffee machine"),
    ("kenney/kitchenFridgeSmall", "refrigerator"),
    ("kenney/kitchenSink", "sink"),
    ("kenney/lampRoundFloor", "lamp"),
    ("kenney/lampRoundTable", "lamp"),
    ("kenney/loungeSofa", "sofa"),
    ("kenney/pillowBlue", "pillow"),
    ("kenney/plantSmall2", "plant"),
    ("kenney/pottedPlant", "plant"),
    ("kenney/rugDoormat", "rug"),
    ("kenney/rugRound", "rug"),
    ("kenney/sideTable", "table"),
    ("kenney/tableCoffee", "table"),
    ("kenney/tableRound", "table"),
    ("kenney/televisionVintage", "tv"),
    ("kenney/toaster", "toaster"),
    ("kenney/trashcan", "trash can"),
];

#[test]
fn every_shared_furniture_file_loads_with_triangles_and_its_category() {
    let root = furniture_root();
    let mut seen = 0;
    let mut wrong = Vec::new();
    for sub in ["kenney", "catalog"] {
        let files = glbs(&root.join(sub));
        assert!(files.len() >= 20, "{sub}: only {} files", files.len());
        for f in files {
            let key = format!("{sub}/{}", f.file_stem().unwrap().to_str().unwrap());
            let s = load(&f).unwrap_or_else(|e| panic!("{key}: {e}"));
            assert!(
                s.triangle_count() > 10,
                "{key}: {} triangles",
                s.triangle_count()
            );
            let b = s.bounds();
            assert!(
                !b.is_empty() && b.extents().iter().all(|v| v.is_finite()),
                "{key}: bounds {b:?}"
            );
            for p in &s.primitives {
                assert_eq!(p.normals.len(), p.positions.len(), "{key}: normals");
                assert!(p
                    .positions
                    .iter()
                    .all(|v| v.coords.iter().all(|c| c.is_finite())));
            }
            let want = EXPECTED
                .iter()
                .find(|(k, _)| *k == key)
                .unwrap_or_else(|| panic!("{key} is not in the EXPECTED table: add it"))
                .1;
            let cats = s.categories();
            if !cats.iter().any(|c| c == want) {
                wrong.push(format!("{key}: expected {want}, got {cats:?}"));
            }
            // the object is a node of the file, and its box holds the geometry it owns
            for o in &s.objects {
                let n = o.node.expect("name-detected objects are nodes");
                assert_eq!(s.nodes[n].name, o.name);
                assert!(!o.bounds.is_empty());
            }
            seen += 1;
        }
    }
    assert!(wrong.is_empty(), "categories:\n{}", wrong.join("\n"));
    assert_eq!(seen, EXPECTED.len(), "every table entry has a file");
}

#[test]
fn named_assets_give_their_category_from_node_and_file_name() {
    let root = furniture_root();
    let sofa = load(&root.join("catalog/sofa-3seat.glb")).unwrap();
    let o = &sofa.find_target("sofa").unwrap()[0];
    assert_eq!(o.name, "sofa_02_Base");
    assert_eq!(o.category, "sofa");
    let lounge = load(&root.join("kenney/loungeSofa.glb")).unwrap();
    assert_eq!(
        lounge.find_target("couch").unwrap()[0].name,
        "loungeSofa(Clone)"
    );
    let tv = load(&root.join("kenney/televisionVintage.glb")).unwrap();
    assert_eq!(tv.find_target("television").unwrap()[0].category, "tv");
    // file names give the categories the house generator looks up
    use panonav_sim::scene::categories_in_name;
    for (file, cat) in [
        ("sofa-3seat", "sofa"),
        ("loungeSofa", "sofa"),
        ("armchair", "chair"),
        ("bed-double", "bed"),
        ("toilet", "toilet"),
        ("plant-potted", "plant"),
        ("televisionVintage", "tv"),
        ("tv-stand", "cabinet"),
        ("wardrobe", "wardrobe"),
        ("kitchen-counter", "counter"),
    ] {
        assert_eq!(categories_in_name(file).as_deref(), Some(cat), "{file}");
    }
}

/// Loads an asset the way the generator places it, to compare triangle counts.
fn asset_triangles(path: &Path) -> usize {
    load_scene(
        path,
        &LoadOptions {
            ignore_sidecar: true,
            ..Default::default()
        },
    )
    .unwrap()
    .triangle_count()
}

fn object_triangles(s: &Scene, id: u32) -> usize {
    s.primitives
        .iter()
        .zip(&s.primitive_object)
        .filter(|(_, &o)| o == id)
        .map(|(p, _)| p.triangle_count())
        .sum()
}

fn check_house_with_assets(
    dir: &Path,
    seed: u64,
    rooms: usize,
    required: &[&str],
    assets: &[(&str, &str)],
) {
    let scene = generate_house(&HouseSpec {
        seed,
        rooms,
        furniture_dir: Some(dir.to_path_buf()),
        relocate: None,
        storeys: 1,
    })
    .unwrap_or_else(|e| panic!("house from {}: {e}", dir.display()));
    let cats = scene.categories();
    for c in required {
        assert!(cats.contains(&c.to_string()), "house lacks {c}: {cats:?}");
    }
    // the furniture is the asset's mesh, not the procedural boxes
    for (cat, file) in assets {
        let o = scene.objects.iter().find(|o| o.category == *cat).unwrap();
        let want = asset_triangles(&dir.join(file));
        assert_eq!(
            object_triangles(&scene, o.id),
            want,
            "{cat} should be {file} ({want} triangles)"
        );
        let e = o.bounds.extents();
        assert!(
            e.y > 0.1 && o.bounds.min.y > -0.02 && o.bounds.max.y < 2.6,
            "{cat} stands on the floor (or its stand) under the ceiling: {:?}",
            o.bounds
        );
    }
    let sim =
        Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, Some(0.0)).expect("simulator");
    // connected: floor-level cells form one component
    let (floor, in_main) = common::floor_connectivity(&sim);
    assert!(floor > 1000, "navigable floor: {floor} cells");
    assert!(
        in_main as f32 > 0.95 * floor as f32,
        "rooms connected: {in_main} of {floor} floor cells in the main component"
    );
    // a random walk never ends up inside the furniture or walls
    let mut sim = sim;
    let start = sim.sample_start(seed, None, 0.0).unwrap();
    sim.reset(start, None).unwrap();
    let (moved, blocked) = common::random_walk(&mut sim, seed + 100, 2000);
    assert!(
        moved > 200 && blocked > 20,
        "moved {moved}, blocked {blocked}"
    );
    // an episode towards the sofa has a finite shortest path
    let goal = sim.make_goal("sofa", SuccessCriterion::default()).unwrap();
    let start = sim.sample_start(seed + 1, Some(&goal), 1.0).unwrap();
    sim.reset(start, Some(goal)).unwrap();
    let d = sim.geodesic_to_goal(&sim.state().position);
    assert!(d.is_finite() && d >= 1.0, "geodesic to the sofa: {d}");
    assert!(sim.metrics().shortest_path.is_finite());
}

#[test]
fn a_house_furnished_from_the_catalog_is_complete_connected_and_walkable() {
    let dir = furniture_root().join("catalog");
    // the catalog has no tv file (tv-stand is a cabinet): the five others are its assets
    check_house_with_assets(
        &dir,
        11,
        5,
        &["sofa", "chair", "bed", "toilet", "plant"],
        &[
            ("sofa", "sofa-3seat.glb"),
            ("bed", "bed-double.glb"),
            ("toilet", "toilet.glb"),
            ("plant", "plant-potted.glb"),
            ("chair", "armchair.glb"),
        ],
    );
}

#[test]
fn a_house_furnished_from_kenney_has_its_vintage_tv() {
    let dir = furniture_root().join("kenney");
    check_house_with_assets(
        &dir,
        11,
        5,
        &["sofa", "chair", "bed", "toilet", "tv", "plant"],
        &[
            ("sofa", "loungeSofa.glb"),
            ("tv", "televisionVintage.glb"),
            ("bed", "bedSingle.glb"),
            ("plant", "plantSmall2.glb"),
        ],
    );
}
