//! The log output of `panonav` (tracing-subscriber).

/// Log output on stderr: RUST_LOG when set, else warnings of PanoNav's crates (errors only with
/// `-q`), and with `-v` their info and the dependencies' warnings (wgpu, naga, ureq, rustls,
/// mcap log through `log`, which the subscriber takes too), `-vv` debug.
pub fn init(verbose: u8, quiet: bool) {
    use tracing_subscriber::EnvFilter;
    const OURS: [&str; 5] = [
        "panonav",
        "panonav_agent",
        "panonav_sim",
        "panonav_panorama",
        "panonav_memory",
    ];
    let (ours, deps) = match (quiet, verbose) {
        (true, 0) => ("error", "off"),
        (_, 0) => ("warn", "off"),
        (_, 1) => ("info", "warn"),
        (_, 2) => ("debug", "info"),
        _ => ("trace", "debug"),
    };
    let default = std::iter::once(deps.to_string())
        .chain(OURS.iter().map(|c| format!("{c}={ours}")))
        .collect::<Vec<_>>()
        .join(",");
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(default));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_target(verbose >= 2)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .without_time()
        .try_init();
}
