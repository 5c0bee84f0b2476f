//! Hostile scene files: one regression test per class that once crashed, aborted, hung or
//! leaked files (the examples in `../shared/repro/`, and the same classes built here). Each
//! must end in a clean error that names the problem, or load with a warning; never a panic,
//! an abort, a huge allocation or a read outside the scene's folder.

mod common;

use common::glb::*;
use nalgebra::Point3;
use panonav_sim::{
    load_scene, Embodiment, GridLimits, LoadOptions, NavError, Scene, SceneError, Simulator,
};
use serde_json::{json, Value};
use std::path::PathBuf;
use std::sync::Arc;

fn repro_dir() -> PathBuf {
    common::shared_dir("repro/hostile-scenes")
}

fn load_bytes(name: &str, bytes: &[u8]) -> (tempfile::TempDir, Result<Scene, SceneError>) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    let r = load_scene(&p, &LoadOptions::default());
    (dir, r)
}

fn err_text(r: Result<Scene, SceneError>) -> String {
    match r {
        Ok(_) => panic!("a hostile file loaded"),
        Err(e) => e.to_string(),
    }
}

/// A floor quad (10 m x 10 m at y = 0) and the primitive `prim` built by `extra`.
fn floor_doc(g: &mut Glb, extra: impl FnOnce(&mut Glb) -> Value) -> Value {
    let p = g.positions(&[
        [0.0, 0.0, 0.0],
        [10.0, 0.0, 0.0],
        [10.0, 0.0, 10.0],
        [0.0, 0.0, 10.0],
    ]);
    let i = g.indices_u16(&[0, 2, 1, 0, 3, 2]);
    let prim = extra(g);
    json!({
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "floor", "mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": p}, "indices": i}, prim]}],
    })
}

fn triangle_with(patch: impl FnOnce(&mut Glb, &mut Value)) -> Vec<u8> {
    let mut g = Glb::default();
    let p = g.positions(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]);
    let i = g.indices_u16(&[0, 1, 2]);
    let mut prim = json!({"attributes": {"POSITION": p}, "indices": i});
    patch(&mut g, &mut prim);
    g.finish(single_mesh_doc(prim))
}

#[test]
fn every_shared_repro_file_is_a_clean_error_or_loads_with_a_warning() {
    let expect = [
        ("accessor-offset-wraps.glb", "reads past the end"),
        (
            "color0-scalar.glb",
            "COLOR_0 uses accessors[2] of type SCALAR",
        ),
        ("meshopt-count-wraps.glb", "overflows"),
        ("meshopt-stride-3.glb", "byteStride 3"),
        ("position-count-2pow31.glb", "2147483648 elements"),
    ];
    let dir = repro_dir();
    for (file, text) in expect {
        let e = load_scene(&dir.join(file), &LoadOptions::default()).unwrap_err();
        assert!(e.to_string().contains(text), "{file}: {e}");
    }
    // the stray vertex: the scene loads; the grid covers the house and says what it left out
    let scene = load_scene(
        &dir.join("one-vertex-10km-away.glb"),
        &LoadOptions::default(),
    )
    .unwrap();
    assert!(scene.bounds().min.x < -9000.0);
    let sim = Simulator::new(Arc::new(scene), Embodiment::default(), 0.1, None).unwrap();
    assert!(
        sim.grid.nx * sim.grid.nz < 20_000,
        "{}x{}",
        sim.grid.nx,
        sim.grid.nz
    );
    assert_eq!(sim.extent.outliers, 1);
    assert!(
        sim.warnings().iter().any(|w| w.contains("--max-extent")),
        "{:?}",
        sim.warnings()
    );
    assert!(sim.grid.largest_area() > 20.0);
}

