//! Helpers shared by the binary's end-to-end tests (`tests/cli.rs`, `tests/signals.rs`,
//! `tests/live_viewers.rs`).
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

/// Reads `child`'s stderr on a thread; the lines so far.
pub fn stderr_lines(
    child: &mut std::process::Child,
) -> std::sync::Arc<std::sync::Mutex<Vec<String>>> {
    use std::io::BufRead;
    let lines = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let err = child.stderr.take().unwrap();
    let l = lines.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(err).lines().map_while(Result::ok) {
            l.lock().unwrap().push(line);
        }
    });
    lines
}

/// The address a `--live` child prints on stderr ("live     ws://ADDR ...").
pub fn live_address(
    child: &mut std::process::Child,
    lines: &std::sync::Mutex<Vec<String>>,
) -> std::net::SocketAddr {
    let addr = |l: &Vec<String>| {
        l.iter().find_map(|s| {
            let rest = s.strip_prefix("live     ws://")?;
            rest.split_whitespace()
                .next()?
                .parse::<std::net::SocketAddr>()
                .ok()
        })
    };
    wait_until(
        child,
        std::time::Duration::from_secs(60),
        "the live address",
        || addr(&lines.lock().unwrap()).is_some(),
    );
    let a = addr(&lines.lock().unwrap()).unwrap();
    a
}
