//! The navigable surface's roof rule: the top of a ceiling is no floor, but a scene that is one
//! open floor (nothing above it, nothing else to walk on) keeps it.

mod common;

use common::boxes::BoxScene;
use panonav_sim::{Embodiment, Simulator};
use std::sync::Arc;

fn area(scene: panonav_sim::Scene) -> (f32, usize) {
    let sim = Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, Some(0.0)).unwrap();
    (sim.grid.largest_area(), sim.grid.levels().len())
}

#[test]
fn a_plain_open_floor_is_navigable() {
    // a 6 m x 6 m slab and nothing else: its top is the scene's top and open to the sky
    let (a, levels) = area(
        BoxScene::new()
            .wall([0.0, -0.1, 0.0], [6.0, 0.0, 6.0])
            .build(),
    );
    assert!(a > 25.0, "{a} m²");
    assert_eq!(levels, 1);
}

#[test]
fn the_top_of_a_ceiling_is_no_floor() {
    // the same slab in a closed room 2.5 m high: only the floor inside is navigable
    let scene = BoxScene::new()
        .wall([0.0, -0.1, 0.0], [6.0, 0.0, 6.0])
        .wall([0.0, 2.5, 0.0], [6.0, 2.6, 6.0]) // the ceiling slab, the scene's top
        .wall([0.0, 0.0, 0.0], [0.1, 2.5, 6.0])
        .wall([5.9, 0.0, 0.0], [6.0, 2.5, 6.0])
        .wall([0.0, 0.0, 0.0], [6.0, 2.5, 0.1])
        .wall([0.0, 0.0, 5.9], [6.0, 2.5, 6.0])
        .build();
    let sim = Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, Some(0.0)).unwrap();
    assert!(sim.grid.largest_area() > 20.0);
    assert!(
        sim.grid.ground.iter().all(|&y| y.abs() < 0.01),
        "a span above the floor"
    );
    assert_eq!(sim.grid.levels().len(), 1);
}
