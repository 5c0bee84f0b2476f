//! Behaviour a user relies on: walls block, turning is exact, geodesics are right, SPL is right.

mod common;

use nalgebra::Point3;
use panonav_sim::house::{generate_house, HouseSpec};
use panonav_sim::scene::{Material, Primitive, Scene, SceneNode};
use panonav_sim::{Action, AgentState, Embodiment, Simulator, SuccessCriterion};
use std::sync::Arc;

fn house_sim(seed: u64, rooms: usize) -> Simulator {
    let scene = generate_house(&HouseSpec {
        seed,
        rooms,
        furniture_dir: None,
        relocate: None,
        storeys: 1,
    })
    .unwrap();
    Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, Some(0.0)).expect("simulator")
}

#[test]
fn no_pose_is_ever_inside_geometry_over_10000_random_actions() {
    let mut sim = house_sim(7, 4);
    let start = sim.sample_start(1, None, 0.0).unwrap();
    sim.reset(start, None).unwrap();
    let (moved, blocked) = common::random_walk(&mut sim, 42, 10_000);
    assert!(
        blocked > 100,
        "a random walk in a house must hit walls ({blocked})"
    );
    assert!(moved > 1000, "and must also move ({moved})");
}

#[test]
fn a_wall_blocks_move_ahead() {
    let mut sim = house_sim(3, 2);
    // the outer wall at z = 0: stand 0.3 m in front of it, facing it (-Z is yaw 0)
    let rooms = sim.scene.rooms.clone();
    let r = &rooms[0];
    let x = (r.bounds.min.x + r.bounds.max.x) / 2.0;
    let mut s = AgentState::new(Point3::new(x, 0.0, 0.05 + 0.18 + 0.2), 0.0);
    // find an x along the wall with free floor for 1.5 m into the room
    for dx in 0..60 {
        s.position.x = r.bounds.min.x + 0.4 + dx as f32 * 0.05;
        let clear_line = (0..30).all(|k| {
            let p = Point3::new(s.position.x, 0.0, s.position.z + k as f32 * 0.05);
            sim.grid.cell_of(&p).is_some_and(|c| sim.grid.free[c])
        });
        if clear_line && sim.reset(s, None).is_ok() {
            break;
        }
    }
    let before = *sim.state();
    let out = sim.step(Action::MoveAhead);
    assert!(
        out.collided,
        "moving 0.25 m into a wall 0.2 m away must be blocked"
    );
    assert_eq!(out.state.position, before.position);
    // turning around, the same move goes through
    sim.step(Action::TurnLeft);
    for _ in 0..5 {
        sim.step(Action::TurnLeft);
    }
    let out = sim.step(Action::MoveAhead);
    assert!(!out.collided);
    assert!((out.state.position.z - before.position.z - 0.25).abs() < 1e-4);
}

#[test]
fn turning_twelve_times_returns_to_the_start_heading() {
    let mut sim = house_sim(1, 1);
    let start = sim.sample_start(5, None, 0.0).unwrap();
    sim.reset(start, None).unwrap();
    let yaw0 = sim.state().yaw;
    for _ in 0..12 {
        sim.step(Action::TurnLeft);
    }
    assert!((sim.state().yaw - yaw0).abs() < 1e-4);
    for _ in 0..12 {
        sim.step(Action::TurnRight);
    }
    assert!((sim.state().yaw - yaw0).abs() < 1e-4);
    assert_eq!(sim.state().position, start.position);
}

