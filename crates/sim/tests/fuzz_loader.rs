//! A mutation fuzzer for the scene loader, run by `cargo test` for a bounded time.
//!
//! Seeds are real GLBs: the shared repro files and furniture (meshopt + quantized, textured,
//! unlit), the generated house, a meshopt-compressed grid with filters and a sparse
//! accessor built here, and a textured room with `.basis` (ETC1S), KTX2 ETC1S and KTX2 UASTC
//! textures. Each case applies one to three mutations: structured ones on the JSON
//! (huge, negative, fractional or mistyped counts/offsets/strides/indices, wrong accessor
//! types and component types, meshopt modes/filters/strides, removed keys, URIs) and byte-level
//! ones (truncation, bit flips in the JSON or BIN chunk, inserted garbage). The loader must
//! return `Ok` or `Err` for every case: a panic fails the test (the case is saved to
//! `target/fuzz-failures/`), and an abort or crash ends the test binary. Loaded scenes also
//! build a coarse navigable grid.
//!
//! `PANONAV_FUZZ_SECS` (default 20) bounds the time, `PANONAV_FUZZ_SEED` picks the seed; the
//! figures (cases, seconds, loaded, errors) go to stderr (`--nocapture`) and to
//! `target/fuzz-summary.txt`.

mod common;

use common::glb::*;
use panonav_sim::house::{generate_house, write_house, HouseSpec};
use panonav_sim::scene::basisu::BasisCodec;
use panonav_sim::scene::hm3d::export::{texture_structure, tile_texture};
use panonav_sim::scene::{parse_scene_bytes, write_glb_with, TextureEncoding, WriteOptions};
use panonav_sim::{Embodiment, GridLimits, LoadOptions, Simulator};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::{json, Value};
use std::panic::AssertUnwindSafe;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};

fn shared() -> PathBuf {
    common::shared_dir("")
}

/// A meshopt-compressed grid: positions (no filter), octahedral normals, TRIANGLES indices,
/// an exponential-filtered attribute, and a sparse accessor.
fn meshopt_seed() -> Vec<u8> {
    let n = 8usize;
    let mut pos: Vec<[f32; 3]> = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            pos.push([i as f32 * 0.5, 0.0, j as f32 * 0.5]);
        }
    }
    let w = (n + 1) as u32;
    let mut idx = Vec::new();
    for j in 0..n as u32 {
        for i in 0..n as u32 {
            let a = j * w + i;
            idx.extend_from_slice(&[a, a + w, a + 1, a + 1, a + w, a + w + 1]);
        }
    }
    let nrm: Vec<[f32; 4]> = pos.iter().map(|_| [0.0, 1.0, 0.0, 0.0]).collect();
    let oct: Vec<[i8; 4]> = meshopt::encoding::encode_filter_oct(&nrm, 8);
    let mut g = Glb::default();
    let streams: Vec<(Vec<u8>, usize, &str, &str, usize)> = vec![
        (
            meshopt::encoding::encode_vertex_buffer(&pos).unwrap(),
            12,
            "ATTRIBUTES",
            "NONE",
            pos.len(),
        ),
        (
            meshopt::encoding::encode_vertex_buffer(&oct).unwrap(),
            4,
            "ATTRIBUTES",
            "OCTAHEDRAL",
            pos.len(),
        ),
        (
            meshopt::encoding::encode_index_buffer(&idx, pos.len()).unwrap(),
            4,
            "TRIANGLES",
            "NONE",
            idx.len(),
        ),
    ];
    let mut fallback = 0;
    for (enc, stride, mode, filter, count) in &streams {
        let off = g.raw(enc);
        g.views.push(json!({"buffer": 1, "byteOffset": fallback, "byteLength": stride * count,
            "byteStride": if *mode == "ATTRIBUTES" { json!(stride) } else { Value::Null },
            "extensions": {"EXT_meshopt_compression": {"buffer": 0, "byteOffset": off,
            "byteLength": enc.len(), "byteStride": stride, "count": count, "mode": mode, "filter": filter}}}));
        fallback += stride * count;
    }
    for v in g.views.iter_mut() {
        if v["byteStride"].is_null() {
            v.as_object_mut().unwrap().remove("byteStride");
        }
    }
    let p = g.accessor(0, F32, pos.len(), "VEC3", false);
    let nr = g.accessor(1, I8, pos.len(), "VEC3", true);
    let ix = g.accessor(2, U32, idx.len(), "SCALAR", false);
    // a sparse accessor over zeros: colours of two vertices
    let si = g.view(&[0u8, 0, 5, 0], None);
    let sv = g.view(&[0u8; 24], None);
    g.accessors.push(json!({"componentType": F32, "count": pos.len(), "type": "VEC3",
        "sparse": {"count": 2, "indices": {"bufferView": si, "componentType": U16}, "values": {"bufferView": sv}}}));
    let col = g.accessors.len() - 1;
    let doc = json!({
        "extensionsUsed": ["EXT_meshopt_compression", "KHR_mesh_quantization"],
        "extensionsRequired": ["EXT_meshopt_compression", "KHR_mesh_quantization"],
        "buffers": [{}, {"byteLength": fallback, "extensions": {"EXT_meshopt_compression": {"fallback": true}}}],
        "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"name": "sofa_grid", "children": [1], "translation": [1, 0, 0]}, {"name": "part", "mesh": 0, "rotation": [0, 0.38, 0, 0.92]}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": p, "NORMAL": nr, "COLOR_0": col}, "indices": ix, "mode": 4}]}],
    });
    let mut bytes = g.finish(doc.clone());
    // finish() overwrote buffer 1: put the fallback buffer back
    let (mut d, bin) = split(&bytes);
    d["buffers"][1] = doc["buffers"][1].clone();
    bytes = glb_bytes(&d, &bin);
    bytes
}

