"""Obstacle sensing (task/obstacle_sensing.py) on hand-made cases, against every obstacle, under turns and shifts;
the training forests (task/obstacle_draws.py)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config.obstacles import ObstacleConfig, SensingConfig
from swarm_sim.sim.obstacles import Obstacles
from swarm_sim.task import obstacle_draws, obstacle_geometry
from swarm_sim.task.obstacle_sensing import grid_config, sense_all, sense_fn

POINTS = SensingConfig(kind="points", count=2, range=1.5)
RAYS = SensingConfig(kind="rays", count=4, range=2.0)


def sensed(sensing, obstacles: Obstacles, pos) -> np.ndarray:
    pos = jnp.asarray(pos, jnp.float32)
    return np.asarray(jax.jit(sense_fn(sensing, pos.shape[1]))(pos, obstacles.arrays(grid_config(sensing))))


def test_points_next_to_a_circle_and_a_box():
    """A robot at the origin, a tree 0.5 m off along +x and a wall 0.75 m off along +y: the nearest first, each the
    unit vector toward it scaled by 1 - d / range; beyond range nothing; inside an obstacle 1."""
    among = Obstacles(circles=np.array([[1.0, 0.0, 0.5]]), boxes=np.array([[0.0, 1.0, 1.0, 0.25, 0.0]]))
    got = sensed(POINTS, among, [[0.0, 0.0], [10.0, 10.0], [1.0, 0.1]])
    np.testing.assert_allclose(got[0], [1 - 0.5 / 1.5, 0.0, 0.0, 1 - 0.75 / 1.5], atol=1e-5)
    np.testing.assert_allclose(got[1], 0.0)
    assert got[2, 0] ** 2 + got[2, 1] ** 2 == pytest.approx(1.0, abs=1e-5)  # inside the tree: full weight


def test_points_in_three_d_have_no_height_part():
    among = Obstacles(circles=np.array([[1.0, 0.0, 0.5]]))
    got = sensed(SensingConfig(kind="points", count=1, range=1.0), among, [[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(got, [[0.5, 0.0, 0.0]], atol=1e-5)


def test_rays_next_to_a_circle_and_a_box():
    """Rays along +x, +y, -x, -y: the tree met at 0.5 m along +x, the wall at 0.75 m along +y, nothing else."""
    among = Obstacles(circles=np.array([[1.0, 0.0, 0.5]]), boxes=np.array([[0.0, 1.0, 1.0, 0.25, 0.0]]))
    got = sensed(RAYS, among, [[0.0, 0.0], [1.0, 0.0], [0.0, -5.0]])
    np.testing.assert_allclose(got[0], [1 - 0.5 / 2, 1 - 0.75 / 2, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(got[1], 1.0)  # inside the tree
    np.testing.assert_allclose(got[2], [0.0, 0.0, 0.0, 0.0], atol=1e-6)  # the wall 5.75 m up: beyond range


def random_layout(rng, trees: int = 30, boxes: int = 4, span: float = 6.0) -> Obstacles:
    circles = np.column_stack([rng.uniform(-span, span, (trees, 2)), rng.uniform(0.1, 0.5, trees)])
    b = np.column_stack([rng.uniform(-span, span, (boxes, 2)), rng.uniform(0.2, 1.5, (boxes, 2)), rng.uniform(0, 3, boxes)])
    return Obstacles(circles=circles, boxes=b, polygons=(np.array([[0.0, 0.0], [1.0, 0.2], [0.3, 1.0]]),))


@pytest.mark.parametrize("sensing", [SensingConfig(kind="points", count=5, range=2.5), SensingConfig(kind="rays", count=12)])
def test_grid_equals_every_obstacle(sensing):
    """The grid's lists give exactly the features that testing every obstacle gives, inside and beyond the grid."""
    rng = np.random.default_rng(3)
    for seed in range(3):
        among = random_layout(np.random.default_rng(seed))
        pos = jnp.asarray(rng.uniform(-9, 9, (200, 2)), jnp.float32)
        arrays = among.arrays(grid_config(sensing))
        fast = jax.jit(sense_fn(sensing, 2))(pos, arrays)
        every = jax.jit(lambda p, o: sense_all(sensing, p, o))(pos, arrays)
        np.testing.assert_allclose(fast, every, atol=1e-5)
        assert np.count_nonzero(np.asarray(fast)) > 20  # robots near obstacles sense them


