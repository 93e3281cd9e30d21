"""Centralised PPO baseline: one MLP maps the observations of all N robots to all N actions, a critic MLP gives
the value of the joint state; GAE, the clipped surrogate, epochs of minibatches per batch (learn/losses.py).

It collects exactly like GPG (acting.collect, the same envs and scenarios) and spends the same environment steps
per update (worlds x horizon); its epochs reuse the batch. The actor's widths depend on N, so a PPO policy flies
only the swarm size it was trained on.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax.sharding import Mesh

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.config.agents import PPOConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.types import PolicyOf
from swarm_sim.learn import acting, checkpoint, losses, parallel
from swarm_sim.learn.agents.common import (
    Agent,
    TrainState,
    adam,
    collision_rate,
    evaluator,
    minibatch_epochs,
    next_state,
    team_reward_only,
    training_envs,
)
from swarm_sim.learn.networks import JointActor, JointCritic, actor_policy_of, gaussian_log_prob


def networks(cfg: PPOConfig, dim: int) -> tuple[JointActor, JointCritic]:
    return JointActor(action_dim=dim, hidden=cfg.hidden), JointCritic(cfg.hidden)


def init_params(actor: JointActor, critic: JointCritic, key, robots: int, obs_dim: int) -> dict:
    k_actor, k_critic = jax.random.split(key)
    obs = jnp.zeros((robots, obs_dim))
    return {"actor": actor.init(k_actor, obs, jnp.eye(robots)), "critic": critic.init(k_critic, obs)}


def build(
    tc: TrainConfig, pc: PolicyConfig, swarm: SwarmConfig, agent_cfg: PPOConfig | None = None, mesh: Mesh | None = None
) -> Agent:
    cfg = agent_cfg or PPOConfig()
    team_reward_only("ppo", tc)
    parallel.check_divisible(tc.worlds, mesh)
    shard = parallel.shard_worlds_fn(mesh)
    env, eval_env = training_envs(tc, swarm)
    actor, critic = networks(cfg, swarm.drone.dim)
    optimizer = adam(cfg.lr, tc.updates * cfg.epochs * cfg.minibatches)  # Adam steps over the run
    sample_of = actor_policy_of(actor, swarm.graph.shift, deterministic=False)
    reward_scale = (1.0 - tc.gamma) / env.cfg.task.beta  # value targets in [-1, 0]

    def joint_log_prob(params, obs, adjacency, action):
        mean, log_std = actor.apply(params["actor"], obs, adjacency)  # the joint actor needs no graph
        return jnp.sum(gaussian_log_prob(mean, log_std, action))

    def value(params, obs):
        return critic.apply(params["critic"], obs)

    def init(seed: int) -> TrainState:
        params = init_params(actor, critic, jax.random.PRNGKey(seed), tc.robots, env.obs_dim)
        return TrainState(params=params, opt_state=optimizer.init(params), key=jax.random.PRNGKey(seed + 1), update=jnp.array(0))

    def update(ts: TrainState):
        key, k_collect, k_perm = jax.random.split(ts.key, 3)
        batch = acting.collect(env, sample_of(ts.params["actor"]), k_collect, tc.worlds, tc.horizon, shard)
        data = losses.ppo_samples(ts.params, batch, joint_log_prob, value, reward_scale, tc.gamma, cfg.gae_lambda)
        loss = partial(losses.ppo_loss, joint_log_prob=joint_log_prob, value=value, clip=cfg.clip, vf_coef=cfg.vf_coef)
        (params, opt_state), stats = minibatch_epochs(
            loss, optimizer, cfg.epochs, cfg.minibatches, data, (ts.params, ts.opt_state), k_perm
        )
        stats = {k: jnp.mean(v) for k, v in stats.items()}
        stats["reward"] = jnp.mean(batch.rewards)
        stats["collision_rate"] = collision_rate(batch.rewards, env)
        return next_state(ts, params, opt_state, key), stats

    policy_of = actor_policy_of(actor, swarm.graph.shift, deterministic=True)
    full_policy_of = lambda params: policy_of(params["actor"])  # noqa: E731
    return Agent(
        algorithm="ppo", env=env, eval_env=eval_env, init=init, update=update,
        evaluate=evaluator(tc, eval_env, full_policy_of, mesh), policy_of=full_policy_of,
        train_cfg=tc, policy_cfg=pc, swarm=swarm, agent_cfg=cfg,
    )  # fmt: skip


def flight_policy(blob: dict, robots: int) -> tuple[PolicyOf, object]:
    """(policy builder, actor parameters) of a PPO checkpoint; its joint actor flies only its training swarm size."""
    if blob["train"] is None:
        raise UserError("this PPO checkpoint holds no training settings, so not the swarm size its actor flies: retrain it")
    trained = blob["train"].robots
    if robots != trained:
        raise UserError(f"this PPO policy is centralised and flies only {trained} robots, not {robots}: pass --robots {trained}")
    swarm, cfg = blob["swarm"], blob["agent"]
    actor, critic = networks(cfg, swarm.drone.dim)
    template = jax.eval_shape(lambda: init_params(actor, critic, jax.random.PRNGKey(0), trained, swarm.obs_dim))
    params = checkpoint.restore_params(blob, template)
    return actor_policy_of(actor, swarm.graph.shift, deterministic=True), params["actor"]
