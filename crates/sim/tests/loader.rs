//! The glTF/GLB loader on files a user really has: every error case says what is wrong, and
//! the features real exporters emit (quantised and meshopt-compressed geometry, unlit
//! materials, nested TRS nodes, external and embedded buffers, Z-up files, sidecars) load to
//! the right world geometry. GLBs are built here, byte by byte. The shared CC0 furniture and
//! the houses furnished from it are tested in `house.rs`.

use nalgebra::{Point3, Vector3};
use panonav_sim::scene::{UpAxis, SUPPORTED_EXTENSIONS};
use panonav_sim::{load_scene, LoadOptions, Scene, SceneError};
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

mod common;
use common::glb::*;

const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]];

/// A valid GLB with one indexed triangle.
fn triangle_glb() -> Vec<u8> {
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let i = g.indices_u16(&[0, 1, 2]);
    g.finish(single_mesh_doc(
        json!({"attributes": {"POSITION": p}, "indices": i}),
    ))
}

struct Dir(tempfile::TempDir);
impl Dir {
    fn new() -> Self {
        Dir(tempfile::tempdir().unwrap())
    }
    fn write(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.0.path().join(name);
        std::fs::write(&p, bytes).unwrap();
        p
    }
}

fn load(path: &Path) -> Result<Scene, SceneError> {
    load_scene(path, &LoadOptions::default())
}

fn load_bytes(name: &str, bytes: &[u8]) -> Result<Scene, SceneError> {
    let d = Dir::new();
    let p = d.write(name, bytes);
    load(&p)
}

fn close(a: &Point3<f32>, b: &Point3<f32>, tol: f32) -> bool {
    (a - b).norm() <= tol
}

fn format_detail(e: &SceneError) -> String {
    match e {
        SceneError::Format { detail, .. } => detail.clone(),
        other => panic!("expected SceneError::Format, got {other:?} ({other})"),
    }
}

fn invalid_detail(e: &SceneError) -> String {
    match e {
        SceneError::Invalid { detail, .. } => detail.clone(),
        other => panic!("expected SceneError::Invalid, got {other:?} ({other})"),
    }
}

// ---------------------------------------------------------------------------------------------
// (a) truncated files
// ---------------------------------------------------------------------------------------------

#[test]
fn the_builder_makes_a_loadable_triangle() {
    let s = load_bytes("tri.glb", &triangle_glb()).unwrap();
    assert_eq!(s.triangle_count(), 1);
    assert_eq!(s.primitives[0].positions[1], Point3::new(1.0, 0.0, 0.0));
    // normals were computed (none in the file): the triangle (x, -z) faces +y
    assert!((s.primitives[0].normals[0] - Vector3::y()).norm() < 1e-6);
}

#[test]
fn a_truncated_glb_is_a_format_error_that_says_truncated() {
    let full = triangle_glb();
    // cut inside the header, inside the JSON chunk, inside the BIN chunk, one byte short
    for cut in [6, 10, 30, full.len() / 2, full.len() - 4, full.len() - 1] {
        let e = load_bytes("cut.glb", &full[..cut]).unwrap_err();
        let d = format_detail(&e);
        assert!(
            d.to_lowercase().contains("truncated"),
            "cut at {cut}/{}: '{d}'",
            full.len()
        );
        assert!(e.to_string().contains("cut.glb"), "names the file: {e}");
    }
}

#[test]
fn a_bin_chunk_shorter_than_the_buffer_is_a_truncation_error() {
    // a consistent container whose BIN chunk lost its tail: buffer 0 claims more bytes
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let mut doc = single_mesh_doc(json!({"attributes": {"POSITION": p}}));
    doc["asset"] = json!({"version": "2.0"});
    doc["buffers"] = json!([{"byteLength": 36}]);
    doc["bufferViews"] = json!(g.views);
    doc["accessors"] = json!(g.accessors);
    let e = load_bytes("short.glb", &glb_bytes(&doc, &g.bin[..24])).unwrap_err();
    let d = format_detail(&e);
    assert!(d.contains("truncated") && d.contains("36"), "{d}");
}

// ---------------------------------------------------------------------------------------------
// (b) not glTF at all
// ---------------------------------------------------------------------------------------------

#[test]
fn files_that_are_not_gltf_are_format_errors() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let noise: Vec<u8> = (0..4096).map(|_| rng.random()).collect();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("noise.glb", noise, "JSON"),
        ("empty.glb", vec![], "JSON"),
        ("array.gltf", b"[1, 2, 3]".to_vec(), "not a JSON object"),
        ("string.gltf", b"\"scene\"".to_vec(), "not a JSON object"),
        (
            "noversion.gltf",
            b"{\"nodes\": []}".to_vec(),
            "asset.version",
        ),
        (
            "gltf1.gltf",
            b"{\"asset\": {\"version\": \"1.0\"}}".to_vec(),
            "1.0",
        ),
        ("obj.glb", b"v 0 0 0\nv 1 0 0\nf 1 2 3\n".to_vec(), "JSON"),
    ];
    for (name, bytes, needle) in cases {
        let e = load_bytes(name, &bytes).unwrap_err();
        let d = format_detail(&e);
        assert!(d.contains(needle), "{name}: '{d}' lacks '{needle}'");
    }
    // a GLB container of version 1
    let mut v1 = triangle_glb();
    v1[4] = 1;
    let d = format_detail(&load_bytes("v1.glb", &v1).unwrap_err());
    assert!(d.contains("version 1"), "{d}");
    // a GLB without a JSON chunk
    let mut nojson = triangle_glb();
    nojson[16..20].copy_from_slice(b"XXXX");
    let d = format_detail(&load_bytes("nojson.glb", &nojson).unwrap_err());
    assert!(d.contains("JSON chunk"), "{d}");
}

#[test]
fn a_file_with_only_lines_and_points_is_empty() {
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let bytes = g.finish(json!({
        "nodes": [{"name": "wire", "mesh": 0}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": p}, "mode": 1},
            {"attributes": {"POSITION": p}, "mode": 0}
        ]}],
    }));
    let e = load_bytes("lines.glb", &bytes).unwrap_err();
    assert!(matches!(e, SceneError::Empty { .. }), "{e:?}");
}

