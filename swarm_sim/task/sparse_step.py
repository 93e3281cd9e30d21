"""The env's sparse path: graph, observations, metrics and collision bookkeeping of a step from the cell list.

`SparseGraph` is the sparse implementation of task/topology.py's interface (`DenseGraph` is the dense one), over
`SparseView`, the cell list's measurements. The same quantities as the dense path (tests/integration/test_sparse_lists.py
checks them against it), built from per-robot candidate lists in O(N k) time and memory: no (N, N) array is formed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_sim.config import GraphConfig, SwarmConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.core.types import Array
from swarm_sim.task import metrics, neighbours, sparse_graph
from swarm_sim.task.graph import proximity_weight_fn
from swarm_sim.task.neighbours import CellGrid, NeighbourList, PartnerSet
from swarm_sim.task.sparse_graph import NeighbourGraph
from swarm_sim.task.topology import Measured
from swarm_sim.task.worlds import in_any_world


def cell_grid(robots: int, cfg: SwarmConfig, scale: ScaleConfig) -> CellGrid:
    """The cell list's sizes: a cell at least the collision distance (and a radius graph's radius) wide."""
    floor = max(cfg.task.delta, cfg.graph.radius if cfg.graph.kind == "radius" else 0.0)
    cell = max(scale.cell or max(cfg.graph.sense_radius, floor), floor)
    buckets = 1 << max(4, (2 * robots - 1).bit_length())
    return CellGrid(cell, scale.cell_capacity, buckets, min(scale.stragglers, robots), min(scale.loners, robots))


def lists_neighbours(graph: GraphConfig, scale: ScaleConfig) -> bool:
    """A knn graph reads a Verlet list between rebuilds (a radius graph needs the whole block every step)."""
    return graph.kind == "knn" and scale.list_size > 0


def list_skin(swarm: SwarmConfig, scale: ScaleConfig) -> float:
    """m a robot may move from where a Verlet list was built before it is built again: what `scale.list_skin_steps`
    control steps at full speed cover (each axis at v_max)."""
    return scale.list_skin_steps * swarm.drone.v_max * math.sqrt(swarm.drone.dim) * swarm.drone.control_dt


def graph_k(graph: GraphConfig, robots: int) -> int:
    """Neighbours per robot a knn graph lists (its k, at most the other robots); 1 for a radius graph."""
    return min(graph.k, robots - 1) if graph.kind == "knn" else 1


def nearest_count(graph: GraphConfig, robots: int, scale: ScaleConfig) -> int:
    """Nearest neighbours found per robot: the knn graph's k, and one more than a step's colliding partners, so that
    a robot in more pairs than those is seen (`hits`), never cut off."""
    return min(max(graph_k(graph, robots), scale.step_partners + 1), robots - 1)


class SparseView:
    """Per-step measurements of one world from positions, for a swarm size and config fixed when it is built."""

    def __init__(self, robots: int, cfg: SwarmConfig, scale: ScaleConfig):
        if cfg.graph.kind not in ("knn", "radius"):
            raise ValueError(f"unknown graph kind {cfg.graph.kind!r}: use 'knn' or 'radius'")
        self.robots, self.cfg, self.scale = robots, cfg, scale
        self.grid = cell_grid(robots, cfg, scale)
        self.k = graph_k(cfg.graph, robots)
        self.near = nearest_count(cfg.graph, robots, scale)
        self.relisted = min(scale.relisted, robots)
        self.skin = list_skin(cfg, scale)
        weight = proximity_weight_fn(cfg.graph)
        self.neighbour_features = sparse_graph.neighbour_features_fn(cfg.graph.closing_velocity, weight, cfg.drone.v_max)

    def capacity(self) -> dict[str, int]:
        """The capacity each `load` entry is checked against. The tiers of `neighbours.nearest` search every row
        left to them (so many at a time), so theirs is every robot: they never overflow."""
        every = self.robots
        out = {"cell": self.grid.capacity, "stragglers": every, "partners": self.scale.partners}
        out.update(hits=self.scale.step_partners, loners=every)
        if self.lists:
            out["relisted"] = every
        return {**out, "radius": self.scale.radius_capacity} if self.cfg.graph.kind == "radius" else out

    @property
    def lists(self) -> bool:
        return lists_neighbours(self.cfg.graph, self.scale)

    def rebuild(self, pos: Array, table: neighbours.CellTable) -> NeighbourList:
        """The Verlet list at `pos`."""
        cand = neighbours.block_candidates(table, jnp.arange(self.robots), self.grid)
        return NeighbourList.build(pos, cand, min(self.scale.list_size, self.robots - 1), self.grid.cell)

    def verlet_list(self, pos: Array, table: neighbours.CellTable, near: NeighbourList | None) -> NeighbourList:
        """The Verlet list to read at `pos`: `near`, or a new one where there is none or a robot of any world of the
        batch has moved more than the skin since `near` was built (robots at rest never rebuild it)."""
        if near is None:
            return self.rebuild(pos, table)
        stale = in_any_world(jnp.max(neighbours.moved(pos, near)) > self.skin)
        return jax.lax.cond(stale, lambda: self.rebuild(pos, table), lambda: near)

    def measure(self, pos: Array, goals: Array, graph: NeighbourGraph | None = None, near=None):
        """((Verlet list or (), nearest as candidates), graph, metrics, load) at positions `pos`; a given `graph` is
        kept (a static graph); a knn graph's Verlet list `near` is kept or rebuilt (`verlet_list`).
        Collisions, the minimum separation and the ever-collided partners come from the exact nearest `self.near`
        neighbours, which hold every pair closer than delta while a robot has fewer (`hits` checks it).
        """
        g, task = self.cfg.graph, self.cfg.task
        table = neighbours.cell_table(pos, self.grid)
        if self.lists:
            near = self.verlet_list(pos, table, near)
            first, bound = neighbours.listed_candidates(pos, near)
        else:
            first, bound, near = neighbours.block_candidates(table, jnp.arange(self.robots), self.grid), None, ()
        nbr, nd, counts = neighbours.nearest(pos, table, first, self.near, self.grid, bound, self.relisted)
        # every step, not only where a block was read: the tiers read blocks between a list's rebuilds
        load = {"cell": neighbours.fullest_bucket(table), **counts}
        if graph is None and g.kind == "knn":
            graph = NeighbourGraph(nbr[:, : self.k].astype(jnp.int32), jnp.ones((self.robots, self.k), bool))
        elif graph is None:
            idx, mask, load["radius"] = neighbours.within(first, _just_above(g.radius), self.scale.radius_capacity)
            graph = NeighbourGraph(idx.astype(jnp.int32), mask, listed_both_ways=True)
        pairs = neighbours.nearest_as_candidates(nbr, nd)
        to_goal = jnp.linalg.norm(pos - goals, axis=-1)
        m = {
            "collisions": neighbours.collision_pairs(pairs, task.delta),
            "min_separation": jnp.min(nd[:, 0]),
            "mean_dist": jnp.mean(to_goal),
            "max_dist": jnp.max(to_goal),
            "at_goal": jnp.sum(to_goal <= task.epsilon),
            "sum_dist": jnp.sum(to_goal),
        }
        return (near, pairs), graph, m, load

    def flight_view(self, pos: Array, goals: Array, graph: NeighbourGraph) -> tuple[Array, Array, Array]:
        """(edges (N, k), valid (N, k), status (N,)) for recordings: each robot's listed neighbours cover every edge."""
        cand = neighbours.candidates(pos, self.grid)
        at_goal = jnp.linalg.norm(pos - goals, axis=-1) <= self.cfg.task.epsilon
        hit = neighbours.colliding(cand, self.cfg.task.delta)
        status = jnp.where(hit, metrics.STATUS_COLLISION, jnp.where(at_goal, metrics.STATUS_AT_GOAL, metrics.STATUS_FLYING))
        return graph.nbr, graph.mask, status.astype(jnp.int8)


