"""swarm_sim.interop against swarm-sim's own env, seed for seed: graph PPO's training collection and SwarmEnv's
reset/step give the trajectories and rewards both interfaces give; PettingZoo's own API and seed tests; the JAX
form under jit and vmap, with its auto-reset; render()'s frame."""

from __future__ import annotations

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim import interop
from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.learn import acting
from swarm_sim.learn.agents import gppo
from swarm_sim.task import rewards

ROBOTS, HORIZON, WORLDS = 3, 4, 2
pytestmark = pytest.mark.slow  # each test compiles an MJX step (10-20 s alone on the 2-core CPU)


@pytest.fixture(scope="module")
def native():
    """Graph PPO's training env for 3 robots and the per-robot reward, built as `swarm-sim train --algo gppo
    --reward per_robot` builds it, and its reward."""
    tc = TrainConfig(robots=ROBOTS, horizon=HORIZON, reward="per_robot")
    env = gppo.build(tc, PolicyConfig(), SwarmConfig()).env
    return env, rewards.reward_fn("per_robot", env.cfg)


def random_policy(state, key):
    return jax.random.uniform(key, state.pos.shape, minval=-1.0, maxval=1.0)


def interop_collect(env, key):
    """acting.collect's loop written against the JaxMARL form: per world, reset from one key, then one policy key a
    step; what each step observed, did and earned, (T, W, N, ...)."""

    def one(k):
        k_reset, k_run = jax.random.split(k)
        obs, state = env.reset(k_reset)

        def body(carry, k_step):
            obs, state = carry
            action = random_policy(state, k_step)
            nxt_obs, nxt, reward, done, _ = env.step(k_step, state, env.per_agent(action))
            return (nxt_obs, nxt), (env.stacked(obs), action, env.stacked(reward), done["__all__"])

        return jax.lax.scan(body, (obs, state), jax.random.split(k_run, HORIZON))[1]

    return jax.jit(jax.vmap(one, out_axes=1))(jax.random.split(key, WORLDS))


def test_jax_env_is_graph_ppos_training_collection(native):
    env, reward = native
    key = jax.random.PRNGKey(3)
    batch = jax.jit(lambda k: acting.collect(env, random_policy, k, WORLDS, HORIZON, reward=reward))(key)
    obs, actions, robot_rewards, done = interop_collect(interop.jax_env(robots=ROBOTS, horizon=HORIZON), key)
    np.testing.assert_array_equal(actions, batch.actions)
    np.testing.assert_allclose(obs, batch.obs, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(robot_rewards, batch.robot_rewards, rtol=1e-6, atol=1e-6)
    assert float(jnp.abs(robot_rewards).sum()) > 0  # the robots moved: a reward of zero everywhere would prove nothing
    assert done.tolist() == [[False] * WORLDS] * (HORIZON - 1) + [[True] * WORLDS]


def test_parallel_env_steps_swarm_sims_env(native):
    env, reward = native
    par = interop.parallel_env(robots=ROBOTS, horizon=HORIZON)
    obs, infos = par.reset(seed=11)
    step, reward = jax.jit(env.step), jax.jit(reward)  # programs: op by op (eagerly) they took longer
    state = jax.jit(env.reset)(jax.random.PRNGKey(11))
    rng = np.random.default_rng(0)
    for t in range(HORIZON):
        np.testing.assert_allclose(np.stack([obs[a] for a in par.agents]), state.obs, rtol=1e-6, atol=1e-6)
        action = rng.uniform(-1, 1, (ROBOTS, 2)).astype(np.float32)
        obs, rew, term, trunc, infos = par.step({a: action[i] for i, a in enumerate(par.possible_agents)})
        nxt = step(state, jnp.asarray(action))
        np.testing.assert_allclose([rew[a] for a in par.possible_agents], reward(state, action, nxt), rtol=1e-5, atol=1e-6)
        np.testing.assert_array_equal(par.graph(), nxt.adjacency)
        at_goal = np.linalg.norm(nxt.pos - nxt.goals, axis=-1) <= env.cfg.task.epsilon
        assert [infos[a]["at_goal"] for a in par.possible_agents] == at_goal.tolist()
        assert not any(term.values()) and all(trunc.values()) == (t == HORIZON - 1)
        state = nxt
    assert par.agents == []
    with pytest.raises(RuntimeError, match="call reset"):
        par.step({a: np.zeros(2, np.float32) for a in par.possible_agents})


def test_pettingzoos_own_api_and_seed_tests():
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)  # PettingZoo reports many API lapses as warnings only
        parallel_api_test(interop.parallel_env(robots=ROBOTS, horizon=HORIZON), num_cycles=3 * HORIZON)
        parallel_seed_test(lambda: interop.parallel_env(robots=ROBOTS, horizon=HORIZON), num_cycles=3 * HORIZON)


def test_jax_env_under_jit_and_vmap_auto_resets():
    env = interop.jax_env(robots=ROBOTS, horizon=2)
    keys = jax.random.split(jax.random.PRNGKey(5), WORLDS)
    reset = jax.jit(jax.vmap(env.reset))
    obs, state = reset(keys)
    step = jax.jit(jax.vmap(env.step))
    zero = {a: jnp.full((WORLDS, 2), 0.5) for a in env.agents}
    obs, state, rew, done, infos = step(keys, state, zero)
    assert not bool(done["__all__"].any()) and state.t.tolist() == [1] * WORLDS
    assert infos["adjacency"].shape == (WORLDS, ROBOTS, ROBOTS) and infos["at_goal"].shape == (WORLDS, ROBOTS)
    obs, state, rew, done, infos = step(keys, state, zero)
    assert bool(done["__all__"].all()) and all(bool(done[a].all()) for a in env.agents)
    fresh_obs, fresh = reset(keys)  # the episode ended: the state is a new one drawn from the step's key
    assert state.t.tolist() == [0] * WORLDS
    np.testing.assert_array_equal(state.pos, fresh.pos)
    np.testing.assert_array_equal(obs["drone_1"], fresh_obs["drone_1"])
    one_obs, _ = env.jitted["reset"](keys[1])  # vmap's world 1 is the unbatched call on its key
    np.testing.assert_allclose(fresh_obs["drone_0"][1], one_obs["drone_0"], rtol=1e-6, atol=1e-6)


def test_render_draws_the_flight_so_far():
    par = interop.parallel_env(robots=ROBOTS, horizon=HORIZON, render_mode="rgb_array")
    par.reset(seed=0)
    first = par.render()
    par.step({a: np.ones(2, np.float32) for a in par.agents})
    later = par.render()
    assert first.shape == later.shape and first.shape[2] == 3 and first.dtype == np.uint8
    assert not np.array_equal(first, later)  # the robots moved and the clock advanced
    assert interop.parallel_env(robots=ROBOTS, horizon=HORIZON).render() is None  # no render_mode: nothing drawn
