"""Neighbour search without an N x N matrix: a hashed uniform grid (cell list) with fixed capacities.

Every robot falls in a cubic cell of side `cell`; robots are sorted by a hash of their cell, and each robot reads
the robots of its own and the adjacent cells (3 x 3 in the plane, 27 in 3-D), at most `capacity` per cell. Shapes
are static, so it runs under `jit` and `vmap`; nothing is dropped silently: the largest bucket read is returned as
`load`, and a caller whose load exceeds the capacity must run again with a larger one (outside `jit`).

What the block of adjacent cells guarantees: every robot within `cell` of robot i is in it (a coordinate differs by
at most one cell). So pairs closer than delta <= cell are all found, and i's k nearest neighbours are exact whenever
the k-th nearest candidate is within `cell`. Robots for which it is not ("stragglers", far from everyone) get their
k nearest by brute force against all N, up to `stragglers` robots per step (their count is returned too).

Distances use exactly the arithmetic of `metrics.pairwise_distances`, so counts at the collision threshold agree
with the dense path bit for bit.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_sim.core.types import Array
from swarm_sim.task.worlds import in_any_world

HASH_PRIMES = (73856093, 19349663, 83492791)  # the usual spatial-hash multipliers (Teschner et al. 2003)


class CapacityOverflow(ValueError):
    """A cell list was too small for a flight: `load` (what it needed) over `capacity`; run again with more."""

    def __init__(self, load: dict[str, int], capacity: dict[str, int]):
        super().__init__(f"cell list over capacity: needed {load}, had {capacity}")
        self.load, self.capacity = load, capacity


@dataclass(frozen=True)
class CellGrid:
    """Static sizes of a cell list (chosen on the host before a program is built)."""

    cell: float
    """Side of a cell in m: at least the collision distance (and the graph radius of a radius graph)."""
    capacity: int
    """Robots read per cell; a bucket holding more is an overflow (`load` > capacity)."""
    buckets: int
    """Size of the hash table (a power of two, about 2 N): unrelated cells sharing a bucket only add candidates."""
    stragglers: int
    """Robots per step whose k nearest neighbours are searched in the 5^dim block when the 3^dim block lacks them."""
    loners: int = 16
    """Robots per step searched by brute force over all N when even the 5^dim block lacks their k nearest."""


@struct.dataclass
class Candidates:
    """Every robot's candidate neighbours: the robots of its cell block (self excluded)."""

    idx: Array  # (N, C) robot indices; invalid slots hold 0
    valid: Array  # (N, C) bool
    dist: Array  # (N, C) distances, +inf where invalid
    load: Array  # () int32: largest bucket read (> capacity: neighbours were cut off)


def bucket_of(coord: Array, buckets: int) -> Array:
    """Hash of integer cell coordinates (..., dim) into [0, buckets)."""
    h = jnp.zeros(coord.shape[:-1], jnp.uint32)
    for axis in range(coord.shape[-1]):
        h = h ^ (coord[..., axis].astype(jnp.uint32) * jnp.uint32(HASH_PRIMES[axis]))
    return (h & jnp.uint32(buckets - 1)).astype(jnp.int32)


def block_offsets(dim: int, reach: int = 1) -> np.ndarray:
    """((2 reach + 1)^dim, dim) offsets of a cell's block, the cell itself included."""
    return np.array(list(itertools.product(range(-reach, reach + 1), repeat=dim)), np.int32)


def distance(a: Array, b: Array) -> Array:
    """|a - b| over the last axis with `metrics.pairwise_distances`' arithmetic (same floats at the same pairs)."""
    diff = a - b
    return jnp.sqrt(jnp.maximum(jnp.sum(diff * diff, axis=-1), 1e-18))


@struct.dataclass
class CellTable:
    """Robots sorted by bucket, one row each: [position, index] (indices are exact in float32 below 2^24), so a
    cell's robots are contiguous rows and a block's candidates one gather of dim + 1 floats each."""

    rows: Array  # (N, dim + 1) in bucket order
    pos: Array  # (N, dim) positions in robot order
    coord: Array  # (N, dim) int32 cell of every robot, in robot order
    start: Array  # (buckets,) first row of each bucket
    count: Array  # (buckets,) robots in each bucket


def cell_of(pos: Array, grid: CellGrid) -> Array:
    """(..., dim) int32 cell coordinates: one expression, so a robot's cell is the same wherever it is computed."""
    return jnp.floor(pos / grid.cell).astype(jnp.int32)


