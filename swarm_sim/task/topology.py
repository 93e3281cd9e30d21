"""How an env measures its swarm every step: one interface, two declared implementations, chosen from N when the env
is built (`SwarmEnv.topology`, see scale.ScaleConfig.sparse_from).

  DenseGraph   small N: the graph is an (N, N) adjacency, every metric comes from the (N, N) distance matrix
  SparseGraph  large N (task/sparse_step.py): a cell list gives neighbour lists, collisions and separations in O(N k)

Design (issue 24): the env and its callers call the interface's methods and never test which implementation they
hold. Both are frozen and hold only what was chosen when the env was built; everything per world is in the state:

  measure(pos, goals, before) -> Measured   the graph, this step's metrics and the collision bookkeeping at `pos`
                                            (`before`: the env state a step landed from; None at reset)
  neighbour_features(pos, vel, graph, dist) -> (N, F)   the observation's neighbour channels at `pos`, `vel`
  nearest(state, count) -> (nbr (N, k), valid (N, k))   each robot's nearest neighbours now (the shield's)
  flight_view(state) -> (edges (N, M), valid (N, M), status (N,))   what a recording keeps of a step
  capacity() -> dict[str, int]              what each entry of the contacts' `load` is checked against

What an implementation keeps per world rides in one field of the env state, `EnvState.contacts`: `DenseContacts` or
`sparse_step.SparseContacts`, both with `collided_pairs()`, `collided_robots()` and `load` (the largest counts the
cell list saw; {} on the dense path), so an episode summary reads either the same way. `EnvState.adjacency` is the
implementation's graph, a type parameter of EnvState: an (N, N) 0/1 array here, a `NeighbourGraph` on the sparse path.
The env's one bookkeeping helper (`SwarmEnv._settle`) goes measure -> observe -> progress for reset and step alike.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple, Protocol

import jax.numpy as jnp
from flax import struct

from swarm_sim.config import GraphConfig, SwarmConfig
from swarm_sim.core.types import Array
from swarm_sim.task import graph, metrics
from swarm_sim.task.shield import nearest


class Measured(NamedTuple):
    """What a topology measured at one step's positions (a Python value inside the traced step, never stored)."""

    graph: Any  # the graph the policy sees: (N, N) 0/1 array (dense) or NeighbourGraph (N, k) lists (sparse)
    contacts: Any  # the world's collision bookkeeping with this step's collisions added (DenseContacts, SparseContacts)
    metrics: dict[str, Array]  # () each: this step's metrics.step_metrics
    dist: Any  # (N, N) distances at the measured positions (dense); () on the sparse path, which forms no matrix


class Topology(Protocol):
    """The interface both implementations declare (see the module docstring)."""

    def measure(self, pos: Array, goals: Array, before: Any = None) -> Measured: ...

    def neighbour_features(self, pos: Array, vel: Array, graph: Any, dist: Array | None = None) -> Array: ...

    def nearest(self, state: Any, count: int) -> tuple[Array, Array]: ...

    def flight_view(self, state: Any) -> tuple[Array, Array, Array]: ...

    def capacity(self) -> dict[str, int]: ...


@struct.dataclass
class DenseContacts:
    """The dense path's collision bookkeeping of one world."""

    ever: Array  # (robots, robots) bool: pairs that were closer than delta at any step

    @property
    def load(self) -> dict[str, Array]:
        """No cell list: nothing to check against a capacity."""
        return {}

    def collided_pairs(self) -> Array:
        """() distinct pairs that ever collided."""
        return jnp.sum(self.ever) // 2

    def collided_robots(self) -> Array:
        """(robots,) bool: robots that ever collided."""
        return jnp.any(self.ever, axis=-1)


def recorded_degree(g: GraphConfig, robots: int) -> int:
    """Neighbours per robot a recording keeps: every edge of a knn graph (degree at most 2k), 12 of a radius graph."""
    return min(robots - 1, 2 * g.k if g.kind == "knn" else 12) if robots > 1 else 1


@dataclass(frozen=True, eq=False)
class DenseGraph:
    """Small N: the graph, the metrics and the collisions from the (N, N) distance matrix."""

    robots: int
    cfg: SwarmConfig
    adjacency: Callable[[Array], Array]
    """dist (N, N) -> adjacency (N, N) of the configured graph kind."""
    neighbours: Callable[[Array, Array, Array, Array], Array]
    """(pos, vel, dist, adjacency) -> the neighbour channels (graph.neighbour_features_fn)."""

    @classmethod
    def build(cls, robots: int, cfg: SwarmConfig) -> DenseGraph:
        return cls(robots, cfg, graph.adjacency_fn(cfg.graph), graph.neighbour_features_fn(cfg.graph, cfg.drone.v_max))

    def measure(self, pos: Array, goals: Array, before=None) -> Measured:
        task = self.cfg.task
        dist = metrics.pairwise_distances(pos)
        kept = before is not None and not self.cfg.graph.dynamic  # a static graph keeps the first one
        adjacency = before.adjacency if kept else self.adjacency(dist)
        close = dist < task.delta
        contacts = DenseContacts(close if before is None else before.contacts.ever | close)
        return Measured(adjacency, contacts, metrics.step_metrics(pos, goals, dist, task.delta, task.epsilon), dist)

    def neighbour_features(self, pos: Array, vel: Array, graph: Array, dist: Array | None = None) -> Array:
        """`dist`: the (N, N) distances at `pos` where they were measured already; None: measured here."""
        return self.neighbours(pos, vel, metrics.pairwise_distances(pos) if dist is None else dist, graph)

    def nearest(self, state, count: int) -> tuple[Array, Array]:
        return nearest(metrics.pairwise_distances(state.pos), count)

    def flight_view(self, state) -> tuple[Array, Array, Array]:
        """Up to `recorded_degree` neighbours per robot, nearest first, and each robot's status."""
        task, dist = self.cfg.task, metrics.pairwise_distances(state.pos)
        edges, valid = graph.edge_list(state.adjacency, dist, recorded_degree(self.cfg.graph, self.robots))
        return edges, valid, metrics.robot_status(state.pos, state.goals, dist, task.delta, task.epsilon)

    def capacity(self) -> dict[str, int]:
        return {}
