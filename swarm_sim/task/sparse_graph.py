"""The communication graph as neighbour lists, and its shift operators as gathers and segment sums: O(N k), no N x N.

`NeighbourGraph` holds k neighbours per robot (N, k) with a mask. A knn graph lists each robot's own k nearest;
the symmetrised graph (a_ij = 1 if either lists the other, as `graph.knn_adjacency`) is those edges plus their
reverses, each undirected edge once in each direction. A radius graph lists every neighbour already, both ways.

`EdgeShift` is a shift operator S as a diagonal plus weighted directed edges, with `S @ z` defined, so the GCN's
graph filters (`shift @ z` in learn/networks.py) run on it unchanged and give the dense operator's product.
"""

from __future__ import annotations

from collections.abc import Callable

import jax
import jax.numpy as jnp
from flax import struct

from swarm_sim.core.types import Array
from swarm_sim.task.neighbours import distance


@struct.dataclass
class EdgeShift:
    """S = diag(diag) + sum_e weight_e (recv_e <- send_e); `S @ z` for z (N, F) is a gather and a segment sum."""

    diag: Array  # (N,)
    recv: Array  # (E,) int32
    send: Array  # (E,) int32
    weight: Array  # (E,)

    def __matmul__(self, z: Array) -> Array:
        flow = jax.ops.segment_sum(self.weight[:, None] * z[self.send], self.recv, num_segments=z.shape[0])
        return self.diag[:, None] * z + flow


@struct.dataclass
class NeighbourGraph:
    """A symmetric graph as neighbour lists: robot i's listed neighbours nbr[i, a] where mask[i, a]."""

    nbr: Array  # (N, k) int32
    mask: Array  # (N, k) bool
    listed_both_ways: bool = struct.field(pytree_node=False, default=False)  # radius graphs: no reverses to add

    def edges(self) -> tuple[Array, Array, Array]:
        """Directed edges (recv, send, valid), (E,) each: every undirected edge once in each direction."""
        n, k = self.nbr.shape
        me = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32)[:, None], (n, k))
        if self.listed_both_ways:
            return me.reshape(-1), self.nbr.reshape(-1), self.mask.reshape(-1)
        # The reverse of i <- j is new unless j lists i itself (then j's own row has it).
        listed_back = jnp.any((self.nbr[self.nbr] == me[:, :, None]) & self.mask[self.nbr], axis=-1)
        recv = jnp.concatenate([me.reshape(-1), self.nbr.reshape(-1)])
        send = jnp.concatenate([self.nbr.reshape(-1), me.reshape(-1)])
        valid = jnp.concatenate([self.mask.reshape(-1), (self.mask & ~listed_back).reshape(-1)])
        return recv, send, valid

    def degree(self) -> Array:
        recv, _, valid = self.edges()
        return jax.ops.segment_sum(valid.astype(jnp.float32), recv, num_segments=self.nbr.shape[0])


def _inv_degree(deg: Array, power: float) -> Array:
    return jnp.where(deg > 0, jnp.maximum(deg, 1e-12) ** -power, 0.0)


def laplacian(g: NeighbourGraph) -> EdgeShift:
    """I - D^-1/2 A D^-1/2, as `graph.normalized_laplacian` (isolated robots get S_ii = 1)."""
    recv, send, valid = g.edges()
    d = _inv_degree(g.degree(), 0.5)
    return EdgeShift(jnp.ones(g.nbr.shape[0]), recv, send, -(valid * d[recv] * d[send]))


def adjacency(g: NeighbourGraph) -> EdgeShift:
    recv, send, valid = g.edges()
    return EdgeShift(jnp.zeros(g.nbr.shape[0]), recv, send, valid.astype(jnp.float32))


def random_walk(g: NeighbourGraph) -> EdgeShift:
    """D^-1 A: the mean over neighbours."""
    recv, send, valid = g.edges()
    return EdgeShift(jnp.zeros(g.nbr.shape[0]), recv, send, valid * _inv_degree(g.degree(), 1.0)[recv])


SPARSE_SHIFTS: dict[str, Callable[[NeighbourGraph], EdgeShift]] = {
    "laplacian": laplacian,
    "adjacency": adjacency,
    "random_walk": random_walk,
}


def _weighted_edges(pos: Array, g: NeighbourGraph, weight: Callable[[Array], Array]):
    """(recv, send, w(d) on valid edges else 0, d), (E,) each."""
    recv, send, valid = g.edges()
    d = distance(pos[recv], pos[send])
    return recv, send, valid * weight(jnp.where(valid, d, 1.0)), d


def neighbour_offsets(pos: Array, g: NeighbourGraph, weight: Callable[[Array], Array]) -> Array:
    """`graph.neighbour_offsets` on the neighbour lists: sum over edges of w(d_ij) (p_i - p_j) / d_ij."""
    recv, send, w, d = _weighted_edges(pos, g, weight)
    return _edge_differences(w / d, pos, recv, send)


def neighbour_velocities(pos: Array, vel: Array, g: NeighbourGraph, weight: Callable[[Array], Array]) -> Array:
    """`graph.neighbour_velocities` on the neighbour lists: sum over edges of w(d_ij) (v_i - v_j)."""
    recv, send, w, _ = _weighted_edges(pos, g, weight)
    return _edge_differences(w, vel, recv, send)


def _edge_differences(coeff: Array, x: Array, recv: Array, send: Array) -> Array:
    """(N, F) sum over the edges into each robot of coeff_e (x_recv - x_send)."""
    return jax.ops.segment_sum(coeff[:, None] * (x[recv] - x[send]), recv, num_segments=x.shape[0])


def to_dense(g: NeighbourGraph) -> Array:
    """The (N, N) adjacency (tests and small recordings only)."""
    recv, send, valid = g.edges()
    n = g.nbr.shape[0]
    return jnp.zeros((n, n)).at[recv, send].max(valid.astype(jnp.float32))


def neighbour_features_fn(closing_velocity: bool, weight: Callable[[Array], Array], v_max: float):
    """`graph.neighbour_features_fn` on the neighbour lists: (pos, vel, g) -> (N, dim) or (N, 2 dim)."""
    if not closing_velocity:
        return lambda pos, vel, g: neighbour_offsets(pos, g, weight)

    def both(pos: Array, vel: Array, g: NeighbourGraph) -> Array:
        recv, send, w, d = _weighted_edges(pos, g, weight)  # the edges and their weights once for both channels
        offsets = _edge_differences(w / d, pos, recv, send)
        return jnp.concatenate([offsets, _edge_differences(w, vel, recv, send) / v_max], axis=-1)

    return both
