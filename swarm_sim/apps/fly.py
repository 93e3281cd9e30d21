"""Flying a formation: a scenario from user choices, a controller by name, one flight program, a summary.

Host-side shell around the pure core: layouts come from task/formations.py (seeded NumPy), the flight is
learn/acting.py's program (the same one `eval` and training recordings use), and the summary is plain Python
numbers ready for JSON.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from swarm_sim.config import SwarmConfig
from swarm_sim.errors import UserError
from swarm_sim.learn import acting
from swarm_sim.learn.controllers import DEFAULT_POLICY, load_controller
from swarm_sim.limits import MAX_RECORDED_ROBOT_STEPS
from swarm_sim.scale import ScaleConfig
from swarm_sim.task import neighbour_plan
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.formations import Scenario, build_scenario, episode_steps
from swarm_sim.task.neighbours import CapacityOverflow
from swarm_sim.task.scenarios import fixed_scenario_fn
from swarm_sim.types import PolicyOf

MAX_CAPACITY_RERUNS = 3
"""Flights run again at most this many times with a larger cell list after an overflow (each time sized from what
the overflowing run needed, so one rerun is the usual case)."""


def fly(
    scn: Scenario,
    controller: str = "gcn",
    policy_path: str | Path | None = None,
    cfg: SwarmConfig = SwarmConfig(),
    duration: float | None = None,
    keep_trajectory: bool = False,
    dynamics: str | None = None,
) -> tuple[dict[str, Any], dict[str, np.ndarray] | None]:
    """Fly one episode; returns the summary and, if asked, the per-step trajectory as NumPy arrays."""
    summaries, trajectory = fly_many([scn], controller, policy_path, cfg, duration, keep_trajectory, dynamics)
    return summaries[0], trajectory


def fly_many(
    scns: list[Scenario],
    controller: str = "gcn",
    policy_path: str | Path | None = None,
    cfg: SwarmConfig = SwarmConfig(),
    duration: float | None = None,
    keep_trajectory: bool = False,
    dynamics: str | None = None,
) -> tuple[list[dict[str, Any]], dict[str, np.ndarray] | None]:
    """Fly scenarios of one swarm size as parallel worlds in one program, each for the longest one's steps.

    With keep_trajectory, the first scenario's per-step trajectory comes back as NumPy arrays. `dynamics` flies the
    controller on that physics mode (default: a learned policy's own, `cfg`'s for goto and reactive).
    """
    robots = len(scns[0].starts)
    policy_of, params, swarm, label = load_controller(controller, policy_path, cfg, robots, dynamics)
    steps = max(episode_steps(s, swarm, duration) for s in scns)
    if keep_trajectory and steps * robots > MAX_RECORDED_ROBOT_STEPS:
        raise UserError(
            f"a recording of {robots:,} robots x {steps:,} steps is over the {MAX_RECORDED_ROBOT_STEPS:,} robot-steps "
            "one recording holds: lower --duration or --robots, or fly without --record, --video and --plot"
        )
    t0 = time.perf_counter()
    numbers, traj = fly_scenarios(policy_of, params, scns, swarm, steps, keep_trajectory)
    wall = time.perf_counter() - t0
    summaries = [
        {
            "robots": robots,
            **numbers[i],
            "seed": s.seed,
            "policy": label,
            "controller": controller,
            "dynamics": swarm.dynamics,
            "formation": s.formation,
            "start": s.start,
            "steps": steps,
            "sim_time_s": round(steps * swarm.drone.control_dt, 3),
            "wall_s": round(wall, 3),
        }
        for i, s in enumerate(scns)
    ]
    return summaries, traj


def fly_scenarios(
    policy_of: PolicyOf,
    params,
    scns: list[Scenario],
    swarm: SwarmConfig,
    steps: int,
    keep_trajectory: bool = False,
    scale: ScaleConfig = ScaleConfig(),
):
    """(numbers per scenario as `fly` prints them, first scenario's trajectory or None): every scenario flies `steps`.

    On the sparse path the cell list is sized from the layouts (`scale` gives the modes and the least capacities); a
    flight that overflows it flies again with room for what it needed."""
    robots = len(scns[0].starts)
    scenario_fn = fixed_scenario_fn(scns[0].starts, scns[0].goals, swarm.drone.dim, swarm.drone.altitude)
    scale = neighbour_plan.plan(np.concatenate([s.starts for s in scns]), np.concatenate([s.goals for s in scns]), swarm, scale)
    dynamics = None  # built by the first env, shared by any rerun
    for _ in range(MAX_CAPACITY_RERUNS + 1):
        env = SwarmEnv(robots, scenario_fn, swarm, dynamics, scale=scale)
        dynamics = env.dynamics
        run = acting.flights_fn(env, policy_of, keep_trajectory)
        try:
            numbers, traj = acting.fly_batch(
                run, params, [s.starts for s in scns], [s.goals for s in scns], [steps] * len(scns),
                [s.seed for s in scns], swarm, cap=len(scns), step_bucket=1,
            )  # fmt: skip
        except CapacityOverflow as exc:  # outside jit: fly it again with room for what it needed
            last = exc
            scale = neighbour_plan.grow(scale, exc.load, robots)
            continue
        return [fly_numbers(n) for n in numbers], traj
    raise UserError(
        f"the neighbour search overflowed {MAX_CAPACITY_RERUNS + 1} times ({last}): the robots bunch up more than "
        "a cell list holds; lower --robots or raise --spacing"
    )


def fly_numbers(numbers: dict[str, Any]) -> dict[str, Any]:
    """A flight's numbers as `fly` prints them: distances and times rounded to 4 decimals."""
    out = dict(numbers)
    for key in ("min_separation_m", "time_to_formation_s", "mean_dist_m", "path_ratio"):
        out[key] = None if out[key] is None else round(out[key], 4)
    return out


__all__ = ["Scenario", "build_scenario", "fly", "fly_many", "fly_scenarios", "load_controller", "episode_steps", "DEFAULT_POLICY"]