fn split(glb: &[u8]) -> (Value, Vec<u8>) {
    let jl = u32::from_le_bytes(glb[12..16].try_into().unwrap()) as usize;
    let doc = serde_json::from_slice(&glb[20..20 + jl]).unwrap();
    let bin = if glb.len() >= 28 + jl {
        glb[28 + jl..].to_vec()
    } else {
        Vec::new()
    };
    (doc, bin)
}

fn seeds() -> Vec<(String, Vec<u8>)> {
    let shared = shared();
    let mut out = Vec::new();
    let mut files: Vec<PathBuf> = std::fs::read_dir(shared.join("repro/hostile-scenes"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    for f in [
        "assets/furniture/kenney/loungeSofa.glb",
        "assets/furniture/kenney/televisionVintage.glb",
        "assets/furniture/catalog/washing-machine.glb",
        "assets/furniture/catalog/rug-rect.glb",
        "assets/furniture/catalog/toilet.glb",
    ] {
        files.push(shared.join(f));
    }
    files.sort();
    for f in files {
        let bytes = std::fs::read(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        out.push((f.file_name().unwrap().to_string_lossy().into_owned(), bytes));
    }
    let dir = tempfile::tempdir().unwrap();
    let house = generate_house(&HouseSpec::default()).unwrap();
    let hp = dir.path().join("house.glb");
    write_house(&house, &hp).unwrap();
    out.push(("house.glb".into(), std::fs::read(&hp).unwrap()));
    out.push(("meshopt-grid.glb".into(), meshopt_seed()));
    // Basis Universal textures: mutations reach the C++ transcoder through every container
    let mut textured = generate_house(&HouseSpec {
        rooms: 1,
        ..Default::default()
    })
    .unwrap();
    texture_structure(
        &mut textured,
        image::imageops::resize(
            &tile_texture(0),
            32,
            32,
            image::imageops::FilterType::Nearest,
        ),
    );
    for (name, textures) in [
        ("basis-etc1s.glb", TextureEncoding::Basis(BasisCodec::Etc1s)),
        ("ktx2-etc1s.glb", TextureEncoding::Ktx2(BasisCodec::Etc1s)),
        ("ktx2-uastc.glb", TextureEncoding::Ktx2(BasisCodec::Uastc)),
    ] {
        let p = dir.path().join(name);
        write_glb_with(
            &textured,
            &p,
            &WriteOptions {
                textures,
                ..Default::default()
            },
        )
        .unwrap();
        out.push((name.into(), std::fs::read(&p).unwrap()));
    }
    out
}

const INTERESTING: &[i128] = &[
    0,
    1,
    2,
    3,
    4,
    -1,
    255,
    256,
    65535,
    65536,
    1 << 31,
    (1 << 32) - 1,
    1 << 32,
    1 << 40,
    1 << 62,
    (1 << 63) - 1,
    1 << 63,
    (1 << 64) - 1,
];

fn interesting_number(rng: &mut ChaCha8Rng, current: Option<i128>) -> Value {
    match rng.random_range(0..8) {
        0 => json!(1.5),
        1 => json!(-1e300),
        2 => json!(1e300),
        3 => match current {
            Some(c) => json!((c + rng.random_range(-3..=3)).clamp(-(1 << 62), 1 << 62) as i64),
            None => json!(7),
        },
        _ => {
            let v = INTERESTING[rng.random_range(0..INTERESTING.len())];
            if v < 0 {
                json!(v as i64)
            } else {
                json!(v as u64)
            }
        }
    }
}

/// Every (path, value) leaf of a JSON document.
fn leaves(v: &Value, path: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                path.push(json!(k));
                out.push(path.clone());
                leaves(c, path, out);
                path.pop();
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                path.push(json!(i));
                out.push(path.clone());
                leaves(c, path, out);
                path.pop();
            }
        }
        _ => {}
    }
}

