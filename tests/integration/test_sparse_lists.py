"""The sparse path against the dense one: cell-list collisions and separations against brute force (cell borders
included), the knn graph, shift operators, neighbour offsets and the GCN against their (N, N) forms, the sparse env
against the dense env, permutation equivariance, ever-collided sets, and overflow detection."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import GraphConfig, SwarmConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.learn import networks
from swarm_sim.task import graph, metrics, neighbour_plan, neighbours, sparse_graph, sparse_step
from swarm_sim.task.neighbours import CellGrid, PartnerSet
from swarm_sim.task.topology import DenseContacts

DELTA = 0.3


def brute_distances(pos: np.ndarray) -> np.ndarray:
    """float32 all-pairs distances with metrics.pairwise_distances' arithmetic, in NumPy (+inf diagonal)."""
    pos = np.asarray(pos, np.float32)
    diff = pos[:, None, :] - pos[None, :, :]
    sq = diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1]
    d = np.sqrt(np.maximum(sq, np.float32(1e-18)))
    np.fill_diagonal(d, np.inf)
    return d


def crowded_layout(n: int, cell: float, seed: int) -> np.ndarray:
    """Random robots at about one per 0.25 m^2 (many pairs within DELTA) plus pairs straddling cell borders and corners."""
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(0.25 * n))
    pos = rng.uniform(0, side, (n, 2))
    m = n // 10  # a tenth of the robots in pairs across a border, 0.1 .. 0.29 m apart
    lines = rng.integers(1, max(2, int(side / cell)), m) * cell
    gap = rng.uniform(0.05, 0.145, m)
    y = rng.uniform(0, side, m)
    pos[:m] = np.stack([lines - gap, y], 1)
    pos[m : 2 * m] = np.stack([lines + gap, y + rng.uniform(-0.05, 0.05, m)], 1)
    corners = rng.integers(1, max(2, int(side / cell)), (m // 2, 2)) * cell
    pos[2 * m : 2 * m + m // 2] = corners - 0.09
    pos[2 * m + m // 2 : 2 * m + 2 * (m // 2)] = corners + 0.09  # 0.25 m apart diagonally, through a cell corner
    return pos.astype(np.float32)


@pytest.mark.parametrize("n", [50, 1000, 5000])
def test_cell_list_finds_every_collision_and_the_min_separation(n):
    cell = 0.5
    pos = crowded_layout(n, cell, seed=n)
    grid = CellGrid(cell, 32, 1 << (2 * n - 1).bit_length(), n)

    @jax.jit  # one program: op by op, the many small ones took four times as long
    def search(pos):
        table = neighbours.cell_table(pos, grid)
        cand = neighbours.block_candidates(table, jnp.arange(n), grid)
        _, nd, _ = neighbours.nearest(pos, table, cand, 1, grid)
        return cand.load, neighbours.collision_pairs(cand, DELTA), neighbours.colliding(cand, DELTA), jnp.min(nd)

    load, pairs, colliding, nearest = search(jnp.asarray(pos))
    assert int(load) <= grid.capacity  # else the comparison below would be meaningless
    d = brute_distances(pos)
    expected = int(np.sum(d < DELTA) // 2)
    assert expected > n // 10  # the layout really is crowded, border pairs included
    assert int(pairs) == expected
    np.testing.assert_array_equal(np.asarray(colliding), np.any(d < DELTA, axis=1))
    assert float(nearest) == float(d.min())


def sparse_layout(n: int, seed: int) -> np.ndarray:
    """Clusters and lone robots far from everyone, so that some robots' k nearest lie outside their cell block."""
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 12, (n, 2))
    pos[: n // 20] = rng.uniform(40, 200, (n // 20, 2))  # alone: k nearest by brute force
    pos[n // 20 : n // 10] = rng.uniform(14, 24, (n // 20, 2))  # sparse: k nearest within the 5 x 5 cell block
    return pos.astype(np.float32)


@pytest.mark.parametrize("k,passes", [(1, 1), (2, 1), (3, 1), (2, 4)])
def test_knn_graph_equals_the_dense_one_stragglers_included(k, passes):
    # passes > 1: the tiers take fewer rows at a time than are left to them, and search the rest in more passes
    n = 400
    pos = jnp.asarray(sparse_layout(n, k))
    grid = CellGrid(1.0, 16, 1024, n // 4 if passes == 1 else 10, n // 8 if passes == 1 else 6)

    @jax.jit
    def both(pos):
        table = neighbours.cell_table(pos, grid)
        cand = neighbours.block_candidates(table, jnp.arange(n), grid)
        nbr, _, counts = neighbours.nearest(pos, table, cand, k, grid)
        g = sparse_graph.NeighbourGraph(nbr, jnp.ones(nbr.shape, bool))
        dense = graph.knn_adjacency(metrics.pairwise_distances(pos), k)
        return cand.load, counts, sparse_graph.to_dense(g), g.degree(), dense

    load, counts, got, degree, dense = both(pos)
    stragglers, loners = counts["stragglers"], counts["loners"]
    assert int(load) <= grid.capacity and 0 < int(loners) < int(stragglers)  # all three tiers at work
    assert (int(stragglers) > (passes - 1) * grid.stragglers) and (int(loners) > (passes - 1) * grid.loners)
    np.testing.assert_array_equal(np.asarray(got), np.asarray(dense))
    np.testing.assert_allclose(np.asarray(degree), np.asarray(dense.sum(axis=1)))


def test_a_verlet_list_keeps_the_knn_exact_as_robots_move():
    """A list built at one layout, read at a later one: rows it may have gone stale for (a robot moved far) are
    searched again in the cell block, so the k nearest equal brute force's while most rows come from the list."""
    n, k = 600, 3
    rng = np.random.default_rng(4)
    before = rng.uniform(0, 30, (n, 2)).astype(np.float32)
    after = before + rng.uniform(-0.1, 0.1, (n, 2)).astype(np.float32)  # a few steps of flight
    jumpers = rng.choice(n, 30, replace=False)
    turn = rng.uniform(0, 2 * np.pi, 30)
    after[jumpers] = before[jumpers] + 1.2 * np.stack([np.cos(turn), np.sin(turn)], 1)  # farther than the rest
    grid = CellGrid(4.0, 32, 2048, n, n)

    @jax.jit
    def read(before, pos):
        near = neighbours.NeighbourList.build(before, neighbours.candidates(before, grid), 16, grid.cell)
        first, bound = neighbours.listed_candidates(pos, near)
        table = neighbours.cell_table(pos, grid)
        found = [neighbours.nearest(pos, table, first, k, grid, bound, relisted=r) for r in (n, 4)]
        _, list_only = neighbours.smallest(first.dist, jnp.where(first.valid, first.idx, -1), k)
        nbr = found[0][0]
        got = sparse_graph.to_dense(sparse_graph.NeighbourGraph(nbr, jnp.ones(nbr.shape, bool)))
        return found, list_only, got, graph.knn_adjacency(metrics.pairwise_distances(pos), k)

    ((nbr, dist, counts), (few_nbr, few_dist, few)), list_only, got, dense = read(jnp.asarray(before), jnp.asarray(after))
    assert 0 < int(counts["relisted"]) < n // 2, counts  # rows the list may have missed a neighbour in; not all
    expected = np.sort(brute_distances(after), axis=1)[:, :k]
    np.testing.assert_array_equal(np.sort(np.asarray(dist), axis=1), expected)
    assert np.any(np.asarray(list_only) != expected)  # the list alone had gone stale in places: the block fixed them
    np.testing.assert_array_equal(np.asarray(got), np.asarray(dense))
    # stale rows searched 4 at a time, in many passes: the same neighbours
    assert int(few["relisted"]) > 4
    np.testing.assert_array_equal(np.asarray(few_nbr), np.asarray(nbr))
    np.testing.assert_array_equal(np.asarray(few_dist), np.asarray(dist))


def test_the_verlet_list_is_kept_until_a_robot_moves_past_its_skin():
    """At rest or with every move inside the skin the list is kept (no rebuild); one robot past it rebuilds the list.
    Between rebuilds the cell load is still that of the robots' current cells: an overflow is never missed."""
    n, cfg = 400, SwarmConfig(graph=GraphConfig(k=3))
    scale = ScaleConfig(cell=4.0, cell_capacity=4, stragglers=n, loners=n, relisted=n)
    view, skin = sparse_step.SparseView(n, cfg, scale), sparse_step.list_skin(cfg, scale)
    measure = jax.jit(lambda pos, near=None: view.measure(pos, jnp.zeros((n, 2)), near=near))  # a build, a read
    every = np.stack(np.meshgrid(np.arange(20), np.arange(20)), -1).reshape(-1, 2)
    before = ((2 * every + 0.5) * 4.0).astype(np.float32)  # one robot in every other 4 m cell, e.g. cell (10, 10)
    before[1:5] = [[39.9, 40.5 + 0.1 * i] for i in range(4)]  # four in cell (9, 10), just across its border
    (near, _), _, _, load = measure(jnp.asarray(before))
    assert int(load["cell"]) == 4  # the fullest cell: robots 1-4
    inside = before.copy()
    inside[1:5, 0] += 0.2  # into cell (10, 10), well inside the skin: five robots there now
    (kept, _), _, _, load = measure(jnp.asarray(inside), near)
    np.testing.assert_array_equal(np.asarray(kept.ref), before)  # not rebuilt
    assert int(load["cell"]) >= 5 > scale.cell_capacity  # seen without a rebuild (its bucket may hold other cells too)
    past = inside.copy()
    past[7] += np.float32([1.01 * skin, 0.0])
    (rebuilt, _), _, _, _ = measure(jnp.asarray(past), kept)
    np.testing.assert_array_equal(np.asarray(rebuilt.ref), past)


def random_graphs(n: int = 300, seed: int = 0):
    """(positions, knn NeighbourGraph, radius NeighbourGraph) of a random layout, and the dense adjacencies."""
    grid = CellGrid(3.0, 64, 1024, n)

    @jax.jit  # one program: op by op, the many small ones took several times as long
    def build(pos):
        table = neighbours.cell_table(pos, grid)
        cand = neighbours.block_candidates(table, jnp.arange(n), grid)
        nbr, _, _ = neighbours.nearest(pos, table, cand, 2, grid)
        knn = sparse_graph.NeighbourGraph(nbr, jnp.ones(nbr.shape, bool))
        idx, mask, most = neighbours.within(cand, 1.5, 48)
        radius = sparse_graph.NeighbourGraph(idx, mask, listed_both_ways=True)
        dist = metrics.pairwise_distances(pos)
        return most, (knn, graph.knn_adjacency(dist, 2)), (radius, graph.radius_adjacency(dist, 1.5 - 1e-6))

    pos = jnp.asarray(sparse_layout(n, seed))
    most, *pairs = build(pos)
    assert int(most) <= 48
    return pos, *pairs


@pytest.mark.slow
@pytest.mark.parametrize("shift,proximity", [("laplacian", "linear"), ("adjacency", "inverse"), ("random_walk", "linear")])
def test_shift_operators_and_neighbour_offsets_equal_the_dense_ones(shift, proximity):
    pos, *pairs = random_graphs()
    z = jax.random.normal(jax.random.PRNGKey(1), (pos.shape[0], 7))
    fn = graph.shift_operator_fn(shift)
    weight = graph.proximity_weight_fn(GraphConfig(proximity=proximity))
    vel = jax.random.normal(jax.random.PRNGKey(2), pos.shape)

    @jax.jit  # both forms of each quantity in one program
    def forms(sparse, dense):
        dist = metrics.pairwise_distances(pos)
        offsets = sparse_graph.neighbour_offsets(pos, sparse, weight), graph.neighbour_offsets(pos, dist, dense, weight)
        velocities = (
            sparse_graph.neighbour_velocities(pos, vel, sparse, weight),
            graph.neighbour_velocities(vel, dist, dense, weight),
        )
        return sparse_graph.to_dense(sparse), (fn(sparse) @ z, fn(dense) @ z), offsets, velocities

    for sparse, dense in pairs:
        adjacency, shifted, (got, want), (got_v, want_v) = forms(sparse, dense)
        np.testing.assert_array_equal(np.asarray(adjacency), np.asarray(dense))
        np.testing.assert_allclose(np.asarray(shifted[0]), np.asarray(shifted[1]), atol=2e-5)
        # the dense form sums w_ij p_i - w_ij p_j with |p| up to 200 m: its own rounding is ~1e-4 there (relative, for
        # the larger inverse weights)
        np.testing.assert_allclose(np.asarray(got), np.asarray(want), atol=5e-4, rtol=1e-4)
        assert float(jnp.max(jnp.abs(want_v))) > 0.1  # neighbours within the sense radius move relative to each other
        np.testing.assert_allclose(np.asarray(got_v), np.asarray(want_v), atol=1e-4, rtol=1e-4)


def test_gcn_on_the_sparse_graph_equals_the_dense_gcn():
    pos, (knn, dense), _ = random_graphs(seed=3)
    model = networks.GCNPolicy(action_dim=2, hidden=(16, 16), hops=3)
    obs = jax.random.normal(jax.random.PRNGKey(2), (pos.shape[0], 6))
    params = networks.init_params(model, jax.random.PRNGKey(0), 6)
    fn = graph.shift_operator_fn("laplacian")
    apply = jax.jit(lambda g: model.apply(params, obs, fn(g))[0])  # a program per form
    mean_sparse, mean_dense = apply(knn), apply(dense)
    np.testing.assert_allclose(np.asarray(mean_sparse), np.asarray(mean_dense), atol=1e-5)


def test_partner_sets_hold_exactly_the_pairs_that_ever_collided():
    n, grid = 300, CellGrid(0.5, 32, 1024, 300)
    rng = np.random.default_rng(0)
    ever, dense = PartnerSet.empty(n, 16), np.zeros((n, n), bool)
    add = jax.jit(lambda ever, pos: ever.add(neighbours.candidates(pos, grid), DELTA, 8))  # one program, four calls
    for _ in range(4):
        pos = rng.uniform(0, 8, (n, 2)).astype(np.float32)
        ever = add(ever, jnp.asarray(pos))
        dense |= brute_distances(pos) < DELTA
    assert int(ever.load) <= 16 and int(ever.hits) <= 8
    assert int(ever.pairs()) == int(dense.sum() // 2) > 0
    np.testing.assert_array_equal(np.asarray(ever.any()), dense.any(axis=1))
    # the env's two forms of the bookkeeping answer an episode summary alike
    sets, matrix = sparse_step.SparseContacts(ever, {}), DenseContacts(jnp.asarray(dense))
    assert int(sets.collided_pairs()) == int(matrix.collided_pairs()) == int(ever.pairs())
    np.testing.assert_array_equal(np.asarray(sets.collided_robots()), np.asarray(matrix.collided_robots()))


def test_overflow_is_reported_not_dropped():
    crowded = jnp.asarray(crowded_layout(500, 0.5, 1))

    def read(pos, capacity):
        cand = neighbours.candidates(pos, CellGrid(0.5, capacity, 1024, 8))
        return cand.load, neighbours.collision_pairs(cand, DELTA)

    (small_load, small_pairs), (big_load, big_pairs) = (jax.jit(read, static_argnums=1)(crowded, c) for c in (2, 64))
    assert int(small_load) == int(big_load) > 2  # the load says how many a cell held, whatever was read
    assert int(small_pairs) < int(big_pairs)
    lone, grid = jnp.asarray(sparse_layout(400, 0)), CellGrid(1.0, 16, 1024, 4, 2)

    @jax.jit
    def search(pos):
        table = neighbours.cell_table(pos, grid)
        return neighbours.nearest(pos, table, neighbours.block_candidates(table, jnp.arange(400), grid), 2, grid)[2]

    counts = search(lone)
    assert int(counts["stragglers"]) > 4 and int(counts["loners"]) > 2  # more than a tier's pass: reported, all searched
    grown = neighbour_plan.grow(ScaleConfig(cell_capacity=2, stragglers=4), {"cell": 19, "stragglers": 30, "loners": 9}, 400)
    assert grown.cell_capacity >= 19 and grown.stragglers >= 30 and grown.loners >= 9
    # a cell's capacity grows to the margin over what it needed, in steps of 8 (1.5 x 28 = 42 -> 48), not to 64
    assert neighbour_plan.grow(ScaleConfig(cell_capacity=16), {"cell": 28}, 10_000).cell_capacity == 48


def test_cell_plan_sizes_capacities_from_the_layouts():
    rng = np.random.default_rng(0)
    starts, goals = rng.uniform(0, 60, (2000, 2)), rng.uniform(0, 30, (2000, 2))
    swarm = SwarmConfig()
    scale = neighbour_plan.plan(starts, goals, swarm, ScaleConfig(sparse_from=1))
    assert scale.cell >= swarm.task.delta
    for pts in (starts, goals):
        assert np.unique(np.floor(pts / scale.cell), axis=0, return_counts=True)[1].max() <= scale.cell_capacity
    radius = dataclasses.replace(swarm, graph=GraphConfig(kind="radius", radius=4.0))
    assert neighbour_plan.plan(starts, goals, radius, ScaleConfig(sparse_from=1)).cell >= 4.0
    few = ScaleConfig().sparse_from - 1
    assert neighbour_plan.plan(starts[:few], goals[:few], swarm) == ScaleConfig()  # dense below the crossover
