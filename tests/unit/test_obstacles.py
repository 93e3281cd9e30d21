"""Obstacles: the signed distances against brute force, the layouts (a forest's cover and clearance, walls between
the regions), obstacle files read back and refused, and the MJCF geoms."""

from __future__ import annotations

import json
import math

import jax
import numpy as np
import pytest

from swarm_sim.config.obstacles import ObstacleConfig
from swarm_sim.core.errors import UserError
from swarm_sim.sim.obstacles import Obstacles, box_corners
from swarm_sim.task import obstacle_geometry
from swarm_sim.task.formations import build_scenario
from swarm_sim.task.obstacle_files import load_obstacles
from swarm_sim.task.obstacle_layouts import layout_obstacles

KEEP = 0.08 + ObstacleConfig().clearance  # collision radius plus clearance
nearest_surface = jax.jit(obstacle_geometry.nearest_surface)  # compiled whole: op by op it takes seconds a call


def mixed() -> Obstacles:
    pentagon = np.array([[4.0, 0.0], [5.0, 0.5], [5.0, 1.5], [4.5, 2.0], [3.8, 1.0]])
    return Obstacles(
        circles=np.array([[0.0, 0.0, 0.5], [2.0, -1.0, 0.3]]),
        boxes=np.array([[-2.0, 1.0, 1.0, 0.2, 0.7]]),
        polygons=(pentagon, np.array([[-1.0, -3.0], [1.0, -3.0], [0.0, -2.0]])),
    )


def brute_distance(p: np.ndarray, outline: np.ndarray) -> float:
    """Signed distance from p to a polygon by a loop over its edges and a ray-casting inside test."""
    best, inside = math.inf, False
    for a, b in zip(outline, np.roll(outline, -1, axis=0), strict=True):
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + t * (b - a)))))
        if (a[1] > p[1]) != (b[1] > p[1]) and p[0] < a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]):
            inside = not inside
    return -best if inside else best


def real_columns(obstacles: Obstacles) -> np.ndarray:
    """Columns of `all_surfaces` that are obstacles, not the stand-ins that follow the circles and the polygons."""
    c = len(obstacles.circles)
    return np.r_[np.arange(c), c + 1 + np.arange(len(obstacles.convex_polygons()))]


def brute_force(pts: np.ndarray, obstacles: Obstacles) -> np.ndarray:
    """(N, M) signed distances, circles then boxes and polygons, by loops."""
    circles = [np.linalg.norm(pts - c[:2], axis=1) - c[2] for c in obstacles.circles]
    polygons = [np.array([brute_distance(p, poly) for p in pts]) for poly in obstacles.convex_polygons()]
    return np.stack([*circles, *polygons], axis=1)


def test_signed_distances_match_brute_force_inside_and_out():
    obstacles = mixed()
    pts = np.random.default_rng(0).uniform(-4.0, 6.0, size=(400, 2))
    dist, normal = obstacle_geometry.all_surfaces(pts.astype(np.float32), obstacles.arrays())
    cols = real_columns(obstacles)
    dist, normal = np.asarray(dist)[:, cols], np.asarray(normal)[:, cols]
    want = brute_force(pts, obstacles)
    np.testing.assert_allclose(dist, want, atol=1e-5)
    assert (want < 0).any() and (want > 0).any()  # points inside and outside were both tested
    # the normal points where the distance grows: a small step along it adds the step
    step, m = 1e-3, want.shape[1]
    moved = (pts[:, None, :] + step * normal).reshape(-1, 2).astype(np.float32)
    grown = np.asarray(obstacle_geometry.all_surfaces(moved, obstacles.arrays())[0])[:, cols].reshape(len(pts), m, m)
    grown = grown[:, np.arange(m), np.arange(m)]
    away = np.abs(want) > 0.05  # off the surface
    np.testing.assert_allclose((grown - want)[away], step, atol=2e-4)


@pytest.mark.parametrize("cell", [0.5, 1.0, 3.0])
def test_the_grid_sees_every_obstacle_within_reach(cell):
    scn, forest, _ = forest_of(8, 5, 0.2)
    obstacles = Obstacles(forest.circles, boxes=mixed().boxes, polygons=mixed().polygons)
    cfg = ObstacleConfig(grid_cell=cell)
    pts = np.random.default_rng(2).uniform(-12.0, 22.0, size=(3000, 2))  # beyond the grid too
    near = np.asarray(nearest_surface(pts.astype(np.float32), obstacles.arrays(cfg)))
    want = brute_force(pts, obstacles).min(axis=1)
    close = want <= cfg.reach
    assert close.sum() > 500 and (~close).sum() > 500
    np.testing.assert_allclose(near[close], want[close], atol=1e-5)
    assert (near[~close] > cfg.reach - 1e-5).all()
    assert obstacles.arrays(cfg).near_circles.shape[1] < len(obstacles.circles) / 3  # a cell lists a few, not all