fn at<'v>(v: &'v mut Value, path: &[Value]) -> Option<&'v mut Value> {
    let mut cur = v;
    for p in path {
        cur = match p {
            Value::String(k) => cur.get_mut(k.as_str())?,
            Value::Number(i) => cur.get_mut(i.as_u64()? as usize)?,
            _ => return None,
        };
    }
    Some(cur)
}

const KEYS: &[&str] = &[
    "count",
    "byteOffset",
    "byteLength",
    "byteStride",
    "bufferView",
    "buffer",
    "componentType",
    "type",
    "mode",
    "filter",
    "indices",
    "material",
    "mesh",
    "source",
    "index",
    "texCoord",
    "children",
    "nodes",
    "scene",
    "POSITION",
    "NORMAL",
    "COLOR_0",
    "TEXCOORD_0",
    "uri",
];

/// One structured mutation of the document.
fn mutate_json(doc: &mut Value, rng: &mut ChaCha8Rng) {
    let mut all = Vec::new();
    leaves(doc, &mut Vec::new(), &mut all);
    if all.is_empty() {
        return;
    }
    // prefer the fields the reader trusts: counts, offsets, strides, indices, meshopt
    let keyed: Vec<&Vec<Value>> = all
        .iter()
        .filter(|p| {
            p.last()
                .and_then(Value::as_str)
                .is_some_and(|k| KEYS.contains(&k))
        })
        .collect();
    let path = if !keyed.is_empty() && rng.random_bool(0.8) {
        keyed[rng.random_range(0..keyed.len())].clone()
    } else {
        all[rng.random_range(0..all.len())].clone()
    };
    let key = path
        .last()
        .and_then(Value::as_str)
        .unwrap_or("")
        .to_string();
    if rng.random_bool(0.08) {
        // remove the key or element
        let (parent, last) = path.split_at(path.len() - 1);
        if let Some(p) = at(doc, parent) {
            match (&last[0], p) {
                (Value::String(k), Value::Object(m)) => {
                    m.remove(k);
                }
                (Value::Number(i), Value::Array(a)) => {
                    let i = i.as_u64().unwrap() as usize;
                    if i < a.len() {
                        a.remove(i);
                    }
                }
                _ => {}
            }
        }
        return;
    }
    let Some(slot) = at(doc, &path) else {
        return;
    };
    let current = slot.as_i64().map(|v| v as i128);
    *slot = match (key.as_str(), rng.random_range(0..10)) {
        ("type", 0..=6) => json!(
            ["SCALAR", "VEC2", "VEC3", "VEC4", "MAT2", "MAT3", "MAT4", "VEC9"]
                [rng.random_range(0..8)]
        ),
        ("mode", 0..=6) if slot.is_string() => {
            json!(["ATTRIBUTES", "TRIANGLES", "INDICES", "POINTS"][rng.random_range(0..4)])
        }
        ("filter", 0..=6) => json!(
            [
                "NONE",
                "OCTAHEDRAL",
                "QUATERNION",
                "EXPONENTIAL",
                "COLOR",
                "X"
            ][rng.random_range(0..6)]
        ),
        ("componentType", 0..=6) => {
            json!([5120, 5121, 5122, 5123, 5125, 5126, 5124, 0][rng.random_range(0..8)])
        }
        ("uri", 0..=6) => json!(
            [
                "/etc/passwd",
                "../x.bin",
                "/dev/zero",
                "data:application/octet-stream;base64,AAAA",
                "data:x",
                "%2e%2e/%2e%2e/etc/passwd",
                "a%",
                "%é"
            ][rng.random_range(0..8)]
        ),
        ("mode", _) if !slot.is_string() => json!(rng.random_range(0..8)),
        (_, 7) => [
            json!("7"),
            json!(null),
            json!(true),
            json!([1, 2]),
            json!({"a": 1}),
        ][rng.random_range(0..5)]
        .clone(),
        (_, 8) if slot.is_array() => {
            let mut a = slot.as_array().cloned().unwrap_or_default();
            if let Some(first) = a.first().cloned() {
                a.push(first);
            }
            json!(a)
        }
        _ => interesting_number(rng, current),
    };
}

