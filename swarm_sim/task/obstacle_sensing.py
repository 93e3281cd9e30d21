"""Obstacle sensing: what a robot observes of the obstacles around it (pure JAX over sim/obstacles.py's
`ObstacleArrays`; vmap it over worlds).

A fixed-size range observation per robot, in the robot's frame (offsets from its position, on the world's axes like
every other feature of the observation), saturated at SensingConfig.range:

  points  the nearest point of each of the `count` nearest obstacles, as w(d) u: u the unit vector from the robot
          toward that point (the surface's inward normal there), w(d) = clip(1 - d / range, 0, 1) at the signed
          distance d (1 at and inside the surface, 0 beyond range); nearest first; `dim` numbers each (z is 0: every
          obstacle is a vertical prism, and the distance counts its top face for a robot above it)
  rays    `count` horizontal rays at angles 2 pi i / count from +x, each 1 - t / range, t the distance along the ray
          to the first surface it meets (0 inside an obstacle), 0 when none is within range; heights are ignored
          (every robot flies below the prisms' tops)

Points are vectors, so they turn with the world (the odd GCN actor's symmetry holds); rays turn by a permutation when
the world turns by a multiple of 2 pi / count. Both read the obstacles the robot's cell of the static grid lists,
which holds every obstacle within the grid's reach, so the env builds that grid with a reach of at least the sensing
range (`grid_config`) and a step costs O(N m), m the most obstacles a cell lists, on the dense and the sparse path
alike. `sense_all` is the same against every obstacle: O(N M), the reference the tests hold the grid to.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp

from swarm_sim.config.obstacles import ObstacleConfig, SensingConfig
from swarm_sim.core.types import Array
from swarm_sim.sim.obstacles import ObstacleArrays
from swarm_sim.task.obstacle_geometry import listed, prism_surfaces

Sense = Callable[[Array, ObstacleArrays], Array]
"""(positions (N, dim), obstacles) -> features (N, SensingConfig.width(dim))."""


def grid_config(sensing: SensingConfig, cfg: ObstacleConfig = ObstacleConfig()) -> ObstacleConfig:
    """The obstacle grid's settings for an env that senses so: its reach at least the sensing range."""
    if sensing.kind == "none" or sensing.range <= cfg.reach:
        return cfg
    return dataclasses.replace(cfg, reach=sensing.range)


def sense_fn(sensing: SensingConfig, dim: int, every: bool = False) -> Sense | None:
    """The features SensingConfig asks for, from each robot's grid cell (or, `every`, from every obstacle); None for
    'none'."""
    if sensing.kind == "none":
        return None
    near = (lambda pos, o: (o.circles, o.polygons)) if every else listed
    if sensing.kind == "points":
        return lambda pos, o: nearest_points(pos, *near(pos, o), o.height, sensing.count, sensing.range)
    return lambda pos, o: ray_ranges(pos[:, :2], *near(pos, o), sensing.count, sensing.range)


def sense_all(sensing: SensingConfig, pos: Array, obstacles: ObstacleArrays) -> Array:
    """`sense_fn`'s features against every obstacle (the reference)."""
    return sense_fn(sensing, pos.shape[-1], every=True)(pos, obstacles)


def nearest_points(pos: Array, circles: Array, polygons: Array, height: float, count: int, reach: float) -> Array:
    """(N, count x dim) the `points` features (module docstring) among circles and polygons (shared or per robot)."""
    dist, normal = prism_surfaces(pos, circles, polygons, height)  # (N, m), (N, m, 2)
    short = count - dist.shape[1]
    if short > 0:  # fewer obstacles listed than points asked for: the rest read as nothing within range
        dist = jnp.pad(dist, ((0, 0), (0, short)), constant_values=jnp.inf)
        normal = jnp.pad(normal, ((0, 0), (0, short), (0, 0)))
    neg, idx = jax.lax.top_k(-dist, count)
    weight = jnp.clip(1.0 + neg / reach, 0.0, 1.0)  # 1 - d / range
    toward = -jnp.take_along_axis(normal, idx[..., None], axis=1) * weight[..., None]  # (N, count, 2)
    if pos.shape[1] == 3:
        toward = jnp.concatenate([toward, jnp.zeros_like(toward[..., :1])], axis=-1)
    return toward.reshape(pos.shape[0], -1)


def ray_directions(count: int) -> Array:
    """(count, 2) unit directions at angles 2 pi i / count from +x."""
    angle = 2 * math.pi * jnp.arange(count) / count
    return jnp.stack([jnp.cos(angle), jnp.sin(angle)], axis=1)


def ray_ranges(xy: Array, circles: Array, polygons: Array, count: int, reach: float) -> Array:
    """(N, count) the `rays` features (module docstring) from points `xy` (N, 2) among circles and polygons."""
    dirs = ray_directions(count)
    hit = jnp.minimum(circle_hits(xy, circles, dirs), polygon_hits(xy, polygons, dirs))
    return jnp.clip(1.0 - hit / reach, 0.0, 1.0)


def circle_hits(xy: Array, circles: Array, dirs: Array) -> Array:
    """(N, R) distance along each ray `dirs` (R, 2) from `xy` (N, 2) to the first circle (C, 3) or (N, C, 3) it
    meets: 0 from inside one, inf if none."""
    circles = circles if circles.ndim == 3 else circles[None]
    off = xy[:, None, :] - circles[..., :2]  # (N, C, 2) from each centre to the robot
    along = jnp.einsum("ncd,rd->nrc", off, dirs)  # (N, R, C)
    across = off[:, None] - along[..., None] * dirs[None, :, None, :]  # the offset's part across the ray
    radius2 = circles[:, None, :, 2] ** 2
    half_chord2 = radius2 - jnp.sum(across * across, axis=-1)  # stable: no difference of two large squares
    t = -along - jnp.sqrt(jnp.maximum(half_chord2, 0.0))
    inside = jnp.sum(off * off, axis=-1)[:, None] <= radius2
    t = jnp.where(inside, 0.0, jnp.where((half_chord2 >= 0) & (t >= 0), t, jnp.inf))
    return jnp.min(t, axis=-1)


def _cross(a: Array, b: Array) -> Array:
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def polygon_hits(xy: Array, polygons: Array, dirs: Array) -> Array:
    """(N, R) distance along each ray from `xy` to the first convex counterclockwise polygon ((P, V, 2) or
    (N, P, V, 2)) edge it meets: 0 from inside one, inf if none. Padding edges (length 0) are never met."""
    a = polygons if polygons.ndim == 4 else polygons[None]
    edge = jnp.roll(a, -1, axis=2) - a  # (N or 1, P, V, 2)
    w = (a - xy[:, None, None, :])[:, None]  # (N, 1, P, V, 2) from the robot to each vertex
    u = dirs[None, :, None, None, :]  # (1, R, 1, 1, 2)
    denom = _cross(u, edge[:, None])  # (N, R, P, V)
    safe = jnp.where(jnp.abs(denom) > 1e-12, denom, 1.0)
    t = _cross(w, edge[:, None]) / safe
    s = _cross(w, u) / safe
    met = (jnp.abs(denom) > 1e-12) & (s >= 0.0) & (s <= 1.0) & (t >= 0.0)
    t = jnp.min(jnp.where(met, t, jnp.inf), axis=-1)  # (N, R, P)
    inside = jnp.all(_cross(edge, -w[:, 0]) >= 0.0, axis=-1)  # (N, P): left of (or on) every edge
    return jnp.min(jnp.where(inside[:, None], 0.0, t), axis=-1)
