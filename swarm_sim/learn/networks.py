"""Networks (Flax): the GCN policy, the baselines' MLPs, the Gaussian head, and building policies from parameters.

A graph filter layer computes sum_{k<K} S^k Z H_k + b: the K taps are stacked and mixed by one dense map, so the
same parameters serve any N and permuting the robots permutes the outputs (the paper's Theorem 1; tested).

Every actor has one call signature, `(obs (N, F), shift (N, N)) -> (mean (N, D), log_std (N, D))`, so one unroll
and one evaluator serve them all; the MLP actors do not communicate and ignore the shift.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from swarm_sim.config import PolicyConfig
from swarm_sim.core.types import Array, PolicyOf
from swarm_sim.task import graph
from swarm_sim.task.env import EnvState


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
    """Layers of graph filters with tanh, then a per-robot Gaussian over the change of commanded velocity.

    With `odd` the mean is (f(x) - f(-x)) / 2 for the graph filters f (PolicyConfig.odd): one set of parameters
    applied to the observation and to its mirror image, so the biases cancel and a robot at rest at its goal with no
    neighbour in sense range commands exactly nothing."""

    action_dim: int
    hidden: Sequence[int] = (32, 32)
    hops: int = 2
    init_log_std: float = PolicyConfig.init_log_std
    activation: str = PolicyConfig.activation
    odd: bool = PolicyConfig.odd

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> tuple[Array, Array]:
        act = ACTIVATIONS[self.activation]
        layers = [GraphFilter(width, self.hops) for width in self.hidden]
        head = GraphFilter(self.action_dim, self.hops, kernel_init=nn.initializers.normal(0.01))

        def filters(z: Array) -> Array:  # (N, F) -> (N, action_dim)
            for layer in layers:
                z = act(layer(z, shift))
            return head(z, shift)

        mean = 0.5 * (filters(obs) - filters(-obs)) if self.odd else filters(obs)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_dim,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


class GCNCritic(nn.Module):
    """Value of every robot's situation: graph filters with tanh, then a linear graph filter to one number per robot.

    The same graph filters as the actor, so the critic is permutation equivariant and serves any N."""

    hidden: Sequence[int] = (32, 32)
    hops: int = 2

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> Array:
        z = obs
        for width in self.hidden:
            z = jnp.tanh(GraphFilter(width, self.hops)(z, shift))
        return GraphFilter(1, self.hops)(z, shift)[:, 0]


class MLPPolicy(nn.Module):
    """The paper's VPG network: an MLP on each robot's own observation, ReLU, the GCN's Gaussian head (no graph)."""

    action_dim: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = PolicyConfig.init_log_std  # the GCN's exploration noise, for a fair comparison

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> tuple[Array, Array]:
        del shift  # no communication
        z = obs
        for width in self.hidden:
            z = nn.relu(nn.Dense(width)(z))
        mean = nn.Dense(self.action_dim, kernel_init=nn.initializers.normal(0.01))(z)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (self.action_dim,))
        return mean, jnp.broadcast_to(log_std, mean.shape)


class JointActor(nn.Module):
    """Centralised policy: the flattened observations of all N robots in, a Gaussian over all N actions out.

    Its widths depend on N, so it flies only the swarm size it was trained on.
    """

    action_dim: int
    hidden: Sequence[int] = (64, 64)
    init_log_std: float = PolicyConfig.init_log_std  # the GCN's exploration noise, for a fair comparison

    @nn.compact
    def __call__(self, obs: Array, shift: Array) -> tuple[Array, Array]:
        del shift  # centralised: sees every observation, needs no graph
        n = obs.shape[0]
        z = obs.reshape(-1)
        for width in self.hidden:
            z = jnp.tanh(nn.Dense(width)(z))
        mean = nn.Dense(n * self.action_dim, kernel_init=nn.initializers.normal(0.01))(z).reshape(n, self.action_dim)
        log_std = self.param("log_std", nn.initializers.constant(self.init_log_std), (n, self.action_dim))
        return mean, log_std


class JointCritic(nn.Module):
    """Value of the joint state: the flattened observations in, one number out."""

    hidden: Sequence[int] = (64, 64)

    @nn.compact
    def __call__(self, obs: Array) -> Array:
        z = obs.reshape(-1)
        for width in self.hidden:
            z = jnp.tanh(nn.Dense(width)(z))
        return nn.Dense(1)(z)[0]


def make_policy(cfg: PolicyConfig, action_dim: int) -> GCNPolicy:
    return GCNPolicy(
        action_dim=action_dim,
        hidden=tuple(cfg.hidden),
        hops=cfg.hops,
        init_log_std=cfg.init_log_std,
        activation=cfg.activation,
        odd=cfg.odd,
    )


def init_params(model: nn.Module, key: Array, obs_dim: int, robots: int = 3):
    """Parameters of an actor for `robots` robots (the GCN's and the per-robot MLP's serve any N)."""
    return model.init(key, jnp.zeros((robots, obs_dim)), jnp.eye(robots))


def gaussian_log_prob(mean: Array, log_std: Array, action: Array) -> Array:
    """log N(action; mean, exp(log_std)^2), summed over the last axis."""
    z = (action - mean) * jnp.exp(-log_std)
    return jnp.sum(-0.5 * z * z - log_std - 0.5 * jnp.log(2 * jnp.pi), axis=-1)


def actor_policy_of(model: nn.Module, shift: str, deterministic: bool) -> PolicyOf:
    """params -> policy function of an actor: the mean action if deterministic, else a Gaussian sample."""
    shift_fn = graph.shift_operator_fn(shift)

    def policy_of(params):
        def policy(state: EnvState, key: Array) -> Array:
            mean, log_std = model.apply(params, state.obs, shift_fn(state.adjacency))
            if deterministic:
                return mean
            return mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)

        return policy

    return policy_of


def pad_taps(params, hops: int, to_hops: int):
    """GCN parameters with K taps as those of a `to_hops`-tap GCN whose extra taps are zero: the same function.

    A graph filter's Dense kernel stacks the taps' rows [S^0 z; S^1 z; ...] (GraphFilter), so zero rows appended
    for S^K .. S^(to_hops-1) add exactly 0 (tested). Lets GCNs of different K fly in one compiled program.
    """

    def pad(tree):
        out = {}
        for name, sub in tree.items():
            if name.startswith("GraphFilter_"):
                kernel = sub["Dense_0"]["kernel"]
                rows = kernel.shape[0] // hops
                padded = jnp.concatenate([kernel, jnp.zeros(((to_hops - hops) * rows, kernel.shape[1]), kernel.dtype)])
                out[name] = {"Dense_0": {**sub["Dense_0"], "kernel": padded}}
            else:
                out[name] = sub
        return out

    return {"params": pad(params["params"])}
