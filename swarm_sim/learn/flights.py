"""Flights: the flight program of `fly`, recordings and `eval` over learn/acting.py's unroll, and its host batcher.

  flights_fn    given scenarios and per-world lengths, one compiled program: summaries, optionally a trajectory
  flight_program  its three parts (start, advance a segment, finish), which `fly` also runs segment by segment
  fly_batch     the host batcher: NumPy scenarios in, Python numbers out, in memory-bounded chunks
  shared        a process's store of built programs by what they depend on: a flight like an earlier one reuses its
                program instead of tracing it again

Per-world lengths are a mask: a world whose `limit` is reached keeps its state unchanged for the remaining steps,
so flights of different lengths share one compiled program.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from swarm_sim.config import SwarmConfig
from swarm_sim.core.limits import MAX_TRACED_DRONES, traced_drones
from swarm_sim.core.types import Array, PolicyOf
from swarm_sim.learn.acting import Observe, episode_summary, unroll_keys
from swarm_sim.task import metrics, scenarios
from swarm_sim.task.env import EnvState, SwarmEnv
from swarm_sim.task.neighbours import CapacityOverflow
from swarm_sim.task.worlds import WORLDS


def flight_observer(env: SwarmEnv) -> Observe:
    """Per-step record for recordings: positions, velocities, metrics, reward, graph edges, per-drone status
    (`env.flight_view`: on the sparse path the edges are each robot's listed neighbours, which cover every edge).
    Of more than limits.MAX_TRACED_DRONES robots, only the traced drones' edge rows are kept (`traced_drones`)."""
    rows = np.asarray(traced_drones(env.robots)) if env.robots > MAX_TRACED_DRONES else None

    def observe(state: EnvState, action: Array, nxt: EnvState) -> dict[str, Any]:
        idx, valid, status = env.flight_view(nxt)
        return {
            "pos": nxt.pos,
            "vel": nxt.vel,
            "reward": nxt.reward,
            "metrics": nxt.metrics,
            "edges": idx if rows is None else idx[rows],
            "edge_valid": valid if rows is None else valid[rows],
            "status": status,
        }

    return observe


@struct.dataclass
class FlightCarry:
    """One flight between segments of its program: the world and the running totals of its summary."""

    state: EnvState
    reward: Array  # () sum of the rewards of the steps before the flight's limit
    training: Array  # () the same of the training reward (training_delta), else 0
    flown: Array  # () metres flown by all robots so far
    straight: Array  # () metres from every start to its goal, summed


@dataclass(frozen=True)
class FlightProgram:
    """The flight program in three pure parts over ONE flight (vmap them over flights):

    start(starts (N, dim), goals (N, dim)[, this flight's ObstacleArrays]) -> carry; advance(params, carry, keys
    (S, 2), limit) -> (carry, per-step record or ()), one call per segment of S steps (step t of the flight draws
    keys[t]); finish(carry, limit) -> the summary. `flights_fn` runs them as one program; `fly` runs sparse flights
    segment by segment."""

    start: Callable
    advance: Callable
    finish: Callable


def flight_program(env: SwarmEnv, policy_of: PolicyOf, keep_trajectory: bool = False, training_delta: float | None = None):
    """The parts of `flights_fn`'s program (see there); a per-step record is kept with `keep_trajectory`."""
    observer = flight_observer(env) if keep_trajectory else None
    if env.sparse and training_delta is not None:
        raise ValueError("training_delta rewards need the dense path: fly fewer robots than ScaleConfig.sparse_from")
    task = env.cfg.task

    def rewards(state: EnvState, action: Array, nxt: EnvState, limit: Array):
        """(reward, training reward or 0, metres flown by all robots) of one step; zeros past the flight's limit."""
        active = state.t < limit
        kept = jnp.where(active, nxt.reward, 0.0)
        flown = jnp.where(active, jnp.sum(jnp.linalg.norm(nxt.pos - state.pos, axis=-1)), 0.0)
        if training_delta is None:
            return kept, jnp.zeros(()), flown
        m = metrics.step_metrics(nxt.pos, nxt.goals, metrics.pairwise_distances(nxt.pos), training_delta, task.epsilon)
        return kept, jnp.where(active, metrics.reward(m, task.beta), 0.0), flown

    def start(starts, goals, obstacles=None) -> FlightCarry:
        first = env.reset_to(starts, goals, obstacles=obstacles)
        zero = jnp.zeros(())
        return FlightCarry(first, zero, zero, zero, jnp.sum(jnp.linalg.norm(first.goals - first.pos, axis=-1)))

    def advance(params, carry: FlightCarry, keys, limit):
        observe = lambda s, a, n: (rewards(s, a, n, limit), observer(s, a, n) if observer else ())  # noqa: E731
        final, ((kept, training, flown), record) = unroll_keys(env, policy_of(params), carry.state, keys, observe, limit)
        totals = dict(reward=running_sum(kept, carry.reward), training=running_sum(training, carry.training))
        return FlightCarry(final, flown=carry.flown + jnp.sum(flown), straight=carry.straight, **totals), record

    def finish(carry: FlightCarry, limit) -> dict[str, Array]:
        summary = episode_summary(env, carry.state)
        summary["mean_reward"] = carry.reward / limit
        # total metres flown over total straight-line metres: 1 is every robot flying straight to its goal
        summary["path_ratio"] = jnp.where(carry.straight > 0, carry.flown / carry.straight, jnp.nan)
        if capacity := env.topology.capacity():  # the sparse path: what its loads are checked against
            summary["capacity"] = {key: jnp.array(v, jnp.int32) for key, v in capacity.items()}
        if training_delta is not None:
            summary["mean_training_reward"] = carry.training / limit
        return summary

    return FlightProgram(start, advance, finish)


def flights_fn(
    env: SwarmEnv,
    policy_of: PolicyOf,
    keep_trajectory: bool = False,
    batched_params: bool = False,
    training_delta: float | None = None,
) -> Callable:
    """jit(params, starts (F, N, dim), goals (F, N, dim), limits (F,), keys (F, 2), steps[, obstacles]) ->
    (summaries, trajectory); `obstacles` (ObstacleArrays stacked over the flights, sim/obstacles.stack_arrays) gives
    each flight its own layout instead of the env's.

    Each flight runs `limits[f]` control steps (`steps`, static, is at least the largest). Summaries are
    episode_summary plus the mean per-step reward; with `training_delta` also the mean reward that training sees
    (robots closer than training_delta count as colliding). `batched_params`: one set of parameters per flight
    (several controllers in one program) instead of one for all. With `keep_trajectory`, the first flight's
    per-step record (flight_observer) and its first state come back; else None.
    """
    program = flight_program(env, policy_of, keep_trajectory, training_delta)

    def one(params, first, limit, key, steps):
        final, record = program.advance(params, first, jax.random.split(key, steps), limit)
        return program.finish(final, limit), record, first.state

    def run(params, starts, goals, limits, keys, steps, obstacles=None):
        first = jax.vmap(program.start, axis_name=WORLDS)(starts, goals, obstacles)  # batched in every leaf: see reset_worlds
        in_axes = (0 if batched_params else None, 0, 0, 0, None)
        summ, traj, first = jax.vmap(one, in_axes=in_axes, axis_name=WORLDS)(params, first, limits, keys, steps)
        if not keep_trajectory:
            return summ, None
        return summ, (jax.tree_util.tree_map(lambda x: x[0], traj), first.pos[0], first.goals[0])

    return jax.jit(run, static_argnames="steps")


def running_sum(values: Array, total: Array | None = None) -> Array:
    """`total` (default 0) plus the values of the first axis in order, one addition per step (the total a
    step-by-step loop would keep, so segments add up to the same float as one run)."""
    total = jnp.zeros((), values.dtype) if total is None else total.astype(values.dtype)
    return jax.lax.scan(lambda acc, v: (acc + v, None), total, values)[0]


FLIGHT_MEMORY_ENTRIES = 1 << 24  # worlds x N^2 per flight batch: bounds the dense distance matrices' memory
MAX_FLIGHT_WORLDS = 64
STEP_BUCKET = 256
"""A chunk's program runs its longest flight rounded up to a multiple of this many steps, so that flights of other
lengths share one program (eval; `fly` takes FLY_STEP_BUCKET). The steps past a flight's limit leave its state as it
was, and step t draws split(key, steps)[t], the same key whatever `steps` (JAX's partitionable threefry): the numbers
do not change."""
FLY_STEP_BUCKET = 64
"""`fly`'s bucket: finer than eval's, since a user's `fly` process flies once and pays for the padding (at most 63
steps), while flights of nearby lengths (tests, notebooks) still share a program."""
SHARED_PROGRAMS = 16
"""Programs a process keeps in `shared` (the least recently used one goes first)."""
_shared: OrderedDict = OrderedDict()


def shared(key: Hashable, build: Callable[[], Any]) -> Any:
    """build(), made once per `key` in this process and kept for the SHARED_PROGRAMS latest keys: a flight of the same
    swarm, controller and options as an earlier one reuses its program, traced and compiled, instead of tracing it
    again (seconds for each). `key` holds everything the program depends on (objects compared by identity stay
    alive in it, so their ids are not reused); with an unhashable key it is built anew."""
    try:
        hash(key)
    except TypeError:
        return build()
    if key not in _shared:
        _shared[key] = build()
        while len(_shared) > SHARED_PROGRAMS:
            _shared.popitem(last=False)
    _shared.move_to_end(key)
    return _shared[key]


def fly_batch(
    run: Callable,
    params,
    starts: list,
    goals: list,
    limits: list[int],
    seeds: list[int],
    swarm: SwarmConfig,
    bar=None,
    cap: int | None = None,
    step_bucket: int = STEP_BUCKET,
    ndigits: int | None = None,
    obstacles=None,
):
    """Run flights through a `flights_fn` program in memory-bounded chunks of equal size, shortest flights together.

    `params` is one parameter set for all flights, or (for a `batched_params` program) a list with one per
    flight. `cap` (default: bounded by memory) is the most flights per chunk; a chunk runs its longest flight's steps
    rounded up to `step_bucket` (1: exactly); `ndigits` rounds the numbers as `flight_numbers` does. Returns (one dict
    of Python numbers per flight in the order given,
    and for a `keep_trajectory` program the trajectory of the shortest flight: the first one given when all lengths
    are equal, as in `fly`). `obstacles` (stacked ObstacleArrays, one layout per flight) flies each among its own.
    """
    count, robots = len(limits), len(starts[0])
    cap = cap or max(1, min(MAX_FLIGHT_WORLDS, FLIGHT_MEMORY_ENTRIES // (robots * robots)))
    chunk = math.ceil(count / math.ceil(count / cap))  # equal chunks, as full as the cap allows: little padding
    order = sorted(range(count), key=lambda i: limits[i])
    out: list[dict | None] = [None] * count
    trajectory = None

    for lo in range(0, count, chunk):
        idx = order[lo : lo + chunk]
        idx = idx + [idx[-1]] * (chunk - len(idx))  # pad with a repeat: one program for every chunk
        steps = step_bucket * math.ceil(max(limits[i] for i in idx) / step_bucket)
        among = () if obstacles is None else (jax.tree_util.tree_map(lambda x, rows=np.asarray(idx): x[rows], obstacles),)
        chunk_params = (
            jax.tree_util.tree_map(lambda *x: jnp.stack(x), *[params[i] for i in idx]) if isinstance(params, list) else params
        )
        summ, traj = jax.block_until_ready(
            run(
                chunk_params,
                scenarios.lift_layouts([starts[i] for i in idx], swarm.drone.dim, swarm.drone.altitude),
                scenarios.lift_layouts([goals[i] for i in idx], swarm.drone.dim, swarm.drone.altitude),
                jnp.asarray([limits[i] for i in idx], jnp.int32),
                jnp.stack([jax.random.PRNGKey(seeds[i]) for i in idx]),
                steps,
                *among,
            )
        )
        summ = jax.tree_util.tree_map(np.asarray, summ)
        check_capacity(summ)
        if traj is not None and trajectory is None:
            trajectory = plain_trajectory(traj, limits[idx[0]], swarm)
        for j, i in enumerate(idx[: min(chunk, count - lo)]):
            out[i] = flight_numbers(summ, j, ndigits)
        if bar is not None:
            bar.update(min(chunk, count - lo))
    return out, trajectory


def check_capacity(summ: dict) -> None:
    """Raise CapacityOverflow if a sparse flight's cell list was too small anywhere (its numbers may then be wrong)."""
    if "load" not in summ:
        return
    over = {k: int(np.max(v)) for k, v in summ["load"].items() if np.max(v) > np.max(summ["capacity"][k])}
    if over:
        raise CapacityOverflow(over, {k: int(np.max(v)) for k, v in summ["capacity"].items()})


def plain_trajectory(traj, steps: int, swarm: SwarmConfig) -> dict[str, Any]:
    """A kept trajectory as NumPy arrays cut to its flight's own `steps`, with what a recording needs besides."""
    per_step, pos0, goals = jax.tree_util.tree_map(np.asarray, traj)
    out = jax.tree_util.tree_map(lambda x: x[:steps], per_step)
    if len(pos0) > MAX_TRACED_DRONES:  # edges[t, i] are the neighbours of drone edge_rows[i]
        out["edge_rows"] = np.asarray(traced_drones(len(pos0)))
    return {**out, "pos0": pos0, "goals": goals, "control_dt": swarm.drone.control_dt, "altitude": swarm.drone.altitude}


def flight_numbers(summ: dict, j: int, ndigits: int | None = None) -> dict[str, Any]:
    """Flight j of batched flights_fn summaries as Python numbers; inf/nan (never formed, no pair) -> None.

    `ndigits` rounds the distances, times and ratios (what `fly` prints); None keeps full precision (eval's raw
    numbers).
    """

    def rounded(x) -> float:
        return float(x) if ndigits is None else round(float(x), ndigits)

    def finite(x) -> float | None:
        return rounded(x) if math.isfinite(x) else None

    extra = {"mean_training_reward": float(summ["mean_training_reward"][j])} if "mean_training_reward" in summ else {}
    if "load" in summ:  # the sparse path: how full its cell list got, against its capacities
        extra["cell_list"] = {f"{k}_load": int(v[j]) for k, v in summ["load"].items()}
        extra["cell_list"].update({f"{k}_capacity": int(v[j]) for k, v in summ["capacity"].items()})
    return {
        **extra,
        "robots_at_goal": int(summ["robots_at_goal"][j]),
        "success": bool(summ["success"][j]),
        "collisions": int(summ["collisions"][j]),
        "obstacle_collisions": int(summ["obstacle_collisions"][j]),
        "safe_robots": int(summ["safe_robots"][j]),
        "min_separation_m": finite(summ["min_separation_m"][j]),
        "time_to_formation_s": finite(summ["time_to_formation_s"][j]),
        "mean_dist_m": rounded(summ["mean_dist_m"][j]),
        "mean_reward": float(summ["mean_reward"][j]),
        "path_ratio": finite(summ["path_ratio"][j]),
    }


def flight_summary(numbers: dict[str, Any], *, robots: int, seed: int, steps: int, control_dt: float, **about) -> dict:
    """One flight's summary, the one layout `fly` prints, `eval` records for its transfer flights and the density
    suite for its flights: the swarm size, the flight's numbers (`flight_numbers`), its seed, what flew where
    (`about`, in the order given: controller, formation, ...), and its length in control steps and simulated
    seconds. A caller adds what only it knows after these (fly: its wall time)."""
    sim_time = {"sim_time_s": round(steps * control_dt, 3)}
    return {"robots": robots, **numbers, "seed": seed, **about, "steps": steps, **sim_time}
