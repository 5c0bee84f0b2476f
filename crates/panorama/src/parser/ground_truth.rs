//! [`GroundTruthParser`]: local descriptions and the global summary built from simulator
//! ground truth instead of a model (an oracle for ablations and for tests of the rest of the
//! pipeline). Its notes and descriptions say that they are ground truth.
//!
//! Rules: an object's distance is its median depth: near below
//! [`NEAR_MAX_M`](crate::answer::NEAR_MAX_M), mid below
//! [`MID_MAX_M`](crate::answer::MID_MAX_M), far otherwise ([`distance_of`]); its dot is the nearest dot of its centroid; relations come
//! from relative dot positions; the target likelihood is 1 when the target is visible and
//! otherwise a co-occurrence prior (`priors.rs`); the information richness grows with the
//! number of distinct objects and the openness; a view is explorable when its central band is
//! more than [`EXPLORABLE_MIN_M`] deep; its walkable dot is the free-floor dot (depth pass) of
//! the largest distance, at least [`WALKABLE_MIN_M`] away; an object's floor point is the floor
//! seen under it (the simulator's), else the bottom centre of its image box.

use super::{
    GroundTruthView, PanoramaInput, ParsedPanorama, ParserSource, SceneParseError, SceneParser,
    VisibleObject,
};
use crate::answer::{distance_of, Dot, GlobalSummary, LocalDescription, LocalObject, Relation};
use crate::categories::canonical_category;
use crate::dots::{nearest_dot, DotGrid};
use crate::priors::{co_occurrence, infer_room, room_type};

/// A view whose central band is deeper than this (metres) is explorable.
pub const EXPLORABLE_MIN_M: f32 = 1.0;
/// Free floor nearer than this (metres) is no walkable goal (the agent is standing on it).
pub const WALKABLE_MIN_M: f32 = 0.5;
/// Depth (metres) at which a view counts as fully open for the information richness.
const OPEN_FULL_M: f32 = 5.0;
/// A prior from a nearby object counts this much relative to the room prior.
const OBJECT_PRIOR_WEIGHT: f32 = 0.8;
/// The highest likelihood given when the target is not visible.
const NOT_VISIBLE_MAX: f32 = 0.9;

/// Builds parses from [`GroundTruthView`]s.
#[derive(Debug, Clone)]
pub struct GroundTruthParser {
    pub grid: DotGrid,
    /// Objects covering fewer pixels are left out (barely visible slivers).
    pub min_pixel_count: u32,
    /// Relations are built between this many largest objects of a view.
    pub relation_objects: usize,
}

impl Default for GroundTruthParser {
    fn default() -> Self {
        Self {
            grid: DotGrid::default(),
            min_pixel_count: 64,
            relation_objects: 5,
        }
    }
}

/// Relation of dot `a` to dot `b`: next to (neighbouring dots), else left of / right of when
/// the column difference dominates, else above / below.
pub fn dot_relation(a: Dot, b: Dot) -> &'static str {
    let dr = a.row as i32 - b.row as i32;
    let dc = a.col as i32 - b.col as i32;
    if dr.abs() <= 1 && dc.abs() <= 1 {
        "next to"
    } else if dc.abs() >= dr.abs() {
        if dc < 0 {
            "left of"
        } else {
            "right of"
        }
    } else if dr < 0 {
        "above"
    } else {
        "below"
    }
}

