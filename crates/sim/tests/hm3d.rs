//! HM3D v0.2 scenes read without conversion: a generated house written in HM3D's exact files
//! (Z-up `.basis.glb` with Basis Universal / KTX2 textures, `.semantic.glb` + `.semantic.txt`,
//! the scene dataset config) loads with the right frame, textures, objects, categories and
//! regions, renders as its PNG-textured copy does within the codec's error, and broken files
//! are errors that name the file and the fault.

use nalgebra::{Point3, Vector3};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::render::{CameraIntrinsics, Renderer};
use panonav_sim::scene::basisu::BasisCodec;
use panonav_sim::scene::hm3d::export::{
    refine_structure, texture_structure, tile_texture, write_dataset_config, write_hm3d_scene,
    Hm3dScene, SemanticPaint, MAX_EDGE,
};
use panonav_sim::scene::{load_scene, LoadOptions, TextureEncoding, UpAxis};
use panonav_sim::{AgentState, Embodiment, Scene, Simulator};
use std::path::Path;
use std::sync::Arc;

fn house() -> Scene {
    let mut s = generate_house(&HouseSpec {
        seed: 7,
        rooms: 4,
        furniture_dir: None,
        relocate: None,
        storeys: 1,
    })
    .unwrap();
    texture_structure(&mut s, tile_texture(3));
    s
}

/// `root/hm3d_v0.2/val/00800-HASH/` with the config at `root/hm3d_v0.2/` (semantic colours in
/// a texture, as HM3D v0.2's).
fn export(root: &Path, scene: &Scene, hash: &str, textures: TextureEncoding) -> Hm3dScene {
    export_painted(root, scene, hash, textures, SemanticPaint::Texture)
}

fn export_painted(
    root: &Path,
    scene: &Scene,
    hash: &str,
    textures: TextureEncoding,
    paint: SemanticPaint,
) -> Hm3dScene {
    let ds = root.join("hm3d_v0.2");
    let w = write_hm3d_scene(
        scene,
        &ds.join("val").join(format!("00800-{hash}")),
        hash,
        textures,
        paint,
    )
    .unwrap();
    write_dataset_config(&ds, &["val/*/*.basis.glb".to_string()]).unwrap();
    w
}

fn close(a: &Point3<f32>, b: &Point3<f32>) -> bool {
    (a - b).norm() < 1e-3
}

#[test]
fn an_hm3d_scene_loads_z_up_with_its_objects_categories_and_regions() {
    // the semantic colours painted in a texture (HM3D v0.2) and in vertex colours
    for paint in [SemanticPaint::Texture, SemanticPaint::VertexColors] {
        loads_with(paint);
    }
}