#[test]
fn meshopt_counts_and_strides_are_checked_before_the_decoder_runs() {
    let meshopt_view = |count: u64, stride: u64, mode: &str, filter: &str| {
        triangle_with(|g, prim| {
            let off = g.raw(&[0xa0; 64]);
            g.views.push(
                json!({"buffer": 1, "byteLength": 16, "extensions": {"EXT_meshopt_compression": {
                "buffer": 0, "byteOffset": off, "byteLength": 64, "byteStride": stride,
                "count": count, "mode": mode, "filter": filter}}}),
            );
            let v = g.views.len() - 1;
            prim["attributes"]["NORMAL"] = json!(g.accessor(v, F32, 3, "VEC3", false));
        })
    };
    for (count, stride, mode, filter, text) in [
        (1u64 << 62, 8, "ATTRIBUTES", "NONE", "overflows"),
        (
            1 << 40,
            4,
            "ATTRIBUTES",
            "NONE",
            "more than this file's size allows",
        ),
        (3, 3, "ATTRIBUTES", "NONE", "byteStride 3"),
        (3, 0, "ATTRIBUTES", "NONE", "byteStride 0"),
        (3, 512, "ATTRIBUTES", "NONE", "byteStride 512"),
        (4, 2, "TRIANGLES", "NONE", "multiple of 3"),
        (3, 8, "INDICES", "NONE", "needs 2 or 4"),
        (3, 12, "ATTRIBUTES", "OCTAHEDRAL", "does not allow"),
        (3, 4, "ATTRIBUTES", "QUATERNION", "does not allow"),
        (3, 12, "POINTS", "NONE", "unknown mode"),
        (3, 12, "ATTRIBUTES", "MAGIC", "unknown filter"),
        (3, 12, "ATTRIBUTES", "NONE", "does not decode"),
    ] {
        // the fallback buffer of the extension: declared, without data
        let (mut doc, bin) = split(&meshopt_view(count, stride, mode, filter));
        doc["buffers"] = json!([{"byteLength": bin.len()}, {"byteLength": 16}]);
        let (_d, r) = load_bytes("m.glb", &glb_bytes(&doc, &bin));
        let e = err_text(r);
        assert!(e.contains(text), "{count} {stride} {mode} {filter}: {e}");
    }
}

fn split(glb: &[u8]) -> (Value, Vec<u8>) {
    let jl = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let doc = serde_json::from_slice(&glb[20..20 + jl]).unwrap();
    let bin = if glb.len() > 28 + jl {
        glb[28 + jl..].to_vec()
    } else {
        Vec::new()
    };
    (doc, bin)
}

#[test]
fn attribute_types_are_validated_per_attribute() {
    for (attr, kind, text) in [
        ("COLOR_0", "SCALAR", "VEC3 or VEC4"),
        ("COLOR_0", "VEC2", "VEC3 or VEC4"),
        ("TEXCOORD_0", "VEC3", "VEC2"),
        ("NORMAL", "VEC2", "VEC3"),
        ("POSITION", "VEC2", "VEC3"),
    ] {
        let bytes = triangle_with(|g, prim| {
            let v = g.view(&[0u8; 48], None);
            prim["attributes"][attr] = json!(g.accessor(v, F32, 3, kind, false));
        });
        let e = err_text(load_bytes("t.glb", &bytes).1);
        assert!(e.contains(attr) && e.contains(text), "{attr} {kind}: {e}");
    }
    // indices must be unsigned integer scalars
    let bytes = triangle_with(|g, prim| {
        let v = g.view(&[0u8; 12], None);
        prim["indices"] = json!(g.accessor(v, F32, 3, "SCALAR", false));
    });
    assert!(err_text(load_bytes("t.glb", &bytes).1).contains("unsigned integers"));
}