def cell_table(pos: Array, grid: CellGrid) -> CellTable:
    n = pos.shape[0]
    coord = cell_of(pos, grid)
    key = bucket_of(coord, grid.buckets)
    count = jnp.zeros(grid.buckets, jnp.int32).at[key].add(1)
    packed = jnp.concatenate([pos, jnp.arange(n, dtype=pos.dtype)[:, None]], axis=1)
    return CellTable(packed[jnp.argsort(key)], pos, coord, jnp.cumsum(count) - count, count)


def block_candidates(table: CellTable, who: Array, grid: CellGrid, reach: int = 1) -> Candidates:
    """Candidates of robots `who` (M,) from the (2 reach + 1)^dim cells around theirs."""
    n, dim = table.rows.shape[0], table.rows.shape[1] - 1
    me = table.pos[who]
    query = table.coord[who][:, None, :] + jnp.asarray(block_offsets(dim, reach))[None]  # (M, B, dim)
    qkey = bucket_of(query, grid.buckets)
    qstart, qcount = table.start[qkey], table.count[qkey]  # (M, B)
    slot = jnp.arange(grid.capacity, dtype=jnp.int32)
    rows = table.rows[jnp.minimum(qstart[..., None] + slot, n - 1)]  # (M, B, P, dim + 1)
    j = rows[..., -1].astype(jnp.int32)
    # Only robots of the queried cell itself: drops strangers sharing the bucket, and a bucket two block cells share
    # is not read twice.
    same_cell = jnp.all(cell_of(rows[..., :dim], grid) == query[:, :, None, :], axis=-1)
    valid = (slot < qcount[..., None]) & same_cell & (j != who[:, None, None])
    m = who.shape[0]
    idx, valid = j.reshape(m, -1), valid.reshape(m, -1)
    dist = jnp.where(valid, distance(me[:, None, :dim], rows[..., :dim].reshape(m, -1, dim)), jnp.inf)
    return Candidates(jnp.where(valid, idx, 0), valid, dist, jnp.max(qcount))


def fullest_bucket(table: CellTable) -> Array:
    """() int32: the most robots in one bucket, the largest load a block read can meet (every robot reads its own)."""
    return jnp.max(table.count)


def candidates(pos: Array, grid: CellGrid) -> Candidates:
    """The cell-block candidates of every robot, (N, 3^dim x capacity) of them."""
    return block_candidates(cell_table(pos, grid), jnp.arange(pos.shape[0]), grid)


def smallest(dist: Array, idx: Array, k: int) -> tuple[Array, Array]:
    """(indices, distances) (M, k) of the k nearest in each row of candidate distances, nearest first.

    k passes of a row minimum and a max-reduction for its index (candidates of a row are distinct robots), which
    XLA's CPU backend runs several times faster than `lax.top_k` or `argmin` for the small k of a knn graph. Of two
    candidates at exactly the same distance the higher index comes first (top_k: the lower); both are nearest.
    """
    out_idx, out_dist = [], []
    for _ in range(k):
        d = jnp.min(dist, axis=1)
        j = jnp.max(jnp.where(dist == d[:, None], idx, -1), axis=1)
        out_idx.append(jnp.maximum(j, 0))
        out_dist.append(d)
        dist = jnp.where(idx == j[:, None], jnp.inf, dist)
    return jnp.stack(out_idx, axis=1), jnp.stack(out_dist, axis=1)


def _knn_rows(cand: Candidates, k: int) -> tuple[Array, Array]:
    return smallest(cand.dist, jnp.where(cand.valid, cand.idx, -1), k)


