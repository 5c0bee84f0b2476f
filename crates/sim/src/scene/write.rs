//! Writes a [`Scene`] as a self-contained GLB (world-space geometry, materials, textures as PNG,
//! `.basis` or KTX2; Y-up or Z-up).
//!
//! Each object becomes one node named after the object, holding all its primitives; the rest of
//! the geometry is grouped by its original node name. Used by the house generator and the HM3D
//! export.

use super::basisu::{encode_basis, encode_ktx2, BasisCodec};
use super::{AlphaMode, Scene, UpAxis};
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

/// How [`write_glb_with`] stores textures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TextureEncoding {
    /// PNG images.
    #[default]
    Png,
    /// `.basis` images (`image/x-basis`) under `GOOGLE_texture_basis`, Y-flipped as Magnum's
    /// converter writes them: HM3D v0.2's `.basis.glb`.
    Basis(BasisCodec),
    /// KTX2 images (`image/ktx2`) under `KHR_texture_basisu`.
    Ktx2(BasisCodec),
}

/// Options of [`write_glb_with`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WriteOptions {
    pub textures: TextureEncoding,
    /// The file's frame: `Z` writes world (x, y, z) as file (x, -z, y), which a Z-up reader
    /// (Habitat with HM3D's config, `--z-up`) turns back.
    pub up_axis: UpAxis,
}

/// Writes `scene` to `path` as GLB (PNG textures, glTF's Y-up frame).
pub fn write_glb(scene: &Scene, path: &Path) -> Result<(), SceneError> {
    write_glb_with(scene, path, &WriteOptions::default())
}

/// Writes `scene` to `path` as GLB with the given texture encoding and frame.
pub fn write_glb_with(
    scene: &Scene,
    path: &Path,
    options: &WriteOptions,
) -> Result<(), SceneError> {
    let werr = |source: crate::error::BoxError| SceneError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut bin = Bin {
        data: Vec::new(),
        views: Vec::new(),
        accessors: Vec::new(),
    };
    let (images, textures) = textures_json(scene, options, &mut bin, path)?;
    let samplers = samplers_json(scene);
    let (materials, uses_unlit) = materials_json(scene);
    let (meshes, nodes) = meshes_json(scene, options, &mut bin);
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
    let mut used = Vec::new();
    if uses_unlit {
        used.push("KHR_materials_unlit");
    }
    if !images.is_empty() {
        match options.textures {
            TextureEncoding::Png => {}
            TextureEncoding::Basis(_) => used.push("GOOGLE_texture_basis"),
            TextureEncoding::Ktx2(_) => {
                used.push("KHR_texture_basisu");
                doc["extensionsRequired"] = json!(["KHR_texture_basisu"]);
            }
        }
    }
    if !used.is_empty() {
        doc["extensionsUsed"] = json!(used);
    }
    let out = glb_bytes(&doc, &bin.data).map_err(|e| werr(e.into()))?;
    let io = |source| SceneError::WriteFile {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, out).map_err(io)
}

/// The images (one per distinct image: furniture placed twice shares its textures) and the
/// textures of `scene`, the images' bytes encoded into `bin`.
fn textures_json(
    scene: &Scene,
    options: &WriteOptions,
    bin: &mut Bin,
    path: &Path,
) -> Result<(Vec<Value>, Vec<Value>), SceneError> {
    let encode_err = |format: &'static str| {
        move |source: crate::error::BoxError| SceneError::EncodeTexture {
            path: path.to_path_buf(),
            format,
            source,
        }
    };
    let mut images = Vec::new();
    let mut textures = Vec::new();
    let mut written: Vec<(&super::Texture, usize)> = Vec::new();
    for t in &scene.textures {
        if let Some(&(_, source)) = written.iter().find(|(w, _)| w.same_image(t)) {
            textures.push(texture_json(options.textures, source, textures.len()));
            continue;
        }
        let (bytes, mime) = match options.textures {
            TextureEncoding::Png => {
                // fast deflate and the Sub filter: a larger file than the default's adaptive
                // filters, but one that decodes several times faster (scene loads are
                // dominated by PNG decoding)
                let mut png = Vec::new();
                let encoder = image::codecs::png::PngEncoder::new_with_quality(
                    &mut png,
                    image::codecs::png::CompressionType::Fast,
                    image::codecs::png::FilterType::Sub,
                );
                image::ImageEncoder::write_image(
                    encoder,
                    t.image.as_raw(),
                    t.image.width(),
                    t.image.height(),
                    image::ExtendedColorType::Rgba8,
                )
                .map_err(|e| encode_err("PNG")(e.into()))?;
                (png, "image/png")
            }
            TextureEncoding::Basis(codec) => (
                encode_basis(&t.image, codec, true)
                    .map_err(|e| encode_err("Basis Universal")(e.into()))?,
                "image/x-basis",
            ),
            TextureEncoding::Ktx2(codec) => (
                encode_ktx2(&t.image, codec).map_err(|e| encode_err("KTX2")(e.into()))?,
                "image/ktx2",
            ),
        };
        let view = bin.push_view(&bytes, None);
        images.push(json!({"bufferView": view, "mimeType": mime}));
        let source = images.len() - 1;
        written.push((t, source));
        textures.push(texture_json(options.textures, source, textures.len()));
    }
    Ok((images, textures))
}

/// One sampler per texture, in the same order: its wrap modes, trilinear filtering.
fn samplers_json(scene: &Scene) -> Vec<Value> {
    scene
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
        .collect()
}

