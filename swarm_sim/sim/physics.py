"""Physics: MJX stepping of a swarm, and the MuJoCo C reference on the same scene.

Why blocks. Drones touch only through the policy (contacts are disabled, see
`scene.py`), so the swarm's dynamics are block-diagonal: one block per drone.
MJX stores the actuator moment matrix densely (nu x nv), which makes a full
N-drone MJX model cost O(N^2) per step (35x worse per robot at N = 1001 than
at N = 11 on the CPU, and 165 s to compile). The `blocks` engine therefore
compiles the one-drone block of the same generated scene (`scene_xml(1)`) and
vmaps `mjx.step` over (robots,), which is exactly the N-drone scene's
dynamics at a flat cost per robot. `tests/integration/test_physics.py` checks it against
MuJoCo C stepping the full N-drone MJCF. The `swarm` engine (the whole MJCF in
MJX) is kept for that comparison and for the benchmark.

These functions step the velocity-mode blocks; sim/dynamics.py wraps them (and the
quadrotor's free-joint blocks) behind one interface. `mujoco_c_closed_loop` is the
quadrotor's MuJoCo C reference, with the onboard controller in the loop.

Every function here is pure: `f(model, data, ...) -> data`.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from swarm_sim.config import DroneConfig
from swarm_sim.sim._mjx import mjx
from swarm_sim.sim._mjx import step as mjx_step
from swarm_sim.sim.scene import compile_model

Array = jax.Array


def drone_block_model(drone: DroneConfig) -> tuple[mujoco.MjModel, mjx.Model]:
    """The one-drone block of the swarm scene, in MuJoCo C and on the JAX device."""
    m = compile_model(1, drone, home=np.zeros((1, 2)))
    # this process's own first device: MJX's default, jax.devices()[0], belongs to process 0 in a multi-process run
    return m, mjx.put_model(m, device=jax.local_devices()[0])


def init_blocks(mx: mjx.Model, drone: DroneConfig, pos: Array, vel: Array) -> mjx.Data:
    """MJX data for a swarm at positions `pos` (robots, dim) with velocities `vel` (robots, dim).

    qpos of a block is the drone's displacement from (0, 0, altitude).
    """
    qpos = pos - _origin(drone)
    base = mjx.make_data(mx)
    return jax.vmap(lambda q, v: base.replace(qpos=q, qvel=v))(qpos, vel)


def step_blocks(mx: mjx.Model, data: mjx.Data, cmd: Array, substeps: int) -> mjx.Data:
    """Advance every drone by `substeps` physics steps holding commanded velocities `cmd` (robots, dim)."""
    data = data.replace(ctrl=cmd)

    def one(d, _):
        return jax.vmap(mjx_step, in_axes=(None, 0))(mx, d), None

    data, _ = jax.lax.scan(one, data, None, length=substeps)
    return data


def positions(data: mjx.Data, drone: DroneConfig) -> Array:
    """World positions (robots, dim) of the drones in `blocks` data."""
    return data.qpos + _origin(drone)


def velocities(data: mjx.Data) -> Array:
    """Velocities (robots, dim)."""
    return data.qvel


def _origin(drone: DroneConfig) -> Array:
    return jnp.array([0.0, 0.0, drone.altitude][: drone.dim])


# ---------------------------------------------------------------- the whole scene
def swarm_step_fn(mx: mjx.Model, substeps: int) -> Callable[[mjx.Data, Array], mjx.Data]:
    """Step function of the full N-drone MJX model (ctrl laid out drone by drone)."""

    def step(d: mjx.Data, cmd: Array) -> mjx.Data:
        d = d.replace(ctrl=cmd.reshape(-1))

        def one(d, _):
            return mjx_step(mx, d), None

        return jax.lax.scan(one, d, None, length=substeps)[0]

    return step


def mujoco_c_trajectory(m: mujoco.MjModel, qpos0: np.ndarray, cmds: np.ndarray, substeps: int) -> np.ndarray:
    """Reference: step the full scene in MuJoCo C. cmds (T, nu); returns qpos (T, nq) after each control step."""
    d = mujoco.MjData(m)
    d.qpos[:] = qpos0
    mujoco.mj_forward(m, d)
    out = np.empty((len(cmds), m.nq))
    for t, c in enumerate(cmds):
        d.ctrl[:] = c
        for _ in range(substeps):
            mujoco.mj_step(m, d)
        out[t] = d.qpos
    return out


def mujoco_c_closed_loop(
    m: mujoco.MjModel, act0: np.ndarray, cmds: np.ndarray, substeps: int, control: Callable, state
) -> np.ndarray:
    """Reference for the quadrotor scene: MuJoCo C (float64) steps the full N-drone scene from its home pose with
    rotor activations `act0`, calling `control(qpos (N, 7), qvel (N, 6), cmd (N, dim), state) -> (thrusts (N, 4),
    state)` (the onboard controller) before every physics step. cmds (T, N, dim); returns qpos (T, nq) after each
    control step."""
    d = mujoco.MjData(m)
    d.act[:] = act0
    mujoco.mj_forward(m, d)
    robots = m.nu // 4
    out = np.empty((len(cmds), m.nq))
    for t, c in enumerate(cmds):
        for _ in range(substeps):
            thrusts, state = control(d.qpos.reshape(robots, 7), d.qvel.reshape(robots, 6), c, state)
            d.ctrl[:] = np.asarray(thrusts, np.float64).reshape(-1)
            mujoco.mj_step(m, d)
        out[t] = d.qpos
    return out
