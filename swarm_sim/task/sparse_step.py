"""The env's sparse path: graph, observations, metrics and collision bookkeeping of a step from the cell list.

The same quantities as `env.SwarmEnv`'s dense path (tests/unit/test_sparse.py checks them against it), built
from per-robot candidate lists in O(N k) time and memory: no (N, N) array is ever formed.
"""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp

from swarm_sim.config import SwarmConfig
from swarm_sim.scale import ScaleConfig
from swarm_sim.task import metrics, neighbours, sparse_graph
from swarm_sim.task.graph import proximity_weight_fn
from swarm_sim.task.neighbours import CellGrid, PartnerSet
from swarm_sim.task.sparse_graph import NeighbourGraph
from swarm_sim.types import Array

Features = Callable[[Array, Array, Array, Array], Array]
"""(pos, vel, goals, neighbour offsets) -> observation: the env's own, shared by both paths."""


def cell_grid(robots: int, cfg: SwarmConfig, scale: ScaleConfig) -> CellGrid:
    """The cell list's sizes: a cell at least the collision distance (and a radius graph's radius) wide."""
    floor = max(cfg.task.delta, cfg.graph.radius if cfg.graph.kind == "radius" else 0.0)
    cell = max(scale.cell or max(cfg.graph.sense_radius, floor), floor)
    buckets = 1 << max(4, (2 * robots - 1).bit_length())
    return CellGrid(cell, scale.cell_capacity, buckets, min(scale.stragglers, robots), min(scale.loners, robots))


class SparseView:
    """Per-step measurements of one world from positions, for a swarm size and config fixed when it is built."""

    def __init__(self, robots: int, cfg: SwarmConfig, scale: ScaleConfig):
        if cfg.graph.kind not in ("knn", "radius"):
            raise ValueError(f"unknown graph kind {cfg.graph.kind!r}: use 'knn' or 'radius'")
        self.robots, self.cfg, self.scale = robots, cfg, scale
        self.grid = cell_grid(robots, cfg, scale)
        self.k = min(cfg.graph.k, robots - 1) if cfg.graph.kind == "knn" else 1
        self.proximity = proximity_weight_fn(cfg.graph)

    def capacity(self) -> dict[str, int]:
        """The capacity each `load` entry is checked against."""
        out = {"cell": self.grid.capacity, "stragglers": self.grid.stragglers, "partners": self.scale.partners}
        out.update(hits=self.scale.step_partners, loners=self.grid.loners)
        return {**out, "radius": self.scale.radius_capacity} if self.cfg.graph.kind == "radius" else out

    def measure(self, pos: Array, goals: Array, graph: NeighbourGraph | None = None):
        """(candidates, graph, metrics, load) at positions `pos`; a given `graph` is kept (a static graph)."""
        g, task = self.cfg.graph, self.cfg.task
        table = neighbours.cell_table(pos, self.grid)
        cand = neighbours.block_candidates(table, jnp.arange(self.robots), self.grid)
        nbr, nd, stragglers, loners = neighbours.nearest(pos, table, cand, self.k, self.grid)
        load = {"cell": cand.load, "stragglers": stragglers, "loners": loners}
        if graph is None and g.kind == "knn":
            graph = NeighbourGraph(nbr.astype(jnp.int32), jnp.ones(nbr.shape, bool))
        elif graph is None:
            idx, mask, load["radius"] = neighbours.within(cand, _just_above(g.radius), self.scale.radius_capacity)
            graph = NeighbourGraph(idx.astype(jnp.int32), mask, listed_both_ways=True)
        to_goal = jnp.linalg.norm(pos - goals, axis=-1)
        m = {
            "collisions": neighbours.collision_pairs(cand, task.delta),
            "min_separation": jnp.min(nd[:, 0]),
            "mean_dist": jnp.mean(to_goal),
            "max_dist": jnp.max(to_goal),
            "at_goal": jnp.sum(to_goal <= task.epsilon),
            "sum_dist": jnp.sum(to_goal),
        }
        return cand, graph, m, load

    def observe(self, pos: Array, vel: Array, goals: Array, graph: NeighbourGraph, features: Features) -> Array:
        return features(pos, vel, goals, sparse_graph.neighbour_offsets(pos, graph, self.proximity))

    def reset(self, data, starts: Array, goals: Array, features: Features) -> dict:
        """The fields of the first `env.EnvState` (the env builds it: it imports this module, not the other way)."""
        cand, graph, m, load = self.measure(starts, goals)
        ever = PartnerSet.empty(self.robots, self.scale.partners).add(cand, self.cfg.task.delta, self.scale.step_partners)
        zeros = jnp.zeros_like(starts)
        return dict(
            data=data,
            cmd=zeros,
            goals=goals,
            pos=starts,
            vel=zeros,
            adjacency=graph,
            obs=self.observe(starts, zeros, goals, graph, features),
            ever_collided=ever,
            **metrics.first_progress(m, self.robots, self.cfg.task.beta),
            load={**load, "partners": ever.load, "hits": ever.hits},
        )

    def step(self, state, data, cmd: Array, pos: Array, vel: Array, features: Features):
        """The state after a physics step landed at (pos, vel): the dense `SwarmEnv.step`'s bookkeeping."""
        cand, graph, m, load = self.measure(pos, state.goals, None if self.cfg.graph.dynamic else state.adjacency)
        ever = state.ever_collided.add(cand, self.cfg.task.delta, self.scale.step_partners)
        load = {**load, "partners": ever.load, "hits": ever.hits}
        return state.replace(
            data=data,
            cmd=cmd,
            pos=pos,
            vel=vel,
            adjacency=graph,
            obs=self.observe(pos, vel, state.goals, graph, features),
            ever_collided=ever,
            **metrics.next_progress(state, m, self.robots, self.cfg.task.beta),
            load={key: jnp.maximum(state.load[key], v) for key, v in load.items()},
        )

    def flight_view(self, pos: Array, goals: Array, graph: NeighbourGraph) -> tuple[Array, Array, Array]:
        """(edges (N, k), valid (N, k), status (N,)) for recordings: each robot's listed neighbours cover every edge."""
        cand = neighbours.candidates(pos, self.grid)
        at_goal = jnp.linalg.norm(pos - goals, axis=-1) <= self.cfg.task.epsilon
        hit = neighbours.colliding(cand, self.cfg.task.delta)
        status = jnp.where(hit, metrics.STATUS_COLLISION, jnp.where(at_goal, metrics.STATUS_AT_GOAL, metrics.STATUS_FLYING))
        return graph.nbr, graph.mask, status.astype(jnp.int8)


def _just_above(radius: float) -> float:
    """`dist <= radius` (the dense radius graph) as the strict `<` that `neighbours.within` tests."""
    return float(jnp.nextafter(jnp.float32(radius), jnp.float32(jnp.inf)))
