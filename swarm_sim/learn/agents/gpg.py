"""GPG, the paper's algorithm: REINFORCE with the centralised team reward through the GCN policy.

Estimator: REINFORCE over W parallel worlds with discounted reward-to-go, a per-time-step baseline (the mean over
worlds) and advantages scaled by their standard deviation; every robot's log-probability is weighted by the same
team advantage (losses.policy_gradient_loss), as in the paper's policy gradient where the joint policy factorises
over robots. One update is collect, gradient, Adam step; the trainer jits the whole of it.
"""

from __future__ import annotations

import flax.linen as nn
import jax
from jax.sharding import Mesh

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.core.types import PolicyOf
from swarm_sim.learn import acting, checkpoint, losses, parallel
from swarm_sim.learn.agents.common import (
    Agent,
    TrainState,
    adam,
    apply_gradients,
    collision_rate,
    evaluator,
    next_state,
    team_reward_only,
    training_envs,
)
from swarm_sim.learn.networks import actor_policy_of, gaussian_log_prob, init_params, make_policy
from swarm_sim.task import graph


def build(tc: TrainConfig, pc: PolicyConfig, swarm: SwarmConfig, agent_cfg=None, mesh: Mesh | None = None) -> Agent:
    """GPG on the GCN of `pc`."""
    return policy_gradient_agent("gpg", make_policy(pc, swarm.drone.dim), tc, pc, swarm, agent_cfg, mesh)


def policy_gradient_agent(
    algorithm: str, model: nn.Module, tc: TrainConfig, pc: PolicyConfig, swarm: SwarmConfig, agent_cfg, mesh: Mesh | None
) -> Agent:
    """GPG's estimator and optimiser around any actor network (the GCN for GPG, an MLP for VPG)."""
    team_reward_only(algorithm, tc)
    parallel.check_divisible(tc.worlds, mesh)
    shard = parallel.shard_worlds_fn(mesh)
    env, eval_env = training_envs(tc, swarm)
    optimizer = adam(tc.lr, tc.updates)
    sample_of = actor_policy_of(model, swarm.graph.shift, deterministic=False)
    shift_fn = graph.shift_operator_fn(swarm.graph.shift)

    def joint_log_prob(params, obs, adjacency, action):
        mean, log_std = model.apply(params, obs, shift_fn(adjacency))
        return jax.numpy.sum(gaussian_log_prob(mean, log_std, action))  # joint over robots

    def init(seed: int) -> TrainState:
        params = init_params(model, jax.random.PRNGKey(seed), env.obs_dim, tc.robots)
        return TrainState(
            params=params, opt_state=optimizer.init(params), key=jax.random.PRNGKey(seed + 1), update=jax.numpy.array(0)
        )

    def update(ts: TrainState):
        key, k_collect = jax.random.split(ts.key)
        batch = acting.collect(env, sample_of(ts.params), k_collect, tc.worlds, tc.horizon, shard)
        grads, stats = jax.grad(losses.policy_gradient_loss, has_aux=True)(ts.params, batch, joint_log_prob, tc.gamma)
        params, opt_state = apply_gradients(optimizer, grads, ts.opt_state, ts.params)
        stats["collision_rate"] = collision_rate(batch.rewards, env)
        return next_state(ts, params, opt_state, key), stats

    policy_of = actor_policy_of(model, swarm.graph.shift, deterministic=True)
    return Agent(
        algorithm=algorithm, env=env, eval_env=eval_env, init=init, update=update,
        evaluate=evaluator(tc, eval_env, policy_of, mesh), policy_of=policy_of,
        train_cfg=tc, policy_cfg=pc, swarm=swarm, agent_cfg=agent_cfg,
    )  # fmt: skip


def flight_policy(blob: dict, robots: int) -> tuple[PolicyOf, object]:
    """(policy builder, parameters) of a GPG checkpoint: the GCN flies any number of robots."""
    swarm = blob["swarm"]
    model = make_policy(blob["policy"], swarm.drone.dim)
    params = checkpoint.restore_params(blob, jax.eval_shape(lambda: init_params(model, jax.random.PRNGKey(0), swarm.obs_dim)))
    return actor_policy_of(model, swarm.graph.shift, deterministic=True), params
