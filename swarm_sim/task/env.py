"""The swarm environment: pure `reset(key) -> state` and `step(state, action) -> state`.

In the style of MuJoCo Playground: `SwarmEnv` is a frozen description (config,
dynamics, scenario sampler, domain randomisation) whose methods are pure
functions over a small `EnvState` pytree for ONE world; vmap them over worlds.
Everything chosen when the env is built (dynamic or static graph, planar or
3-D, velocity or quadrotor physics, what is randomised, and from N: dense or
sparse graph, MJX or linear physics, see scale.ScaleConfig) is a Python value,
not a traced branch.

Dense (small N): the graph is an (N, N) adjacency and metrics come from the (N, N)
distance matrix. Sparse (large N): a cell list (task/neighbours.py) gives neighbour
lists, collisions and separations in O(N k); `adjacency` is then a
`NeighbourGraph`, `ever_collided` a `PartnerSet`, and `load` the largest cell,
straggler and partner counts seen, which the host checks against the capacities.

An action is a change of commanded velocity in units of `dv_max`, clipped to
[-1, 1] per axis; the commanded velocity is clipped to [-v_max, v_max]. The
physics (sim/dynamics.py) flies it: MuJoCo velocity actuators with time
constant tau, or a rigid-body quadrotor whose onboard controller tracks it.
Either way the env sees positions and velocities of dimension `dim`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.config import RandomisationConfig, SwarmConfig
from swarm_sim.scale import ScaleConfig
from swarm_sim.sim._mjx import mjx
from swarm_sim.sim.dynamics import Dynamics, dynamics_for
from swarm_sim.task import graph, metrics, randomise, sparse_step
from swarm_sim.task.neighbours import PartnerSet
from swarm_sim.task.sparse_graph import NeighbourGraph
from swarm_sim.types import Array, ScenarioFn


@struct.dataclass
class EnvState:
    data: Any  # per-drone physics state (mjx.Data blocks, or linear.LinearData), batch axis (robots,)
    onboard: Any  # the dynamics' onboard controller state: () for velocity, quadrotor.Onboard for quadrotor
    randomised: Any  # randomise.Randomised of a domain-randomised env, () otherwise
    cmd: Array  # (robots, dim) commanded velocity, m/s (as issued; latency may delay what the airframe receives)
    goals: Array  # (robots, dim) goal positions, m
    pos: Array  # (robots, dim) positions, m
    vel: Array  # (robots, dim) velocities, m/s
    adjacency: Array | NeighbourGraph  # the graph the policy sees: (robots, robots), or neighbour lists (sparse)
    obs: Array  # (robots, obs_dim) goal offset, velocity, neighbour offsets[, relative velocities] (see `observe`)
    reward: Array  # () reward of the last step
    metrics: dict[str, Array]  # per-step scalars (metrics.step_metrics)
    ever_collided: Array | PartnerSet  # pairs that were closer than delta at any step: (robots, robots) bool or sets
    min_separation: Array  # () smallest separation seen this episode
    formation_step: Array  # () first step with every robot at its goal, -1 if none yet
    t: Array  # () control steps taken
    load: dict[str, Array] = struct.field(default_factory=dict)  # sparse: largest counts seen (neighbours.py); dense: {}
    near: Any = ()  # sparse knn graphs: the Verlet list of the last rebuild (neighbours.NeighbourList); () otherwise


@dataclass(frozen=True, eq=False)
class SwarmEnv:
    """A swarm task: N robots, a scenario sampler, the physics (cfg.dynamics), the graph rule and, for training,
    domain randomisation."""

    robots: int
    scenario_fn: ScenarioFn
    cfg: SwarmConfig = field(default_factory=SwarmConfig)
    dynamics: Dynamics = field(default=None)
    """Built from cfg when not given; pass another env's to share its compiled block model."""
    randomise: RandomisationConfig = field(default_factory=RandomisationConfig)
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    """From which N the graph is sparse and the velocity physics linear (never what is computed, only how)."""

    def __post_init__(self):
        if self.sparse and self.randomise.enabled:
            raise ValueError(f"domain randomisation needs the dense path: train on fewer than {self.scale.sparse_from} robots")
        if self.dynamics is None:
            linear = self.robots >= self.scale.linear_from and not self.randomise.enabled
            object.__setattr__(self, "dynamics", dynamics_for(self.cfg, linear))
        if self.dynamics.name != self.cfg.dynamics:
            raise ValueError(f"dynamics {self.dynamics.name!r} given for a {self.cfg.dynamics!r} swarm")
        neighbour_features = graph.neighbour_features_fn(self.cfg.graph, self.cfg.drone.v_max)  # chosen here, not traced
        object.__setattr__(self, "neighbour_features", neighbour_features)
        if self.sparse:
            object.__setattr__(self, "sparse_view", sparse_step.SparseView(self.robots, self.cfg, self.scale))

    @property
    def sparse(self) -> bool:
        """Graph and metrics from the cell list (chosen from N when the env is built)."""
        return self.robots >= self.scale.sparse_from

    @property
    def mx(self) -> mjx.Model:
        """The one-drone block model the dynamics step."""
        return self.dynamics.mx

    @property
    def dim(self) -> int:
        return self.cfg.drone.dim

    @property
    def obs_dim(self) -> int:
        return self.cfg.obs_dim

    def reset(self, key: Array) -> EnvState:
        if not self.randomise.enabled:
            return self.reset_to(*self.scenario_fn(key))
        k_scenario, k_randomise = jax.random.split(key)
        return self.reset_to(*self.scenario_fn(k_scenario), k_randomise)

    def reset_to(self, starts: Array, goals: Array, key: Array | None = None) -> EnvState:
        """The world at `starts`, at rest, flying to `goals`. `key` draws the domain randomisation (an env without
        it ignores the key; one with it and no key draws from PRNGKey(0))."""
        zeros = jnp.zeros_like(starts)
        data, onboard = self.dynamics.init(starts, zeros)
        if self.sparse:
            return EnvState(**self.sparse_view.reset(data, starts, goals, self._features), onboard=onboard, randomised=())
        rand = ()
        if self.randomise.enabled:
            rand = randomise.draw(self.randomise, jax.random.PRNGKey(0) if key is None else key, self.robots, self.dim)
        dist = metrics.pairwise_distances(starts)
        seen_pos, seen_vel, seen_dist, rand = self._seen(rand, starts, zeros, dist)
        adjacency = graph.adjacency_fn(self.cfg.graph)(dist)
        m = metrics.step_metrics(starts, goals, dist, self.cfg.task.delta, self.cfg.task.epsilon)
        state = EnvState(
            data=data,
            onboard=onboard,
            randomised=rand,
            cmd=zeros,
            goals=goals,
            pos=starts,
            vel=zeros,
            adjacency=adjacency,
            obs=self.observe(seen_pos, seen_vel, goals, seen_dist, adjacency),
            ever_collided=dist < self.cfg.task.delta,
            **metrics.first_progress(m, self.robots, self.cfg.task.beta),
        )
        return state

    def step(self, state: EnvState, action: Array) -> EnvState:
        d, task = self.cfg.drone, self.cfg.task
        cmd = jnp.clip(state.cmd + jnp.clip(action, -1.0, 1.0) * d.dv_max, -d.v_max, d.v_max)
        data, onboard, rand = self._advance(state, cmd)
        pos, vel = self.dynamics.positions(data), self.dynamics.velocities(data)
        if self.sparse:
            return self.sparse_view.step(state, data, cmd, pos, vel, self._features).replace(onboard=onboard)
        dist = metrics.pairwise_distances(pos)
        seen_pos, seen_vel, seen_dist, rand = self._seen(rand, pos, vel, dist)
        adjacency = graph.adjacency_fn(self.cfg.graph)(dist) if self.cfg.graph.dynamic else state.adjacency
        m = metrics.step_metrics(pos, state.goals, dist, task.delta, task.epsilon)
        return state.replace(
            data=data,
            onboard=onboard,
            randomised=rand,
            cmd=cmd,
            pos=pos,
            vel=vel,
            adjacency=adjacency,
            obs=self.observe(seen_pos, seen_vel, state.goals, seen_dist, adjacency),
            ever_collided=state.ever_collided | (dist < task.delta),
            **metrics.next_progress(state, m, self.robots, task.beta),
        )

    def _advance(self, state: EnvState, cmd: Array):
        """(data, onboard, randomised) after one control step of the physics under command `cmd`."""
        if not self.randomise.enabled:
            data, onboard = self.dynamics.advance(state.data, state.onboard, cmd, self.cfg.drone.substeps)
            return data, onboard, state.randomised
        applied, rand = randomise.delay(self.randomise, state.randomised, cmd)
        data, onboard = self.dynamics.advance(state.data, state.onboard, applied, self.cfg.drone.substeps, rand.physical)
        return data, onboard, rand

    def _seen(self, rand, pos: Array, vel: Array, dist: Array):
        """(positions, velocities, distances the policy observes, randomised): the true ones, or noisy ones under domain
        randomisation (the graph and every metric keep the true ones)."""
        if not self.randomise.enabled:
            return pos, vel, dist, rand
        seen_pos, seen_vel, rand = randomise.observe(self.randomise, rand, pos, vel)
        seen_dist = metrics.pairwise_distances(seen_pos) if self.randomise.position_noise > 0 else dist
        return seen_pos, seen_vel, seen_dist, rand

    def observe(self, pos: Array, vel: Array, goals: Array, dist: Array, adjacency: Array) -> Array:
        """Per-robot features: [goal offset saturated at goal_clip / goal_clip, velocity / v_max, neighbour offsets,
        and with GraphConfig.closing_velocity neighbours' relative velocities / v_max].

        Saturating the goal offset makes a goal 100 m away look like a goal
        goal_clip away in the direction of travel: the regime the policy was
        trained in.
        """
        return self._features(pos, vel, goals, self.neighbour_features(pos, vel, dist, adjacency))

    def _features(self, pos: Array, vel: Array, goals: Array, near: Array) -> Array:
        """The observation from its parts; both paths share it (the sparse one computes `near` from lists)."""
        task = self.cfg.task
        offset = pos - goals
        norm = jnp.linalg.norm(offset, axis=-1, keepdims=True)
        offset = offset * jnp.minimum(1.0, task.goal_clip / jnp.maximum(norm, 1e-9)) / task.goal_clip
        return jnp.concatenate([offset, vel / self.cfg.drone.v_max, near], axis=-1)