/// One byte-level mutation of a whole file.
fn mutate_bytes(bytes: &mut Vec<u8>, rng: &mut ChaCha8Rng) {
    if bytes.is_empty() {
        return;
    }
    match rng.random_range(0..5) {
        0 => {
            let n = rng.random_range(0..bytes.len());
            bytes.truncate(n);
        }
        1 | 2 => {
            // flips, biased to the BIN chunk (after the JSON) where the data lives
            let start = if bytes.len() > 20 && rng.random_bool(0.7) {
                let jl = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
                (20 + jl).min(bytes.len() - 1)
            } else {
                0
            };
            for _ in 0..rng.random_range(1..8) {
                let i = rng.random_range(start..bytes.len());
                bytes[i] ^= 1 << rng.random_range(0..8);
            }
        }
        3 => {
            let i = rng.random_range(0..bytes.len());
            let v: u8 = rng.random();
            bytes[i] = [0, 0xff, 0x7f, 0x80, v][rng.random_range(0..5)];
        }
        _ => {
            let i = rng.random_range(0..=bytes.len());
            let junk: Vec<u8> = (0..rng.random_range(1..16)).map(|_| rng.random()).collect();
            bytes.splice(i..i, junk);
        }
    }
}

fn mutate(seed: &[u8], rng: &mut ChaCha8Rng) -> Vec<u8> {
    let structured = seed.starts_with(b"glTF") && seed.len() > 20 && rng.random_bool(0.75);
    let mut bytes = if structured {
        let (mut doc, bin) = split(seed);
        for _ in 0..rng.random_range(1..=3) {
            mutate_json(&mut doc, rng);
        }
        glb_bytes(&doc, &bin)
    } else {
        seed.to_vec()
    };
    if !structured || rng.random_bool(0.2) {
        mutate_bytes(&mut bytes, rng);
    }
    bytes
}

