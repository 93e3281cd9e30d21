"""Collision counting and separation against brute force."""

from __future__ import annotations

import itertools

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim import metrics


def brute_force_collisions(pos: np.ndarray, delta: float) -> tuple[int, float]:
    count, closest = 0, np.inf
    for i, j in itertools.combinations(range(len(pos)), 2):
        d = float(np.sqrt(np.sum((pos[i] - pos[j]) ** 2)))
        closest = min(closest, d)
        count += d < delta
    return count, closest


@pytest.mark.parametrize("n, dim, side", [(2, 2, 0.5), (17, 2, 3.0), (60, 3, 3.0), (1000, 2, 40.0)])
def test_collision_count_equals_brute_force(n, dim, side):
    rng = np.random.default_rng(n)
    pos = rng.uniform(0, side, (n, dim)).astype(np.float32)
    delta = 0.3
    dist = metrics.pairwise_distances(jnp.asarray(pos))
    count, closest = brute_force_collisions(pos.astype(np.float64), delta)
    assert count > 0 or n == 2
    assert int(metrics.collision_pairs(dist, delta)) == count
    m = metrics.step_metrics(jnp.asarray(pos), jnp.asarray(pos), dist, delta, 0.2)
    assert float(m["min_separation"]) == pytest.approx(closest, rel=1e-5)
    assert int(m["at_goal"]) == n


def test_reward_is_the_papers():
    pos = jnp.array([[0.0, 0.0], [5.0, 0.0]])
    goals = jnp.array([[3.0, 4.0], [5.0, 1.0]])
    m = metrics.step_metrics(pos, goals, metrics.pairwise_distances(pos), 0.3, 0.2)
    assert float(metrics.reward(m, 100.0)) == pytest.approx(-6.0)
    close = jnp.array([[0.0, 0.0], [0.1, 0.0]])
    m = metrics.step_metrics(close, goals, metrics.pairwise_distances(close), 0.3, 0.2)
    assert float(metrics.reward(m, 100.0)) == -100.0