// ---------------------------------------------------------------------------------------------
// (c) required extensions
// ---------------------------------------------------------------------------------------------

fn with_required(ext: &[&str]) -> Vec<u8> {
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let mut doc = single_mesh_doc(json!({"attributes": {"POSITION": p}}));
    doc["extensionsRequired"] = json!(ext);
    doc["extensionsUsed"] = json!(ext);
    g.finish(doc)
}

#[test]
fn draco_is_refused_by_name_with_a_way_out() {
    let e = load_bytes("draco.glb", &with_required(&["KHR_draco_mesh_compression"])).unwrap_err();
    match &e {
        SceneError::UnsupportedExtension { extension, .. } => {
            assert_eq!(extension, "KHR_draco_mesh_compression")
        }
        other => panic!("expected UnsupportedExtension, got {other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.contains("KHR_draco_mesh_compression"), "{msg}");
    assert!(msg.contains("gltf-transform"), "says how to fix it: {msg}");
}

#[test]
fn draco_on_a_primitive_without_extensions_required_is_refused_too() {
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let doc = single_mesh_doc(json!({
        "attributes": {"POSITION": p},
        "extensions": {"KHR_draco_mesh_compression": {"bufferView": 0, "attributes": {"POSITION": 0}}}
    }));
    let e = load_bytes("draco2.glb", &g.finish(doc)).unwrap_err();
    assert!(
        matches!(&e, SceneError::UnsupportedExtension { extension, .. } if extension == "KHR_draco_mesh_compression"),
        "{e:?}"
    );
}

#[test]
fn an_unknown_required_extension_is_named_and_the_supported_ones_listed() {
    let e = load_bytes(
        "ext.glb",
        &with_required(&["KHR_mesh_quantization", "EXT_fancy_future_thing"]),
    )
    .unwrap_err();
    match &e {
        SceneError::UnsupportedExtension { extension, .. } => {
            assert_eq!(extension, "EXT_fancy_future_thing")
        }
        other => panic!("expected UnsupportedExtension, got {other:?}"),
    }
    let msg = e.to_string();
    assert!(msg.contains("EXT_fancy_future_thing"), "{msg}");
    for s in SUPPORTED_EXTENSIONS {
        assert!(msg.contains(s), "lists supported {s}: {msg}");
    }
    // the texture codecs not read get their own advice (Basis Universal is read: tests/hm3d.rs)
    let e = load_bytes("webp.glb", &with_required(&["EXT_texture_webp"])).unwrap_err();
    assert!(e.to_string().contains("PNG"), "{e}");
    // every supported extension may be required
    let s = load_bytes("ok.glb", &with_required(SUPPORTED_EXTENSIONS)).unwrap();
    assert_eq!(s.triangle_count(), 1);
    // an extension that is only *used* is no reason to fail
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let mut doc = single_mesh_doc(json!({"attributes": {"POSITION": p}}));
    doc["extensionsUsed"] = json!(["KHR_materials_clearcoat", "EXT_whatever"]);
    assert_eq!(
        load_bytes("used.glb", &g.finish(doc))
            .unwrap()
            .triangle_count(),
        1
    );
}

// ---------------------------------------------------------------------------------------------
// (d) invalid references
// ---------------------------------------------------------------------------------------------

#[test]
fn an_index_out_of_range_is_invalid() {
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let i = g.indices_u32(&[0, 1, 7]);
    let doc = single_mesh_doc(json!({"attributes": {"POSITION": p}, "indices": i}));
    let e = load_bytes("idx.glb", &g.finish(doc)).unwrap_err();
    let d = invalid_detail(&e);
    assert!(d.contains("index 7") && d.contains("3 vertices"), "{d}");
}

#[test]
fn dangling_references_are_invalid_and_name_what_is_missing() {
    // accessor that does not exist
    let mut g = Glb::default();
    let _ = g.positions(&TRI);
    let doc = single_mesh_doc(json!({"attributes": {"POSITION": 9}}));
    let d = invalid_detail(&load_bytes("acc.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("accessors[9]"), "{d}");
    // mesh that does not exist
    let mut g = Glb::default();
    let _ = g.positions(&TRI);
    let doc = json!({"nodes": [{"mesh": 4}], "meshes": []});
    let d = invalid_detail(&load_bytes("mesh.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("meshes[4]"), "{d}");
    // material that does not exist
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let doc = single_mesh_doc(json!({"attributes": {"POSITION": p}, "material": 2}));
    let d = invalid_detail(&load_bytes("mat.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("materials[2]"), "{d}");
    // an accessor that reads past its view
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    g.accessors[p]["count"] = json!(4);
    let doc = single_mesh_doc(json!({"attributes": {"POSITION": p}}));
    let d = invalid_detail(&load_bytes("past.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("past the end"), "{d}");
    // a view that runs past its buffer
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    g.views[0]["byteLength"] = json!(4000);
    let doc = single_mesh_doc(json!({"attributes": {"POSITION": p}}));
    let d = invalid_detail(&load_bytes("view.glb", &g.finish(doc)).unwrap_err());
    assert!(
        d.contains("bufferViews[0]") && d.contains("past the end"),
        "{d}"
    );
    // a scene root that does not exist, and a node that is its own child
    let mut g = Glb::default();
    let _ = g.positions(&TRI);
    let doc = json!({"scene": 0, "scenes": [{"nodes": [5]}], "nodes": []});
    let d = invalid_detail(&load_bytes("root.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("nodes[5]"), "{d}");
    let mut g = Glb::default();
    let _ = g.positions(&TRI);
    let doc = json!({"nodes": [{"children": [0]}]});
    let d = invalid_detail(&load_bytes("self.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("child"), "{d}");
    // a primitive without POSITION
    let mut g = Glb::default();
    let _ = g.positions(&TRI);
    let doc = single_mesh_doc(json!({"attributes": {"NORMAL": 0}}));
    let d = invalid_detail(&load_bytes("nopos.glb", &g.finish(doc)).unwrap_err());
    assert!(d.contains("POSITION"), "{d}");
}

// ---------------------------------------------------------------------------------------------
// (e) missing file
// ---------------------------------------------------------------------------------------------

#[test]
fn a_missing_file_is_an_io_error_naming_the_path() {
    let p = Path::new("/definitely/not/here/house.glb");
    let e = load(p).unwrap_err();
    match &e {
        SceneError::Io { path, source } => {
            assert_eq!(path, p);
            assert_eq!(source.kind(), std::io::ErrorKind::NotFound);
        }
        other => panic!("expected Io, got {other:?}"),
    }
    assert!(e.to_string().contains("/definitely/not/here/house.glb"));
}

// ---------------------------------------------------------------------------------------------
// (f) KHR_mesh_quantization
// ---------------------------------------------------------------------------------------------

#[test]
fn quantized_positions_and_normals_load_to_the_right_world_geometry() {
    // a unit quad in [-1, 1] stored as normalised i16 (stride 8: VEC3 i16 padded to 4 bytes),
    // placed by a node that scales it to metres and moves it
    let q = |v: f32| (v * 32767.0).round() as i16;
    let local: [[f32; 3]; 4] = [
        [-1.0, 0.0, -1.0],
        [1.0, 0.0, -1.0],
        [1.0, 0.25, 1.0],
        [-0.5, 0.0, 0.333],
    ];
    let mut pos_bytes = Vec::new();
    for p in &local {
        for &c in p {
            pos_bytes.extend_from_slice(&q(c).to_le_bytes());
        }
        pos_bytes.extend_from_slice(&[0, 0]); // padding
    }
    // normals as normalised i8, stride 4: +y, +x, a diagonal, -z
    let n8: [[i8; 3]; 4] = [[0, 127, 0], [127, 0, 0], [90, 90, 0], [0, 0, -127]];
    let mut nrm_bytes = Vec::new();
    for n in &n8 {
        nrm_bytes.extend(n.iter().map(|&c| c as u8));
        nrm_bytes.push(0);
    }
    let mut g = Glb::default();
    let pv = g.view(&pos_bytes, Some(8));
    let pa = g.accessor(pv, I16, 4, "VEC3", true);
    let nv = g.view(&nrm_bytes, Some(4));
    let na = g.accessor(nv, I8, 4, "VEC3", true);
    let ia = g.indices_u16(&[0, 2, 1, 0, 3, 2]);
    let scale = [2.5f32, 4.0, 1.5];
    let translation = [10.0f32, 0.5, -3.0];
    let doc = json!({
        "extensionsUsed": ["KHR_mesh_quantization"],
        "extensionsRequired": ["KHR_mesh_quantization"],
        "nodes": [{"name": "quantized", "mesh": 0, "scale": scale, "translation": translation}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": pa, "NORMAL": na}, "indices": ia}]}],
    });
    let s = load_bytes("quant.glb", &g.finish(doc)).unwrap();
    let prim = &s.primitives[0];
    assert_eq!(prim.positions.len(), 4);
    for (got, want) in prim.positions.iter().zip(&local) {
        let expected = Point3::new(
            want[0] * scale[0] + translation[0],
            want[1] * scale[1] + translation[1],
            want[2] * scale[2] + translation[2],
        );
        // one quantisation step (1/32767) times the largest scale, plus f32 rounding
        assert!(
            close(got, &expected, 4.0 / 32767.0 * 1.5 + 1e-5),
            "{got:?} vs {expected:?}"
        );
    }
    // normals: transformed by the inverse transpose of the scale, then normalised
    let inv = Vector3::new(1.0 / scale[0], 1.0 / scale[1], 1.0 / scale[2]);
    for (got, n) in prim.normals.iter().zip(&n8) {
        let raw = Vector3::new(n[0] as f32, n[1] as f32, n[2] as f32) / 127.0;
        let want = raw.component_mul(&inv).normalize();
        assert!((got - want).norm() < 1e-3, "normal {got:?} vs {want:?}");
        assert!((got.norm() - 1.0).abs() < 1e-5);
    }
    assert_eq!(prim.indices, vec![0, 2, 1, 0, 3, 2]);
    let b = s.bounds();
    assert!((b.min.x - 7.5).abs() < 1e-3 && (b.max.x - 12.5).abs() < 1e-3);
    assert!((b.max.y - 1.5).abs() < 1e-3, "y top {}", b.max.y);
}

#[test]
fn unsigned_normalised_texcoords_and_colours_are_read() {
    // u16 normalised UVs and u8 normalised RGBA colours are what quantising exporters write
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let uv: Vec<u8> = [0u16, 0, 65535, 0, 0, 32768]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let uvv = g.view(&uv, None);
    let uva = g.accessor(uvv, U16, 3, "VEC2", true);
    let col: Vec<u8> = vec![255, 0, 0, 255, 0, 255, 0, 128, 0, 0, 255, 0];
    let cv = g.view(&col, None);
    let ca = g.accessor(cv, 5121, 3, "VEC4", true);
    let doc = single_mesh_doc(json!({
        "attributes": {"POSITION": p, "TEXCOORD_0": uva, "COLOR_0": ca}
    }));
    let s = load_bytes("uv.glb", &g.finish(doc)).unwrap();
    let prim = &s.primitives[0];
    let uvs = prim.uvs.as_ref().unwrap();
    assert_eq!(uvs[1], [1.0, 0.0]);
    assert!((uvs[2][1] - 0.5).abs() < 1e-4);
    let c = prim.colors.as_ref().unwrap();
    assert_eq!(c[0], [1.0, 0.0, 0.0, 1.0]);
    assert!((c[1][3] - 128.0 / 255.0).abs() < 1e-6);
}

// ---------------------------------------------------------------------------------------------
// (g) EXT_meshopt_compression
// ---------------------------------------------------------------------------------------------

/// A height-field grid mesh (n x n quads) with positions, normals and indices.
fn grid_mesh(n: usize) -> (Vec<[f32; 3]>, Vec<[f32; 3]>, Vec<u32>) {
    let mut p = Vec::new();
    let mut nr = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            let (x, z) = (i as f32 * 0.1, j as f32 * 0.1);
            let y = 0.05 * (x * 3.0).sin() * (z * 2.0).cos();
            p.push([x, y, z]);
            let nn = Vector3::new(-0.15 * (x * 3.0).cos() * (z * 2.0).cos(), 1.0, 0.0).normalize();
            nr.push([nn.x, nn.y, nn.z]);
        }
    }
    let mut idx = Vec::new();
    let w = (n + 1) as u32;
    for j in 0..n as u32 {
        for i in 0..n as u32 {
            let a = j * w + i;
            idx.extend_from_slice(&[a, a + w, a + 1, a + 1, a + w, a + w + 1]);
        }
    }
    (p, nr, idx)
}

/// One meshopt stream: encoded bytes, byte stride, mode, filter, count, decoded length.
type MeshoptStream<'a> = (Vec<u8>, usize, &'a str, &'a str, usize, usize);

/// The same geometry uncompressed, or with every view meshopt-compressed (positions with no
/// filter, normals octahedral-filtered i8, indices TRIANGLES-encoded) and a fallback buffer
/// without data, as gltfpack writes it.
fn grid_glb(compressed: bool, ext_name: &str) -> Vec<u8> {
    let (pos, nrm, idx) = grid_mesh(12);
    let n = pos.len();
    // octahedral normals: encoded with the filter (8-bit, stride 4); the uncompressed file
    // holds what the filter decodes to
    let nrm4: Vec<[f32; 4]> = nrm.iter().map(|v| [v[0], v[1], v[2], 0.0]).collect();
    let oct: Vec<[i8; 4]> = meshopt::encoding::encode_filter_oct(&nrm4, 8);
    let mut oct_decoded = oct.clone();
    meshopt::encoding::decode_filter_oct(&mut oct_decoded);
    let pos_bytes: Vec<u8> = pos.iter().flatten().flat_map(|v| v.to_le_bytes()).collect();
    let nrm_bytes: Vec<u8> = oct_decoded.iter().flatten().map(|&c| c as u8).collect();
    let idx_bytes: Vec<u8> = idx.iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut g = Glb::default();
    let mut fallback_len = 0usize;
    if compressed {
        let streams: [MeshoptStream; 3] = [
            (
                meshopt::encoding::encode_vertex_buffer(&pos).unwrap(),
                12,
                "ATTRIBUTES",
                "NONE",
                n,
                pos_bytes.len(),
            ),
            (
                meshopt::encoding::encode_vertex_buffer(&oct).unwrap(),
                4,
                "ATTRIBUTES",
                "OCTAHEDRAL",
                n,
                nrm_bytes.len(),
            ),
            (
                meshopt::encoding::encode_index_buffer(&idx, n).unwrap(),
                4,
                "TRIANGLES",
                "NONE",
                idx.len(),
                idx_bytes.len(),
            ),
        ];
        assert!(
            streams[2].0.len() * 3 < idx_bytes.len(),
            "meshopt compresses indices"
        );
        for (enc, stride, mode, filter, count, raw_len) in &streams {
            let off = g.raw(enc);
            let mut ext = json!({
                "buffer": 0, "byteOffset": off, "byteLength": enc.len(),
                "byteStride": stride, "count": count, "mode": mode,
            });
            if *filter != "NONE" {
                ext["filter"] = json!(filter);
            }
            let mut v = json!({
                "buffer": 1, "byteOffset": fallback_len, "byteLength": raw_len,
                "extensions": {ext_name: ext},
            });
            if *mode == "ATTRIBUTES" {
                v["byteStride"] = json!(stride);
            }
            g.views.push(v);
            fallback_len += raw_len;
        }
    } else {
        g.view(&pos_bytes, Some(12));
        g.view(&nrm_bytes, Some(4));
        g.view(&idx_bytes, None);
    }
    let pa = g.accessor(0, F32, n, "VEC3", false);
    let na = g.accessor(1, I8, n, "VEC3", true);
    let ia = g.accessor(2, U32, idx.len(), "SCALAR", false);
    let mut doc = single_mesh_doc(json!({
        "attributes": {"POSITION": pa, "NORMAL": na}, "indices": ia
    }));
    if compressed {
        doc["buffers"] = json!([
            {"byteLength": 0},
            {"byteLength": fallback_len, "extensions": {ext_name: {"fallback": true}}}
        ]);
        doc["extensionsUsed"] = json!([ext_name, "KHR_mesh_quantization"]);
        doc["extensionsRequired"] = json!([ext_name, "KHR_mesh_quantization"]);
    } else {
        doc["extensionsRequired"] = json!(["KHR_mesh_quantization"]);
    }
    g.finish(doc)
}

/// Splits a GLB into its JSON document and BIN chunk.
fn split(bytes: &[u8]) -> (Value, Vec<u8>) {
    let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
    let doc: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
    (doc, bytes[20 + json_len + 8..].to_vec())
}

#[test]
fn meshopt_compressed_geometry_equals_the_uncompressed_geometry() {
    let plain = load_bytes("plain.glb", &grid_glb(false, "")).unwrap();
    for ext in ["EXT_meshopt_compression", "KHR_meshopt_compression"] {
        let packed = load_bytes("packed.glb", &grid_glb(true, ext)).unwrap();
        let (a, b) = (&plain.primitives[0], &packed.primitives[0]);
        assert_eq!(a.indices, b.indices, "{ext}: indices");
        assert_eq!(a.positions, b.positions, "{ext}: positions bit-exact");
        assert_eq!(a.normals.len(), b.normals.len());
        for (x, y) in a.normals.iter().zip(&b.normals) {
            assert!((x - y).norm() < 1e-6, "{ext}: normals {x:?} vs {y:?}");
        }
        assert_eq!(packed.triangle_count(), 12 * 12 * 2);
    }
    // and the octahedral normals decode to the normals that were encoded (8-bit precision)
    let (_, nrm, _) = grid_mesh(12);
    for (got, want) in plain.primitives[0].normals.iter().zip(&nrm) {
        let want = Vector3::new(want[0], want[1], want[2]);
        assert!((got - want).norm() < 0.03, "{got:?} vs {want:?}");
    }
}

#[test]
fn corrupt_meshopt_data_is_a_format_error() {
    // a payload cut short, as a broken download or a bad re-pack leaves it
    let (mut doc, bin) = split(&grid_glb(true, "EXT_meshopt_compression"));
    let ext = &mut doc["bufferViews"][0]["extensions"]["EXT_meshopt_compression"];
    let len = ext["byteLength"].as_u64().unwrap();
    ext["byteLength"] = json!(len / 2);
    let e = load_bytes("corrupt.glb", &glb_bytes(&doc, &bin)).unwrap_err();
    let d = format_detail(&e);
    assert!(d.contains("meshopt") && d.contains("corrupt"), "{d}");
    // and garbage in place of the index stream
    let (mut doc, mut bin) = split(&grid_glb(true, "EXT_meshopt_compression"));
    let ext = &doc["bufferViews"][2]["extensions"]["EXT_meshopt_compression"];
    let off = ext["byteOffset"].as_u64().unwrap() as usize;
    let len = ext["byteLength"].as_u64().unwrap() as usize;
    for b in &mut bin[off..off + len] {
        *b = 0xFF;
    }
    doc["asset"]["generator"] = json!("garbage");
    let r = load_bytes("garbage.glb", &glb_bytes(&doc, &bin));
    // garbage either fails to decode or decodes to indices the range check refuses
    match r {
        Err(SceneError::Format { detail, .. }) => assert!(detail.contains("meshopt"), "{detail}"),
        Err(SceneError::Invalid { detail, .. }) => assert!(detail.contains("index"), "{detail}"),
        other => panic!(
            "garbage meshopt indices loaded: {:?}",
            other.map(|s| s.triangle_count())
        ),
    }
}

#[test]
fn a_meshopt_fallback_buffer_without_the_extension_on_the_view_is_invalid() {
    // a reader that ignores the extension would read the data-less fallback buffer
    let (mut doc, bin) = split(&grid_glb(true, "EXT_meshopt_compression"));
    doc["bufferViews"][0]
        .as_object_mut()
        .unwrap()
        .remove("extensions");
    let d = invalid_detail(&load_bytes("fb.glb", &glb_bytes(&doc, &bin)).unwrap_err());
    assert!(d.contains("buffer 1") && d.contains("no data"), "{d}");
}

// ---------------------------------------------------------------------------------------------
// (h) materials
// ---------------------------------------------------------------------------------------------

#[test]
fn unlit_materials_alpha_modes_and_base_colours_are_read() {
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let doc = json!({
        "extensionsUsed": ["KHR_materials_unlit"],
        "nodes": [{"name": "a", "mesh": 0}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": p}, "material": 0},
            {"attributes": {"POSITION": p}, "material": 1},
            {"attributes": {"POSITION": p}, "material": 2}
        ]}],
        "materials": [
            {"name": "flat", "pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.4, 0.6, 1.0]},
             "extensions": {"KHR_materials_unlit": {}}},
            {"name": "lit", "doubleSided": true, "alphaMode": "MASK", "alphaCutoff": 0.3},
            {"name": "glass", "alphaMode": "BLEND"}
        ],
    });
    let s = load_bytes("unlit.glb", &g.finish(doc)).unwrap();
    assert_eq!(s.materials.len(), 3);
    let m = &s.materials;
    assert!(m[0].unlit && !m[1].unlit && !m[2].unlit);
    assert_eq!(m[0].base_color, [0.2, 0.4, 0.6, 1.0]);
    assert_eq!(m[1].base_color, [1.0; 4], "default factor");
    assert!(m[1].double_sided && !m[0].double_sided);
    assert_eq!(m[1].alpha_mode, panonav_sim::scene::AlphaMode::Mask(0.3));
    assert_eq!(m[2].alpha_mode, panonav_sim::scene::AlphaMode::Blend);
    assert_eq!(
        s.primitives.iter().map(|p| p.material).collect::<Vec<_>>(),
        vec![Some(0), Some(1), Some(2)]
    );
}

// ---------------------------------------------------------------------------------------------
// (i) primitives, non-indexed geometry, strips and fans, node transforms
// ---------------------------------------------------------------------------------------------

#[test]
fn several_primitives_and_non_indexed_geometry_load() {
    let mut g = Glb::default();
    // two non-indexed triangles, and an indexed quad
    let soup = g.positions(&[
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        [2.0, 0.0, 0.0],
        [3.0, 0.0, 0.0],
        [2.0, 0.0, -1.0],
    ]);
    let quad = g.positions(&[
        [0.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 1.0, -1.0],
        [0.0, 1.0, -1.0],
    ]);
    let qi = g.indices_u16(&[0, 1, 2, 0, 2, 3]);
    let doc = json!({
        "nodes": [{"name": "multi", "mesh": 0}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": soup}, "material": 0},
            {"attributes": {"POSITION": quad}, "indices": qi, "material": 1}
        ]}],
        "materials": [{"name": "a"}, {"name": "b"}],
    });
    let s = load_bytes("multi.glb", &g.finish(doc)).unwrap();
    assert_eq!(s.primitives.len(), 2);
    assert_eq!(s.primitives[0].indices, vec![0, 1, 2, 3, 4, 5]);
    assert_eq!(s.primitives[1].indices, vec![0, 1, 2, 0, 2, 3]);
    assert_eq!(s.triangle_count(), 4);
    assert_eq!(s.primitives[0].node, s.primitives[1].node);
    assert_eq!(s.primitives[1].material, Some(1));
}

#[test]
fn triangle_strips_and_fans_become_lists_with_consistent_winding() {
    let mut g = Glb::default();
    let p = g.positions(&[
        [0.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        [1.0, 0.0, 0.0],
        [1.0, 0.0, -1.0],
        [2.0, 0.0, 0.0],
    ]);
    let doc = json!({
        "nodes": [{"name": "strip", "mesh": 0}],
        "meshes": [{"primitives": [
            {"attributes": {"POSITION": p}, "mode": 5},
            {"attributes": {"POSITION": p}, "mode": 6}
        ]}],
    });
    let s = load_bytes("strip.glb", &g.finish(doc)).unwrap();
    assert_eq!(s.primitives[0].triangle_count(), 3, "a 5-vertex strip");
    assert_eq!(s.primitives[1].triangle_count(), 3, "a 5-vertex fan");
    // every strip triangle faces the same way (+y here)
    let prim = &s.primitives[0];
    for t in prim.indices.chunks(3) {
        let (a, b, c) = (
            prim.positions[t[0] as usize],
            prim.positions[t[1] as usize],
            prim.positions[t[2] as usize],
        );
        assert!(
            (b - a).cross(&(c - a)).norm() > 0.5,
            "no degenerate triangle"
        );
    }
    let signs: Vec<bool> = prim
        .indices
        .chunks(3)
        .map(|t| {
            let (a, b, c) = (
                prim.positions[t[0] as usize],
                prim.positions[t[1] as usize],
                prim.positions[t[2] as usize],
            );
            (b - a).cross(&(c - a)).y > 0.0
        })
        .collect();
    assert!(
        signs.iter().all(|&s| s == signs[0]),
        "strip winding alternates correctly: {signs:?}"
    );
}

#[test]
fn nested_nodes_compose_translation_rotation_and_scale() {
    let mut g = Glb::default();
    let p = g.positions(&[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    let (s45, c45) = (
        std::f32::consts::FRAC_PI_4.sin(),
        std::f32::consts::FRAC_PI_4.cos(),
    );
    let doc = json!({
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [
            // parent: move (1, 2, 3), turn 90° about +y, scale 2
            {"name": "parent", "children": [1],
             "translation": [1.0, 2.0, 3.0], "rotation": [0.0, s45, 0.0, c45], "scale": [2.0, 2.0, 2.0]},
            // child: move (1, 0, 0) in the parent's frame, scale x by 0.5, and a grandchild
            {"name": "child", "children": [2], "translation": [1.0, 0.0, 0.0], "scale": [0.5, 1.0, 1.0], "mesh": 0},
            // grandchild: a column-major matrix translating by (0, 1, 0)
            {"name": "grandchild", "mesh": 0,
             "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,1,0,1]}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": p}}]}],
    });
    let s = load_bytes("trs.glb", &g.finish(doc)).unwrap();
    assert_eq!(s.nodes.len(), 3);
    assert_eq!(s.nodes[1].parent, Some(0));
    assert_eq!(s.nodes[2].parent, Some(1));
    // by hand: a 90° turn about +y maps (x, y, z) to (z, y, -x).
    // child vertex (1,0,0): child scale → (0.5,0,0), child move → (1.5,0,0), parent scale →
    // (3,0,0), turn → (0,0,-3), parent move → (1,2,0).
    // (0,1,0) → (0,1,0) → (1,1,0) → (2,2,0) → (0,2,-2) → (1,4,1).
    // (0,0,1) → (0,0,1) → (1,0,1) → (2,0,2) → (2,0,-2) → (3,2,1).
    let child: Vec<Point3<f32>> = s
        .primitives
        .iter()
        .find(|p| s.nodes[p.node].name == "child")
        .unwrap()
        .positions
        .clone();
    let want = [
        Point3::new(1.0, 2.0, 0.0),
        Point3::new(1.0, 4.0, 1.0),
        Point3::new(3.0, 2.0, 1.0),
    ];
    for (g, w) in child.iter().zip(&want) {
        assert!(close(g, w, 1e-5), "child vertex {g:?}, expected {w:?}");
    }
    // grandchild: (0,1,0) more in the child's frame → +2 in world y (parent scale 2)
    let gc = &s
        .primitives
        .iter()
        .find(|p| s.nodes[p.node].name == "grandchild")
        .unwrap()
        .positions;
    for (g, w) in gc.iter().zip(&want) {
        let w = Point3::new(w.x, w.y + 2.0, w.z);
        assert!(
            close(g, &w, 1e-5),
            "grandchild vertex {g:?}, expected {w:?}"
        );
    }
    // world_from_node is kept for the nodes too
    let o = s.nodes[0]
        .world_from_node
        .transform_point(&Point3::origin());
    assert!(close(&o, &Point3::new(1.0, 2.0, 3.0), 1e-6));
}

#[test]
fn a_mirroring_scale_keeps_triangles_facing_outwards() {
    // a triangle facing +y, mirrored in x: its winding must be flipped so it still faces +y
    let mut g = Glb::default();
    let p = g.positions(&TRI);
    let doc = json!({
        "nodes": [
            {"name": "plain", "mesh": 0},
            {"name": "mirrored", "mesh": 0, "scale": [-1.0, 1.0, 1.0]}
        ],
        "meshes": [{"primitives": [{"attributes": {"POSITION": p}}]}],
    });
    let s = load_bytes("mirror.glb", &g.finish(doc)).unwrap();
    for prim in &s.primitives {
        let t = &prim.indices;
        let (a, b, c) = (
            prim.positions[t[0] as usize],
            prim.positions[t[1] as usize],
            prim.positions[t[2] as usize],
        );
        let n = (b - a).cross(&(c - a));
        assert!(n.y > 0.0, "{}: face normal {n:?}", s.nodes[prim.node].name);
        assert!(prim.normals[0].y > 0.99);
    }
    assert!(s.primitives[1].positions[1].x < 0.0, "mirrored in x");
}

// ---------------------------------------------------------------------------------------------
// (j) .gltf with external and embedded buffers
// ---------------------------------------------------------------------------------------------

#[test]
fn a_gltf_with_an_external_bin_and_a_data_uri_buffer_loads() {
    use base64::Engine as _;
    let d = Dir::new();
    // positions in an external file with a space in its name (percent-encoded in the URI),
    // indices in a base64 data: URI
    let pos: Vec<u8> = [
        [0.0f32, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [2.0, 0.0, -2.0],
        [0.0, 0.0, -2.0],
    ]
    .iter()
    .flatten()
    .flat_map(|v| v.to_le_bytes())
    .collect();
    d.write("my mesh.bin", &pos);
    let idx: Vec<u8> = [0u16, 1, 2, 0, 2, 3]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let uri = format!(
        "data:application/octet-stream;base64,{}",
        base64::engine::general_purpose::STANDARD.encode(&idx)
    );
    let doc = json!({
        "asset": {"version": "2.0"},
        "nodes": [{"name": "floor", "mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [
            {"uri": "my%20mesh.bin", "byteLength": pos.len()},
            {"uri": uri, "byteLength": idx.len()}
        ],
        "bufferViews": [
            {"buffer": 0, "byteLength": pos.len()},
            {"buffer": 1, "byteLength": idx.len()}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": F32, "count": 4, "type": "VEC3"},
            {"bufferView": 1, "componentType": U16, "count": 6, "type": "SCALAR"}
        ],
    });
    let path = d.write("room.gltf", &serde_json::to_vec_pretty(&doc).unwrap());
    let s = load(&path).unwrap();
    assert_eq!(s.triangle_count(), 2);
    assert_eq!(s.primitives[0].indices, vec![0, 1, 2, 0, 2, 3]);
    assert_eq!(s.primitives[0].positions[2], Point3::new(2.0, 0.0, -2.0));
    // the .bin gone: the error names the file it looked for
    std::fs::remove_file(d.0.path().join("my mesh.bin")).unwrap();
    let e = load(&path).unwrap_err();
    let detail = invalid_detail(&e);
    assert!(detail.contains("my mesh.bin"), "{detail}");
    // a data: URI that is not base64
    let mut bad = doc.clone();
    bad["buffers"][1]["uri"] = json!("data:application/octet-stream,rawtext");
    let p2 = d.write("bad.gltf", &serde_json::to_vec(&bad).unwrap());
    d.write("my mesh.bin", &pos);
    let detail = format_detail(&load(&p2).unwrap_err());
    assert!(detail.contains("base64"), "{detail}");
}

// ---------------------------------------------------------------------------------------------
// (k) Z-up and unit scale
// ---------------------------------------------------------------------------------------------

#[test]
fn z_up_files_are_turned_so_that_z_points_up() {
    let mut g = Glb::default();
    // a 1 m tall pole along +z in a Z-up file, standing at (2, 3) on the floor plane
    let p = g.positions(&[[2.0, 3.0, 0.0], [2.1, 3.0, 0.0], [2.0, 3.0, 1.0]]);
    let doc = single_mesh_doc(json!({"attributes": {"POSITION": p}}));
    let bytes = g.finish(doc);
    let d = Dir::new();
    let path = d.write("zup.glb", &bytes);
    let s = load_scene(
        &path,
        &LoadOptions {
            up_axis: UpAxis::Z,
            ..Default::default()
        },
    )
    .unwrap();
    let v = &s.primitives[0].positions;
    // (x, y, z) ↦ (x, z, -y): right-handed, z becomes up
    assert!(
        close(&v[0], &Point3::new(2.0, 0.0, -3.0), 1e-6),
        "{:?}",
        v[0]
    );
    assert!(
        close(&v[2], &Point3::new(2.0, 1.0, -3.0), 1e-6),
        "{:?}",
        v[2]
    );
    let b = s.bounds();
    assert!((b.extents().y - 1.0).abs() < 1e-6, "1 m tall in y");
    // the same file read as Y-up is 1 m deep instead
    let y = load(&path).unwrap();
    assert!(y.bounds().extents().y.abs() < 1e-6);
    // centimetre files: scale 0.01 together with Z-up
    let s = load_scene(
        &path,
        &LoadOptions {
            up_axis: UpAxis::Z,
            scale: 0.01,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(close(
        &s.primitives[0].positions[2],
        &Point3::new(0.02, 0.01, -0.03),
        1e-7
    ));
}

// ---------------------------------------------------------------------------------------------
// (l) the objects sidecar, and objects from node names
// ---------------------------------------------------------------------------------------------

/// A room-like scene: floor (node "floor"), a crate near the origin (node "Mesh.003": no
/// category in the name) and a couch (node "Couch.001" with a child cushion).
fn furnished_glb() -> Vec<u8> {
    let mut g = Glb::default();
    let floor = g.positions(&[
        [-3.0, 0.0, -3.0],
        [-3.0, 0.0, 3.0],
        [3.0, 0.0, 3.0],
        [3.0, 0.0, -3.0],
    ]);
    let fi = g.indices_u16(&[0, 1, 2, 0, 2, 3]);
    let boxy = g.positions(&[
        [-0.25, 0.0, -0.25],
        [0.25, 0.0, -0.25],
        [0.25, 0.5, 0.25],
        [-0.25, 0.5, 0.25],
    ]);
    let bi = g.indices_u16(&[0, 1, 2, 0, 2, 3]);
    let doc = json!({
        "scene": 0,
        "scenes": [{"nodes": [0, 1, 2]}],
        "nodes": [
            {"name": "floor", "mesh": 0},
            {"name": "Mesh.003", "mesh": 1, "translation": [1.0, 0.0, 1.0]},
            {"name": "Couch.001", "mesh": 1, "translation": [-2.0, 0.0, -2.0], "children": [3]},
            {"name": "cushion_left", "mesh": 1, "translation": [0.0, 0.5, 0.0]}
        ],
        "meshes": [
            {"primitives": [{"attributes": {"POSITION": floor}, "indices": fi}]},
            {"primitives": [{"attributes": {"POSITION": boxy}, "indices": bi}]}
        ],
    });
    g.finish(doc)
}

#[test]
fn objects_come_from_node_names_without_a_sidecar() {
    let s = load_bytes("room.glb", &furnished_glb()).unwrap();
    assert_eq!(s.categories(), vec!["sofa".to_string()]);
    let sofa = &s.objects[0];
    assert_eq!(sofa.name, "Couch.001");
    assert_eq!(sofa.id, 1);
    // the child cushion belongs to the couch: the box spans both
    assert!((sofa.bounds.max.y - 1.0).abs() < 1e-6, "{:?}", sofa.bounds);
    let owned = s.primitive_object.iter().filter(|&&id| id == 1).count();
    assert_eq!(
        owned, 2,
        "couch and cushion primitives carry the couch's id"
    );
    // synonyms find it
    assert_eq!(s.find_target("couch").unwrap()[0].name, "Couch.001");
    assert_eq!(s.find_target("Sofas").unwrap().len(), 1);
}

#[test]
fn a_sidecar_declares_box_and_node_objects_and_rooms() {
    let d = Dir::new();
    let path = d.write("flat.glb", &furnished_glb());
    let sidecar = json!({
        "objects": [
            {"category": "Television", "box": {"min": [0.7, -0.01, 0.7], "max": [1.3, 0.6, 1.3]}, "room": "living room"},
            {"category": "couch", "node": "Couch.001"}
        ],
        "rooms": [
            {"name": "living room", "box": {"min": [-3.0, 0.0, -3.0], "max": [3.0, 2.5, 0.0]}},
            {"name": "kitchen", "box": {"min": [-3.0, 0.0, 0.0], "max": [3.0, 2.5, 3.0]}}
        ]
    });
    d.write(
        "flat.objects.json",
        &serde_json::to_vec_pretty(&sidecar).unwrap(),
    );
    let s = load(&path).unwrap();
    assert_eq!(s.objects.len(), 2);
    let tv = &s.objects[0];
    assert_eq!(tv.category, "tv", "canonical category of 'Television'");
    assert_eq!(tv.room.as_deref(), Some("living room"));
    assert_eq!(tv.node, None);
    assert_eq!(tv.id, 1);
    // the crate's primitive lies wholly inside the box: it is the tv's
    let crate_prim = s
        .primitives
        .iter()
        .position(|p| s.nodes[p.node].name == "Mesh.003")
        .unwrap();
    assert_eq!(s.primitive_object[crate_prim], 1);
    let sofa = &s.objects[1];
    assert_eq!((sofa.category.as_str(), sofa.id), ("sofa", 2));
    assert_eq!(
        s.primitive_object.iter().filter(|&&i| i == 2).count(),
        2,
        "the node's subtree"
    );
    // the floor belongs to nothing
    let floor = s
        .primitives
        .iter()
        .position(|p| s.nodes[p.node].name == "floor")
        .unwrap();
    assert_eq!(s.primitive_object[floor], 0);
    assert_eq!(s.rooms.len(), 2);
    assert_eq!(
        s.room_at(&Point3::new(0.0, 0.0, 1.5)).unwrap().name,
        "kitchen"
    );
    assert_eq!(
        s.room_at(&Point3::new(0.0, 0.0, -1.5)).unwrap().name,
        "living room"
    );
    assert!(s.room_at(&Point3::new(9.0, 0.0, 0.0)).is_none());
    // ignore_sidecar falls back to node names
    let n = load_scene(
        &path,
        &LoadOptions {
            ignore_sidecar: true,
            ..Default::default()
        },
    )
    .unwrap();
    assert_eq!(n.categories(), vec!["sofa".to_string()]);
    assert!(n.rooms.is_empty());
}

#[test]
fn a_bad_sidecar_is_a_sidecar_error_that_says_what_is_wrong() {
    let d = Dir::new();
    let path = d.write("flat.glb", &furnished_glb());
    let cases = [
        (
            json!({"objects": [{"category": "sofa", "node": "Sofa_That_Is_Not_There"}]}),
            "Sofa_That_Is_Not_There",
        ),
        (
            json!({"objects": [{"category": "sofa"}]}),
            "\"node\" or a \"box\"",
        ),
        (
            json!({"objects": [{"category": "tv", "box": {"min": [1, 1, 1], "max": [0, 0, 0]}}]}),
            "min is above max",
        ),
        (
            json!({"objects": [], "rooms": [], "colour": "red"}),
            "colour",
        ),
        (json!({"objects": [{"category": "tv", "nod": "x"}]}), "nod"),
    ];
    for (sc, needle) in cases {
        std::fs::write(
            d.0.path().join("flat.objects.json"),
            serde_json::to_vec(&sc).unwrap(),
        )
        .unwrap();
        let e = load(&path).unwrap_err();
        // a schema error keeps serde's error as its cause; a meaning error says it itself
        let (SceneError::Sidecar { path, .. } | SceneError::SidecarJson { path, .. }) = &e else {
            panic!("expected a sidecar error, got {e:?}");
        };
        assert!(path.ends_with("flat.objects.json"));
        let e = panonav_sim::format_chain(&e);
        assert!(e.contains(needle), "'{e}' lacks '{needle}'");
    }
    std::fs::write(d.0.path().join("flat.objects.json"), b"{ not json").unwrap();
    let e = load(&path).unwrap_err();
    assert!(
        matches!(&e, SceneError::SidecarJson { .. }),
        "expected SidecarJson, got {e:?}"
    );
    assert!(
        std::error::Error::source(&e).is_some(),
        "the JSON error is kept as the cause"
    );
}

// ---------------------------------------------------------------------------------------------
// (m) unknown targets
// ---------------------------------------------------------------------------------------------

#[test]
fn an_unknown_target_lists_the_scene_categories() {
    let d = Dir::new();
    let path = d.write("flat.glb", &furnished_glb());
    d.write(
        "flat.objects.json",
        br#"{"objects": [{"category": "tv", "box": {"min": [0.7, 0, 0.7], "max": [1.3, 0.6, 1.3]}},
                         {"category": "couch", "node": "Couch.001"},
                         {"category": "potted plant", "box": {"min": [2, 0, 2], "max": [2.5, 1, 2.5]}}]}"#,
    );
    let s = load(&path).unwrap();
    let e = s.find_target("grand piano").unwrap_err();
    match &e {
        SceneError::UnknownTarget { target, available } => {
            assert_eq!(target, "grand piano");
            assert_eq!(available, "plant, sofa, tv");
        }
        other => panic!("expected UnknownTarget, got {other:?}"),
    }
    assert!(e.to_string().contains("plant, sofa, tv"), "{e}");
    // open vocabulary: a word in an object's name is a target even if it is no category
    let s = load_bytes("room.glb", &furnished_glb()).unwrap();
    assert!(s.find_target("couch").is_ok());
    // a scene without recognised objects says how to add some
    let plain = load_bytes("tri.glb", &triangle_glb()).unwrap();
    let msg = plain.find_target("sofa").unwrap_err().to_string();
    assert!(msg.contains("objects.json"), "{msg}");
}