/// An L-shaped corridor made of boxes: floor plus walls, 1 m wide.
fn l_corridor() -> Scene {
    let mut scene = Scene::default();
    scene.materials.push(Material::default());
    scene.nodes.push(SceneNode {
        name: "corridor".into(),
        parent: None,
        world_from_node: nalgebra::Matrix4::identity(),
    });
    scene.nodes.push(SceneNode {
        name: "sofa".into(),
        parent: None,
        world_from_node: nalgebra::Matrix4::identity(),
    });
    let add_box = |scene: &mut Scene, node: usize, min: [f32; 3], max: [f32; 3]| {
        let c = |i: usize| {
            Point3::new(
                if i & 1 == 0 { min[0] } else { max[0] },
                if i & 2 == 0 { min[1] } else { max[1] },
                if i & 4 == 0 { min[2] } else { max[2] },
            )
        };
        let quads = [
            [1, 3, 7, 5],
            [0, 4, 6, 2],
            [2, 6, 7, 3],
            [0, 1, 5, 4],
            [4, 5, 7, 6],
            [0, 2, 3, 1],
        ];
        let mut p = Primitive {
            material: Some(0),
            node,
            ..Default::default()
        };
        for q in quads {
            let b = p.positions.len() as u32;
            for i in q {
                p.positions.push(c(i));
                p.normals.push(nalgebra::Vector3::y());
            }
            p.indices
                .extend_from_slice(&[b, b + 1, b + 2, b, b + 2, b + 3]);
        }
        scene.primitives.push(p);
    };
    // floor 0..6 x 0..6 (top at y=0)
    add_box(&mut scene, 0, [-0.5, -0.1, -0.5], [6.5, 0.0, 6.5]);
    // corridor: leg A along +x at z in [0,1] from x=0..5, leg B along +z at x in [4,5] from z=0..5
    // block everything else with two big boxes: x in [0,4], z in [1,6] and the outer walls
    add_box(&mut scene, 0, [-0.1, 0.0, 1.0], [4.0, 2.0, 6.0]);
    add_box(&mut scene, 0, [-0.5, 0.0, -0.5], [6.5, 2.0, 0.0]); // wall z<0
    add_box(&mut scene, 0, [-0.5, 0.0, -0.5], [0.0, 2.0, 6.5]); // wall x<0
    add_box(&mut scene, 0, [5.0, 0.0, -0.5], [6.5, 2.0, 6.5]); // wall x>5
    add_box(&mut scene, 0, [3.9, 0.0, 6.0], [6.5, 2.0, 6.5]); // wall z>6
                                                              // the target: a small box at the end of leg B
    add_box(&mut scene, 1, [4.3, 0.0, 5.6], [4.7, 0.5, 5.95]);
    scene.primitive_object = vec![0, 0, 0, 0, 0, 0, 1];
    scene.objects.push(panonav_sim::ObjectInstance {
        id: 1,
        category: "sofa".into(),
        name: "sofa".into(),
        node: Some(1),
        bounds: scene.primitives[6].bounds(),
        room: None,
        raw_category: None,
        source_id: None,
    });
    scene
}

#[test]
fn geodesic_distance_matches_the_hand_computed_value_in_a_bent_corridor() {
    let e = Embodiment::default();
    let sim_scene = Arc::new(l_corridor());
    let mut sim = Simulator::new(sim_scene, e.clone(), 0.05, Some(0.0)).expect("simulator");
    let goal = sim.make_goal("sofa", SuccessCriterion::habitat()).unwrap();
    let start = AgentState::new(Point3::new(0.5, 0.0, 0.5), 0.0);
    sim.reset(start, Some(goal)).unwrap();
    // Hand computation. The agent centre keeps r = 0.18 m from walls, so the free space of leg A
    // is z in [0.18, 0.82] and the inner corner it must round is at (4.0 - 0.18... ) — the corner
    // of the block [0,4]x[1,6] inflated by r: the centre passes the point (4.18, 0.82).
    // The goal set is the view points: cells within 1.0 m of the box [4.3,4.7]x[5.6,5.95] that
    // see it (the whole end of the straight column does): its nearest edge z = 5.6 - 1.0 =
    // 4.6. Shortest path: start (0.5, 0.5) → corner (4.18, 0.82) → straight to the closest goal
    // point (4.3 .. 4.7 free x, z = 4.6). From the corner the straight line to (4.3, 4.6) stays
    // in the free column x in [4.18, 4.82].
    let d1 = ((4.18f32 - 0.5).powi(2) + (0.82f32 - 0.5).powi(2)).sqrt();
    let d2 = ((4.3f32 - 4.18).powi(2) + (4.6f32 - 0.82).powi(2)).sqrt();
    let hand = d1 + d2;
    let got = sim.geodesic_to_goal(&sim.state().position);
    assert!(
        (got - hand).abs() < 0.12,
        "geodesic {got:.3} m vs hand-computed {hand:.3} m (cell 0.05 m)"
    );
    // and it really is longer than the straight line through the wall
    assert!(got > 4.8);
}

