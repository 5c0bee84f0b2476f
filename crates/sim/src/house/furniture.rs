//! The furniture as data: `furniture.json` (compiled in) says which room kinds a house has in
//! which order, what each kind holds (category, footprint, height) and each category's
//! procedural mesh as boxes whose corners are sums over the item's size ([`Coord`]). Read once;
//! a unit test checks that every entry parses and every box is well formed.

use super::parts::srgb;
use std::sync::OnceLock;

/// One piece of a room's furniture: category, footprint w x d, height (metres).
pub(super) type FurnitureItem = (&'static str, f32, f32, f32);

/// One box of a procedural furniture mesh: min and max corner in the item frame, part name,
/// linear colour.
pub(super) type BoxPart = ([f32; 3], [f32; 3], &'static str, [f32; 4]);

/// The six categories of the HM3D ObjectNav benchmark.
pub(super) const OBJECTNAV: &[&str] = crate::scene::categories::OBJECTNAV_CATEGORIES;

/// Room kinds in the order a house takes them (cycled for larger houses).
pub(super) fn room_order() -> impl Iterator<Item = &'static str> + Clone {
    catalog().room_order.iter().map(String::as_str)
}

/// What a room of `kind` holds, in the order it is placed; a kind the data does not list holds
/// what "other" does (a dining room).
pub(super) fn room_furniture(kind: &str) -> Vec<FurnitureItem> {
    let rooms = &catalog().rooms;
    rooms
        .get(kind)
        .or_else(|| rooms.get("other"))
        .map(|items| {
            items
                .iter()
                .map(|(c, w, d, h)| (c.as_str(), *w, *d, *h))
                .collect()
        })
        .unwrap_or_default()
}

/// The procedural mesh of one furniture category of size w x d x h, as boxes in a frame where
/// the item stands on y = 0, centred on x, with its back at z = -d/2 and its front towards +z.
/// A category without a mesh is one grey box.
pub(super) fn furniture_boxes(cat: &str, w: f32, d: f32, h: f32) -> Vec<BoxPart> {
    let size = Size {
        w,
        d,
        h,
        hw: w / 2.0,
        hd: d / 2.0,
    };
    let Some(parts) = catalog().meshes.get(cat) else {
        let (hw, hd) = (size.hw, size.hd);
        return vec![([-hw, 0.0, -hd], [hw, h, hd], "body", srgb(150, 150, 150))];
    };
    let mut out = Vec::new();
    for p in parts {
        let [r, g, b] = p.colour;
        let colour = srgb(r, g, b);
        match &p.shape {
            Shape::Box { part, min, max } => {
                out.push((
                    min.each_ref().map(|c| c.at(&size)),
                    max.each_ref().map(|c| c.at(&size)),
                    part.as_str(),
                    colour,
                ));
            }
            Shape::Legs { legs } => {
                let (inset, top) = (legs.inset, legs.top.at(&size));
                let (hw, hd) = (size.hw, size.hd);
                for (x, z) in [
                    (-hw + inset, -hd + inset),
                    (hw - inset, -hd + inset),
                    (-hw + inset, hd - inset),
                    (hw - inset, hd - inset),
                ] {
                    out.push((
                        [x - LEG_HALF, 0.0, z - LEG_HALF],
                        [x + LEG_HALF, top, z + LEG_HALF],
                        "leg",
                        colour,
                    ));
                }
            }
        }
    }
    out
}

/// Half the side of a leg's square section (m).
const LEG_HALF: f32 = 0.03;

/// The item's size, by the names a [`Coord`] uses.
struct Size {
    w: f32,
    d: f32,
    h: f32,
    hw: f32,
    hd: f32,
}

/// A box corner's coordinate: a sum of terms, each a number or a size (`w`, `d`, `h`, `hw`,
/// `hd`) times an optional factor, written `"-hw+0.2"`, `"h*0.45"`, `0.35`.
#[derive(Debug, Clone, PartialEq)]
struct Coord(Vec<Term>);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Term {
    Number(f32),
    /// sign x size x factor
    Size(SizeName, f32, f32),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum SizeName {
    W,
    D,
    H,
    HalfW,
    HalfD,
}

impl Coord {
    /// Evaluated left to right in f32.
    fn at(&self, s: &Size) -> f32 {
        let mut terms = self.0.iter().map(|t| match *t {
            Term::Number(v) => v,
            Term::Size(n, sign, factor) => {
                let v = match n {
                    SizeName::W => s.w,
                    SizeName::D => s.d,
                    SizeName::H => s.h,
                    SizeName::HalfW => s.hw,
                    SizeName::HalfD => s.hd,
                };
                (sign * v) * factor
            }
        });
        let first = terms.next().unwrap_or(0.0);
        terms.fold(first, |acc, v| acc + v)
    }
}

impl std::str::FromStr for Coord {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, String> {
        let s: String = text.chars().filter(|c| !c.is_whitespace()).collect();
        if s.is_empty() {
            return Err("an empty coordinate".into());
        }
        // split before every + or - that is not the first character
        let mut pieces = Vec::new();
        let mut start = 0;
        for (i, c) in s.char_indices() {
            if i > 0 && (c == '+' || c == '-') {
                pieces.push(&s[start..i]);
                start = i;
            }
        }
        pieces.push(&s[start..]);
        let terms = pieces
            .into_iter()
            .map(|piece| {
                let (sign, body) = match piece.as_bytes()[0] {
                    b'-' => (-1.0, &piece[1..]),
                    b'+' => (1.0, &piece[1..]),
                    _ => (1.0, piece),
                };
                if let Ok(v) = body.parse::<f32>() {
                    return Ok(Term::Number(sign * v));
                }
                let (name, factor) = match body.split_once('*') {
                    Some((n, f)) => (
                        n,
                        f.parse::<f32>()
                            .map_err(|_| format!("'{text}': '{f}' is not a number"))?,
                    ),
                    None => (body, 1.0),
                };
                let name = match name {
                    "w" => SizeName::W,
                    "d" => SizeName::D,
                    "h" => SizeName::H,
                    "hw" => SizeName::HalfW,
                    "hd" => SizeName::HalfD,
                    _ => {
                        return Err(format!(
                            "'{text}': '{name}' is neither a number nor w, d, h, hw, hd"
                        ))
                    }
                };
                Ok(Term::Size(name, sign, factor))
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(Coord(terms))
    }
}

impl<'de> serde::Deserialize<'de> for Coord {
    fn deserialize<D: serde::Deserializer<'de>>(de: D) -> Result<Self, D::Error> {
        #[derive(serde::Deserialize)]
        #[serde(untagged)]
        enum Raw {
            Number(f32),
            Text(String),
        }
        match Raw::deserialize(de)? {
            Raw::Number(v) => Ok(Coord(vec![Term::Number(v)])),
            Raw::Text(t) => t.parse().map_err(serde::de::Error::custom),
        }
    }
}

/// One entry of a category's mesh: a named box or four legs, in one colour.
#[derive(Debug, serde::Deserialize)]
struct Part {
    #[serde(flatten)]
    shape: Shape,
    colour: [u8; 3],
}

#[derive(Debug, serde::Deserialize)]
#[serde(untagged)]
enum Shape {
    Box {
        part: String,
        min: [Coord; 3],
        max: [Coord; 3],
    },
    Legs {
        legs: Legs,
    },
}

/// Four legs, `inset` (m) in from the corners, up to `top`.
#[derive(Debug, serde::Deserialize)]
struct Legs {
    inset: f32,
    top: Coord,
}

#[derive(Debug, serde::Deserialize)]
struct Catalog {
    room_order: Vec<String>,
    rooms: std::collections::HashMap<String, Vec<(String, f32, f32, f32)>>,
    meshes: std::collections::HashMap<String, Vec<Part>>,
}

fn catalog() -> &'static Catalog {
    static CATALOG: OnceLock<Catalog> = OnceLock::new();
    CATALOG.get_or_init(|| {
        // compiled in and checked by the tests below: a parse error is a build defect
        serde_json::from_str(include_str!("furniture.json"))
            .unwrap_or_else(|e| panic!("house/furniture.json does not parse: {e}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_data_parses_and_every_item_has_well_formed_boxes() {
        let c = catalog();
        assert!(c.room_order.iter().any(|k| k == "living room"));
        for (kind, items) in &c.rooms {
            assert!(!items.is_empty(), "{kind} holds nothing");
            for &(ref cat, w, d, h) in items {
                assert!(w > 0.0 && d > 0.0 && h > 0.0, "{kind}: {cat}");
                let boxes = furniture_boxes(cat, w, d, h);
                assert!(!boxes.is_empty(), "{cat}");
                for (min, max, part, _) in boxes {
                    for a in 0..3 {
                        assert!(min[a] < max[a], "{cat} {part}: {min:?} .. {max:?}");
                    }
                }
            }
        }
        // every ObjectNav category is furniture of some room, so every house can hold it
        for cat in OBJECTNAV {
            assert!(
                room_order().flat_map(room_furniture).any(|it| it.0 == *cat),
                "{cat}"
            );
        }
    }

    #[test]
    fn coordinates_are_sums_over_the_size() {
        let s = Size {
            w: 2.0,
            d: 1.0,
            h: 0.8,
            hw: 1.0,
            hd: 0.5,
        };
        let at = |t: &str| t.parse::<Coord>().unwrap().at(&s);
        assert_eq!(at("-hw+0.2"), -1.0 + 0.2);
        assert_eq!(at("hd - 0.02"), 0.5 - 0.02);
        assert_eq!(at("h*0.45"), 0.8 * 0.45);
        assert_eq!(at("-hd*0.6"), -0.5 * 0.6);
        assert_eq!(at("-0.03"), -0.03);
        assert_eq!(at("w+d+h"), 2.0 + 1.0 + 0.8);
        for bad in ["", "hx", "h*x", "--h"] {
            assert!(bad.parse::<Coord>().is_err(), "{bad}");
        }
        // a sofa's back: behind the seat, as tall as the sofa
        let sofa = furniture_boxes("sofa", 2.0, 0.9, 0.85);
        let back = sofa.iter().find(|b| b.2 == "sofa_back").unwrap();
        assert_eq!(back.1[1], 0.85);
        assert_eq!(back.1[2], -0.45 + 0.22);
        // four legs under a table top
        let table = furniture_boxes("table", 1.2, 0.8, 0.75);
        assert_eq!(table.iter().filter(|b| b.2 == "leg").count(), 4);
    }
}
