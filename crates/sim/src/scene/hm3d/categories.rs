//! HM3D-Semantics raw category names mapped to Matterport's 40 categories and to ObjectNav's
//! six goal categories, with habitat-sim's own table as data.
//!
//! `data/hm3dsem_category_mappings.tsv` is habitat-sim's `data/hm3d_semantics/
//! hm3dsem_category_mappings.tsv` (MIT), unchanged: `raw_category`, `category`, `mpcat40`, one
//! row per raw name as annotators wrote it (`couch` → sofa, `tv` → tv_monitor,
//! `dining chair` → chair). ObjectNav HM3D's goals are the objects whose mpcat40 class is one of
//! chair, sofa, bed, toilet, tv_monitor or plant.

use super::super::canonical_category;
use std::collections::HashMap;
use std::sync::OnceLock;

const TABLE: &str = include_str!("../../../data/hm3dsem_category_mappings.tsv");

/// The mpcat40 classes that are ObjectNav HM3D goal categories, with the project's name of each.
const OBJECTNAV: &[(&str, &str)] = &[
    ("chair", "chair"),
    ("sofa", "sofa"),
    ("bed", "bed"),
    ("toilet", "toilet"),
    ("tv_monitor", "tv"),
    ("plant", "plant"),
];

/// mpcat40 classes that are the building, not objects: their triangles get no instance.
const STRUCTURE: &[&str] = &["wall", "floor", "ceiling", "unlabeled", "void"];

fn table() -> &'static HashMap<String, String> {
    static T: OnceLock<HashMap<String, String>> = OnceLock::new();
    T.get_or_init(|| {
        TABLE
            .lines()
            .skip(1)
            .filter_map(|l| {
                let mut f = l.split('\t');
                let raw = f.next()?.trim().to_lowercase();
                let _category = f.next()?;
                let mpcat40 = f.next()?.trim().to_string();
                Some((raw, mpcat40))
            })
            .collect()
    })
}

/// Matterport's 40-class name of a raw HM3D category (`couch` → `sofa`), if the table has it.
pub fn mpcat40(raw: &str) -> Option<&'static str> {
    table().get(&raw.trim().to_lowercase()).map(String::as_str)
}

/// What a raw HM3D category becomes in a scene.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MappedCategory {
    /// The scene object's category: an ObjectNav goal category (`tv` for tv_monitor) when
    /// mpcat40 says so, else the raw name in the project's vocabulary (never one of the six
    /// goal categories: `stool` stays `stool` although the name table would read it as a
    /// chair, because Habitat's goals do not count it).
    pub category: String,
    /// Walls, floors, ceilings and unlabeled surfaces: no object instance.
    pub structure: bool,
}

/// Maps a raw category.
pub fn map_category(raw: &str) -> MappedCategory {
    let m = mpcat40(raw);
    if let Some((_, name)) = OBJECTNAV.iter().find(|(c, _)| Some(*c) == m) {
        return MappedCategory {
            category: (*name).to_string(),
            structure: false,
        };
    }
    let lower = raw.trim().to_lowercase();
    let structure =
        m.is_some_and(|m| STRUCTURE.contains(&m)) || lower.is_empty() || lower == "unknown";
    let canonical = canonical_category(&lower);
    let category = if OBJECTNAV.iter().any(|(_, n)| *n == canonical) || canonical.is_empty() {
        lower
    } else {
        canonical
    };
    MappedCategory {
        category,
        structure,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn habitat_sims_table_maps_raw_names_to_the_six_goal_categories() {
        assert_eq!(mpcat40("couch"), Some("sofa"));
        assert_eq!(mpcat40("TV "), Some("tv_monitor"));
        assert_eq!(map_category("couch").category, "sofa");
        assert_eq!(map_category("tv").category, "tv");
        assert_eq!(map_category("plant").category, "plant");
        assert_eq!(map_category("dining chair").category, "chair");
        assert!(map_category("wall").structure);
        assert!(map_category("floor").structure);
        assert!(!map_category("kitchen cabinet").structure);
        // a name our synonyms read as a goal category but Habitat's table does not
        let stool = map_category("stool");
        assert_eq!(mpcat40("stool"), Some("stool"));
        assert_eq!(stool.category, "stool");
        assert!(table().len() > 2000);
    }
}
