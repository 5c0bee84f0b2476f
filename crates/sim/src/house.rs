//! Procedural multi-room houses: walls with doorways, floors, ceilings and named furniture of
//! the six HM3D ObjectNav categories and others, from the project's own box meshes or from
//! real GLB assets (`--furniture DIR`). Seeded: the same seed gives the same house.

use crate::scene::{
    canonical_category, categories_in_name, load_scene, Aabb, LoadOptions, Material,
    ObjectInstance, Primitive, Room, Scene, SceneNode,
};
use crate::SceneError;
use nalgebra::{Matrix4, Point3, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// What to generate.
#[derive(Debug, Clone)]
pub struct HouseSpec {
    pub seed: u64,
    pub rooms: usize,
    /// A folder of GLB furniture to use instead of the procedural meshes where a file's name
    /// gives the category (e.g. `../shared/assets/furniture/catalog`).
    pub furniture_dir: Option<PathBuf>,
    /// A deceptive house for the Deadlock Avoidance Test: this category is taken out of the
    /// rooms where it usually stands (a sofa out of the living room) and placed in the last
    /// room of the house that would not usually hold it. `None` for ordinary houses.
    pub relocate: Option<String>,
}

impl Default for HouseSpec {
    fn default() -> Self {
        Self {
            seed: 0,
            rooms: 4,
            furniture_dir: None,
            relocate: None,
        }
    }
}

const WALL_H: f32 = 2.6;
const WALL_T: f32 = 0.1;
const DOOR_W: f32 = 1.0;
const DOOR_H: f32 = 2.1;

/// One piece of a room's furniture: category, footprint w x d, height (metres).
type FurnitureItem = (&'static str, f32, f32, f32);

/// Room kinds and the furniture each holds.
fn room_furniture(kind: &str) -> &'static [FurnitureItem] {
    match kind {
        "living room" => &[
            ("sofa", 2.0, 0.9, 0.85),
            ("cabinet", 1.3, 0.45, 0.5),
            ("tv", 1.1, 0.1, 0.65),
            ("plant", 0.45, 0.45, 1.1),
            ("chair", 0.55, 0.55, 0.9),
            ("table", 1.0, 0.6, 0.45),
        ],
        "kitchen" => &[
            ("refrigerator", 0.75, 0.7, 1.8),
            ("chair", 0.5, 0.5, 0.9),
            ("counter", 1.8, 0.6, 0.9),
            ("table", 1.2, 0.8, 0.75),
            ("chair", 0.5, 0.5, 0.9),
        ],
        "bedroom" => &[
            ("bed", 1.6, 2.0, 0.55),
            ("nightstand", 0.45, 0.4, 0.55),
            ("wardrobe", 1.2, 0.6, 2.0),
            ("plant", 0.4, 0.4, 0.9),
        ],
        "bathroom" => &[
            ("toilet", 0.45, 0.7, 0.8),
            ("sink", 0.6, 0.5, 0.9),
            ("bathtub", 1.7, 0.75, 0.6),
        ],
        "office" => &[
            ("desk", 1.4, 0.7, 0.75),
            ("chair", 0.55, 0.55, 0.95),
            ("bookshelf", 1.0, 0.35, 1.9),
            ("plant", 0.4, 0.4, 1.0),
        ],
        _ => &[
            ("table", 1.4, 0.9, 0.75),
            ("chair", 0.5, 0.5, 0.9),
            ("chair", 0.5, 0.5, 0.9),
        ],
    }
}

/// The six categories of the HM3D ObjectNav benchmark.
const OBJECTNAV: &[&str] = &["sofa", "chair", "bed", "toilet", "tv", "plant"];

const ROOM_ORDER: &[&str] = &[
    "living room",
    "kitchen",
    "bedroom",
    "bathroom",
    "office",
    "dining room",
    "bedroom",
];

fn srgb(r: u8, g: u8, b: u8) -> [f32; 4] {
    let f = |c: u8| {
        let c = c as f32 / 255.0;
        if c <= 0.04045 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    };
    [f(r), f(g), f(b), 1.0]
}

/// Builds scenes from boxes.
struct Builder {
    scene: Scene,
    materials: HashMap<String, usize>,
}

impl Builder {
    fn material(&mut self, name: &str, color: [f32; 4]) -> usize {
        if let Some(&m) = self.materials.get(name) {
            return m;
        }
        self.scene.materials.push(Material {
            name: name.into(),
            base_color: color,
            ..Default::default()
        });
        let m = self.scene.materials.len() - 1;
        self.materials.insert(name.into(), m);
        m
    }
    fn node(&mut self, name: &str) -> usize {
        self.scene.nodes.push(SceneNode {
            name: name.into(),
            parent: None,
            world_from_node: Matrix4::identity(),
        });
        self.scene.nodes.len() - 1
    }
    /// A box given by its min/max corner in a local frame, placed by `m`.
    fn add_box(
        &mut self,
        node: usize,
        min: [f32; 3],
        max: [f32; 3],
        material: usize,
        m: &Matrix4<f32>,
    ) {
        let faces: [([f32; 3], [usize; 4]); 6] = [
            ([1.0, 0.0, 0.0], [1, 3, 7, 5]),
            ([-1.0, 0.0, 0.0], [0, 4, 6, 2]),
            ([0.0, 1.0, 0.0], [2, 6, 7, 3]),
            ([0.0, -1.0, 0.0], [0, 1, 5, 4]),
            ([0.0, 0.0, 1.0], [4, 5, 7, 6]),
            ([0.0, 0.0, -1.0], [0, 2, 3, 1]),
        ];
        let corner = |i: usize| {
            Point3::new(
                if i & 1 == 0 { min[0] } else { max[0] },
                if i & 2 == 0 { min[1] } else { max[1] },
                if i & 4 == 0 { min[2] } else { max[2] },
            )
        };
        let mut prim = Primitive {
            material: Some(material),
            node,
            ..Default::default()
        };
        let nm = m.fixed_view::<3, 3>(0, 0).into_owned();
        for (n, quad) in faces {
            let base = prim.positions.len() as u32;
            let wn = (nm * Vector3::new(n[0], n[1], n[2])).normalize();
            for &c in &quad {
                prim.positions.push(m.transform_point(&corner(c)));
                prim.normals.push(wn);
            }
            prim.indices
                .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
        }
        self.scene.primitives.push(prim);
    }
    /// An upward-facing floor or downward-facing ceiling quad over `rect` at height `y`.
    fn add_quad(&mut self, node: usize, rect: &Rect, y: f32, up: bool, material: usize) {
        let Rect { x0, z0, x1, z1 } = *rect;
        let mut prim = Primitive {
            material: Some(material),
            node,
            ..Default::default()
        };
        let n = if up { Vector3::y() } else { -Vector3::y() };
        prim.positions = vec![
            Point3::new(x0, y, z0),
            Point3::new(x0, y, z1),
            Point3::new(x1, y, z1),
            Point3::new(x1, y, z0),
        ];
        prim.normals = vec![n; 4];
        prim.indices = if up {
            vec![0, 1, 2, 0, 2, 3]
        } else {
            vec![0, 2, 1, 0, 3, 2]
        };
        self.scene.primitives.push(prim);
    }
}

/// One box of a procedural furniture mesh: min and max corner in the item frame, part name,
/// linear colour.
type BoxPart = ([f32; 3], [f32; 3], &'static str, [f32; 4]);

/// The procedural mesh of one furniture category, as boxes in a frame where the item stands on
/// y = 0, centred on x, with its back at z = -d/2 and its front towards +z.
fn furniture_boxes(cat: &str, w: f32, d: f32, h: f32) -> Vec<BoxPart> {
    let (hw, hd) = (w / 2.0, d / 2.0);
    let leg = |x: f32, z: f32, top: f32, c: [f32; 4]| {
        (
            [x - 0.03, 0.0, z - 0.03],
            [x + 0.03, top, z + 0.03],
            "leg",
            c,
        )
    };
    let wood = srgb(130, 90, 55);
    match cat {
        "sofa" => {
            let c = srgb(60, 90, 160);
            vec![
                ([-hw, 0.0, -hd], [hw, 0.45, hd], "sofa_seat", c),
                (
                    [-hw, 0.45, -hd],
                    [hw, h, -hd + 0.22],
                    "sofa_back",
                    srgb(50, 75, 140),
                ),
                (
                    [-hw, 0.45, -hd],
                    [-hw + 0.2, 0.65, hd],
                    "sofa_arm",
                    srgb(50, 75, 140),
                ),
                (
                    [hw - 0.2, 0.45, -hd],
                    [hw, 0.65, hd],
                    "sofa_arm",
                    srgb(50, 75, 140),
                ),
            ]
        }
        "bed" => vec![
            ([-hw, 0.0, -hd], [hw, 0.35, hd], "bed_frame", wood),
            (
                [-hw + 0.02, 0.35, -hd + 0.02],
                [hw - 0.02, h, hd - 0.02],
                "bed_mattress",
                srgb(200, 60, 60),
            ),
            (
                [-hw + 0.15, h, -hd + 0.1],
                [hw - 0.15, h + 0.12, -hd + 0.45],
                "bed_pillow",
                srgb(245, 245, 245),
            ),
            (
                [-hw, 0.0, -hd],
                [hw, 1.1, -hd + 0.08],
                "bed_headboard",
                wood,
            ),
        ],
        "chair" => {
            let c = srgb(170, 110, 60);
            vec![
                ([-hw, 0.42, -hd], [hw, 0.48, hd], "chair_seat", c),
                ([-hw, 0.48, -hd], [hw, h, -hd + 0.06], "chair_back", c),
                leg(-hw + 0.04, -hd + 0.04, 0.42, c),
                leg(hw - 0.04, -hd + 0.04, 0.42, c),
                leg(-hw + 0.04, hd - 0.04, 0.42, c),
                leg(hw - 0.04, hd - 0.04, 0.42, c),
            ]
        }
        "toilet" => {
            let white = srgb(240, 240, 245);
            vec![
                (
                    [-0.18, 0.0, -hd + 0.2],
                    [0.18, 0.42, hd],
                    "toilet_bowl",
                    white,
                ),
                ([-hw, 0.0, -hd], [hw, h, -hd + 0.2], "toilet_tank", white),
                (
                    [-0.2, 0.42, -hd + 0.2],
                    [0.2, 0.45, hd],
                    "toilet_seat",
                    srgb(225, 225, 230),
                ),
            ]
        }
        "tv" => vec![
            ([-hw, 0.0, -hd], [hw, h, hd], "tv_screen", srgb(15, 15, 20)),
            (
                [-hw - 0.03, -0.03, -hd - 0.01],
                [hw + 0.03, h + 0.03, hd - 0.02],
                "tv_bezel",
                srgb(40, 40, 45),
            ),
        ],
        "plant" => vec![
            (
                [-hw * 0.6, 0.0, -hd * 0.6],
                [hw * 0.6, 0.35, hd * 0.6],
                "plant_pot",
                srgb(170, 80, 45),
            ),
            (
                [-hw, 0.35, -hd],
                [hw, h, hd],
                "plant_leaves",
                srgb(40, 140, 50),
            ),
        ],
        "table" | "desk" => {
            let c = if cat == "desk" {
                srgb(90, 70, 50)
            } else {
                wood
            };
            vec![
                ([-hw, h - 0.05, -hd], [hw, h, hd], "top", c),
                leg(-hw + 0.05, -hd + 0.05, h - 0.05, c),
                leg(hw - 0.05, -hd + 0.05, h - 0.05, c),
                leg(-hw + 0.05, hd - 0.05, h - 0.05, c),
                leg(hw - 0.05, hd - 0.05, h - 0.05, c),
            ]
        }
        "refrigerator" => vec![
            (
                [-hw, 0.0, -hd],
                [hw, h, hd],
                "fridge_body",
                srgb(225, 228, 232),
            ),
            (
                [hw - 0.08, h * 0.45, hd],
                [hw - 0.04, h * 0.75, hd + 0.04],
                "fridge_handle",
                srgb(90, 90, 90),
            ),
        ],
        "counter" => vec![
            (
                [-hw, 0.0, -hd],
                [hw, h - 0.04, hd],
                "counter_body",
                srgb(235, 235, 230),
            ),
            (
                [-hw, h - 0.04, -hd],
                [hw, h, hd],
                "counter_top",
                srgb(70, 70, 75),
            ),
        ],
        "sink" => vec![
            (
                [-hw, 0.0, -hd],
                [hw, h - 0.1, hd],
                "sink_cabinet",
                srgb(240, 240, 240),
            ),
            (
                [-hw, h - 0.1, -hd],
                [hw, h, hd],
                "sink_basin",
                srgb(200, 215, 225),
            ),
        ],
        "bathtub" => vec![(
            [-hw, 0.0, -hd],
            [hw, h, hd],
            "bathtub_body",
            srgb(245, 245, 250),
        )],
        "wardrobe" => vec![
            (
                [-hw, 0.0, -hd],
                [hw, h, hd],
                "wardrobe_body",
                srgb(110, 75, 45),
            ),
            (
                [-0.02, 0.2, hd],
                [0.02, h - 0.1, hd + 0.01],
                "wardrobe_gap",
                srgb(40, 30, 20),
            ),
        ],
        "bookshelf" => vec![
            (
                [-hw, 0.0, -hd],
                [hw, h, hd],
                "bookshelf_body",
                srgb(120, 85, 50),
            ),
            (
                [-hw + 0.05, 0.3, hd],
                [hw - 0.05, 0.6, hd + 0.01],
                "bookshelf_books",
                srgb(160, 40, 40),
            ),
            (
                [-hw + 0.05, 1.0, hd],
                [hw - 0.05, 1.3, hd + 0.01],
                "bookshelf_books",
                srgb(40, 90, 160),
            ),
        ],
        "nightstand" | "cabinet" => vec![
            (
                [-hw, 0.0, -hd],
                [hw, h, hd],
                "cabinet_body",
                srgb(150, 110, 70),
            ),
            (
                [-0.1, h * 0.55, hd],
                [0.1, h * 0.6, hd + 0.02],
                "cabinet_handle",
                srgb(60, 60, 60),
            ),
        ],
        _ => vec![([-hw, 0.0, -hd], [hw, h, hd], "body", srgb(150, 150, 150))],
    }
}

/// Asset files of a furniture folder by category (first file per category, sorted by name).
fn asset_catalog(dir: &Path) -> Result<HashMap<String, PathBuf>, SceneError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|source| SceneError::Io {
            path: dir.to_path_buf(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .is_some_and(|x| x.eq_ignore_ascii_case("glb") || x.eq_ignore_ascii_case("gltf"))
        })
        .collect();
    files.sort();
    let mut out = HashMap::new();
    for f in files {
        let stem = f.file_stem().and_then(|s| s.to_str()).unwrap_or("");
        if let Some(c) = categories_in_name(stem) {
            // "armchair" is a chair; a real sofa file beats a "lounge sofa" one equally: first wins
            out.entry(c).or_insert(f);
        }
    }
    Ok(out)
}

/// A floor rectangle: x from `x0` to `x1`, z from `z0` to `z1`.
#[derive(Debug, Clone, Copy)]
struct Rect {
    x0: f32,
    z0: f32,
    x1: f32,
    z1: f32,
}

/// A room of the layout: its kind and its floor rectangle.
struct RoomRect {
    kind: String,
    rect: Rect,
}

struct Placed {
    category: String,
    name: String,
    room: String,
    /// world_from_item: item frame as in `furniture_boxes`
    m: Matrix4<f32>,
    w: f32,
    d: f32,
    h: f32,
}

/// The most rooms a generated house has (more are clamped to it; the CLI refuses them).
pub const MAX_ROOMS: usize = 12;

/// Generates a house. Returns the scene (objects and rooms annotated).
pub fn generate_house(spec: &HouseSpec) -> Result<Scene, SceneError> {
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let k = spec.rooms.clamp(1, MAX_ROOMS);
    let cols = (k as f32).sqrt().ceil() as usize;
    let rows = k.div_ceil(cols);
    // rows of rooms: row r has n_r rooms; depths per row, widths per room
    let mut per_row = vec![cols; rows];
    per_row[rows - 1] = k - cols * (rows - 1);
    let total_w: f32 = cols as f32 * rng.random_range(3.6..4.6);
    let depths: Vec<f32> = (0..rows).map(|_| rng.random_range(3.4..4.6)).collect();
    let mut b = Builder {
        scene: Scene::default(),
        materials: HashMap::new(),
    };
    let wall_m = b.material("wall", srgb(225, 218, 200));
    let ceiling_m = b.material("ceiling", srgb(245, 245, 245));
    let structure = b.node("structure");
    let mut kinds: Vec<&str> = ROOM_ORDER.iter().copied().cycle().take(k).collect();
    // the living room stays first; the rest are shuffled by the seed
    for i in (2..kinds.len()).rev() {
        let j = rng.random_range(1..=i);
        kinds.swap(i, j);
    }
    let mut rooms: Vec<RoomRect> = Vec::new();
    let mut z = 0.0f32;
    let mut kind_iter = kinds.iter();
    let mut row_splits: Vec<Vec<f32>> = Vec::new();
    for r in 0..rows {
        let n = per_row[r];
        let mut xs = vec![0.0f32];
        let weights: Vec<f32> = (0..n).map(|_| rng.random_range(0.8..1.2)).collect();
        let wsum: f32 = weights.iter().sum();
        for wgt in &weights {
            let last = *xs.last().unwrap();
            xs.push(last + total_w * wgt / wsum);
        }
        for i in 0..n {
            let kind = kind_iter.next().unwrap().to_string();
            let rect = Rect {
                x0: xs[i],
                z0: z,
                x1: xs[i + 1],
                z1: z + depths[r],
            };
            rooms.push(RoomRect { kind, rect });
        }
        row_splits.push(xs);
        z += depths[r];
    }
    let total_d = z;
    let mut doors: Vec<(bool, f32, f32)> = Vec::new(); // (wall along x?, position along wall, fixed coord)
                                                       // walls along x (constant z): the outer ones and those between rows
    let mut zs = vec![0.0f32];
    let mut acc = 0.0;
    for d in &depths {
        acc += d;
        zs.push(acc);
    }
    for (ri, &wz) in zs.iter().enumerate() {
        let mut openings = Vec::new();
        if ri > 0 && ri < rows {
            // one door into each room of the row below, placed where the row above has a room too
            let below = &row_splits[ri];
            let above = &row_splits[ri - 1];
            for i in 0..below.len() - 1 {
                let lo = below[i] + 0.7;
                let hi = below[i + 1].min(*above.last().unwrap()) - 0.7 - DOOR_W;
                if hi > lo {
                    let mut x = rng.random_range(lo..hi);
                    // keep away from the row above's internal walls
                    for &ax in &above[1..above.len() - 1] {
                        if (x - ax).abs() < 0.5
                            || (x + DOOR_W - ax).abs() < 0.5
                            || (x < ax && x + DOOR_W > ax)
                        {
                            x = if ax + 0.5 + DOOR_W <= hi + DOOR_W {
                                ax + 0.5
                            } else {
                                ax - 0.5 - DOOR_W
                            };
                        }
                    }
                    openings.push(x);
                }
            }
        }
        add_wall(
            &mut b, structure, wall_m, true, wz, 0.0, total_w, &openings, &mut doors,
        );
    }
    // walls along z (constant x): outer left/right and between rooms of a row
    for r in 0..rows {
        let xs = row_splits[r].clone();
        let (z0, z1) = (zs[r], zs[r + 1]);
        for (i, &wx) in xs.iter().enumerate() {
            let inner = i > 0 && i < xs.len() - 1;
            let openings = if inner {
                vec![rng.random_range(z0 + 0.7..(z1 - 0.7 - DOOR_W).max(z0 + 0.71))]
            } else {
                vec![]
            };
            add_wall(
                &mut b, structure, wall_m, false, wx, z0, z1, &openings, &mut doors,
            );
        }
        // a shorter last row leaves a gap on the right: close it
        let end = *xs.last().unwrap();
        if end < total_w - 1e-3 {
            add_wall(
                &mut b,
                structure,
                wall_m,
                false,
                end,
                z0,
                z1,
                &[],
                &mut doors,
            );
        }
    }
    // floors and ceilings per room
    for RoomRect { kind, rect } in &rooms {
        let color = match kind.as_str() {
            "kitchen" | "bathroom" => srgb(200, 200, 195),
            "bedroom" => srgb(170, 130, 95),
            _ => srgb(150, 110, 75),
        };
        let fm = b.material(&format!("floor_{kind}"), color);
        let floor = b.node(&format!("floor_{kind}"));
        b.add_quad(floor, rect, 0.0, true, fm);
        b.add_quad(structure, rect, WALL_H, false, ceiling_m);
    }
    let _ = total_d;
    // furniture
    let catalog = match &spec.furniture_dir {
        Some(d) => asset_catalog(d)?,
        None => HashMap::new(),
    };
    let mut placed: Vec<Placed> = Vec::new();
    let mut counts: HashMap<String, usize> = HashMap::new();
    let relocated = relocation(spec.relocate.as_deref(), &rooms)?;
    for (room_index, RoomRect { kind, rect }) in rooms.iter().enumerate() {
        let Rect { x0, z0, x1, z1 } = *rect;
        let mut taken: Vec<Aabb> = Vec::new();
        // keep door approaches free
        for &(along_x, pos, fixed) in &doors {
            let (cx, cz) = if along_x {
                (pos + DOOR_W / 2.0, fixed)
            } else {
                (fixed, pos + DOOR_W / 2.0)
            };
            taken.push(Aabb::new(
                Point3::new(cx - 0.8, 0.0, cz - 0.8),
                Point3::new(cx + 0.8, 2.0, cz + 0.8),
            ));
        }
        let mut tv_wall: Option<(Matrix4<f32>, f32)> = None;
        // in list order: the ObjectNav categories come first in each room's list
        let mut items: Vec<FurnitureItem> = room_furniture(kind).to_vec();
        if let Some((host, item)) = relocated {
            items.retain(|it| it.0 != item.0);
            if host == room_index {
                items.insert(0, item);
            }
        }
        for &(cat, w, d, h) in &items {
            if cat == "tv" {
                // the tv stands on the cabinet placed just before it
                if let Some((m, top)) = tv_wall {
                    let m = m * Matrix4::new_translation(&Vector3::new(0.0, top, 0.0));
                    push_item(&mut placed, &mut counts, cat, kind, m, w, d, h);
                } else if let Some(m) =
                    place_against_wall(&mut rng, (x0, z0, x1, z1), w, d.max(0.3), &mut taken, false)
                {
                    // no room for the cabinet: the tv hangs on the wall
                    let m = m * Matrix4::new_translation(&Vector3::new(
                        0.0,
                        0.9,
                        -d.max(0.3) / 2.0 + d / 2.0,
                    ));
                    push_item(&mut placed, &mut counts, cat, kind, m, w, d, h);
                }
                continue;
            }
            let placed_at =
                place_against_wall(&mut rng, (x0, z0, x1, z1), w, d, &mut taken, cat == "table")
                    // a small ObjectNav item that found no wall spot stands free in the room
                    .or_else(|| {
                        let small = w.max(d) <= 0.6 && OBJECTNAV.contains(&cat);
                        small
                            .then(|| {
                                place_against_wall(
                                    &mut rng,
                                    (x0, z0, x1, z1),
                                    w,
                                    d,
                                    &mut taken,
                                    true,
                                )
                            })
                            .flatten()
                    });
            let Some(m) = placed_at else {
                continue;
            };
            if cat == "cabinet" && kind == "living room" {
                tv_wall = Some((m, h));
            }
            push_item(&mut placed, &mut counts, cat, kind, m, w, d, h);
        }
    }
    for item in &placed {
        let node = b.node(&item.name);
        if let Some(asset) = catalog.get(&item.category) {
            add_asset(&mut b, node, asset, item)?;
        } else {
            for (min, max, part, color) in furniture_boxes(&item.category, item.w, item.d, item.h) {
                let mat = b.material(&format!("{}_{part}", item.category), color);
                b.add_box(node, min, max, mat, &item.m);
            }
        }
    }
    // objects: one per furniture node
    let mut scene = b.scene;
    scene.primitive_object = vec![0; scene.primitives.len()];
    for item in &placed {
        let node = scene
            .nodes
            .iter()
            .position(|n| n.name == item.name)
            .unwrap();
        let id = scene.objects.len() as u32 + 1;
        let mut bounds = Aabb::empty();
        for (pi, p) in scene.primitives.iter().enumerate() {
            if p.node == node {
                bounds = bounds.union(&p.bounds());
                scene.primitive_object[pi] = id;
            }
        }
        scene.objects.push(ObjectInstance {
            id,
            category: canonical_category(&item.category),
            name: item.name.clone(),
            node: Some(node),
            bounds,
            room: Some(item.room.clone()),
            raw_category: None,
            source_id: None,
        });
    }
    scene.rooms = rooms
        .iter()
        .map(|RoomRect { kind, rect }| Room {
            name: kind.clone(),
            bounds: Aabb::new(
                Point3::new(rect.x0, 0.0, rect.z0),
                Point3::new(rect.x1, WALL_H, rect.z1),
            ),
        })
        .collect();
    scene.source = PathBuf::from(match &spec.relocate {
        None => format!("generated:house-seed{}-rooms{}", spec.seed, k),
        Some(c) => format!("generated:house-seed{}-rooms{}-relocated-{c}", spec.seed, k),
    });
    Ok(scene)
}

/// For a deceptive house: the room that receives `category` (the last one whose kind does not
/// usually hold it) and the item's size from the room kind that usually holds it.
fn relocation(
    category: Option<&str>,
    rooms: &[RoomRect],
) -> Result<Option<(usize, FurnitureItem)>, SceneError> {
    let Some(category) = category else {
        return Ok(None);
    };
    let cat = canonical_category(category);
    let item = ROOM_ORDER
        .iter()
        .flat_map(|k| room_furniture(k).iter())
        .find(|it| it.0 == cat)
        .copied()
        .ok_or_else(|| SceneError::Invalid {
            path: PathBuf::from("generated house"),
            detail: format!("cannot relocate '{category}': the generator places no such furniture"),
        })?;
    let host = rooms
        .iter()
        .rposition(|RoomRect { kind, .. }| !room_furniture(kind).iter().any(|it| it.0 == cat))
        .ok_or_else(|| SceneError::Invalid {
            path: PathBuf::from("generated house"),
            detail: format!(
                "every room of this house usually holds a {cat}; use more rooms to relocate it"
            ),
        })?;
    Ok(Some((host, item)))
}

#[allow(clippy::too_many_arguments)]
fn push_item(
    placed: &mut Vec<Placed>,
    counts: &mut HashMap<String, usize>,
    cat: &str,
    room: &str,
    m: Matrix4<f32>,
    w: f32,
    d: f32,
    h: f32,
) {
    let n = counts.entry(cat.to_string()).or_insert(0);
    let name = format!("{}_{}", cat.replace(' ', "_"), n);
    *n += 1;
    placed.push(Placed {
        category: cat.into(),
        name,
        room: room.into(),
        m,
        w,
        d,
        h,
    });
}

/// A wall segment list along x (at z = fixed) or along z (at x = fixed) from `a` to `b`, with
/// door openings starting at the given positions.
#[allow(clippy::too_many_arguments)]
fn add_wall(
    b: &mut Builder,
    node: usize,
    mat: usize,
    along_x: bool,
    fixed: f32,
    a: f32,
    bnd: f32,
    openings: &[f32],
    doors: &mut Vec<(bool, f32, f32)>,
) {
    let mut cuts: Vec<f32> = openings.to_vec();
    cuts.sort_by(f32::total_cmp);
    let mut start = a;
    let id = Matrix4::identity();
    let seg = |b: &mut Builder, s: f32, e: f32, y0: f32, y1: f32| {
        if e - s < 1e-3 {
            return;
        }
        let (min, max) = if along_x {
            ([s, y0, fixed - WALL_T / 2.0], [e, y1, fixed + WALL_T / 2.0])
        } else {
            ([fixed - WALL_T / 2.0, y0, s], [fixed + WALL_T / 2.0, y1, e])
        };
        b.add_box(node, min, max, mat, &id);
    };
    for &o in &cuts {
        seg(b, start, o, 0.0, WALL_H);
        seg(b, o, o + DOOR_W, DOOR_H, WALL_H); // lintel
        doors.push((along_x, o, fixed));
        start = o + DOOR_W;
    }
    seg(b, start, bnd, 0.0, WALL_H);
}

/// Finds a free spot against one of the room's walls (or in the middle for tables), facing into
/// the room; returns world_from_item.
fn place_against_wall(
    rng: &mut ChaCha8Rng,
    room: (f32, f32, f32, f32),
    w: f32,
    d: f32,
    taken: &mut Vec<Aabb>,
    centre: bool,
) -> Option<Matrix4<f32>> {
    let (x0, z0, x1, z1) = room;
    let m_in = WALL_T / 2.0 + 0.02;
    for _ in 0..200 {
        let (cx, cz, yaw) = if centre {
            let cx = rng.random_range(x0 + 1.2..(x1 - 1.2).max(x0 + 1.21));
            let cz = rng.random_range(z0 + 1.2..(z1 - 1.2).max(z0 + 1.21));
            (cx, cz, 0.0f32)
        } else {
            // along the wall: flush with a corner, or in the middle with room to pass
            let side = rng.random_range(0..4);
            let pick = rng.random_range(0..3);
            let t: f32 = rng.random_range(0.0..1.0);
            let along = |lo: f32, hi: f32| -> f32 {
                let (a, b) = (lo + m_in + w / 2.0, hi - m_in - w / 2.0);
                match pick {
                    0 => a,
                    1 => b.max(a),
                    _ => {
                        let (c, e) = (a + 0.6, b - 0.6);
                        if e > c {
                            c + t * (e - c)
                        } else {
                            a
                        }
                    }
                }
            };
            match side {
                // back against the wall at z0, facing +z
                0 => (along(x0, x1), z0 + m_in + d / 2.0, 0.0),
                1 => (along(x0, x1), z1 - m_in - d / 2.0, std::f32::consts::PI),
                2 => (
                    x0 + m_in + d / 2.0,
                    along(z0, z1),
                    std::f32::consts::FRAC_PI_2,
                ),
                _ => (
                    x1 - m_in - d / 2.0,
                    along(z0, z1),
                    -std::f32::consts::FRAC_PI_2,
                ),
            }
        };
        let m = Matrix4::new_translation(&Vector3::new(cx, 0.0, cz))
            * Rotation3::from_axis_angle(&Vector3::y_axis(), yaw).to_homogeneous();
        let fp = Aabb::new(
            Point3::new(-w / 2.0, 0.0, -d / 2.0),
            Point3::new(w / 2.0, 1.0, d / 2.0),
        )
        .transformed(&m);
        if fp.min.x < x0 + m_in - 1e-3
            || fp.max.x > x1 - m_in + 1e-3
            || fp.min.z < z0 + m_in - 1e-3
            || fp.max.z > z1 - m_in + 1e-3
        {
            continue;
        }
        // no gap to a wall that the agent (0.36 m wide) could not pass but could get lost in
        let gaps = [fp.min.x - x0, x1 - fp.max.x, fp.min.z - z0, z1 - fp.max.z];
        if gaps.iter().any(|&g| g > 0.1 && g < 0.55) {
            continue;
        }
        // keep 0.5 m between items so the agent can pass
        let grown = Aabb::new(
            fp.min - Vector3::new(0.5, 0.0, 0.5),
            fp.max + Vector3::new(0.5, 0.0, 0.5),
        );
        if taken.iter().any(|t| overlaps(t, &grown)) {
            continue;
        }
        taken.push(fp);
        return Some(m);
    }
    None
}

fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    a.min.x < b.max.x && a.max.x > b.min.x && a.min.z < b.max.z && a.max.z > b.min.z
}

