"""panonav.Simulator step by step: actions and collisions (against the `panonav sim --json`
CLI and the house's known geometry), panoramas as numpy arrays (shape, dtype, RGB order on
the known-coloured sofa, depth and instance ids), geodesic distance and metrics, bad input."""

from __future__ import annotations

import json
import math
import subprocess

import numpy as np
import pytest

import panonav

# The bundled house (seed 0, 4 rooms): the living room spans x 0..4.37, z 0..4.25 and its sofa
# (instance 1, base colour sRGB (60, 90, 160), blue) stands against the west wall x = 0 at
# x 0.07..0.97, z 2.18..4.18. From (2.5, 3.18) facing west (yaw 90°) it is 1.5 m ahead.
SOFA_VIEWPOINT = (2.5, 3.18)
FACING_WEST = 90.0


@pytest.fixture(scope="module")
def sim():
    return panonav.Simulator(target="sofa")


def walk_into_wall(sim, start, yaw, limit=80):
    sim.reset(start=start, yaw=yaw)
    rows = []
    for _ in range(limit):
        rows.append(sim.step("move_ahead"))
        if rows[-1]["collided"]:
            return rows
    raise AssertionError("no wall within %d steps" % limit)


def test_scene_facts(sim):
    assert "sofa" in sim.categories and "bed" in sim.categories
    (sofa,) = [o for o in sim.objects if o["category"] == "sofa"]
    assert sofa["id"] == 1 and sofa["room"] == "living room"
    assert sim.target == "sofa"
    assert sim.embodiment["image_width"] == 640
    assert {r["name"] for r in sim.rooms} >= {"living room"}
    assert sim.bounds["max"][1] == pytest.approx(2.6)


def test_a_wall_blocks_move_ahead_where_the_geometry_says(sim):
    # west from (2.5, 1.5): the living room's west wall has its inner face at x = 0.05, so the
    # body (radius 0.18) fits at x = 0.25 after nine 0.25 m steps and not at x = 0.0
    rows = walk_into_wall(sim, (2.5, 1.5), FACING_WEST)
    assert len(rows) == 10
    before, hit = rows[-2], rows[-1]
    assert all(r["moved_m"] == pytest.approx(0.25, abs=1e-4) for r in rows[:-1])
    assert hit["collided"] and hit["moved_m"] == 0.0
    assert hit["position"] == before["position"], "a blocked move does not move"
    assert hit["position"] == pytest.approx([0.25, 0.0, 1.5], abs=1e-4)
    assert hit["position"][0] - sim.embodiment["radius"] > 0.05
    again = sim.step("F")
    assert again["collided"] and again["position"] == hit["position"]
    assert sim.metrics()["collisions"] == 2
    assert sim.steps == len(rows) + 1
    # turning away frees it
    sim.step("turn_left")
    sim.step("turn_left")
    sim.step("turn_left")
    assert not sim.step("F")["collided"]


def test_steps_match_the_cli(sim, panonav_bin):
    sim.reset(seed=3)
    p, yaw = sim.pose["position"], sim.pose["yaw_deg"]
    actions = ["F"] * 30 + ["L", "L", "F", "F", "R", "U", "U", "U", "D", "S"]
    ours = sim.run_actions(" ".join(actions))
    assert any(r["collided"] for r in ours[:30]), "the walk reaches a wall"
    out = subprocess.run(
        [panonav_bin, "sim", "--start", "%r,%r,%r" % tuple(p), "--yaw", repr(yaw),
         "--actions", " ".join(actions), "--target", "sofa", "--json"],
        check=True, capture_output=True, text=True, timeout=300,
    )
    cli = json.loads(out.stdout)
    assert cli[0]["action"] == "start"
    assert np.allclose(cli[0]["position"], p, atol=1e-5)
    assert len(cli) == len(ours) + 1
    for c, o in zip(cli[1:], ours):
        assert c["action"] == o["action"]
        assert c["collided"] == o["collided"], (c, o)
        assert np.allclose(c["position"], o["position"], atol=1e-4), (c, o)
        assert c["yaw_deg"] == pytest.approx(o["yaw_deg"], abs=1e-3)
        assert c["pitch_deg"] == pytest.approx(o["pitch_deg"], abs=1e-3)
        if c["geodesic_to_goal_m"] is None:
            assert o["geodesic_to_goal_m"] is None
        else:
            assert c["geodesic_to_goal_m"] == pytest.approx(o["geodesic_to_goal_m"], abs=1e-3)
    # looking up past the limit (60°) is a "collision" of the tilt, as in the CLI
    ups = [o for o in ours if o["action"] == "look_up"]
    assert [u["pitch_deg"] for u in ups] == pytest.approx([30.0, 60.0, 60.0])
    assert ups[-1]["collided"]