impl GroundTruthParser {
    /// The local description of one view.
    pub fn local(&self, direction: u8, gt: &GroundTruthView, target: &str) -> LocalDescription {
        let target_c = canonical_category(target);
        let mut visible: Vec<&VisibleObject> = gt
            .objects
            .iter()
            .filter(|o| o.pixel_count >= self.min_pixel_count)
            .collect();
        visible.sort_by(|a, b| {
            b.pixel_count
                .cmp(&a.pixel_count)
                .then(a.instance_id.cmp(&b.instance_id))
        });
        let objects: Vec<LocalObject> = visible
            .iter()
            .map(|o| {
                let (r, c) = nearest_dot(
                    self.grid,
                    o.centroid_px.0,
                    o.centroid_px.1,
                    gt.image_width,
                    gt.image_height,
                );
                LocalObject {
                    name: canonical_category(&o.category),
                    dot: Some(Dot { row: r, col: c }),
                    distance: Some(distance_of(o.median_depth_m)),
                    confidence: Some(1.0),
                    // the floor under it, else the bottom centre of its image box
                    floor_px: Some(o.floor_px.map(|(x, y)| [x, y]).unwrap_or([
                        (o.bbox_px[0] + o.bbox_px[2] + 1) as f32 * 0.5,
                        o.bbox_px[3] as f32 + 1.0,
                    ])),
                }
            })
            .collect();
        let mut relations = Vec::new();
        let top = &objects[..objects.len().min(self.relation_objects)];
        for (i, a) in top.iter().enumerate() {
            for b in &top[i + 1..] {
                if let (Some(da), Some(db)) = (a.dot, b.dot) {
                    relations.push(Relation {
                        subject: format!("{} {da}", a.name),
                        relation: dot_relation(da, db).to_string(),
                        object: format!("{} {db}", b.name),
                    });
                }
            }
        }
        let mut distinct: Vec<&str> = Vec::new();
        for o in &objects {
            if !distinct.contains(&o.name.as_str()) {
                distinct.push(&o.name);
            }
        }
        // the annotated room when it is a room type; else (none, or HM3D's `region N`) the
        // room the objects in view suggest
        let room_type = gt
            .room
            .as_deref()
            .and_then(room_type)
            .or_else(|| infer_room(&distinct).map(String::from))
            .unwrap_or_else(|| "unknown".into());
        let target_visible = distinct.contains(&target_c.as_str());
        let target_likelihood = if target_visible {
            1.0
        } else {
            let room_prior = if room_type == "unknown" {
                0.0
            } else {
                co_occurrence(&target_c, &room_type)
            };
            let object_prior = distinct
                .iter()
                .map(|o| co_occurrence(&target_c, o))
                .fold(0.0f32, f32::max)
                * OBJECT_PRIOR_WEIGHT;
            room_prior.max(object_prior).min(NOT_VISIBLE_MAX)
        };
        let openness = (gt.open_depth_m / OPEN_FULL_M).clamp(0.0, 1.0);
        let information_richness =
            ((distinct.len() as f32 * 0.1).min(0.7) + 0.3 * openness).clamp(0.0, 1.0);
        LocalDescription {
            direction,
            objects,
            relations,
            room_type,
            target_likelihood,
            information_richness,
            explorable: gt.open_depth_m > EXPLORABLE_MIN_M,
            walkable: gt
                .free_floor
                .iter()
                .filter(|f| f.distance_m >= WALKABLE_MIN_M && f.distance_m.is_finite())
                .max_by(|a, b| a.distance_m.total_cmp(&b.distance_m))
                .map(|f| f.dot),
            notes: Some(format!(
                "ground truth from the simulator (instance segmentation and depth); open depth {:.1} m{}",
                gt.open_depth_m,
                if target_visible { "; the target is visible" } else { "" }
            )),
        }
    }

    /// The global summary of the local descriptions: union of objects (first seen first), the
    /// majority room (ignoring "unknown"; ties go to the earlier view), a short description.
    pub fn global(&self, locals: &[LocalDescription]) -> GlobalSummary {
        let mut objects: Vec<String> = Vec::new();
        for l in locals {
            for o in &l.objects {
                if !objects.contains(&o.name) {
                    objects.push(o.name.clone());
                }
            }
        }
        let mut counts: Vec<(&str, usize)> = Vec::new();
        for l in locals.iter().filter(|l| l.room_type != "unknown") {
            match counts.iter_mut().find(|(r, _)| *r == l.room_type) {
                Some(c) => c.1 += 1,
                None => counts.push((&l.room_type, 1)),
            }
        }
        let mut room = "unknown";
        let mut best = 0;
        for (r, c) in counts {
            if c > best {
                room = r;
                best = c;
            }
        }
        let shown: Vec<&str> = objects.iter().take(8).map(String::as_str).collect();
        let description = if shown.is_empty() {
            format!("{room} with no notable objects (ground truth)")
        } else {
            format!("{room} with {} (ground truth)", shown.join(", "))
        };
        GlobalSummary {
            objects,
            room_type: room.to_string(),
            description,
            floor: None,
        }
    }
}

