"""Formation and start-layout generators: N points, spacing, shapes, files, assignment, seeding."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from swarm_sim.core.errors import UserError
from swarm_sim.task import formations as F
from swarm_sim.task.dart_throw import dart_throw

SIZES = [1, 2, 3, 5, 11, 51, 101, 1001]
DRAWS_FROM_RNG = {"random": True, "line": False, "circle": False}  # which start layouts use the generator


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


def test_every_start_layout_is_classified():
    assert set(DRAWS_FROM_RNG) == set(F.STARTS)


@pytest.mark.parametrize("name", F.STARTS)
def test_start_layouts_are_spaced(name):
    assert F.min_spacing(F.start_layout(name, 101, 2.0, np.random.default_rng(3))) >= 2.0 - 1e-9


@pytest.mark.parametrize("name", [n for n, draws in DRAWS_FROM_RNG.items() if draws])
def test_drawing_start_layouts_are_seeded(name):
    a = F.start_layout(name, 101, 2.0, np.random.default_rng(3))
    b = F.start_layout(name, 101, 2.0, np.random.default_rng(3))
    c = F.start_layout(name, 101, 2.0, np.random.default_rng(4))
    assert np.array_equal(a, b)  # same seed, same layout
    assert not np.allclose(a, c)  # another seed, another layout: the seed is really used
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    F.start_layout(name, 101, 2.0, rng)
    assert rng.bit_generator.state != before


@pytest.mark.parametrize("name", [n for n, draws in DRAWS_FROM_RNG.items() if not draws])
def test_fixed_start_layouts_do_not_depend_on_the_rng(name):
    rng = np.random.default_rng(3)
    before = rng.bit_generator.state
    a = F.start_layout(name, 101, 2.0, rng)
    assert rng.bit_generator.state == before  # nothing drawn
    assert np.array_equal(a, F.start_layout(name, 101, 2.0, np.random.default_rng(12345)))
    np.testing.assert_array_equal(a, {"line": F.line, "circle": F.circle}[name](101, 2.0))


def test_random_starts_differ_by_seed():
    a = F.random_rectangle(20, 2.0, np.random.default_rng(0))
    b = F.random_rectangle(20, 2.0, np.random.default_rng(1))
    assert not np.allclose(a, b)


def test_build_scenario_is_seeded_and_places_the_formation():
    a = F.build_scenario(11, "arrowhead", "random", seed=5, distance=10.0)
    b = F.build_scenario(11, "arrowhead", "random", seed=5, distance=10.0)
    c = F.build_scenario(11, "arrowhead", "random", seed=6, distance=10.0)
    np.testing.assert_array_equal(a.starts, b.starts)
    np.testing.assert_array_equal(a.goals, b.goals)
    assert not np.allclose(a.starts, c.starts)
    np.testing.assert_allclose(a.goals.mean(axis=0), [10.0, 0.0], atol=1e-9)  # the formation centred 10 m along +x
    swap = F.build_scenario(6, "swap", "random", seed=1)
    assert swap.start == "circle"
    np.testing.assert_allclose(swap.goals, -swap.starts)
    with pytest.raises(UserError, match="--robots must be a positive integer"):
        F.build_scenario(0, "line", "line")


def test_episode_steps():
    from swarm_sim.config import SwarmConfig

    cfg = SwarmConfig()
    scn = F.Scenario(np.zeros((2, 2)), np.array([[4.0, 0.0], [0.0, 3.0]]), "f", "s", 0)
    # 1.5 x 4 m / 1 m/s + 15 s = 21 s at 10 Hz
    assert F.episode_steps(scn, cfg) == 210
    assert F.episode_steps(scn, cfg, duration=0.25) == 3
    assert F.episode_steps(scn, cfg, duration=1e-6) == 1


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
    assert np.allclose(F.load_points(js, 3), [[1, 2], [3, 4], [5, 6]])
    with pytest.raises(UserError, match="3 points"):  # one point per robot, exactly: extra points are not cut off
        F.load_points(js, 2)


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
    with pytest.raises(UserError, match="unknown assignment"):
        F.assign_goals(np.zeros((2, 2)), np.ones((2, 2)), "greedy")


def sequential_dart_throw(n: int, side: float, gap: float, rng: np.random.Generator) -> np.ndarray:
    """The rule task/dart_throw.py vectorises, as a plain loop: candidates in order, each kept if no kept point is
    closer than `gap` (dx*dx + dy*dy < gap**2 in float64), the square growing by 20% after 50 batches."""
    kept: list[tuple[float, float]] = []
    tries = 0
    while len(kept) < n:
        for x, y in rng.uniform(-side / 2, side / 2, size=(4 * n, 2)).tolist():
            if len(kept) == n:
                break
            if all((kx - x) * (kx - x) + (ky - y) * (ky - y) >= gap**2 for kx, ky in kept):
                kept.append((x, y))
        tries += 1
        if tries > 50:
            side *= 1.2
            tries = 0
    return np.array(kept, dtype=float).reshape(-1, 2)


@pytest.mark.parametrize(
    "n, side, gap",
    [(1, 1.0, 1.0), (3, 5.0, 1.0), (300, math.sqrt(4 * 300), 1.0), (300, 2 * math.sqrt(300) * 1.6 + 2, 2.0), (60, 6.0, 1.0)],
)  # the `random` scenario's density, random_rectangle's, and a square too small for its points (it must grow)
def test_vectorised_dart_throw_keeps_the_points_of_the_sequential_rule(n, side, gap):
    for seed in range(3):
        fast, slow = (
            dart_throw(n, side, gap, np.random.default_rng(seed)),
            sequential_dart_throw(n, side, gap, np.random.default_rng(seed)),
        )
        np.testing.assert_array_equal(fast, slow)


def test_blocked_assignment_is_a_permutation_exact_for_one_block_and_near_optimal_for_many():
    rng = np.random.default_rng(7)
    starts, goals = rng.uniform(-20, 20, size=(120, 2)), F.grid(120, 2.0) + [10.0, 0.0]
    total = lambda cols: float(np.linalg.norm(starts - goals[cols], axis=1).sum())  # noqa: E731
    exact = F.blocked_assignment(starts, goals, block=120)  # one block: the exact linear assignment
    np.testing.assert_array_equal(goals[exact], F.linear_sum_assignment_goals(starts, goals))
    blocked = F.blocked_assignment(starts, goals, block=16)  # 8 blocks, solved side by side
    assert sorted(blocked) == list(range(120))
    assert total(exact) <= total(blocked) < 1.05 * total(exact)


@pytest.mark.parametrize("spread", [10.0, 1e4])  # few cells per point (counted by bincount), and many (by a sort)
def test_fullest_cell_counts_the_most_points_in_one_cell(spread):
    from collections import Counter

    from swarm_sim.task.neighbour_plan import fullest_cell

    points = np.random.default_rng(0).normal(0.0, spread, size=(500, 2))
    cell = 7.5
    counted = Counter(map(tuple, np.floor(points / cell).astype(int).tolist()))
    assert fullest_cell(points, cell) == max(counted.values())
