"""The `linear` physics engine: one control step of the drone block as the exact linear map MuJoCo applies.

Why. A drone block is a point mass on slide joints with gravity compensation, velocity actuators and no contacts,
stepped by MuJoCo's Euler integrator: v' = v + h kv/m (u - v), q' = q + h v'. That is linear in (q, v, u), so
`substeps` physics steps compose to x' = A x + B u with x = (qpos, qvel). At 10,000 robots MJX spends about
20 ms per control step on it on the 2-core CPU; the map costs a few microseconds.

The map is not derived by hand: `identify` steps MuJoCo C on the one-drone block model from basis states and
controls and reads A and B off the results, then checks on random states and controls that the map reproduces
MuJoCo C (a model with anything nonlinear in it, e.g. a control limit reached or contacts, fails that check and is
refused). `tests/integration/test_linear_physics.py` compares whole trajectories with the MJX engine.
Commands within [-v_max, v_max] never reach the actuators' ctrlrange (the env clips them), so the map is exact
wherever the env drives it.
"""

from __future__ import annotations

import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from swarm_sim.config import DroneConfig
from swarm_sim.core.types import Array

CHECK_TOLERANCE = 1e-9  # max |error| of the identified map on random states (float64), relative to the state's size


@struct.dataclass
class LinearMap:
    """x' = x A^T + u B^T per drone, x = (qpos, qvel): one control step of `substeps` physics steps."""

    a: Array  # (2 dim, 2 dim)
    b: Array  # (2 dim, dim)


@struct.dataclass
class LinearData:
    """The state the linear engine keeps per drone (the role of mjx.Data for the MJX engine)."""

    qpos: Array  # (robots, dim) displacement from (0, 0, altitude)
    qvel: Array  # (robots, dim)


def _control_step(m: mujoco.MjModel, qpos: np.ndarray, qvel: np.ndarray, ctrl: np.ndarray, substeps: int) -> np.ndarray:
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
    for _ in range(substeps):
        mujoco.mj_step(m, d)
    return np.concatenate([d.qpos, d.qvel])


def identify(m: mujoco.MjModel, drone: DroneConfig, seed: int = 0) -> LinearMap:
    """A and B of one control step of the one-drone model `m`, read off MuJoCo C; a ValueError if it is not linear."""
    dim, steps = drone.dim, drone.substeps
    zero = np.zeros(dim)
    base = _control_step(m, zero, zero, zero, steps)
    a = np.stack([_control_step(m, e[:dim], e[dim:], zero, steps) - base for e in np.eye(2 * dim)], axis=1)
    scale = 0.5 * drone.v_max  # inside ctrlrange: a control limit would make the map nonlinear
    b = np.stack([(_control_step(m, zero, zero, scale * e, steps) - base) / scale for e in np.eye(dim)], axis=1)
    rng = np.random.default_rng(seed)
    for _ in range(8):
        x = rng.uniform(-5, 5, 2 * dim)
        u = rng.uniform(-drone.v_max, drone.v_max, dim)
        err = np.max(np.abs(_control_step(m, x[:dim], x[dim:], u, steps) - (base + a @ x + b @ u)))
        if err > CHECK_TOLERANCE * (1 + np.max(np.abs(x))):
            raise ValueError(f"the drone block is not linear (error {err:.3g} on a random state): use the mjx engine")
    if np.max(np.abs(base)) > CHECK_TOLERANCE:
        raise ValueError("the drone block drifts at rest (gravity not compensated): use the mjx engine")
    return LinearMap(jnp.asarray(a, jnp.float32), jnp.asarray(b, jnp.float32))


def init(pos: Array, vel: Array, drone: DroneConfig) -> LinearData:
    return LinearData(pos - _origin(drone), vel)


def step(lin: LinearMap, data: LinearData, cmd: Array) -> LinearData:
    """One control step of every drone holding commanded velocities `cmd` (robots, dim)."""
    dim = data.qpos.shape[-1]
    x = jnp.concatenate([data.qpos, data.qvel], axis=-1) @ lin.a.T + cmd @ lin.b.T
    return LinearData(x[:, :dim], x[:, dim:])


def positions(data: LinearData, drone: DroneConfig) -> Array:
    return data.qpos + _origin(drone)


def _origin(drone: DroneConfig) -> Array:
    return jnp.array([0.0, 0.0, drone.altitude][: drone.dim])
