"""Obstacle sensing in the env: the observation ends in what each robot senses, the same on the dense and the sparse
path and against every obstacle; training worlds draw their own forests; ORCA's pruned obstacles change nothing."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import SwarmConfig, TrainConfig
from swarm_sim.config.obstacles import SensingConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.sim.obstacles import Obstacles, stack_arrays
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.obstacle_sensing import sense_all
from swarm_sim.task.scenarios import fixed_scenario_fn

TREES = Obstacles(circles=np.array([[0.0, 0.6, 0.4], [2.0, -0.5, 0.3]]), boxes=np.array([[-2.0, 0.0, 0.2, 1.0, 0.3]]))
STARTS = np.array([[-1.0, 0.0], [0.0, -0.2], [1.2, 0.0], [3.0, 1.0]])
GOALS = STARTS[::-1] + np.array([0.0, 2.5])


def env_of(sensing: SensingConfig, sparse: bool, obstacles=TREES) -> SwarmEnv:
    swarm = SwarmConfig(sensing=sensing)
    scale = ScaleConfig(sparse_from=1 if sparse else 10**9, linear_from=10**9)
    return SwarmEnv(4, fixed_scenario_fn(STARTS, GOALS), swarm, scale=scale, obstacles=obstacles)


def steps(env: SwarmEnv, count: int = 3, sensing: SensingConfig | None = None):
    """The first state and `count` more, every robot speeding up along +x and +y, as NumPy arrays (slicing them
    compiles nothing); with `sensing` also what each state's robots sense (sense_all), computed in the same program.
    `count` 0: the reset alone (a program without the step)."""

    def run(key):
        first = env.reset(key)
        states = jax.tree_util.tree_map(lambda a: a[None], first)
        if count:
            _, rest = jax.lax.scan(lambda s, _: (env.step(s, jnp.full((4, 2), 0.7)),) * 2, first, None, length=count)
            states = jax.tree_util.tree_map(lambda a, b: jnp.concatenate([a, b]), states, rest)
        sensed = None if sensing is None else jax.vmap(lambda s: sense_all(sensing, s.pos, s.obstacles))(states)
        return states, sensed

    states, sensed = jax.device_get(jax.jit(run)(jax.random.PRNGKey(0)))
    return [jax.tree_util.tree_map(lambda x, t=t: x[t], states) for t in range(count + 1)], sensed


@functools.cache
def plain_steps():
    """`steps` of the env without sensing (both parameters of the test below compare against it)."""
    return steps(env_of(SensingConfig(), False))[0]


@pytest.mark.slow
@pytest.mark.parametrize("sensing,count", [(SensingConfig(kind="points", count=3), 0), (SensingConfig(kind="rays", count=8), 3)])
def test_sensed_features_end_the_observation_alike_on_both_paths(sensing, count):
    """Each kind's features end the dense path's observation, the rays' through 3 steps (the points' at reset: the
    step observes with the same SwarmEnv.features_with), and the sparse path's observation equals the dense one's
    for the rays (both paths append the features with that one function, whatever the kind: the points' sparse
    program would check it again, at the price of its compilation)."""
    dense = env_of(sensing, False)
    (dense_states, sensed) = steps(dense, count, sensing=sensing)
    if count:
        sparse = env_of(sensing, True)
        assert sparse.obs_dim == dense.obs_dim
        for d, s in zip(dense_states, steps(sparse)[0], strict=True):
            np.testing.assert_allclose(d.obs, s.obs, atol=1e-6)
    assert dense.obs_dim == SwarmConfig().obs_dim + sensing.width(2)
    for d, p, senses in zip(dense_states, plain_steps()[: count + 1], sensed, strict=True):
        assert d.obs.shape == (4, dense.obs_dim)
        np.testing.assert_allclose(d.obs[:, : p.obs.shape[1]], p.obs, atol=1e-6)  # the rest of it as without sensing
        np.testing.assert_allclose(d.obs[:, p.obs.shape[1] :], senses, atol=1e-5)
    assert np.count_nonzero(d.obs[:, p.obs.shape[1] :]) > 0  # robots beside the trees sense them


def test_a_sensing_env_without_obstacles_senses_nothing():
    sensing = SensingConfig(kind="points", count=2)
    state = jax.jit(env_of(sensing, False, obstacles=None).reset)(jax.random.PRNGKey(0))
    np.testing.assert_array_equal(state.obs[:, -4:], 0.0)


def test_each_world_flies_its_own_layout():
    """Layouts stacked to one shape, one per world through reset_to: each world's touches and senses are its own."""
    sensing = SensingConfig(kind="points", count=2)
    env = env_of(sensing, False, obstacles=None)
    layouts = [TREES, Obstacles(circles=np.array([[1.2, 0.0, 0.2]]))]
    stacked = stack_arrays(layouts)
    starts, goals = jnp.asarray(STARTS, jnp.float32), jnp.asarray(GOALS, jnp.float32)
    first = jax.jit(jax.vmap(lambda o: env.reset_to(starts, goals, obstacles=o)))(stacked)
    for w, layout in enumerate(layouts):
        alone = jax.jit(env_of(sensing, False, obstacles=layout).reset)(jax.random.PRNGKey(0))
        np.testing.assert_allclose(first.obs[w], alone.obs, atol=1e-5)
        np.testing.assert_array_equal(first.ever_touched[w], alone.ever_touched)


