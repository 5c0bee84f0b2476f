//! The scene from a parsed document: textures, materials, the node tree; meshes in [`mesh`].
//!
//! [`mesh`]: super::mesh

use super::mesh::{load_mesh, MaterialInfo};
use super::views::{Doc, ViewBytes};
use super::{arr, fmt_err, index_field, invalid, uri, LoadOptions, UpAxis};
use crate::scene::{AlphaMode, Material, Scene, SceneNode, Texture, WrapMode};
use crate::SceneError;
use nalgebra::{Matrix3, Matrix4, Quaternion, UnitQuaternion, Vector3};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub(super) fn build_scene(
    doc: &Doc,
    base_dir: &Path,
    options: &LoadOptions,
) -> Result<Scene, SceneError> {
    let path = doc.path;
    let mut scene = Scene {
        source: PathBuf::from(path),
        ..Default::default()
    };
    let texture_slot = load_textures(doc, base_dir, options, &mut scene)?;
    let infos = load_materials(doc, &texture_slot, &mut scene)?;
    walk_nodes(doc, options, &infos, &mut scene)?;
    if scene.primitives.iter().all(|p| p.indices.is_empty()) {
        return Err(SceneError::Empty {
            path: path.to_path_buf(),
        });
    }
    Ok(scene)
}

/// An image's decoded levels, shared by the textures that show it.
type Levels = (Arc<image::RgbaImage>, Vec<Arc<image::RgbaImage>>);

/// Decodes every texture's image (once per image, the images on all cores) under the load's
/// size limits; returns the slot in `scene.textures` of each glTF texture. Errors are those of
/// the first texture in file order that has one, as a texture-by-texture load would report.
fn load_textures(
    doc: &Doc,
    base_dir: &Path,
    options: &LoadOptions,
    scene: &mut Scene,
) -> Result<Vec<Option<usize>>, SceneError> {
    let path = doc.path;
    let n_images = arr(doc.json, "images").len();
    // 1. each texture's image, up to the first texture that names none that exists
    let mut sources: Vec<Result<Option<usize>, SceneError>> = Vec::new();
    for (ti, tex) in arr(doc.json, "textures").iter().enumerate() {
        let src = texture_source(path, tex, ti).and_then(|src| match src {
            Some(src) if src >= n_images => Err(invalid(
                path,
                format!("textures[{ti}] uses images[{src}], which does not exist"),
            )),
            src => Ok(src),
        });
        let failed = src.is_err();
        sources.push(src);
        if failed {
            break;
        }
    }
    // 2. their bytes (read here: views may be shared, not thread-safe buffers), then decoded
    // in parallel
    let mut wanted: Vec<usize> = sources
        .iter()
        .filter_map(|s| s.as_ref().ok().copied().flatten())
        .collect();
    wanted.sort_unstable();
    wanted.dedup();
    let bytes: Vec<Result<ImageBytes, SceneError>> = wanted
        .iter()
        .map(|&src| image_bytes(doc, base_dir, src, options))
        .collect();
    let slices: Vec<Option<&[u8]>> = bytes
        .iter()
        .map(|b| b.as_ref().ok().map(|b| &b[..]))
        .collect();
    let decoded = parallel_map(&slices, |k, b| {
        b.map(|b| {
            decode_bytes(path, wanted[k], b, options).and_then(|l| levels_of(path, wanted[k], l))
        })
    });
    // an image is its decoded levels, or why its bytes could not be read or decoded
    let mut levels: Vec<Option<Result<Levels, SceneError>>> = Vec::new();
    levels.resize_with(n_images, || None);
    for ((&src, b), d) in wanted.iter().zip(bytes).zip(decoded) {
        levels[src] = Some(d.unwrap_or_else(|| Err(b.err().expect("no bytes, so an error"))));
    }
    // 3. the textures, in file order
    let mut texture_slot = Vec::new();
    let textures = arr(doc.json, "textures");
    for (ti, src) in sources.into_iter().enumerate() {
        let Some(src) = src? else {
            texture_slot.push(None);
            continue;
        };
        let (image, mips) = match &levels[src] {
            Some(Ok(l)) => l.clone(),
            Some(Err(_)) => {
                return Err(levels[src].take().and_then(Result::err).expect("an error"));
            }
            None => unreachable!("images[{src}] was decoded"),
        };
        let tex = &textures[ti];
        let sampler = index_field(path, tex, "sampler", &format!("textures[{ti}]"))?
            .and_then(|s| arr(doc.json, "samplers").get(s));
        scene.textures.push(Texture {
            image,
            mips,
            wrap_u: wrap(sampler.and_then(|s| s.get("wrapS")).and_then(Value::as_u64)),
            wrap_v: wrap(sampler.and_then(|s| s.get("wrapT")).and_then(Value::as_u64)),
        });
        texture_slot.push(Some(scene.textures.len() - 1));
    }
    Ok(texture_slot)
}

