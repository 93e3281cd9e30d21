"""Sizing a flight's cell list on the host (NumPy), before its program is built, and enlarging it after an overflow.

The cell list's shapes are static, so its sizes are chosen from what the host knows: the start and goal layouts.
The cell is made wide enough that most robots have their k nearest neighbours in their cell block (the rest are
stragglers, searched by brute force), capacities hold the fullest cell of either layout with a margin. A flight
segment that still overflows anywhere (robots bunch up on the way) is flown again with `grow`'s larger sizes:
never a silent drop.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.spatial import cKDTree

from swarm_sim.config import SwarmConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.task import sparse_step

CELL_QUANTILES = (0.5, 0.75, 0.9, 0.95, 0.99, 0.999)
"""Cells tried: each covers the k-th neighbour distance of this share of robots in the start and goal layouts."""
MARGIN = 1.5
"""Capacities are this many times what the layouts need (robots bunch up in flight), rounded up (`cell_slots`, `pow2`)."""
LISTED_CELL_MARGIN = 3.0
"""The cell capacity's margin where a Verlet list reads the cell block only once per rebuild: room is cheap there,
and a flight segment that outgrows its cells is flown again (robots crossing a 10,000-robot field bunched to 3x the fullest
cell of either layout, docs/scale.md)."""


PASS_SHARES = {"relisted": 1 / 16, "stragglers": 1 / 32, "loners": 1 / 512}
"""Where a pass costs more than its rows (on an accelerator: its kernels' launches and a wait for the loop's
condition), the least share of the swarm a tier of the neighbour search takes per pass (`neighbours.search_rows`),
rounded up to a power of two. A 10,000-robot crossing left 11.8%, 4.0% and 0.38% of its robots to these tiers at
most (docs/scale.md): about two passes each, not dozens. On the CPU a pass costs its rows alone, so there the
tiers take what the layouts ask for, and the rows of a last pass that are not needed are fewer."""


def pow2(x: float) -> int:
    return 1 << max(0, math.ceil(math.log2(max(1.0, x))))


CAPACITY_STEP = 8
"""Cell capacities are rounded up to a multiple of this, not to a power of two: every robot reads 3^dim x capacity
candidates per step, so a load of 28 costs 48 slots, not 64 (the results are exact either way)."""


def cell_slots(x: float) -> int:
    return CAPACITY_STEP * max(1, math.ceil(x / CAPACITY_STEP))


def plan(
    starts: np.ndarray, goals: np.ndarray, swarm: SwarmConfig, base: ScaleConfig = ScaleConfig(), shares: dict | None = None
) -> ScaleConfig:
    """`base` with the cell, its capacity and the tiers' rows a pass sized for a flight from `starts` to `goals`
    ((N, dim) each); `shares` (tier -> share of the swarm, PASS_SHARES on an accelerator) are the least rows a pass.

    The cell is the candidate (a quantile of the layouts' k-th neighbour distances, plus a Verlet list's skin) of
    least work per step: the cell block read by every robot (once per list rebuild with a list), the rows a list
    may have gone stale for, the stragglers' 5^dim cells and the loners' N distances each.
    """
    n = len(starts)
    if n < base.sparse_from or n < 3:
        return base
    g, delta, dim = swarm.graph, swarm.task.delta, starts.shape[1]
    k, listed = sparse_step.nearest_count(g, n, base), sparse_step.lists_neighbours(g, base)
    # a listed robot's neighbours stay exact while it and every other robot moved less than half this in all
    skin = 2 * sparse_step.list_skin(swarm, base) if listed else 0.0
    kth = np.concatenate([cKDTree(p).query(p, k=k + 1, workers=-1)[0][:, -1] for p in (starts, goals)])  # every core
    floor = max(delta, g.radius if g.kind == "radius" else 0.0)
    cells = [base.cell] if base.cell else sorted({max(floor, float(np.quantile(kth, q)) + skin) for q in CELL_QUANTILES})
    ranked = [np.sort(kth[:n]), np.sort(kth[n:])]  # each layout's, sorted once: a count beyond r is one search
    beyond = lambda r: MARGIN * max(n - np.searchsorted(x, r, side="right") for x in ranked)  # noqa: E731  (robots, either layout)
    best = None
    for cell in cells:
        fullest = max(fullest_cell(p, cell) for p in (starts, goals))
        capacity = max(base.cell_capacity, cell_slots((LISTED_CELL_MARGIN if listed else MARGIN) * fullest))
        stragglers = min(n, max(base.stragglers, pow2(beyond(cell))))
        loners = min(n, max(base.loners, pow2(beyond(2 * cell))))
        relisted = min(n, max(base.relisted, stragglers, pow2(beyond(cell - skin)))) if listed else base.relisted
        block = n * 3**dim * capacity
        if listed:
            block = block / base.list_skin_steps + n * base.list_size + relisted * 3**dim * capacity
        work = block + stragglers * 5**dim * capacity + loners * n
        if best is None or work < best[0]:
            sizes = dict(cell=cell, cell_capacity=capacity, stragglers=stragglers, loners=loners, relisted=relisted)
            best = (work, dataclasses.replace(base, **sizes))
    # the rows a tier takes per pass: what the layouts ask for (the work above), at least `shares` of the swarm
    shares = {k: v for k, v in (shares or {}).items() if listed or k != "relisted"}
    return dataclasses.replace(best[1], **{k: min(n, max(getattr(best[1], k), pow2(v * n))) for k, v in shares.items()})


def fullest_cell(points: np.ndarray, cell: float) -> int:
    """Most of `points` (N, dim) in one cell of side `cell` (cells numbered along each axis, then as one integer:
    counted in O(N) where there are not many more cells than points, else by a 1-D sort, O(N log N))."""
    index = np.floor(points / cell).astype(np.int64)
    index -= index.min(axis=0)
    shape = tuple(index.max(axis=0) + 1)
    flat = np.ravel_multi_index(tuple(index.T), shape)
    if math.prod(shape) <= 4 * len(points):
        return int(np.bincount(flat).max())
    return int(np.unique(flat, return_counts=True)[1].max())


CAPACITY_FIELDS = {
    "cell": "cell_capacity",
    "stragglers": "stragglers",
    "partners": "partners",
    "hits": "step_partners",
    "loners": "loners",
    "relisted": "relisted",
    "radius": "radius_capacity",
}


def grow(scale: ScaleConfig, load: dict[str, int], robots: int) -> ScaleConfig:
    """`scale` with every capacity that `load` exceeded raised to hold it with a margin."""
    changes = {}
    for key, needed in load.items():
        name = CAPACITY_FIELDS[key]
        old = getattr(scale, name)
        if key == "cell":  # every robot reads 3^dim x this per step: grow by the margin, not by doubling
            size = max(old + CAPACITY_STEP, cell_slots(MARGIN * needed))
        else:
            size = max(old * 2, pow2(MARGIN * needed))
        changes[name] = min(size, robots) if key in ("stragglers", "loners", "relisted") else size
    return dataclasses.replace(scale, **changes)
