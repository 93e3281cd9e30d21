"""What every algorithm shares: the train state, the Agent an algorithm builds, its envs, optimiser and evaluator.

An algorithm module (gpg, vpg, ppo) provides
  build(train_cfg, policy_cfg, swarm, agent_cfg, mesh) -> Agent    pure init and update, built from learn/losses.py
  flight_policy(blob, robots) -> (PolicyOf, params)                 what `fly` flies from a checkpoint of it
and nothing else: the unroll, the evaluator, the host loop and the checkpoint format are shared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import optax
from flax import struct
from jax.sharding import Mesh

from swarm_sim.config import TRAINING_SCENARIOS, PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.core import registry
from swarm_sim.core.errors import UserError
from swarm_sim.core.types import Array, PolicyOf
from swarm_sim.learn import acting, parallel
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.scenarios import density_scenario_fn, training_scenario_fn
from swarm_sim.task.shield import ShieldConfig

EVAL_SEED = 12345  # evaluation scenarios during training are drawn from this seed, never from the training key
HELD_OUT_SEED = 54321  # the final evaluation of the best checkpoint uses fresh scenarios from this seed


@struct.dataclass
class TrainState:
    params: Any
    opt_state: Any
    key: Array
    update: Array  # () updates done


@dataclass(frozen=True, eq=False, kw_only=True)
class Agent:
    """One algorithm's run, fixed when it is built: pure `init` and `update`, and what the trainer evaluates."""

    algorithm: str
    env: SwarmEnv
    """The training env (collision margin, the graph rule training uses)."""
    eval_env: SwarmEnv
    """The test-time env every evaluation uses: the same scenarios, true delta, graph rebuilt every step."""
    init: Callable[[int], TrainState]
    """seed -> initial state: parameters from PRNGKey(seed), the training key PRNGKey(seed + 1)."""
    update: Callable[[TrainState], tuple[TrainState, dict[str, Array]]]
    """One update (collect, losses, optimiser steps); pure: the trainer jits it."""
    evaluate: Callable
    """jit(params, keys) -> per-episode summaries of the deterministic policy at test time (acting.evaluate_fn)."""
    policy_of: PolicyOf
    """Full parameters -> the deterministic policy that flies (recordings of evaluation flights)."""
    train_cfg: TrainConfig
    policy_cfg: PolicyConfig
    swarm: SwarmConfig
    agent_cfg: Any = None
    """The algorithm's own config dataclass (VPGConfig, PPOConfig), None for GPG."""

    def eval_keys(self, seed: int = EVAL_SEED) -> Array:
        return jax.random.split(jax.random.PRNGKey(seed), self.train_cfg.eval_episodes)


def build_agent(
    algo: str, tc: TrainConfig, pc: PolicyConfig, swarm: SwarmConfig, agent_cfg=None, devices: int | None = None
) -> Agent:
    """The Agent of algorithm `algo` (registry name), its worlds split over `devices` devices (default: all visible,
    as `swarm-sim train` and `eval` use; on one device the mesh changes nothing)."""
    mesh = parallel.world_mesh(devices)
    agent = registry.algorithm(algo).build(tc, pc, swarm, agent_cfg, mesh)
    return dataclasses.replace(agent, init=parallel.replicated_fn(agent.init, mesh))


def training_envs(tc: TrainConfig, swarm: SwarmConfig) -> tuple[SwarmEnv, SwarmEnv]:
    """(training env, test-time env): the training scenarios in both; training counts collisions at delta + margin,
    keeps each world's first graph if static_graph and randomises what tc.randomise asks; the test-time env is `swarm`
    as given, graph rebuilt, nothing randomised. With tc.shield both filter every command through the safety layer;
    among obstacles both draw each world's forest (at the run's last density) on reset."""
    train_env = _training_env(tc, swarm, dataclasses.replace(tc.randomise, quadrotor=0.0))
    test_env = SwarmEnv(
        tc.robots, train_env.scenario_fn, swarm.at_test_time(), train_env.physics, shield=train_env.shield,
        obstacle_sampler=train_env.obstacle_sampler,
    )  # fmt: skip
    return train_env, test_env


def _training_env(tc: TrainConfig, swarm: SwarmConfig, randomise) -> SwarmEnv:
    train_graph = dataclasses.replace(swarm.graph, dynamic=not tc.static_graph)
    train_task = dataclasses.replace(swarm.task, delta=swarm.task.delta + tc.collision_margin)
    train_swarm = dataclasses.replace(swarm, graph=train_graph, task=train_task)
    scenarios = scenario_fn(tc, tc.robots, swarm)
    sampler = training_forest(tc, swarm, scenarios)
    shield = ShieldConfig() if tc.shield else None  # the policy's own filter: in training as where it flies
    return SwarmEnv(tc.robots, scenarios, train_swarm, randomise=randomise, shield=shield, obstacle_sampler=sampler)


def training_forest(tc: TrainConfig, swarm: SwarmConfig, scenarios):
    """The sampler of each training world's forest at the run's last obstacle density (a stage of a curriculum is a
    TrainConfig of its own density), over the scenarios' extent and ObstacleConfig.margin beyond; None without
    obstacles."""
    if tc.obstacles == "none":
        return None
    if swarm.dynamics != "velocity" or tc.randomise.quadrotor > 0:
        raise UserError("training forests fly in velocity mode (quadrotor blocks hold one fixed layout): drop --dynamics")
    from swarm_sim.task.obstacle_draws import forest_sampler, scenario_extent
    from swarm_sim.task.obstacle_sensing import grid_config

    cfg = grid_config(swarm.sensing)
    extent = scenario_extent(scenarios) + cfg.margin
    return forest_sampler(extent, tc.obstacle_densities[-1], swarm.drone.collision_radius + cfg.clearance, cfg)


