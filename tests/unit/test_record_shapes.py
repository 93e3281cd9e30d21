"""The shapes a recording draws (apps/record_shapes.py)."""

from __future__ import annotations

import numpy as np

from swarm_sim.apps.record_shapes import graph_segments


def test_graph_segments_list_each_undirected_edge_once_per_step():
    pos = np.arange(2 * 3 * 3, dtype=np.float32).reshape(2, 3, 3)  # (T, N, 3)
    edges = np.array([[[1], [0], [0]], [[2], [2], [1]]])  # (T, N, M): step 0 lists 0-1 twice and 2-0; step 1 1-2 twice
    valid = np.array([[[True], [True], [True]], [[False], [True], [True]]])
    segments, per_step = graph_segments(pos, edges, valid)
    assert per_step.tolist() == [2, 1]
    np.testing.assert_array_equal(segments[0], pos[0, [0, 1]])
    np.testing.assert_array_equal(segments[1], pos[0, [0, 2]])
    np.testing.assert_array_equal(segments[2], pos[1, [1, 2]])


def test_a_flight_without_edges_has_no_segments():
    """A lone drone has no neighbour: no segment at any step (this used to raise an IndexError)."""
    pos = np.zeros((4, 1, 3), np.float32)
    segments, per_step = graph_segments(pos, np.zeros((4, 1, 1), np.int32), np.zeros((4, 1, 1), bool))
    assert segments.shape == (0, 2, 3) and per_step.tolist() == [0, 0, 0, 0]