@struct.dataclass
class SparseContacts:
    """The sparse path's collision bookkeeping of one world, and how full its cell list got."""

    ever: PartnerSet  # partners (robots, ScaleConfig.partners): the robots each was closer than delta to at any step
    load: dict[str, Array]  # () int32 each: the largest counts seen (neighbours.py), checked against `capacity()`
    near: Any = ()  # knn graphs that list neighbours: the Verlet list of the last rebuild (NeighbourList); () otherwise

    def collided_pairs(self) -> Array:
        """() distinct pairs that ever collided."""
        return self.ever.pairs()

    def collided_robots(self) -> Array:
        """(robots,) bool: robots that ever collided."""
        return self.ever.any()


@dataclass(frozen=True, eq=False)
class SparseGraph:
    """Large N: topology.py's interface over the cell list (`view`)."""

    view: SparseView

    @classmethod
    def build(cls, robots: int, cfg: SwarmConfig, scale: ScaleConfig) -> SparseGraph:
        return cls(SparseView(robots, cfg, scale))

    def measure(self, pos: Array, goals: Array, before=None) -> Measured:
        view, task = self.view, self.view.cfg.task
        kept = before is not None and not view.cfg.graph.dynamic  # a static graph keeps the first one
        near = None if before is None else before.contacts.near
        (near, pairs), graph, m, load = view.measure(pos, goals, before.adjacency if kept else None, near)
        ever = PartnerSet.empty(view.robots, view.scale.partners) if before is None else before.contacts.ever
        ever = ever.add(pairs, task.delta, view.scale.step_partners)
        load = {**load, "partners": ever.load, "hits": ever.hits}
        if before is not None:
            load = {key: jnp.maximum(before.contacts.load[key], v) for key, v in load.items()}
        return Measured(graph, SparseContacts(ever, load, near), m, ())

    def neighbour_features(self, pos: Array, vel: Array, graph: NeighbourGraph, dist=None) -> Array:
        """From the lists (`dist` is not needed: none is formed)."""
        return self.view.neighbour_features(pos, vel, graph)

    def nearest(self, state, count: int) -> tuple[Array, Array]:
        """The graph's own lists (`count` is the dense path's: the lists are what a robot knows of its neighbours)."""
        return state.adjacency.nbr, state.adjacency.mask

    def flight_view(self, state) -> tuple[Array, Array, Array]:
        return self.view.flight_view(state.pos, state.goals, state.adjacency)

    def capacity(self) -> dict[str, int]:
        return self.view.capacity()


