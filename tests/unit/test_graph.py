"""Communication graphs and shift operators: knn, radius, the normalised Laplacian, neighbour offsets."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.config import GraphConfig
from swarm_sim.task import graph, metrics


def test_knn_graph_and_laplacian():
    pos = jnp.array([[0.0, 0.0], [1.0, 0.0], [5.0, 0.0], [5.5, 0.0]])
    adj = graph.knn_adjacency(metrics.pairwise_distances(pos), 1)
    np.testing.assert_array_equal(adj, [[0, 1, 0, 0], [1, 0, 0, 0], [0, 0, 0, 1], [0, 0, 1, 0]])
    lap = graph.normalized_laplacian(adj)
    np.testing.assert_allclose(lap, np.eye(4) - np.asarray(adj))  # degree 1 everywhere
    np.testing.assert_allclose(np.linalg.eigvalsh(np.asarray(lap)), [0, 0, 2, 2], atol=1e-6)
    iso = graph.normalized_laplacian(jnp.zeros((2, 2)))
    np.testing.assert_allclose(iso, np.eye(2))
    radius = graph.radius_adjacency(metrics.pairwise_distances(pos), 1.5)
    assert int(radius.sum()) == 4


@pytest.mark.parametrize("proximity", ["linear", "inverse"])
def test_neighbour_offsets_point_away_from_close_neighbours(proximity):
    pos = jnp.array([[0.0, 0.0], [0.5, 0.0], [10.0, 0.0]])
    dist = metrics.pairwise_distances(pos)
    adj = jnp.ones((3, 3)) - jnp.eye(3)
    weight = graph.proximity_weight_fn(GraphConfig(sense_radius=1.5, proximity=proximity))
    off = graph.neighbour_offsets(pos, dist, adj, weight)
    assert off[0, 0] < 0 < off[1, 0]  # pushed apart
    np.testing.assert_allclose(off[2], 0.0)  # beyond the sensing radius
    shifted = graph.neighbour_offsets(pos + 100.0, dist, adj, weight)
    np.testing.assert_allclose(shifted, off, atol=1e-4)  # translation invariant
    # 0.5 m apart: 1 - 0.5/1.5 = 2/3 (linear), 1/0.5 - 1/1.5 = 4/3 (inverse)
    assert float(off[1, 0]) == pytest.approx({"linear": 2 / 3, "inverse": 4 / 3}[proximity], rel=1e-5)


def test_inverse_proximity_lets_the_nearest_neighbour_dominate():
    pos = jnp.array([[0.0, 0.0], [0.3, 0.0], [-1.2, 0.0]])  # one neighbour close on the right, one far on the left
    dist = metrics.pairwise_distances(pos)
    adj = jnp.ones((3, 3)) - jnp.eye(3)
    ratio = {}
    for proximity in ("linear", "inverse"):
        off = graph.neighbour_offsets(pos, dist, adj, graph.proximity_weight_fn(GraphConfig(proximity=proximity)))
        ratio[proximity] = -float(off[0, 0])  # net push to the left, away from the close one
    assert ratio["inverse"] > 2.0 * ratio["linear"] > 0


def test_closing_velocity_channel_says_how_fast_the_nearest_close_in():
    pos = jnp.array([[0.0, 0.0], [0.5, 0.0], [-1.2, 0.0], [10.0, 0.0]])
    vel = jnp.array([[1.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])  # 0 and 1 head-on; 2 follows 0; 3 far away
    dist = metrics.pairwise_distances(pos)
    adj = jnp.ones((4, 4)) - jnp.eye(4)
    cfg = GraphConfig(proximity="inverse", closing_velocity=True)
    near = graph.neighbour_features_fn(cfg, v_max=2.0)(pos, vel, dist, adj)
    assert near.shape == (4, 4)
    np.testing.assert_allclose(near[:, :2], graph.neighbour_offsets(pos, dist, adj, graph.proximity_weight_fn(cfg)))
    # robot 0: w(0.5) (v0 - v1) / v_max from the head-on one (2 m/s apart), nothing from the one at its speed
    np.testing.assert_allclose(near[0, 2:], [(1 / 0.5 - 1 / 1.5) * 2.0 / 2.0, 0.0], rtol=1e-5)
    np.testing.assert_allclose(near[3, 2:], 0.0)  # beyond the sense radius
    off = graph.neighbour_features_fn(GraphConfig(proximity="inverse"), v_max=2.0)(pos, vel, dist, adj)
    np.testing.assert_array_equal(off, near[:, :2])  # without the channel: the offsets alone


def test_every_shift_the_config_names_is_built_and_no_other():
    from swarm_sim.config import SHIFTS

    assert tuple(graph.SHIFTS) == SHIFTS  # the CLI offers config's names; task/graph.py builds them
