//! The furniture as data: what each room kind holds (category, footprint, height) and the
//! procedural box mesh of each category.

use super::builder::srgb;

/// One piece of a room's furniture: category, footprint w x d, height (metres).
pub(super) type FurnitureItem = (&'static str, f32, f32, f32);

/// Room kinds and the furniture each holds.
pub(super) fn room_furniture(kind: &str) -> &'static [FurnitureItem] {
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
pub(super) const OBJECTNAV: &[&str] = &["sofa", "chair", "bed", "toilet", "tv", "plant"];

pub(super) const ROOM_ORDER: &[&str] = &[
    "living room",
    "kitchen",
    "bedroom",
    "bathroom",
    "office",
    "dining room",
    "bedroom",
];

/// One box of a procedural furniture mesh: min and max corner in the item frame, part name,
/// linear colour.
pub(super) type BoxPart = ([f32; 3], [f32; 3], &'static str, [f32; 4]);

/// The procedural mesh of one furniture category, as boxes in a frame where the item stands on
/// y = 0, centred on x, with its back at z = -d/2 and its front towards +z.
pub(super) fn furniture_boxes(cat: &str, w: f32, d: f32, h: f32) -> Vec<BoxPart> {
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
