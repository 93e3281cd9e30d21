"""Obstacles drawn per training episode, inside the jitted reset: a forest for every world from its key (pure JAX).

The flights' forests (task/obstacle_layouts.py) place trees by rejection on the host, which a jitted reset cannot do,
and their grid is built on the host too. A training forest is stratified instead: a square of grid cells
(ObstacleConfig.grid_cell wide, at least a tree's diameter) over the training scenarios' extent, each cell holding at
most one tree: present with probability p = density x cell^2 / E[pi r^2], its radius uniform in tree_radius, its
centre uniform where the tree stays inside the cell. So trees never overlap, the expected cover is `density`, and
the grid's per-cell lists are fixed once on the host (a cell lists the trees of every cell within reach of it, which
covers every tree within reach of any point in it): only the trees' places, sizes and presence are drawn per episode,
and every world's obstacles have the same shapes. A tree closer to a start or a goal than the keep distance (the
collision radius plus ObstacleConfig.clearance) is dropped, which lowers the cover a little in crowded worlds.
Compared with the flights' forests, the trees are spread more evenly (no clumps, no wide clearings).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.config.obstacles import ObstacleConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.types import Array, ScenarioFn
from swarm_sim.sim.obstacles import FAR, ObstacleArrays

EXTENT_DRAWS = 256
"""Scenarios drawn on the host to find how far from the origin a training scenario's starts and goals reach."""


def mean_tree_area(cfg: ObstacleConfig) -> float:
    """E[pi r^2] of a tree whose radius is uniform in cfg.tree_radius (m^2)."""
    lo, hi = cfg.tree_radius
    return math.pi * (lo * lo + lo * hi + hi * hi) / 3.0


def max_training_density(cfg: ObstacleConfig = ObstacleConfig()) -> float:
    """The densest training forest: a tree in every cell."""
    return mean_tree_area(cfg) / cfg.grid_cell**2


def scenario_extent(scenario_fn: ScenarioFn, draws: int = EXTENT_DRAWS) -> float:
    """m from the origin (per axis, in the plane) that `draws` scenarios' starts and goals reach at most."""
    starts, goals = jax.jit(jax.vmap(scenario_fn))(jax.random.split(jax.random.PRNGKey(0), draws))
    return float(max(np.max(np.abs(np.asarray(starts)[..., :2])), np.max(np.abs(np.asarray(goals)[..., :2]))))


def near_cells(cols: int, rows: int, cell: float, reach: float) -> np.ndarray:
    """(cols x rows + 1, K) int32: for each cell, the cells whose tree may come within `reach` of a point of it (the
    closest points of two cells at offset (dx, dy) are cell x |(|dx| - 1, |dy| - 1)|+ apart); cols x rows (the far
    stand-in) past the grid's edge and in the last row, read by positions outside the grid."""
    span = math.floor(reach / cell) + 1
    offsets = [
        (dx, dy)
        for dx in range(-span, span + 1)
        for dy in range(-span, span + 1)
        if cell * math.hypot(max(abs(dx) - 1, 0), max(abs(dy) - 1, 0)) <= reach
    ]
    ix, iy = np.meshgrid(np.arange(cols), np.arange(rows), indexing="xy")
    ix, iy = ix.reshape(-1, 1), iy.reshape(-1, 1)
    dx, dy = np.array(offsets).T
    jx, jy = ix + dx, iy + dy
    inside = (jx >= 0) & (jx < cols) & (jy >= 0) & (jy < rows)
    table = np.where(inside, jy * cols + jx, cols * rows).astype(np.int32)
    return np.concatenate([table, np.full((1, len(offsets)), cols * rows, np.int32)])


def forest_sampler(extent: float, density: float, keep: float, cfg: ObstacleConfig = ObstacleConfig()):
    """(key, starts (N, dim), goals (N, dim)) -> ObstacleArrays: a stratified forest (module docstring) covering
    `density` of the square [-extent, extent]^2 (rounded out to whole cells), each tree at least `keep` m from every
    start and goal; cfg.reach sets how far the cell lists see, and the grid reaches that far beyond the trees' cells."""
    cell = cfg.grid_cell
    lo_r, hi_r = cfg.tree_radius
    if 2 * hi_r > cell:
        raise ValueError(f"a training forest's cells ({cell:g} m) must hold a tree {2 * hi_r:g} m wide")
    presence = density / max_training_density(cfg)
    if not 0.0 <= presence <= 1.0:
        raise UserError(f"a training forest covers 0 to {max_training_density(cfg):.2f} of the area, got {density:g}")
    border = math.ceil(cfg.reach / cell)  # treeless cells around the forest: a robot outside the grid is beyond reach
    cols = max(1, math.ceil(2 * extent / cell)) + 2 * border
    origin = np.full(2, -cols * cell / 2, np.float32)
    ix, iy = np.meshgrid(np.arange(cols), np.arange(cols), indexing="xy")
    ix, iy = ix.ravel(), iy.ravel()
    centres = jnp.asarray(origin + (np.stack([ix, iy], axis=1) + 0.5) * cell, jnp.float32)
    inner = (np.minimum(ix, iy) >= border) & (np.maximum(ix, iy) < cols - border)
    chance = jnp.asarray(np.where(inner, presence, 0.0), jnp.float32)  # (cells,) a tree's probability in each
    near = jnp.asarray(near_cells(cols, cols, cell, cfg.reach))
    stand_in = jnp.array([[FAR, FAR, 1.0]], jnp.float32)
    polygons = jnp.array([[[FAR, -FAR], [FAR + 1.0, -FAR], [FAR, 1.0 - FAR]]], jnp.float32)  # no polygons: the stand-in
    no_polygons = jnp.zeros((near.shape[0], 1), jnp.int32)

    def sample(key: Array, starts: Array, goals: Array) -> ObstacleArrays:
        k_here, k_radius, k_place = jax.random.split(key, 3)
        count = centres.shape[0]
        radius = jax.random.uniform(k_radius, (count,), minval=lo_r, maxval=hi_r)
        place = centres + jax.random.uniform(k_place, (count, 2), minval=-1.0, maxval=1.0) * (cell / 2 - radius)[:, None]
        points = jnp.concatenate([starts, goals])[:, :2]
        gap = jnp.min(jnp.linalg.norm(place[:, None] - points[None], axis=-1), axis=1) - radius
        here = (jax.random.uniform(k_here, (count,)) < chance) & (gap >= keep)
        trees = jnp.where(here[:, None], jnp.concatenate([place, radius[:, None]], axis=1), stand_in)
        circles = jnp.concatenate([trees, stand_in])
        return ObstacleArrays(circles, polygons, jnp.asarray(origin), near, no_polygons, cfg.height, cell, cols, cols)

    return sample
