"""Graph PPO: a graph actor-critic with per-robot credit, trained on swarms of several sizes.

The actor is the GCN of PolicyConfig (the paper's, equivariant, any N); the critic is a GCN too (GCNCritic) with a
value per robot. Every robot has its own probability ratio and advantage: per-robot GAE (losses.robot_samples) on
the reward TrainConfig.reward names (task/rewards.py: the team reward broadcast to every robot, or each robot's own),
PPO's clipped surrogate, a value regression and an entropy bonus, epochs of minibatches of whole world-steps.

With TrainConfig.curriculum (sizes, smallest first), update u trains on sizes[u * K // updates]: every size is its own
env and collection, all compiled into one update with `lax.switch`, so the whole update stays one jitted program and
the parameters (which serve any N) carry over. TrainConfig.obstacle_curriculum (forest densities) stages a run the
same way, one env per density (common.stages).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
from jax.sharding import Mesh

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.config.agents import GPPOConfig
from swarm_sim.core.types import Array, PolicyFn, PolicyOf
from swarm_sim.learn import acting, checkpoint, losses, parallel
from swarm_sim.learn.agents.common import (
    Agent,
    TrainState,
    adam,
    collision_rate,
    evaluator,
    minibatch_epochs,
    next_state,
    stages,
    training_envs,
    training_worlds,
)
from swarm_sim.learn.controllers import load_controller
from swarm_sim.learn.networks import GCNCritic, actor_policy_of, gaussian_log_prob, init_params, make_policy
from swarm_sim.task import graph, rewards
from swarm_sim.task.shield import ShieldConfig, barrier_fn


def networks(pc: PolicyConfig, cfg: GPPOConfig, dim: int):
    return make_policy(pc, dim), GCNCritic(hidden=cfg.critic_hidden, hops=pc.hops)


def init_all(actor, critic, key, robots: int, obs_dim: int) -> dict:
    k_actor, k_critic = jax.random.split(key)
    obs, eye = jnp.zeros((robots, obs_dim)), jnp.eye(robots)
    return {"actor": init_params(actor, k_actor, obs_dim, robots), "critic": critic.init(k_critic, obs, eye)}


def build(
    tc: TrainConfig, pc: PolicyConfig, swarm: SwarmConfig, agent_cfg: GPPOConfig | None = None, mesh: Mesh | None = None
) -> Agent:
    cfg = agent_cfg or GPPOConfig()
    parallel.check_divisible(tc.worlds, mesh)
    actor, critic = networks(pc, cfg, swarm.drone.dim)
    env, eval_env = training_envs(tc, swarm)
    optimizer = adam(cfg.lr, tc.updates * cfg.epochs * cfg.minibatches)
    logged, stage_cfgs, values = stages(tc)
    branches = [size_update(stage, swarm, actor, critic, cfg, optimizer, mesh) for stage in stage_cfgs]

    def init(seed: int) -> TrainState:
        params = init_all(actor, critic, jax.random.PRNGKey(seed), tc.robots, env.obs_dim)
        return TrainState(params=params, opt_state=optimizer.init(params), key=jax.random.PRNGKey(seed + 1), update=jnp.array(0))

    def update(ts: TrainState):
        if len(branches) == 1:
            return branches[0](ts)
        stage = jnp.minimum(ts.update * len(branches) // max(1, tc.updates), len(branches) - 1)
        new_ts, stats = jax.lax.switch(stage, branches, ts)
        return new_ts, {**stats, logged: jnp.asarray(values)[stage].astype(jnp.float32)}

    policy_of = actor_policy_of(actor, swarm.graph.shift, deterministic=True)
    full_policy_of = lambda params: policy_of(params["actor"])  # noqa: E731
    return Agent(
        algorithm="gppo", env=env, eval_env=eval_env, init=init, update=update,
        evaluate=evaluator(tc, eval_env, full_policy_of, mesh), policy_of=full_policy_of,
        train_cfg=tc, policy_cfg=pc, swarm=swarm, agent_cfg=cfg,
    )  # fmt: skip


def size_update(tc: TrainConfig, swarm: SwarmConfig, actor, critic, cfg: GPPOConfig, optimizer, mesh: Mesh | None):
    """One update on worlds of tc.robots robots (of both physics with RandomisationConfig.quadrotor):
    (TrainState) -> (TrainState, stats)."""
    parts = training_worlds(tc, swarm)
    env = parts[0][0]
    for _, worlds in parts:
        parallel.check_divisible(worlds, mesh)
    shard = parallel.shard_worlds_fn(mesh)
    sample_of = actor_policy_of(actor, swarm.graph.shift, deterministic=False)
    shift_fn = graph.shift_operator_fn(swarm.graph.shift)
    reward_of = lambda e: rewards.reward_fn(tc.reward, e.cfg)  # noqa: E731
    # value targets near [-1, 0] for the team reward, O(1) for per-robot progress
    reward_scale = (1.0 - tc.gamma) / (env.cfg.task.beta if tc.reward == "team" else 1.0)

    def robot_log_prob(params, obs, adjacency, action):
        mean, log_std = actor.apply(params["actor"], obs, shift_fn(adjacency))
        return gaussian_log_prob(mean, log_std, action)

    def value(params, obs, adjacency):
        return critic.apply(params["critic"], obs, shift_fn(adjacency))

    def entropy(params):
        log_std = params["actor"]["params"]["log_std"]
        return jnp.sum(log_std + 0.5 * jnp.log(2 * jnp.pi * jnp.e))

    ppo_loss = partial(
        losses.robot_ppo_loss, robot_log_prob=robot_log_prob, value=value, entropy=entropy,
        clip=cfg.clip, vf_coef=cfg.vf_coef, ent_coef=cfg.ent_coef,
    )  # fmt: skip
    teacher, barriers_of = teacher_fn(cfg, swarm), barriers_fn(cfg, swarm)
    actor_mean = lambda params, obs, adjacency: actor.apply(params["actor"], obs, shift_fn(adjacency))[0]  # noqa: E731
    loss_at = loss_of_update(ppo_loss, actor_mean, cfg, tc.updates, teacher is not None, swarm.drone.dv_max)

    def update(ts: TrainState):
        key, k_collect, k_perm = jax.random.split(ts.key, 3)
        teaching = None if teacher is None else teacher_weight(cfg, ts.update, tc.updates) > 0  # labels only while weighed
        sample = sample_of(ts.params["actor"])
        batch = acting.collect_worlds(parts, sample, k_collect, tc.horizon, shard, reward_of, teacher, teaching, barriers_of)
        per_robot = jnp.broadcast_to(batch.robot_rewards.reshape(batch.robot_rewards.shape[:2] + (-1,)), batch.actions.shape[:3])
        data = losses.robot_samples(ts.params, batch, per_robot, robot_log_prob, value, reward_scale, tc.gamma, cfg.gae_lambda)
        (params, opt_state), stats = minibatch_epochs(
            loss_at(ts.update), optimizer, cfg.epochs, cfg.minibatches, data, (ts.params, ts.opt_state), k_perm
        )
        stats = {k: jnp.mean(v) for k, v in stats.items()}
        stats["reward"] = jnp.mean(batch.rewards)  # the team reward, whatever the robots are trained on: curves compare
        stats["robot_reward"] = jnp.mean(per_robot)
        stats["collision_rate"] = collision_rate(batch.rewards, env)
        return next_state(ts, params, opt_state, key), stats

    return update


def loss_of_update(ppo_loss, actor_mean, cfg: GPPOConfig, updates: int, taught: bool, dv_max: float):
    """update -> the loss of that update: PPO's, plus (if `taught`) the teacher regression at its weight then, plus
    (with GPPOConfig.barrier_coef) the barrier loss at its constant weight."""

    def loss_at(update: Array):
        weight = teacher_weight(cfg, update, updates) if taught else None

        def loss(params, mb):
            value, stats = ppo_loss(params, mb)
            if weight is not None:
                imitation = losses.imitation_loss(params, mb, actor_mean)
                value, stats = value + weight * imitation, {**stats, "imitation": imitation, "teacher_weight": weight}
            if cfg.barrier_coef > 0:
                barrier = losses.barrier_loss(params, mb, actor_mean, dv_max)
                value, stats = value + cfg.barrier_coef * barrier, {**stats, "barrier": barrier}
            return value, stats

        return loss

    return loss_at


def teacher_fn(cfg: GPPOConfig, swarm: SwarmConfig) -> PolicyFn | None:
    """The classical controller GPPOConfig.teacher names, as `fly` builds it (test-time delta), or None."""
    if cfg.teacher == "none":
        return None
    policy_of, params, _, _ = load_controller(cfg.teacher, None, swarm)
    return policy_of(params)


def barriers_fn(cfg: GPPOConfig, swarm: SwarmConfig):
    """env -> (state -> Barriers), the barrier loss's constraints (GPPOConfig.barrier_*) at the true collision
    distance (not the training env's, which adds TrainConfig.collision_margin); None without the loss."""
    if cfg.barrier_coef == 0:
        return None
    shield_cfg = ShieldConfig(margin=cfg.barrier_margin, lookahead=cfg.barrier_lookahead)

    def of(env):
        model = env.airframe_model if cfg.barrier_predict else None
        ahead = None if model is None else lambda state: model.in_flight(state.airframe, swarm.drone.control_dt)
        return barrier_fn(shield_cfg, swarm.task.delta, env.topology.nearest, ahead)

    return of


def teacher_weight(cfg: GPPOConfig, update: Array, updates: int) -> Array:
    """teacher_coef at update 0, falling linearly to 0 at teacher_share of the run's updates."""
    span = max(1.0, cfg.teacher_share * updates)
    return cfg.teacher_coef * jnp.clip(1.0 - update / span, 0.0, 1.0)


def flight_policy(blob: dict, robots: int) -> tuple[PolicyOf, object]:
    """(policy builder, actor parameters) of a graph PPO checkpoint: its GCN actor flies any number of robots."""
    swarm, pc, cfg = blob["swarm"], blob["policy"], blob["agent"]
    actor, critic = networks(pc, cfg, swarm.drone.dim)
    template = jax.eval_shape(lambda: init_all(actor, critic, jax.random.PRNGKey(0), 3, swarm.obs_dim))
    params = checkpoint.restore_params(blob, template)
    return actor_policy_of(actor, swarm.graph.shift, deterministic=True), params["actor"]
