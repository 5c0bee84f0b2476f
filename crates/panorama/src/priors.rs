//! Object–room and object–object co-occurrence priors: how likely a target is near a given
//! object or in a given room. Used by the ground-truth parser and reused by the agent's
//! heuristic planner. Values are hand-set common-sense weights in [0, 1], not learned.

use crate::categories::canonical_category;

/// Score of a pair the table does not know.
pub const UNKNOWN_PAIR: f32 = 0.1;

/// (target, context, weight): the context is a room or another object. Symmetric lookups are
/// not assumed; each direction that matters is listed.
const TABLE: &[(&str, &str, f32)] = &[
    // Rooms.
    ("sofa", "living room", 0.9),
    ("tv", "living room", 0.85),
    ("plant", "living room", 0.6),
    ("chair", "living room", 0.5),
    ("chair", "dining room", 0.9),
    ("chair", "kitchen", 0.5),
    ("chair", "office", 0.8),
    ("chair", "bedroom", 0.3),
    ("bed", "bedroom", 0.95),
    ("tv", "bedroom", 0.4),
    ("plant", "bedroom", 0.2),
    ("toilet", "bathroom", 0.95),
    ("sink", "bathroom", 0.8),
    ("sink", "kitchen", 0.8),
    ("fridge", "kitchen", 0.95),
    ("plant", "kitchen", 0.2),
    ("plant", "hallway", 0.3),
    ("plant", "office", 0.3),
    ("sofa", "bedroom", 0.2),
    ("sofa", "office", 0.2),
    ("tv", "office", 0.2),
    ("dining table", "dining room", 0.95),
    ("dining table", "kitchen", 0.6),
    ("table", "dining room", 0.9),
    ("table", "living room", 0.6),
    ("table", "kitchen", 0.6),
    // Objects.
    ("sofa", "tv", 0.8),
    ("tv", "sofa", 0.8),
    ("sofa", "coffee table", 0.8),
    ("sofa", "plant", 0.4),
    ("sofa", "pillow", 0.6),
    ("sofa", "rug", 0.5),
    ("tv", "tv stand", 0.9),
    ("tv", "cabinet", 0.4),
    ("plant", "sofa", 0.4),
    ("plant", "window", 0.5),
    ("chair", "table", 0.85),
    ("chair", "dining table", 0.9),
    ("chair", "desk", 0.85),
    ("bed", "nightstand", 0.9),
    ("bed", "pillow", 0.7),
    ("bed", "wardrobe", 0.6),
    ("bed", "dresser", 0.6),
    ("bed", "lamp", 0.4),
    ("toilet", "sink", 0.7),
    ("toilet", "bathtub", 0.7),
    ("toilet", "shower", 0.7),
    ("toilet", "towel", 0.6),
    ("toilet", "mirror", 0.4),
    ("fridge", "oven", 0.8),
    ("fridge", "microwave", 0.7),
    ("fridge", "counter", 0.7),
    ("fridge", "sink", 0.6),
    ("sink", "toilet", 0.6),
];

/// How likely `target` is found where `object_or_room` is (both any spelling): 1.0 when they
/// are the same category, the table's weight for known pairs, [`UNKNOWN_PAIR`] otherwise.
pub fn co_occurrence(target: &str, object_or_room: &str) -> f32 {
    let t = canonical_category(target);
    let c = canonical_room(object_or_room);
    if t == c || t == canonical_category(object_or_room) {
        return 1.0;
    }
    TABLE
        .iter()
        .find(|(a, b, _)| *a == t && *b == c)
        .map(|(_, _, w)| *w)
        .unwrap_or(UNKNOWN_PAIR)
}

