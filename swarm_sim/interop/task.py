"""What both interfaces wrap: the swarm-sim env, per-robot reward and episode length that keyword arguments name.

The arguments are read into the project's own config dataclasses, as `swarm-sim train` reads its flags: a
TrainConfig field that shapes the task (robots, horizon, reward, scenario, seed, collision_margin, static_graph,
randomise, ...) goes to TrainConfig (those that only steer swarm-sim's trainer, HOW_TO_TRAIN, are refused), a
SwarmConfig field (dynamics, drone, task, graph, quadrotor, command_history) to SwarmConfig, and `build_scenario`'s
layout arguments (start, spacing, distance, assign) to the fixed formation. Nothing is defaulted
here but the reward: the interfaces serve each robot its own reward ('per_robot'), as multi-agent libraries expect.

Without a formation, every reset draws a world from the training scenarios (TrainConfig.scenario), exactly as graph
PPO's training collection does: the training env (delta + collision_margin, TrainConfig.static_graph) and the reward
of TrainConfig.reward. `test_time=True` gives the env every evaluation and flight uses instead (true delta, graph
rebuilt every step, nothing randomised). With a formation (task/formations.py), every reset starts the same layout,
drawn once from TrainConfig.seed, and an episode lasts as long as `swarm-sim fly` flies it unless `horizon` is given.
"""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass
from typing import Any

import jax.numpy as jnp

from swarm_sim.config import SwarmConfig, TrainConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.core.types import Array
from swarm_sim.learn.agents.common import training_envs
from swarm_sim.task import rewards
from swarm_sim.task.env import EnvState, SwarmEnv
from swarm_sim.task.formations import build_scenario, episode_steps
from swarm_sim.task.scenarios import fixed_scenario_fn

REWARD = "per_robot"
"""The interfaces' reward unless `reward=` says otherwise (TrainConfig.reward names the choices)."""
TRAIN_FIELDS = frozenset(f.name for f in dataclasses.fields(TrainConfig))
SWARM_FIELDS = frozenset(f.name for f in dataclasses.fields(SwarmConfig))
LAYOUT_FIELDS = frozenset(inspect.signature(build_scenario).parameters) - {"robots", "formation", "seed", "delta"}
HOW_TO_TRAIN = frozenset({"worlds", "updates", "lr", "gamma", "eval_every", "eval_episodes", "curriculum"})
"""TrainConfig fields that say how swarm-sim's own trainer runs, not what the task is: refused, not ignored."""


@dataclass(frozen=True, eq=False)
class Task:
    """One swarm-sim task as the interfaces see it."""

    env: SwarmEnv
    """The pure env both interfaces step (task/env.py)."""
    robot_reward: Any
    """(state, action (N, dim), next state) -> (N,) reward of each robot."""
    horizon: int
    """Control steps per episode: the episode is truncated when EnvState.t reaches it."""
    train: TrainConfig
    """The training settings the env was built from (graph PPO on the same task reads the same)."""
    scenario: tuple[str, str]
    """(goals, starts) every reset draws: a formation and its start layout, or the training scenarios'
    (TrainConfig.scenario) drawn anew."""

    @property
    def robots(self) -> int:
        return self.env.robots


def build_task(robots: int | None = None, formation: str | None = None, test_time: bool = False, **config) -> Task:
    """The Task of the interfaces' keyword arguments (see the module docstring); a TypeError names an unknown one."""
    unknown = set(config) - TRAIN_FIELDS - SWARM_FIELDS - LAYOUT_FIELDS
    if unknown:
        known = ", ".join(sorted((TRAIN_FIELDS - HOW_TO_TRAIN) | SWARM_FIELDS | LAYOUT_FIELDS))
        raise TypeError(f"unknown swarm-sim setting {', '.join(sorted(unknown))}: choose from {known}")
    idle = set(config) & HOW_TO_TRAIN
    if idle:
        names = ", ".join(sorted(idle))
        raise TypeError(f"{names} set how swarm-sim's trainer runs, not the task: drop them (your algorithm sets its own)")
    layout = {k: v for k, v in config.items() if k in LAYOUT_FIELDS}
    if layout and formation is None:
        raise TypeError(f"{', '.join(sorted(layout))} lay out a formation: pass formation=NAME, or drop them")
    train = {"reward": REWARD, **{k: v for k, v in config.items() if k in TRAIN_FIELDS}}
    if robots is not None:
        train["robots"] = robots
    tc = TrainConfig(**train)
    swarm = SwarmConfig(**{k: v for k, v in config.items() if k in SWARM_FIELDS})
    check_sizes(tc)
    train_env, eval_env = training_envs(tc, swarm)
    env = eval_env if test_time else train_env
    horizon, scenario = tc.horizon, (f"{tc.scenario} scenarios", "a new draw")
    if formation is not None:
        scn = build_scenario(tc.robots, formation, seed=tc.seed, delta=swarm.task.delta, **layout)
        d = env.cfg.drone
        env = dataclasses.replace(env, scenario_fn=fixed_scenario_fn(scn.starts, scn.goals, d.dim, d.altitude))
        horizon = tc.horizon if "horizon" in config else episode_steps(scn, env.cfg)
        scenario = (formation, scn.start)
    return Task(env, robot_reward_fn(tc.reward, env), horizon, tc, scenario)


def check_sizes(tc: TrainConfig) -> None:
    """A ValueError for a swarm the interfaces cannot serve, in one sentence naming the fix."""
    if not 1 <= tc.robots < ScaleConfig.sparse_from:
        raise ValueError(f"robots must be from 1 to {ScaleConfig.sparse_from - 1} (the dense graph), got {tc.robots}")
    if tc.horizon < 1:
        raise ValueError(f"horizon must be at least 1 control step, got {tc.horizon}")
    if tc.randomise.quadrotor > 0:
        raise ValueError("randomise.quadrotor mixes two physics in one batch of worlds: build one env per dynamics instead")


def robot_reward_fn(name: str, env: SwarmEnv):
    """(state, action, next state) -> (N,): the reward of that name for `env` (task/rewards.py), the team reward
    given to every robot."""
    reward = rewards.reward_fn(name, env.cfg)

    def robot_reward(state: EnvState, action: Array, nxt: EnvState) -> Array:
        return jnp.broadcast_to(reward(state, action, nxt), (env.robots,))

    return robot_reward