def stages(tc: TrainConfig) -> tuple[str, tuple[TrainConfig, ...], tuple[float, ...]]:
    """(what the curve logs per stage, each stage's TrainConfig, its value) of a run trained in stages: swarm sizes
    (TrainConfig.curriculum) or forest densities (obstacle_curriculum); one stage without a curriculum."""
    if tc.obstacle_curriculum:
        densities = tuple(tc.obstacle_curriculum)
        each = tuple(dataclasses.replace(tc, obstacle_density=d, obstacle_curriculum=()) for d in densities)
        return "obstacle_density", each, densities
    sizes = tuple(tc.curriculum) or (tc.robots,)
    return "robots", tuple(dataclasses.replace(tc, robots=n) for n in sizes), sizes


def training_worlds(tc: TrainConfig, swarm: SwarmConfig) -> tuple[tuple[SwarmEnv, int], ...]:
    """The training env and its share of tc.worlds, and with RandomisationConfig.quadrotor a second env of the same
    task on the rigid-body quadrotor with the rest (the velocity mode's lag range left out: the quadrotor has its
    own response). One env: (training_envs' env, tc.worlds)."""
    env, _ = training_envs(tc, swarm)
    share = tc.randomise.quadrotor
    if share == 0:
        return ((env, tc.worlds),)
    if swarm.dynamics != "velocity":
        raise UserError("--quadrotor-share mixes quadrotor worlds into a velocity-mode run: drop it or --dynamics")
    quad_worlds = round(share * tc.worlds)
    if not 0 < quad_worlds < tc.worlds:
        raise UserError(f"--quadrotor-share {share} of {tc.worlds} worlds leaves no world of one kind: raise --worlds")
    quad = _training_env(tc, swarm.with_dynamics("quadrotor"), dataclasses.replace(tc.randomise, quadrotor=0.0, lag=()))
    return (env, tc.worlds - quad_worlds), (quad, quad_worlds)


def scenario_fn(tc: TrainConfig, robots: int, swarm: SwarmConfig):
    """The training scenario sampler TrainConfig.scenario names, for `robots` robots."""
    d = swarm.drone
    if tc.scenario != "density" and tc.area_per_robot != TrainConfig.area_per_robot:
        raise UserError("--area-per-robot sets the density scenario's layouts: add --scenario density, or drop it")
    if tc.scenario == "training":
        return training_scenario_fn(robots, d.dim, d.altitude, swap_fraction=tc.swap_fraction)
    if tc.scenario == "density":
        return density_scenario_fn(robots, d.dim, d.altitude, tc.swap_fraction, tc.area_per_robot)
    raise UserError(f"unknown training scenario {tc.scenario!r}: choose one of {', '.join(TRAINING_SCENARIOS)}")


def adam(lr: float, steps: int) -> optax.GradientTransformation:
    """Every algorithm's optimiser: gradient norm clipped at 1, Adam on a cosine decay to 0.1 lr over `steps`."""
    schedule = optax.cosine_decay_schedule(lr, max(1, steps), alpha=0.1)
    return optax.chain(optax.clip_by_global_norm(1.0), optax.adam(schedule))


def evaluator(tc: TrainConfig, eval_env: SwarmEnv, policy_of: PolicyOf, mesh: Mesh | None) -> Callable:
    """The evaluator of a run; its episodes are split over the devices when they divide evenly, else every device
    runs all of them (the same numbers)."""
    divides = mesh is None or tc.eval_episodes % mesh.size == 0
    return acting.evaluate_fn(eval_env, policy_of, tc.horizon, parallel.shard_worlds_fn(mesh if divides else None))


def apply_gradients(optimizer: optax.GradientTransformation, grads, opt_state, params):
    updates, opt_state = optimizer.update(grads, opt_state, params)
    return optax.apply_updates(params, updates), opt_state


def next_state(ts: TrainState, params, opt_state, key: Array) -> TrainState:
    return TrainState(params=params, opt_state=opt_state, key=key, update=ts.update + 1)


def collision_rate(rewards: Array, env: SwarmEnv) -> Array:
    """Share of training steps with a collision (reward exactly -beta)."""
    return jnp.mean(rewards == -env.cfg.task.beta)


def minibatch_epochs(loss, optimizer, epochs: int, minibatches: int, data, carry, key):
    """`epochs` passes of `minibatches` optimiser steps over shuffled samples (the first axis of every field of
    `data`, which has an `adv` field): ((params, opt_state), stats per step)."""
    size = data.adv.shape[0] // minibatches * minibatches

    def epoch(carry, k):
        idx = jax.random.permutation(k, data.adv.shape[0])[:size].reshape(minibatches, -1)
        return jax.lax.scan(minibatch_step, carry, idx)

    def minibatch_step(carry, idx):
        params, opt_state = carry
        mb = jax.tree_util.tree_map(lambda x: x[idx], data)
        grads, stats = jax.grad(loss, has_aux=True)(params, mb)
        return apply_gradients(optimizer, grads, opt_state, params), stats

    return jax.lax.scan(epoch, carry, jax.random.split(key, epochs))


def team_reward_only(algorithm: str, tc: TrainConfig) -> None:
    """The paper's algorithms and the baselines train on the team reward of one swarm size on one physics mode: say
    so, don't ignore."""
    if tc.randomise.quadrotor > 0:
        raise UserError(f"--quadrotor-share mixes physics in graph PPO's training worlds: drop it for --algo {algorithm}")
    if tc.reward != "team" or tc.curriculum:
        raise UserError(
            f"--algo {algorithm} trains on the team reward at one swarm size: drop --reward/--curriculum, or use --algo gppo"
        )
