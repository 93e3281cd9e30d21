"""Distances from robots to obstacle surfaces (pure JAX, over sim/obstacles.py's fixed-size `ObstacleArrays`).

A robot touches an obstacle when its centre comes closer to the obstacle's surface than its collision radius (inside
one counts too). Distances are signed: negative inside. Every robot is tested against every obstacle, O(N M) per
step with M obstacles, on the dense and the sparse path alike: a few flops per pair, far below a step's physics for
the layouts `fly` builds (a 10% forest around 1,024 robots holds about 800 trees). Range sensing (issue 26) is to
read the obstacles near a robot from a cell list instead.

In 3-D a robot above a prism's top is that far from it (the top face); in the plane every robot flies below it.
"""

from __future__ import annotations

import jax.numpy as jnp

from swarm_sim.sim.obstacles import ObstacleArrays
from swarm_sim.types import Array


def _cross(a: Array, b: Array) -> Array:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def circle_surfaces(xy: Array, circles: Array) -> tuple[Array, Array]:
    """(signed distance (N, C), outward unit normal (N, C, 2)) from points `xy` (N, 2) to circles (C, 3)."""
    off = xy[:, None, :] - circles[None, :, :2]
    norm = jnp.sqrt(jnp.maximum(jnp.sum(off * off, axis=-1), 1e-18))
    return norm - circles[None, :, 2], off / norm[..., None]


def polygon_surfaces(xy: Array, polygons: Array) -> tuple[Array, Array]:
    """(signed distance (N, P), outward unit normal (N, P, 2)) from points `xy` (N, 2) to convex counterclockwise
    polygons (P, V, 2): the nearest point of any edge; inside when left of (or on) every edge. An edge of length 0
    (padding) is a point, and on the left of everything."""
    a = polygons[None]  # (1, P, V, 2)
    edge = jnp.roll(polygons, -1, axis=1)[None] - a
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


def surfaces(pos: Array, obstacles: ObstacleArrays) -> tuple[Array, Array]:
    """(signed distance (N, M), outward unit normal in the plane (N, M, 2)) to every obstacle, circles first; M =
    C + P. In 3-D the distance is to the prism (its top face above `height`); the normal stays horizontal."""
    xy = pos[:, :2]
    d_c, n_c = circle_surfaces(xy, obstacles.circles)
    d_p, n_p = polygon_surfaces(xy, obstacles.polygons)
    dist, normal = jnp.concatenate([d_c, d_p], axis=1), jnp.concatenate([n_c, n_p], axis=1)
    if pos.shape[1] == 3:
        above = jnp.maximum(pos[:, 2:3] - obstacles.height, 0.0)
        dist = jnp.where(above > 0, jnp.sqrt(jnp.maximum(dist, 0.0) ** 2 + above**2), dist)
    return dist, normal


def nearest_surface(pos: Array, obstacles: ObstacleArrays) -> Array:
    """(N,) signed distance from every robot to the nearest obstacle surface."""
    return jnp.min(surfaces(pos, obstacles)[0], axis=1)


def touching(pos: Array, obstacles: ObstacleArrays, radius: float) -> Array:
    """(N,) bool: robots whose centre is closer than `radius` (the collision radius) to an obstacle's surface."""
    return nearest_surface(pos, obstacles) < radius
