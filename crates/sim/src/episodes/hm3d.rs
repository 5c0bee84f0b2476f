//! A native episode set written as an HM3D v0.2 dataset with an ObjectNav HM3D v2 split: the
//! layout and names of a real download, for evaluating the HM3D path end to end without one.
//!
//! `OUT/scene_datasets/hm3d_v0.2/` holds the scene dataset config and `<split>/<NNNNN-hash>/`
//! with each scene's `<hash>.basis.glb`, `.semantic.glb`, `.semantic.txt` and `.basis.navmesh`
//! ([`crate::scene::hm3d::export`]); `OUT/objectnav_hm3d_v2/<split>/` holds `<split>.json.gz`
//! and `content/<hash>.json.gz` with scene ids `hm3d_v0.2/<split>/<NNNNN-hash>/<hash>.basis.glb`,
//! goals keyed `<hash>.basis.glb_<category>`, HM3D instance ids as `object_id`, ObjectNav's
//! category names (`tv_monitor`) and the set's view points. Evaluate it with
//! `panonav eval OUT/objectnav_hm3d_v2/<split> --scenes-dir OUT/scene_datasets`.

use super::{EpisodeSet, EpisodeSetError};
use crate::navmesh::{build_recast, NavMeshSettings};
use crate::scene::hm3d::export::{
    texture_structure, tile_texture, write_dataset_config, write_hm3d_scene, SemanticPaint,
};
use crate::scene::{load_scene, LoadOptions, TextureEncoding};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where [`export_objectnav_v2`] wrote.
#[derive(Debug, Clone)]
pub struct Hm3dSplit {
    /// `OUT/objectnav_hm3d_v2/<split>`: what `eval` reads.
    pub split_dir: PathBuf,
    /// `OUT/scene_datasets`: its `--scenes-dir`.
    pub scenes_dir: PathBuf,
    /// The stage files written.
    pub stages: Vec<PathBuf>,
    /// The `.basis.navmesh` files written beside them.
    pub navmeshes: Vec<PathBuf>,
}

/// ObjectNav HM3D's name of a category.
fn objectnav_name(category: &str) -> String {
    match category {
        "tv" => "tv_monitor".into(),
        c => c.into(),
    }
}

/// An 11-character scene hash from a name (HM3D's are 11 letters and digits).
fn scene_hash(name: &str) -> String {
    const ALPHABET: &[u8] = b"ABCDEFGHJKLMNPQRSTUVWXYZabcdefghijkmnopqrstuvwxyz23456789";
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h = (h ^ b as u64).wrapping_mul(0x0000_0100_0000_01b3);
    }
    (0..11)
        .map(|_| {
            let c = ALPHABET[(h % ALPHABET.len() as u64) as usize] as char;
            h = (h / ALPHABET.len() as u64) ^ h.rotate_left(17);
            c
        })
        .collect()
}

/// The settings of the `.basis.navmesh` written beside each scene: habitat-sim's defaults for
/// the default embodiment's body (radius 0.18 m, height 0.88 m, climb 0.2 m), with a cell
/// height of 0.05 m instead of 0.2 m, so that the 0.2 m climb is not rounded against the
/// generator's 0.19 m stair risers.
pub fn navmesh_settings() -> NavMeshSettings {
    NavMeshSettings::for_body(&crate::Embodiment::default())
}

/// Writes `set`'s scenes (with a tiled texture on their structure, encoded as `textures`) and
/// episodes as an HM3D v0.2 dataset and ObjectNav v2 split `split` under `out`; with
/// `navmesh`, each scene's Recast navmesh built with those settings beside it
/// (`<hash>.basis.navmesh`, habitat-sim's version 2 file, as HM3D ships).
pub fn export_objectnav_v2(
    set: &EpisodeSet,
    out: &Path,
    split: &str,
    textures: TextureEncoding,
    navmesh: Option<&NavMeshSettings>,
) -> Result<Hm3dSplit, EpisodeSetError> {
    let scenes_dir = out.join("scene_datasets");
    let root = scenes_dir.join("hm3d_v0.2");
    let werr = |path: &Path, source: crate::BoxError| EpisodeSetError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut by_scene: BTreeMap<PathBuf, Vec<usize>> = BTreeMap::new();
    for (i, e) in set.episodes.iter().enumerate() {
        by_scene.entry(e.scene.clone()).or_default().push(i);
    }
    let mut episodes = Vec::new();
    let mut stages = Vec::new();
    let mut navmeshes = Vec::new();
    for (k, (scene_path, eps)) in by_scene.iter().enumerate() {
        let options = LoadOptions {
            ignore_dataset_config: true,
            ..Default::default()
        };
        let mut scene = load_scene(scene_path, &options).map_err(|e| werr(scene_path, e.into()))?;
        texture_structure(&mut scene, tile_texture(k as u32));
        let stem = scene_path
            .file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let hash = scene_hash(&stem);
        let dir = root.join(split).join(format!("{:05}-{hash}", 800 + k));
        let written = write_hm3d_scene(&scene, &dir, &hash, textures, SemanticPaint::Texture)
            .map_err(|e| werr(&dir, e.into()))?;
        if let Some(settings) = navmesh {
            let path = dir.join(format!("{hash}.basis.navmesh"));
            let mesh = build_recast(&scene, settings).map_err(|e| werr(&path, e.into()))?;
            std::fs::write(&path, mesh.to_bytes(2)).map_err(|e| werr(&path, e.into()))?;
            navmeshes.push(path);
        }
        for &i in eps {
            let mut e = set.episodes[i].clone();
            e.scene = written.stage.clone();
            e.object_category = objectnav_name(&e.object_category);
            for g in &mut e.goals {
                // the native id is the scene's dense instance id; HM3D's is the descriptor's
                g.object_id = g
                    .object_id
                    .as_deref()
                    .and_then(|id| id.parse::<usize>().ok())
                    .and_then(|id| written.object_ids.get(id.checked_sub(1)?))
                    .map(|id| id.to_string());
            }
            episodes.push(e);
        }
        stages.push(written.stage);
    }
    write_dataset_config(&root, &[format!("{split}/*/*.basis.glb")])
        .map_err(|e| werr(&root, e.into()))?;
    let split_dir = out.join("objectnav_hm3d_v2").join(split);
    let hm3d_set = EpisodeSet {
        episodes,
        ..set.clone()
    };
    super::habitat::save(&hm3d_set, &split_dir, split, &scenes_dir)?;
    Ok(Hm3dSplit {
        split_dir,
        scenes_dir,
        stages,
        navmeshes,
    })
}
