//! Draws the SCAFFOLD dot matrix over an image.
//!
//! Usage: `cargo run -p panonav-panorama --example dots -- in.png out.png [ROWSxCOLS]`

use panonav_panorama::{draw_dot_matrix, DotGrid};
use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.len() < 2 || args.len() > 3 {
        eprintln!("usage: dots IN.png OUT.png [ROWSxCOLS, default 6x6]");
        return ExitCode::from(2);
    }
    let grid = match args.get(2).map(|s| s.parse::<DotGrid>()).transpose() {
        Ok(g) => g.unwrap_or_default(),
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let img = match image::open(&args[0]) {
        Ok(i) => i.to_rgb8(),
        Err(e) => {
            eprintln!("cannot read {}: {e}; give a PNG or JPEG file", args[0]);
            return ExitCode::FAILURE;
        }
    };
    let out = draw_dot_matrix(&img, grid);
    if let Err(e) = out.save(&args[1]) {
        eprintln!(
            "cannot write {}: {e}; check the folder exists and the name ends in .png or .jpg",
            args[1]
        );
        return ExitCode::FAILURE;
    }
    println!(
        "wrote {} ({}x{}, {grid} dots)",
        args[1],
        out.width(),
        out.height()
    );
    ExitCode::SUCCESS
}