def nearest(
    pos: Array, table: CellTable, first: Candidates, k: int, grid: CellGrid, bound: Array | None = None, relisted: int = 0
) -> tuple[Array, Array, dict[str, Array]]:
    """Exact k nearest neighbours of every robot: (indices (N, k), distances (N, k), robots beyond each tier).

    Tiers, each exact where the k-th neighbour lies within what it searched: `first`'s candidates (the cell block,
    exact within `cell`; or a `NeighbourList`'s, exact within `bound` (N,)), then a list's stale rows in the cell
    block, the rows still inexact in the block of 5^dim cells (within 2 `cell`), and the rest against all N robots
    by brute force. Each tier searches every row left to it, `relisted`, `grid.stragglers` and `grid.loners` rows
    at a time (`search_rows`), so its work follows how many there are and none is ever cut off. The robots left for
    each tier are counted ({"relisted"?, "stragglers", "loners"}).
    """
    n = pos.shape[0]
    idx, dist = _knn_rows(first, k)
    inexact = ~(dist[:, -1] <= (grid.cell if bound is None else bound))  # also catches inf: fewer than k candidates
    tiers = [("relisted", 1, grid.cell, relisted)] if bound is not None else []
    tiers.append(("stragglers", 2, 2 * grid.cell, grid.stragglers))
    counts = {}
    for name, reach, radius, size in tiers:
        counts[name] = jnp.sum(inexact).astype(jnp.int32)
        search = lambda who, reach=reach: _knn_rows(block_candidates(table, who, grid, reach), k)  # noqa: E731
        # the next tier takes the rows this one searched and missed
        idx, dist, inexact = search_rows(inexact, counts[name], max(1, size), search, (idx, dist), radius)
    counts["loners"] = jnp.sum(inexact).astype(jnp.int32)

    def brute(rows: Array) -> tuple[Array, Array]:
        d_all = jnp.where(jnp.arange(n)[None, :] == rows[:, None], jnp.inf, distance(pos[rows][:, None, :], pos[None, :, :]))
        return smallest(d_all, jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32), d_all.shape), k)

    idx, dist, _ = search_rows(inexact, counts["loners"], max(1, grid.loners), brute, (idx, dist), jnp.inf)
    return idx, dist, counts


def search_rows(rows: Array, count: Array, size: int, search, found: tuple[Array, Array], radius: float):
    """(indices, distances, missed): `found` ((N, k) each) with every row of `rows` (N,) bool (`count` of them)
    replaced by `search`'s ((size,) rows -> (size, k) each), `size` rows a pass, in passes while any are left (a
    loop as long in every world of a batch, `in_any_world`; none where no row is): the work follows the count, not
    a capacity. `missed` (N,) marks the rows searched whose k-th neighbour lies beyond `radius`."""
    n = rows.shape[0]

    def one(passes: Array, left: Array, idx: Array, dist: Array, missed: Array):
        (who,) = jnp.nonzero(left, size=size, fill_value=n)  # the first `size` rows not searched yet
        idx_w, dist_w = search(jnp.minimum(who, n - 1))
        idx, dist = idx.at[who].set(idx_w, mode="drop"), dist.at[who].set(dist_w, mode="drop")
        missed = missed.at[who].set(~(dist_w[:, -1] <= radius), mode="drop")
        return passes + 1, left.at[who].set(False, mode="drop"), idx, dist, missed

    out = (jnp.zeros((), jnp.int32), rows, *found, jnp.zeros(n, bool))
    return jax.lax.while_loop(lambda c: in_any_world(c[0] * size < count), lambda c: one(*c), out)[2:]


@struct.dataclass
class NeighbourList:
    """A Verlet list: every robot's `size` nearest cell-block candidates at the last rebuild, read for a few steps
    instead of the whole block. A robot j missing from i's list was at least `reach[i]` from i at the rebuild (the
    farthest listed distance, at most `cell`), so it is at least reach[i] - moved[i] - max(moved) from i now: i's k
    nearest from the list are exact while the k-th is nearer than that (`listed_candidates`' bound); rows that are
    not go to the cell block (`nearest`)."""

    idx: Array  # (N, M) robot indices; invalid slots hold 0
    valid: Array  # (N, M) bool
    ref: Array  # (N, dim) positions at the rebuild, m
    reach: Array  # (N,) m: every robot closer than this to i at the rebuild is in i's row

    @staticmethod
    def build(pos: Array, cand: Candidates, size: int, cell: float) -> NeighbourList:
        """The `size` nearest of cell-block candidates `cand` (which hold everyone within `cell`) at positions `pos`."""
        if size >= cand.dist.shape[1]:  # the whole block fits: everyone within `cell` is listed
            return NeighbourList(cand.idx, cand.valid, pos, jnp.full(pos.shape[0], cell, pos.dtype))
        vals, at = jax.lax.top_k(-cand.dist, size)  # (N, size): never sliced, which XLA's CPU backend runs 5x slower
        valid = jnp.isfinite(vals)
        idx = jnp.where(valid, jnp.take_along_axis(cand.idx, at, axis=1), 0)
        # not listed: at least as far as the farthest listed (inf if the block had fewer), or outside the block
        return NeighbourList(idx, valid, pos, jnp.minimum(-jnp.min(vals, axis=1), cell))