/// The materials, and whether any of them uses `KHR_materials_unlit`.
fn materials_json(scene: &Scene) -> (Vec<Value>, bool) {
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
    (materials, uses_unlit)
}

/// The meshes and nodes: primitives grouped by object name, else by node name, their
/// attributes in the file's frame written into `bin`.
fn meshes_json(scene: &Scene, options: &WriteOptions, bin: &mut Bin) -> (Vec<Value>, Vec<Value>) {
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
            let file = |x: f32, y: f32, z: f32| match options.up_axis {
                UpAxis::Y => [x, y, z],
                UpAxis::Z => [x, -z, y],
            };
            let pos: Vec<f32> = p
                .positions
                .iter()
                .flat_map(|v| file(v.x, v.y, v.z))
                .collect();
            let nrm: Vec<f32> = p.normals.iter().flat_map(|v| file(v.x, v.y, v.z)).collect();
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
    (meshes, nodes)
}

/// The GLB container: header, the JSON chunk (space-padded), the BIN chunk.
fn glb_bytes(doc: &Value, data: &[u8]) -> Result<Vec<u8>, serde_json::Error> {
    let mut json_bytes = serde_json::to_vec(doc)?;
    while json_bytes.len() % 4 != 0 {
        json_bytes.push(b' ');
    }
    let total = 12 + 8 + json_bytes.len() + 8 + data.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json_bytes.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x4E4F_534Au32.to_le_bytes());
    out.extend_from_slice(&json_bytes);
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(&0x004E_4942u32.to_le_bytes());
    out.extend_from_slice(data);
    Ok(out)
}

/// A glTF texture showing image `source` with sampler `sampler` (one sampler per texture, in
/// the same order), under the extension the encoding needs.
fn texture_json(encoding: TextureEncoding, source: usize, sampler: usize) -> Value {
    match encoding {
        TextureEncoding::Png => json!({"source": source, "sampler": sampler}),
        TextureEncoding::Basis(_) => {
            json!({"extensions": {"GOOGLE_texture_basis": {"source": source}}, "sampler": sampler})
        }
        TextureEncoding::Ktx2(_) => {
            json!({"extensions": {"KHR_texture_basisu": {"source": source}}, "sampler": sampler})
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{load_scene, LoadOptions, Material, Primitive, Texture, WrapMode};
    use nalgebra::{Point3, Vector3};
    use std::sync::Arc;

    fn image(seed: u8) -> Arc<image::RgbaImage> {
        Arc::new(image::RgbaImage::from_fn(37, 21, |x, y| {
            image::Rgba([(x as u8 * 7) ^ seed, y as u8 * 11, seed, 255 - x as u8])
        }))
    }

    fn texture(image: Arc<image::RgbaImage>) -> Texture {
        Texture {
            image,
            mips: Vec::new(),
            wrap_u: WrapMode::Repeat,
            wrap_v: WrapMode::ClampToEdge,
        }
    }

    /// A square per texture, each with its own material.
    fn scene(textures: Vec<Texture>) -> Scene {
        let mut scene = Scene::default();
        for (k, t) in textures.into_iter().enumerate() {
            scene.textures.push(t);
            scene.materials.push(Material {
                base_color_texture: Some(k),
                ..Material::default()
            });
            let x = k as f32 * 2.0;
            scene.primitives.push(Primitive {
                positions: vec![
                    Point3::new(x, 0.0, 0.0),
                    Point3::new(x + 1.0, 0.0, 0.0),
                    Point3::new(x + 1.0, 0.0, 1.0),
                    Point3::new(x, 0.0, 1.0),
                ],
                normals: vec![Vector3::y(); 4],
                uvs: Some(vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]),
                indices: vec![0, 2, 1, 0, 3, 2],
                material: Some(k),
                ..Default::default()
            });
        }
        scene
    }

    #[test]
    fn each_distinct_image_is_written_once_and_reads_back_with_its_pixels() {
        let (a, b) = (image(1), image(2));
        let a_copy = Arc::new((*a).clone()); // equal pixels, another allocation
        let scene = scene(vec![
            texture(a.clone()),
            texture(b.clone()),
            texture(a.clone()),
            texture(a_copy),
        ]);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("shared.glb");
        write_glb(&scene, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let json_len = u32::from_le_bytes(bytes[12..16].try_into().unwrap()) as usize;
        let doc: Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
        assert_eq!(
            doc["images"].as_array().unwrap().len(),
            2,
            "{}",
            doc["images"]
        );
        assert_eq!(doc["textures"].as_array().unwrap().len(), 4);
        let back = load_scene(
            &path,
            &LoadOptions {
                ignore_sidecar: true,
                ..Default::default()
            },
        )
        .unwrap();
        let shown: Vec<&image::RgbaImage> = back
            .materials
            .iter()
            .map(|m| back.textures[m.base_color_texture.unwrap()].image.as_ref())
            .collect();
        for (got, want) in shown.iter().zip([&a, &b, &a, &a]) {
            assert_eq!(got.as_raw(), want.as_raw(), "PNG is lossless");
        }
        assert_eq!(back.textures[2].wrap_v, WrapMode::ClampToEdge);
        // the textures that show one image share it after loading: decoded once
        assert!(Arc::ptr_eq(
            &back.textures[0].image,
            &back.textures[3].image
        ));
    }
}
