"""The losses by hand: reward-to-go advantages, GAE, PPO's clipped surrogate, GPG's REINFORCE loss with any actor."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.learn import losses
from swarm_sim.learn.acting import Transitions
from swarm_sim.learn.networks import MLPPolicy, gaussian_log_prob


def test_reward_to_go_advantages():
    rewards = jnp.array([[1.0, 0.0], [1.0, 0.0], [1.0, 2.0]])  # (T, W)
    adv = np.asarray(losses.reward_to_go_advantages(rewards, 0.5))
    rtg = np.array([[1.75, 0.5], [1.5, 1.0], [1.0, 2.0]])
    centred = rtg - rtg.mean(axis=1, keepdims=True)
    np.testing.assert_allclose(adv, centred / centred.std(), rtol=1e-5)


def test_clipped_surrogate_hand_computed():
    ratio = jnp.array([1.5, 0.5, 1.1, 0.7])
    adv = jnp.array([1.0, 1.0, -1.0, -1.0])
    old = jnp.zeros(4)
    # min(r A, clip(r, 0.8, 1.2) A): 1.2 (clipped), 0.5, -1.1, -0.8 (clipped)
    value = losses.clipped_surrogate(jnp.log(ratio), old, adv, 0.2)
    assert float(value) == pytest.approx((1.2 + 0.5 - 1.1 - 0.8) / 4, abs=1e-6)
    grad = jax.grad(lambda lp: losses.clipped_surrogate(lp, old, adv, 0.2))(jnp.log(ratio))
    # d(r A)/d logp = r A / 4 where unclipped; 0 where the clip is active
    np.testing.assert_allclose(grad, [0.0, 0.5 / 4, -1.1 / 4, 0.0], atol=1e-6)


def test_gae_hand_computed():
    rewards = jnp.array([[1.0], [2.0]])
    values = jnp.array([[0.5], [1.0]])
    # deltas: 2 - 1 = 1 (value after the horizon is 0); 1 + 0.9 * 1 - 0.5 = 1.4; A0 = 1.4 + 0.9 * 0.8 * 1
    np.testing.assert_allclose(losses.gae(rewards, values, 0.9, 0.8), [[2.12], [1.0]], rtol=1e-6)
    # lambda = 1: discounted return minus the value
    np.testing.assert_allclose(losses.gae(rewards, values, 0.9, 1.0), [[1 + 0.9 * 2 - 0.5], [1.0]], rtol=1e-6)


def test_policy_gradient_loss_by_hand_with_a_per_robot_mlp():
    """VPG's loss is GPG's REINFORCE loss: -mean over (T, W) of the joint log-probability times the advantage."""
    model = MLPPolicy(action_dim=2, hidden=(8,))
    params = model.init(jax.random.PRNGKey(0), jnp.zeros((3, 6)), jnp.eye(3))
    rng = np.random.default_rng(0)
    batch = Transitions(
        obs=jnp.asarray(rng.normal(size=(3, 2, 3, 6)), jnp.float32),
        adjacency=jnp.ones((3, 2, 3, 3)),
        actions=jnp.asarray(rng.normal(size=(3, 2, 3, 2)), jnp.float32),
        rewards=jnp.asarray(rng.normal(size=(3, 2)), jnp.float32),
    )

    def joint_log_prob(p, obs, adjacency, action):
        mean, log_std = model.apply(p, obs, adjacency)
        return jnp.sum(gaussian_log_prob(mean, log_std, action))

    gamma = 0.99
    loss, stats = losses.policy_gradient_loss(params, batch, joint_log_prob, gamma)
    adv = losses.reward_to_go_advantages(batch.rewards, gamma)
    mean, log_std = jax.vmap(jax.vmap(lambda o: model.apply(params, o, jnp.eye(3))))(batch.obs)
    lp = gaussian_log_prob(mean, log_std, batch.actions).sum(-1)
    assert float(loss) == pytest.approx(float(-jnp.mean(lp * adv)), rel=1e-5)
    assert float(stats["reward"]) == pytest.approx(float(jnp.mean(batch.rewards)), rel=1e-6)
    grads = jax.grad(lambda p: losses.policy_gradient_loss(p, batch, joint_log_prob, gamma)[0])(params)
    assert all(float(jnp.abs(g).max()) > 0 for g in jax.tree_util.tree_leaves(grads))


def test_ppo_samples_flatten_and_standardise():
    rng = np.random.default_rng(1)
    t, w, n = 4, 3, 2
    batch = Transitions(
        obs=jnp.asarray(rng.normal(size=(t, w, n, 6)), jnp.float32),
        adjacency=jnp.ones((t, w, n, n)),
        actions=jnp.asarray(rng.normal(size=(t, w, n, 2)), jnp.float32),
        rewards=jnp.asarray(rng.normal(size=(t, w)), jnp.float32),
    )
    joint_log_prob = lambda p, o, a, x: -jnp.sum(x * x)  # noqa: E731
    value = lambda p, o: jnp.sum(o) * 0.1  # noqa: E731
    s = losses.ppo_samples(None, batch, joint_log_prob, value, 0.5, 0.9, 0.8)
    assert s.obs.shape == (t * w, n, 6) and s.actions.shape == (t * w, n, 2) and s.adv.shape == (t * w,)
    values = np.asarray(batch.obs).sum(axis=(2, 3)) * 0.1
    adv = np.asarray(losses.gae(batch.rewards * 0.5, jnp.asarray(values), 0.9, 0.8))
    np.testing.assert_allclose(s.returns, (adv + values).reshape(-1), rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(s.adv, (adv.reshape(-1) - adv.mean()) / adv.std(), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(s.logp, -(np.asarray(batch.actions) ** 2).sum(axis=(2, 3)).reshape(-1), rtol=1e-6)


def test_imitation_loss_is_the_mean_squared_distance_to_the_teacher():
    from swarm_sim.learn.losses import RobotSamples

    labels = jnp.array([[[1.0, 0.0], [0.0, -1.0]]])  # (S=1, N=2, D=2)
    mb = RobotSamples(
        obs=jnp.zeros((1, 2, 3)), adjacency=jnp.zeros((1, 2, 2)), actions=jnp.zeros((1, 2, 2)),
        logp=jnp.zeros((1, 2)), adv=jnp.zeros((1, 2)), returns=jnp.zeros((1, 2)), labels=labels,
    )  # fmt: skip
    mean_of = lambda params, obs, adjacency: jnp.full((2, 2), params)  # noqa: E731
    # robot 0: (0.5 - 1)^2 + 0.5^2 = 0.5; robot 1: 0.5^2 + 1.5^2 = 2.5; mean over robots 1.5
    assert float(losses.imitation_loss(0.5, mb, mean_of)) == pytest.approx(1.5)
    assert float(losses.imitation_loss(0.0, mb.replace(labels=jnp.zeros_like(labels)), mean_of)) == 0.0


def test_barrier_loss_weighs_the_command_the_mean_action_makes():
    """The barrier loss reads cmd + dv_max x mean (unclipped) against the constraints: robot 0 may not close on its
    neighbour (n . u >= 0 with n = +x), robot 1 has no constraint in force."""
    from swarm_sim.learn.losses import RobotSamples
    from swarm_sim.task.shield import Barriers

    barriers = Barriers(
        cmd=jnp.array([[[-0.2, 0.0], [0.0, 0.0]]]),  # (S=1, N=2, D=2)
        normals=jnp.array([[[[1.0, 0.0]], [[0.0, 0.0]]]]),  # (S, N, k=1, D)
        bounds=jnp.array([[[0.0], [-jnp.inf]]]),  # (S, N, k)
    )
    zeros = jnp.zeros((1, 2))
    mb = RobotSamples(
        obs=jnp.zeros((1, 2, 3)), adjacency=jnp.zeros((1, 2, 2)), actions=jnp.zeros((1, 2, 2)), logp=zeros,
        adv=zeros, returns=zeros, barriers=barriers,
    )  # fmt: skip
    mean_of = lambda params, obs, adjacency: jnp.full((2, 2), params)  # noqa: E731
    # robot 0: u_x = -0.2 + 0.5 x a; a = -1.6 (past the clip) gives -1.0: shortfall 1.0, over 2 robots 0.5
    assert float(losses.barrier_loss(-1.6, mb, mean_of, 0.5)) == pytest.approx(0.5)
    assert float(losses.barrier_loss(0.4, mb, mean_of, 0.5)) == 0.0  # u_x = 0: on the constraint
    assert float(jax.grad(losses.barrier_loss)(-1.6, mb, mean_of, 0.5)) < 0  # more action brakes: the loss falls


def test_teacher_weight_falls_linearly_to_zero_over_its_share():
    from swarm_sim.config.agents import GPPOConfig
    from swarm_sim.learn.agents.gppo import teacher_weight

    cfg = GPPOConfig(teacher="reactive", teacher_coef=2.0, teacher_share=0.5)
    weights = [float(teacher_weight(cfg, jnp.asarray(u), 100)) for u in (0, 25, 50, 90)]
    assert weights == pytest.approx([2.0, 1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="unknown teacher"):
        GPPOConfig(teacher="goto")  # go-to-goal teaches nothing a policy lacks