/// The first decoded level and the smaller ones after it.
fn levels_of(path: &Path, src: usize, levels: Vec<image::RgbaImage>) -> Result<Levels, SceneError> {
    let mut l = levels.into_iter().map(Arc::new);
    let first = l
        .next()
        .ok_or_else(|| fmt_err(path, format!("images[{src}] decoded to no image")))?;
    Ok((first, l.collect()))
}

/// `f(k, item)` for every item, on up to 8 threads (the machine's cores), results in order.
fn parallel_map<T: Sync, R: Send>(items: &[T], f: impl Fn(usize, &T) -> R + Sync) -> Vec<R> {
    let threads = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
        .clamp(1, 8)
        .min(items.len());
    if threads <= 1 {
        return items.iter().enumerate().map(|(k, t)| f(k, t)).collect();
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<(usize, R)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= items.len() {
                            return done;
                        }
                        done.push((k, f(k, &items[k])));
                    }
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_else(|p| std::panic::resume_unwind(p)))
            .collect()
    });
    out.sort_by_key(|(k, _)| *k);
    out.into_iter().map(|(_, r)| r).collect()
}

/// The image a texture shows: `KHR_texture_basisu`'s or `GOOGLE_texture_basis`'s source when
/// the texture has one (a plain `source` beside it is the fallback for readers without Basis),
/// else its `source`.
fn texture_source(path: &Path, tex: &Value, ti: usize) -> Result<Option<usize>, SceneError> {
    for ext in ["KHR_texture_basisu", "GOOGLE_texture_basis"] {
        if let Some(e) = tex.pointer(&format!("/extensions/{ext}")) {
            if let Some(s) = index_field(
                path,
                e,
                "source",
                &format!("textures[{ti}].extensions.{ext}"),
            )? {
                return Ok(Some(s));
            }
        }
    }
    index_field(path, tex, "source", &format!("textures[{ti}]"))
}

/// Decodes an image to RGBA8: PNG or JPEG (the renderer builds the mip chain), or a Basis
/// Universal `.basis` or KTX2 file with its own mip levels; told apart by the bytes.
/// An image's encoded bytes: a view of the file or a decoded buffer, or a file beside it.
enum ImageBytes<'d> {
    View(ViewBytes<'d>),
    File(Vec<u8>),
}

impl std::ops::Deref for ImageBytes<'_> {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            ImageBytes::View(v) => v,
            ImageBytes::File(f) => f,
        }
    }
}

/// The encoded bytes of `images[src]`.
fn image_bytes<'d>(
    doc: &'d Doc<'d>,
    base_dir: &Path,
    src: usize,
    options: &LoadOptions,
) -> Result<ImageBytes<'d>, SceneError> {
    let path = doc.path;
    let what = format!("images[{src}]");
    let img = doc.get("images", src)?;
    if let Some(bv) = index_field(path, img, "bufferView", &what)? {
        Ok(ImageBytes::View(doc.buffer_view(bv)?.0))
    } else if let Some(u) = img.get("uri").and_then(Value::as_str) {
        Ok(ImageBytes::File(
            uri::load_uri(base_dir, u, options.limits.max_file_bytes)
                .map_err(|d| invalid(path, format!("{what}: {d}")))?,
        ))
    } else {
        Err(invalid(
            path,
            format!("{what} has neither bufferView nor uri"),
        ))
    }
}

/// `images[src]`'s levels (one for PNG and JPEG; the file's mip chain for Basis and KTX2).
fn decode_bytes(
    path: &Path,
    src: usize,
    bytes: &[u8],
    options: &LoadOptions,
) -> Result<Vec<image::RgbaImage>, SceneError> {
    let side = options.limits.max_texture_side;
    let texture_err = |read_as: &str, e: crate::BoxError| SceneError::Texture {
        path: path.to_path_buf(),
        image: format!("images[{src}] ({read_as})"),
        source: e,
    };
    if crate::scene::basisu::decode::is_basis(bytes) {
        return crate::scene::basisu::decode::decode_basis(bytes, side)
            .map_err(|e| texture_err("Basis Universal .basis", e.into()));
    }
    if crate::scene::basisu::decode::is_ktx2(bytes) {
        return crate::scene::basisu::decode::decode_ktx2(bytes, side)
            .map_err(|e| texture_err("KTX2", e.into()));
    }
    let as_image = format!("PNG, JPEG, Basis or KTX2 within {side}x{side} pixels");
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(side);
    limits.max_image_height = Some(side);
    limits.max_alloc = Some((side as u64 * side as u64 * 4).saturating_add(64 << 20));
    let mut reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| texture_err(&as_image, e.into()))?;
    reader.limits(limits);
    let decoded = reader
        .decode()
        .map_err(|e| texture_err(&as_image, e.into()))?;
    Ok(vec![decoded.to_rgba8()])
}

