"""`swarm-sim eval --suite density`: the constant-density benchmark of learned and classical controllers, zero-shot.

Scenarios (planar, `seeds` seeds each, every flyer on the same scenarios):
  swap       robots on a circle 2 m apart along it fly to the antipodal points (every path crosses the centre); the
             seed rotates the whole scene by a uniform angle (the learned policies see world-frame offsets, so a
             rotation is a different flight for them; for the rotation-invariant classical rules it is not)
  random     starts and goals uniform in a square of 4 m^2 per robot, at least 1 m apart (formations.random_pairs)
  arrowhead, circle, figure8, grid   the formations from random starts (build_scenario's defaults)
Flyers: learned policies (checkpoints or run folders, controller gcn) and the classical controllers
goto, reactive and orca, all with the same velocity limits, metrics and flight lengths (episode_steps).

Numbers per flight: the flight program's (learn/acting.flights_fn) success, robots at goal, safe robots, colliding
pairs, minimum separation, time to formation (the makespan) and path ratio. Tables and plots: density_report.py.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from swarm_sim import argtypes, limits, registry
from swarm_sim.errors import UserError

SCENARIOS = ("swap", "random", "arrowhead", "circle", "figure8", "grid")
DEFAULT_POLICIES = (
    "policies/gppo_closing_16robots.msgpack",
    "policies/gppo_16robots.msgpack",
    "policies/gcn_3robots.msgpack",
)


@dataclass(frozen=True)
class DensitySuite:
    """What `eval --suite density` flies."""

    robots: tuple[int, ...] = (16, 64, 256, 1024)
    """Swarm sizes."""
    seeds: int = 20
    """Seeds per scenario and size (0..seeds-1)."""
    scenarios: tuple[str, ...] = SCENARIOS
    """Scenario names (SCENARIOS)."""
    policies: tuple[str, ...] = DEFAULT_POLICIES
    """Learned policies: checkpoints or run folders, flown with controller gcn."""
    controllers: tuple[str, ...] = registry.CLASSICAL
    """Classical controllers (registry.CLASSICAL)."""


QUICK = DensitySuite(robots=(8, 16), seeds=2, scenarios=("swap", "random", "circle"), policies=DEFAULT_POLICIES[:1])

_FLAGS = (
    ("--robots", "robots", argtypes.int_list(2, limits.MAX_ROBOTS), "swarm sizes (full 16,64,256,1024; quick 8,16)"),
    ("--flight-seeds", "seeds", argtypes.int_at_least(1, 10_000), "seeds per scenario and size (full 20; quick 2)"),
    ("--scenarios", "scenarios", None, f"comma-separated from {','.join(SCENARIOS)} (full: all; quick swap,random,circle)"),
    ("--policies", "policies", None, f"comma-separated checkpoints or run folders (default {','.join(DEFAULT_POLICIES)})"),
    ("--controllers", "controllers", None, "comma-separated classical controllers (default goto,reactive,orca)"),
)


def add_density_arguments(parser: argparse.ArgumentParser) -> None:
    """The suite's own flags (only with --suite density)."""
    g = parser.add_argument_group("--suite density (the constant-density benchmark)")
    for flag, dest, kind, text in _FLAGS:
        g.add_argument(flag, dest=f"density_{dest}", type=kind or _names, default=None, help=text)


def _names(text: str) -> tuple[str, ...]:
    names = tuple(t.strip() for t in text.split(",") if t.strip())
    if not names:
        raise argparse.ArgumentTypeError("expected a comma-separated list")
    return names


def density_flags_given(args) -> list[str]:
    return [flag for flag, dest, _, _ in _FLAGS if getattr(args, f"density_{dest}", None) is not None]


def suite_from_args(args) -> DensitySuite:
    """The preset (--quick or full) with the flags given applied; unknown names are a UserError."""
    suite = QUICK if args.quick else DensitySuite()
    given = {dest: getattr(args, f"density_{dest}") for _, dest, _, _ in _FLAGS if getattr(args, f"density_{dest}") is not None}
    suite = replace(suite, **given)
    _check_names("scenario", suite.scenarios, SCENARIOS)
    _check_names("controller", suite.controllers, registry.CLASSICAL)
    for p in suite.policies:
        if not Path(p).exists():
            raise UserError(f"--policies: {p} does not exist; give checkpoints (.msgpack) or run folders")
    if not suite.policies and not suite.controllers:
        raise UserError("nothing to fly: give --policies or --controllers")
    return suite


