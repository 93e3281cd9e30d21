"""Distances from robots to obstacle surfaces (pure JAX, over sim/obstacles.py's fixed-size `ObstacleArrays`).

A robot touches an obstacle when its centre comes closer to the obstacle's surface than its collision radius (inside
one counts too). Distances are signed: negative inside. A robot is tested against the obstacles its cell of the
obstacles' static grid lists (sim/obstacles.py): every obstacle within ObstacleConfig.reach of it, and a few beyond,
which are then farther than reach. So a step costs O(N m), m the most obstacles a cell lists, on the dense and the
sparse path alike, not O(N M); `all_surfaces` is the test against every obstacle (the reference).

In 3-D a robot above a prism's top is that far from it (the top face); in the plane every robot flies below it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from swarm_sim.core.types import Array
from swarm_sim.sim.obstacles import ObstacleArrays


def _cross(a: Array, b: Array) -> Array:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def circle_surfaces(xy: Array, circles: Array) -> tuple[Array, Array]:
    """(signed distance (N, C), outward unit normal (N, C, 2)) from points `xy` (N, 2) to circles (C, 3), or to
    each point's own circles (N, C, 3)."""
    circles = circles if circles.ndim == 3 else circles[None]
    off = xy[:, None, :] - circles[..., :2]
    norm = jnp.sqrt(jnp.maximum(jnp.sum(off * off, axis=-1), 1e-18))
    return norm - circles[..., 2], off / norm[..., None]


def polygon_surfaces(xy: Array, polygons: Array) -> tuple[Array, Array]:
    """(signed distance (N, P), outward unit normal (N, P, 2)) from points `xy` (N, 2) to convex counterclockwise
    polygons (P, V, 2), or to each point's own polygons (N, P, V, 2): the nearest point of any edge; inside when left
    of (or on) every edge. An edge of length 0 (padding) is a point, and on the left of everything."""
    a = polygons if polygons.ndim == 4 else polygons[None]  # (N or 1, P, V, 2)
    edge = jnp.roll(a, -1, axis=2) - a
    p = xy[:, None, None, :] - a  # (N, P, V, 2)
    length2 = jnp.sum(edge * edge, axis=-1)
    t = jnp.clip(jnp.sum(p * edge, axis=-1) / jnp.maximum(length2, 1e-18), 0.0, 1.0)
    off = p - t[..., None] * edge  # from the edge's nearest point to the robot
    dist2 = jnp.sum(off * off, axis=-1)
    nearest = jnp.argmin(dist2, axis=-1)  # (N, P)
    dist = jnp.sqrt(jnp.maximum(jnp.min(dist2, axis=-1), 1e-18))
    direction = jnp.take_along_axis(off, nearest[..., None, None], axis=2)[:, :, 0] / dist[..., None]
    inside = jnp.all(_cross(edge, p) >= 0.0, axis=-1)
    return jnp.where(inside, -dist, dist), jnp.where(inside[..., None], -direction, direction)


def grid_rows(xy: Array, obstacles: ObstacleArrays) -> Array:
    """(N,) int32 row of the grid's tables for points `xy` (N, 2): their cell's, or the empty last row outside."""
    ij = jnp.floor((xy - obstacles.origin) / obstacles.cell).astype(jnp.int32)
    inside = (ij[:, 0] >= 0) & (ij[:, 0] < obstacles.cols) & (ij[:, 1] >= 0) & (ij[:, 1] < obstacles.rows)
    return jnp.where(inside, ij[:, 1] * obstacles.cols + ij[:, 0], obstacles.cols * obstacles.rows)


def surfaces(pos: Array, obstacles: ObstacleArrays) -> tuple[Array, Array]:
    """(signed distance (N, m), outward unit normal in the plane (N, m, 2)) to the obstacles each robot's grid cell
    lists, circles first (slots past a cell's list hold the far stand-in). Every obstacle within reach is among them.
    In 3-D the distance is to the prism (its top face above `height`); the normal stays horizontal."""
    return prism_surfaces(pos, *listed(pos, obstacles), obstacles.height)


def listed(pos: Array, obstacles: ObstacleArrays) -> tuple[Array, Array]:
    """(circles (N, Kc, 3), polygons (N, Kp, V, 2)): the obstacles each robot's grid cell lists (every one within
    reach of it; slots past a cell's list hold the far stand-ins)."""
    o = jax.tree_util.tree_map(jnp.asarray, obstacles)  # host arrays (an env's first state) gather as device ones
    row = grid_rows(pos[:, :2], o)
    return o.circles[o.near_circles[row]], o.polygons[o.near_polygons[row]]


def all_surfaces(pos: Array, obstacles: ObstacleArrays) -> tuple[Array, Array]:
    """`surfaces` against every obstacle, (N, C + P + 2) with the two stand-ins: O(N M), the grid's reference."""
    return prism_surfaces(pos, obstacles.circles, obstacles.polygons, obstacles.height)


def prism_surfaces(pos: Array, circles: Array, polygons: Array, height: float) -> tuple[Array, Array]:
    """(signed distance (N, m), outward normal in the plane (N, m, 2)) from robots `pos` (N, dim) to prisms of
    `height` on circles (C, 3) or (N, C, 3) and polygons (P, V, 2) or (N, P, V, 2), circles first."""
    xy = pos[:, :2]
    d_c, n_c = circle_surfaces(xy, circles)
    d_p, n_p = polygon_surfaces(xy, polygons)
    dist, normal = jnp.concatenate([d_c, d_p], axis=1), jnp.concatenate([n_c, n_p], axis=1)
    if pos.shape[1] == 3:
        above = jnp.maximum(pos[:, 2:3] - height, 0.0)
        dist = jnp.where(above > 0, jnp.sqrt(jnp.maximum(dist, 0.0) ** 2 + above**2), dist)
    return dist, normal


def nearest_surface(pos: Array, obstacles: ObstacleArrays) -> Array:
    """(N,) signed distance from every robot to the nearest obstacle surface, exact within reach (beyond it, some
    distance beyond reach)."""
    return jnp.min(surfaces(pos, obstacles)[0], axis=1)


def touching(pos: Array, obstacles: ObstacleArrays, radius: float) -> Array:
    """(N,) bool: robots whose centre is closer than `radius` (the collision radius) to an obstacle's surface."""
    return nearest_surface(pos, obstacles) < radius
