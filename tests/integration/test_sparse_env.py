"""The env and flights on the sparse path against the dense path: the same observations, metrics and summaries with
the paper's policy, permutation equivariance, and a flight whose cell list overflows being flown again."""

from __future__ import annotations

import copy
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_sim.apps import fly as fly_module
from swarm_sim.apps.fly import fly_scenarios
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.learn import acting, flights
from swarm_sim.learn.controllers import PAPER_POLICY, load_controller
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.formations import build_scenario
from swarm_sim.task.neighbours import CapacityOverflow
from swarm_sim.task.scenarios import fixed_scenario_fn

ROBOTS, STEPS = 150, 40
SPARSE = ScaleConfig(
    sparse_from=1, linear_from=10**9, cell=1.5, cell_capacity=32, stragglers=ROBOTS, loners=ROBOTS, relisted=ROBOTS
)  # MJX physics on both


@pytest.fixture(scope="module")
def shipped():
    policy_of, params, swarm, _ = load_controller("learned", PAPER_POLICY, None, ROBOTS)  # collides here: both paths count it
    scn = build_scenario(ROBOTS, "grid", "random", seed=2, spacing=0.5, distance=3.0)
    fn = fixed_scenario_fn(scn.starts, scn.goals, swarm.drone.dim, swarm.drone.altitude)
    dense = SwarmEnv(ROBOTS, fn, swarm)
    return policy_of(params), swarm, scn, dense, SwarmEnv(ROBOTS, fn, swarm, dense.physics, scale=SPARSE)


def rollout(env, policy, steps=STEPS):
    record = lambda s, a, n: (n.pos, n.vel, n.obs, a, n.metrics)  # noqa: E731
    run = jax.jit(lambda s: acting.unroll(env, policy, s, jax.random.PRNGKey(1), steps, record))
    return run(jax.jit(env.reset)(jax.random.PRNGKey(0)))


def test_sparse_measurements_equal_the_dense_ones_along_a_flight(shipped):
    """Every step of a dense flight re-measured on the sparse path: the same observations, metrics and actions.

    Step by step, not as two free flights: near-ties between neighbours resolve differently under float rounding
    and closed-loop flights then part ways, however exact each step is."""
    policy, _, scn, dense, sparse = shipped
    assert sparse.sparse and not dense.sparse
    _, (pos, vel, obs, act, m) = rollout(dense, policy)
    goals = jax.jit(dense.reset)(jax.random.PRNGKey(0)).goals
    view, first = sparse.topology.view, jax.jit(sparse.reset)(jax.random.PRNGKey(0))

    def again(p, v):
        _, g, mm, load = view.measure(p, goals)
        o = sparse.observe(p, v, goals, None, g)
        return o, policy(first.replace(obs=o, adjacency=g), jax.random.PRNGKey(0)), mm, load

    obs_s, act_s, m_s, load = jax.jit(jax.vmap(again))(pos, vel)
    assert all(int(jnp.max(load[k])) <= c for k, c in view.capacity().items() if k in load), load
    np.testing.assert_allclose(np.asarray(obs_s), np.asarray(obs), atol=1e-4)
    np.testing.assert_allclose(np.asarray(act_s[:-1]), np.asarray(act[1:]), atol=1e-4)  # act[t]: taken on obs[t - 1]
    for key in ("collisions", "at_goal"):
        np.testing.assert_array_equal(np.asarray(m_s[key]), np.asarray(m[key]))
    assert int(jnp.max(m["collisions"])) > 0  # spacing 0.5 m: the comparison includes collisions
    np.testing.assert_array_equal(np.asarray(m_s["min_separation"]), np.asarray(m["min_separation"]))


def test_sparse_flight_summary_equals_the_dense_one(shipped):
    policy, _, _, dense, sparse = shipped
    (end_d, _), (end_s, _) = rollout(dense, policy, 15), rollout(sparse, policy, 15)
    assert all(int(end_s.load[k]) <= c for k, c in sparse.topology.capacity().items()), end_s.load
    np.testing.assert_allclose(np.asarray(end_s.pos), np.asarray(end_d.pos), atol=1e-4)
    sum_d = acting.episode_summary(dense, end_d)
    sum_s = acting.episode_summary(sparse, end_s)
    for key in ("collisions", "safe_robots", "robots_at_goal", "min_separation_m"):
        assert float(sum_s[key]) == pytest.approx(float(sum_d[key]), abs=1e-5), key
    assert int(sum_d["collisions"]) > 0


def test_the_verlet_list_is_rebuilt_in_a_branch_of_batched_flights(shipped):
    """The worlds of a batch rebuild the list together (a robot of any world moved past the skin), so the rebuild is
    a real branch (`cond`), not a select that would rebuild it at every step; and such a flight equals its dense
    twin."""
    policy, swarm, scn, dense, sparse = shipped
    starts, goals = (jnp.asarray(np.stack([p, p]), jnp.float32) for p in (scn.starts, scn.goals))
    args = (starts, goals, jnp.asarray([9, 15]), jnp.stack([jax.random.PRNGKey(0)] * 2))
    params = None
    run = flights.flights_fn(sparse, lambda _: policy)
    assert "cond[" in str(jax.make_jaxpr(run, static_argnums=5)(params, *args, 15))
    (got, _), (want, _) = run(params, *args, 15), flights.flights_fn(dense, lambda _: policy)(params, *args, 15)
    for key in ("collisions", "robots_at_goal"):
        np.testing.assert_array_equal(np.asarray(got[key]), np.asarray(want[key]))
    np.testing.assert_allclose(np.asarray(got["min_separation_m"]), np.asarray(want["min_separation_m"]), atol=1e-5)


