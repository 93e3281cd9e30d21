"""The one unroll: a per-world `limit` freezes the state; collect's shapes; the flight numbers."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import SwarmConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.learn import acting, flights
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import training_scenario_fn

CFG = SwarmConfig()


@pytest.fixture(scope="module")
def env():
    return SwarmEnv(3, training_scenario_fn(3), CFG)


def noisy_goto(state, key):
    """Go-to-goal plus noise from the step's key: equal results need equal keys step by step."""
    return goto_policy_fn(CFG.drone)(state, key) + 0.3 * jax.random.normal(key, state.pos.shape)


def leaves_equal(a, b) -> None:
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))


def test_unroll_with_a_limit_freezes_the_state_after_it(env):
    state = jax.jit(env.reset)(jax.random.PRNGKey(0))
    key, steps, limit = jax.random.PRNGKey(1), 12, 5
    keys = jax.random.split(key, steps)  # step t of the limited run draws keys[t]
    observe = lambda s, a, n: (n.pos, n.t)  # noqa: E731
    final, (pos, t) = jax.jit(lambda s, k, lim: acting.unroll(env, noisy_goto, s, k, steps, observe, lim))(
        state, key, jnp.asarray(limit)
    )
    # an unroll of exactly `limit` steps whose step t also draws keys[t]
    exact, (exact_pos, _) = jax.jit(lambda s, k: acting.unroll(env, lambda s, _: noisy_goto(s, keys[s.t]), s, k, limit, observe))(
        state, key
    )
    leaves_equal(final, exact)  # every field of the state, bit for bit
    assert int(final.t) == limit
    np.testing.assert_array_equal(np.asarray(pos)[:limit], np.asarray(exact_pos))
    np.testing.assert_array_equal(np.asarray(t), [*range(1, limit + 1)] + [limit] * (steps - limit))
    np.testing.assert_array_equal(np.asarray(pos)[limit:], np.broadcast_to(np.asarray(exact.pos), (steps - limit, 3, 2)))


def test_collect_shapes_and_rewards(env):
    policy = noisy_goto
    worlds, horizon = 4, 7
    batch = jax.jit(lambda k: acting.collect(env, policy, k, worlds, horizon))(jax.random.PRNGKey(2))
    assert isinstance(batch, acting.Transitions)
    assert batch.obs.shape == (horizon, worlds, 3, env.obs_dim)
    assert batch.adjacency.shape == (horizon, worlds, 3, 3)
    assert batch.actions.shape == (horizon, worlds, 3, 2)
    assert batch.rewards.shape == (horizon, worlds)
    # world w's first observation is its reset state's, from split(split(key, worlds)[w])[0]
    k_reset, _ = jax.random.split(jax.random.split(jax.random.PRNGKey(2), worlds)[1])
    first = jax.jit(env.reset)(k_reset)
    np.testing.assert_allclose(np.asarray(batch.obs[0, 1]), np.asarray(first.obs), rtol=1e-6)
    np.testing.assert_array_equal(np.asarray(batch.adjacency[0, 1]), np.asarray(first.adjacency))
    # the worlds differ and the rewards are the paper's (minus summed distances, no collisions far apart)
    assert not np.allclose(np.asarray(batch.obs[0, 0]), np.asarray(batch.obs[0, 1]))
    assert np.all(np.asarray(batch.rewards) <= 0)


def test_episode_summary_and_flight_numbers(env):
    starts = jnp.array([[0.0, 0.0], [3.0, 0.0], [6.0, 0.0]])
    state = jax.jit(env.reset_to)(starts, starts)  # every robot already at its goal, nobody collides
    s = acting.episode_summary(env, state)
    assert int(s["robots_at_goal"]) == 3 and bool(s["success"]) and int(s["collisions"]) == 0 and int(s["safe_robots"]) == 3
    assert float(s["time_to_formation_s"]) == 0.0 and float(s["min_separation_m"]) == pytest.approx(3.0)
    batched = {
        "robots_at_goal": np.array([3, 1]),
        "success": np.array([True, False]),
        "collisions": np.array([0, 2]),
        "safe_robots": np.array([3, 0]),
        "min_separation_m": np.array([1.23456789, np.inf]),
        "time_to_formation_s": np.array([4.56789, np.nan]),
        "mean_dist_m": np.array([0.1, 2.0]),
        "mean_reward": np.array([-1.5, -3.0]),
        "path_ratio": np.array([1.25, np.nan]),
        "obstacle_collisions": np.array([0, 1]),
    }
    assert flights.flight_numbers(batched, 1) == {
        "robots_at_goal": 1, "success": False, "collisions": 2, "safe_robots": 0,
        "min_separation_m": None, "time_to_formation_s": None, "mean_dist_m": 2.0, "mean_reward": -3.0,
        "path_ratio": None, "obstacle_collisions": 1,
    }  # fmt: skip
    rounded = flights.flight_numbers(batched, 0, ndigits=2)
    assert rounded["min_separation_m"] == 1.23 and rounded["time_to_formation_s"] == 4.57
    assert type(rounded["robots_at_goal"]) is int and type(rounded["success"]) is bool


def test_eval_stats():
    summary = {
        "success": jnp.array([True, False, True, True]),
        "collisions": jnp.array([0, 3, 0, 1]),
        "robots_at_goal": jnp.array([3, 1, 3, 2]),
        "mean_reward": jnp.array([-1.0, -2.0, -3.0, -4.0]),
    }
    assert acting.eval_stats(summary) == {"eval_success": 0.75, "eval_collisions": 4, "eval_at_goal": 2.25, "eval_reward": -2.5}
    assert set(acting.eval_stats(summary, prefix="held_out_")) == {
        "held_out_success", "held_out_collisions", "held_out_at_goal", "held_out_reward",
    }  # fmt: skip


def test_collect_labels_every_visited_state_with_the_teachers_clipped_action(env):
    from swarm_sim.control.reactive import reactive_policy_fn

    reactive = reactive_policy_fn(CFG.drone)
    # the policy collecting is the teacher itself, so each label is the action taken, clipped as the env clips it
    batch = jax.jit(lambda k: acting.collect(env, reactive, k, 2, 6, teacher=reactive))(jax.random.PRNGKey(3))
    assert batch.labels.shape == batch.actions.shape == (6, 2, 3, 2)
    np.testing.assert_allclose(np.asarray(batch.labels), np.clip(np.asarray(batch.actions), -1.0, 1.0), atol=1e-6)
    assert np.abs(np.asarray(batch.actions)).max() > 1.0  # the clip was exercised
    plain = jax.eval_shape(lambda k: acting.collect(env, reactive, k, 2, 6), jax.random.PRNGKey(3))  # its fields, not run
    assert plain.labels is None and plain.robot_rewards is None
