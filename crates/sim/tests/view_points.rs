//! The goal region is Habitat's: view points are navigable places within 1.0 m of the object
//! that see it and stand on its storey. A point behind the wall the object stands against, or
//! on the floor under it, is no goal: its distance to goal is positive and a Stop there fails.

mod common;

use common::boxes::BoxScene;
use nalgebra::Point3;
use panonav_sim::{
    Action, AgentState, Embodiment, GoalObject, NavError, Simulator, SuccessCriterion,
    ViewPointSource,
};
use std::sync::Arc;

/// Two rooms, 3 m x 4 m each, split by a wall at x = 3.0..3.1 with a door at z = 3.0..4.0; a
/// tv stand against the wall on the left room's side.
fn two_rooms() -> Simulator {
    let scene = BoxScene::new()
        .wall([-0.5, -0.1, -0.5], [6.5, 0.0, 4.5]) // floor
        .wall([-0.5, 0.0, -0.5], [6.5, 2.5, 0.0])
        .wall([-0.5, 0.0, 4.0], [6.5, 2.5, 4.5])
        .wall([-0.5, 0.0, -0.5], [0.0, 2.5, 4.5])
        .wall([6.0, 0.0, -0.5], [6.5, 2.5, 4.5])
        .wall([3.0, 0.0, 0.0], [3.1, 2.5, 3.0]) // the shared wall, door above z = 3
        .object("tv", [2.4, 0.0, 1.5], [3.0, 1.0, 2.5])
        .build();
    Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, Some(0.0)).unwrap()
}

/// Resets at `p` facing -Z, calls Stop there, and returns whether that succeeded.
fn stop_at(sim: &mut Simulator, p: Point3<f32>, criterion: SuccessCriterion, target: &str) -> bool {
    let goal = sim.make_goal(target, criterion).unwrap();
    sim.reset(AgentState::new(p, 0.0), Some(goal)).unwrap();
    sim.step(Action::Stop);
    sim.metrics().success
}

#[test]
fn a_point_behind_the_wall_the_object_stands_against_is_no_goal() {
    let mut sim = two_rooms();
    let behind = Point3::new(3.5, 0.0, 2.0);
    let front = Point3::new(2.0, 0.0, 2.0);
    let tv = sim.scene.objects[0].bounds;
    // the case of the issue: within 1.0 m of the box horizontally, on the wall's far side
    assert!(tv.horizontal_distance(&behind) < 1.0);
    let goal = sim.make_goal("tv", SuccessCriterion::habitat()).unwrap();
    assert_eq!(goal.view_point_source, ViewPointSource::Computed);
    assert!(goal.view_points.len() > 100, "{}", goal.view_points.len());
    // no view point lies behind the wall (the door's opening, z > 2.9, may see past its end)
    let behind_wall: Vec<_> = goal
        .view_points
        .iter()
        .filter(|v| v.x > 3.0 && v.z < 2.9)
        .collect();
    assert!(behind_wall.is_empty(), "{behind_wall:?}");
    sim.reset(AgentState::new(behind, 0.0), Some(goal.clone()))
        .unwrap();
    // the way round leads to the door, from whose opening the tv is in view: over PixNav's
    // 1.0 m (the old horizontal rule made it 0)
    let d = sim.geodesic_to_goal(&behind);
    assert!(d > 1.0, "distance to goal behind the wall {d}");
    // a Stop there fails under both protocols; in front of the tv it succeeds under Habitat's
    assert!(!stop_at(
        &mut sim,
        behind,
        SuccessCriterion::habitat(),
        "tv"
    ));
    assert!(!stop_at(&mut sim, behind, SuccessCriterion::pixnav(), "tv"));
    assert!(stop_at(&mut sim, front, SuccessCriterion::habitat(), "tv"));
    // measured to the view point itself, the centre of the cell (2.025, 2.025): not zeroed
    let d = sim.geodesic_to_goal(&front);
    assert!((d - 0.025 * 2f32.sqrt()).abs() < 1e-4, "{d}");
    let m = sim.metrics();
    assert_eq!(m.distance_to_goal, d);
    assert!(
        (m.distance_to_object - 0.4).abs() < 1e-4,
        "{}",
        m.distance_to_object
    );
}

#[test]
fn an_object_known_only_by_its_box_gets_the_same_region() {
    let sim = two_rooms();
    let tv = sim.scene.objects[0].bounds;
    let with_triangles = sim.view_point_cells(&GoalObject {
        bounds: tv,
        instance: Some(1),
    });
    let box_only = sim.view_point_cells(&GoalObject {
        bounds: tv,
        instance: None,
    });
    assert_eq!(with_triangles, box_only);
    let behind = sim.grid.cell_of(&Point3::new(3.5, 0.0, 2.0)).unwrap();
    assert!(!box_only.contains(&behind));
}

/// Two storeys 10 m x 4 m: a slab at y = 2.8..3.0 over the whole ground floor, no stairs; a bed
/// on each floor at opposite ends, a toilet upstairs only.
fn two_storeys(floor_y: f32) -> Simulator {
    let scene = BoxScene::new()
        .wall([-0.5, -0.1, -0.5], [10.5, 0.0, 4.5]) // ground floor
        .wall([-0.5, 2.8, -0.5], [10.5, 3.0, 4.5]) // the upper floor's slab
        .wall([-0.5, 0.0, -0.5], [10.5, 6.0, 0.0])
        .wall([-0.5, 0.0, 4.0], [10.5, 6.0, 4.5])
        .wall([-0.5, 0.0, -0.5], [0.0, 6.0, 4.5])
        .wall([10.0, 0.0, -0.5], [10.5, 6.0, 4.5])
        .object("bed", [1.0, 3.0, 1.0], [3.0, 3.6, 2.0]) // upstairs
        .object("bed", [8.0, 0.0, 1.0], [9.5, 0.6, 2.0]) // downstairs
        .object("toilet", [5.0, 3.0, 3.0], [5.5, 3.4, 3.5]) // upstairs
        .build();
    Simulator::new(Arc::new(scene), Embodiment::default(), 0.05, Some(floor_y)).unwrap()
}

