//! Load time and memory of an HM3D-format scene of 300k+ triangles with Basis textures.
//!
//! `cargo run --release -p panonav-sim --example hm3d_load -- write DIR [ROOMS [LEVELS]]` writes
//! a generated house of ROOMS rooms (default 6, at most 12) whose surfaces are subdivided into a
//! scan-like mesh (each structure triangle split into 4^LEVELS, default 5: 1024; 6 rooms at 5
//! levels are 333k triangles, 12 rooms 702k, 6 rooms at 6 levels 1.33M), textured with four 1024x1024 ETC1S `.basis` textures, in HM3D v0.2's files
//! (`DIR/hm3d_v0.2/val/00800-LoadTest000/`, the dataset config, semantic mesh and descriptor);
//! `... -- load DIR` loads it as `panonav` does (config, textures, semantic annotation) and
//! prints the time, triangles and textures; `load-geometry DIR` loads the stage alone.
//! Run the `load` step under `/usr/bin/time -v` for the peak RSS.

use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::scene::basisu::BasisCodec;
use panonav_sim::scene::hm3d::export::{
    texture_structure, tile_texture, write_dataset_config, write_hm3d_scene, SemanticPaint,
};
use panonav_sim::scene::{load_scene, LoadOptions, Primitive, TextureEncoding};
use std::path::PathBuf;
use std::time::Instant;

/// Splits every triangle of `p` into four (edge midpoints), `levels` times.
fn subdivide(p: &Primitive, levels: u32) -> Primitive {
    let mut out = p.clone();
    for _ in 0..levels {
        let src = out.clone();
        out.indices.clear();
        for t in src.indices.chunks_exact(3) {
            let mid = |a: u32, b: u32, out: &mut Primitive| -> u32 {
                let (a, b) = (a as usize, b as usize);
                out.positions
                    .push(nalgebra::center(&src.positions[a], &src.positions[b]));
                out.normals.push(src.normals[a]);
                if let (Some(u), Some(su)) = (out.uvs.as_mut(), src.uvs.as_ref()) {
                    u.push([(su[a][0] + su[b][0]) / 2.0, (su[a][1] + su[b][1]) / 2.0]);
                }
                if let (Some(c), Some(sc)) = (out.colors.as_mut(), src.colors.as_ref()) {
                    c.push(sc[a]);
                }
                out.positions.len() as u32 - 1
            };
            let (a, b, c) = (t[0], t[1], t[2]);
            let (ab, bc, ca) = (
                mid(a, b, &mut out),
                mid(b, c, &mut out),
                mid(c, a, &mut out),
            );
            out.indices
                .extend_from_slice(&[a, ab, ca, ab, b, bc, ca, bc, c, ab, bc, ca]);
        }
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let (Some(cmd), Some(dir)) = (args.get(1), args.get(2)) else {
        eprintln!("usage: hm3d_load write DIR [ROOMS [LEVELS]] | load DIR | load-geometry DIR");
        std::process::exit(2);
    };
    let dir = PathBuf::from(dir);
    let stage = dir.join("hm3d_v0.2/val/00800-LoadTest000/LoadTest000.basis.glb");
    match cmd.as_str() {
        "write" => {
            let arg = |i: usize, default: usize, what: &str| match args.get(i).map(|r| r.parse()) {
                None => default,
                Some(Ok(r)) if r > 0 => r,
                Some(_) => {
                    eprintln!("{what} must be a positive number");
                    std::process::exit(2);
                }
            };
            let (rooms, levels) = (arg(3, 6, "ROOMS"), arg(4, 5, "LEVELS") as u32);
            let mut s = generate_house(&HouseSpec {
                seed: 11,
                rooms,
                furniture_dir: None,
                relocate: None,
                storeys: 1,
            })
            .unwrap();
            for k in 0..4 {
                texture_structure(
                    &mut s,
                    image::imageops::resize(
                        &tile_texture(k),
                        1024,
                        1024,
                        image::imageops::FilterType::Nearest,
                    ),
                );
            }
            // four textured materials: spread the structure over them
            let textured: Vec<usize> = (0..s.materials.len())
                .filter(|&m| s.materials[m].base_color_texture.is_some())
                .collect();
            let mut k = 0;
            for (pi, p) in s.primitives.iter_mut().enumerate() {
                if s.primitive_object[pi] == 0 {
                    p.material = Some(textured[k % textured.len()]);
                    k += 1;
                    *p = subdivide(p, levels);
                }
            }
            let t0 = Instant::now();
            write_hm3d_scene(
                &s,
                stage.parent().unwrap(),
                "LoadTest000",
                TextureEncoding::Basis(BasisCodec::Etc1s),
                SemanticPaint::Texture,
            )
            .unwrap();
            write_dataset_config(&dir.join("hm3d_v0.2"), &["val/*/*.basis.glb".into()]).unwrap();
            println!(
                "wrote {} ({} triangles) in {:.1} s",
                stage.display(),
                s.triangle_count(),
                t0.elapsed().as_secs_f64()
            );
        }
        "load" | "load-geometry" => {
            // load-geometry: the textured stage alone (no config, no semantic pass), Z-up
            let options = if cmd == "load" {
                LoadOptions::default()
            } else {
                LoadOptions {
                    ignore_dataset_config: true,
                    up_axis: panonav_sim::scene::UpAxis::Z,
                    ..Default::default()
                }
            };
            let t0 = Instant::now();
            let s = load_scene(&stage, &options).unwrap();
            let dt = t0.elapsed().as_secs_f64();
            let texels: u64 = s
                .textures
                .iter()
                .map(|t| t.image.width() as u64 * t.image.height() as u64)
                .sum();
            println!(
                "loaded {} triangles, {} textures ({} Mtexels at level 0, {} with their own mips), {} objects, {} regions in {dt:.2} s",
                s.triangle_count(),
                s.textures.len(),
                texels / 1_000_000,
                s.textures.iter().filter(|t| !t.mips.is_empty()).count(),
                s.objects.len(),
                s.rooms.len()
            );
        }
        other => {
            eprintln!("unknown command {other}: write or load");
            std::process::exit(2);
        }
    }
}