def test_panorama_arrays_shape_dtype_and_colour_order(sim):
    sim.reset(start=SOFA_VIEWPOINT, yaw=FACING_WEST)
    views = sim.panorama()
    assert len(views) == 6
    for v in views:
        assert isinstance(v, np.ndarray) and v.shape == (480, 640, 3) and v.dtype == np.uint8
        assert v.flags["C_CONTIGUOUS"]
    gt = sim.panorama(views=6, ground_truth=True)
    assert [g["direction"] for g in gt] == [1, 2, 3, 4, 5, 6]
    assert [g["angle_deg"] for g in gt] == [0, 60, 120, 180, 240, 300]
    ahead = gt[0]
    assert np.array_equal(ahead["rgb"], views[0]), "the same pose renders the same image"
    depth, inst = ahead["depth"], ahead["instance"]
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    assert inst.shape == (480, 640) and inst.dtype == np.uint32
    sofa = inst == 1
    assert sofa.mean() > 0.05, "the sofa fills part of the view ahead"
    # the sofa is 1.5 m ahead (its front face at x = 0.97): depth 1.5 at the nearest
    assert depth[sofa].min() == pytest.approx(2.5 - 0.97, abs=0.15)
    # RGB order: the sofa's pixels are blue (base colour (60, 90, 160), lit)
    r, g, b = (views[0][sofa].astype(float).mean(axis=0))
    assert b > r + 40 and b > g + 20, (r, g, b)
    # the view behind (direction 4, 180°) sees no sofa
    assert not (gt[3]["instance"] == 1).any()
    # one view only, and other counts
    assert len(sim.panorama(views=1)) == 1 and len(sim.panorama(views=12)) == 12


def test_dot_matrix_on_a_rendered_view(sim):
    sim.reset(start=SOFA_VIEWPOINT, yaw=FACING_WEST)
    view = sim.panorama(views=1)[0]
    dotted = panonav.dot_matrix(view)
    assert dotted.shape == view.shape and dotted.dtype == np.uint8
    changed = (dotted != view).any(axis=2)
    assert 0.005 < changed.mean() < 0.3, "dots and labels over a small part of the image"
    assert not np.array_equal(panonav.dot_matrix(view, rows=3, cols=4), dotted)


def test_geodesic_distance_and_metrics(sim):
    sim.reset(start=SOFA_VIEWPOINT, yaw=FACING_WEST)
    d = sim.geodesic_distance()
    # the goal set is the sofa's view points: navigable floor within 1 m of its box that sees it
    # (in the open living room: x <= 1.97)
    assert d == pytest.approx(2.5 - 1.97, abs=0.1)
    assert sim.geodesic_distance((SOFA_VIEWPOINT[0] + 1.0, SOFA_VIEWPOINT[1])) == pytest.approx(
        d + 1.0, abs=0.1
    )
    assert sim.distance_to_target() == pytest.approx(2.5 - 0.97, abs=1e-3)
    m = sim.metrics()
    assert m["shortest_path"] == pytest.approx(d, abs=1e-4) and not m["success"]
    for _ in range(3):
        sim.step("move_ahead")
    sim.step("stop")
    m = sim.metrics()
    assert m["success"] and m["called_stop"] and m["steps"] == 4
    assert 0.0 < m["spl"] <= 1.0 and m["path_length"] == pytest.approx(0.75, abs=1e-3)


def test_reset_by_seed_is_reproducible():
    a = panonav.Simulator(target="bed", seed=5, min_distance=2.0)
    b = panonav.Simulator(target="bed", min_distance=2.0)
    assert b.pose != a.pose
    assert b.reset(seed=5) == a.pose
    assert a.geodesic_distance() >= 2.0 and math.isfinite(a.geodesic_distance())
    assert b.reset(seed=5, yaw=45.0)["yaw_deg"] == pytest.approx(45.0)


