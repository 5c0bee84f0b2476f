//! Object categories from names: a synonym table and a tokenizer for node and file names.
//!
//! `loungeSofa`, `sofa_02_Base`, `Couch.001` all name a `sofa`; `tv_monitor`, `television`
//! name a `tv`. Longer phrases win over single words (`tv stand` is furniture of its own, not a
//! tv). Words not in the table pass through normalised, so any category word can be a target.

/// The six HM3D ObjectNav categories: the targets of generated sets and of HM3D ObjectNav.
pub const OBJECTNAV_CATEGORIES: &[&str] = &["sofa", "chair", "bed", "toilet", "tv", "plant"];

/// Phrase → canonical category. Phrases are lowercase words separated by single spaces.
const SYNONYMS: &[(&str, &str)] = &[
    // the six HM3D ObjectNav categories
    ("sofa", "sofa"),
    ("couch", "sofa"),
    ("settee", "sofa"),
    ("loveseat", "sofa"),
    ("chair", "chair"),
    ("armchair", "chair"),
    ("arm chair", "chair"),
    ("stool", "chair"),
    ("bed", "bed"),
    ("toilet", "toilet"),
    ("tv", "tv"),
    ("television", "tv"),
    ("tv monitor", "tv"),
    ("tvmonitor", "tv"),
    ("monitor", "tv"),
    ("plant", "plant"),
    ("potted plant", "plant"),
    ("pottedplant", "plant"),
    ("flower pot", "plant"),
    // other furniture
    ("tv stand", "cabinet"),
    ("cabinet television", "cabinet"),
    ("cabinet", "cabinet"),
    ("cupboard", "cabinet"),
    ("table", "table"),
    ("desk", "desk"),
    ("bookshelf", "bookshelf"),
    ("bookcase", "bookshelf"),
    ("shelf", "bookshelf"),
    ("wardrobe", "wardrobe"),
    ("closet", "wardrobe"),
    ("dresser", "dresser"),
    ("drawer", "dresser"),
    ("nightstand", "nightstand"),
    ("night stand", "nightstand"),
    ("fridge", "refrigerator"),
    ("refrigerator", "refrigerator"),
    ("sink", "sink"),
    ("bathtub", "bathtub"),
    ("bath", "bathtub"),
    ("tub", "bathtub"),
    ("shower", "shower"),
    ("lamp", "lamp"),
    ("rug", "rug"),
    ("carpet", "rug"),
    ("doormat", "rug"),
    ("washer", "washing machine"),
    ("washing machine", "washing machine"),
    ("counter", "counter"),
    ("stove", "stove"),
    ("oven", "oven"),
    ("microwave", "microwave"),
    ("picture", "picture"),
    ("painting", "picture"),
    ("wall art", "picture"),
    ("frame", "picture"),
    ("mirror", "mirror"),
    ("books", "books"),
    ("book", "books"),
    ("pillow", "pillow"),
    ("cushion", "pillow"),
    ("trashcan", "trash can"),
    ("trash can", "trash can"),
    ("bin", "trash can"),
    ("toaster", "toaster"),
    ("coffee machine", "coffee machine"),
    ("box", "box"),
];

/// Words a name may carry that say nothing about the category.
const NOISE: &[&str] = &[
    "clone",
    "base",
    "body",
    "mesh",
    "node",
    "geo",
    "geometry",
    "object",
    "model",
    "group",
    "lod",
    "primitive",
    "round",
    "small",
    "large",
    "big",
    "modern",
    "vintage",
    "wooden",
    "worn",
    "painted",
    "single",
    "double",
    "lounge",
    "kitchen",
    "bathroom",
    "dining",
    "floor",
    "hanging",
    "closed",
    "open",
    "cover",
    "door",
    "left",
    "right",
    "l",
    "r",
    "stem",
    "leaves",
    "seat",
    "seater",
    "the",
    "a",
    "of",
];

/// The categories the table knows, sorted and de-duplicated.
pub const CATEGORY_VOCABULARY: &[&str] = &[
    "bathtub",
    "bed",
    "books",
    "bookshelf",
    "box",
    "cabinet",
    "chair",
    "coffee machine",
    "counter",
    "desk",
    "dresser",
    "lamp",
    "microwave",
    "mirror",
    "nightstand",
    "oven",
    "picture",
    "pillow",
    "plant",
    "refrigerator",
    "rug",
    "shower",
    "sink",
    "sofa",
    "stove",
    "table",
    "toaster",
    "toilet",
    "trash can",
    "tv",
    "wardrobe",
    "washing machine",
];

