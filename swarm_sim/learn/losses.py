"""Losses: pure functions of parameters and data, as in Brax's `agents/ppo/losses.py`.

Shapes: T control steps, W worlds, N robots, F observation features, D action axes, S = T x W samples.
`joint_log_prob(params, obs (N, F), adjacency (N, N), action (N, D)) -> ()` is the log-probability of one world's
joint action (the sum over its robots); `value(params, obs (N, F)) -> ()` a critic's value of one world's state.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.core.types import Array
from swarm_sim.learn.acting import Transitions
from swarm_sim.task.shield import Barriers, shortfall

JointLogProb = Callable[..., Array]


def reward_to_go_advantages(rewards: Array, gamma: float) -> Array:
    """Discounted reward-to-go (T, W), minus the mean over worlds at each step, over its std."""

    def back(carry, r):
        carry = r + gamma * carry
        return carry, carry

    _, rtg = jax.lax.scan(back, jnp.zeros(rewards.shape[1:]), rewards, reverse=True)
    centred = rtg - jnp.mean(rtg, axis=1, keepdims=True)
    return centred / (jnp.std(centred) + 1e-8)


def policy_gradient_loss(params, batch: Transitions, joint_log_prob: JointLogProb, gamma: float):
    """GPG's REINFORCE loss: every robot's log-probability weighted by the same team advantage (T, W)."""
    adv = reward_to_go_advantages(batch.rewards, gamma)
    lp = jax.vmap(jax.vmap(lambda o, a, x: joint_log_prob(params, o, a, x)))(batch.obs, batch.adjacency, batch.actions)
    loss = -jnp.mean(lp * jax.lax.stop_gradient(adv))
    return loss, {"loss": loss, "reward": jnp.mean(batch.rewards)}


def gae(rewards: Array, values: Array, gamma: float, lam: float) -> Array:
    """Generalised advantage estimates (T, W) for rewards and values (T, W).

    Episodes end at the horizon, as in GPG's reward-to-go, so the value after the last step is 0.
    """
    next_values = jnp.concatenate([values[1:], jnp.zeros_like(values[:1])], axis=0)
    deltas = rewards + gamma * next_values - values

    def back(carry, delta):
        carry = delta + gamma * lam * carry
        return carry, carry

    _, adv = jax.lax.scan(back, jnp.zeros(rewards.shape[1:]), deltas, reverse=True)
    return adv


def clipped_surrogate(logp_new: Array, logp_old: Array, adv: Array, clip: float) -> Array:
    """PPO's objective (to maximise): mean of min(r A, clip(r, 1 - eps, 1 + eps) A), r = exp(logp_new - logp_old)."""
    ratio = jnp.exp(logp_new - logp_old)
    return jnp.mean(jnp.minimum(ratio * adv, jnp.clip(ratio, 1.0 - clip, 1.0 + clip) * adv))


@struct.dataclass
class PPOSamples:
    obs: Array  # (S, N, F)
    adjacency: Array  # (S, N, N)
    actions: Array  # (S, N, D)
    logp: Array  # (S,) joint log-probability under the collecting policy
    adv: Array  # (S,) advantages, standardised over the batch
    returns: Array  # (S,) value targets


def ppo_samples(params, batch: Transitions, joint_log_prob: JointLogProb, value, reward_scale: float, gamma: float, lam: float):
    """Flatten a (T, W) batch into samples with old log-probabilities, GAE advantages and value targets.

    Rewards are multiplied by `reward_scale` for the critic (so value targets stay near [-1, 0]).
    """
    logp = jax.vmap(jax.vmap(lambda o, a, x: joint_log_prob(params, o, a, x)))(batch.obs, batch.adjacency, batch.actions)
    values = jax.vmap(jax.vmap(lambda o: value(params, o)))(batch.obs)
    adv = gae(batch.rewards * reward_scale, values, gamma, lam)
    return flattened(PPOSamples, batch, logp, adv, adv + values)


def flattened(samples_cls, batch, logp: Array, adv: Array, returns: Array):
    """Samples of class `samples_cls` from (T, W, ...) arrays: the first two axes merged, advantages standardised."""
    flat = lambda x: x.reshape((-1,) + x.shape[2:])  # noqa: E731
    adv = flat(adv)
    return samples_cls(
        obs=flat(batch.obs),
        adjacency=flat(batch.adjacency),
        actions=flat(batch.actions),
        logp=flat(logp),
        adv=(adv - jnp.mean(adv)) / (jnp.std(adv) + 1e-8),
        returns=flat(returns),
    )


