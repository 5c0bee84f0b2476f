//! Helpers shared by the simulator's integration tests.

pub mod boxes;
pub mod glb;

use std::path::{Path, PathBuf};

/// The project's `shared/` folder beside the checkout (read-only material: furniture, repro
/// files). A test that needs it fails loudly, naming the folder, when it is missing.
#[allow(dead_code)]
pub fn shared_dir(sub: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared")
        .join(sub);
    assert!(
        d.exists(),
        "{} is missing: this test needs the project's shared/ folder beside the checkout",
        d.display()
    );
    d
}
