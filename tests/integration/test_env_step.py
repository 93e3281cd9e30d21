"""The environment's step: action clipping and the velocity limit; a radius graph with the closing-velocity channel
on the sparse path as on the dense one."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.config import SwarmConfig
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import training_scenario_fn


def test_action_clipping_and_velocity_limit():
    cfg = SwarmConfig()
    env = SwarmEnv(2, training_scenario_fn(2), cfg)
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    step = jax.jit(env.step)
    for _ in range(5):
        state = step(state, jnp.full((2, 2), 50.0))  # huge actions: clipped to dv_max per step, v_max overall
    assert np.allclose(np.asarray(state.cmd), cfg.drone.v_max)
    state = step(state, jnp.full((2, 2), -50.0))
    assert np.allclose(np.asarray(state.cmd), cfg.drone.v_max - cfg.drone.dv_max)
    assert int(state.t) == 6


def test_a_radius_graph_with_the_closing_velocity_channel_steps_on_the_sparse_path_under_jit_as_on_the_dense_one():
    """Reset and three steps in one program per path: the same observations, the closing-velocity channel among
    them, and collisions. The sparse radius graph's bound is a Python number even inside a trace (it once raised
    under jit). The knn graph's sparse path is test_sparse_env's; both graphs' neighbour velocities against their
    (N, N) forms are test_sparse_lists'."""
    from swarm_sim.config import GraphConfig
    from swarm_sim.config.scale import ScaleConfig
    from swarm_sim.task.scenarios import density_scenario_fn

    cfg = SwarmConfig(graph=GraphConfig(kind="radius", radius=1.5, proximity="inverse", closing_velocity=True))
    scn = density_scenario_fn(8, swap_fraction=0.0, area_per_robot=1.5)
    dense = SwarmEnv(8, scn, cfg)
    sparse = SwarmEnv(8, scn, cfg, dense.physics, scale=ScaleConfig(sparse_from=1, linear_from=10**9))
    assert dense.obs_dim == sparse.obs_dim == 8 and not dense.sparse and sparse.sparse
    action = jax.random.uniform(jax.random.PRNGKey(1), (8, 2), minval=-1.0, maxval=1.0)

    def run(env):
        three = lambda s: jax.lax.fori_loop(0, 3, lambda _, s: env.step(s, action), s)  # noqa: E731
        return jax.jit(lambda k: three(env.reset(k)))(jax.random.PRNGKey(0))

    a, b = run(dense), run(sparse)
    assert int(jnp.sum(a.adjacency)) > 0  # some robots are neighbours: the channels compared below are not all zero
    assert a.obs.shape == (8, 8) and float(jnp.max(jnp.abs(a.obs[:, 6:]))) > 0.01  # robots 1 m apart close in
    np.testing.assert_allclose(np.asarray(b.obs), np.asarray(a.obs), atol=1e-4)
    assert int(b.contacts.collided_pairs()) == int(a.contacts.collided_pairs())
