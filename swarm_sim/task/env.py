"""The swarm environment: pure `reset(key) -> state` and `step(state, action) -> state`.

In the style of MuJoCo Playground: `SwarmEnv` is a frozen description (config,
dynamics, scenario sampler, domain randomisation) whose methods are pure
functions over a small `EnvState` pytree for ONE world; vmap them over worlds.
Everything chosen when the env is built (dynamic or static graph, planar or
3-D, velocity or quadrotor physics, the airframe's perturbations or what is
randomised, and from N: dense or sparse graph, MJX or linear physics, see
scale.ScaleConfig) is a Python value, not a traced branch.

How the swarm is measured is the env's `topology`, one of two declared implementations of one interface chosen from
N (task/topology.py says why and how): `DenseGraph` (small N: an (N, N) adjacency, metrics from the (N, N) distance
matrix) or `sparse_step.SparseGraph` (large N: a cell list gives neighbour lists, collisions and separations in
O(N k)). The env calls its methods and never tests which one it holds; reset and step share one bookkeeping helper,
`_settle` (measure -> observe -> progress). What the env derives from its fields (the physics, the airframe model,
the shield, the topology) are cached properties, built when the env is built.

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
from functools import cached_property
from typing import Any, Generic, NamedTuple, TypeVar

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.config import AirframeConfig, RandomisationConfig, SwarmConfig
from swarm_sim.config.obstacles import OBSTACLE_STREAM
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.core.types import Array, ScenarioFn
from swarm_sim.sim._mjx import mjx
from swarm_sim.sim.dynamics import Dynamics, dynamics_for
from swarm_sim.sim.obstacles import ObstacleArrays, Obstacles
from swarm_sim.task import airframe, metrics, obstacle_geometry, obstacle_sensing
from swarm_sim.task.shield import ShieldConfig, shield_fn
from swarm_sim.task.sparse_step import SparseGraph
from swarm_sim.task.topology import DenseGraph, Topology

ObstacleSampler = Callable[[Array, Array, Array], Any]
"""(key, starts (N, dim), goals (N, dim)) -> the world's ObstacleArrays, drawn on reset (fixed shapes)."""

GraphT = TypeVar("GraphT")
"""The graph the policy sees, fixed by the env's topology: (robots, robots) 0/1 Array (DenseGraph) or
sparse_graph.NeighbourGraph with (robots, k) lists (SparseGraph)."""
ContactsT = TypeVar("ContactsT")
"""The topology's per-world collision bookkeeping: topology.DenseContacts or sparse_step.SparseContacts."""


@struct.dataclass
class EnvState(Generic[GraphT, ContactsT]):
    data: Any  # per-drone physics state (mjx.Data blocks, or linear.LinearData), batch axis (robots,)
    onboard: Any  # the dynamics' onboard controller state: () for velocity, quadrotor.Onboard for quadrotor
    airframe: Any  # airframe.Airframe of a perturbed or domain-randomised env, () for the nominal airframe
    cmd: Array  # (robots, dim) commanded velocity, m/s (as issued; latency may delay what the airframe receives)
    goals: Array  # (robots, dim) goal positions, m
    pos: Array  # (robots, dim) positions, m
    vel: Array  # (robots, dim) velocities, m/s
    adjacency: GraphT  # the graph the policy sees (see GraphT)
    obs: Array  # (robots, obs_dim) goal offset, velocity, neighbour offsets[, ...][, obstacle sensing] (see `observe`)
    reward: Array  # () reward of the last step
    metrics: dict[str, Array]  # per-step scalars (metrics.step_metrics)
    contacts: ContactsT  # pairs closer than delta at any step, and the cell list's largest counts (see ContactsT)
    min_separation: Array  # () smallest separation seen this episode
    formation_step: Array  # () first step with every robot at its goal, -1 if none yet
    t: Array  # () control steps taken
    earlier: Any = ()  # (command_history - 1, robots, dim) the commands issued before cmd, newest first; () if unobserved
    obstacles: Any = ()  # sim.obstacles.ObstacleArrays of this world (circles (C, 3), polygons (P, V, 2)); () if none
    ever_touched: Any = ()  # (robots,) bool: robots that came closer to an obstacle than their collision radius; ()

    @property
    def load(self) -> dict[str, Array]:
        """() int32 each: the largest counts the sparse path's cell list saw (neighbours.py); {} on the dense path."""
        return self.contacts.load


