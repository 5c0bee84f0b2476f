//! Helpers shared by the simulator's integration tests.

pub mod boxes;
pub mod glb;

use panonav_sim::{Action, Simulator};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// The navigable cells at floor level (ground within 5 cm of 0, not furniture tops) and how
/// many of them lie in the grid's largest component (rooms joined by their doors).
#[allow(dead_code)]
pub fn floor_connectivity(sim: &Simulator) -> (usize, usize) {
    let g = &sim.grid;
    let floor: Vec<usize> = (0..g.free.len())
        .filter(|&c| g.free[c] && g.ground[c].abs() < 0.05)
        .collect();
    let main = g.components_by_size()[0].0;
    let in_main = floor.iter().filter(|&&c| g.component[c] == main).count();
    (floor.len(), in_main)
}

/// `steps` random actions from the simulator's pose (6 in 10 MoveAhead, the rest turns, from a
/// ChaCha8 stream seeded with `seed`), asserting after each that the body is not inside
/// geometry; the MoveAheads that moved and that were blocked.
#[allow(dead_code)]
pub fn random_walk(sim: &mut Simulator, seed: u64, steps: usize) -> (usize, usize) {
    let e = sim.embodiment.clone();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut moved, mut blocked) = (0, 0);
    for i in 0..steps {
        let a = match rng.random_range(0..10) {
            0..=5 => Action::MoveAhead,
            6 | 7 => Action::TurnLeft,
            _ => Action::TurnRight,
        };
        let out = sim.step(a);
        assert!(
            sim.world.body_is_clear(&out.state.position, &e),
            "step {i}: inside geometry at {:?}",
            out.state.position
        );
        if a == Action::MoveAhead {
            if out.collided {
                blocked += 1;
            } else {
                moved += 1;
            }
        }
    }
    (moved, blocked)
}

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