/// A case that panicked, saved as `target/fuzz-failures/NAME`: its path and the panic's text.
fn saved_panic(name: &str, bytes: &[u8], p: Box<dyn std::any::Any + Send>) -> String {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("../fuzz-failures");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join(name);
    std::fs::write(&f, bytes).unwrap();
    let msg = p
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_default();
    format!("{}: {msg}", f.display())
}

#[test]
fn the_loader_survives_mutated_real_files() {
    let secs: f64 = std::env::var("PANONAV_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20.0);
    let seed: u64 = std::env::var("PANONAV_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(0x9a40_0a1e);
    let seeds = seeds();
    let dir = tempfile::tempdir().unwrap();
    // a file beside the scene that a mutated relative URI may legitimately name
    std::fs::write(dir.path().join("x.bin"), vec![0u8; 256]).unwrap();
    let scene_path = dir.path().join("case.glb");
    let options = LoadOptions::default();
    let limits = GridLimits {
        max_extent: 60.0,
        max_cells: 1 << 16,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let start = Instant::now();
    let budget = Duration::from_secs_f64(secs);
    let (mut cases, mut loaded, mut errors, mut grids) = (0u64, 0u64, 0u64, 0u64);
    let mut panics: Vec<String> = Vec::new();
    // the unmutated seeds first: each must load or fail cleanly too
    let mut queue: Vec<(String, Vec<u8>)> = seeds.clone();
    while start.elapsed() < budget || !queue.is_empty() {
        let (name, bytes) = match queue.pop() {
            Some(c) => c,
            None => {
                let (name, s) = &seeds[rng.random_range(0..seeds.len())];
                (name.clone(), mutate(s, &mut rng))
            }
        };
        cases += 1;
        let build_grid = cases % 8 == 0;
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
            let r = parse_scene_bytes(&scene_path, &bytes, &options);
            if let (Ok(scene), true) = (&r, build_grid) {
                let _ = Simulator::with_limits(
                    Arc::new(scene.clone()),
                    Embodiment::default(),
                    0.25,
                    None,
                    &limits,
                );
                return (r.is_ok(), true);
            }
            (r.is_ok(), false)
        }));
        match outcome {
            Ok((ok, grid)) => {
                if ok {
                    loaded += 1;
                } else {
                    errors += 1;
                }
                grids += grid as u64;
            }
            Err(p) => panics.push(saved_panic(&format!("case-{cases}-{name}"), &bytes, p)),
        }
    }
    let summary = format!(
        "fuzz_loader: {cases} cases in {:.1} s (seed {seed}, {} seeds): {loaded} loaded ({grids} with a navigable grid), {errors} clean errors, {} panics",
        start.elapsed().as_secs_f64(),
        seeds.len(),
        panics.len()
    );
    eprintln!("{summary}");
    let _ = std::fs::write(
        Path::new(env!("CARGO_TARGET_TMPDIR")).join("../fuzz-summary.txt"),
        &summary,
    );
    assert!(panics.is_empty(), "{summary}\n{}", panics.join("\n"));
    assert!(cases > seeds.len() as u64, "{summary}");
    assert!(
        loaded > 0 && errors > 0,
        "the mutations are too weak or too strong: {summary}"
    );
}

/// One structured mutation of a `.navmesh`: a 4-byte word of the headers (the set header and
/// settings, a tile record, a tile's `dtMeshHeader`) or of the arrays after them replaced by
/// an interesting number.
fn mutate_navmesh(bytes: &mut [u8], rng: &mut ChaCha8Rng) {
    if bytes.len() < 8 {
        return;
    }
    let words = bytes.len() / 4;
    let w = if rng.random_bool(0.7) {
        rng.random_range(0..words.min(60))
    } else {
        rng.random_range(0..words)
    };
    let old = i32::from_le_bytes(bytes[4 * w..4 * w + 4].try_into().unwrap());
    let v: i32 = match rng.random_range(0..8) {
        0 => 0,
        1 => -1,
        2 => i32::MAX,
        3 => i32::MIN,
        4 => old.wrapping_add(1),
        5 => old.wrapping_sub(1),
        6 => old.wrapping_mul(1 << rng.random_range(1..16)),
        _ => f32::NAN.to_bits() as i32,
    };
    bytes[4 * w..4 * w + 4].copy_from_slice(&v.to_le_bytes());
}