#[test]
fn offsets_and_counts_that_wrap_are_errors_not_panics() {
    let big = [u64::MAX, 1 << 63, (1 << 62) + 1, u32::MAX as u64];
    for v in big {
        for (which, key) in [
            ("accessors", "byteOffset"),
            ("accessors", "count"),
            ("bufferViews", "byteOffset"),
            ("bufferViews", "byteLength"),
            ("bufferViews", "byteStride"),
        ] {
            let bytes = triangle_with(|_, _| {});
            let (mut doc, bin) = split(&bytes);
            doc[which][0][key] = json!(v);
            let (_d, r) = load_bytes("w.glb", &glb_bytes(&doc, &bin));
            // an error that names the object at fault or the value (a wrapped offset panicked)
            let e = err_text(r);
            assert!(
                e.contains(&format!("{which}[0]")) || e.contains(&v.to_string()),
                "{which}.{key} = {v}: {e}"
            );
        }
    }
    // sparse: more values than elements, offsets past the view
    let bytes = triangle_with(|g, prim| {
        let iv = g.view(&[0u8; 4], None);
        let vv = g.view(&[0u8; 12], None);
        let a = prim["attributes"]["POSITION"].as_u64().unwrap() as usize;
        g.accessors[a]["sparse"] = json!({"count": 5, "indices": {"bufferView": iv, "componentType": U16},
            "values": {"bufferView": vv}});
    });
    assert!(err_text(load_bytes("s.glb", &bytes).1).contains("more than the accessor's"));
    let bytes = triangle_with(|g, prim| {
        let iv = g.view(&[0u8; 4], None);
        let vv = g.view(&[0u8; 12], None);
        let a = prim["attributes"]["POSITION"].as_u64().unwrap() as usize;
        g.accessors[a]["sparse"] = json!({"count": 1, "indices": {"bufferView": iv, "componentType": U16, "byteOffset": u64::MAX},
            "values": {"bufferView": vv}});
    });
    assert!(err_text(load_bytes("s.glb", &bytes).1).contains("out of range"));
}

#[test]
fn declared_sizes_are_bounded_by_the_file_size() {
    // 2^31 positions over a 36-byte view, and 2^31 zero-filled positions without a view: both
    // refused at once (the second would be a 24 GB allocation)
    let real = triangle_with(|g, prim| {
        let a = prim["attributes"]["POSITION"].as_u64().unwrap() as usize;
        g.accessors[a]["count"] = json!(1u64 << 31);
    });
    assert!(err_text(load_bytes("c.glb", &real).1).contains("reads past the end"));
    let zeros = triangle_with(|g, prim| {
        let a = prim["attributes"]["POSITION"].as_u64().unwrap() as usize;
        g.accessors[a]["count"] = json!(1u64 << 31);
        g.accessors[a].as_object_mut().unwrap().remove("bufferView");
    });
    let t = std::time::Instant::now();
    assert!(err_text(load_bytes("z.glb", &zeros).1).contains("more than this file's size allows"));
    assert!(t.elapsed().as_secs_f32() < 2.0);
}

#[test]
fn uris_cannot_reach_outside_the_scene_folder() {
    for uri in [
        "/etc/passwd",
        "../outside.bin",
        "file:///etc/passwd",
        "/dev/zero",
        "%2Fetc%2Fpasswd",
    ] {
        let bytes = triangle_with(|_, _| {});
        let (mut doc, _) = split(&bytes);
        doc["buffers"][0]["uri"] = json!(uri);
        let dir = tempfile::tempdir().unwrap();
        let inner = dir.path().join("scene");
        std::fs::create_dir(&inner).unwrap();
        std::fs::write(dir.path().join("outside.bin"), vec![0u8; 64]).unwrap();
        let p = inner.join("s.gltf");
        std::fs::write(&p, serde_json::to_vec(&doc).unwrap()).unwrap();
        let e = load_scene(&p, &LoadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("scene's folder") || e.contains("absolute"),
            "{uri}: {e}"
        );
    }
}

