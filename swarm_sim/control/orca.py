"""ORCA (van den Berg, Guy, Lin and Manocha, "Reciprocal n-body collision avoidance", 2011) through pyrvo.

Every control step the host hands the robots' positions, velocities and preferred velocities (go-to-goal's, so
ORCA aims where go-to-goal would) to RVO2's solver, which returns for each robot the velocity closest to its
preferred one that avoids every neighbour for `time_horizon` seconds; the action is the change of commanded
velocity toward it, clipped by the env like every controller's. The solver is C++ on the host, called from the
rollout with `jax.pure_callback`, so ORCA flies in the same programs as the other controllers (the worlds of a
vmapped batch in one host call per step, one after the other). Planar only: RVO2 is 2-D.

Among obstacles RVO2 also gets every obstacle as a counterclockwise polygon (circles as circumscribed
`CIRCLE_SIDES`-gons, which contain them) and keeps velocities free of them for `time_horizon_obst`; the solver is
built afresh every step, with the circles that may come within RVO2's obstacle reach of a robot (time_horizon_obst x
speed + radius: it builds ORCA lines from those only, so the rest change nothing and would cost their tree's build,
O(M log M)).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_sim.config import DroneConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.types import Array, PolicyFn, PolicyOf
from swarm_sim.sim.obstacles import FAR, circle_polygon
from swarm_sim.task.env import EnvState


@struct.dataclass
class ORCAParams:
    """ORCA's settings (RVO2's agent defaults); static fields, since the host solver reads them as Python numbers."""

    neighbor_dist: float = struct.field(pytree_node=False, default=3.0)
    """Robots within this distance (m) are considered."""
    max_neighbors: int = struct.field(pytree_node=False, default=10)
    """At most this many nearest neighbours per robot."""
    time_horizon: float = struct.field(pytree_node=False, default=2.0)
    """Velocities must be collision-free for this long (s) against other robots."""
    time_horizon_obst: float = struct.field(pytree_node=False, default=1.0)
    """Velocities must be collision-free for this long (s) against obstacles."""
    margin: float = struct.field(pytree_node=False, default=0.15)
    """ORCA's robot radius is delta / 2 plus this (m): pairs keep at least delta + 2 margin apart."""
    turn: float = struct.field(pytree_node=False, default=0.3)
    """The preferred velocity is turned this far (rad) to the right of the goal direction while the goal is more than
    1 m away: symmetric crossings (a swap) otherwise deadlock at the centre, every robot's ORCA velocity cancelling;
    turning all to the same side makes a roundabout of them, the reactive rule's swirl in ORCA's terms."""


ORCA = ORCAParams()


def pyrvo_module():
    """The pyrvo package, or a UserError naming it."""
    try:
        import pyrvo
    except ImportError as exc:  # an optional binary wheel: say which package and how to get it
        raise UserError(
            f"the orca controller needs the package pyrvo, which failed to import ({exc}): pip install pyrvo==0.4.3"
        ) from None
    return pyrvo


CIRCLE_SIDES = 12
"""Sides of the polygon RVO2 gets for a circular obstacle (circumscribed: at most 3.5% wider than the circle)."""


def orca_velocities(
    pos, vel, preferred, params: ORCAParams, radius: float, v_max: float, dt: float, polygons: list = ()
) -> np.ndarray:
    """(N, 2) ORCA velocities for robots at `pos` moving at `vel` that would like `preferred`, from RVO2, among
    obstacle `polygons` (each (V, 2), counterclockwise)."""
    sim = pyrvo_module().RVOSimulator()
    sim.set_time_step(dt)
    horizons = float(params.time_horizon), float(params.time_horizon_obst)
    sim.set_agent_defaults(float(params.neighbor_dist), params.max_neighbors, *horizons, radius, v_max)
    for poly in polygons:
        sim.add_obstacle([(float(x), float(y)) for x, y in poly])
    if len(polygons):
        sim.process_obstacles()
    for p, v, u in zip(np.asarray(pos, np.float64), np.asarray(vel, np.float64), np.asarray(preferred, np.float64), strict=True):
        i = sim.add_agent((float(p[0]), float(p[1])))
        sim.set_agent_velocity(i, (float(v[0]), float(v[1])))
        sim.set_agent_pref_velocity(i, (float(u[0]), float(u[1])))
    sim.do_step()
    out = np.empty((len(pos), 2), np.float32)
    for i in range(len(pos)):
        v = sim.get_agent_velocity(i)
        out[i] = (v.x, v.y)
    return out


