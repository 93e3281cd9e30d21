"""The one flight summary (learn/flights.py): the layout `fly`, eval's transfer flights and the density suite share,
and the rounding `fly` prints with."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_sim.learn import flights

pytestmark = pytest.mark.fast

BATCHED = {
    "robots_at_goal": np.array([3]),
    "success": np.array([True]),
    "collisions": np.array([0]),
    "obstacle_collisions": np.array([0]),
    "safe_robots": np.array([3]),
    "min_separation_m": np.array([1.234567]),
    "time_to_formation_s": np.array([np.inf]),
    "mean_dist_m": np.array([0.0123456]),
    "mean_reward": np.array([-1.5]),
    "path_ratio": np.array([1.0987654]),
}


def test_summary_layout_is_size_numbers_seed_context_length():
    numbers = flights.flight_numbers(BATCHED, 0)
    s = flights.flight_summary(numbers, robots=3, seed=7, steps=41, control_dt=0.1, controller="goto", formation="line")
    assert list(s) == ["robots", *numbers, "seed", "controller", "formation", "steps", "sim_time_s"]
    assert (s["robots"], s["seed"], s["steps"], s["sim_time_s"]) == (3, 7, 41, 4.1)
    assert s["time_to_formation_s"] is None and s["mean_dist_m"] == pytest.approx(0.0123456)


def test_printed_numbers_round_every_distance_time_and_ratio():
    printed = flights.flight_numbers(BATCHED, 0, ndigits=4)
    assert (printed["min_separation_m"], printed["mean_dist_m"], printed["path_ratio"]) == (1.2346, 0.0123, 1.0988)
    assert printed["mean_reward"] == -1.5 and printed["time_to_formation_s"] is None