fn load_materials(
    doc: &Doc,
    texture_slot: &[Option<usize>],
    scene: &mut Scene,
) -> Result<Vec<MaterialInfo>, SceneError> {
    let path = doc.path;
    let mut infos = Vec::new();
    for (mi, m) in arr(doc.json, "materials").iter().enumerate() {
        let pbr = m.get("pbrMetallicRoughness");
        let base_color = pbr
            .and_then(|p| p.get("baseColorFactor"))
            .and_then(Value::as_array)
            .filter(|a| a.len() == 4)
            .map(|a| {
                let c = |i: usize| {
                    let v = a[i].as_f64().unwrap_or(1.0) as f32;
                    if v.is_finite() {
                        v
                    } else {
                        1.0
                    }
                };
                [c(0), c(1), c(2), c(3)]
            })
            .unwrap_or([1.0; 4]);
        let tex_info = pbr.and_then(|p| p.get("baseColorTexture"));
        let base_color_texture = match tex_info
            .map(|t| {
                index_field(
                    path,
                    t,
                    "index",
                    &format!("materials[{mi}].baseColorTexture"),
                )
            })
            .transpose()?
            .flatten()
        {
            Some(i) => match texture_slot.get(i) {
                Some(slot) => *slot,
                None => {
                    return Err(invalid(
                        path,
                        format!("materials[{mi}] uses textures[{i}], which does not exist"),
                    ))
                }
            },
            None => None,
        };
        let (uv_transform, tex_coord) = tex_info
            .map(texture_transform)
            .unwrap_or((Matrix3::identity(), 0));
        let cutoff = m.get("alphaCutoff").and_then(Value::as_f64).unwrap_or(0.5) as f32;
        let cutoff = if cutoff.is_finite() { cutoff } else { 0.5 };
        let alpha_mode = match m.get("alphaMode").and_then(Value::as_str) {
            Some("MASK") => AlphaMode::Mask(cutoff),
            Some("BLEND") => AlphaMode::Blend,
            _ => AlphaMode::Opaque,
        };
        scene.materials.push(Material {
            name: name_of(m),
            base_color,
            base_color_texture,
            alpha_mode,
            double_sided: m
                .get("doubleSided")
                .and_then(Value::as_bool)
                .unwrap_or(false),
            unlit: m.pointer("/extensions/KHR_materials_unlit").is_some(),
        });
        infos.push(MaterialInfo {
            uv_transform,
            tex_coord,
        });
    }
    Ok(infos)
}

/// Walks the node tree from the default scene's roots (or every parentless node), flattening
/// transforms and loading each node's mesh.
fn walk_nodes(
    doc: &Doc,
    options: &LoadOptions,
    infos: &[MaterialInfo],
    scene: &mut Scene,
) -> Result<(), SceneError> {
    let path = doc.path;
    let nodes = arr(doc.json, "nodes");
    let mut parent: Vec<Option<usize>> = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in arr(n, "children") {
            let c = c
                .as_u64()
                .and_then(|c| usize::try_from(c).ok())
                .filter(|&c| c < nodes.len() && c != i && parent[c].is_none())
                .ok_or_else(|| {
                    invalid(path, format!("nodes[{i}] has a bad or shared child {c}"))
                })?;
            parent[c] = Some(i);
        }
    }
    let scene_index = index_field(path, doc.json, "scene", "the document")?.unwrap_or(0);
    let roots: Vec<usize> = match arr(doc.json, "scenes").get(scene_index) {
        Some(s) => arr(s, "nodes")
            .iter()
            .map(|v| {
                v.as_u64()
                    .and_then(|u| usize::try_from(u).ok())
                    .ok_or_else(|| invalid(path, format!("scenes[{scene_index}] lists node {v}")))
            })
            .collect::<Result<_, _>>()?,
        None => (0..nodes.len()).filter(|&i| parent[i].is_none()).collect(),
    };
    let scale = if options.scale > 0.0 && options.scale.is_finite() {
        options.scale
    } else {
        1.0
    };
    let mut world_from_file = Matrix4::new_scaling(scale);
    if options.up_axis == UpAxis::Z {
        // +Z up → +Y up: (x, y, z) ↦ (x, z, -y)
        world_from_file = Matrix4::new(
            1.0, 0.0, 0.0, 0.0, //
            0.0, 0.0, 1.0, 0.0, //
            0.0, -1.0, 0.0, 0.0, //
            0.0, 0.0, 0.0, 1.0,
        ) * world_from_file;
    }
    let mut stack: Vec<(usize, Option<usize>, Matrix4<f32>)> = roots
        .iter()
        .rev()
        .map(|&r| (r, None, world_from_file))
        .collect();
    let mut visited = vec![false; nodes.len()];
    while let Some((ni, parent_slot, parent_m)) = stack.pop() {
        let node = nodes.get(ni).ok_or_else(|| {
            invalid(
                path,
                format!("scene refers to nodes[{ni}], which does not exist"),
            )
        })?;
        if visited[ni] {
            return Err(invalid(
                path,
                format!("nodes[{ni}] is reachable twice (a cycle in the node tree)"),
            ));
        }
        visited[ni] = true;
        let world = parent_m * local_transform(node);
        scene.nodes.push(SceneNode {
            name: name_of(node),
            parent: parent_slot,
            world_from_node: world,
        });
        let slot = scene.nodes.len() - 1;
        if let Some(mesh) = index_field(path, node, "mesh", &format!("nodes[{ni}]"))? {
            load_mesh(doc, mesh, slot, &world, infos, scene)?;
        }
        for c in arr(node, "children").iter().rev().filter_map(Value::as_u64) {
            stack.push((c as usize, Some(slot), world));
        }
    }
    Ok(())
}