def orca_policy_fn(drone: DroneConfig, params: ORCAParams = ORCA, delta: float = 0.3) -> PolicyFn:
    """ORCA toward go-to-goal's preferred velocity (the straight line at up to v_max)."""
    if not drone.planar:
        raise UserError("the orca controller flies planar swarms only (RVO2 is 2-D): drop --3d or choose another controller")
    pyrvo_module()  # fail now, with the package's name, not inside a traced callback
    radius = delta / 2 + params.margin
    speed = drone.v_max  # ORCA bounds the speed (the norm), so its velocity is inside the env's per-axis box too

    def policy(state: EnvState, key: Array) -> Array:
        to_goal = state.goals - state.pos
        preferred = to_goal * jnp.minimum(1.0, speed / jnp.maximum(jnp.linalg.norm(to_goal, axis=-1, keepdims=True), 1e-9))
        far = jnp.linalg.norm(to_goal, axis=-1, keepdims=True) > 1.0
        c, s_ = jnp.cos(-params.turn), jnp.sin(-params.turn)
        turned = jnp.stack([c * preferred[:, 0] - s_ * preferred[:, 1], s_ * preferred[:, 0] + c * preferred[:, 1]], axis=-1)
        preferred = jnp.where(far, turned, preferred)
        shape = jax.ShapeDtypeStruct(state.pos.shape, jnp.float32)
        among = not isinstance(state.obstacles, tuple)  # fixed when the env is built
        shapes = (state.obstacles.circles, state.obstacles.polygons) if among else ()

        def host(pos, vel, pref, *obstacles):  # (..., N, 2) each: every world of the batch in one call from the device
            per_world = [np.reshape(x, (-1, *x.shape[-2:])) for x in (pos, vel, pref)]
            if among:
                circles, polys = obstacles[0].reshape(-1, *obstacles[0].shape[-2:]), obstacles[1]
                polys = polys.reshape(-1, *polys.shape[-3:])
                reach = params.time_horizon_obst * speed + radius  # RVO2 ignores obstacles farther than this
                pos_w = per_world[0]
                per_world.append([
                    obstacle_polygons(near_circles(c, xy, reach), p) for c, p, xy in zip(circles, polys, pos_w, strict=True)
                ])  # fmt: skip
            dt = drone.control_dt
            worlds = [orca_velocities(*w[:3], params, radius, speed, dt, *w[3:]) for w in zip(*per_world, strict=True)]
            return np.stack(worlds).reshape(pos.shape)

        # broadcast_all: one host call per step for all worlds; per world, the calls cost more than RVO2 (docs/learning.md)
        v = jax.pure_callback(host, shape, state.pos, state.vel, preferred, *shapes, vmap_method="broadcast_all")
        return (v - state.cmd) / drone.dv_max

    return policy


def near_circles(circles: np.ndarray, pos: np.ndarray, reach: float) -> np.ndarray:
    """The circles (C, 3) whose circumscribed polygon may come within `reach` of a robot at `pos` (N, 2): RVO2 builds
    its ORCA lines from obstacle edges within reach only, so the rest change nothing and cost their tree's build."""
    if len(circles) == 0 or len(pos) == 0:
        return circles
    gap = np.linalg.norm(circles[None, :, :2] - pos[:, None, :2], axis=-1) - circles[None, :, 2] / np.cos(np.pi / CIRCLE_SIDES)
    return circles[np.min(gap, axis=0) <= reach + 1e-3]


def obstacle_polygons(circles: np.ndarray, polygons: np.ndarray) -> list[np.ndarray]:
    """One world's ObstacleArrays (circles (C, 3), polygons (P, V, 2)) as RVO2's counterclockwise polygons: circles
    circumscribed, padding vertices and the far-away stand-ins of absent kinds (sim/obstacles.py FAR) dropped."""
    out = [circle_polygon(c, CIRCLE_SIDES, circumscribed=True) for c in np.asarray(circles, np.float64) if abs(c[0]) < FAR / 2]
    for poly in np.asarray(polygons, np.float64):
        if abs(poly[0, 0]) < FAR / 2:
            keep = np.any(poly != np.roll(poly, 1, axis=0), axis=1)  # a repeat of the vertex before it is padding
            out.append(poly[keep | (np.arange(len(poly)) == 0)])
    return out


def orca_policy_of(drone: DroneConfig, delta: float) -> PolicyOf:
    """params (ORCAParams) -> ORCA policy, for the flight programs."""
    return lambda params: orca_policy_fn(drone, params, delta)
