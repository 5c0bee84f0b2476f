//! Where the navigable surface comes from: `--navmesh auto|build|FILE`.

use crate::InvalidValue;
use std::path::{Path, PathBuf};

/// What the user asked for (`--navmesh`).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum NavMeshChoice {
    /// The scene's own navmesh when one lies beside it (habitat-sim's rule: `X.navmesh` for
    /// `X.glb`, so HM3D's `X.basis.navmesh` for `X.basis.glb`), else built from the scene.
    #[default]
    Auto,
    /// Always built from the scene's triangles (PanoNav's own heightfield of rays).
    Build,
    /// A Recast navmesh of the scene's triangles, built at load as habitat-sim builds one
    /// ([`super::build_recast`], Habitat's settings for the agent's body), and its polygons.
    Recast,
    /// This file (an error if it cannot be read).
    File(PathBuf),
}

impl std::str::FromStr for NavMeshChoice {
    type Err = InvalidValue;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "auto" => Ok(Self::Auto),
            "build" => Ok(Self::Build),
            "recast" => Ok(Self::Recast),
            "" => Err(InvalidValue(
                "--navmesh needs a value: auto (the scene's .navmesh if present, else built), \
                 build, recast, or a .navmesh file"
                    .into(),
            )),
            path => Ok(Self::File(PathBuf::from(path))),
        }
    }
}

impl std::fmt::Display for NavMeshChoice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Auto => f.write_str("auto"),
            Self::Build => f.write_str("build"),
            Self::Recast => f.write_str("recast"),
            Self::File(p) => write!(f, "{}", p.display()),
        }
    }
}

impl NavMeshChoice {
    /// The navmesh file to read for `scene`, if any: the given file, or under `auto` the
    /// scene's own when it exists.
    pub fn file_for(&self, scene: &Path) -> Option<PathBuf> {
        match self {
            Self::Auto => Some(beside(scene)).filter(|p| p.is_file()),
            Self::Build | Self::Recast => None,
            Self::File(p) => Some(p.clone()),
        }
    }
}

/// The navmesh habitat-sim looks for beside `scene` (`X.navmesh` for `X.glb`).
pub fn beside(scene: &Path) -> PathBuf {
    scene.with_extension("navmesh")
}

/// What the surface of a simulator was made from, as headers, records and summaries print it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum NavMeshOrigin {
    /// Built from the scene's triangles (Recast-like heightfield, [`crate::NavGrid::build`]).
    Built,
    /// A Recast navmesh built from the scene at load (`--navmesh recast`), rasterised.
    Recast {
        /// Walkable polygons built.
        polygons: usize,
    },
    /// Rasterised from a `.navmesh` file's polygons.
    File {
        /// The file's name (not its directory: records stay free of machine paths).
        file: String,
        /// Walkable polygons read.
        polygons: usize,
        /// The agent it was built for (height, radius, climb; m), as the file says.
        agent: Option<[f32; 3]>,
    },
}

impl std::fmt::Display for NavMeshOrigin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Built => f.write_str("built from the scene"),
            Self::Recast { polygons } => {
                write!(
                    f,
                    "a Recast navmesh of the scene, built at load ({polygons} polygons)"
                )
            }
            Self::File {
                file,
                polygons,
                agent,
            } => {
                write!(f, "{file} ({polygons} polygons")?;
                if let Some([h, r, c]) = agent {
                    write!(
                        f,
                        "; built for height {h:.2} m, radius {r:.2} m, climb {c:.2} m"
                    )?;
                }
                f.write_str(")")
            }
        }
    }
}

impl NavMeshChoice {
    /// The navmesh this choice gives for `scene` (read from `path`; `None`: the bundled house):
    /// [`NavMeshChoice::load`], or for `recast` the scene's Recast build for the body `e`.
    pub fn surface(
        &self,
        scene: &crate::Scene,
        path: Option<&Path>,
        e: &crate::Embodiment,
        max_bytes: u64,
    ) -> Result<Option<(super::NavMesh, NavMeshOrigin)>, super::NavMeshError> {
        if *self != Self::Recast {
            return self.load(path, max_bytes);
        }
        let mesh = super::build_recast(scene, &super::NavMeshSettings::for_body(e))?;
        let polygons = mesh.walkable_polys();
        Ok(Some((mesh, NavMeshOrigin::Recast { polygons })))
    }

    /// The navmesh this choice gives for `scene` (`None`: the bundled house), read and parsed,
    /// with what headers and records call it; `None` when the surface is to be built.
    pub fn load(
        &self,
        scene: Option<&Path>,
        max_bytes: u64,
    ) -> Result<Option<(super::NavMesh, NavMeshOrigin)>, super::NavMeshError> {
        let file = match (self, scene) {
            (Self::File(p), _) => p.clone(),
            (Self::Auto, Some(s)) => match self.file_for(s) {
                Some(p) => p,
                None => return Ok(None),
            },
            _ => return Ok(None),
        };
        let mesh = super::read_navmesh(&file, max_bytes)?;
        let origin = NavMeshOrigin::File {
            file: file
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            polygons: mesh.walkable_polys(),
            agent: mesh.agent().map(|(h, r, c)| [h, r, c]),
        };
        Ok(Some((mesh, origin)))
    }
}