#[test]
fn the_navmesh_reader_survives_mutated_navmeshes() {
    use panonav_sim::episodes::hm3d::navmesh_settings;
    use panonav_sim::navmesh::{build_recast, parse_navmesh, NavMeshOrigin};
    let secs: f64 = std::env::var("PANONAV_FUZZ_SECS")
        .ok()
        .and_then(|s| s.parse().ok())
        .map(|s: f64| s / 2.0)
        .unwrap_or(10.0);
    let mut rng = ChaCha8Rng::seed_from_u64(0x0a5e_7e57);
    let mut seeds: Vec<(String, Vec<u8>)> = Vec::new();
    let mut worlds = Vec::new();
    for storeys in [1, 2] {
        let scene = generate_house(&HouseSpec {
            seed: 3,
            rooms: 4,
            storeys,
            ..Default::default()
        })
        .unwrap();
        let mesh = build_recast(&scene, &navmesh_settings()).unwrap();
        for version in [1, 2] {
            seeds.push((
                format!("house-{storeys}-storeys-v{version}.navmesh"),
                mesh.to_bytes(version),
            ));
        }
        worlds.push(Arc::new(scene));
    }
    let limits = GridLimits {
        max_extent: 60.0,
        max_cells: 1 << 16,
    };
    let start = Instant::now();
    let budget = Duration::from_secs_f64(secs);
    let (mut cases, mut read, mut errors) = (0u64, 0u64, 0u64);
    let mut panics = Vec::new();
    let mut queue = seeds.clone();
    while start.elapsed() < budget || !queue.is_empty() {
        let (name, bytes) = match queue.pop() {
            Some(c) => c,
            None => {
                let (name, s) = &seeds[rng.random_range(0..seeds.len())];
                let mut b = s.clone();
                for _ in 0..rng.random_range(1..=3) {
                    if rng.random_bool(0.6) {
                        mutate_navmesh(&mut b, &mut rng);
                    } else {
                        mutate_bytes(&mut b, &mut rng);
                    }
                }
                (name.clone(), b)
            }
        };
        cases += 1;
        let scene = worlds[(cases % 2) as usize].clone();
        let outcome = std::panic::catch_unwind(AssertUnwindSafe(|| {
            let parsed = parse_navmesh(&bytes);
            if let Ok(mesh) = &parsed {
                // what a loaded navmesh is for: the surface rasterised from it
                let origin = NavMeshOrigin::File {
                    file: name.clone(),
                    polygons: mesh.walkable_polys(),
                    agent: None,
                };
                let _ = Simulator::with_surface(
                    scene,
                    Embodiment::default(),
                    0.25,
                    None,
                    &limits,
                    Some((mesh, origin)),
                );
            }
            parsed.is_ok()
        }));
        match outcome {
            Ok(true) => read += 1,
            Ok(false) => errors += 1,
            Err(p) => panics.push(saved_panic(
                &format!("navmesh-case-{cases}-{name}"),
                &bytes,
                p,
            )),
        }
    }
    let summary = format!(
        "fuzz navmesh: {cases} cases in {:.1} s ({} seeds): {read} read and rasterised, {errors} clean errors, {} panics",
        start.elapsed().as_secs_f64(),
        seeds.len(),
        panics.len()
    );
    eprintln!("{summary}");
    assert!(panics.is_empty(), "{summary}\n{}", panics.join("\n"));
    assert!(
        read > 0 && errors > 0,
        "the mutations are too weak or too strong: {summary}"
    );
}
