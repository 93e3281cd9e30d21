"""The swarm environment: pure `reset(key) -> state` and `step(state, action) -> state`.

In the style of MuJoCo Playground: `SwarmEnv` is a frozen description (config,
MJX model, scenario sampler) whose methods are pure functions over a small
`EnvState` pytree for ONE world; vmap them over worlds. Everything chosen
when the env is built (dynamic or static graph, planar or 3-D, and from N: dense
or sparse graph, MJX or linear physics, see config.ScaleConfig) is a Python
value, not a traced branch.

Dense (small N): the graph is an (N, N) adjacency and metrics come from the (N, N)
distance matrix. Sparse (large N): a cell list (task/neighbours.py) gives neighbour
lists, collisions and separations in O(N k); `adjacency` is then a
`NeighbourGraph`, `ever_collided` a `PartnerSet`, and `load` the largest cell,
straggler and partner counts seen, which the host checks against the capacities.

An action is a change of commanded velocity in units of `dv_max`, clipped to
[-1, 1] per axis; the commanded velocity is clipped to [-v_max, v_max] and
tracked by MuJoCo velocity actuators with time constant tau.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import jax.numpy as jnp
from flax import struct

from swarm_sim.config import ScaleConfig, SwarmConfig
from swarm_sim.sim import linear
from swarm_sim.sim import physics as sim
from swarm_sim.sim._mjx import mjx
from swarm_sim.task import graph, metrics, sparse_step
from swarm_sim.task.neighbours import PartnerSet
from swarm_sim.task.sparse_graph import NeighbourGraph
from swarm_sim.types import Array, ScenarioFn


@struct.dataclass
class EnvState:
    data: mjx.Data | linear.LinearData  # per-drone physics state, batch axis (robots,)
    cmd: Array  # (robots, dim) commanded velocity, m/s
    goals: Array  # (robots, dim) goal positions, m
    pos: Array  # (robots, dim) positions, m
    vel: Array  # (robots, dim) velocities, m/s
    adjacency: Array | NeighbourGraph  # the graph the policy sees: (robots, robots), or neighbour lists (sparse)
    obs: Array  # (robots, 3 * dim) goal offset, velocity, neighbour offsets (see `observe`)
    reward: Array  # () reward of the last step
    metrics: dict[str, Array]  # per-step scalars (metrics.step_metrics)
    ever_collided: Array | PartnerSet  # pairs that were closer than delta at any step: (robots, robots) bool or sets
    min_separation: Array  # () smallest separation seen this episode
    formation_step: Array  # () first step with every robot at its goal, -1 if none yet
    t: Array  # () control steps taken
    load: dict[str, Array] = struct.field(default_factory=dict)  # sparse: largest counts seen (neighbours.py); dense: {}


@dataclass(frozen=True, eq=False)
class SwarmEnv:
    """A swarm task: N robots, a scenario sampler, the physics and the graph rule."""

    robots: int
    scenario_fn: ScenarioFn
    cfg: SwarmConfig = field(default_factory=SwarmConfig)
    mx: mjx.Model = field(default=None)
    scale: ScaleConfig = field(default_factory=ScaleConfig)

    def __post_init__(self):
        m = None
        if self.mx is None:
            m, mx = sim.drone_block_model(self.cfg.drone)
            object.__setattr__(self, "mx", mx)
        if self.linear:
            m = m if m is not None else sim.drone_block_model(self.cfg.drone)[0]
            object.__setattr__(self, "linear_map", linear.identify(m, self.cfg.drone))
        if self.sparse:
            object.__setattr__(self, "sparse_view", sparse_step.SparseView(self.robots, self.cfg, self.scale))

    @property
    def sparse(self) -> bool:
        """Graph and metrics from the cell list (chosen from N when the env is built)."""
        return self.robots >= self.scale.sparse_from

    @property
    def linear(self) -> bool:
        """Physics by the linear engine (chosen from N when the env is built)."""
        return self.robots >= self.scale.linear_from

    @property
    def dim(self) -> int:
        return self.cfg.drone.dim

    @property
    def obs_dim(self) -> int:
        return 3 * self.dim

    def reset(self, key: Array) -> EnvState:
        starts, goals = self.scenario_fn(key)
        return self.reset_to(starts, goals)

    def reset_to(self, starts: Array, goals: Array) -> EnvState:
        zeros = jnp.zeros_like(starts)
        if self.sparse:
            return EnvState(**self.sparse_view.reset(self._init_physics(starts, zeros), starts, goals, self._features))
        data = self._init_physics(starts, zeros)
        dist = metrics.pairwise_distances(starts)
        adjacency = graph.adjacency_fn(self.cfg.graph)(dist)
        m = metrics.step_metrics(starts, goals, dist, self.cfg.task.delta, self.cfg.task.epsilon)
        state = EnvState(
            data=data,
            cmd=zeros,
            goals=goals,
            pos=starts,
            vel=zeros,
            adjacency=adjacency,
            obs=self.observe(starts, zeros, goals, dist, adjacency),
            reward=metrics.reward(m, self.cfg.task.beta),
            metrics=m,
            ever_collided=dist < self.cfg.task.delta,
            min_separation=m["min_separation"],
            formation_step=jnp.where(m["at_goal"] == self.robots, 0, -1),
            t=jnp.array(0),
        )
        return state

    def step(self, state: EnvState, action: Array) -> EnvState:
        d, task = self.cfg.drone, self.cfg.task
        cmd = jnp.clip(state.cmd + jnp.clip(action, -1.0, 1.0) * d.dv_max, -d.v_max, d.v_max)
        data, pos, vel = self._step_physics(state.data, cmd)
        if self.sparse:
            return self.sparse_view.step(state, data, cmd, pos, vel, self._features)
        dist = metrics.pairwise_distances(pos)
        adjacency = graph.adjacency_fn(self.cfg.graph)(dist) if self.cfg.graph.dynamic else state.adjacency
        m = metrics.step_metrics(pos, state.goals, dist, task.delta, task.epsilon)
        t = state.t + 1
        formed = (state.formation_step < 0) & (m["at_goal"] == self.robots)
        return state.replace(
            data=data,
            cmd=cmd,
            pos=pos,
            vel=vel,
            adjacency=adjacency,
            obs=self.observe(pos, vel, state.goals, dist, adjacency),
            reward=metrics.reward(m, task.beta),
            metrics=m,
            ever_collided=state.ever_collided | (dist < task.delta),
            min_separation=jnp.minimum(state.min_separation, m["min_separation"]),
            formation_step=jnp.where(formed, t, state.formation_step),
            t=t,
        )

    def observe(self, pos: Array, vel: Array, goals: Array, dist: Array, adjacency: Array) -> Array:
        """Per-robot features: [goal offset saturated at goal_clip / goal_clip, velocity / v_max, neighbour offsets].

        Saturating the goal offset makes a goal 100 m away look like a goal
        goal_clip away in the direction of travel: the regime the policy was
        trained in.
        """
        near = graph.neighbour_offsets(pos, dist, adjacency, self.cfg.graph.sense_radius)
        return self._features(pos, vel, goals, near)

    def _features(self, pos: Array, vel: Array, goals: Array, near: Array) -> Array:
        task = self.cfg.task
        offset = pos - goals
        norm = jnp.linalg.norm(offset, axis=-1, keepdims=True)
        offset = offset * jnp.minimum(1.0, task.goal_clip / jnp.maximum(norm, 1e-9)) / task.goal_clip
        return jnp.concatenate([offset, vel / self.cfg.drone.v_max, near], axis=-1)

    def _init_physics(self, pos: Array, vel: Array):
        if self.linear:
            return linear.init(pos, vel, self.cfg.drone)
        return sim.init_blocks(self.mx, self.cfg.drone, pos, vel)

    def _step_physics(self, data, cmd: Array):
        """(data, positions, velocities) after one control step."""
        d = self.cfg.drone
        if self.linear:
            data = linear.step(self.linear_map, data, cmd)
            return data, linear.positions(data, d), data.qvel
        data = sim.step_blocks(self.mx, data, cmd, d.substeps)
        return data, sim.positions(data, d), sim.velocities(data)