/// An object's `name`, or "" (a name that is not a string counts as none).
fn name_of(v: &Value) -> String {
    v.get("name")
        .and_then(Value::as_str)
        .unwrap_or("")
        .to_string()
}

fn local_transform(node: &Value) -> Matrix4<f32> {
    if let Some(m) = node.get("matrix").and_then(Value::as_array) {
        if m.len() == 16 {
            let v: Vec<f32> = m.iter().map(|x| x.as_f64().unwrap_or(0.0) as f32).collect();
            return Matrix4::from_column_slice(&v);
        }
    }
    let f = |k: &str, d: &[f32]| -> Vec<f32> {
        node.get(k)
            .and_then(Value::as_array)
            .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(0.0) as f32).collect())
            .filter(|v: &Vec<f32>| v.len() == d.len())
            .unwrap_or_else(|| d.to_vec())
    };
    let t = f("translation", &[0.0, 0.0, 0.0]);
    let r = f("rotation", &[0.0, 0.0, 0.0, 1.0]);
    let s = f("scale", &[1.0, 1.0, 1.0]);
    let q = Quaternion::new(r[3], r[0], r[1], r[2]);
    // a zero or non-finite quaternion has no rotation to normalise: identity (and the
    // vertices' finiteness check catches a non-finite transform)
    let rotation = if q.norm() > 1e-12 && q.norm().is_finite() {
        UnitQuaternion::from_quaternion(q).to_homogeneous()
    } else {
        Matrix4::identity()
    };
    Matrix4::new_translation(&Vector3::new(t[0], t[1], t[2]))
        * rotation
        * Matrix4::new_nonuniform_scaling(&Vector3::new(s[0], s[1], s[2]))
}

fn wrap(v: Option<u64>) -> WrapMode {
    match v {
        Some(33071) => WrapMode::ClampToEdge,
        Some(33648) => WrapMode::MirroredRepeat,
        _ => WrapMode::Repeat,
    }
}

/// The texture transform of a texture-info object as a 3x3 UV matrix, and its texCoord.
fn texture_transform(info: &Value) -> (Matrix3<f32>, usize) {
    let as_index = |v: &Value| v.as_u64().map(|t| t.min(u32::MAX as u64) as usize);
    let mut tex_coord = info.get("texCoord").and_then(as_index).unwrap_or(0);
    let Some(t) = info.pointer("/extensions/KHR_texture_transform") else {
        return (Matrix3::identity(), tex_coord);
    };
    let v2 = |k: &str, d: [f32; 2]| -> [f32; 2] {
        t.get(k)
            .and_then(Value::as_array)
            .filter(|a| a.len() == 2)
            .map(|a| {
                [
                    a[0].as_f64().unwrap_or(d[0] as f64) as f32,
                    a[1].as_f64().unwrap_or(d[1] as f64) as f32,
                ]
            })
            .unwrap_or(d)
    };
    let offset = v2("offset", [0.0, 0.0]);
    let scale = v2("scale", [1.0, 1.0]);
    let rot = t.get("rotation").and_then(Value::as_f64).unwrap_or(0.0) as f32;
    if let Some(tc) = t.get("texCoord").and_then(as_index) {
        tex_coord = tc;
    }
    let translation = Matrix3::new(1.0, 0.0, offset[0], 0.0, 1.0, offset[1], 0.0, 0.0, 1.0);
    let (s, c) = rot.sin_cos();
    let rotation = Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0);
    let scaling = Matrix3::new(scale[0], 0.0, 0.0, 0.0, scale[1], 0.0, 0.0, 0.0, 1.0);
    (translation * rotation * scaling, tex_coord)
}