def test_training_worlds_draw_their_own_forests_and_sense_them():
    from swarm_sim.learn.agents.common import training_envs

    tc = TrainConfig(robots=4, obstacles="forest", obstacle_density=0.2)
    env, eval_env = training_envs(tc, SwarmConfig(sensing=SensingConfig(kind="points")))
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(1), 3))
    trees = np.asarray(states.obstacles.circles[..., 0] < 1e5).sum(axis=1)
    assert np.all(trees > 10) and len(set(trees.tolist())) > 1  # every world a forest, not the same one
    assert not np.array_equal(states.obstacles.circles[0], states.obstacles.circles[1])
    assert eval_env.obstacle_sampler is env.obstacle_sampler
    plain, _ = training_envs(TrainConfig(robots=4), SwarmConfig())
    plain_pos = jax.jit(jax.vmap(plain.reset))(jax.random.split(jax.random.PRNGKey(1), 3)).pos
    np.testing.assert_array_equal(states.pos, plain_pos)  # the forest's draws leave the scenario's alone


def test_orca_gets_only_the_trees_in_reach_and_flies_the_same():
    """RVO2 builds ORCA lines from obstacles within time_horizon_obst x speed + radius only: the pruned forest gives
    the same velocities as every tree."""
    pytest.importorskip("pyrvo")
    from swarm_sim.control.orca import ORCA, near_circles, obstacle_polygons, orca_velocities

    rng = np.random.default_rng(0)
    circles = np.column_stack([rng.uniform(-8, 8, (80, 2)), rng.uniform(0.2, 0.5, 80)])
    pos = rng.uniform(-6, 6, (6, 2))
    pos = pos[np.min(np.linalg.norm(pos[:, None] - circles[None, :, :2], axis=-1) - circles[:, 2], axis=1) > 0.5]
    pref = rng.uniform(-1, 1, pos.shape)
    radius, reach = 0.3, ORCA.time_horizon_obst * 1.0 + 0.3
    kept = near_circles(circles, pos, reach)
    assert 0 < len(kept) < len(circles) // 2
    polys = np.zeros((1, 3, 2)) + 1e6
    every = orca_velocities(pos, np.zeros_like(pos), pref, ORCA, radius, 1.0, 0.1, obstacle_polygons(circles, polys))
    pruned = orca_velocities(pos, np.zeros_like(pos), pref, ORCA, radius, 1.0, 0.1, obstacle_polygons(kept, polys))
    np.testing.assert_allclose(pruned, every, atol=1e-5)