def test_sparse_policy_is_permutation_equivariant(shipped):
    policy, swarm, scn, _, sparse = shipped
    perm = np.random.default_rng(0).permutation(ROBOTS)
    lift = lambda p: jnp.asarray(p, jnp.float32)  # noqa: E731
    reset = jax.jit(sparse.reset_to)
    state = reset(lift(scn.starts), lift(scn.goals))
    permuted = reset(lift(scn.starts[perm]), lift(scn.goals[perm]))
    key, act = jax.random.PRNGKey(0), jax.jit(policy)
    np.testing.assert_allclose(np.asarray(act(permuted, key)), np.asarray(act(state, key))[perm], atol=1e-5)
    np.testing.assert_allclose(np.asarray(permuted.obs), np.asarray(state.obs)[perm], atol=1e-5)


TIGHT = ScaleConfig(sparse_from=1, linear_from=10**9, cell=0.5, cell_capacity=1, stragglers=40, loners=40, partners=1)
"""A cell list far too small for a 40-robot swap: goto flies every robot through the centre, so cells hold far more
than the start layout did."""


@pytest.fixture(scope="module")
def tight_swap():
    """(controller, scenario, summaries, notes) of goto's 40-robot swap on TIGHT in segments of 40 steps, without
    compiling grown programs ahead (as on the CPU): the overflow comes mid-flight, and only that segment is flown
    again, from its own start. Both tests below read this one flight."""
    from swarm_sim.config import SwarmConfig
    from swarm_sim.core.phases import Phases

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(fly_module, "SEGMENT_STEPS", 40)
        patch.setattr(fly_module, "compiles_ahead", lambda: False)
        policy_of, params, swarm, _ = load_controller("goto", None, SwarmConfig(), 40)
        scn, notes = build_scenario(40, "swap", seed=0), []
        flown, _ = fly_scenarios(policy_of, params, [scn], swarm, 300, scale=TIGHT, phases=Phases(log=notes.append))
    return (policy_of, params, swarm), scn, flown, notes


@pytest.mark.slow
def test_an_overflowing_flight_is_detected_and_flown_again(tight_swap, monkeypatch):
    # flown again with the neighbour search's tiers at 2 and 1 rows a pass (not the planner's 40): they search in
    # several passes, and every number is the same
    (policy_of, params, swarm), scn, flown, _ = tight_swap
    fn = fixed_scenario_fn(scn.starts, scn.goals, swarm.drone.dim, swarm.drone.altitude)
    run = flights.flights_fn(SwarmEnv(40, fn, swarm, scale=TIGHT), policy_of)
    with pytest.raises(CapacityOverflow) as over:
        flights.fly_batch(run, params, [scn.starts], [scn.goals], [300], [0], swarm, cap=1, step_bucket=1)
    assert over.value.load["cell"] > 1 and over.value.load["partners"] > 1
    dense, _ = fly_scenarios(policy_of, params, [scn], swarm, 300)
    again = copy.deepcopy(flown)
    plan = fly_module.neighbour_plan.plan
    passes = lambda *args, **kw: dataclasses.replace(plan(*args, **kw), stragglers=2, loners=1, relisted=2)  # noqa: E731
    monkeypatch.setattr(fly_module.neighbour_plan, "plan", passes)
    monkeypatch.setattr(fly_module, "SEGMENT_STEPS", 40)
    monkeypatch.setattr(fly_module, "compiles_ahead", lambda: False)
    in_passes, _ = fly_scenarios(policy_of, params, [scn], swarm, 300, scale=TIGHT)
    assert in_passes == again  # every number, and the cell list's loads and capacities
    cells = again[0].pop("cell_list")
    assert cells["cell_load"] <= cells["cell_capacity"] and cells["partners_load"] <= cells["partners_capacity"]
    assert cells["stragglers_load"] > 2 and cells["relisted_load"] > 2 and cells["loners_load"] > 1  # more than a pass
    assert again[0]["collisions"] == dense[0]["collisions"] > 0
    assert again[0]["robots_at_goal"] == dense[0]["robots_at_goal"]
    assert again[0]["min_separation_m"] == pytest.approx(dense[0]["min_separation_m"], abs=1e-3)
    assert dataclasses.replace(TIGHT).cell_capacity == 1  # the caller's config is left as it was


@pytest.mark.slow
def test_programs_compiled_ahead_fly_the_same_numbers(tight_swap, monkeypatch):
    # the overflowing swap above, flown again compiling grown programs ahead in the background (always worth it
    # here: the time the flight has left is taken as endless); an overflow finds its program compiled ahead
    import math

    from swarm_sim.core.phases import Phases

    monkeypatch.setattr(fly_module, "SEGMENT_STEPS", 40)
    look_ahead = fly_module.CellLists.look_ahead
    monkeypatch.setattr(
        fly_module.CellLists, "look_ahead", lambda self, load, args, c, left: look_ahead(self, load, args, c, math.inf)
    )
    monkeypatch.setattr(fly_module, "compiles_ahead", lambda: True)
    (policy_of, params, swarm), scn, behind, notes_behind = tight_swap
    notes = []
    ahead, _ = fly_scenarios(policy_of, params, [scn], swarm, 300, scale=TIGHT, phases=Phases(log=notes.append))
    behind = copy.deepcopy(behind)
    loads = [{k: v for k, v in f[0].pop("cell_list").items() if k.endswith("_load")} for f in (ahead, behind)]
    assert ahead == behind and loads[0] == loads[1]  # every number and load; the capacities may differ
    assert any("compiled ahead for it" in line for line in notes)
    assert not any("ahead" in line for line in notes_behind)
