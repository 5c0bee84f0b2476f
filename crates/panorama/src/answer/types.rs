//! The typed answers: [`LocalDescription`] (Local Directional Parsing), [`GlobalSummary`]
//! (Global Panoramic Summary) and [`Decision`] (the decision LLM's output `r_t`).
//!
//! Their serde form is the published schema (see `schema.rs`); the forgiving reader of model
//! output is `parse.rs`.

use crate::direction::Direction;
use crate::dots::DotGrid;
use serde::{Deserialize, Serialize};
use std::fmt;

/// A SCAFFOLD dot coordinate, 1-based, row 1 at the top; serialised as `[row, col]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(from = "(u8, u8)", into = "(u8, u8)")]
pub struct Dot {
    pub row: u8,
    pub col: u8,
}

impl From<(u8, u8)> for Dot {
    fn from((row, col): (u8, u8)) -> Self {
        Dot { row, col }
    }
}

impl From<Dot> for (u8, u8) {
    fn from(d: Dot) -> Self {
        (d.row, d.col)
    }
}

impl fmt::Display for Dot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({},{})", self.row, self.col)
    }
}

impl Dot {
    /// The dot moved onto the grid (rows and columns clamped to 1..=n).
    pub fn clamped(self, grid: DotGrid) -> Dot {
        Dot {
            row: self.row.clamp(1, grid.rows),
            col: self.col.clamp(1, grid.cols),
        }
    }
}

/// Coarse distance of an object from the camera.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Distance {
    Near,
    Mid,
    Far,
}

/// Objects nearer than this (median depth, metres) are "near".
pub const NEAR_MAX_M: f32 = 1.5;
/// Objects nearer than this (and not near) are "mid"; farther ones are "far".
pub const MID_MAX_M: f32 = 3.5;

/// Distance class of a depth in metres.
pub fn distance_of(depth_m: f32) -> Distance {
    if depth_m < NEAR_MAX_M {
        Distance::Near
    } else if depth_m < MID_MAX_M {
        Distance::Mid
    } else {
        Distance::Far
    }
}

impl Distance {
    pub fn as_str(self) -> &'static str {
        match self {
            Distance::Near => "near",
            Distance::Mid => "mid",
            Distance::Far => "far",
        }
    }
}

/// One object seen in a view.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalObject {
    pub name: String,
    /// Nearest dot; `None` when the model named the object without a coordinate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dot: Option<Dot>,
    /// `None` when the model gave no distance.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance: Option<Distance>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confidence: Option<f32>,
    /// The image point (pixels, x right, y down) where the object meets the floor: the bottom
    /// centre of its image box. Only a parser that grounds objects to pixels fills it (the
    /// ground truth, from the instance pass); a dot-only answer leaves it out and the
    /// controller falls back to the dot and the distance class.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor_px: Option<[f32; 2]>,
}

/// A spatial relation "subject relation object", e.g. "chair" "left of" "table". The relation
/// is free text and may name dot coordinates.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Relation {
    pub subject: String,
    pub relation: String,
    pub object: String,
}

/// The Local Directional Parsing of one view (`ld_t^i`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LocalDescription {
    /// Direction number 1..=6 of the view (set by the caller from the request; 0 = unknown).
    #[serde(default)]
    pub direction: u8,
    #[serde(default)]
    pub objects: Vec<LocalObject>,
    #[serde(default)]
    pub relations: Vec<Relation>,
    pub room_type: String,
    /// How likely the target is found by going this way, 0..=1.
    pub target_likelihood: f32,
    /// How much there is to learn by going this way, 0..=1.
    pub information_richness: f32,
    /// Whether the direction is open and can be explored.
    pub explorable: bool,
    /// The dot on free floor farthest from the camera: where walking this way leads (the
    /// controller projects it onto the floor). `None` when no free floor is visible.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walkable: Option<Dot>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub notes: Option<String>,
}

impl LocalDescription {
    /// The direction, when `direction` is a valid number.
    pub fn direction(&self) -> Option<Direction> {
        Direction::new(self.direction).ok()
    }

