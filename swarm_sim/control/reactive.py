"""The reactive controller: potential fields, go-to-goal plus a push from neighbours within a radius.

The push has a sideways ("swirl") component so that head-on pairs pass each other instead of stopping face to
face. Among obstacles each obstacle's surface pushes too, along its outward normal with the same swirl, so a
robot slides around a tree or along a wall instead of stopping at it. Its gains are a pytree (`ReactiveParams`), so
go-to-goal (gain 0) and the reactive rule fly in one compiled program with different parameters.
"""

from __future__ import annotations

import jax.numpy as jnp
from flax import struct

from swarm_sim.config import DroneConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.core.types import Array, PolicyFn, PolicyOf
from swarm_sim.task import metrics, obstacle_geometry
from swarm_sim.task.env import EnvState


@struct.dataclass
class ReactiveParams:
    """Gains of the reactive controller; a pytree, so several controllers can share one compiled flight."""

    radius: float = 1.2
    """Neighbours closer than this (m) push; below the 2 m formation spacing, so robots at their goals don't."""
    gain: float = 2.0
    """Push (m/s) at the collision distance; 0 turns the controller into go-to-goal exactly."""
    swirl: float = 0.5
    """Sideways share of the push, always to the same side: two robots meeting head-on both veer right."""
    obstacle_radius: float = 0.6
    """Obstacle surfaces closer than this (m) to a robot's centre push it, `gain` at its collision radius; at most
    ObstacleConfig.reach (1 m), within which a robot sees every obstacle."""


REACTIVE = ReactiveParams()
GOTO_AS_REACTIVE = ReactiveParams(gain=0.0)  # adds exactly 0 to goto_policy_fn's action (tested)


def avoidance_velocity(pos: Array, params: ReactiveParams, delta: float) -> Array:
    """(N, dim) repulsive velocity: sum over neighbours j within `radius` of w(d) (u_ij + swirl * rot90(u_ij)).

    u_ij is the unit vector from j to i and w(d) = ((radius - d) / (radius - delta))^2 clipped to [0, 1], so
    the push grows smoothly from 0 at the radius to `gain` at the collision distance. rot90 turns in the x-y
    plane (a 3-D swarm keeps its height component).
    """
    dist = metrics.pairwise_distances(pos)  # +inf on the diagonal: no self-push
    near = dist < params.radius
    d = jnp.where(near, dist, 1.0)
    w = jnp.where(near, jnp.clip((params.radius - d) / (params.radius - delta), 0.0, 1.0) ** 2, 0.0)
    away = jnp.sum(w[..., None] * (pos[:, None, :] - pos[None, :, :]) / d[..., None], axis=1)
    return swirled(away, params)


def swirled(away: Array, params: ReactiveParams) -> Array:
    """gain x (away + swirl x rot90(away)), turned in the x-y plane."""
    side = jnp.zeros_like(away).at[:, 0].set(-away[:, 1]).at[:, 1].set(away[:, 0])
    return params.gain * (away + params.swirl * side)


def obstacle_velocity(pos: Array, obstacles, params: ReactiveParams, radius: float) -> Array:
    """(N, dim) push off obstacle surfaces: sum over obstacles of w(d) (n + swirl * rot90(n)), n the surface's outward
    normal and w(d) = ((obstacle_radius - d) / (obstacle_radius - radius))^2 clipped to [0, 1] at signed distance d."""
    dist, normal = obstacle_geometry.surfaces(pos, obstacles)
    w = jnp.clip((params.obstacle_radius - dist) / (params.obstacle_radius - radius), 0.0, 1.0) ** 2
    away = jnp.sum(w[..., None] * normal, axis=1)  # (N, 2): the push stays in the x-y plane
    return swirled(jnp.zeros_like(pos).at[:, :2].set(away), params)


def reactive_policy_fn(drone: DroneConfig, params: ReactiveParams = REACTIVE, delta: float = 0.3) -> PolicyFn:
    """Potential fields: goto_policy_fn's action plus the avoidance velocity in units of dv_max.

    Uses only state.pos, goals, cmd (through goto) and obstacles; no graph, no learning. The env clips the action to
    [-1, 1] and the commanded velocity to the v_max box, as for every controller.
    """
    goto = goto_policy_fn(drone)

    def policy(state: EnvState, key: Array) -> Array:
        push = avoidance_velocity(state.pos, params, delta)
        if not isinstance(state.obstacles, tuple):  # among obstacles (fixed when the env is built)
            push = push + obstacle_velocity(state.pos, state.obstacles, params, drone.collision_radius)
        return goto(state, key) + push / drone.dv_max

    return policy


def reactive_policy_of(drone: DroneConfig, delta: float) -> PolicyOf:
    """params -> reactive policy: so goto (GOTO_AS_REACTIVE) and reactive (REACTIVE) share one compiled flight."""
    return lambda params: reactive_policy_fn(drone, params, delta)
