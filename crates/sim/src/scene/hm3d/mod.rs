//! HM3D scenes as Habitat evaluates them, read without conversion: the scene dataset config
//! that covers a `.basis.glb` ([`config`]: Z-up frame, semantic file names), the
//! `<hash>.semantic.txt` descriptor ([`descriptor`]), raw categories mapped to ObjectNav's
//! ([`categories`], habitat-sim's table as data) and the semantic GLB's colours turned into
//! object instances and rooms of the render mesh ([`annotate`]).

pub mod annotate;
pub mod categories;
pub mod config;
pub mod descriptor;
pub mod export;

pub use annotate::{AnnotationStats, MATCH_RADIUS};
pub use categories::{map_category, mpcat40, MappedCategory};
pub use config::{find_stage_config, stage_config, ConfigError, StageConfig};
pub use descriptor::{parse_descriptor, read_descriptor, Annotation, Descriptor, DescriptorError};

use std::path::PathBuf;

/// Where a scene's semantic annotation came from and what it gave.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SemanticsInfo {
    /// The scene dataset config that named the files.
    pub config: PathBuf,
    pub descriptor: PathBuf,
    pub semantic_mesh: PathBuf,
    /// Instances in the descriptor.
    pub annotated_instances: usize,
    /// Distinct raw categories in the descriptor, sorted.
    pub raw_categories: Vec<String>,
    pub stats: AnnotationStats,
}