    /// Clamps probabilities into [0, 1] (NaN becomes 0) and dots onto `grid`.
    pub fn sanitise(&mut self, grid: DotGrid) {
        self.target_likelihood = unit(self.target_likelihood);
        self.information_richness = unit(self.information_richness);
        for o in &mut self.objects {
            o.dot = o.dot.map(|d| d.clamped(grid));
            o.confidence = o.confidence.map(unit);
            o.floor_px = o.floor_px.filter(|p| p.iter().all(|v| v.is_finite()));
        }
        self.walkable = self.walkable.map(|d| d.clamped(grid));
    }

    /// A compact text form for the decision prompt, one view per paragraph.
    pub fn describe(&self) -> String {
        let head = match self.direction() {
            Some(d) => capitalise(&d.label()),
            None => "Unknown direction".to_string(),
        };
        let objects = if self.objects.is_empty() {
            "none".to_string()
        } else {
            self.objects
                .iter()
                .map(|o| {
                    let mut s = o.name.clone();
                    if let Some(d) = o.dot {
                        s.push_str(&format!(" at dot {d}"));
                    }
                    if let Some(d) = o.distance {
                        s.push_str(&format!(", {}", d.as_str()));
                    }
                    s
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        let mut out = format!(
            "{head}: room type: {}. Objects: {objects}.",
            if self.room_type.is_empty() {
                "unknown"
            } else {
                &self.room_type
            }
        );
        if !self.relations.is_empty() {
            let rel = self
                .relations
                .iter()
                .map(|r| {
                    format!("{} {} {}", r.subject, r.relation, r.object)
                        .trim()
                        .to_string()
                })
                .collect::<Vec<_>>()
                .join("; ");
            out.push_str(&format!(" Relations: {rel}."));
        }
        out.push_str(&format!(
            " Target likelihood: {:.2}. Information richness: {:.2}. Explorable: {}.",
            self.target_likelihood,
            self.information_richness,
            if self.explorable { "yes" } else { "no" }
        ));
        if let Some(w) = self.walkable {
            out.push_str(&format!(" Free floor reaches dot {w}."));
        }
        if let Some(n) = self.notes.as_deref().filter(|n| !n.trim().is_empty()) {
            out.push_str(&format!(" Notes: {}", n.trim()));
        }
        out
    }
}

/// The Global Panoramic Summary of one step (`gs_t`); also the memory entry of the paper.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GlobalSummary {
    #[serde(default)]
    pub objects: Vec<String>,
    pub room_type: String,
    pub description: String,
    /// The floor the summary was made on, counted from the episode's start floor (0), up
    /// positive: set by the agent when the summary enters its memory (no model gives it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub floor: Option<i32>,
}

impl fmt::Display for GlobalSummary {
    /// "living room with sofa, tv (room: living room; objects: sofa, tv, plant)", with
    /// "floor 1; " before the room when the floor is known and not the start's.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} (", self.description.trim())?;
        if let Some(n) = self.floor.filter(|&n| n != 0) {
            write!(f, "floor {n:+}; ")?;
        }
        write!(f, "room: {}; objects: ", self.room_type)?;
        if self.objects.is_empty() {
            f.write_str("none")?;
        } else {
            f.write_str(&self.objects.join(", "))?;
        }
        f.write_str(")")
    }
}

/// The decision `r_t`: the direction to go and whether the target has been found.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Decision {
    pub direction: u8,
    #[serde(default)]
    pub found: bool,
    #[serde(default)]
    pub reason: String,
}

impl Decision {
    /// Checks that `direction` is one of the directions offered (e.g. `[1, 2, 3, 4, 5, 6]`, or
    /// `[6, 1, 2]` for the 3-view set). The message tells the model what to fix.
    pub fn validate(&self, allowed: &[u8]) -> Result<(), super::problem::AnswerProblem> {
        if allowed.contains(&self.direction) {
            Ok(())
        } else {
            let list = allowed
                .iter()
                .map(|d| d.to_string())
                .collect::<Vec<_>>()
                .join(", ");
            Err(super::problem::AnswerProblem(format!(
                "direction {} is not one of the offered directions {list}; answer with one of them",
                self.direction
            )))
        }
    }

    pub fn direction(&self) -> Option<Direction> {
        Direction::new(self.direction).ok()
    }
}

fn unit(x: f32) -> f32 {
    if x.is_nan() {
        0.0
    } else {
        x.clamp(0.0, 1.0)
    }
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}
