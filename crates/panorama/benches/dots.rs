//! Benchmark: SCAFFOLD dot-matrix generation for one panorama of six 640x480 views.
//!
//! Goal: under 10 ms in total for the six views (a step's image preparation must be negligible
//! next to a model call). Run with `cargo bench -p panonav-panorama --bench dots`.

use image::{Rgb, RgbImage};
use panonav_panorama::{draw_dot_matrix, DotGrid};
use std::time::Instant;

const GOAL_MS: f64 = 10.0;
const RUNS: usize = 20;

fn main() {
    // Six different textured views, so the colour rule sees both bright and dark pixels.
    let views: Vec<RgbImage> = (0..6u32)
        .map(|v| {
            RgbImage::from_fn(640, 480, |x, y| {
                let t = ((x * 3 + y * 5 + v * 97) % 256) as u8;
                Rgb([t, t.wrapping_mul(3), 255 - t])
            })
        })
        .collect();
    let grid = DotGrid::default();
    // Warm-up: fills the label cache, as the first step of an episode does.
    for v in &views {
        std::hint::black_box(draw_dot_matrix(v, grid));
    }
    let mut times = Vec::with_capacity(RUNS);
    for _ in 0..RUNS {
        let t0 = Instant::now();
        for v in &views {
            std::hint::black_box(draw_dot_matrix(std::hint::black_box(v), grid));
        }
        times.push(t0.elapsed().as_secs_f64() * 1e3);
    }
    times.sort_by(|a, b| a.total_cmp(b));
    let median = times[RUNS / 2];
    let cold = {
        let t0 = Instant::now();
        let img = RgbImage::from_pixel(641, 480, Rgb([200, 200, 200]));
        std::hint::black_box(draw_dot_matrix(&img, grid));
        t0.elapsed().as_secs_f64() * 1e3
    };
    println!("dot matrix, six 640x480 views, 6x6 dots, median of {RUNS} runs:");
    println!(
        "  {median:.3} ms per panorama (min {:.3}, max {:.3})   goal < {GOAL_MS} ms: {}",
        times[0],
        times[RUNS - 1],
        if median < GOAL_MS { "met" } else { "MISSED" }
    );
    println!("  first image of a new size (labels rasterised, cache cold): {cold:.3} ms");
}