def ppo_loss(params, mb: PPOSamples, joint_log_prob: JointLogProb, value, clip: float, vf_coef: float):
    """Clipped surrogate plus vf_coef x the value regression, over a minibatch of samples."""
    logp = jax.vmap(lambda o, a, x: joint_log_prob(params, o, a, x))(mb.obs, mb.adjacency, mb.actions)
    values = jax.vmap(lambda o: value(params, o))(mb.obs)
    surrogate = clipped_surrogate(logp, mb.logp, mb.adv, clip)
    value_loss = 0.5 * jnp.mean((values - mb.returns) ** 2)
    loss = -surrogate + vf_coef * value_loss
    log_ratio = logp - mb.logp
    return loss, {
        "loss": loss,
        "value_loss": value_loss,
        "approx_kl": jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio),
        "clip_fraction": jnp.mean(jnp.abs(jnp.exp(log_ratio) - 1.0) > clip),
    }


@struct.dataclass
class RobotSamples:
    obs: Array  # (S, N, F) S = T x W world-steps: the graph couples a step's robots, so they stay together
    adjacency: Array  # (S, N, N)
    actions: Array  # (S, N, D)
    logp: Array  # (S, N) each robot's log-probability under the collecting policy
    adv: Array  # (S, N) per-robot advantages, standardised over the batch
    returns: Array  # (S, N) per-robot value targets
    labels: Array | None = None  # (S, N, D) the teacher's action on each state, if the batch has labels
    barriers: Barriers | None = None  # (S, ...) each state's shield constraints, if the batch has them


def robot_samples(params, batch, rewards: Array, robot_log_prob, value, reward_scale: float, gamma: float, lam: float):
    """Per-robot GAE over a (T, W) batch; `rewards` (T, W, N) is each robot's reward (the team's, broadcast, or its own).

    robot_log_prob(params, obs, adjacency, action) -> (N,); value(params, obs, adjacency) -> (N,).
    """
    over_tw = lambda f: jax.vmap(jax.vmap(f))  # noqa: E731
    logp = over_tw(lambda o, a, x: robot_log_prob(params, o, a, x))(batch.obs, batch.adjacency, batch.actions)
    values = over_tw(lambda o, a: value(params, o, a))(batch.obs, batch.adjacency)
    adv = gae(rewards * reward_scale, values, gamma, lam)
    samples = flattened(RobotSamples, batch, logp, adv, adv + values)
    flat = lambda tree: jax.tree_util.tree_map(lambda x: x.reshape((-1,) + x.shape[2:]), tree)  # noqa: E731
    return samples.replace(labels=flat(batch.labels), barriers=flat(batch.barriers))


def imitation_loss(params, mb: RobotSamples, actor_mean) -> Array:
    """DAgger's regression: mean squared distance between the actor's mean action and the teacher's label, over the
    states the learner itself visited. actor_mean(params, obs, adjacency) -> (N, D)."""
    mean = jax.vmap(lambda o, a: actor_mean(params, o, a))(mb.obs, mb.adjacency)
    return jnp.mean(jnp.sum((mean - mb.labels) ** 2, axis=-1))


def barrier_loss(params, mb: RobotSamples, actor_mean, dv_max: float) -> Array:
    """Mean over robots of how far the command the actor's mean action makes (cmd + dv_max x action, unclipped so a
    saturated action still has a gradient) falls short of the state's shield constraints (task/shield.py shortfall).
    actor_mean(params, obs, adjacency) -> (N, D)."""
    mean = jax.vmap(lambda o, a: actor_mean(params, o, a))(mb.obs, mb.adjacency)
    return jnp.mean(shortfall(mb.barriers.cmd + dv_max * mean, mb.barriers))


def robot_ppo_loss(params, mb: RobotSamples, robot_log_prob, value, entropy, clip: float, vf_coef: float, ent_coef: float):
    """PPO with a ratio per robot: clipped surrogate, value regression and entropy bonus, averaged over robots."""
    logp = jax.vmap(lambda o, a, x: robot_log_prob(params, o, a, x))(mb.obs, mb.adjacency, mb.actions)
    values = jax.vmap(lambda o, a: value(params, o, a))(mb.obs, mb.adjacency)
    surrogate = clipped_surrogate(logp, mb.logp, mb.adv, clip)
    value_loss = 0.5 * jnp.mean((values - mb.returns) ** 2)
    ent = entropy(params)
    loss = -surrogate + vf_coef * value_loss - ent_coef * ent
    log_ratio = logp - mb.logp
    return loss, {
        "loss": loss,
        "value_loss": value_loss,
        "entropy": ent,
        "approx_kl": jnp.mean(jnp.exp(log_ratio) - 1.0 - log_ratio),
        "clip_fraction": jnp.mean(jnp.abs(jnp.exp(log_ratio) - 1.0) > clip),
    }
