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

ROBOTS, STEPS = 64, 15  # both tests' rollouts one program (a compilation cache hit the second time)
SPARSE = ScaleConfig(
    sparse_from=1, linear_from=10**9, cell=1.5, cell_capacity=32, stragglers=ROBOTS, loners=ROBOTS, relisted=ROBOTS
)  # MJX physics on both


@pytest.fixture(scope="module")
def shipped():
    policy_of, params, swarm, _ = load_controller("learned", PAPER_POLICY, None, ROBOTS)  # collides here: both paths count it
    scn = build_scenario(ROBOTS, "grid", "random", seed=0, spacing=0.45, distance=3.0)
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
    assert int(jnp.max(m["collisions"])) > 0  # spacing 0.45 m: the comparison includes collisions
    np.testing.assert_array_equal(np.asarray(m_s["min_separation"]), np.asarray(m["min_separation"]))


def test_sparse_flight_summary_equals_the_dense_one(shipped):
    policy, _, _, dense, sparse = shipped
    (end_d, _), (end_s, _) = rollout(dense, policy), rollout(sparse, policy)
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
    traced = flights.flights_fn(sparse, lambda _: policy).trace(params, *args, STEPS)  # traced once: jaxpr and program
    assert "cond[" in str(traced.jaxpr)
    twin = flights.flights_fn(dense, lambda _: policy)
    (got, _), (want, _) = traced.lower().compile()(params, *args), twin(params, *args, STEPS)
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


TIGHT = ScaleConfig(sparse_from=1, linear_from=1, cell=0.5, cell_capacity=1, stragglers=40, loners=40, partners=1)
"""A cell list far too small for a 40-robot swap: goto flies every robot through the centre, so cells hold far more
than the start layout did. The linear physics, as the sparse path has from 1,024 robots (it compiles in half MJX's
time; the dense twins below fly it too)."""
SWAP_STEPS = 160
"""The swap up to just past its crossing, in segments of SEGMENT_STEPS: the first overflow comes in segment 80-120
and the last in 120-160 (its program the one compiled ahead when ahead)."""
SEGMENT_STEPS = 40
DENSE_LINEAR = ScaleConfig(linear_from=1)  # the dense path with TIGHT's physics


def fly_tight_swap(policy_of, params, scn, swarm, patch, ahead: bool = False, notes: list | None = None):
    """fly_scenarios of the swap on TIGHT in segments of SEGMENT_STEPS, compiling grown programs ahead (in the
    background) or not."""
    from swarm_sim.core.phases import Phases

    patch.setattr(fly_module, "SEGMENT_STEPS", SEGMENT_STEPS)
    patch.setattr(fly_module, "compiles_ahead", lambda: ahead)
    phases = Phases(log=(notes if notes is not None else []).append)
    flown, _ = fly_scenarios(policy_of, params, [scn], swarm, SWAP_STEPS, scale=TIGHT, phases=phases)
    return flown


@pytest.fixture(scope="module")
def tight_swap():
    """(controller, scenario, summaries, notes) of goto's 40-robot swap on TIGHT, without compiling grown programs
    ahead (as on the CPU): the overflows come mid-flight, and only those segments are flown again, from their own
    start. Both tests below read this one flight."""
    from swarm_sim.config import SwarmConfig

    with pytest.MonkeyPatch.context() as patch:
        policy_of, params, swarm, _ = load_controller("goto", None, SwarmConfig(), 40)
        scn, notes = build_scenario(40, "swap", seed=0), []
        flown = fly_tight_swap(policy_of, params, scn, swarm, patch, notes=notes)
    return (policy_of, params, swarm), scn, flown, notes


@pytest.mark.slow
def test_an_overflowing_flight_is_detected_and_flown_again(tight_swap):
    """One program over the whole flight at TIGHT's capacities reports the overflow (CapacityOverflow); the segmented
    flight, flown again where it overflowed, ends within its grown capacities with the dense twin's numbers."""
    (policy_of, params, swarm), scn, flown, notes = tight_swap
    fn = fixed_scenario_fn(scn.starts, scn.goals, swarm.drone.dim, swarm.drone.altitude)
    run = flights.flights_fn(SwarmEnv(40, fn, swarm, scale=TIGHT), policy_of)
    with pytest.raises(CapacityOverflow) as over:
        flights.fly_batch(run, params, [scn.starts], [scn.goals], [SWAP_STEPS], [0], swarm, cap=1, step_bucket=1)
    assert over.value.load["cell"] > 1 and over.value.load["partners"] > 1
    assert sum("over capacity" in line for line in notes) >= 2  # segments flown again mid-flight
    dense, _ = fly_scenarios(policy_of, params, [scn], swarm, SWAP_STEPS, scale=DENSE_LINEAR)
    again = copy.deepcopy(flown)
    cells = again[0].pop("cell_list")
    assert cells["cell_load"] <= cells["cell_capacity"] and cells["partners_load"] <= cells["partners_capacity"]
    assert cells["stragglers_load"] > 2 and cells["relisted_load"] > 2 and cells["loners_load"] > 1  # for the test below
    assert again[0]["collisions"] == dense[0]["collisions"] > 0
    assert again[0]["robots_at_goal"] == dense[0]["robots_at_goal"]
    assert again[0]["min_separation_m"] == pytest.approx(dense[0]["min_separation_m"], abs=1e-3)
    assert dataclasses.replace(TIGHT).cell_capacity == 1  # the caller's config is left as it was


@pytest.mark.slow
def test_flown_in_passes_and_compiled_ahead_the_overflowing_flight_is_the_same(tight_swap, monkeypatch):
    """The overflowing swap above flown again two ways at once, each of which must change no number: the neighbour
    search's tiers at 2 and 1 rows a pass (not the planner's 40), so they search in several passes (the loads above
    are more than a pass); and grown programs compiled ahead in the background (always worth it while any of the
    flight is left), so that an overflow finds its program compiled ahead."""
    import math

    (policy_of, params, swarm), scn, behind, notes_behind = tight_swap
    plan = fly_module.neighbour_plan.plan
    passes = lambda *args, **kw: dataclasses.replace(plan(*args, **kw), stragglers=2, loners=1, relisted=2)  # noqa: E731
    monkeypatch.setattr(fly_module.neighbour_plan, "plan", passes)
    look_ahead = fly_module.CellLists.look_ahead
    endless = lambda self, load, args, c, left: look_ahead(self, load, args, c, math.inf if left > 0 else left)  # noqa: E731
    monkeypatch.setattr(fly_module.CellLists, "look_ahead", endless)
    notes = []
    ahead = fly_tight_swap(policy_of, params, scn, swarm, monkeypatch, ahead=True, notes=notes)
    behind = copy.deepcopy(behind)
    loads = [{k: v for k, v in f[0].pop("cell_list").items() if k.endswith("_load")} for f in (ahead, behind)]
    assert ahead == behind and loads[0] == loads[1]  # every number and load; the capacities differ
    assert any("compiled ahead for it" in line for line in notes)
    assert not any("ahead" in line for line in notes_behind)