/// Splits a name into lowercase words: on non-alphanumerics, on camelCase boundaries and
/// between letters and digits; drops pure numbers.
pub fn tokenize(name: &str) -> Vec<String> {
    let mut words = Vec::new();
    let mut cur = String::new();
    let mut prev: Option<char> = None;
    for ch in name.chars() {
        let boundary = match prev {
            None => false,
            Some(p) => {
                !ch.is_alphanumeric()
                    || (p.is_lowercase() && ch.is_uppercase())
                    || (p.is_alphabetic() != ch.is_alphabetic()
                        && ch.is_alphanumeric()
                        && p.is_alphanumeric())
            }
        };
        if boundary && !cur.is_empty() {
            words.push(std::mem::take(&mut cur));
        }
        if ch.is_alphanumeric() {
            cur.extend(ch.to_lowercase());
        }
        prev = Some(ch);
    }
    if !cur.is_empty() {
        words.push(cur);
    }
    words.retain(|w| !w.chars().all(|c| c.is_ascii_digit()));
    words
}

/// The canonical category of a target word or phrase: `"Couch"` → `"sofa"`, `"tv_monitor"` →
/// `"tv"`. Unknown words are returned normalised (lowercase, single spaces): open vocabulary.
pub fn canonical_category(word: &str) -> String {
    let tokens = tokenize(word);
    let phrase = tokens.join(" ");
    if let Some((_, c)) = SYNONYMS.iter().find(|(p, _)| *p == phrase) {
        return (*c).to_string();
    }
    let joined = tokens.concat();
    if let Some((_, c)) = SYNONYMS.iter().find(|(p, _)| *p == joined) {
        return (*c).to_string();
    }
    // plural forms: "sofas", "chairs"
    if let Some(stem) = phrase.strip_suffix('s') {
        if let Some((_, c)) = SYNONYMS.iter().find(|(p, _)| *p == stem) {
            return (*c).to_string();
        }
    }
    phrase
}

/// The category a node or file name denotes, if its words contain a known phrase (longest
/// phrase first). `"modern_arm_chair_01"` → chair, `"sofa_02_Base"` → sofa, `"cover"` → none.
pub fn categories_in_name(name: &str) -> Option<String> {
    let tokens = tokenize(name);
    if tokens.is_empty() {
        return None;
    }
    // longest phrase first: 3, 2, then 1 words
    for len in (1..=3.min(tokens.len())).rev() {
        for start in 0..=tokens.len() - len {
            let phrase = tokens[start..start + len].join(" ");
            if len == 1 && NOISE.contains(&phrase.as_str()) {
                continue;
            }
            if let Some((_, c)) = SYNONYMS.iter().find(|(p, _)| *p == phrase) {
                return Some((*c).to_string());
            }
            let joined = tokens[start..start + len].concat();
            if len > 1 {
                if let Some((_, c)) = SYNONYMS.iter().find(|(p, _)| *p == joined) {
                    return Some((*c).to_string());
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tokenizes_real_node_names() {
        assert_eq!(tokenize("loungeSofa"), ["lounge", "sofa"]);
        assert_eq!(tokenize("sofa_02_Base"), ["sofa", "base"]);
        assert_eq!(tokenize("bedDouble(Clone)"), ["bed", "double", "clone"]);
        assert_eq!(tokenize("Couch.001"), ["couch"]);
    }

    #[test]
    fn synonyms_map_to_canonical_categories() {
        assert_eq!(canonical_category("couch"), "sofa");
        assert_eq!(canonical_category("tv_monitor"), "tv");
        assert_eq!(canonical_category("Television"), "tv");
        assert_eq!(canonical_category("potted plant"), "plant");
        assert_eq!(canonical_category("sofas"), "sofa");
        assert_eq!(canonical_category("grand piano"), "grand piano");
    }

    #[test]
    fn names_of_real_assets_give_categories() {
        assert_eq!(categories_in_name("loungeSofa").as_deref(), Some("sofa"));
        assert_eq!(
            categories_in_name("modern_arm_chair_01").as_deref(),
            Some("chair")
        );
        assert_eq!(
            categories_in_name("potted_plant_01_stem").as_deref(),
            Some("plant")
        );
        assert_eq!(
            categories_in_name("televisionVintage").as_deref(),
            Some("tv")
        );
        assert_eq!(categories_in_name("tv-stand").as_deref(), Some("cabinet"));
        assert_eq!(
            categories_in_name("kitchenFridgeSmall").as_deref(),
            Some("refrigerator")
        );
        assert_eq!(
            categories_in_name("toilet(Clone)").as_deref(),
            Some("toilet")
        );
        assert_eq!(categories_in_name("cover"), None);
        assert_eq!(categories_in_name("wall_3"), None);
    }
}