def test_without_target_and_bad_input():
    s = panonav.Simulator()
    assert s.target is None
    with pytest.raises(ValueError, match="no target"):
        s.geodesic_distance()
    with pytest.raises(ValueError, match="unknown action 'jump'"):
        s.step("jump")
    with pytest.raises(ValueError, match="unknown action"):
        s.run_actions("F F hop")
    assert s.steps == 0, "nothing moved when one action of the list is bad"
    with pytest.raises(ValueError, match="views = 0"):
        s.panorama(views=0)
    with pytest.raises(ValueError, match="not on a navigable floor"):
        s.reset(start=(-50.0, 0.0, -50.0))
    with pytest.raises(ValueError, match="unknown target 'dragon'"):
        panonav.Simulator(target="dragon")
    with pytest.raises(ValueError, match="bad embodiment"):
        panonav.Simulator(embodiment={"radius": "wide"})
    with pytest.raises(FileNotFoundError):
        panonav.Simulator(scene="/nonexistent.glb")
    with pytest.raises(TypeError, match="must be a numpy uint8 array"):
        panonav.dot_matrix(np.zeros((4, 4, 3), dtype=np.float32))
    with pytest.raises(ValueError, match="shape"):
        panonav.dot_matrix(np.zeros((4, 4, 4), dtype=np.uint8))
    with pytest.raises(ValueError, match="out of range"):
        panonav.dot_matrix(np.zeros((4, 4, 3), dtype=np.uint8), rows=0)


def test_letters_and_names_are_the_same_actions():
    s = panonav.Simulator()
    s.reset(start=(2.5, 1.5), yaw=90.0)
    yaws = [s.step(x)["yaw_deg"] for x in ("L", "turn_left", "R", "turn_right", "l", "LEFT")]
    assert yaws == pytest.approx([120.0, 150.0, 120.0, 90.0, 120.0, 150.0], abs=1e-3)
    assert [s.step(x)["pitch_deg"] for x in ("U", "look_down", "D")] == pytest.approx(
        [30.0, 0.0, -30.0], abs=1e-3
    )
    assert panonav.ACTIONS == ["move_ahead", "turn_left", "turn_right", "look_up", "look_down",
                               "stop"]


def test_the_navmesh_beside_a_scene_is_used_and_a_bad_one_is_an_error(tmp_path, panonav_bin):
    # a two-storey house written as HM3D, with its Recast .basis.navmesh beside the stage
    subprocess.run(
        [panonav_bin, "episodes", "gen", "--seed", "3", "--houses", "1",
         "--episodes-per-house", "2", "--storeys", "2", "-o", str(tmp_path / "set")],
        check=True, capture_output=True,
    )
    subprocess.run(
        [panonav_bin, "episodes", "to-hm3d", str(tmp_path / "set" / "episodes.json"),
         "--textures", "png", "-o", str(tmp_path / "hm3d")],
        check=True, capture_output=True,
    )
    (stage,) = (tmp_path / "hm3d").rglob("*.basis.glb")
    navmesh = stage.with_name(stage.name.replace(".basis.glb", ".basis.navmesh"))
    assert navmesh.is_file()
    on_mesh = panonav.Simulator(str(stage), target="bed", seed=1)
    built = panonav.Simulator(str(stage), target="bed", seed=1, navmesh="build")
    # the same start: the shortest paths agree within 5 %
    start = built.reset(seed=1)["position"]
    on_mesh.reset(start=tuple(start), yaw=0.0)
    a = on_mesh.metrics()["shortest_path"]
    b = built.metrics()["shortest_path"]
    assert math.isfinite(a) and math.isfinite(b)
    assert abs(a - b) / b < 0.05, (a, b)
    with pytest.raises(FileNotFoundError, match="missing.navmesh"):
        # a path-like object is a path, as the stub says
        panonav.Simulator(str(stage), navmesh=tmp_path / "missing.navmesh")
    navmesh.write_bytes(b"MSET and nothing else")
    with pytest.raises(panonav.SceneError, match="--navmesh build"):
        panonav.Simulator(str(stage))
