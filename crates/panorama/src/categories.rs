//! Object category names in canonical form, so that "Couch", "sofa" and "sofas" match.
//!
//! Open vocabulary: words without a synonym entry pass through, normalised (lowercase, `_` and
//! `-` as spaces, single spaces, no leading article).

/// Synonyms → canonical name (keys already normalised).
const SYNONYMS: &[(&str, &str)] = &[
    ("couch", "sofa"),
    ("settee", "sofa"),
    ("loveseat", "sofa"),
    ("tv monitor", "tv"),
    ("tvmonitor", "tv"),
    ("television", "tv"),
    ("tv set", "tv"),
    ("tv screen", "tv"),
    ("potted plant", "plant"),
    ("pottedplant", "plant"),
    ("houseplant", "plant"),
    ("house plant", "plant"),
    ("plant pot", "plant"),
    ("refrigerator", "fridge"),
    ("diningtable", "dining table"),
    ("toilet bowl", "toilet"),
    ("wc", "toilet"),
    ("armchair", "chair"),
    ("office chair", "chair"),
    ("bed frame", "bed"),
    ("washbasin", "sink"),
    ("wash basin", "sink"),
];

/// Canonical names whose plural "+s" is folded onto them.
const KNOWN: &[&str] = &[
    "sofa",
    "tv",
    "plant",
    "fridge",
    "chair",
    "bed",
    "toilet",
    "table",
    "sink",
    "lamp",
    "desk",
    "cabinet",
    "shelf",
    "door",
    "window",
    "stool",
    "oven",
    "microwave",
    "counter",
    "mirror",
    "picture",
    "pillow",
    "bathtub",
    "shower",
    "dining table",
    "wardrobe",
    "dresser",
    "bench",
    "rug",
    "curtain",
    "book",
    "towel",
    "nightstand",
];

/// The canonical form of an object category: lowercase, trimmed, synonyms folded
/// (couch → sofa, tv_monitor / television → tv, potted plant → plant, ...), plurals of known
/// categories folded ("chairs" → "chair"); unknown words pass through normalised.
pub fn canonical_category(name: &str) -> String {
    let lower = name.trim().to_lowercase().replace(['_', '-'], " ");
    let mut words: Vec<&str> = lower.split_whitespace().collect();
    if words.len() > 1 && matches!(words[0], "a" | "an" | "the") {
        words.remove(0);
    }
    let norm = words.join(" ");
    if let Some((_, c)) = SYNONYMS.iter().find(|(k, _)| *k == norm) {
        return c.to_string();
    }
    if KNOWN.contains(&norm.as_str()) {
        return norm;
    }
    for suffix in ["es", "s"] {
        if let Some(stem) = norm.strip_suffix(suffix) {
            if KNOWN.contains(&stem) {
                return stem.to_string();
            }
            if let Some((_, c)) = SYNONYMS.iter().find(|(k, _)| *k == stem) {
                return c.to_string();
            }
        }
    }
    if norm == "shelves" {
        return "shelf".into();
    }
    norm
}

/// Whether two category names mean the same thing.
pub fn same_category(a: &str, b: &str) -> bool {
    canonical_category(a) == canonical_category(b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synonyms_fold() {
        assert_eq!(canonical_category("Couch"), "sofa");
        assert_eq!(canonical_category("tv_monitor"), "tv");
        assert_eq!(canonical_category("TV-Monitor"), "tv");
        assert_eq!(canonical_category("tvmonitor"), "tv");
        assert_eq!(canonical_category("television"), "tv");
        assert_eq!(canonical_category("Potted Plant"), "plant");
        assert_eq!(canonical_category("pottedplant"), "plant");
        assert_eq!(canonical_category("  chairs "), "chair");
        assert_eq!(canonical_category("couches"), "sofa");
        assert_eq!(canonical_category("the bed"), "bed");
        assert_eq!(canonical_category("shelves"), "shelf");
        assert!(same_category("sofa", "COUCH"));
        assert!(!same_category("sofa", "chair"));
    }

    #[test]
    fn open_vocabulary_passes_through() {
        assert_eq!(canonical_category("Espresso_Machine"), "espresso machine");
        assert_eq!(canonical_category("glass"), "glass");
        assert_eq!(canonical_category("bus"), "bus");
    }
}
