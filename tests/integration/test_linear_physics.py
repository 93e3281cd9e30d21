"""The linear physics engine against MuJoCo C and the MJX engine: the same trajectories, and refusal of models
that are not linear."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import DroneConfig
from swarm_sim.sim import linear
from swarm_sim.sim import physics as sim
from swarm_sim.sim.scene import compile_model


@pytest.mark.parametrize("planar", [True, False])
def test_linear_map_is_mujoco_cs_own_step(planar):
    drone = DroneConfig(planar=planar)
    m, _ = sim.drone_block_model(drone)
    lin = linear.identify(m, drone)
    robots, steps = 5, 60
    full = compile_model(robots, drone, home=np.zeros((robots, 2)))
    rng = np.random.default_rng(0)
    q0 = rng.uniform(-3, 3, full.nq)
    cmds = rng.uniform(-drone.v_max, drone.v_max, (steps, full.nu))
    ref = sim.mujoco_c_trajectory(full, q0, cmds, drone.substeps)  # (T, nq), float64
    a, b = np.asarray(lin.a, np.float64), np.asarray(lin.b, np.float64)
    x = np.concatenate([q0.reshape(robots, -1), np.zeros((robots, drone.dim))], axis=1)
    for t in range(steps):
        x = x @ a.T + cmds[t].reshape(robots, -1) @ b.T
        # float32 matrices applied in float64: within float32 rounding of MuJoCo C's own float64 steps
        np.testing.assert_allclose(x[:, : drone.dim].reshape(-1), ref[t], atol=2e-5)


def test_linear_engine_follows_the_mjx_engine():
    drone = DroneConfig()
    m, mx = sim.drone_block_model(drone)
    lin = linear.identify(m, drone)
    robots, steps = 64, 200
    key = jax.random.PRNGKey(0)
    pos = jax.random.uniform(key, (robots, 2), minval=-20, maxval=20)
    cmds = jax.random.uniform(jax.random.PRNGKey(1), (steps, robots, 2), minval=-1, maxval=1)

    def mjx_run(data, cmd):
        data = sim.step_blocks(mx, data, cmd, drone.substeps)
        return data, sim.positions(data, drone)

    def lin_run(data, cmd):
        data = linear.step(lin, data, cmd)
        return data, linear.positions(data, drone)

    _, want = jax.jit(lambda d: jax.lax.scan(mjx_run, d, cmds))(sim.init_blocks(mx, drone, pos, jnp.zeros_like(pos)))
    _, got = jax.jit(lambda d: jax.lax.scan(lin_run, d, cmds))(linear.init(pos, jnp.zeros_like(pos), drone))
    np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=1e-4)  # 200 steps, |p| up to 40 m, float32


def test_models_that_are_not_linear_are_refused():
    drone = DroneConfig()
    m, _ = sim.drone_block_model(drone)
    m.body_gravcomp[:] = 0.0  # the drone falls (3-D) ...
    three_d = DroneConfig(planar=False)
    m3, _ = sim.drone_block_model(three_d)
    m3.body_gravcomp[:] = 0.0
    with pytest.raises(ValueError, match="drifts"):
        linear.identify(m3, three_d)
    m, _ = sim.drone_block_model(drone)
    m.actuator_ctrlrange[:] = [-0.1, 0.1]  # ... or its commands saturate: not linear
    with pytest.raises(ValueError, match="not linear"):
        linear.identify(m, drone)
