"""The swarm environment: pure `reset(key) -> state` and `step(state, action) -> state`.

In the style of MuJoCo Playground: `SwarmEnv` is a frozen description (config,
dynamics, scenario sampler, domain randomisation) whose methods are pure
functions over a small `EnvState` pytree for ONE world; vmap them over worlds.
Everything chosen when the env is built (dynamic or static graph, planar or
3-D, velocity or quadrotor physics, the airframe's perturbations or what is
randomised, and from N: dense or sparse graph, MJX or linear physics, see
scale.ScaleConfig) is a Python value, not a traced branch.

Dense (small N): the graph is an (N, N) adjacency and metrics come from the (N, N)
distance matrix. Sparse (large N): a cell list (task/neighbours.py) gives neighbour
lists, collisions and separations in O(N k); `adjacency` is then a
`NeighbourGraph`, `ever_collided` a `PartnerSet`, and `load` the largest cell,
straggler and partner counts seen, which the host checks against the capacities.

An action is a change of commanded velocity in units of `dv_max`, clipped to
[-1, 1] per axis; the commanded velocity is clipped to [-v_max, v_max]. The
physics (sim/dynamics.py) flies it: MuJoCo velocity actuators with time
constant tau, or a rigid-body quadrotor whose onboard controller tracks it,
through the airframe's delay, gain and shaping if it has any (task/airframe.py).
Either way the env sees positions and velocities of dimension `dim`.

Obstacles (sim/obstacles.py), when the env has them, ride in the state as fixed-size arrays (`EnvState.obstacles`),
and every step records which robots touched one (`ever_touched`, task/obstacle_geometry.py); in quadrotor mode the
block model holds them as geoms too, so drones hit them. Without obstacles both fields are () and nothing is computed.
A touch counts in the reward as a collision does. With SwarmConfig.sensing the observation ends in what each robot
senses of them (task/obstacle_sensing.py; zeros among none), and an `obstacle_sampler` draws each world's on reset.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.config import AirframeConfig, RandomisationConfig, SwarmConfig
from swarm_sim.config.obstacles import OBSTACLE_STREAM
from swarm_sim.scale import ScaleConfig
from swarm_sim.sim._mjx import mjx
from swarm_sim.sim.dynamics import Dynamics, dynamics_for
from swarm_sim.sim.obstacles import Obstacles
from swarm_sim.task import airframe, graph, metrics, obstacle_geometry, obstacle_sensing, sparse_step
from swarm_sim.task.neighbours import PartnerSet
from swarm_sim.task.shield import ShieldConfig, nearest, shield_fn
from swarm_sim.task.sparse_graph import NeighbourGraph
from swarm_sim.types import Array, ScenarioFn

ObstacleSampler = Callable[[Array, Array, Array], Any]
"""(key, starts (N, dim), goals (N, dim)) -> the world's ObstacleArrays, drawn on reset (fixed shapes)."""


