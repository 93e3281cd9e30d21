"""The environment's step: action clipping and the velocity limit."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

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


@pytest.mark.slow
def test_closing_velocity_channel_is_observed_the_same_on_the_dense_and_sparse_paths():
    from swarm_sim.config import GraphConfig
    from swarm_sim.config.scale import ScaleConfig
    from swarm_sim.task.scenarios import density_scenario_fn

    cfg = SwarmConfig(graph=GraphConfig(k=3, proximity="inverse", closing_velocity=True))
    scn = density_scenario_fn(24, swap_fraction=0.0, area_per_robot=1.5)
    dense = SwarmEnv(24, scn, cfg)
    sparse = SwarmEnv(24, scn, cfg, dense.physics, scale=ScaleConfig(sparse_from=1, linear_from=10**9))
    assert dense.obs_dim == sparse.obs_dim == 8 and not dense.sparse and sparse.sparse
    action = jax.random.uniform(jax.random.PRNGKey(1), (24, 2), minval=-1.0, maxval=1.0)
    a, b = jax.jit(dense.reset)(jax.random.PRNGKey(0)), jax.jit(sparse.reset)(jax.random.PRNGKey(0))
    dense_step, sparse_step = jax.jit(dense.step), jax.jit(sparse.step)
    for _ in range(3):
        a, b = dense_step(a, action), sparse_step(b, action)
    assert a.obs.shape == (24, 8) and float(jnp.max(jnp.abs(a.obs[:, 6:]))) > 0.01  # robots 1 m apart close in
    np.testing.assert_allclose(np.asarray(b.obs), np.asarray(a.obs), atol=1e-4)


@pytest.mark.slow
def test_a_radius_graph_steps_on_the_sparse_path_under_jit_as_on_the_dense_one():
    """The sparse radius graph's bound is a Python number even inside a trace (it once raised under jit)."""
    from swarm_sim.config import GraphConfig
    from swarm_sim.config.scale import ScaleConfig

    cfg = SwarmConfig(graph=GraphConfig(kind="radius", radius=1.5))
    dense = SwarmEnv(8, training_scenario_fn(8), cfg)
    sparse = SwarmEnv(8, training_scenario_fn(8), cfg, dense.physics, scale=ScaleConfig(sparse_from=1, linear_from=10**9))
    action = jax.random.uniform(jax.random.PRNGKey(1), (8, 2), minval=-1.0, maxval=1.0)
    run = lambda env: jax.jit(lambda k: env.step(env.reset(k), action))(jax.random.PRNGKey(0))  # noqa: E731
    a, b = run(dense), run(sparse)
    assert int(jnp.sum(a.adjacency)) > 0  # some robots are neighbours: the channels compared below are not all zero
    np.testing.assert_allclose(np.asarray(b.obs), np.asarray(a.obs), atol=1e-4)
    assert int(b.contacts.collided_pairs()) == int(a.contacts.collided_pairs())
