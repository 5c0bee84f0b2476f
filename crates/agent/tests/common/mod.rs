//! Helpers shared by the agent's integration tests.
#![allow(dead_code)]

pub mod live;

/// Gives the process a private 0700 XDG_RUNTIME_DIR when it has none (Mesa warns without one).
pub fn xdg() {
    panonav_sim::render::ensure_runtime_dir();
}