def test_touching_is_within_the_radius_of_the_nearest_surface_and_ignores_padding():
    only_box = Obstacles(boxes=np.array([[0.0, 0.0, 1.0, 0.5, 0.0]]))  # no circle: the arrays hold a far stand-in
    pts = np.array([[0.0, 0.55], [0.0, 0.6], [1.07, 0.0], [1.2, 0.0], [0.0, 0.0]], np.float32)
    hit = np.asarray(obstacle_geometry.touching(pts, only_box.arrays(), 0.08))
    assert hit.tolist() == [True, False, True, False, True]


def test_three_d_distance_is_to_the_prism_top_above_it():
    tree = Obstacles(circles=np.array([[0.0, 0.0, 1.0]]), height=3.0)
    pts = np.array([[0.0, 0.0, 3.5], [1.5, 0.0, 3.5], [0.0, 0.0, 1.0]], np.float32)
    want = [0.5, np.sqrt(0.5), -1.0]
    np.testing.assert_allclose(np.asarray(nearest_surface(pts, tree.arrays())), want, atol=1e-6)


def signed_area(poly: np.ndarray) -> float:
    return 0.5 * float(np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1]))


def test_box_corners_are_counterclockwise_and_the_right_size():
    corners = box_corners(np.array([1.0, 2.0, 1.0, 0.5, 0.3]))
    assert signed_area(corners) == pytest.approx(2.0 * 1.0)
    np.testing.assert_allclose(corners.mean(0), [1.0, 2.0])


def forest_of(robots: int, seed: int, density: float) -> tuple:
    scn = build_scenario(robots, seed=seed)
    cfg = ObstacleConfig(density=density)
    return scn, layout_obstacles("forest", scn.starts, scn.goals, seed, KEEP, cfg), cfg


@pytest.mark.parametrize("density", [0.05, 0.1, 0.3])
def test_forest_covers_its_density_and_keeps_starts_and_goals_clear(density):
    scn, forest, cfg = forest_of(8, 3, density)
    points = np.concatenate([scn.starts, scn.goals])
    lo, hi = points.min(0) - cfg.margin, points.max(0) + cfg.margin
    samples = np.random.default_rng(1).uniform(lo, hi, size=(40_000, 2)).astype(np.float32)
    covered = np.mean(np.asarray(nearest_surface(samples, forest.arrays())) < 0)
    assert covered == pytest.approx(density, abs=0.01 + 0.1 * density)  # Monte Carlo: 40k samples
    gap = np.asarray(nearest_surface(points.astype(np.float32), forest.arrays()))
    assert gap.min() >= KEEP - 1e-5
    r = forest.circles[:, 2]
    assert r.min() >= cfg.tree_radius[0] - 1e-9 and r.max() <= cfg.tree_radius[1] + 1e-9


def test_forest_is_drawn_from_the_seed():
    a, b, c = forest_of(8, 3, 0.1)[1], forest_of(8, 3, 0.1)[1], forest_of(8, 4, 0.1)[1]
    np.testing.assert_array_equal(a.circles, b.circles)
    assert a.circles.shape != c.circles.shape or not np.array_equal(a.circles, c.circles)


def test_a_forest_too_dense_for_its_area_is_refused():
    starts = np.array([[0.0, 0.0]])
    with pytest.raises(UserError, match="does not fit"):
        layout_obstacles("forest", starts, starts, 0, 3.0, ObstacleConfig(density=0.5, margin=2.0))


def test_walls_stand_between_the_regions_with_doors():
    scn = build_scenario(8, seed=0)
    walls = layout_obstacles("walls", scn.starts, scn.goals, 0, KEEP)
    assert len(walls.boxes) >= 2  # a wall in at least two pieces: a door between them
    points = np.concatenate([scn.starts, scn.goals]).astype(np.float32)
    assert np.asarray(nearest_surface(points, walls.arrays())).min() >= KEEP - 1e-5
    u = scn.goals.mean(0) - scn.starts.mean(0)
    u /= np.linalg.norm(u)
    along = walls.boxes[:, :2] @ u
    assert (along > (scn.starts @ u).max()).all() and (along < (scn.goals @ u).min()).all()


def test_walls_refuse_regions_without_room_between():
    with pytest.raises(UserError, match="raise --distance"):
        layout_obstacles("walls", np.array([[0.0, 0.0]]), np.array([[0.5, 0.0]]), 0, KEEP)