#[test]
fn spl_is_one_for_the_shortest_path_and_lower_for_a_detour() {
    let e = Embodiment::default();
    let scene = Arc::new(l_corridor());
    let mut sim = Simulator::new(scene, e, 0.05, Some(0.0)).expect("simulator");
    let goal = sim.make_goal("sofa", SuccessCriterion::habitat()).unwrap();
    // start in leg B facing the goal (+Z is yaw 180°), 2.5 m before the goal region (the view
    // points from z = 4.6 on)
    let start = AgentState::new(Point3::new(4.5, 0.0, 2.1), std::f32::consts::PI);
    sim.reset(start, Some(goal.clone())).unwrap();
    let shortest = sim.metrics().shortest_path;
    while !sim.is_success_position(&sim.state().position) {
        assert!(!sim.step(Action::MoveAhead).collided);
    }
    sim.step(Action::Stop);
    let m = sim.metrics();
    assert!(m.success);
    assert!(
        m.spl > 0.9,
        "straight run: SPL {} (shortest {shortest}, walked {})",
        m.spl,
        m.path_length
    );
    // a detour: back and forth before going
    sim.reset(start, Some(goal)).unwrap();
    for _ in 0..6 {
        sim.step(Action::TurnLeft);
    }
    for _ in 0..4 {
        sim.step(Action::MoveAhead);
    }
    for _ in 0..6 {
        sim.step(Action::TurnLeft);
    }
    while !sim.is_success_position(&sim.state().position) {
        assert!(!sim.step(Action::MoveAhead).collided);
    }
    sim.step(Action::Stop);
    let d = sim.metrics();
    assert!(d.success);
    assert!(
        d.spl < m.spl - 0.2,
        "detour SPL {} vs straight {}",
        d.spl,
        m.spl
    );
    // not stopping is not a success
    sim.reset(start, Some(sim.goal().unwrap().clone())).unwrap();
    for _ in 0..20 {
        sim.step(Action::MoveAhead);
    }
    assert!(!sim.metrics().success);
}

#[test]
fn generated_houses_hold_the_six_objectnav_categories_and_are_connected() {
    let sim = house_sim(11, 5);
    let cats = sim.scene.categories();
    for c in ["sofa", "chair", "bed", "toilet", "tv", "plant"] {
        assert!(cats.contains(&c.to_string()), "house lacks {c}: {cats:?}");
    }
    // every floor-level cell (not furniture tops) is in one component: doors connect the rooms
    let (floor, in_main) = common::floor_connectivity(&sim);
    assert!(
        in_main as f32 > 0.97 * floor as f32,
        "rooms must be connected by doors: {in_main} of {floor}"
    );
    for c in ["sofa", "bed", "toilet", "tv", "plant", "chair"] {
        let g = sim.make_goal(c, SuccessCriterion::default()).unwrap();
        let s = sim.sample_start(3, Some(&g), 1.0).unwrap();
        assert!(
            g.field
                .at(sim.grid.cell_of(&s.position).unwrap())
                .is_finite(),
            "{c} unreachable"
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_house() {
    let a = generate_house(&HouseSpec {
        seed: 9,
        rooms: 4,
        furniture_dir: None,
        relocate: None,
        storeys: 1,
    })
    .unwrap();
    let b = generate_house(&HouseSpec {
        seed: 9,
        rooms: 4,
        furniture_dir: None,
        relocate: None,
        storeys: 1,
    })
    .unwrap();
    let c = generate_house(&HouseSpec {
        seed: 10,
        rooms: 4,
        furniture_dir: None,
        relocate: None,
        storeys: 1,
    })
    .unwrap();
    assert_eq!(a.objects, b.objects);
    assert_ne!(a.objects, c.objects);
}

#[test]
fn unknown_target_lists_the_scene_categories() {
    let sim = house_sim(2, 3);
    let err = sim
        .make_goal("grand piano", SuccessCriterion::default())
        .unwrap_err()
        .to_string();
    assert!(err.contains("grand piano") && err.contains("sofa"), "{err}");
    // synonyms work
    assert!(sim.make_goal("couch", SuccessCriterion::default()).is_ok());
}

#[test]
fn a_failed_start_sampling_names_the_actual_cause() {
    let sim = house_sim(3, 4);
    // the distance itself: the only case that says to lower it
    let g = sim.make_goal("sofa", SuccessCriterion::default()).unwrap();
    let e = sim
        .sample_start(0, Some(&g), 500.0)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("lower the minimum distance") && e.contains("the farthest is"),
        "{e}"
    );
    // NaN geometry in the goal's boxes
    let nan_box = panonav_sim::GoalObject {
        bounds: panonav_sim::scene::Aabb {
            min: Point3::new(f32::NAN, 0.0, f32::NAN),
            max: Point3::new(f32::NAN, 1.0, f32::NAN),
        },
        instance: None,
    };
    let bad = sim.goal_from("sofa", &[nan_box], &[], SuccessCriterion::default());
    let e = sim
        .sample_start(0, Some(&bad), 3.0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("non-finite coordinates"), "{e}");
    assert!(!e.contains("lower the minimum distance"), "{e}");
    // a NaN minimum distance
    let e = sim
        .sample_start(0, Some(&g), f32::NAN)
        .unwrap_err()
        .to_string();
    assert!(e.contains("minimum distance NaN"), "{e}");
}
