"""Scenario samplers (pure JAX): where robots start and where their goals are.

`training_scenario_fn` is the training distribution. A share of the worlds
(half by default) are swaps: robots on a circle fly to the antipodal points, so every straight path
crosses the centre and the policy must learn from its neighbours to get
through. The others fly from a jittered circle to a randomly permuted
line or circle of goals offset from the start. Distances run from about 1 m to
7 m, beyond `goal_clip`, so the policy also sees saturated goal offsets.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.core.types import Array, ScenarioFn

MAX_LINE_EXTENT = 5.0  # m


def _ring(key: Array, n: int, radius: Array, jitter: float) -> Array:
    k1, k2 = jax.random.split(key)
    phase = jax.random.uniform(k1, (), maxval=2 * jnp.pi)
    ang = phase + 2 * jnp.pi * jnp.arange(n) / n
    pts = radius * jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=1)
    return pts + jax.random.uniform(k2, (n, 2), minval=-jitter, maxval=jitter)


def training_scenario_fn(
    robots: int, dim: int = 2, altitude: float = 1.0, min_spacing: float = 1.2, swap_fraction: float = 0.5
) -> ScenarioFn:
    """key -> (starts, goals), each (robots, dim)."""
    r_min = max(1.5, min_spacing / (2 * math.sin(math.pi / robots))) if robots > 1 else 1.5
    # The line of goals is at most MAX_LINE_EXTENT long, so every goal stays reachable within a training episode
    # as N grows (spacing never below min_spacing).
    max_line_spacing = max(min_spacing, min(2.5, MAX_LINE_EXTENT / max(robots - 1, 1)))

    def sample(key: Array) -> tuple[Array, Array]:
        k_mode, k_r, k_start, k_goal, k_perm, k_off, k_rot, k_sp = jax.random.split(key, 8)
        radius = jax.random.uniform(k_r, (), minval=r_min, maxval=r_min + 1.0)
        starts = _ring(k_start, robots, radius, 0.25)
        swap_goals = -starts + jax.random.uniform(k_goal, (robots, 2), minval=-0.25, maxval=0.25)
        # a line of goals, rotated and offset, in random order
        spacing = jax.random.uniform(k_sp, (), minval=min_spacing, maxval=max_line_spacing)
        line = (jnp.arange(robots) - (robots - 1) / 2) * spacing
        rot = jax.random.uniform(k_rot, (), maxval=2 * jnp.pi)
        line = jnp.stack([line * jnp.cos(rot), line * jnp.sin(rot)], axis=1)
        offset = jax.random.uniform(k_off, (2,), minval=-2.0, maxval=2.0)
        line_goals = jax.random.permutation(k_perm, line) + offset
        goals = jnp.where(jax.random.bernoulli(k_mode, swap_fraction), swap_goals, line_goals)
        return lift(starts, dim, altitude), lift(goals, dim, altitude)

    return sample


def fixed_scenario_fn(starts: np.ndarray, goals: np.ndarray, dim: int = 2, altitude: float = 1.0) -> ScenarioFn:
    """The same (starts, goals) for every key: for flying a given formation."""
    s, g = lift(jnp.asarray(starts, jnp.float32), dim, altitude), lift(jnp.asarray(goals, jnp.float32), dim, altitude)
    return lambda key: (s, g)


def lift(points: Array, dim: int, altitude: float) -> Array:
    """2-D points to the simulation's coordinates: unchanged in planar mode, at `altitude` in 3-D."""
    if dim == 2:
        return points
    return jnp.concatenate([points, jnp.full(points.shape[:-1] + (1,), altitude, points.dtype)], axis=-1)


def lift_layouts(points: list, dim: int, altitude: float) -> Array:
    """NumPy layouts (each (N, 2) or (N, dim)) as one float32 batch (F, N, dim) at `altitude` (`lift`)."""
    return lift(jnp.asarray(np.stack(points), jnp.float32), dim, altitude)


def jittered_grid(key: Array, n: int, area_per_robot: float, gap: float) -> Array:
    """n points of a square grid with `area_per_robot` m^2 per cell, each jittered within its cell so that any two
    stay at least `gap` apart, the grid's cells chosen at random when it has more cells than n."""
    cols = math.ceil(math.sqrt(n))
    cell = math.sqrt(area_per_robot)
    k_pick, k_jit = jax.random.split(key)
    pick = jax.random.permutation(k_pick, cols * cols)[:n]
    centres = jnp.stack([pick % cols, pick // cols], axis=1).astype(jnp.float32) * cell - (cols - 1) * cell / 2
    jitter = (cell - gap) / 2
    return centres + jax.random.uniform(k_jit, (n, 2), minval=-jitter, maxval=jitter)


def density_scenario_fn(
    robots: int, dim: int = 2, altitude: float = 1.0, swap_fraction: float = 0.5, area_per_robot: float = 4.0
) -> ScenarioFn:
    """key -> (starts, goals): constant density. A share `swap_fraction` of worlds are antipodal swaps on a circle
    2 m apart along it; the rest start on one jittered grid of `area_per_robot` per robot and fly to the cells of
    another in random order (paths cross), as the `random` flights do (task/formations.random_pairs)."""
    radius = max(1.5, 2.0 / (2 * math.sin(math.pi / robots))) if robots > 1 else 1.5

    def sample(key: Array) -> tuple[Array, Array]:
        k_mode, k_start, k_goal, k_ring = jax.random.split(key, 4)
        grid_starts = jittered_grid(k_start, robots, area_per_robot, 1.0)
        grid_goals = jittered_grid(k_goal, robots, area_per_robot, 1.0)
        ring = _ring(k_ring, robots, jnp.asarray(radius), 0.1)
        swap = jax.random.bernoulli(k_mode, swap_fraction)
        starts, goals = jnp.where(swap, ring, grid_starts), jnp.where(swap, -ring, grid_goals)
        return lift(starts, dim, altitude), lift(goals, dim, altitude)

    return sample