/// Room names in canonical form ("Living_Room", "lounge" → "living room"); other words go
/// through [`canonical_category`].
pub fn canonical_room(name: &str) -> String {
    let n = canonical_category(name);
    match n.as_str() {
        "livingroom" | "lounge" | "family room" | "sitting room" | "living area" => {
            "living room".into()
        }
        "bed room" | "master bedroom" | "guest room" | "guest bedroom" => "bedroom".into(),
        "bath room" | "restroom" | "washroom" | "toilet room" | "wc room" => "bathroom".into(),
        "kitchenette" => "kitchen".into(),
        "hall" | "corridor" | "hall way" | "entryway" | "foyer" => "hallway".into(),
        "diningroom" | "dining area" => "dining room".into(),
        "study" | "home office" => "office".into(),
        _ => n,
    }
}

/// The room types the priors know (canonical names): an annotated room name that is none of
/// them (HM3D's numbered regions, `region 3`) says nothing about what is in it.
pub const ROOM_TYPES: &[&str] = &[
    "living room",
    "bedroom",
    "bathroom",
    "kitchen",
    "hallway",
    "dining room",
    "office",
];

/// `name` as a room type the priors know ([`ROOM_TYPES`]), if it is one.
pub fn room_type(name: &str) -> Option<String> {
    let r = canonical_room(name);
    ROOM_TYPES.contains(&r.as_str()).then_some(r)
}

/// Objects that identify a room on their own.
const ROOM_MARKERS: &[(&str, &str)] = &[
    ("bed", "bedroom"),
    ("toilet", "bathroom"),
    ("bathtub", "bathroom"),
    ("shower", "bathroom"),
    ("fridge", "kitchen"),
    ("oven", "kitchen"),
    ("microwave", "kitchen"),
    ("sofa", "living room"),
    ("tv", "living room"),
    ("dining table", "dining room"),
    ("desk", "office"),
];

/// The room the objects suggest, by the first object (in the given order) that marks one:
/// bed → bedroom, toilet → bathroom, fridge → kitchen, sofa / tv → living room, ...; `None`
/// when no object marks a room.
pub fn infer_room<S: AsRef<str>>(objects: &[S]) -> Option<&'static str> {
    let canon: Vec<String> = objects
        .iter()
        .map(|o| canonical_category(o.as_ref()))
        .collect();
    // Strong markers first (a bed in view says bedroom even if a tv is there too).
    for (marker, room) in ROOM_MARKERS {
        if canon.iter().any(|o| o == marker) {
            return Some(room);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_regions_are_no_room_type() {
        assert_eq!(room_type("Living_Room").as_deref(), Some("living room"));
        assert_eq!(room_type("master bedroom").as_deref(), Some("bedroom"));
        assert_eq!(room_type("region 3"), None);
        assert_eq!(room_type("unknown"), None);
    }

    #[test]
    fn known_pairs_and_defaults() {
        assert!(co_occurrence("sofa", "living room") > 0.8);
        assert!(co_occurrence("couch", "Living_Room") > 0.8);
        assert!(co_occurrence("bed", "bedroom") > co_occurrence("bed", "kitchen"));
        assert_eq!(co_occurrence("bed", "kitchen"), UNKNOWN_PAIR);
        assert_eq!(co_occurrence("tv_monitor", "television"), 1.0);
        assert!(co_occurrence("chair", "table") > 0.5);
        assert_eq!(co_occurrence("toilet", "lounge"), UNKNOWN_PAIR);
        assert!(co_occurrence("sofa", "lounge") > 0.8);
    }

    #[test]
    fn rooms_from_objects() {
        assert_eq!(infer_room(&["lamp", "bed"]), Some("bedroom"));
        assert_eq!(infer_room(&["toilet"]), Some("bathroom"));
        assert_eq!(infer_room(&["refrigerator"]), Some("kitchen"));
        assert_eq!(infer_room(&["couch", "plant"]), Some("living room"));
        assert_eq!(infer_room(&["tv_monitor"]), Some("living room"));
        assert_eq!(infer_room(&["bed", "tv"]), Some("bedroom"));
        assert_eq!(infer_room::<&str>(&[]), None);
        assert_eq!(infer_room(&["lamp"]), None);
        assert_eq!(canonical_room("Corridor"), "hallway");
    }
}
