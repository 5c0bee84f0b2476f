//! Helpers shared by the binary's end-to-end tests (`tests/cli.rs`, `tests/signals.rs`).
#![allow(dead_code)]

use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// The built `panonav` binary, with a private XDG_RUNTIME_DIR (Mesa warns without one).
pub fn panonav() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_panonav"));
    let xdg = std::env::temp_dir().join("panonav-test-xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    c.env("XDG_RUNTIME_DIR", xdg);
    c
}

/// Polls `ready` every 20 ms; fails if the child exits first or `limit` passes.
pub fn wait_until(child: &mut Child, limit: Duration, what: &str, ready: impl Fn() -> bool) {
    let t0 = Instant::now();
    while !ready() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("panonav exited ({status}) before {what}");
        }
        assert!(t0.elapsed() < limit, "no {what} within {limit:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}
