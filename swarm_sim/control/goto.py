"""Go-to-goal: every robot flies straight at its goal; no communication, no avoidance."""

from __future__ import annotations

import jax.numpy as jnp

from swarm_sim.config import DroneConfig
from swarm_sim.core.types import Array, PolicyFn
from swarm_sim.task.env import EnvState


def goto_policy_fn(drone: DroneConfig, gain: float = 1.0) -> PolicyFn:
    """Go-to-goal with no communication: fly straight at the goal, v = gain * (goal - p) scaled down to the
    [-v_max, v_max] box (direction kept, so paths are straight lines), reached as fast as dv_max allows."""

    def policy(state: EnvState, key: Array) -> Array:
        v_des = gain * (state.goals - state.pos)
        peak = jnp.max(jnp.abs(v_des), axis=-1, keepdims=True)
        v_des = v_des * jnp.minimum(1.0, drone.v_max / jnp.maximum(peak, 1e-9))
        return (v_des - state.cmd) / drone.dv_max

    return policy
