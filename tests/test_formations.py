"""Formation and start-layout generators: N points, spacing, shapes, files, assignment."""

from __future__ import annotations

import json

import numpy as np
import pytest

from swarm_sim import formations as F
from swarm_sim.errors import UserError

SIZES = [1, 2, 3, 5, 11, 51, 101, 1001]


@pytest.mark.parametrize("name", ["line", "arrowhead", "circle", "grid", "swap"])
@pytest.mark.parametrize("n", SIZES)
def test_formations_have_n_points_at_least_spacing_apart(name, n):
    pts = F.formation(name, n, 2.0)
    assert pts.shape == (n, 2) and np.all(np.isfinite(pts))
    assert F.min_spacing(pts) >= 2.0 - 1e-9


@pytest.mark.parametrize("n", SIZES)
def test_figure8_spacing_at_the_crossing(n):
    pts = F.figure8(n, 2.0)
    assert pts.shape == (n, 2)
    assert F.min_spacing(pts) >= 0.65 * 2.0


def test_shapes():
    line = F.line(7, 2.0)
    assert np.allclose(line[:, 1], 0) and np.allclose(np.diff(line[:, 0]), 2.0)
    circ = F.circle(12, 2.0)
    r = np.linalg.norm(circ, axis=1)
    assert np.allclose(r, r[0])
    arrow = F.arrowhead(11, 2.0)
    tip = arrow[0]
    assert np.all(arrow[1:, 0] < tip[0])  # the tip leads along +x
    assert np.isclose(np.sum(arrow[1:, 1] > 0), 5) and np.isclose(np.sum(arrow[1:, 1] < 0), 5)  # two arms
    angles = np.degrees(np.arctan2(np.abs(arrow[1:, 1] - tip[1]), tip[0] - arrow[1:, 0]))
    assert np.allclose(angles, 35.0)
    fig8 = F.figure8(40, 2.0)
    assert np.sum(fig8[:, 0] > 0) == np.sum(fig8[:, 0] < 0) == 20  # two lobes
    grid = F.grid(9, 2.0)
    assert len(np.unique(grid[:, 0].round(6))) == 3 and len(np.unique(grid[:, 1].round(6))) == 3
    swap = F.formation("swap", 8, 2.0)
    assert np.allclose(swap, -F.circle(8, 2.0))


@pytest.mark.parametrize("name", F.STARTS)
def test_start_layouts_are_seeded_and_spaced(name):
    a = F.start_layout(name, 101, 2.0, np.random.default_rng(3))
    b = F.start_layout(name, 101, 2.0, np.random.default_rng(3))
    assert np.array_equal(a, b)
    assert F.min_spacing(a) >= 2.0 - 1e-9


def test_random_starts_differ_by_seed():
    a = F.random_rectangle(20, 2.0, np.random.default_rng(0))
    b = F.random_rectangle(20, 2.0, np.random.default_rng(1))
    assert not np.allclose(a, b)


def test_optimal_assignment_has_no_crossing_paths():
    rng = np.random.default_rng(0)
    starts = F.random_rectangle(30, 2.0, rng)
    goals = F.arrowhead(30, 2.0) + np.array([15.0, 0.0])
    assigned = F.assign_goals(starts, goals)
    assert sorted(map(tuple, assigned.round(9))) == sorted(map(tuple, goals.round(9)))
    for i in range(30):
        for j in range(i + 1, 30):
            assert not _segments_cross(starts[i], assigned[i], starts[j], assigned[j])
    cost = lambda g: np.linalg.norm(starts - g, axis=1).sum()  # noqa: E731
    assert cost(assigned) <= cost(goals) + 1e-9


def _segments_cross(a, b, c, d) -> bool:
    def orient(p, q, r):
        return np.sign((q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0]))

    return orient(a, b, c) * orient(a, b, d) < 0 and orient(c, d, a) * orient(c, d, b) < 0


def test_load_points_csv_and_json(tmp_path):
    csv = tmp_path / "f.csv"
    csv.write_text("x,y\n0,0\n3,0\n0,3\n")
    assert np.allclose(F.load_points(csv, 3), [[0, 0], [3, 0], [0, 3]])
    js = tmp_path / "f.json"
    js.write_text(json.dumps({"points": [[1, 2], [3, 4], [5, 6]]}))
    assert np.allclose(F.load_points(js, 2), [[1, 2], [3, 4]])


@pytest.mark.parametrize(
    "content, words",
    [("1,2\nfoo,bar\n", "malformed"), ("[1, 2", "malformed"), ("0,0\n1,1\n", "has 2 points")],
)
def test_load_points_errors(tmp_path, content, words):
    path = tmp_path / ("f.json" if content.startswith("[") else "f.csv")
    path.write_text(content)
    with pytest.raises(UserError, match=words):
        F.load_points(path, 3)


def test_unknown_names_are_user_errors():
    with pytest.raises(UserError, match="unknown formation"):
        F.formation("hexagon", 3, 2.0)
    with pytest.raises(UserError, match="unknown start"):
        F.start_layout("spiral", 3, 2.0, np.random.default_rng(0))
