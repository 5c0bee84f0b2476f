//! Writes a [`Scene`] as a self-contained GLB (world-space geometry, materials, PNG textures).
//!
//! Each object becomes one node named after the object, holding all its primitives; the rest of
//! the geometry is grouped by its original node name. Used by the house generator.

use super::{AlphaMode, Scene};
use crate::SceneError;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;

struct Bin {
    data: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Bin {
    fn push_view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.data.len().is_multiple_of(4) {
            self.data.push(0);
        }
        let offset = self.data.len();
        self.data.extend_from_slice(bytes);
        let mut v = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        self.views.push(v);
        self.views.len() - 1
    }
    fn push_f32(&mut self, values: &[f32], ncomp: usize, kind: &str, minmax: bool) -> usize {
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.push_view(&bytes, Some(34962));
        let mut a = json!({"bufferView": view, "componentType": 5126, "count": values.len() / ncomp, "type": kind});
        if minmax {
            let mut mn = vec![f32::INFINITY; ncomp];
            let mut mx = vec![f32::NEG_INFINITY; ncomp];
            for row in values.chunks_exact(ncomp) {
                for c in 0..ncomp {
                    mn[c] = mn[c].min(row[c]);
                    mx[c] = mx[c].max(row[c]);
                }
            }
            a["min"] = json!(mn);
            a["max"] = json!(mx);
        }
        self.accessors.push(a);
        self.accessors.len() - 1
    }
    fn push_indices(&mut self, idx: &[u32]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|v| v.to_le_bytes()).collect();
        let view = self.push_view(&bytes, Some(34963));
        self.accessors
            .push(json!({"bufferView": view, "componentType": 5125, "count": idx.len(), "type": "SCALAR"}));
        self.accessors.len() - 1
    }
}

/// Writes `scene` to `path` as GLB.
pub fn write_glb(scene: &Scene, path: &Path) -> Result<(), SceneError> {
    let werr = |detail: String| SceneError::Write {
        path: path.to_path_buf(),
        detail,
    };
    let mut bin = Bin {
        data: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    // textures → PNG images
    let mut images = Vec::new();
    let mut textures = Vec::new();
    for t in &scene.textures {
        let mut png = Vec::new();
        image::DynamicImage::ImageRgba8((*t.image).clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| werr(format!("PNG encode: {e}")))?;
        let view = bin.push_view(&png, None);
        images.push(json!({"bufferView": view, "mimeType": "image/png"}));
        // one sampler per texture, written below in the same order
        textures.push(json!({"source": images.len() - 1, "sampler": textures.len()}));
    }
    let samplers: Vec<Value> = scene
        .textures
        .iter()
        .map(|t| {
            let wrap = |w: super::WrapMode| match w {
                super::WrapMode::Repeat => 10497,
                super::WrapMode::MirroredRepeat => 33648,
                super::WrapMode::ClampToEdge => 33071,
            };
            json!({"magFilter": 9729, "minFilter": 9987, "wrapS": wrap(t.wrap_u), "wrapT": wrap(t.wrap_v)})
        })
        .collect();
    let mut uses_unlit = false;
    let materials: Vec<Value> = scene
        .materials
        .iter()
        .map(|m| {
            let mut pbr = json!({"baseColorFactor": m.base_color, "metallicFactor": 0.0, "roughnessFactor": 1.0});
            if let Some(t) = m.base_color_texture {
                pbr["baseColorTexture"] = json!({"index": t});
            }
            let mut v = json!({"name": m.name, "pbrMetallicRoughness": pbr, "doubleSided": m.double_sided});
            match m.alpha_mode {
                AlphaMode::Opaque => {}
                AlphaMode::Mask(c) => {
                    v["alphaMode"] = json!("MASK");
                    v["alphaCutoff"] = json!(c);
                }
                AlphaMode::Blend => v["alphaMode"] = json!("BLEND"),
            }
            if m.unlit {
                uses_unlit = true;
                v["extensions"] = json!({"KHR_materials_unlit": {}});
            }
            v
        })
        .collect();
    // group primitives: by object name, else by node name
    let mut groups: BTreeMap<(u32, String), Vec<usize>> = BTreeMap::new();
    for (pi, prim) in scene.primitives.iter().enumerate() {
        let oid = scene.primitive_object.get(pi).copied().unwrap_or(0);
        let key = if oid > 0 {
            (oid, scene.objects[oid as usize - 1].name.clone())
        } else {
            (
                0,
                scene
                    .nodes
                    .get(prim.node)
                    .map(|n| n.name.clone())
                    .unwrap_or_default(),
            )
        };
        groups.entry(key).or_default().push(pi);
    }
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    for ((_, name), prims) in groups {
        let mut gl_prims = Vec::new();
        for pi in prims {
            let p = &scene.primitives[pi];
            if p.indices.is_empty() {
                continue;
            }
            let pos: Vec<f32> = p.positions.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
            let nrm: Vec<f32> = p.normals.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
            let mut attrs = json!({"POSITION": bin.push_f32(&pos, 3, "VEC3", true)});
            if p.normals.len() == p.positions.len() {
                attrs["NORMAL"] = json!(bin.push_f32(&nrm, 3, "VEC3", false));
            }
            if let Some(uv) = &p.uvs {
                let v: Vec<f32> = uv.iter().flatten().copied().collect();
                attrs["TEXCOORD_0"] = json!(bin.push_f32(&v, 2, "VEC2", false));
            }
            if let Some(c) = &p.colors {
                let v: Vec<f32> = c.iter().flatten().copied().collect();
                attrs["COLOR_0"] = json!(bin.push_f32(&v, 4, "VEC4", false));
            }
            let mut gp =
                json!({"attributes": attrs, "indices": bin.push_indices(&p.indices), "mode": 4});
            if let Some(m) = p.material {
                gp["material"] = json!(m);
            }
            gl_prims.push(gp);
        }
        if gl_prims.is_empty() {
            continue;
        }
        meshes.push(json!({"name": name, "primitives": gl_prims}));
        nodes.push(json!({"name": name, "mesh": meshes.len() - 1}));
    }
    while !bin.data.len().is_multiple_of(4) {
        bin.data.push(0);
    }
    let mut doc = json!({
        "asset": {"version": "2.0", "generator": "panonav"},
        "scene": 0,
        "scenes": [{"nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "accessors": bin.accessors,
        "bufferViews": bin.views,
        "buffers": [{"byteLength": bin.data.len()}],
    });
    if !images.is_empty() {
        doc["images"] = json!(images);
        doc["textures"] = json!(textures);
        doc["samplers"] = json!(samplers);
    }
    if uses_unlit {
        doc["extensionsUsed"] = json!(["KHR_materials_unlit"]);
    }
    let mut json_bytes = serde_json::to_vec(&doc).map_err(|e| werr(e.to_string()))?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + bin.data.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(bin.data.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(&bin.data);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| werr(e.to_string()))?;
    }
    std::fs::write(path, out).map_err(|e| werr(e.to_string()))
}