def test_an_obstacle_file_round_trips_in_json_and_csv(tmp_path):
    want = mixed()
    boxes = [[x, y, 2 * hx, 2 * hy, math.degrees(yaw)] for x, y, hx, hy, yaw in want.boxes]
    doc = {"circles": want.circles.tolist(), "boxes": boxes, "polygons": [p.tolist() for p in want.polygons]}
    (tmp_path / "o.json").write_text(json.dumps(doc))
    rows = ["kind,values", *(f"circle,{x},{y},{r}" for x, y, r in want.circles), *("box," + ",".join(map(str, b)) for b in boxes)]
    rows += ["# a comment", *("polygon," + ",".join(str(v) for v in p[::-1].ravel()) for p in want.polygons)]  # clockwise
    (tmp_path / "o.csv").write_text("\n".join(rows) + "\n")
    for name in ("o.json", "o.csv"):
        got = load_obstacles(tmp_path / name, 3.0)
        np.testing.assert_allclose(got.circles, want.circles)
        np.testing.assert_allclose(got.boxes, want.boxes, atol=1e-12)
        for g, w in zip(got.convex_polygons(), want.convex_polygons(), strict=True):
            assert np.allclose(np.sort(g, axis=0), np.sort(w, axis=0))
            assert signed_area(g) > 0  # counterclockwise


@pytest.mark.parametrize(
    "name, text, message",
    [
        ("o.json", "{", "malformed"),
        ("o.json", '{"circles": [[0, 0, NaN]]}', "not a finite number"),
        ("o.json", '{"circles": []}', "holds no obstacles"),
        ("o.json", '{"trees": [[0, 0, 1]]}', "unknown key"),
        ("o.json", '{"circles": [[0, 0, -1]]}', "radii are above 0"),
        ("o.json", '{"circles": [[0, 0, true]]}', "not a number"),
        ("o.json", '{"boxes": [[0, 0, 1]]}', "takes 4 or 5 numbers"),
        ("o.json", '{"polygons": [[[0, 0], [2, 0], [1, 0.2], [1, 2]]]}', "not convex"),
        ("o.json", '{"polygons": [[[0, 0], [1, 1], [2, 2]]]}', "no area"),
        ("o.json", '{"circles": [[1e9, 0, 1]]}', "beyond"),
        ("o.csv", "tree,0,0,1\n", "unknown kind"),
        ("o.csv", "", "holds no obstacles"),
        ("o.csv", "circle,0,0,inf\n", "not a finite number"),
    ],
)
def test_bad_obstacle_files_are_one_line_errors(tmp_path, name, text, message):
    (tmp_path / name).write_text(text)
    with pytest.raises(UserError, match=message) as err:
        load_obstacles(tmp_path / name, 3.0)
    assert "\n" not in str(err.value)


def test_an_obstacle_file_covering_a_start_is_refused(tmp_path):
    (tmp_path / "o.json").write_text('{"circles": [[0, 0, 1]]}')
    starts, goals = np.array([[0.5, 0.0], [5.0, 0.0]]), np.array([[9.0, 0.0], [9.0, 3.0]])
    with pytest.raises(UserError, match="covers the start of robot 0"):
        layout_obstacles(str(tmp_path / "o.json"), starts, goals, 0, KEEP)
    layout_obstacles(str(tmp_path / "o.json"), starts + [1.5, 0.0], goals, 0, KEEP)  # 1 m from its surface: flies


def test_mjcf_loads_every_obstacle_as_a_world_geom_in_mujoco():
    import mujoco

    from swarm_sim.config import DroneConfig
    from swarm_sim.sim.scene import compile_model

    obstacles = mixed()
    for dynamics in ("velocity", "quadrotor"):
        m = compile_model(3, DroneConfig(), dynamics=dynamics, obstacles=obstacles)
        names = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name.startswith("obstacle")]
        assert len(names) == obstacles.count
        ids = [m.geom(n).id for n in names]
        assert all(m.geom_bodyid[i] == 0 for i in ids)  # static: the world body's
        contact_off = bool(m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT)
        assert contact_off == (dynamics == "velocity")
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)
        pentagon = m.geom("obstacle_polygon0").id  # the mesh prism stands where its vertices say
        np.testing.assert_allclose(d.geom_xpos[pentagon][:2], obstacles.polygons[0].mean(0), atol=0.3)


def test_a_scene_without_obstacles_is_the_empty_world():
    from swarm_sim.sim.scene import scene_xml

    for dynamics in ("velocity", "quadrotor"):
        empty = scene_xml(3, dynamics=dynamics)
        assert scene_xml(3, dynamics=dynamics, obstacles=Obstacles()) == empty
        assert "obstacle" not in empty and 'contact="disable"' in empty