fn loads_with(paint: SemanticPaint) {
    let native = house();
    let d = tempfile::tempdir().unwrap();
    let w = export_painted(
        d.path(),
        &native,
        "TEEsavR23oF",
        TextureEncoding::Basis(BasisCodec::Etc1s),
        paint,
    );
    let s = load_scene(&w.stage, &LoadOptions::default()).unwrap();
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    // the config's Z-up frame: the same world as the house's
    assert!(
        close(&s.bounds().min, &native.bounds().min)
            && close(&s.bounds().max, &native.bounds().max)
    );
    let sem = s
        .semantics
        .as_ref()
        .expect("the semantic annotation was read");
    assert!(sem
        .config
        .ends_with("hm3d_annotated_basis.scene_dataset_config.json"));
    // every render triangle found its semantic twin (those outside every room carry no
    // annotation's colour)
    assert_eq!(
        sem.stats.unmatched_render_triangles,
        sem.stats.unknown_color_triangles
    );
    let written = refine_structure(&native, MAX_EDGE).triangle_count();
    assert_eq!(s.triangle_count(), written);
    assert_eq!(
        sem.stats.labelled_render_triangles + sem.stats.unmatched_render_triangles,
        written
    );
    assert_eq!(
        sem.stats.labelled_render_triangles,
        sem.stats.labelled_semantic_triangles
    );
    println!("{:?}", sem.stats);
    assert!(sem.stats.labelled_render_triangles > 2 * sem.stats.unmatched_render_triangles);
    assert!(sem.raw_categories.contains(&"couch".to_string()));
    // every object, with its mapped category (couch -> sofa), box and HM3D id
    assert_eq!(s.objects.len(), native.objects.len());
    for (k, o) in native.objects.iter().enumerate() {
        let hm = s
            .objects
            .iter()
            .find(|x| x.source_id == Some(w.object_ids[k]))
            .unwrap_or_else(|| panic!("object {} is missing", o.name));
        assert_eq!(hm.category, o.category, "{}", o.name);
        assert!(
            close(&hm.bounds.min, &o.bounds.min) && close(&hm.bounds.max, &o.bounds.max),
            "{}",
            o.name
        );
        assert!(hm.room.as_deref().is_some_and(|r| r.starts_with("region ")));
    }
    let sofa = s
        .objects
        .iter()
        .find(|o| o.category == "sofa")
        .expect("a sofa");
    assert_eq!(sofa.raw_category.as_deref(), Some("couch"));
    // each region is a room: its box is the room's
    assert_eq!(s.rooms.len(), native.rooms.len());
    for (r, n) in s.rooms.iter().zip(&native.rooms) {
        // within the exported triangles' size of the room
        for k in [0, 2] {
            assert!(
                (r.bounds.min[k] - n.bounds.min[k]).abs() < 0.75
                    && (r.bounds.max[k] - n.bounds.max[k]).abs() < 0.75,
                "{r:?} vs {n:?}"
            );
        }
    }
    // the instance of each triangle: the objects' triangles and nothing else
    let labelled: usize = s
        .primitives
        .iter()
        .zip(&s.primitive_object)
        .filter(|(_, &id)| id > 0)
        .map(|(p, _)| p.triangle_count())
        .sum();
    let native_labelled: usize = native
        .primitives
        .iter()
        .zip(&native.primitive_object)
        .filter(|(_, &id)| id > 0)
        .map(|(p, _)| p.triangle_count())
        .sum();
    assert_eq!(labelled, native_labelled);
    // the Basis texture came with its mip chain
    let t = s
        .textures
        .iter()
        .find(|t| t.image.width() == 256)
        .expect("the tile texture");
    assert_eq!(t.mips.len(), 8);
    // without the config the file is read Y-up, with a warning that says what to do
    let plain = load_scene(
        &w.stage,
        &LoadOptions {
            ignore_dataset_config: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        plain.warnings.iter().any(|w| w.contains("--z-up")),
        "{:?}",
        plain.warnings
    );
    assert!(!close(&plain.bounds().max, &native.bounds().max));
    let z = load_scene(
        &w.stage,
        &LoadOptions {
            ignore_dataset_config: true,
            up_axis: UpAxis::Z,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(close(&z.bounds().max, &native.bounds().max));
}

fn mean_abs(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    let s: u64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| (*x as i32 - *y as i32).unsigned_abs() as u64)
        .sum();
    s as f64 / a.as_raw().len() as f64
}

#[test]
fn basis_and_ktx2_textured_scenes_render_as_the_png_copy_within_the_codecs_error() {
    panonav_sim::render::ensure_runtime_dir();
    let native = house();
    let d = tempfile::tempdir().unwrap();
    let png = export(d.path(), &native, "PNGcopy0000", TextureEncoding::Png);
    let e = Embodiment::default();
    let intr = CameraIntrinsics {
        width: 320,
        height: 240,
        hfov_deg: e.hfov_deg,
    };
    let png_scene = Arc::new(load_scene(&png.stage, &LoadOptions::default()).unwrap());
    let sim = Simulator::new(png_scene.clone(), e.clone(), 0.05, Some(0.0)).unwrap();
    // a pose in the first room looking at the floor and a wall
    let c = png_scene.rooms[0].bounds.center();
    let cell = sim
        .grid
        .nearest_free(&Point3::new(c.x, 0.0, c.z), 2.0)
        .expect("a free cell");
    let p = sim.grid.cell_center(cell);
    let mut pose = AgentState::new(Point3::new(p.x, 0.0, p.z), 0.7);
    pose.pitch = -25f32.to_radians();
    let cam = pose.world_from_camera(e.camera_height, 0.0);
    let reference = Renderer::new(&png_scene, intr)
        .unwrap()
        .render(&[cam], false)
        .unwrap()
        .remove(0)
        .rgb;
    let _ = Vector3::<f32>::x();
    for (hash, enc, bound) in [
        (
            "BasisETC1S0",
            TextureEncoding::Basis(BasisCodec::Etc1s),
            6.0,
        ),
        (
            "BasisUASTC0",
            TextureEncoding::Basis(BasisCodec::Uastc),
            3.0,
        ),
        ("Ktx2ETC1S00", TextureEncoding::Ktx2(BasisCodec::Etc1s), 6.0),
        ("Ktx2UASTC00", TextureEncoding::Ktx2(BasisCodec::Uastc), 3.0),
    ] {
        let w = export(d.path(), &native, hash, enc);
        let s = load_scene(&w.stage, &LoadOptions::default()).unwrap();
        let view = Renderer::new(&s, intr)
            .unwrap()
            .render(&[cam], false)
            .unwrap()
            .remove(0)
            .rgb;
        let err = mean_abs(&view, &reference);
        println!("{hash}: mean |rgb - png copy| = {err:.2} levels of 255");
        assert!(err < bound, "{hash}: {err}");
        assert!(
            err > 0.0 || matches!(enc, TextureEncoding::Png),
            "{hash} rendered identically: the codec was not in the path"
        );
    }
    // and the texture is in the view at all: an untextured copy differs far more
    let mut bare = native.clone();
    for m in &mut bare.materials {
        m.base_color_texture = None;
    }
    let w = export(d.path(), &bare, "Untextured0", TextureEncoding::Png);
    let s = load_scene(&w.stage, &LoadOptions::default()).unwrap();
    let view = Renderer::new(&s, intr)
        .unwrap()
        .render(&[cam], false)
        .unwrap()
        .remove(0)
        .rgb;
    assert!(mean_abs(&view, &reference) > 10.0);
}

#[test]
fn broken_hm3d_files_are_errors_that_name_the_file_and_the_fault() {
    let native = house();
    let d = tempfile::tempdir().unwrap();
    let w = export(d.path(), &native, "Broken00000", TextureEncoding::Png);
    // a descriptor line with a bad colour
    let txt = std::fs::read_to_string(&w.descriptor).unwrap();
    std::fs::write(
        &w.descriptor,
        txt.replacen(",\"floor\",", "X,\"floor\",", 1),
    )
    .unwrap();
    let e = panonav_sim::format_chain(&load_scene(&w.stage, &LoadOptions::default()).unwrap_err());
    assert!(
        e.contains("semantic.txt") && e.contains("line 2") && e.contains("hex"),
        "{e}"
    );
    std::fs::write(&w.descriptor, "not a descriptor\n").unwrap();
    let e = panonav_sim::format_chain(&load_scene(&w.stage, &LoadOptions::default()).unwrap_err());
    assert!(e.contains("HM3D Semantic Annotations"), "{e}");
    // a missing semantic mesh: objects from node names, with a warning naming the files
    std::fs::write(&w.descriptor, txt).unwrap();
    std::fs::remove_file(&w.semantic_mesh).unwrap();
    let s = load_scene(&w.stage, &LoadOptions::default()).unwrap();
    assert!(
        s.warnings.iter().any(|m| m.contains("semantic.glb")),
        "{:?}",
        s.warnings
    );
    assert!(s.semantics.is_none());
    // a config that is not JSON
    let cfg = d
        .path()
        .join("hm3d_v0.2")
        .join("hm3d_annotated_basis.scene_dataset_config.json");
    std::fs::write(&cfg, "{\"stages\": ").unwrap();
    let e = panonav_sim::format_chain(&load_scene(&w.stage, &LoadOptions::default()).unwrap_err());
    assert!(
        e.contains("scene_dataset_config.json") && e.contains("JSON"),
        "{e}"
    );
    // a damaged Basis texture inside the GLB
    let w = export(
        &d.path().join("b"),
        &native,
        "Damaged0000",
        TextureEncoding::Basis(BasisCodec::Etc1s),
    );
    let mut glb = std::fs::read(&w.stage).unwrap();
    let at = glb.windows(2).position(|x| x == b"sB").unwrap();
    glb[at + 200] ^= 0x55;
    std::fs::write(&w.stage, glb).unwrap();
    let e = panonav_sim::format_chain(&load_scene(&w.stage, &LoadOptions::default()).unwrap_err());
    assert!(e.contains("images[0]") && e.contains("checksum"), "{e}");
}

#[test]
fn objectnav_v2_goals_name_the_hm3d_instances_by_their_semantic_ids() {
    use panonav_sim::episodes::{generate, habitat, hm3d, sample::HabitatSampling};
    let d = tempfile::tempdir().unwrap();
    let set = generate::generate_set(
        &generate::SetSpec {
            seed: 5,
            houses: 1,
            episodes_per_house: 4,
            ..Default::default()
        },
        &d.path().join("gen"),
    )
    .unwrap();
    let out = hm3d::export_objectnav_v2(
        &set,
        &d.path().join("data"),
        "val",
        TextureEncoding::Ktx2(BasisCodec::Etc1s),
        Some(&hm3d::navmesh_settings()),
    )
    .unwrap();
    let split = habitat::load(
        &out.split_dir,
        Some(&out.scenes_dir),
        &HabitatSampling {
            num_episode_sample: None,
            seed: 100,
            shuffle: false,
            group_by_scene: false,
        },
    )
    .unwrap();
    assert_eq!(split.episodes.len(), 4);
    let ep0 = &split.episodes[0];
    assert!(ep0.scene.to_string_lossy().ends_with(".basis.glb"));
    let scene = Arc::new(load_scene(&ep0.scene, &LoadOptions::default()).unwrap());
    let sim = Simulator::new(scene.clone(), Embodiment::default(), 0.05, None).unwrap();
    for (native, ep) in set.episodes.iter().zip(&split.episodes) {
        let objects = ep.goal_objects(&sim);
        assert_eq!(objects.len(), native.goals.len(), "{}", ep.episode_id);
        for (o, g) in objects.iter().zip(&ep.goals) {
            // the goal's object id is an HM3D id, and it names the scene instance of that id
            let inst = o.instance.expect("the goal is a scene instance");
            let so = &scene.objects[inst as usize - 1];
            assert_eq!(so.source_id.map(|i| i.to_string()), g.object_id);
            assert_ne!(
                so.source_id,
                Some(so.id),
                "HM3D ids are not the dense instance ids here"
            );
            let cat = if ep.object_category == "tv_monitor" {
                "tv"
            } else {
                ep.object_category.as_str()
            };
            assert_eq!(so.category, cat);
        }
    }
}
