"""Controllers: the GCN policy (Flax) with its Gaussian head, and go-to-goal.

A graph filter layer computes sum_{k<K} S^k Z H_k + b: the K taps are stacked
and mixed by one dense map, so the same parameters serve any N and permuting
the robots permutes the outputs (the paper's Theorem 1; tested).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from swarm_sim import graph
from swarm_sim.config import DroneConfig, PolicyConfig
from swarm_sim.env import EnvState, PolicyFn

Array = jax.Array


class GraphFilter(nn.Module):
    """z -> sum_{k=0}^{K-1} S^k z H_k + b for z (N, F), S (N, N)."""

    features: int
    hops: int
    kernel_init: Callable = nn.initializers.lecun_normal()

    @nn.compact
    def __call__(self, z: Array, shift: Array) -> Array:
        taps = [z]
        for _ in range(self.hops - 1):
            taps.append(shift @ taps[-1])
        return nn.Dense(self.features, kernel_init=self.kernel_init)(jnp.concatenate(taps, axis=-1))


ACTIVATIONS = {"tanh": jnp.tanh, "relu": nn.relu}


class GCNPolicy(nn.Module):
    """Layers of graph filters with tanh, then a per-robot Gaussian over the change of commanded velocity."""

    action_dim: int
    hidden: Sequence[int] = (32, 32)
    hops: int = 2
    init_log_std: float = PolicyConfig.init_log_std
    activation: str = PolicyConfig.activation

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> tuple[Array, Array]:
        act = ACTIVATIONS[self.activation]
        z = obs
        for width in self.hidden:
            z = act(GraphFilter(width, self.hops)(z, shift))
        mean = GraphFilter(self.action_dim, self.hops, kernel_init=nn.initializers.normal(0.01))(z, shift)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_dim,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


def make_policy(cfg: PolicyConfig, action_dim: int) -> GCNPolicy:
    return GCNPolicy(
        action_dim=action_dim, hidden=tuple(cfg.hidden), hops=cfg.hops, init_log_std=cfg.init_log_std, activation=cfg.activation
    )


def init_params(model: GCNPolicy, key: Array, obs_dim: int, robots: int = 3):
    return model.init(key, jnp.zeros((robots, obs_dim)), jnp.eye(robots))


def gaussian_log_prob(mean: Array, log_std: Array, action: Array) -> Array:
    """log N(action; mean, exp(log_std)^2), summed over the last axis."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def gcn_policy_fn(model: GCNPolicy, params, shift: str, deterministic: bool) -> PolicyFn:
    """A policy function for rollouts: the mean action if deterministic, else a Gaussian sample."""
    shift_fn = graph.shift_operator_fn(shift)

    def policy(state: EnvState, key: Array) -> Array:
        mean, log_std = model.apply(params, state.obs, shift_fn(state.adjacency))
        if deterministic:
            return mean
        return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)

    return policy


def goto_policy_fn(drone: DroneConfig, gain: float = 1.0) -> PolicyFn:
    """Go-to-goal with no communication: fly straight at the goal, v = gain * (goal - p) scaled down to the
    [-v_max, v_max] box (direction kept, so paths are straight lines), reached as fast as dv_max allows."""

    def policy(state: EnvState, key: Array) -> Array:
        v_des = gain * (state.goals - state.pos)
        peak = jnp.max(jnp.abs(v_des), axis=-1, keepdims=True)
        v_des = v_des * jnp.minimum(1.0, drone.v_max / jnp.maximum(peak, 1e-9))
        return (v_des - state.cmd) / drone.dv_max

    return policy