impl SceneParser for GroundTruthParser {
    fn name(&self) -> String {
        "ground-truth".into()
    }
    fn needs_ground_truth(&self) -> bool {
        true
    }

    fn parse(&self, input: &PanoramaInput) -> Result<ParsedPanorama, SceneParseError> {
        if input.views.is_empty() {
            return Err(SceneParseError::NoViews);
        }
        let mut locals = Vec::with_capacity(input.views.len());
        for v in &input.views {
            let gt = v
                .ground_truth
                .as_ref()
                .ok_or(SceneParseError::MissingGroundTruth {
                    direction: v.direction,
                })?;
            locals.push(self.local(v.direction, gt, &input.target));
        }
        let global = self.global(&locals);
        Ok(ParsedPanorama {
            locals,
            global: Some(global),
            unavailable: Vec::new(),
            source: ParserSource::GroundTruth,
            calls: Vec::new(),
            failures: Vec::new(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::answer::Distance;
    use crate::parser::ViewInput;
    use image::RgbImage;
    use std::sync::Arc;

    fn obj(id: u32, cat: &str, px: u32, c: (f32, f32), depth: f32) -> VisibleObject {
        VisibleObject {
            instance_id: id,
            category: cat.into(),
            pixel_count: px,
            centroid_px: c,
            bbox_px: [0, 0, 10, 10],
            min_depth_m: depth * 0.9,
            median_depth_m: depth,
            floor_px: None,
        }
    }

    fn gt(objects: Vec<VisibleObject>, room: Option<&str>, open: f32) -> GroundTruthView {
        GroundTruthView {
            objects,
            image_width: 640,
            image_height: 480,
            room: room.map(String::from),
            open_depth_m: open,
            free_floor: vec![],
        }
    }

    fn input(gts: Vec<GroundTruthView>, target: &str) -> PanoramaInput {
        let img = Arc::new(RgbImage::new(4, 4));
        PanoramaInput {
            views: gts
                .into_iter()
                .enumerate()
                .map(|(i, g)| ViewInput {
                    direction: i as u8 + 1,
                    angle_deg: i as f32 * 60.0,
                    rgb: img.clone(),
                    dots: img.clone(),
                    ground_truth: Some(g),
                })
                .collect(),
            target: target.into(),
        }
    }

    #[test]
    fn distances_and_thresholds() {
        assert_eq!(distance_of(1.49), Distance::Near);
        assert_eq!(distance_of(1.5), Distance::Mid);
        assert_eq!(distance_of(3.49), Distance::Mid);
        assert_eq!(distance_of(3.5), Distance::Far);
    }

    #[test]
    fn relations_from_dots() {
        let d = |r, c| Dot { row: r, col: c };
        assert_eq!(dot_relation(d(3, 1), d(3, 5)), "left of");
        assert_eq!(dot_relation(d(3, 6), d(2, 2)), "right of");
        assert_eq!(dot_relation(d(1, 3), d(5, 4)), "above");
        assert_eq!(dot_relation(d(6, 3), d(2, 3)), "below");
        assert_eq!(dot_relation(d(3, 3), d(4, 4)), "next to");
    }

    #[test]
    fn visible_target_and_objects() {
        let p = GroundTruthParser::default();
        let g = gt(
            vec![
                obj(7, "Couch", 5000, (100.0, 300.0), 1.2),
                obj(8, "tv_monitor", 3000, (500.0, 200.0), 4.0),
                obj(9, "plant", 10, (320.0, 240.0), 2.0),
            ],
            None,
            3.0,
        );
        let l = p.local(2, &g, "sofa");
        assert_eq!(l.direction, 2);
        assert_eq!(l.objects.len(), 2, "the 10-pixel plant is left out");
        assert_eq!(l.objects[0].name, "sofa");
        assert_eq!(l.objects[0].dot, Some(Dot { row: 4, col: 1 }));
        assert_eq!(l.objects[0].distance, Some(Distance::Near));
        assert_eq!(l.objects[1].name, "tv");
        assert_eq!(l.objects[1].dot, Some(Dot { row: 3, col: 5 }));
        assert_eq!(l.objects[1].distance, Some(Distance::Far));
        assert_eq!(
            l.relations,
            vec![Relation {
                subject: "sofa (4,1)".into(),
                relation: "left of".into(),
                object: "tv (3,5)".into()
            }]
        );
        assert_eq!(l.room_type, "living room");
        assert_eq!(l.target_likelihood, 1.0);
        assert!(l.explorable);
        assert!(l.notes.as_deref().unwrap().contains("ground truth"));
        assert!((l.information_richness - (0.2 + 0.3 * 0.6)).abs() < 1e-6);
    }

    #[test]
    fn priors_when_target_not_visible() {
        let p = GroundTruthParser::default();
        let lr = p.local(
            1,
            &gt(
                vec![obj(1, "tv", 500, (10.0, 10.0), 2.0)],
                Some("Living Room"),
                0.5,
            ),
            "sofa",
        );
        assert_eq!(lr.room_type, "living room");
        assert!(
            lr.target_likelihood > 0.8 && lr.target_likelihood <= 0.9,
            "{}",
            lr.target_likelihood
        );
        assert!(!lr.explorable);
        let kitchen = p.local(
            1,
            &gt(vec![obj(1, "fridge", 500, (10.0, 10.0), 2.0)], None, 4.0),
            "sofa",
        );
        assert_eq!(kitchen.room_type, "kitchen");
        assert!(
            kitchen.target_likelihood < 0.2,
            "{}",
            kitchen.target_likelihood
        );
        let empty = p.local(1, &gt(vec![], None, 0.2), "bed");
        assert_eq!(empty.room_type, "unknown");
        // HM3D's numbered regions are no room type: the room comes from what is in view, and
        // its prior with it (a nightstand in "region 4" is a bedroom's: a bed is likely near)
        let region = p.local(
            1,
            &gt(
                vec![obj(1, "bed", 500, (10.0, 10.0), 2.0)],
                Some("region 4"),
                2.0,
            ),
            "nightstand",
        );
        assert_eq!(region.room_type, "bedroom");
        let bare = p.local(1, &gt(vec![], Some("region 4"), 2.0), "bed");
        assert_eq!(bare.room_type, "unknown");
        assert_eq!(empty.target_likelihood, 0.0);
        assert!((empty.information_richness - 0.3 * 0.04).abs() < 1e-6);
    }

    #[test]
    fn parse_builds_global_summary() {
        let p = GroundTruthParser::default();
        let inp = input(
            vec![
                gt(
                    vec![obj(1, "sofa", 900, (100.0, 100.0), 2.0)],
                    Some("living room"),
                    3.0,
                ),
                gt(
                    vec![
                        obj(2, "tv", 900, (100.0, 100.0), 2.0),
                        obj(3, "couch", 100, (1.0, 1.0), 2.0),
                    ],
                    None,
                    3.0,
                ),
                gt(vec![obj(4, "bed", 900, (100.0, 100.0), 2.0)], None, 3.0),
                gt(vec![], None, 3.0),
            ],
            "bed",
        );
        let out = p.parse(&inp).unwrap();
        assert_eq!(out.source, ParserSource::GroundTruth);
        assert_eq!(out.locals.len(), 4);
        assert_eq!(
            out.locals.iter().map(|l| l.direction).collect::<Vec<_>>(),
            vec![1, 2, 3, 4]
        );
        assert_eq!(
            out.global.as_ref().unwrap().objects,
            vec!["sofa", "tv", "bed"]
        );
        assert_eq!(out.global.as_ref().unwrap().room_type, "living room");
        assert_eq!(
            out.global.as_ref().unwrap().description,
            "living room with sofa, tv, bed (ground truth)"
        );
        assert!(out.calls.is_empty());

        let mut missing = inp.clone();
        missing.views[2].ground_truth = None;
        let err = p.parse(&missing).unwrap_err();
        assert!(
            matches!(err, SceneParseError::MissingGroundTruth { direction: 3 }),
            "{err}"
        );
        assert!(matches!(
            p.parse(&PanoramaInput {
                views: vec![],
                target: "x".into()
            }),
            Err(SceneParseError::NoViews)
        ));
    }
}