LIST_SLACK = 1e-4
"""m taken off a list's bound: float rounding of the distances it compares is far below this."""


def moved(pos: Array, near: NeighbourList) -> Array:
    """(N,) m every robot moved since the list was built."""
    return jnp.sqrt(jnp.sum((pos - near.ref) ** 2, axis=-1))


def listed_candidates(pos: Array, near: NeighbourList) -> tuple[Candidates, Array]:
    """(candidates from the list at positions `pos`, bound (N,) m within which row i's k nearest are exact)."""
    dist = jnp.where(near.valid, distance(pos[:, None, :], pos[near.idx]), jnp.inf)
    gone = moved(pos, near)
    bound = near.reach - gone - jnp.max(gone) - LIST_SLACK
    return Candidates(near.idx, near.valid, dist, jnp.array(0, jnp.int32)), bound


def nearest_as_candidates(idx: Array, dist: Array) -> Candidates:
    """Exact k nearest (`nearest`) as candidates: every robot within the k-th distance of i is among them, so pairs
    closer than delta are complete while fewer than k of them are (`PartnerSet.add`'s `hits` says so)."""
    return Candidates(idx, jnp.ones(idx.shape, bool), dist, jnp.array(0, jnp.int32))


def within(cand: Candidates, radius: float, capacity: int) -> tuple[Array, Array, Array]:
    """Up to `capacity` candidates closer than `radius` (<= cell) per robot, nearest first: (idx, mask, largest count)."""
    hit = cand.valid & (cand.dist < radius)
    score = jnp.where(hit, -cand.dist, -jnp.inf)
    vals, at = jax.lax.top_k(score, capacity)
    return jnp.take_along_axis(cand.idx, at, axis=1), jnp.isfinite(vals), jnp.max(jnp.sum(hit, axis=1)).astype(jnp.int32)


def collision_pairs(cand: Candidates, delta: float) -> Array:
    """Unordered pairs closer than delta (<= cell): each is a candidate of both its robots."""
    return jnp.sum(cand.dist < delta) // 2


def colliding(cand: Candidates, delta: float) -> Array:
    """(N,) bool: robots closer than delta to another."""
    return jnp.any(cand.dist < delta, axis=1)


@struct.dataclass
class PartnerSet:
    """For every robot, the robots it has been closer than delta to: the sparse form of the dense (N, N) `DenseContacts.ever`."""

    partners: Array  # (N, M) robot indices in the order met, N where empty
    load: Array  # () int32: most partners any robot had (> M: some were cut off)
    hits: Array  # () int32: most pairs one robot was in at one step

    @staticmethod
    def empty(robots: int, size: int) -> PartnerSet:
        zero = jnp.array(0, jnp.int32)
        return PartnerSet(jnp.full((robots, size), robots, jnp.int32), zero, zero)

    def add(self, cand: Candidates, delta: float, per_step: int) -> PartnerSet:
        """The set with this step's colliding pairs added, up to `per_step` per robot; `load` counts every partner,
        kept or not, and `hits` the most pairs a robot was in at once (over `per_step`: some were not looked at)."""
        n, size = self.partners.shape
        near = jnp.where(cand.dist < delta, cand.dist, jnp.inf)
        hit_idx, hit_dist = smallest(near, jnp.where(cand.valid, cand.idx, -1), per_step)  # (N, H)
        partners, count = self.partners, jnp.sum(self.partners < n, axis=1)
        slots = jnp.arange(size)[None, :]
        for h in range(per_step):
            j = hit_idx[:, h]
            new = (hit_dist[:, h] < delta) & ~jnp.any(partners == j[:, None], axis=1)
            partners = jnp.where(new[:, None] & (slots == count[:, None]), j[:, None], partners)
            count = count + new
        hits = jnp.max(jnp.sum(cand.dist < delta, axis=1)).astype(jnp.int32)
        return PartnerSet(partners, jnp.maximum(self.load, jnp.max(count).astype(jnp.int32)), jnp.maximum(self.hits, hits))

    def pairs(self) -> Array:
        """Distinct pairs that ever collided (each pair is in both robots' sets)."""
        return jnp.sum(self.partners < self.partners.shape[0]) // 2

    def any(self) -> Array:
        """(N,) bool: robots that ever collided."""
        return self.partners[:, 0] < self.partners.shape[0]
