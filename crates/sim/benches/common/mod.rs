//! Scenes shared by the benches: the bundled house, a ~200k-triangle version of it, and the
//! furnished 34k-triangle house of the speed goals.

#![allow(dead_code)]

use nalgebra::{Point3, Vector3};
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::scene::{Primitive, Scene};

/// The house every command uses when no scene is given.
pub fn bundled_house() -> Scene {
    generate_house(&HouseSpec::default()).expect("the bundled house generates")
}

/// Subdivision levels (each splits a triangle into four) so that no edge is longer than `max_edge`.
fn levels(longest: f32, max_edge: f32) -> u32 {
    let mut k = 0;
    let mut l = longest;
    while l > max_edge && k < 12 {
        l *= 0.5;
        k += 1;
    }
    k
}

fn longest_edge(p: &Primitive, t: &[u32]) -> f32 {
    let (a, b, c) = (
        p.positions[t[0] as usize],
        p.positions[t[1] as usize],
        p.positions[t[2] as usize],
    );
    (b - a).norm().max((c - b).norm()).max((a - c).norm())
}

fn count_for(scene: &Scene, max_edge: f32) -> usize {
    scene
        .primitives
        .iter()
        .map(|p| {
            p.indices
                .chunks_exact(3)
                .map(|t| 4usize.pow(levels(longest_edge(p, t), max_edge)))
                .sum::<usize>()
        })
        .sum()
}

/// The same scene with every triangle split into four, recursively, until no edge is longer
/// than an edge length chosen so that the scene has at least `target` triangles. The surfaces
/// do not move (walls, floors and furniture stay where they are, so the house stays walkable),
/// but the collision BVH and the rasteriser see `target` small triangles everywhere.
pub fn densified(scene: &Scene, target: usize) -> Scene {
    let (mut lo, mut hi) = (0.005f32, 20.0f32);
    for _ in 0..40 {
        let mid = (lo * hi).sqrt();
        if count_for(scene, mid) >= target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let max_edge = lo;
    let mut out = scene.clone();
    for (pi, p) in scene.primitives.iter().enumerate() {
        let mut q = Primitive {
            material: p.material,
            node: p.node,
            uvs: p.uvs.as_ref().map(|_| Vec::new()),
            colors: p.colors.as_ref().map(|_| Vec::new()),
            ..Default::default()
        };
        for t in p.indices.chunks_exact(3) {
            let k = levels(longest_edge(p, t), max_edge);
            // barycentric corners of the sub-triangles
            let mut tris = vec![[[1.0f32, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]];
            for _ in 0..k {
                let mut next = Vec::with_capacity(tris.len() * 4);
                for [a, b, c] in tris {
                    let m = |x: [f32; 3], y: [f32; 3]| {
                        [
                            (x[0] + y[0]) * 0.5,
                            (x[1] + y[1]) * 0.5,
                            (x[2] + y[2]) * 0.5,
                        ]
                    };
                    let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
                    next.extend_from_slice(&[[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
                }
                tris = next;
            }
            let (i0, i1, i2) = (t[0] as usize, t[1] as usize, t[2] as usize);
            for tri in tris {
                for w in tri {
                    q.indices.push(q.positions.len() as u32);
                    let pos = p.positions[i0].coords * w[0]
                        + p.positions[i1].coords * w[1]
                        + p.positions[i2].coords * w[2];
                    q.positions.push(Point3::from(pos));
                    let n: Vector3<f32> =
                        p.normals[i0] * w[0] + p.normals[i1] * w[1] + p.normals[i2] * w[2];
                    q.normals
                        .push(n.try_normalize(1e-12).unwrap_or(Vector3::y()));
                    if let (Some(src), Some(dst)) = (&p.uvs, q.uvs.as_mut()) {
                        let mut uv = [0.0; 2];
                        for (j, &i) in [i0, i1, i2].iter().enumerate() {
                            uv[0] += src[i][0] * w[j];
                            uv[1] += src[i][1] * w[j];
                        }
                        dst.push(uv);
                    }
                    if let (Some(src), Some(dst)) = (&p.colors, q.colors.as_mut()) {
                        let mut c = [0.0; 4];
                        for (j, &i) in [i0, i1, i2].iter().enumerate() {
                            for (ch, v) in c.iter_mut().enumerate() {
                                *v += src[i][ch] * w[j];
                            }
                        }
                        dst.push(c);
                    }
                }
            }
        }
        out.primitives[pi] = q;
    }
    out.source = format!(
        "{} densified to {} triangles",
        scene.source.display(),
        out.triangle_count()
    )
    .into();
    out
}

/// Median of a sample (sorted copy).
pub fn median(v: &[f64]) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        return f64::NAN;
    }
    s[s.len() / 2]
}

pub fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    if s.is_empty() {
        return f64::NAN;
    }
    s[((s.len() - 1) as f64 * q).round() as usize]
}

/// "PASS" when `ok`.
pub fn verdict(ok: bool) -> &'static str {
    if ok {
        "PASS"
    } else {
        "MISS"
    }
}

pub fn cores() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// The furniture catalog of `../shared` (CC0 GLBs, several photo-textured), from the project root.
pub fn furniture_catalog() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/assets/furniture/catalog")
}

/// The speed goals' house: a 4-room house (seed 1) furnished from the catalog, 34k triangles,
/// photo-textured furniture. The catalog's potted plant (a 154k-triangle scan, a house of its
/// own) is left out, so the plant is the generator's procedural one. Written as GLB to `dir`
/// with its sidecar; `Err` says why it could not be made (the catalog is missing).
pub fn furnished_house(dir: &std::path::Path) -> Result<(Scene, std::path::PathBuf), String> {
    let catalog = furniture_catalog();
    let entries = std::fs::read_dir(&catalog).map_err(|e| {
        format!(
            "the furniture catalog {} cannot be read ({e}); it comes with the project's shared folder",
            catalog.display()
        )
    })?;
    let picked = dir.join("catalog");
    std::fs::create_dir_all(&picked).map_err(|e| e.to_string())?;
    for entry in entries.flatten() {
        let name = entry.file_name();
        if name == "plant-potted.glb" {
            continue;
        }
        std::fs::copy(entry.path(), picked.join(&name)).map_err(|e| e.to_string())?;
    }
    let house = generate_house(&HouseSpec {
        seed: 1,
        rooms: 4,
        furniture_dir: Some(picked),
        relocate: None,
        storeys: 1,
    })
    .map_err(|e| e.to_string())?;
    let glb = dir.join("furnished.glb");
    panonav_sim::house::write_house(&house, &glb).map_err(|e| e.to_string())?;
    Ok((house, glb))
}
