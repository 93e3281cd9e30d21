"""Swarm metrics computed from positions: collisions, separation, distance to goals.

Collisions are counted over all pairs from the dense distance matrix, the
same matrix the graph is built from; `tests/unit/test_metrics.py` checks the count
against a brute-force double loop, also at N = 1000.
"""

from __future__ import annotations

import jax.numpy as jnp

from swarm_sim.core.types import Array


def pairwise_distances(pos: Array) -> Array:
    """(N, N) distances between robots; the diagonal is +inf so self-pairs never count."""
    diff = pos[:, None, :] - pos[None, :, :]
    dist = jnp.sqrt(jnp.maximum(jnp.sum(diff * diff, axis=-1), 1e-18))
    return jnp.where(jnp.eye(pos.shape[0], dtype=bool), jnp.inf, dist)


def collision_pairs(dist: Array, delta: float) -> Array:
    """Number of unordered pairs closer than delta."""
    return jnp.sum(dist < delta) // 2


def step_metrics(pos: Array, goals: Array, dist: Array, delta: float, epsilon: float) -> dict[str, Array]:
    """Per-step scalars of one world."""
    to_goal = jnp.linalg.norm(pos - goals, axis=-1)
    n = pos.shape[0]
    return {
        "collisions": collision_pairs(dist, delta),
        "min_separation": jnp.min(dist) if n > 1 else jnp.array(jnp.inf),
        "mean_dist": jnp.mean(to_goal),
        "max_dist": jnp.max(to_goal),
        "at_goal": jnp.sum(to_goal <= epsilon),
        "sum_dist": jnp.sum(to_goal),
    }


def reward(metrics: dict[str, Array], beta: float) -> Array:
    """The paper's centralised reward: -beta on any collision, else minus the summed distances to goals."""
    return jnp.where(metrics["collisions"] > 0, -beta, -metrics["sum_dist"])


def first_progress(m: dict[str, Array], robots: int, beta: float) -> dict[str, Array]:
    """The fields of a world's first state that follow from its metrics `m` (both graph paths build them here)."""
    formed = m["at_goal"] == robots
    return dict(
        reward=reward(m, beta),
        metrics=m,
        min_separation=m["min_separation"],
        formation_step=jnp.where(formed, 0, -1),
        t=jnp.array(0),
    )


def next_progress(state, m: dict[str, Array], robots: int, beta: float) -> dict[str, Array]:
    """The same fields one control step after `state` (an env.EnvState), from the new step's metrics `m`."""
    t = state.t + 1
    formed = (state.formation_step < 0) & (m["at_goal"] == robots)
    return dict(
        reward=reward(m, beta),
        metrics=m,
        min_separation=jnp.minimum(state.min_separation, m["min_separation"]),
        formation_step=jnp.where(formed, t, state.formation_step),
        t=t,
    )


STATUS_FLYING, STATUS_AT_GOAL, STATUS_COLLISION = 0, 1, 2
"""Per-robot status codes of flights and recordings."""


def robot_status(pos: Array, goals: Array, dist: Array, delta: float, epsilon: float) -> Array:
    """(N,) int8 status of every robot: in collision (closer than delta to another), else at its goal, else flying."""
    at_goal = jnp.linalg.norm(pos - goals, axis=-1) <= epsilon
    colliding = jnp.any(dist < delta, axis=-1)
    return jnp.where(colliding, STATUS_COLLISION, jnp.where(at_goal, STATUS_AT_GOAL, STATUS_FLYING)).astype(jnp.int8)