def _check_names(what: str, names: tuple[str, ...], known: tuple[str, ...]) -> None:
    for name in names:
        if name not in known:
            raise UserError(f"unknown {what} {name!r} for --suite density: choose from {', '.join(known)}")


def scenario_of(name: str, robots: int, seed: int):
    """The Scenario a flight of the suite flies (seeded NumPy, the same for every flyer)."""
    import numpy as np

    from swarm_sim.task.formations import build_scenario

    if name == "random":
        return build_scenario(robots, "random", seed=seed)
    if name != "swap":
        return build_scenario(robots, name, start="random", seed=seed)
    scn = build_scenario(robots, "swap", seed=seed)
    angle = np.random.default_rng(seed).uniform(0.0, 2 * math.pi)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return replace(scn, starts=scn.starts @ rot.T, goals=scn.goals @ rot.T)


def flyers_of(suite: DensitySuite) -> list[tuple[str, str, str | None]]:
    """(label, controller, policy path or None) of every flyer, learned policies first."""
    learned = [(Path(p).stem if Path(p).suffix else Path(p).name, "gcn", p) for p in suite.policies]
    return learned + [(c, c, None) for c in suite.controllers]


def run_suite(suite: DensitySuite, progress: bool = True) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Every flight's row (flyer, scenario, robots, seed and the flight's numbers) and the wall time per flyer."""
    from tqdm import tqdm

    flyers = flyers_of(suite)
    rows, wall = [], {}
    total = len(flyers) * len(suite.robots) * len(suite.scenarios)
    with tqdm(total=total, disable=not progress, desc="density suite", unit="group", dynamic_ncols=True) as bar:
        for label, controller, policy in flyers:
            t0 = time.perf_counter()
            for n in suite.robots:
                for name in suite.scenarios:
                    bar.set_postfix_str(f"{label} {name} {n}")
                    scns = [scenario_of(name, n, s) for s in range(suite.seeds)]
                    rows += [{"flyer": label, "scenario": name, **f} for f in fly_group(scns, controller, policy)]
                    bar.update(1)
            wall[label] = round(time.perf_counter() - t0, 1)
    return rows, wall


def fly_group(scns: list, controller: str, policy: str | None) -> list[dict[str, Any]]:
    """Flights of one size through the one flight program, each for its own episode_steps; one row per scenario."""
    from swarm_sim.config import SwarmConfig
    from swarm_sim.learn import acting
    from swarm_sim.learn.controllers import load_controller
    from swarm_sim.scale import ScaleConfig
    from swarm_sim.task.env import SwarmEnv
    from swarm_sim.task.formations import episode_steps
    from swarm_sim.task.scenarios import fixed_scenario_fn

    n = len(scns[0].starts)
    # the dense path and MJX at every size: the suite's largest swarm (1,024) is what the dense path serves exactly and
    # a GPU affords; the sparse path's capacity reruns belong to `fly` (apps/fly.py)
    dense = ScaleConfig(sparse_from=limits.MAX_ROBOTS + 1, linear_from=limits.MAX_ROBOTS + 1)
    policy_of, params, swarm, _ = load_controller(controller, policy, SwarmConfig(), n, None)
    fn = fixed_scenario_fn(scns[0].starts, scns[0].goals, swarm.drone.dim, swarm.drone.altitude)
    env = SwarmEnv(n, fn, swarm, scale=dense)
    steps = [episode_steps(s, swarm) for s in scns]
    numbers, _ = acting.fly_batch(
        acting.flights_fn(env, policy_of), params, [s.starts for s in scns], [s.goals for s in scns], steps,
        [s.seed for s in scns], swarm,
    )  # fmt: skip
    dt = swarm.drone.control_dt
    flown = zip(scns, steps, numbers, strict=True)
    return [{"robots": n, "seed": s.seed, "sim_time_s": round(k * dt, 3), **x} for s, k, x in flown]