#[test]
fn non_finite_vertices_are_dropped_with_a_warning() {
    let mut g = Glb::default();
    let doc = floor_doc(&mut g, |g| {
        let p = g.positions(&[
            [1.0, 0.0, 1.0],
            [f32::NAN, 0.0, 1.0],
            [1.0, f32::INFINITY, 2.0],
        ]);
        json!({"attributes": {"POSITION": p}})
    });
    let (_d, r) = load_bytes("nan.glb", &g.finish(doc));
    let scene = r.unwrap();
    assert_eq!(scene.triangle_count(), 2, "the NaN triangle is gone");
    assert!(
        scene.warnings.iter().any(|w| w.contains("non-finite")),
        "{:?}",
        scene.warnings
    );
    assert!(scene.bounds().max.iter().all(|c| c.is_finite()));
    let sim = Simulator::new(Arc::new(scene), Embodiment::default(), 0.1, Some(0.0)).unwrap();
    assert!(sim.warnings().iter().any(|w| w.contains("non-finite")));
}

#[test]
fn a_stray_vertex_is_left_out_of_the_grid_and_a_scene_too_large_is_an_error_naming_the_override() {
    let mut g = Glb::default();
    let doc = floor_doc(&mut g, |g| {
        let p = g.positions(&[[5.0, 1.0, 5.0], [-10000.0, 1.0, 5.0], [5.0, 1.0, 6.0]]);
        json!({"attributes": {"POSITION": p}})
    });
    let (_d, r) = load_bytes("stray.glb", &g.finish(doc));
    let scene = Arc::new(r.unwrap());
    let t = std::time::Instant::now();
    let sim = Simulator::new(scene.clone(), Embodiment::default(), 0.05, Some(0.0)).unwrap();
    assert!(t.elapsed().as_secs_f32() < 10.0);
    assert!(
        sim.grid.nx <= 202 && sim.grid.nz <= 202,
        "{}x{}",
        sim.grid.nx,
        sim.grid.nz
    );
    assert!(sim.grid.cell_of(&Point3::new(2.0, 0.0, 2.0)).is_some());
    assert!(
        sim.warnings()[0].contains("1 isolated vertices"),
        "{:?}",
        sim.warnings()
    );
    // a scene that really is larger than the limit: an error that names its size and the flag
    let e = Simulator::with_limits(
        scene,
        Embodiment::default(),
        0.05,
        Some(0.0),
        &GridLimits {
            max_extent: 5.0,
            max_cells: 1 << 24,
        },
    )
    .err()
    .unwrap();
    assert!(matches!(e, NavError::ExtentTooLarge { .. }));
    let text = e.to_string();
    assert!(
        text.contains("--max-extent") && text.contains("10010.0 m"),
        "{text}"
    );
}

#[test]
fn unusable_cell_sizes_are_errors() {
    let bytes = triangle_with(|_, _| {});
    let scene = Arc::new(load_bytes("t.glb", &bytes).1.unwrap());
    for cell in [f32::NAN, 0.0, -0.05, 0.001, 5.0, f32::INFINITY] {
        let e = Simulator::new(scene.clone(), Embodiment::default(), cell, Some(0.0)).err();
        assert!(matches!(e, Some(NavError::BadCellSize { .. })), "{cell}");
    }
}

#[test]
fn subnormal_and_astronomical_coordinates_do_not_reach_the_collision_world() {
    // found by the fuzzer: a flipped bit made one coordinate subnormal (-1.5e-39) and parry's
    // bounding-volume build indexed out of range; an exponent flip gives 1e30-sized vertices
    let mut g = Glb::default();
    let doc = floor_doc(&mut g, |g| {
        let p = g.positions(&[
            [1.0, -1.469_368e-39, 1.0],
            [2.0, 0.0, 1.0],
            [1.0, 8.968_31e-44, 2.0],
            [3.0e30, 0.0, 1.0],
            [4.0, 0.0, 1.0],
            [4.0, 0.0, 2.0],
        ]);
        let i = g.indices_u16(&[0, 1, 2, 3, 4, 5]);
        json!({"attributes": {"POSITION": p}, "indices": i})
    });
    let (_d, r) = load_bytes("tiny.glb", &g.finish(doc));
    let scene = r.unwrap();
    assert_eq!(
        scene.triangle_count(),
        3,
        "the 3e30 triangle is dropped, the tiny one kept"
    );
    assert!(
        scene
            .warnings
            .iter()
            .any(|w| w.contains("beyond 10,000 km")),
        "{:?}",
        scene.warnings
    );
    let sim = Simulator::new(Arc::new(scene), Embodiment::default(), 0.1, None).unwrap();
    assert!(sim.grid.largest_area() > 50.0);
}