class Landed(NamedTuple):
    """Where one world's physics left it (at reset: at rest at its starts), before the env measures it."""

    data: Any  # per-drone physics state, as EnvState.data
    onboard: Any  # the onboard controller state, as EnvState.onboard
    airframe: Any  # the airframe, as EnvState.airframe (before the policy's noisy look at the world)
    cmd: Array  # (robots, dim) commanded velocity, m/s
    pos: Array  # (robots, dim) positions, m
    vel: Array  # (robots, dim) velocities, m/s
    goals: Array  # (robots, dim) goal positions, m
    earlier: Any  # as EnvState.earlier


@dataclass(frozen=True, eq=False)
class SwarmEnv:
    """A swarm task: N robots, a scenario sampler, the physics (cfg.dynamics), the graph rule and, for training,
    domain randomisation."""

    robots: int
    scenario_fn: ScenarioFn
    cfg: SwarmConfig = field(default_factory=SwarmConfig)
    dynamics: Dynamics | None = None
    """The physics to fly; None: built from cfg (`physics`). Pass another env's `physics` to share its block model."""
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
        """Builds every derived piece now, with its checks, never inside a traced step."""
        if self.airframe_model is not None and self.sparse:
            raise ValueError(f"a perturbed or randomised airframe needs the dense path: below {self.scale.sparse_from} robots")
        if self.physics.name != self.cfg.dynamics:
            raise ValueError(f"dynamics {self.physics.name!r} given for a {self.cfg.dynamics!r} swarm")
        _ = self.topology, self.shield_filter, self.obstacle_arrays, self.sense

    @property
    def sparse(self) -> bool:
        """Graph and metrics from the cell list (chosen from N when the env is built)."""
        return self.robots >= self.scale.sparse_from

    @cached_property
    def topology(self) -> Topology:
        """How every step is measured: the cell list from `scale.sparse_from` robots, the (N, N) matrices below."""
        return SparseGraph.build(self.robots, self.cfg, self.scale) if self.sparse else DenseGraph.build(self.robots, self.cfg)

    @cached_property
    def airframe_model(self) -> airframe.AirframeModel | None:
        """The per-world airframe of a perturbed or domain-randomised env; None: the nominal one."""
        return airframe.model_for(self.randomise, self.airframe, self.cfg.drone, self.cfg.dynamics)

    @cached_property
    def physics(self) -> Dynamics:
        """`dynamics`, or the physics cfg names (the exact linear map of the velocity mode from `scale.linear_from`)."""
        if self.dynamics is not None:
            return self.dynamics
        linear = self.robots >= self.scale.linear_from and self.airframe_model is None
        return dynamics_for(self.cfg, linear, self.obstacles if self.among_obstacles else None)

    @cached_property
    def shield_filter(self):
        """(cmd, pos, nbr, valid) -> the shielded command; None without a shield."""
        return None if self.shield is None else shield_fn(self.shield, self.cfg.task.delta, self.cfg.drone.v_max)

    @cached_property
    def obstacle_arrays(self) -> ObstacleArrays | None:
        """The obstacles as the arrays a state carries, their grid's reach covering the sensing range; None without
        any."""
        return self.obstacles.arrays(obstacle_sensing.grid_config(self.cfg.sensing)) if self.among_obstacles else None

    @cached_property
    def sense(self) -> obstacle_sensing.Sense | None:
        """(pos, obstacles) -> what the robots sense of them (SwarmConfig.sensing); None: the env senses nothing."""
        return obstacle_sensing.sense_fn(self.cfg.sensing, self.dim)

    @property
    def among_obstacles(self) -> bool:
        """Whether the worlds have obstacles (fixed when the env is built)."""
        return self.obstacles is not None and bool(self.obstacles.count)

    @property
    def mx(self) -> mjx.Model:
        """The one-drone block model the dynamics step."""
        return self.physics.mx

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
        zeros = jnp.zeros_like(starts)
        data, onboard = self.physics.init(starts, zeros)
        af = ()
        if self.airframe_model is not None:
            af = self.airframe_model.draw(jax.random.PRNGKey(0) if key is None else key, self.robots, self.dim)
        among = self.obstacle_arrays if obstacles is None else obstacles
        return self._settle(None, Landed(data, onboard, af, zeros, starts, zeros, goals, self._earlier(zeros)), among)

    def step(self, state: EnvState, action: Array) -> EnvState:
        d = self.cfg.drone
        cmd = jnp.clip(state.cmd + jnp.clip(action, -1.0, 1.0) * d.dv_max, -d.v_max, d.v_max)
        if self.shield_filter is not None:
            cmd = self.shield_filter(cmd, state.pos, *self.topology.nearest(state, self.shield.neighbours))
        data, onboard, af = self._advance(state, cmd)
        pos, vel = self.physics.positions(data), self.physics.velocities(data)
        earlier = self._earlier(state.cmd, state.earlier)
        return self._settle(state, Landed(data, onboard, af, cmd, pos, vel, state.goals, earlier))

    def _settle(self, before: EnvState | None, at: Landed, obstacles=None) -> EnvState:
        """THE bookkeeping of reset (`before` None, the world among `obstacles`) and step: the world measured where it
        landed (`at`), observed, and its progress and obstacle contacts carried on from `before`."""
        among = obstacles if before is None else before.obstacles
        measured = self.topology.measure(at.pos, at.goals, before)
        seen_pos, seen_vel, af = self._seen(at.airframe, at.pos, at.vel)
        dist = None if self._position_noise else measured.dist  # the measured distances serve unless positions are noisy
        near = self.topology.neighbour_features(seen_pos, seen_vel, measured.graph, dist)
        task = self.cfg.task
        if before is None:
            progress = metrics.first_progress(measured.metrics, self.robots, task.beta)
        else:
            progress = metrics.next_progress(before, measured.metrics, self.robots, task.beta)
        state = EnvState(
            data=at.data,
            onboard=at.onboard,
            airframe=af,
            cmd=at.cmd,
            goals=at.goals,
            pos=at.pos,
            vel=at.vel,
            adjacency=measured.graph,
            obs=self.features_with(at.cmd, at.earlier, among)(seen_pos, seen_vel, at.goals, near),
            contacts=measured.contacts,
            earlier=at.earlier,
            **progress,
        )
        return self._touched(state, among, None if before is None else before.ever_touched)

    def _touched(self, state: EnvState, obstacles, ever: Array | None = None) -> EnvState:
        """`state` among `obstacles` (ObstacleArrays; None or (): none), with the robots touching one now added to
        `ever` (None: at reset) and counted in its metrics (`obstacle_contacts`) and its reward (-beta, as a
        collision); without obstacles, `state` as it is."""
        if not _among(obstacles):
            return state
        now = obstacle_geometry.touching(state.pos, obstacles, self.cfg.drone.collision_radius)
        touched = now if ever is None else ever | now
        m = {**state.metrics, "obstacle_contacts": jnp.sum(now)}
        reward = jnp.where(jnp.any(now), -self.cfg.task.beta, state.reward)
        return state.replace(obstacles=obstacles, ever_touched=touched, metrics=m, reward=reward)

    def flight_view(self, state: EnvState) -> tuple[Array, Array, Array]:
        """(edges (N, M), valid (N, M), status (N,)) of a state for recordings: the topology's view, with a robot
        touching an obstacle shown as colliding."""
        edges, valid, status = self.topology.flight_view(state)
        if _among(state.obstacles):
            hit = obstacle_geometry.touching(state.pos, state.obstacles, self.cfg.drone.collision_radius)
            status = jnp.where(hit, metrics.STATUS_COLLISION, status).astype(status.dtype)
        return edges, valid, status

    def _advance(self, state: EnvState, cmd: Array):
        """(data, onboard, airframe) after one control step of the physics under command `cmd`: through the airframe's
        latency and gain, and with a second-order stage one physics step at a time."""
        model, substeps, physics = self.airframe_model, self.cfg.drone.substeps, self.physics
        if model is None:
            data, onboard = physics.advance(state.data, state.onboard, cmd, substeps)
            return data, onboard, state.airframe
        applied, af = model.command(state.airframe, cmd)
        if not model.stages.shaping:
            data, onboard = physics.advance(state.data, state.onboard, applied, substeps, af.physical)
            return data, onboard, af

        def physics_step(carry, _):
            data, onboard, af = carry
            setpoint, af = model.shape(af, applied)
            return (*physics.advance(data, onboard, setpoint, 1, af.physical), af), None

        return jax.lax.scan(physics_step, (state.data, state.onboard, af), None, length=substeps)[0]

    def _seen(self, af, pos: Array, vel: Array):
        """(positions, velocities the policy observes, airframe): `pos` and `vel` themselves, or noisy ones from an
        airframe with noise (the graph and every metric keep the true ones)."""
        if self.airframe_model is None or not self.airframe_model.stages.noisy:
            return pos, vel, af
        return self.airframe_model.observe(af, pos, vel)

    @property
    def _position_noise(self) -> bool:
        """Whether the policy observes noisy positions (then its neighbour channels are measured at those)."""
        return self.airframe_model is not None and self.airframe_model.stages.position_noise > 0

    def _earlier(self, newest: Array, earlier: Array | None = None):
        """The commands before cmd that the observation keeps: `newest` first, then `earlier` (cut to length; None:
        at reset, no command was issued before); () where the observation keeps none."""
        keep = self.cfg.command_history - 1
        if keep <= 0:
            return ()
        if earlier is None:
            return jnp.zeros((keep, *newest.shape), newest.dtype)
        return jnp.concatenate([newest[None], earlier], axis=0)[:keep]

    def observe(self, pos: Array, vel: Array, goals: Array, dist: Array, adjacency: Any, cmd: Array | None = None) -> Array:
        """Per-robot features: [goal offset saturated at goal_clip / goal_clip, velocity / v_max, neighbour offsets,
        with GraphConfig.closing_velocity neighbours' relative velocities / v_max, and with command_history the
        robot's last commands / v_max (`cmd` newest, then those issued before: zero here)]. `dist` (N, N) and
        `adjacency` are the dense path's; the sparse path reads its graph's lists (pass dist None).

        Saturating the goal offset makes a goal 100 m away look like a goal
        goal_clip away in the direction of travel: the regime the policy was
        trained in.
        """
        cmd = jnp.zeros_like(vel) if cmd is None else cmd
        features = self.features_with(cmd, self._earlier(jnp.zeros_like(vel)), self.obstacle_arrays)
        return features(pos, vel, goals, self.topology.neighbour_features(pos, vel, adjacency, dist))

    def features_with(self, cmd: Array, earlier=(), obstacles=None):
        """(pos, vel, goals, neighbour features) -> the observation, with the commands `cmd` and `earlier` in it and,
        if the env senses obstacles, what it senses of `obstacles` (task/obstacle_sensing.py; nothing where there are
        none); both topologies share it (each computes the neighbour features its own way)."""
        task, d = self.cfg.task, self.cfg.drone
        history = self.cfg.command_history
        commands = [] if history == 0 else [cmd, *(earlier if history > 1 else ())]  # earlier: (history - 1, N, dim)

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
        if not _among(obstacles):
            return jnp.zeros((pos.shape[0], self.cfg.sensing.width(self.dim)), pos.dtype)
        return self.sense(pos, obstacles)


def _among(obstacles) -> bool:
    """Whether a world's `obstacles` are some (ObstacleArrays), not none (None, or a state's ()): fixed when a
    program is traced."""
    return obstacles is not None and not isinstance(obstacles, tuple)