def _just_above(radius: float) -> float:
    """`dist <= radius` (the dense radius graph) as the strict `<` that `neighbours.within` tests."""
    return float(np.nextafter(np.float32(radius), np.float32(np.inf)))  # NumPy: a Python number inside a trace too


def resized(state, scale: ScaleConfig):
    """A sparse state (batched or not) carried into an env of larger capacities (`neighbour_plan.grow`): the
    partner sets, a radius graph's lists and a Verlet list that held a whole cell block (narrower than `list_size`)
    padded with empty slots; every other shape is set by N and k."""

    def pad(x: Array, width: int, fill) -> Array:
        extra = width - x.shape[-1]
        return x if extra <= 0 else jnp.pad(x, [(0, 0)] * (x.ndim - 1) + [(0, extra)], constant_values=fill)

    contacts = state.contacts
    ever = contacts.ever.replace(partners=pad(contacts.ever.partners, scale.partners, contacts.ever.partners.shape[-2]))
    if isinstance(near := contacts.near, NeighbourList):  # as wide as NeighbourList.build makes it at these sizes
        robots, dim = state.pos.shape[-2:]
        block, size = 3**dim * scale.cell_capacity, min(scale.list_size, robots - 1)
        width = block if size >= block else size
        contacts = contacts.replace(near=near.replace(idx=pad(near.idx, width, 0), valid=pad(near.valid, width, False)))
    graph = state.adjacency
    if graph.listed_both_ways:  # a radius graph: its lists are radius_capacity wide
        graph = graph.replace(nbr=pad(graph.nbr, scale.radius_capacity, 0), mask=pad(graph.mask, scale.radius_capacity, False))
    return state.replace(contacts=contacts.replace(ever=ever), adjacency=graph)
