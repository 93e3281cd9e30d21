"""Flying a formation: a scenario from user choices, a controller by name, one flight program, a summary.

Host-side shell around the pure core: layouts come from task/formations.py (seeded NumPy), the flight is
learn/flights.py's program (the same one `eval` and training recordings use), and the summary is plain Python
numbers ready for JSON.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh

from swarm_sim import config
from swarm_sim.apps.programs import CellLists, Precompiled, compiles_ahead
from swarm_sim.config import AirframeConfig, SwarmConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.core import registry
from swarm_sim.core.errors import UserError
from swarm_sim.core.limits import MAX_RECORDED_ROBOT_STEPS, device_memory_problem, perturbed_flight_problem
from swarm_sim.core.phases import Phases
from swarm_sim.core.registry import refuse_unsensed
from swarm_sim.core.types import PolicyOf
from swarm_sim.learn import flights, parallel
from swarm_sim.learn.controllers import DEFAULT_POLICY, flight_shield, load_controller, policy_key
from swarm_sim.sim.obstacles import Obstacles
from swarm_sim.task import neighbour_plan, scenarios
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.formations import Scenario, build_scenario, episode_steps
from swarm_sim.task.neighbours import CapacityOverflow
from swarm_sim.task.scenarios import fixed_scenario_fn
from swarm_sim.task.shield import ShieldConfig
from swarm_sim.task.worlds import WORLDS

PRINTED_DIGITS = 4
"""`fly` rounds its distances, times and path ratio to this many decimals."""
MAX_CAPACITY_RERUNS = 3
"""A sparse flight's segment runs again at most this many times with a larger cell list after an overflow (each time
sized from what the overflowing run needed, so one rerun is the usual case)."""


@dataclass(frozen=True)
class FlightRequest:
    """What a `fly` call asks for besides its scenarios, passed whole from the CLI down to the flight program."""

    controller: str = registry.LEARNED
    """A controller of the registry (or an alias of one); 'learned' flies `policy`."""
    policy: str | Path | None = None
    """A checkpoint or run folder for 'learned'; None: the shipped default (learn/controllers.py DEFAULT_POLICY)."""
    swarm: SwarmConfig = SwarmConfig()
    """The swarm the classical controllers fly (a learned policy flies its checkpoint's)."""
    dynamics: str | None = None
    """Physics mode (config.DYNAMICS); None: a learned policy's own, the swarm's for the classical controllers."""
    airframe: AirframeConfig = AirframeConfig()
    """Perturbations of the airframe: latency, lag, second-order stage, gain, sensor noise (nominal by default)."""
    shield: ShieldConfig | None = None
    """The safety filter under the controller (task/shield.py); None: none, or a learned policy's own (policy_shield)."""
    policy_shield: bool = True
    """A learned policy trained with the shield (`train --shield`) flies under it unless `shield` says otherwise;
    False flies it bare."""
    physics_hz: int | None = None
    """Physics rate (DroneConfig.at_rate; the quadrotor's onboard loops run at it); None: the swarm's own (50 Hz)."""
    duration: float | None = None
    """Seconds to fly; None: formations.episode_steps' default from the longest path."""
    keep_trajectory: bool = False
    """Return the first scenario's per-step trajectory (recordings, videos, plots)."""
    progress: bool = False
    """A progress bar over a sparse flight's segments (large swarms)."""
    shard_robots: int | None = None
    """Devices one world's robots are split over (learn/parallel.py robot_mesh; the sparse path only, from
    ScaleConfig.sparse_from robots); None: one device."""
    obstacles: Obstacles | None = None
    """Static obstacles every scenario flies among (task/obstacle_layouts.py lays them out); None: none. A learned
    policy flies among them only if its checkpoint senses them (SwarmConfig.sensing)."""


def fly(
    scn: Scenario, request: FlightRequest = FlightRequest(), phases: Phases | None = None
) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    """Fly one episode; returns the summary and, if asked, the per-step trajectory as NumPy arrays."""
    summaries, trajectory = fly_many([scn], request, phases)
    return summaries[0], trajectory


def fly_many(
    scns: list[Scenario], request: FlightRequest = FlightRequest(), phases: Phases | None = None
) -> tuple[list[dict[str, Any]], dict[str, np.ndarray] | None]:
    """Fly scenarios of one swarm size as parallel worlds in one program, each for the longest one's steps.

    With request.keep_trajectory, the first scenario's per-step trajectory comes back as NumPy arrays. `phases`
    takes the time of each phase (controller, plan, env, compile, flight, summary, recording).
    """
    robots, phases = len(scns[0].starts), phases or Phases()
    with phases("controller"):
        shield = request.shield
        if request.policy_shield:
            shield = flight_shield(request.controller, request.policy, shield)
        r = dataclasses.replace(request, shield=shield)
        policy_of, params, swarm, label = load_controller(r.controller, r.policy, r.swarm, robots, r.dynamics)
        policy_of = flights.shared(policy_key(r.controller, r.policy, r.swarm, robots, r.dynamics), lambda: policy_of)
    refuse_unsensed(r.controller, r.obstacles, swarm)
    if r.physics_hz is not None:
        swarm = dataclasses.replace(swarm, drone=swarm.drone.at_rate(r.physics_hz))
    steps = max(episode_steps(s, swarm, r.duration) for s in scns)
    if r.keep_trajectory and steps * robots > MAX_RECORDED_ROBOT_STEPS:
        raise UserError(
            f"a recording of {robots:,} robots x {steps:,} steps is over the {MAX_RECORDED_ROBOT_STEPS:,} robot-steps "
            "one recording holds: lower --duration or --robots, or fly without --record, --video and --plot"
        )
    t0 = time.perf_counter()
    numbers, traj = fly_scenarios(
        policy_of, params, scns, swarm, steps, r.keep_trajectory, progress=r.progress, request=r, phases=phases
    )
    wall = time.perf_counter() - t0
    perturbed = {"airframe": config.to_dict(r.airframe)} if not r.airframe.nominal else {}
    rate = {"physics_hz": r.physics_hz} if r.physics_hz is not None else {}
    shielded = {"shield": dataclasses.asdict(r.shield)} if r.shield is not None else {}
    among = {"obstacles": r.obstacles.describe()} if r.obstacles is not None else {}
    if r.obstacles is not None and traj is not None:
        traj.update(obstacles=r.obstacles.outlines(), obstacle_height=r.obstacles.height)
    about = {"policy": label, "controller": registry.check_controller(r.controller), "dynamics": swarm.dynamics}
    about |= perturbed | rate | shielded | among
    summaries = [
        {
            **flights.flight_summary(
                numbers[i], robots=robots, seed=s.seed, steps=steps, control_dt=swarm.drone.control_dt, **about,
                formation=s.formation, start=s.start,
            ),
            "wall_s": round(wall, 3),
        }
        for i, s in enumerate(scns)
    ]  # fmt: skip
    return summaries, traj


SEGMENT_STEPS = 300
"""Sparse flights run in segments of this many control steps: a segment that overflows its cell list is flown again
from its own start with more room, not the whole flight."""


def fly_scenarios(
    policy_of: PolicyOf,
    params,
    scns: list[Scenario],
    swarm: SwarmConfig,
    steps: int,
    keep_trajectory: bool = False,
    scale: ScaleConfig = ScaleConfig(),
    progress: bool = False,
    request: FlightRequest = FlightRequest(),
    phases: Phases | None = None,
):
    """(numbers per scenario as `fly` prints them, rounded to PRINTED_DIGITS; first scenario's trajectory or None):
    every scenario flies `steps`, on request.airframe with request.shield (the rest of the request is already in the
    arguments); `phases` takes the time of planning, building the env, compiling and flying.

    On the sparse path the cell list is sized from the layouts (`scale` gives the modes and the least capacities)
    and the flight runs in segments (`fly_in_segments`); `progress` shows a bar over them. A perturbed airframe flies
    the dense path (its per-world physics need MJX), up to limits.MAX_PERTURBED_ROBOTS robots."""
    robots, phases = len(scns[0].starts), phases or Phases()
    scenario_fn = fixed_scenario_fn(scns[0].starts, scns[0].goals, swarm.drone.dim, swarm.drone.altitude)
    if not request.airframe.nominal:
        if problem := perturbed_flight_problem(robots):
            raise UserError(f"{problem}: lower --robots or drop the airframe flags")
        scale = dataclasses.replace(scale, sparse_from=robots + 1, linear_from=robots + 1)
    with phases("plan"):
        layouts = [np.concatenate([getattr(s, f) for s in scns]) for f in ("starts", "goals")]
        scale = neighbour_plan.plan(*layouts, swarm, scale, neighbour_plan.PASS_SHARES if passes_cost() else None)
    if robots >= scale.sparse_from and (problem := device_memory_problem(robots, len(scns), device_bytes())):
        raise UserError(f"{problem}: lower --robots")  # before anything compiles, not XLA's out-of-memory error
    with phases("env"):
        env = SwarmEnv(
            robots, scenario_fn, swarm, scale=scale, airframe=request.airframe, shield=request.shield, obstacles=request.obstacles
        )
    if env.sparse:
        mesh = None if request.shard_robots is None else parallel.robot_mesh(robots, request.shard_robots)
        return fly_in_segments(env, policy_of, params, scns, steps, keep_trajectory, progress, phases, mesh)
    if request.shard_robots is not None:
        raise UserError(f"--shard-robots splits a sparse world, from {scale.sparse_from:,} robots: fly more or drop it")
    # the program of an earlier flight with the same key serves (the env's layouts are arguments, not part of it)
    key = ("fly", robots, len(scns), swarm, scale, request.airframe, request.shield, request.obstacles, keep_trajectory)
    key += (policy_of,)
    jitted, programs = flights.shared(key, lambda: (flights.flights_fn(env, policy_of, keep_trajectory), {}))
    run = Precompiled(jitted, phases, static=(5,), programs=programs)  # `steps` is static: compiled per bucket
    with phases("flight"):
        numbers, traj = flights.fly_batch(
            run, params, [s.starts for s in scns], [s.goals for s in scns], [steps] * len(scns),
            [s.seed for s in scns], swarm, cap=len(scns), step_bucket=flights.FLY_STEP_BUCKET, ndigits=PRINTED_DIGITS,
        )  # fmt: skip
    return numbers, traj


def passes_cost() -> bool:
    """Whether a pass of the neighbour search's tiers costs more than its rows (kernel launches and a wait for the
    loop's condition, on an accelerator), so that they take more rows a pass (neighbour_plan.PASS_SHARES)."""
    return jax.devices()[0].platform != "cpu"


def device_bytes() -> int | None:
    """Memory of the device flights run on: the accelerator's own limit, the host's physical memory on the CPU."""
    device = jax.devices()[0]
    if device.platform == "cpu":
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    return (device.memory_stats() or {}).get("bytes_limit")


def fly_in_segments(
    env: SwarmEnv, policy_of: PolicyOf, params, scns: list[Scenario], steps: int, keep: bool, progress: bool,
    phases: Phases | None = None, mesh: Mesh | None = None, ahead: bool | None = None,
):  # fmt: skip
    """A sparse flight (scenarios as parallel worlds) in segments of SEGMENT_STEPS: after each, the host checks the
    cell list's loads; a segment over capacity is flown again from its start with room for what it needed
    (`neighbour_plan.grow`), at most MAX_CAPACITY_RERUNS times. Step t of flight f draws split(PRNGKey(seed_f),
    steps)[t], as in one program. One compiled program serves every segment of one cell-list size; `ahead` (None:
    on an accelerator) compiles likely grown ones in the background (`CellLists`). With a `mesh` (learn/parallel.py
    robot_mesh) every world's robots are split over its devices."""
    from tqdm import tqdm

    swarm, robots, phases = env.cfg, env.robots, phases or Phases()
    limits = jnp.full(len(scns), steps, jnp.int32)
    seg = min(SEGMENT_STEPS, steps)
    keys = jnp.stack([jax.random.split(jax.random.PRNGKey(s.seed), steps) for s in scns])
    keys = jnp.concatenate([keys, jnp.repeat(keys[:, -1:], -steps % seg, axis=1)], axis=1)  # past the limit: unused
    ahead = compiles_ahead() if ahead is None else ahead
    lists = CellLists(env, lambda e: segment_program(e, policy_of, keep, phases, mesh), ahead and mesh is None, phases)
    d = swarm.drone
    starts, goals = (scenarios.lift_layouts([getattr(s, f) for s in scns], d.dim, d.altitude) for f in ("starts", "goals"))
    records = []
    bar = tqdm(total=steps, disable=not progress, desc=f"flying {robots:,} robots", unit="step", dynamic_ncols=True)
    with bar, contextlib.closing(lists):
        if mesh is None:  # the segment and the summary compile beside the start, each in its own thread
            first = lists.parts.start.shapes(starts, goals)
            lists.parts.advance.prepare_aside(params, first, keys[:, :seg], limits)
            lists.parts.finish.prepare_aside(first, limits)
        with phases("flight"):
            carry = lists.parts.start(starts, goals)
        for lo in range(0, steps, seg):
            carry, record = fly_segment(lists, (params, carry, keys[:, lo : lo + seg], limits), lo, steps, phases)
            if keep:
                with phases("recording"):
                    records.append(jax.tree_util.tree_map(lambda x: np.asarray(x[0]), record))
            bar.update(min(seg, steps - lo))
        with phases("summary"):
            summ = jax.tree_util.tree_map(np.asarray, lists.parts.finish(carry, limits))
            numbers = [flights.flight_numbers(summ, j, PRINTED_DIGITS) for j in range(len(scns))]
    if not keep:
        return numbers, None
    with phases("recording"):
        per_step = jax.tree_util.tree_map(lambda *x: np.concatenate(x), *records)
        return numbers, flights.plain_trajectory((per_step, starts[0], goals[0]), steps, swarm)


def fly_segment(lists: CellLists, args: tuple, lo: int, steps: int, phases: Phases):
    """(carry, record) after the segment of `args` (params, carry, keys, limits) from step `lo`, flown again with
    grown cell lists while it overflows (at most MAX_CAPACITY_RERUNS times, else a UserError)."""
    params, carry, keys, limits = args
    hi = min(lo + keys.shape[1], steps)
    for _ in range(MAX_CAPACITY_RERUNS + 1):
        began, compiled = time.perf_counter(), phases.seconds.get("compile", 0.0)
        with phases("flight"):
            nxt, record = lists.parts.advance(params, carry, keys, limits)
            load = jax.tree_util.tree_map(np.asarray, nxt.state.load)  # waits for the segment
        compiled, seconds = phases.seconds.get("compile", 0.0) - compiled, time.perf_counter() - began
        capacity = lists.env.topology.capacity()
        phases.note(segment_line(lo, hi, steps, seconds, compiled, load, capacity))
        try:  # outside jit: the segment again with room for what it needed
            flights.check_capacity({"load": load, "capacity": capacity})
        except CapacityOverflow as exc:
            last = exc
            carry = lists.overflowed(exc.load, carry)
            continue
        lists.look_ahead(load, (params, carry, keys, limits), compiled, (seconds - compiled) * (steps - hi) / (hi - lo))
        return nxt, record
    raise UserError(
        f"the neighbour search overflowed {MAX_CAPACITY_RERUNS + 1} times ({last}): the robots bunch up more than a cell "
        "list holds; lower --robots or raise --spacing"
    )


def segment_line(lo: int, hi: int, steps: int, seconds: float, compiled: float, load: dict, capacity: dict[str, int]) -> str:
    """One line about a flown segment (`fly --verbose`): its steps, wall seconds (its compilation apart) and the
    cell list's loads against their capacities, '!' where one is over."""
    flown = seconds - compiled
    compile = f", compile {compiled:.2f} s" if compiled else ""
    loads = ", ".join(f"{k} {int(np.max(load[k]))}/{c}{'!' * bool(np.max(load[k]) > c)}" for k, c in capacity.items())
    return f"segment {lo:,}-{hi:,} of {steps:,} steps: {flown:.2f} s ({1e3 * flown / (hi - lo):.2f} ms a step){compile}; {loads}"


def segment_program(
    env: SwarmEnv, policy_of: PolicyOf, keep: bool, phases: Phases, mesh: Mesh | None = None
) -> flights.FlightProgram:
    """The flight program's parts vmapped over flights, each compiled on its first call (one compilation per cell-list
    size, timed as phase "compile"); with a `mesh`, the carry between segments is split by robots over it."""
    parts = flights.flight_program(env, policy_of, keep)
    shard = parallel.shard_robots_fn(env.robots, mesh)

    def start(starts, goals):
        return shard(jax.vmap(parts.start)(starts, goals))

    def advance(params, carry, keys, limits):
        nxt, record = jax.vmap(lambda c, k, limit: parts.advance(params, c, k, limit), axis_name=WORLDS)(carry, keys, limits)
        return shard(nxt), record

    programs = (jax.jit(start), jax.jit(advance), jax.jit(jax.vmap(parts.finish)))
    return flights.FlightProgram(*(Precompiled(f, phases) for f in programs))


__all__ = [
    "Scenario", "FlightRequest", "build_scenario", "fly", "fly_many", "fly_scenarios", "load_controller", "episode_steps",
    "DEFAULT_POLICY",
]  # fmt: skip
