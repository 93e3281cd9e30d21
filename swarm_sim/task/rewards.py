"""Rewards of a training step, chosen by name when an algorithm is built (TrainConfig.reward), never branched on
inside traced code.

  team       the paper's centralised reward, one number per world (T, W): -beta on a step with any collision,
             else minus the summed distances to goals (EnvState.reward)
  per_robot  robot i's own reward (T, W, N): its progress toward its goal in units of v_max x control_dt (1 is full
             speed straight at it), minus `collision_penalty` on a step it is closer than delta to another robot,
             plus `goal_bonus` on a step it ends within epsilon of its goal, minus `settle_penalty` x its speed /
             v_max on such a step (resting on the goal pays more than circling it), and minus `goal_precision` x
             its distance / epsilon there (resting on the goal pays more than beside it). Credit goes to the robot
             that earned it.

Among obstacles a robot touching one (task/obstacle_geometry.py) collides as one closer than delta to another does:
the team reward is -beta on such a step (the env's own reward), and the robot pays `collision_penalty`.
"""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp

from swarm_sim.config import REWARDS, SwarmConfig
from swarm_sim.core.errors import UserError
from swarm_sim.core.types import Array
from swarm_sim.task import metrics, obstacle_geometry
from swarm_sim.task.env import EnvState

RewardFn = Callable[[EnvState, Array, EnvState], Array]
"""(state before, action, state after) -> the step's reward: () for team, (N,) for per_robot."""


def team_reward(state: EnvState, action: Array, nxt: EnvState) -> Array:
    return nxt.reward


def per_robot_reward_fn(cfg: SwarmConfig) -> RewardFn:
    task, scale = cfg.task, cfg.drone.v_max * cfg.drone.control_dt

    def reward(state: EnvState, action: Array, nxt: EnvState) -> Array:
        before = jnp.linalg.norm(state.pos - state.goals, axis=-1)
        after = jnp.linalg.norm(nxt.pos - nxt.goals, axis=-1)
        colliding = jnp.any(metrics.pairwise_distances(nxt.pos) < task.delta, axis=-1)
        if not isinstance(nxt.obstacles, tuple):  # among obstacles (fixed when the env is built)
            colliding = colliding | obstacle_geometry.touching(nxt.pos, nxt.obstacles, cfg.drone.collision_radius)
        at_goal = after <= task.epsilon
        out = (before - after) / scale - task.collision_penalty * colliding + task.goal_bonus * at_goal
        if task.goal_precision > 0:  # chosen when built: without the terms the reward is the same program as before
            out = out - task.goal_precision * at_goal * after / task.epsilon
        if task.settle_penalty == 0:
            return out
        return out - task.settle_penalty * at_goal * jnp.linalg.norm(nxt.vel, axis=-1) / cfg.drone.v_max

    return reward


def reward_fn(name: str, cfg: SwarmConfig) -> RewardFn:
    """The reward of that name for an env of config `cfg` (its delta: the training margin applies)."""
    if name == "team":
        return team_reward
    if name == "per_robot":
        return per_robot_reward_fn(cfg)
    raise UserError(f"unknown reward {name!r}: choose one of {', '.join(REWARDS)}")