/// Places a GLB asset in the item's slot: scaled to fit the slot's footprint (keeping its
/// proportions; assets that are not real-size are scaled to the slot height), standing on the
/// floor, its +Z front facing into the room.
fn add_asset(b: &mut Builder, node: usize, path: &Path, item: &Placed) -> Result<(), SceneError> {
    let asset = load_scene(
        path,
        &LoadOptions {
            ignore_sidecar: true,
            ..Default::default()
        },
    )?;
    let bb = asset.bounds();
    let ext = bb.extents();
    // real-size assets keep their scale; toy-scale ones (height far from the slot's) are
    // scaled to the slot height
    let ratio = item.h / ext.y.max(1e-3);
    let real_size = ext.y > 0.2 && ext.y < 3.0 && (0.6..1.7).contains(&ratio);
    let mut s = if real_size { 1.0 } else { ratio };
    // never wider or deeper than the slot (avoids blocking doors and neighbours)
    let fit = (item.w / (ext.x * s).max(1e-3))
        .min(item.d.max(0.3) / (ext.z * s).max(1e-3))
        .min(1.0);
    if fit < 1.0 && ext.x * s > item.w * 1.3 {
        s *= fit.max(0.5);
    }
    let c = bb.center();
    let m = item.m
        * Matrix4::new_scaling(s)
        * Matrix4::new_translation(&Vector3::new(-c.x, -bb.min.y, -c.z));
    let mat_base = b.scene.materials.len();
    let tex_base = b.scene.textures.len();
    b.scene.textures.extend(asset.textures.iter().cloned());
    b.scene.materials.extend(asset.materials.iter().map(|mt| {
        let mut mt = mt.clone();
        mt.base_color_texture = mt.base_color_texture.map(|t| t + tex_base);
        mt
    }));
    let nm = m.fixed_view::<3, 3>(0, 0).into_owned();
    for p in &asset.primitives {
        let mut q = p.clone();
        q.node = node;
        q.material = p.material.map(|i| i + mat_base);
        for v in q.positions.iter_mut() {
            *v = m.transform_point(v);
        }
        for n in q.normals.iter_mut() {
            *n = (nm * *n).try_normalize(1e-12).unwrap_or(Vector3::y());
        }
        b.scene.primitives.push(q);
    }
    Ok(())
}

/// Writes the house as GLB plus its `NAME.objects.json` sidecar (objects by node, rooms).
pub fn write_house(scene: &Scene, path: &Path) -> Result<(), SceneError> {
    crate::scene::write_glb(scene, path)?;
    let sidecar = crate::scene::ObjectsSidecar {
        objects: scene
            .objects
            .iter()
            .map(|o| crate::scene::SidecarObject {
                category: o.category.clone(),
                node: Some(o.name.clone()),
                bounds: None,
                room: o.room.clone(),
            })
            .collect(),
        rooms: scene
            .rooms
            .iter()
            .map(|r| crate::scene::SidecarRoom {
                name: r.name.clone(),
                bounds: r.bounds,
            })
            .collect(),
    };
    let sp = crate::scene::sidecar_path(path);
    let text = serde_json::to_string_pretty(&sidecar).map_err(|e| SceneError::Write {
        path: sp.clone(),
        detail: e.to_string(),
    })?;
    std::fs::write(&sp, text).map_err(|source| SceneError::WriteFile { path: sp, source })
}
