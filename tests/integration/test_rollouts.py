"""The environment under the one unroll: batched rollouts for any N in one jit, determinism, 1001 robots, far goals."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from swarm_sim.apps.fly import FlightRequest, build_scenario, fly
from swarm_sim.config import SwarmConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.learn import acting, flights
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import training_scenario_fn


def batched_rollout_fn(env: SwarmEnv, policy_fn, steps: int):
    """jit(keys (W, 2)) -> (final states, positions (W, T, N, dim), mean goal distances at reset (W,)) of W worlds
    from env.reset."""

    def one(key):
        k_reset, k_run = jax.random.split(key)
        first = env.reset(k_reset)
        final, pos = acting.unroll(env, policy_fn, first, k_run, steps, lambda s, a, n: n.pos)
        return final, pos, first.metrics["mean_dist"]

    return jax.jit(jax.vmap(one))


@pytest.mark.parametrize("robots", [1, 8])  # a robot without neighbours, and robots with more than k = 2 others
def test_batched_rollout_any_n_under_one_jit(robots):
    cfg = SwarmConfig()
    env = SwarmEnv(robots, training_scenario_fn(robots), cfg)
    run = batched_rollout_fn(env, goto_policy_fn(cfg.drone), steps=60)
    keys = jax.random.split(jax.random.PRNGKey(0), 4)
    final, pos, start_dist = run(keys)
    assert pos.shape == (4, 60, robots, 2)
    assert np.all(np.isfinite(np.asarray(pos)))
    np.testing.assert_array_equal(np.asarray(pos[:, -1]), np.asarray(final.pos))
    assert np.all(np.asarray(final.metrics["mean_dist"]) < np.asarray(start_dist))  # everybody got closer to its goal
    again, _, _ = run(keys)
    np.testing.assert_array_equal(np.asarray(final.pos), np.asarray(again.pos))  # same seed, same result


def test_thousand_robots_step_without_nan(monkeypatch):
    # a program of the 5 steps alone, not of the 64 of fly's bucket: at 1001 robots the padding was most of the time
    monkeypatch.setattr(flights, "FLY_STEP_BUCKET", 1)
    robots = 1001
    scn = build_scenario(robots, "grid", "random", seed=0)
    summary, traj = fly(scn, FlightRequest(duration=0.5, keep_trajectory=True))
    assert traj["pos"].shape == (5, robots, 2) and np.all(np.isfinite(traj["pos"]))
    assert summary["robots"] == robots


def test_gcn_reaches_goals_100_m_away():
    scn = build_scenario(5, "line", "line", seed=0, distance=100.0)
    assert np.min(np.linalg.norm(scn.goals - scn.starts, axis=1)) > 95
    summary, _ = fly(scn, FlightRequest())
    assert summary["robots_at_goal"] == 5 and summary["collisions"] == 0
