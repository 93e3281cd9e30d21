"""The density suite's pure parts: its scenarios (seeded, the swap rotated) and the verdict against the baselines."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_sim.experiments.density import DensitySuite, scenario_of
from swarm_sim.experiments.density_report import groups, verdict


def test_swap_is_antipodal_2m_apart_and_the_seed_rotates_it():
    a, b = scenario_of("swap", 12, 0), scenario_of("swap", 12, 1)
    for s in (a, b):
        np.testing.assert_allclose(s.goals, -s.starts, atol=1e-9)  # every path crosses the centre
        gaps = np.linalg.norm(np.roll(s.starts, 1, axis=0) - s.starts, axis=1)
        np.testing.assert_allclose(gaps, 2.0, rtol=0.03)
    np.testing.assert_allclose(np.linalg.norm(a.starts, axis=1), np.linalg.norm(b.starts, axis=1))
    assert not np.allclose(a.starts, b.starts)
    np.testing.assert_array_equal(scenario_of("swap", 12, 1).starts, b.starts)  # same seed, same scene


@pytest.mark.parametrize("name", ["random", "circle", "grid"])
def test_other_scenarios_are_seeded(name):
    np.testing.assert_array_equal(scenario_of(name, 9, 3).starts, scenario_of(name, 9, 3).starts)
    assert not np.array_equal(scenario_of(name, 9, 3).starts, scenario_of(name, 9, 4).starts)


def _row(flyer, success, makespan, robots=4):
    return {"flyer": flyer, "scenario": "swap", "robots": robots, "success": success, "robots_at_goal": robots,
            "safe_robots": robots if success else 2, "collisions": 0 if success else 1, "min_separation_m": 0.5,
            "time_to_formation_s": makespan, "path_ratio": 1.1, "mean_dist_m": 0.01}  # fmt: skip


def test_verdict_counts_equal_success_with_a_shorter_makespan_as_beating():
    suite = DensitySuite(robots=(4,), seeds=2, scenarios=("swap",), policies=("p",), controllers=("reactive", "orca"))
    rows = [_row("p", True, 5.0), _row("p", True, 5.0), _row("reactive", True, 6.0), _row("reactive", False, None)]
    rows += [_row("orca", True, 4.0), _row("orca", False, 4.0)]
    (v,) = verdict(suite, ["p"], groups(rows))
    assert (v["success"], v["reactive"], v["orca"]) == (1.0, 0.5, 0.5)
    assert v["matches_all"] and v["beats_all"]
    slower = [_row("p", True, 5.0), _row("reactive", True, 4.0)]
    (v,) = verdict(DensitySuite(robots=(4,), scenarios=("swap",), controllers=("reactive",)), ["p"], groups(slower))
    assert v["matches_all"] and not v["beats_all"]


def test_training_layouts_pack_tighter_with_less_area_per_robot_and_keep_1m_apart():
    import jax

    from swarm_sim.task.scenarios import density_scenario_fn

    def grid_spread(area):  # swap_fraction 0: every world a grid layout
        starts, goals = density_scenario_fn(16, swap_fraction=0.0, area_per_robot=area)(jax.random.PRNGKey(3))
        for pts in (np.asarray(starts), np.asarray(goals)):
            d = np.linalg.norm(pts[:, None] - pts[None], axis=-1) + np.eye(16) * 1e9
            assert d.min() >= 1.0 - 1e-5
        return np.ptp(np.asarray(starts), axis=0).max()

    wide, tight = grid_spread(4.0), grid_spread(1.5)
    assert tight < 0.75 * wide  # side of the layout grows as sqrt(area): sqrt(1.5 / 4) = 0.61