#[test]
fn each_storey_sees_its_own_bed_and_the_floor_under_a_bed_is_no_goal() {
    let mut sim = two_storeys(0.0);
    let goal = sim.make_goal("bed", SuccessCriterion::pixnav()).unwrap();
    // both beds have view points, each on its own storey (Habitat's goal region spans storeys)
    let down = |v: &&Point3<f32>| v.y.abs() < 0.01;
    let up = |v: &&Point3<f32>| (v.y - 3.0).abs() < 0.01;
    assert!(goal.view_points.iter().filter(down).all(|v| v.x > 6.9));
    assert!(goal.view_points.iter().filter(up).all(|v| v.x < 4.1));
    assert!(goal.view_points.iter().any(|v| down(&v)) && goal.view_points.iter().any(|v| up(&v)));
    assert!(goal.view_points.iter().all(|v| down(&v) || up(&v)));
    // under the bed upstairs: inside its footprint, yet metres from the goal; a Stop fails
    let under = Point3::new(2.0, 0.0, 1.5);
    assert_eq!(sim.scene.objects[0].bounds.horizontal_distance(&under), 0.0);
    assert!(!stop_at(&mut sim, under, SuccessCriterion::pixnav(), "bed"));
    assert!(sim.metrics().distance_to_goal > 4.0);
    // an object only upstairs, and no stairs: its view points are upstairs, out of reach
    let toilet = sim.make_goal("toilet", SuccessCriterion::pixnav()).unwrap();
    assert!(!toilet.view_points.is_empty());
    assert!(toilet.view_points.iter().all(|v| up(&v)));
    let e = sim
        .reset(AgentState::new(under, 0.0), Some(toilet))
        .unwrap_err();
    assert!(matches!(e, NavError::Unreachable { .. }), "{e}");
}

#[test]
fn upstairs_the_bed_upstairs_is_the_nearest_goal() {
    let mut sim = two_storeys(3.0);
    let goal = sim.make_goal("bed", SuccessCriterion::habitat()).unwrap();
    let start = Point3::new(2.0, 3.0, 3.2);
    sim.reset(AgentState::new(start, 0.0), Some(goal)).unwrap();
    let d = sim.metrics().distance_to_goal;
    // the bed upstairs is about a metre away; the one downstairs is out of reach
    assert!(d.is_finite() && d < 1.5, "{d}");
    assert!((sim.state().position.y - 3.0).abs() < 0.01);
}

#[test]
fn given_view_points_are_the_region_as_they_are() {
    let mut sim = two_rooms();
    let tv = sim.scene.objects[0].bounds;
    // a dataset's view points: two places in front of the tv, one on another storey
    let given = [
        Point3::new(2.0, 0.0, 2.0),
        Point3::new(1.6, 0.0, 1.0),
        Point3::new(1.0, 3.0, 1.0),
    ];
    let objects = [GoalObject {
        bounds: tv,
        instance: None,
    }];
    let mut goal = sim.goal_from("tv", &objects, &given, SuccessCriterion::habitat());
    assert_eq!(goal.view_point_source, ViewPointSource::Episode);
    assert_eq!(
        goal.view_points.len(),
        2,
        "the one upstairs snaps to nothing"
    );
    // habitat-lab's SPL takes the distance to goal at reset (habitat-lab #352); the episode's
    // own geodesic distance is kept beside it
    goal.episode_geodesic = Some(7.5);
    let start = Point3::new(1.0, 0.0, 3.5);
    sim.reset(AgentState::new(start, 0.0), Some(goal)).unwrap();
    let m = sim.metrics();
    assert_eq!(m.dataset_geodesic, Some(7.5));
    assert_eq!(
        m.shortest_path_source,
        panonav_sim::ShortestPathSource::Computed
    );
    assert_eq!(m.shortest_path, m.computed_shortest_path);
    assert!(m.computed_shortest_path > 1.0 && m.computed_shortest_path < 3.0);
    assert_eq!(
        m.shortest_path,
        sim.geodesic_to_goal(&sim.start_state().position)
    );
    // distances measure to the dataset's points, not to the cells that hold them: 0.12 m from
    // (1.6, 1.0) is no success under Habitat's 0.1 m, 0.08 m is
    let goal = sim.goal_from("tv", &objects, &given, SuccessCriterion::habitat());
    assert_eq!(goal.view_points[1], given[1]);
    for (dx, succeeds) in [(0.12f32, false), (0.08, true)] {
        let p = Point3::new(1.6 + dx, 0.0, 1.0);
        sim.reset(AgentState::new(p, 0.0), Some(goal.clone()))
            .unwrap();
        let d = sim.geodesic_to_goal(&p);
        assert!((d - dx).abs() < 1e-3, "{dx}: {d}");
        sim.step(Action::Stop);
        assert_eq!(sim.metrics().success, succeeds, "{dx}: {d}");
    }
}
