"""ORCA through pyrvo: a head-on pair passes without a collision where go-to-goal collides, and it flies in the same
flight program as every controller (the host solver inside the rollout)."""

from __future__ import annotations

import numpy as np
import pytest

from swarm_sim.apps.fly import FlightRequest, fly_many
from swarm_sim.config import SwarmConfig
from swarm_sim.control.orca import ORCA, orca_velocities
from swarm_sim.task.formations import Scenario

CFG = SwarmConfig()


def head_on() -> Scenario:
    starts = np.array([[-4.0, 0.0], [4.0, 0.0]])
    return Scenario(starts, starts[::-1].copy(), "head-on", "line", 0)


def test_orca_avoids_a_head_on_pair_that_goto_hits():
    (goto,), _ = fly_many([head_on()], FlightRequest("goto", duration=15.0))
    (orca,), _ = fly_many([head_on()], FlightRequest("orca", duration=15.0))
    assert goto["collisions"] == 1
    assert orca["collisions"] == 0 and orca["min_separation_m"] > CFG.task.delta
    assert orca["robots_at_goal"] == 2 and orca["success"]


def test_orca_velocity_keeps_the_preferred_one_when_nobody_is_near():
    pos = np.array([[0.0, 0.0], [20.0, 0.0]])
    pref = np.array([[0.6, 0.2], [-0.3, 0.5]])
    v = orca_velocities(pos, np.zeros((2, 2)), pref, ORCA, 0.3, 1.0, 0.1)
    np.testing.assert_allclose(v, pref, atol=1e-6)


def test_orca_bends_a_head_on_velocity_and_respects_the_speed_limit():
    pos = np.array([[-1.0, 0.0], [1.0, 0.0]])
    pref = np.array([[1.0, 0.0], [-1.0, 0.0]])
    v = orca_velocities(pos, pref, pref, ORCA, 0.3, 1.0, 0.1)
    assert np.all(np.linalg.norm(v, axis=1) <= 1.0 + 1e-6)
    assert not np.allclose(v, pref, atol=1e-3)  # heading straight at each other is not collision-free


@pytest.mark.parametrize("robots", [11])
def test_orca_clears_the_antipodal_swap(robots):
    from swarm_sim.task.formations import build_scenario

    (res,), _ = fly_many([build_scenario(robots, "swap")], FlightRequest("orca"))
    assert res["collisions"] == 0 and res["robots_at_goal"] == robots
