"""Flights through the flight program (flights.flights_fn + fly_batch): the reactive controller against go-to-goal,
several controllers in one program, per-flight lengths, and `fly` reusing a program of the process."""

from __future__ import annotations

from collections import OrderedDict

import numpy as np
import pytest

from swarm_sim.apps import fly
from swarm_sim.config import SwarmConfig
from swarm_sim.control.reactive import GOTO_AS_REACTIVE, REACTIVE, reactive_policy_of
from swarm_sim.core.phases import Phases
from swarm_sim.learn import flights
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.formations import Scenario, build_scenario, episode_steps
from swarm_sim.task.scenarios import fixed_scenario_fn

CFG = SwarmConfig()


def _fly_classical(starts: np.ndarray, goals: np.ndarray, steps: int | None = None) -> dict[str, dict]:
    """goto and reactive flown on one scenario through the flight program (one compile for both)."""
    n = len(starts)
    env = SwarmEnv(n, fixed_scenario_fn(starts, goals), CFG)
    run = flights.flights_fn(env, reactive_policy_of(CFG.drone, CFG.task.delta), batched_params=True)
    steps = steps or episode_steps(Scenario(starts, goals, "test", "test", 0), CFG)
    out, _ = flights.fly_batch(run, [GOTO_AS_REACTIVE, REACTIVE], [starts] * 2, [goals] * 2, [steps] * 2, [0, 0], CFG)
    return {"goto": out[0], "reactive": out[1]}


def test_reactive_avoids_a_head_on_collision_that_goto_has():
    starts = np.array([[-4.0, 0.0], [4.0, 0.0]])
    res = _fly_classical(starts, starts[::-1].copy())
    assert res["goto"]["collisions"] == 1  # straight lines through each other
    assert res["reactive"]["collisions"] == 0
    assert res["reactive"]["min_separation_m"] > CFG.task.delta
    assert res["reactive"]["robots_at_goal"] == 2 and res["reactive"]["success"]
    # go-to-goal flies straight (through the other robot); the reactive rule's detour is longer than 8 m each
    assert res["goto"]["path_ratio"] == pytest.approx(1.0, abs=0.02)
    assert 1.02 < res["reactive"]["path_ratio"] < 2.0


def test_flights_of_different_lengths_share_a_program_and_stop_at_their_limit():
    starts = np.array([[0.0, 0.0], [0.0, 4.0]])
    goals = starts + np.array([6.0, 0.0])
    env = SwarmEnv(2, fixed_scenario_fn(starts, goals), CFG)
    run = flights.flights_fn(env, reactive_policy_of(CFG.drone, CFG.task.delta))
    limits = [10, 150]
    out, _ = flights.fly_batch(run, REACTIVE, [starts] * 2, [goals] * 2, limits, [0, 0], CFG, step_bucket=256)
    short, long = out
    # 10 steps (1 s) cover at most 1 m of the 6 m; 150 steps get there
    assert short["robots_at_goal"] == 0 and short["mean_dist_m"] > 5.0
    assert long["robots_at_goal"] == 2 and long["time_to_formation_s"] is not None
    alone, _ = flights.fly_batch(run, REACTIVE, [starts], [goals], [10], [0], CFG, step_bucket=1)
    assert alone[0] == pytest.approx(short)  # the padding steps changed nothing


def test_a_flight_like_an_earlier_one_reuses_its_program(monkeypatch):
    """`fly` keeps its programs by what they depend on (flights.shared): a flight of another length (in the same
    step bucket) compiles nothing and reports what a program traced afresh reports; another controller compiles."""
    monkeypatch.setattr(flights, "_shared", OrderedDict())  # this test's own store
    scn = build_scenario(3, "line", seed=0)
    requests = {
        "first": fly.FlightRequest("goto", duration=3.0),
        "shorter": fly.FlightRequest("goto", duration=1.0),
        "reactive": fly.FlightRequest("reactive", duration=1.0),
    }
    flown = {}
    for name, request in requests.items():
        phases = Phases()
        flown[name] = fly.fly(scn, request, phases)[0], phases.seconds
    assert "compile" in flown["first"][1] and "compile" not in flown["shorter"][1]
    assert "compile" in flown["reactive"][1]
    assert flown["shorter"][0]["steps"] == 10 and flown["first"][0]["steps"] == 30
    phases = Phases()
    pair, _ = fly.fly_many([scn, build_scenario(3, "line", seed=1)], requests["shorter"], phases)
    assert "compile" in phases.seconds and [s["seed"] for s in pair] == [0, 1]  # two worlds: a program of its own
    monkeypatch.setattr(flights, "_shared", OrderedDict())
    alone, _ = fly.fly(scn, requests["shorter"])
    drop = lambda summary: {k: v for k, v in summary.items() if k != "wall_s"}  # noqa: E731
    assert drop(alone) == drop(flown["shorter"][0])