@struct.dataclass
class EnvState:
    data: Any  # per-drone physics state (mjx.Data blocks, or linear.LinearData), batch axis (robots,)
    onboard: Any  # the dynamics' onboard controller state: () for velocity, quadrotor.Onboard for quadrotor
    airframe: Any  # airframe.Airframe of a perturbed or domain-randomised env, () for the nominal airframe
    cmd: Array  # (robots, dim) commanded velocity, m/s (as issued; latency may delay what the airframe receives)
    goals: Array  # (robots, dim) goal positions, m
    pos: Array  # (robots, dim) positions, m
    vel: Array  # (robots, dim) velocities, m/s
    adjacency: Array | NeighbourGraph  # the graph the policy sees: (robots, robots), or neighbour lists (sparse)
    obs: Array  # (robots, obs_dim) goal offset, velocity, neighbour offsets[, ...][, obstacle sensing] (see `observe`)
    reward: Array  # () reward of the last step
    metrics: dict[str, Array]  # per-step scalars (metrics.step_metrics)
    ever_collided: Array | PartnerSet  # pairs that were closer than delta at any step: (robots, robots) bool or sets
    min_separation: Array  # () smallest separation seen this episode
    formation_step: Array  # () first step with every robot at its goal, -1 if none yet
    t: Array  # () control steps taken
    load: dict[str, Array] = struct.field(default_factory=dict)  # sparse: largest counts seen (neighbours.py); dense: {}
    near: Any = ()  # sparse knn graphs: the Verlet list of the last rebuild (neighbours.NeighbourList); () otherwise
    earlier: Any = ()  # (command_history - 1, robots, dim) the commands issued before cmd, newest first; () if unobserved
    obstacles: Any = ()  # sim.obstacles.ObstacleArrays of this world (circles (C, 3), polygons (P, V, 2)); () if none
    ever_touched: Any = ()  # (robots,) bool: robots that came closer to an obstacle than their collision radius; ()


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
    airframe: AirframeConfig = field(default_factory=AirframeConfig)
    """A fixed perturbation of every world's airframe (flights); `randomise` draws one per world instead (training)."""
    scale: ScaleConfig = field(default_factory=ScaleConfig)
    """From which N the graph is sparse and the velocity physics linear (never what is computed, only how)."""
    shield: ShieldConfig | None = None
    """A safety filter on every commanded velocity (task/shield.py), whatever the controller; None: none."""
    obstacles: Obstacles | None = None
    """Static obstacles every world flies among (scored in every step; physical in quadrotor mode); None: none."""
    obstacle_sampler: ObstacleSampler | None = None
    """Draws each world's obstacles on reset instead (training forests, task/obstacle_draws.py); None: `obstacles`."""

    def __post_init__(self):
        model = airframe.model_for(self.randomise, self.airframe, self.cfg.drone, self.cfg.dynamics)
        if self.sparse and model is not None:
            raise ValueError(f"a perturbed or randomised airframe needs the dense path: below {self.scale.sparse_from} robots")
        object.__setattr__(self, "airframe_model", model)
        if self.shield is not None:
            object.__setattr__(self, "shield_filter", shield_fn(self.shield, self.cfg.task.delta, self.cfg.drone.v_max))
        among = self.obstacles if self.obstacles is not None and self.obstacles.count else None
        grid = obstacle_sensing.grid_config(self.cfg.sensing)  # the grid's reach covers the sensing range
        object.__setattr__(self, "obstacle_arrays", among.arrays(grid) if among is not None else None)
        object.__setattr__(self, "sense", obstacle_sensing.sense_fn(self.cfg.sensing, self.dim))
        if self.dynamics is None:
            linear = self.robots >= self.scale.linear_from and model is None
            object.__setattr__(self, "dynamics", dynamics_for(self.cfg, linear, among))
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
        if self.obstacle_sampler is not None:  # a stream of their own: the scenario's draws are the same without
            k_obstacles = jax.random.fold_in(key, OBSTACLE_STREAM)
        if self.airframe_model is None:
            starts, goals, k_airframe = *self.scenario_fn(key), None
        else:
            k_scenario, k_airframe = jax.random.split(key)
            starts, goals = self.scenario_fn(k_scenario)
        among = None if self.obstacle_sampler is None else self.obstacle_sampler(k_obstacles, starts, goals)
        return self.reset_to(starts, goals, k_airframe, among)

    def reset_to(self, starts: Array, goals: Array, key: Array | None = None, obstacles=None) -> EnvState:
        """The world at `starts`, at rest, flying to `goals`, among `obstacles` (ObstacleArrays; None: the env's own).
        `key` draws the world's airframe (a nominal env ignores the key; another with no key draws from PRNGKey(0))."""
        among = self.obstacle_arrays if obstacles is None else obstacles
        zeros = jnp.zeros_like(starts)
        data, onboard = self.dynamics.init(starts, zeros)
        earlier = self._earlier(zeros)
        features = self.features_with(zeros, earlier, among)
        if self.sparse:
            fields = self.sparse_view.reset(data, starts, goals, features)
            return self._touched(EnvState(**fields, onboard=onboard, airframe=(), earlier=earlier), among)
        af = ()
        if self.airframe_model is not None:
            af = self.airframe_model.draw(jax.random.PRNGKey(0) if key is None else key, self.robots, self.dim)
        dist = metrics.pairwise_distances(starts)
        seen_pos, seen_vel, seen_dist, af = self._seen(af, starts, zeros, dist)
        adjacency = graph.adjacency_fn(self.cfg.graph)(dist)
        m = metrics.step_metrics(starts, goals, dist, self.cfg.task.delta, self.cfg.task.epsilon)
        state = EnvState(
            data=data,
            onboard=onboard,
            airframe=af,
            cmd=zeros,
            goals=goals,
            pos=starts,
            vel=zeros,
            adjacency=adjacency,
            obs=features(seen_pos, seen_vel, goals, self.neighbour_features(seen_pos, seen_vel, seen_dist, adjacency)),
            ever_collided=dist < self.cfg.task.delta,
            earlier=earlier,
            **metrics.first_progress(m, self.robots, self.cfg.task.beta),
        )
        return self._touched(state, among)

    def step(self, state: EnvState, action: Array) -> EnvState:
        d, task = self.cfg.drone, self.cfg.task
        cmd = jnp.clip(state.cmd + jnp.clip(action, -1.0, 1.0) * d.dv_max, -d.v_max, d.v_max)
        if self.shield is not None:
            cmd = self._shielded(state, cmd)
        data, onboard, af = self._advance(state, cmd)
        pos, vel = self.dynamics.positions(data), self.dynamics.velocities(data)
        earlier = self._earlier(state.cmd, state.earlier)
        features = self.features_with(cmd, earlier, state.obstacles)
        if self.sparse:
            nxt = self.sparse_view.step(state, data, cmd, pos, vel, features).replace(onboard=onboard, earlier=earlier)
            return self._touched(nxt, state.obstacles, state.ever_touched)
        dist = metrics.pairwise_distances(pos)
        seen_pos, seen_vel, seen_dist, af = self._seen(af, pos, vel, dist)
        adjacency = graph.adjacency_fn(self.cfg.graph)(dist) if self.cfg.graph.dynamic else state.adjacency
        m = metrics.step_metrics(pos, state.goals, dist, task.delta, task.epsilon)
        nxt = state.replace(
            data=data,
            onboard=onboard,
            airframe=af,
            cmd=cmd,
            pos=pos,
            vel=vel,
            adjacency=adjacency,
            obs=features(seen_pos, seen_vel, state.goals, self.neighbour_features(seen_pos, seen_vel, seen_dist, adjacency)),
            ever_collided=state.ever_collided | (dist < task.delta),
            earlier=earlier,
            **metrics.next_progress(state, m, self.robots, task.beta),
        )
        return self._touched(nxt, state.obstacles, state.ever_touched)

    def _touched(self, state: EnvState, obstacles, ever=()) -> EnvState:
        """`state` among `obstacles` (ObstacleArrays, or () / None: none), with the robots touching one now added to
        `ever` and counted in its metrics (`obstacle_contacts`) and its reward (-beta, as a collision)."""
        if obstacles is None or isinstance(obstacles, tuple):
            return state
        now = obstacle_geometry.touching(state.pos, obstacles, self.cfg.drone.collision_radius)
        touched = now if isinstance(ever, tuple) else ever | now
        m = {**state.metrics, "obstacle_contacts": jnp.sum(now)}
        reward = jnp.where(jnp.any(now), -self.cfg.task.beta, state.reward)
        return state.replace(obstacles=obstacles, ever_touched=touched, metrics=m, reward=reward)

    def _advance(self, state: EnvState, cmd: Array):
        """(data, onboard, airframe) after one control step of the physics under command `cmd`: through the airframe's
        latency and gain, and with a second-order stage one physics step at a time."""
        model, substeps = self.airframe_model, self.cfg.drone.substeps
        if model is None:
            data, onboard = self.dynamics.advance(state.data, state.onboard, cmd, substeps)
            return data, onboard, state.airframe
        applied, af = model.command(state.airframe, cmd)
        if not model.stages.shaping:
            data, onboard = self.dynamics.advance(state.data, state.onboard, applied, substeps, af.physical)
            return data, onboard, af

        def physics_step(carry, _):
            data, onboard, af = carry
            setpoint, af = model.shape(af, applied)
            return (*self.dynamics.advance(data, onboard, setpoint, 1, af.physical), af), None

        return jax.lax.scan(physics_step, (state.data, state.onboard, af), None, length=substeps)[0]

    def _shielded(self, state: EnvState, cmd: Array) -> Array:
        """The command through the shield, over each robot's nearest neighbours now (the sparse path: its graph's)."""
        if self.sparse:
            nbr, valid = state.adjacency.nbr, state.adjacency.mask
        else:
            nbr, valid = nearest(metrics.pairwise_distances(state.pos), self.shield.neighbours)
        return self.shield_filter(cmd, state.pos, nbr, valid)

    def _seen(self, af, pos: Array, vel: Array, dist: Array):
        """(positions, velocities, distances the policy observes, airframe): the true ones, or noisy ones from an
        airframe with noise (the graph and every metric keep the true ones)."""
        if self.airframe_model is None or not self.airframe_model.stages.noisy:
            return pos, vel, dist, af
        seen_pos, seen_vel, af = self.airframe_model.observe(af, pos, vel)
        seen_dist = metrics.pairwise_distances(seen_pos) if self.airframe_model.stages.position_noise > 0 else dist
        return seen_pos, seen_vel, seen_dist, af

    def _earlier(self, newest: Array, earlier=()):
        """The commands before cmd that the observation keeps: `newest` first, then `earlier` (cut to length)."""
        keep = self.cfg.command_history - 1
        if keep <= 0:
            return ()
        if isinstance(earlier, tuple):  # reset: no command was issued before
            return jnp.zeros((keep, *newest.shape), newest.dtype)
        return jnp.concatenate([newest[None], earlier], axis=0)[:keep]

    def observe(self, pos: Array, vel: Array, goals: Array, dist: Array, adjacency: Array, cmd: Array | None = None) -> Array:
        """Per-robot features: [goal offset saturated at goal_clip / goal_clip, velocity / v_max, neighbour offsets,
        with GraphConfig.closing_velocity neighbours' relative velocities / v_max, and with command_history the
        robot's last commands / v_max (`cmd` newest, then those issued before: zero here)].

        Saturating the goal offset makes a goal 100 m away look like a goal
        goal_clip away in the direction of travel: the regime the policy was
        trained in.
        """
        cmd = jnp.zeros_like(vel) if cmd is None else cmd
        features = self.features_with(cmd, self._earlier(jnp.zeros_like(vel)), self.obstacle_arrays)
        return features(pos, vel, goals, self.neighbour_features(pos, vel, dist, adjacency))

    def features_with(self, cmd: Array, earlier=(), obstacles=None):
        """(pos, vel, goals, neighbour features) -> the observation, with the commands `cmd` and `earlier` in it and,
        if the env senses obstacles, what it senses of `obstacles` (task/obstacle_sensing.py; nothing where there are
        none); both paths share it (the sparse one computes the neighbour features from lists)."""
        task, d = self.cfg.task, self.cfg.drone
        commands = [] if self.cfg.command_history == 0 else [cmd, *(earlier if not isinstance(earlier, tuple) else ())]

        def features(pos: Array, vel: Array, goals: Array, near: Array) -> Array:
            offset = pos - goals
            norm = jnp.linalg.norm(offset, axis=-1, keepdims=True)
            offset = offset * jnp.minimum(1.0, task.goal_clip / jnp.maximum(norm, 1e-9)) / task.goal_clip
            sensed = [] if self.sense is None else [self._sensed(pos, obstacles)]
            return jnp.concatenate([offset, vel / d.v_max, near, *(c / d.v_max for c in commands), *sensed], axis=-1)

        return features

    def _sensed(self, pos: Array, obstacles) -> Array:
        """(N, SensingConfig.width) what the robots at `pos` sense of `obstacles`: zeros (nothing within range) where
        there are none."""
        if obstacles is None or isinstance(obstacles, tuple):
            return jnp.zeros((pos.shape[0], self.cfg.sensing.width(self.dim)), pos.dtype)
        return self.sense(pos, obstacles)