def turned(among: Obstacles, angle: float, shift) -> Obstacles:
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    circles = np.column_stack([among.circles[:, :2] @ rot.T + shift, among.circles[:, 2]])
    boxes = np.column_stack([among.boxes[:, :2] @ rot.T + shift, among.boxes[:, 2:4], among.boxes[:, 4] + angle])
    return Obstacles(circles=circles, boxes=boxes, polygons=tuple(p @ rot.T + shift for p in among.polygons)), rot


def test_points_turn_and_move_with_the_world():
    among, sensing = random_layout(np.random.default_rng(5)), SensingConfig(kind="points", count=3, range=2.0)
    pos = np.random.default_rng(6).uniform(-6, 6, (100, 2))
    shift = np.array([3.0, -7.0])
    other, rot = turned(among, 0.7, shift)
    before = sensed(sensing, among, pos).reshape(100, 3, 2)
    after = sensed(sensing, other, pos @ rot.T + shift).reshape(100, 3, 2)
    np.testing.assert_allclose(after, before @ rot.T, atol=2e-4)


def test_rays_turn_by_a_permutation():
    """Turning the world by one ray's angle shifts every robot's rays by one."""
    among, sensing = random_layout(np.random.default_rng(7)), SensingConfig(kind="rays", count=8, range=2.0)
    pos = np.random.default_rng(8).uniform(-6, 6, (100, 2))
    other, rot = turned(among, 2 * math.pi / 8, np.array([-2.0, 1.0]))
    before = sensed(sensing, among, pos)
    after = sensed(sensing, other, pos @ rot.T + np.array([-2.0, 1.0]))
    np.testing.assert_allclose(after, np.roll(before, 1, axis=1), atol=2e-4)


def test_training_forest_keeps_clear_and_covers_its_density():
    """Trees never overlap, every start and goal stays `keep` clear, and the cover is near the density asked; the
    grid's fixed lists see every tree within reach (they equal testing every tree)."""
    cfg = ObstacleConfig(reach=1.5)
    sample = obstacle_draws.forest_sampler(8.0, 0.2, 0.4, cfg)
    starts = jnp.asarray(np.random.default_rng(0).uniform(-6, 6, (8, 2)), jnp.float32)
    goals = -starts
    covered, layouts = [], set()
    for seed in range(4):
        arrays = jax.jit(sample)(jax.random.PRNGKey(seed), starts, goals)
        trees = np.asarray(arrays.circles)[np.asarray(arrays.circles)[:, 0] < 1e5]
        gaps = np.linalg.norm(trees[:, None, :2] - trees[None, :, :2], axis=-1) - trees[:, None, 2] - trees[None, :, 2]
        assert np.all(gaps[~np.eye(len(trees), dtype=bool)] >= -1e-6)
        clear = jax.jit(obstacle_geometry.nearest_surface)(jnp.concatenate([starts, goals]), arrays)
        assert float(jnp.min(clear)) >= 0.4 - 1e-5
        pos = jnp.asarray(np.random.default_rng(seed).uniform(-10, 10, (300, 2)), jnp.float32)
        nearest = [jax.jit(lambda p, o, f=f: f(p, o)[0].min(1).clip(max=1.5))(pos, arrays)
                   for f in (obstacle_geometry.surfaces, obstacle_geometry.all_surfaces)]  # fmt: skip
        np.testing.assert_allclose(*nearest, atol=1e-5)
        covered.append(np.sum(np.pi * trees[:, 2] ** 2) / (16 * 16))
        layouts.add(trees.round(4).tobytes())
    assert 0.15 < np.mean(covered) < 0.21  # 0.2 asked, a little lost around the 16 starts and goals
    assert len(layouts) == 4  # every key its own forest
