"""The JaxMARL form of a swarm-sim task: `reset(key) -> (obs, state)` and `step(key, state, actions) -> (obs, state,
rewards, dones, infos)`, dicts keyed by agent name, pure and jit- and vmap-able, auto-resetting on done.

The state is swarm-sim's own EnvState (task/env.py), so stepping this env is stepping swarm-sim's: `step_env` is
SwarmEnv.step on the agents' actions stacked in agent order, and `reset` is SwarmEnv.reset on the same key. An
episode ends (dones["__all__"]) when EnvState.t reaches the horizon: a truncation, since the task goes on (robots
must stay at their goals). `step` then returns the first observation and state of a new episode drawn from its
key, as JaxMARL's environments do; `step_env` never resets.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import jax
import jax.numpy as jnp
import numpy as np

from swarm_sim.core.types import Array
from swarm_sim.interop.task import Task, build_task
from swarm_sim.task import graph, metrics
from swarm_sim.task.env import EnvState

ALL = "__all__"
"""The key of `dones` that says the whole swarm's episode ended (JaxMARL's convention)."""


@dataclass(frozen=True)
class Box:
    """A box of float32 arrays, with JaxMARL's pure `sample(key)`: uniform where both bounds are finite, else a
    standard normal (observations have unbounded channels)."""

    low: float
    high: float
    shape: tuple[int, ...]
    dtype: type = jnp.float32

    def sample(self, key: Array) -> Array:
        if math.isfinite(self.low) and math.isfinite(self.high):
            return jax.random.uniform(key, self.shape, self.dtype, self.low, self.high)
        return jnp.clip(jax.random.normal(key, self.shape, self.dtype), self.low, self.high)


def agent_names(robots: int) -> tuple[str, ...]:
    """drone_0 .. drone_{robots-1}: agent i is row i of every (N, ...) array of the env."""
    return tuple(f"drone_{i}" for i in range(robots))


def stack_actions(actions: Mapping[str, object], agents: tuple[str, ...], dim: int, ended: bool = False) -> Array:
    """Every agent's action, (dim,) each, as one (N, dim) float32 array in agent order. A ValueError names the first
    unknown or missing agent, an action of another shape, or (for concrete values) a non-finite one; a RuntimeError a
    step after the episode ended (`ended`)."""
    if ended:
        raise RuntimeError("step after the episode ended (every agent truncated): call reset() first")
    if not isinstance(actions, Mapping):
        raise ValueError(f"actions must be a dict of agent name -> array of shape ({dim},), got {type(actions).__name__}")
    unknown = [a for a in actions if a not in agents]
    if unknown:
        raise ValueError(f"unknown agent {unknown[0]!r}: the agents are {agents[0]} .. {agents[-1]}")
    missing = [a for a in agents if a not in actions]
    if missing:
        raise ValueError(f"no action for agent {missing[0]}: every robot acts every step, give all {len(agents)}")
    rows = []
    for name in agents:
        row = actions[name]
        if not isinstance(row, jax.Array):
            row = np.asarray(row, dtype=np.float32)
        if tuple(row.shape) != (dim,):
            raise ValueError(
                f"action of {name} has shape {tuple(row.shape)}, expected ({dim},): a change of commanded velocity per axis"
            )
        if not isinstance(row, jax.core.Tracer) and not np.all(np.isfinite(np.asarray(row))):
            raise ValueError(f"action of {name} is not finite ({np.asarray(row)}): actions lie in [-1, 1] per axis")
        rows.append(jnp.asarray(row, jnp.float32))
    return jnp.stack(rows)


@dataclass(frozen=True, eq=False)
class SwarmJaxEnv:
    """A swarm-sim task in JaxMARL's MultiAgentEnv form (see the module docstring). Build it with `jax_env(...)`."""

    task: Task

    @property
    def num_agents(self) -> int:
        return self.task.robots

    @cached_property
    def agents(self) -> tuple[str, ...]:
        return agent_names(self.task.robots)

    @cached_property
    def _spaces(self) -> tuple[Box, Box]:
        env = self.task.env
        return Box(-math.inf, math.inf, (env.obs_dim,)), Box(-1.0, 1.0, (env.dim,))

    def observation_space(self, agent: str) -> Box:
        """A robot's observation (task/env.py `observe`): goal offset, velocity, neighbour channels, past commands."""
        return self._spaces[0]

    def action_space(self, agent: str) -> Box:
        """A change of commanded velocity per axis in units of dv_max; the env clips it to [-1, 1]."""
        return self._spaces[1]

    def reset(self, key: Array) -> tuple[dict[str, Array], EnvState]:
        state = self.task.env.reset(key)
        return self.per_agent(state.obs), state

    def step_env(self, key: Array, state: EnvState, actions: Mapping[str, Array]):
        """One control step of swarm-sim's env, no reset: (obs, state, rewards, dones, infos). `key` is unused (the
        step is deterministic); it is JaxMARL's signature."""
        action = stack_actions(actions, self.agents, self.task.env.dim)
        nxt = self.task.env.step(state, action)
        done = nxt.t >= self.task.horizon
        dones = {**dict.fromkeys(self.agents, done), ALL: done}
        rewards = self.per_agent(self.task.robot_reward(state, action, nxt))
        return self.per_agent(nxt.obs), nxt, rewards, dones, self.infos(nxt)

    def step(self, key: Array, state: EnvState, actions: Mapping[str, Array]):
        """`step_env`, then, where the episode ended, the observation and state of a new one from reset(key)."""
        obs, nxt, rewards, dones, infos = self.step_env(key, state, actions)
        obs_new, state_new = self.reset(key)
        pick = lambda new, old: jax.lax.select(dones[ALL], new, old)  # noqa: E731
        return jax.tree_util.tree_map(pick, obs_new, obs), jax.tree_util.tree_map(pick, state_new, nxt), rewards, dones, infos

    def infos(self, state: EnvState) -> dict[str, Array]:
        """Per-robot facts of a state, each an (N, ...) array in agent order: at_goal (within epsilon of its goal),
        collided (closer than the env's delta to another robot now), adjacency (the graph the observation was built on,
        (N, N) 0/1), the step count t."""
        task = self.task.env.cfg.task
        dist = metrics.pairwise_distances(state.pos)
        return {
            "at_goal": jnp.linalg.norm(state.pos - state.goals, axis=-1) <= task.epsilon,
            "collided": jnp.any(dist < task.delta, axis=-1),
            "adjacency": state.adjacency,
            "t": state.t,
        }

    def shift(self, state: EnvState) -> Array:
        """The graph's shift operator S (N, N) that swarm-sim's GCN policies multiply by (GraphConfig.shift)."""
        return graph.shift_operator_fn(self.task.env.cfg.graph.shift)(state.adjacency)

    @cached_property
    def jitted(self) -> dict:
        """reset, step and step_env under jax.jit, compiled once per env (the PettingZoo env steps these)."""
        return {"reset": jax.jit(self.reset), "step": jax.jit(self.step), "step_env": jax.jit(self.step_env)}

    def per_agent(self, rows: Array) -> dict[str, Array]:
        """An (N, ...) array as a dict of agent name -> its row."""
        return {name: rows[i] for i, name in enumerate(self.agents)}

    def stacked(self, per_agent: Mapping[str, Array]) -> Array:
        """The inverse of `per_agent`: the agents' values (observations, rewards, ...) as one (N, ...) array."""
        return jnp.stack([per_agent[name] for name in self.agents])


def jax_env(robots: int | None = None, formation: str | None = None, dynamics: str | None = None, **config) -> SwarmJaxEnv:
    """A swarm-sim task in JaxMARL's form. `robots`, `dynamics` and the rest name the project's settings
    (interop/task.py: TrainConfig and SwarmConfig fields, a formation's layout, test_time). The same settings give
    the same env object, so its compiled programs (`jitted`) are shared: PettingZoo's seed test builds two envs."""
    if dynamics is not None:
        config["dynamics"] = dynamics
    settings = (robots, formation, tuple(sorted(config.items())))
    try:
        hash(settings)
    except TypeError:  # a setting that is no frozen config (a list, a dict): built afresh
        return SwarmJaxEnv(build_task(robots, formation, **config))
    return _shared_env(settings)


@functools.lru_cache(maxsize=16)
def _shared_env(settings) -> SwarmJaxEnv:
    robots, formation, config = settings
    return SwarmJaxEnv(build_task(robots, formation, **dict(config)))