#[test]
fn a_primitive_with_no_finite_vertex_leaves_the_bounds_alone() {
    let mut g = Glb::default();
    let doc = floor_doc(&mut g, |g| {
        let p = g.positions(&[
            [f32::NAN; 3],
            [f32::INFINITY, 0.0, 0.0],
            [0.0, 0.0, f32::NAN],
        ]);
        json!({"attributes": {"POSITION": p}})
    });
    let (_d, r) = load_bytes("allnan.glb", &g.finish(doc));
    let scene = r.unwrap();
    assert_eq!(
        scene.primitives.len(),
        1,
        "the all-NaN primitive is left out"
    );
    assert!(scene.warnings.iter().any(|w| w.contains("non-finite")));
    let b = scene.bounds();
    assert_eq!((b.min.x, b.max.x), (0.0, 10.0));
}

/// Basis Universal data reaches the C++ transcoder only after its container is checked; KTX2
/// has no checksum of its own, so corrupted BasisLZ codebooks, Huffman tables and slices, and
/// UASTC blocks, do reach it (re-packed into a `.basis` file whose checksums are computed
/// here). Each corruption must load or fail cleanly; an out-of-bounds access would end the test
/// binary.
#[test]
fn corrupted_basis_universal_data_inside_ktx2_is_a_clean_error_or_a_scene() {
    use panonav_sim::house::{generate_house, HouseSpec};
    use panonav_sim::scene::basisu::BasisCodec;
    use panonav_sim::scene::hm3d::export::{texture_structure, tile_texture};
    use panonav_sim::scene::{write_glb_with, TextureEncoding, WriteOptions};
    let mut s = generate_house(&HouseSpec {
        rooms: 1,
        ..Default::default()
    })
    .unwrap();
    texture_structure(&mut s, tile_texture(2));
    let dir = tempfile::tempdir().unwrap();
    let (mut loaded, mut failed) = (0, 0);
    for codec in [BasisCodec::Etc1s, BasisCodec::Uastc] {
        let p = dir.path().join("k.glb");
        write_glb_with(
            &s,
            &p,
            &WriteOptions {
                textures: TextureEncoding::Ktx2(codec),
                ..Default::default()
            },
        )
        .unwrap();
        let glb = std::fs::read(&p).unwrap();
        let ktx = glb
            .windows(12)
            .position(|w| w.starts_with(b"\xabKTX 20"))
            .expect("the KTX2 image");
        let le64 = |at: usize| u64::from_le_bytes(glb[at..at + 8].try_into().unwrap()) as usize;
        // the global data (ETC1S: codebooks, tables, slice descriptions) or level 0 (UASTC, zstd)
        let (from, len) = match codec {
            BasisCodec::Etc1s => (ktx + le64(ktx + 64), le64(ktx + 72)),
            BasisCodec::Uastc => (ktx + le64(ktx + 80), le64(ktx + 88)),
        };
        let mut rng = 0x9e37_79b9_7f4a_7c15u64;
        for case in 0..150 {
            let mut bad = glb.clone();
            for _ in 0..1 + case % 4 {
                rng ^= rng << 13;
                rng ^= rng >> 7;
                rng ^= rng << 17;
                let at = from + (rng as usize) % len.max(1);
                bad[at] = bad[at].wrapping_add(1 + (rng >> 32) as u8 % 255);
            }
            match load_bytes("k.glb", &bad).1 {
                Ok(_) => loaded += 1,
                Err(e) => {
                    let m = e.to_string();
                    assert!(m.contains("images[0]"), "{m}");
                    failed += 1;
                }
            }
        }
    }
    assert_eq!(loaded + failed, 300);
    assert!(
        failed > 0,
        "no corruption was noticed: the data did not reach the decoder"
    );
}
