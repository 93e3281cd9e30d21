"""The networks: the GCN's permutation equivariance (Theorem 1), any N, the Gaussian head, padded taps, the baselines'
MLPs, and actor_policy_of (params -> policy)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import PolicyConfig, SwarmConfig
from swarm_sim.learn.networks import (
    JointActor,
    JointCritic,
    MLPPolicy,
    actor_policy_of,
    gaussian_log_prob,
    init_params,
    make_policy,
    pad_taps,
)
from swarm_sim.task import graph, metrics


@pytest.mark.parametrize("shift", sorted(graph.SHIFTS))
@pytest.mark.parametrize("seed", range(3))
def test_permutation_equivariance(shift, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(4, 30))
    model = make_policy(PolicyConfig(hops=3, hidden=(16, 8)), 2)
    params = init_params(model, jax.random.PRNGKey(seed), 6)
    params = jax.tree_util.tree_map(lambda p: p * 30.0, params)  # large weights: a non-trivial map
    obs = jnp.asarray(rng.normal(size=(n, 6)), jnp.float32)
    pos = jnp.asarray(rng.uniform(0, 10, (n, 2)), jnp.float32)
    adj = graph.knn_adjacency(metrics.pairwise_distances(pos), int(rng.integers(1, 4)))
    s = graph.shift_operator_fn(shift)(adj)
    perm = rng.permutation(n)
    p = jnp.eye(n)[perm]  # (P x)_i = x_perm[i]
    mean, log_std = model.apply(params, obs, s)
    mean_p, log_std_p = model.apply(params, p @ obs, p @ s @ p.T)
    np.testing.assert_allclose(mean_p, mean[perm], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(log_std_p, log_std[perm])
    assert float(jnp.std(mean)) > 1e-3  # outputs differ between robots: the test could fail


def test_odd_actor_turns_with_the_plane_and_is_still_at_rest():
    """PolicyConfig.odd: negating every observation (the plane turned by 180 degrees) negates the mean, an all-zero
    observation commands exactly 0, and the parameters are those of the plain GCN (same checkpoint layout)."""
    rng = np.random.default_rng(4)
    n = 12
    plain, odd = make_policy(PolicyConfig(), 2), make_policy(PolicyConfig(odd=True), 2)
    params = init_params(plain, jax.random.PRNGKey(2), 6)
    leaves, tree = jax.tree_util.tree_flatten(params)
    draws = [jnp.asarray(rng.normal(size=x.shape), x.dtype) for x in leaves]
    params = jax.tree_util.tree_unflatten(tree, draws)  # random weights and biases (biases start at 0): f(0) != 0
    assert jax.tree_util.tree_structure(init_params(odd, jax.random.PRNGKey(2), 6)) == jax.tree_util.tree_structure(params)
    obs = jnp.asarray(rng.normal(size=(n, 6)), jnp.float32)
    pos = jnp.asarray(rng.uniform(0, 8, (n, 2)), jnp.float32)
    s = graph.normalized_laplacian(graph.knn_adjacency(metrics.pairwise_distances(pos), 3))
    mean, _ = odd.apply(params, obs, s)
    mirrored, _ = odd.apply(params, -obs, s)
    np.testing.assert_allclose(mirrored, -mean, atol=1e-6)
    at_rest, _ = odd.apply(params, jnp.zeros((n, 6)), s)
    assert float(jnp.max(jnp.abs(at_rest))) == 0.0
    plain_rest, _ = plain.apply(params, jnp.zeros((n, 6)), s)
    assert float(jnp.max(jnp.abs(plain_rest))) > 1e-2  # without it the biases command a drift: the test could fail
    plain_mean, _ = plain.apply(params, obs, s)
    plain_mirror, _ = plain.apply(params, -obs, s)
    np.testing.assert_allclose(mean, 0.5 * (plain_mean - plain_mirror), atol=1e-5)


def test_same_parameters_serve_any_n():
    model = make_policy(PolicyConfig(), 2)
    params = init_params(model, jax.random.PRNGKey(0), 6, robots=3)
    for n in (1, 3, 101):
        mean, _ = model.apply(params, jnp.ones((n, 6)), jnp.eye(n))
        assert mean.shape == (n, 2)


def test_gaussian_log_prob_hand_computed():
    mean = jnp.array([[0.5, -1.0]])
    log_std = jnp.log(jnp.array([[2.0, 0.5]]))
    a = jnp.array([[1.5, -0.5]])
    # per axis: -0.5 ((a-m)/s)^2 - log s - 0.5 log(2 pi)
    expected = (-0.5 * 0.25 - math.log(2.0) - 0.5 * math.log(2 * math.pi)) + (
        -0.5 * 1.0 - math.log(0.5) - 0.5 * math.log(2 * math.pi)
    )
    assert float(gaussian_log_prob(mean, log_std, a)[0]) == pytest.approx(expected, rel=1e-6)
    g_mean, g_log_std = jax.grad(lambda m, ls: gaussian_log_prob(m, ls, a).sum(), argnums=(0, 1))(mean, log_std)
    # d/dm = (a - m) / s^2 ; d/dlog s = ((a - m)/s)^2 - 1
    np.testing.assert_allclose(g_mean, [[1.0 / 4.0, 0.5 / 0.25]], rtol=1e-6)
    np.testing.assert_allclose(g_log_std, [[0.25 - 1.0, 1.0 - 1.0]], atol=1e-6)


def test_padded_taps_are_the_same_policy():
    rng = np.random.default_rng(1)
    n = 9
    obs = jnp.asarray(rng.normal(size=(n, 6)), jnp.float32)
    pos = jnp.asarray(rng.uniform(0, 6, (n, 2)), jnp.float32)
    shift = graph.normalized_laplacian(graph.knn_adjacency(metrics.pairwise_distances(pos), 2))
    wide = make_policy(PolicyConfig(hops=3), 2)
    for hops in (1, 2):
        model = make_policy(PolicyConfig(hops=hops), 2)
        params = jax.tree_util.tree_map(lambda p: p * 20.0, init_params(model, jax.random.PRNGKey(hops), 6))
        want, _ = model.apply(params, obs, shift)
        got, _ = wide.apply(pad_taps(params, hops, 3), obs, shift)
        np.testing.assert_allclose(got, want, rtol=1e-5, atol=1e-5)
        assert float(jnp.std(want)) > 1e-2


def test_joint_actor_and_critic_shapes():
    actor, critic = JointActor(action_dim=2), JointCritic()
    obs = jnp.ones((4, 6))
    pa = actor.init(jax.random.PRNGKey(0), obs, jnp.eye(4))
    mean, log_std = actor.apply(pa, obs, jnp.eye(4))
    assert mean.shape == log_std.shape == (4, 2)
    # centralised: one robot's observation moves every robot's action
    bumped, _ = actor.apply(jax.tree_util.tree_map(lambda p: p * 50.0, pa), obs.at[0].set(3.0), jnp.eye(4))
    base, _ = actor.apply(jax.tree_util.tree_map(lambda p: p * 50.0, pa), obs, jnp.eye(4))
    assert float(jnp.min(jnp.abs(bumped - base).sum(-1))) > 0
    assert critic.apply(critic.init(jax.random.PRNGKey(1), obs), obs).shape == ()


def test_mlp_policy_is_per_robot_and_ignores_the_graph():
    model = MLPPolicy(action_dim=2, hidden=(16,))
    params = jax.tree_util.tree_map(lambda p: p * 20.0, init_params(model, jax.random.PRNGKey(0), 6))
    rng = np.random.default_rng(0)
    obs = jnp.asarray(rng.normal(size=(5, 6)), jnp.float32)
    a, _ = model.apply(params, obs, jnp.eye(5))
    b, _ = model.apply(params, obs, graph.normalized_laplacian(jnp.ones((5, 5)) - jnp.eye(5)))
    np.testing.assert_array_equal(a, b)  # no communication: another shift operator changes nothing
    c, _ = model.apply(params, obs.at[0].set(3.0), jnp.eye(5))
    np.testing.assert_array_equal(c[1:], a[1:])  # one robot's observation moves only its own action
    assert float(jnp.max(jnp.abs(c[0] - a[0]))) > 0


def test_actor_policy_of_is_the_mean_or_a_seeded_sample():
    rng = np.random.default_rng(4)
    pos = jnp.asarray(rng.uniform(0, 4, (4, 2)), jnp.float32)
    # a policy reads only the state's observations and graph
    state = SimpleNamespace(
        obs=jnp.asarray(rng.normal(size=(4, 6)), jnp.float32), adjacency=graph.knn_adjacency(metrics.pairwise_distances(pos), 2)
    )
    shift = SwarmConfig().graph.shift
    model = make_policy(PolicyConfig(hidden=(8,), init_log_std=-1.0), 2)
    params = jax.tree_util.tree_map(lambda p: p * 10.0, init_params(model, jax.random.PRNGKey(1), 6))
    mean, log_std = model.apply(params, state.obs, graph.shift_operator_fn(shift)(state.adjacency))
    assert float(jnp.std(mean)) > 1e-3
    key = jax.random.PRNGKey(2)
    det = actor_policy_of(model, shift, deterministic=True)(params)
    np.testing.assert_array_equal(np.asarray(det(state, key)), np.asarray(mean))
    sample = actor_policy_of(model, shift, deterministic=False)(params)
    expected = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    np.testing.assert_allclose(np.asarray(sample(state, key)), np.asarray(expected), rtol=1e-6, atol=1e-7)
    assert not np.allclose(np.asarray(sample(state, jax.random.PRNGKey(3))), np.asarray(sample(state, key)))
