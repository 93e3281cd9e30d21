"""Uniform random points at least a gap apart (dart throwing), vectorised: the points the sequential rule keeps,
in O(N log N) NumPy and k-d tree work instead of a Python loop over every candidate.

The rule: candidates come in batches of 4 N uniform draws; in order, a candidate is kept if no point kept before it
is closer than the gap (dx*dx + dy*dy < gap**2, in float64), until N are kept. Within a batch that is the
lexicographically first maximal independent set of the candidates' conflict graph, found in rounds: a candidate is
kept once every earlier candidate it conflicts with is rejected, and rejected once one of them is kept.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

SLACK = 1e-9
"""Pairs are gathered from the k-d tree within gap x (1 + SLACK), then decided by the rule's own float64 test, so a
pair at the gap to the last bit is judged exactly as the sequential rule judges it."""
TREE = dict(balanced_tree=False, compact_nodes=False)
"""k-d trees built by sliding midpoint, not median: 2-3x faster to build over millions of candidates, and a tree's
shape changes only the order in which pairs are found, never which (the rounds below read them as a set)."""
GROW_AFTER = 50
"""Batches tried at one side before the square grows by GROWTH: a square too dense to fill grows instead of looping."""
GROWTH = 1.2


def dart_throw(n: int, side: float, gap: float, rng: np.random.Generator) -> np.ndarray:
    """n uniform random points (n, 2) in a centred square of `side`, at least `gap` apart (the rule above; a square
    too dense to fill grows by 20% after 50 batches)."""
    kept = np.empty((0, 2))
    tries = 0
    while len(kept) < n:
        cand = rng.uniform(-side / 2, side / 2, size=(4 * n, 2))
        fresh = cand[_clear_of(cand, kept, gap)]
        kept = np.concatenate([kept, fresh[_first_independent(fresh, gap)][: n - len(kept)]])
        tries += 1
        if tries > GROW_AFTER:
            side *= GROWTH
            tries = 0
    return kept


def _too_close(a: np.ndarray, ia: np.ndarray, b: np.ndarray, ib: np.ndarray, gap: float) -> np.ndarray:
    """The rule's test for the pairs (a[ia[k]], b[ib[k]]): closer than `gap`. Gathered column by column and computed
    in place (5x faster than gathering rows over millions of pairs; the same float64 operations in the same order)."""
    dx, dy = (np.take(np.ascontiguousarray(a[:, c]), ia) - np.take(np.ascontiguousarray(b[:, c]), ib) for c in (0, 1))
    dx *= dx
    dy *= dy
    dx += dy
    return dx < gap**2


def _clear_of(cand: np.ndarray, kept: np.ndarray, gap: float) -> np.ndarray:
    """(len(cand),) bool: no kept point closer than `gap`."""
    clear = np.ones(len(cand), bool)
    if len(kept) == 0:
        return clear
    pairs = cKDTree(cand, **TREE).sparse_distance_matrix(cKDTree(kept, **TREE), gap * (1 + SLACK), output_type="ndarray")
    i, j = pairs["i"], pairs["j"]
    clear[i[_too_close(kept, j, cand, i, gap)]] = False
    return clear


def _first_independent(points: np.ndarray, gap: float) -> np.ndarray:
    """Indices, ascending, of the points the sequential rule keeps from `points` alone (no point kept before them)."""
    pairs = cKDTree(points, **TREE).query_pairs(gap * (1 + SLACK), output_type="ndarray")
    pairs = pairs[_too_close(points, pairs[:, 0], points, pairs[:, 1], gap)]
    early, late = pairs.min(axis=1), pairs.max(axis=1)  # `late` conflicts with the earlier `early`
    UNDECIDED, KEPT, REJECTED = 0, 1, 2  # noqa: N806
    state = np.zeros(len(points), np.int8)
    while True:
        open_ = state[late] == UNDECIDED
        early, late = early[open_], late[open_]  # a decided point's pairs decide nothing more
        waiting = np.zeros(len(points), bool)
        waiting[late[state[early] != REJECTED]] = True  # an earlier conflicting point is kept or still open
        state[(state == UNDECIDED) & ~waiting] = KEPT
        state[late[state[early] == KEPT]] = REJECTED
        if not np.any(state == UNDECIDED):
            return np.flatnonzero(state == KEPT)
