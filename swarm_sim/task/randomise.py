"""Domain randomisation of an env's worlds (config.RandomisationConfig), as pure functions over a small pytree.

Drawn once per world at reset: the physics scales (mass, actuator time constant; sim.dynamics applies them to the
drone block) and a command latency L in 0..latency. Every step: the command applied is the one issued L control
steps earlier (the pending commands start at zero, i.e. hover), and the positions and velocities the policy
observes carry fresh Gaussian noise. Which of these exist is fixed when the env is built; nothing here branches on
a traced value.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.config import RandomisationConfig
from swarm_sim.sim.dynamics import Physical
from swarm_sim.types import Array


@struct.dataclass
class Randomised:
    """One world's draws and what the randomisation carries between steps."""

    physical: Physical | None  # physics scales; None when neither mass nor time constant is randomised
    latency: Array  # () int: control steps between issuing a command and the airframe receiving it
    pending: Array  # (cfg.latency, robots, dim) commands issued 1, 2, ... steps ago, newest first
    key: Array  # the key of the next step's observation noise


def draw(cfg: RandomisationConfig, key: Array, robots: int, dim: int) -> Randomised:
    """A world's randomisation from its reset key."""
    k_mass, k_tau, k_latency, k_noise = jax.random.split(key, 4)
    physical = None
    if cfg.physical:
        physical = Physical(
            mass=jax.random.uniform(k_mass, (), minval=1.0 - cfg.mass, maxval=1.0 + cfg.mass),
            time_constant=jax.random.uniform(k_tau, (), minval=1.0 - cfg.time_constant, maxval=1.0 + cfg.time_constant),
        )
    return Randomised(
        physical=physical,
        latency=jax.random.randint(k_latency, (), 0, cfg.latency + 1),
        pending=jnp.zeros((cfg.latency, robots, dim)),
        key=k_noise,
    )


def delay(cfg: RandomisationConfig, rand: Randomised, cmd: Array) -> tuple[Array, Randomised]:
    """(the command the airframe receives this step, the randomisation with `cmd` queued)."""
    if cfg.latency == 0:
        return cmd, rand
    history = jnp.concatenate([cmd[None], rand.pending], axis=0)  # history[l]: issued l steps ago
    return history[rand.latency], rand.replace(pending=history[: cfg.latency])


def observe(cfg: RandomisationConfig, rand: Randomised, pos: Array, vel: Array) -> tuple[Array, Array, Randomised]:
    """(positions, velocities as the policy sees them, the randomisation with its next noise key)."""
    if cfg.position_noise == 0 and cfg.velocity_noise == 0:
        return pos, vel, rand
    key, k_pos, k_vel = jax.random.split(rand.key, 3)
    pos = pos + cfg.position_noise * jax.random.normal(k_pos, pos.shape, pos.dtype)
    vel = vel + cfg.velocity_noise * jax.random.normal(k_vel, vel.shape, vel.dtype)
    return pos, vel, rand.replace(key=key)
