"""Communication graphs and graph shift operators.

A graph is an (N, N) 0/1 adjacency matrix without self-loops, built from
positions: symmetrised k nearest neighbours or a radius. The shift operator S
is chosen when the policy is built (`shift_operator_fn`), never branched on
inside traced code.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp

from swarm_sim.config import PROXIMITY, GraphConfig
from swarm_sim.task.sparse_graph import SPARSE_SHIFTS, EdgeShift, NeighbourGraph

Array = jax.Array


def knn_adjacency(dist: Array, k: int) -> Array:
    """Symmetrised k-nearest-neighbour adjacency from an (N, N) distance matrix with +inf diagonal."""
    n = dist.shape[0]
    k = min(k, n - 1)
    if k <= 0:
        return jnp.zeros((n, n), dist.dtype)
    _, idx = jax.lax.top_k(-dist, k)  # (N, k)
    a = jnp.zeros((n, n), dist.dtype).at[jnp.arange(n)[:, None], idx].set(1.0)
    return jnp.maximum(a, a.T)


def radius_adjacency(dist: Array, radius: float) -> Array:
    return (dist <= radius).astype(dist.dtype)


def adjacency_fn(cfg: GraphConfig) -> Callable[[Array], Array]:
    """dist (N, N) -> adjacency (N, N), for the configured kind."""
    if cfg.kind == "knn":
        return lambda dist: knn_adjacency(dist, cfg.k)
    if cfg.kind == "radius":
        return lambda dist: radius_adjacency(dist, cfg.radius)
    raise ValueError(f"unknown graph kind {cfg.kind!r}: use 'knn' or 'radius'")


def _inv_degree(a: Array, power: float) -> Array:
    deg = jnp.sum(a, axis=-1)
    return jnp.where(deg > 0, jnp.maximum(deg, 1e-12) ** -power, 0.0)


def normalized_laplacian(a: Array) -> Array:
    """I - D^-1/2 A D^-1/2 (the paper's shift operator); isolated nodes get S_ii = 1."""
    d = _inv_degree(a, 0.5)
    return jnp.eye(a.shape[-1], dtype=a.dtype) - d[:, None] * a * d[None, :]


def random_walk(a: Array) -> Array:
    """D^-1 A: the mean over neighbours."""
    return _inv_degree(a, 1.0)[:, None] * a


SHIFTS: dict[str, Callable[[Array], Array]] = {
    "laplacian": normalized_laplacian,
    "adjacency": lambda a: a,
    "random_walk": random_walk,
}


def shift_operator_fn(name: str) -> Callable[[Array | NeighbourGraph], Array | EdgeShift]:
    """adjacency -> shift operator S: an (N, N) matrix for a dense adjacency, an `EdgeShift` (same `S @ z`) for a
    `NeighbourGraph`. Which one a program gets is fixed by the env's graph mode when it is traced."""
    if name not in SHIFTS:
        raise ValueError(f"unknown shift operator {name!r}: use one of {', '.join(SHIFTS)}")
    dense, sparse = SHIFTS[name], SPARSE_SHIFTS[name]
    return lambda a: sparse(a) if isinstance(a, NeighbourGraph) else dense(a)


def proximity_weight_fn(cfg: GraphConfig) -> Callable[[Array], Array]:
    """d -> w(d), the weight of a neighbour at distance d in the relative-position channel (GraphConfig.proximity):
    'linear' max(0, 1 - d / R), the paper-era design; 'inverse' max(0, 1/d - 1/R), the gradient of a 1/d potential,
    so the nearest neighbour dominates the sum as it closes in (R = sense_radius; d > 0 where it is used)."""
    r = cfg.sense_radius
    if cfg.proximity == "linear":
        return lambda d: jnp.clip(1.0 - d / r, 0.0, 1.0)
    if cfg.proximity == "inverse":
        return lambda d: jnp.maximum(0.0, 1.0 / d - 1.0 / r)
    raise ValueError(f"unknown proximity weighting {cfg.proximity!r}: choose one of {', '.join(PROXIMITY)}")


def neighbour_offsets(pos: Array, dist: Array, adjacency: Array, weight: Callable[[Array], Array]) -> Array:
    """(N, dim) proximity-weighted sum of unit vectors from graph neighbours to each robot.

    sum_j a_ij w(d_ij) (p_i - p_j) / d_ij with w = proximity_weight_fn(...): a weighted graph Laplacian applied to
    positions, so invariant to where the swarm is. It is what a robot measures of its neighbours with relative
    sensing; the goal-relative states alone say nothing about where neighbours are.
    """
    aw, finite = _proximity_weighted(dist, adjacency, weight)
    return _weighted_differences(aw / finite, pos)


def neighbour_velocities(vel: Array, dist: Array, adjacency: Array, weight: Callable[[Array], Array]) -> Array:
    """(N, dim) sum_j a_ij w(d_ij) (v_i - v_j): neighbours' relative velocities, weighted as `neighbour_offsets`
    weighs their positions (GraphConfig.closing_velocity)."""
    aw, _ = _proximity_weighted(dist, adjacency, weight)
    return _weighted_differences(aw, vel)


def _proximity_weighted(dist: Array, adjacency: Array, weight: Callable[[Array], Array]) -> tuple[Array, Array]:
    """(a_ij w(d_ij), the distances with +inf replaced by 1), both (N, N)."""
    finite = jnp.where(jnp.isfinite(dist), dist, 1.0)
    return adjacency * weight(finite), finite


def _weighted_differences(w: Array, x: Array) -> Array:
    """(N, F) sum_j w_ij (x_i - x_j): a weighted graph Laplacian applied to x."""
    return jnp.sum(w, axis=-1, keepdims=True) * x - w @ x


def neighbour_features_fn(cfg: GraphConfig, v_max: float) -> Callable[[Array, Array, Array, Array], Array]:
    """(pos, vel, dist, adjacency) -> the observation's neighbour channels: the offsets (N, dim), then, with
    cfg.closing_velocity, the relative velocities / v_max (N, 2 dim). Chosen when the env is built."""
    weight = proximity_weight_fn(cfg)
    if not cfg.closing_velocity:
        return lambda pos, vel, dist, a: neighbour_offsets(pos, dist, a, weight)

    def both(pos: Array, vel: Array, dist: Array, a: Array) -> Array:
        aw, finite = _proximity_weighted(dist, a, weight)  # once for both channels
        return jnp.concatenate([_weighted_differences(aw / finite, pos), _weighted_differences(aw, vel) / v_max], axis=-1)

    return both


def edge_list(adjacency: Array, dist: Array, max_degree: int) -> tuple[Array, Array]:
    """Up to `max_degree` neighbours per robot, nearest first: indices (N, M) and a validity mask (N, M).

    A fixed-size view of the graph for recordings; every edge of a knn graph
    appears (its degree is at most 2k).
    """
    finite = jnp.where(jnp.isfinite(dist), dist, 0.0)
    score = jnp.where(adjacency > 0, -finite, -jnp.inf)
    vals, idx = jax.lax.top_k(score, max_degree)
    return idx, jnp.isfinite(vals)
