//! The frame a scene file is written in.

/// Which axis of the file points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum UpAxis {
    /// glTF's convention.
    #[default]
    Y,
    /// Z-up files (many CAD and robotics exports): rotated so that +Z becomes +Y.
    Z,
}

impl UpAxis {
    /// `Z` for a Z-up file (a `--z-up` flag, an episode's `z_up`), else `Y`.
    pub fn of(z_up: bool) -> Self {
        if z_up {
            Self::Z
        } else {
            Self::Y
        }
    }
}
