"""`swarm-sim eval --suite density` (the constant-density benchmark of learned and classical controllers, zero-shot)
and `--suite robustness` (the same flights on every airframe of a grid of perturbations, AIRFRAMES).

Scenarios (planar, `seeds` seeds each, every flyer on the same scenarios):
  swap       robots on a circle 2 m apart along it fly to the antipodal points (every path crosses the centre); the
             seed rotates the whole scene by a uniform angle (the learned policies see world-frame offsets, so a
             rotation is a different flight for them; for the rotation-invariant classical rules it is not)
  random     starts and goals uniform in a square of 4 m^2 per robot, at least 1 m apart (formations.random_pairs)
  arrowhead, circle, figure8, grid   the formations from random starts (build_scenario's defaults)
Flyers: learned policies (checkpoints or run folders, controller learned) and the classical controllers
goto, reactive and orca, all with the same velocity limits, metrics and flight lengths (episode_steps); the flyers
named in `shielded` fly a second time with the safety layer under them (task/shield.py), as "<flyer>+shield".
Airframes: the physics mode and the perturbations of each cell (AIRFRAMES); the density suite flies "nominal".
Obstacles (`--obstacles forest|walls`, the density suite only): every flight among a layout of its own, the same for
every flyer: a forest drawn from the flight's seed (task/obstacle_layouts.py), or walls with doors between the start
and goal regions. Walls need a gap between those regions, so they fly the formations from random starts only
(WALL_SCENARIOS: swap and random have none), each `walls_distance` m from its starts, which holds two walls. The
learned policies must sense obstacles (SwarmConfig.sensing): among obstacles the suite flies none by default (no
shipped policy senses them), only those --policies names.

Numbers per flight: the flight program's (learn/flights.flights_fn) success, robots at goal, safe robots, colliding
pairs, minimum separation, time to formation (the makespan) and path ratio. Tables and plots: density_report.py.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from swarm_sim.core import interrupts, limits, registry
from swarm_sim.core.errors import UserError

SCENARIOS = ("swap", "random", "arrowhead", "circle", "figure8", "grid")
WALL_SCENARIOS = ("arrowhead", "circle", "figure8", "grid")
"""The scenarios flown among walls: the formations from random starts, whose goals lie beyond a gap."""
SUITE_OBSTACLES = ("none", "forest", "walls")
POLICIES = Path(__file__).resolve().parents[2] / "policies"  # the shipped ones, found from any working folder
DEFAULT_POLICIES = tuple(
    str(POLICIES / name) for name in ("gppo_closing_16robots.msgpack", "gppo_16robots.msgpack", "gcn_3robots.msgpack")
)
ROBUST_POLICIES = tuple(str(POLICIES / name) for name in ("gppo_airframe3_16robots.msgpack", "gppo_airframe2_16robots.msgpack"))
"""The learned policies the robustness suite flies by default: the default of `fly` (with its shield, which it was
trained with) and the airframe policy before it."""

SHIELD_SUFFIX = "+shield"

AIRFRAMES = {
    "nominal": ("velocity", {}),
    "latency-1": ("velocity", {"latency": 1}),
    "latency-2": ("velocity", {"latency": 2}),
    "lag-0.1": ("velocity", {"lag": 0.1}),
    "lag-0.3": ("velocity", {"lag": 0.3}),
    "overshoot-0.5": ("velocity", {"damping": 0.5, "lag": 0.02}),
    "second-order-1.0": ("velocity", {"damping": 1.0, "lag": 0.02}),
    "gain-0.8": ("velocity", {"gain": 0.8}),
    "gain-1.1": ("velocity", {"gain": 1.1}),
    "noise": ("velocity", {"position_noise": 0.02, "velocity_noise": 0.05}),
    "quadrotor": ("quadrotor", {}),
    "quadrotor-latency-1": ("quadrotor", {"latency": 1}),
    "quadrotor-latency-1-gain-0.9": ("quadrotor", {"latency": 1, "gain": 0.9}),
}
"""The robustness grid: name -> (physics mode, config.AirframeConfig fields). Latency in control steps of 0.1 s; lag
the velocity actuator's time constant in s (nominal 0.135); overshoot/second-order a second-order response of that
damping ratio at 12 rad/s (the stage, with the actuator's lag cut to one physics step: 16% overshoot at 0.5, none at
1); gain the steady-state gain; noise the observation noise (m, m/s);
the last cell approximates the outside quadrotor model of docs/robustness.md (a step of delay, 10% shortfall)."""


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
    """Learned policies: checkpoints or run folders, flown with controller learned."""
    controllers: tuple[str, ...] = registry.CLASSICAL
    """Classical controllers (registry.CLASSICAL)."""
    airframes: tuple[str, ...] = ("nominal",)
    """Airframe cells (AIRFRAMES) every flyer flies."""
    shielded: tuple[str, ...] = ()
    """Flyers (labels: a policy's file stem, a controller's name) that also fly with the safety layer."""
    obstacles: str = "none"
    """SUITE_OBSTACLES: every flight in empty space, in a forest of its own, or through walls with doors."""
    obstacle_density: float = 0.1
    """obstacles='forest': the share of the area the trees cover (ObstacleConfig.density)."""


QUICK = DensitySuite(robots=(8, 16), seeds=2, scenarios=("swap", "random", "circle"), policies=DEFAULT_POLICIES[:1])
ROBUSTNESS = DensitySuite(
    robots=(16, 64),
    scenarios=("swap", "random", "circle"),
    policies=ROBUST_POLICIES,
    airframes=tuple(AIRFRAMES),
    shielded=(Path(ROBUST_POLICIES[1]).stem,),  # the default flies with its own shield: the one before it gets one here
)
ROBUSTNESS_QUICK = DensitySuite(
    robots=(8,),
    seeds=2,
    scenarios=("swap", "random"),
    policies=ROBUST_POLICIES[:1],
    airframes=("nominal", "latency-1", "overshoot-0.5", "quadrotor"),
)
PRESETS = {"density": (DensitySuite(), QUICK), "robustness": (ROBUSTNESS, ROBUSTNESS_QUICK)}
"""Each suite's full and --quick preset."""


def suite_of(name: str, quick: bool, given: Mapping[str, Any]) -> DensitySuite:
    """Suite `name`'s preset (--quick or full) with `given` (DensitySuite fields) applied; unknown names are a
    UserError."""
    full, small = PRESETS[name]
    given = dict(given)
    if name == "density" and ({"airframes", "shielded"} & set(given)):
        raise UserError("--airframes and --shielded are --suite robustness's: use it, or drop them")
    for dest in ("shielded", "controllers"):
        if given.get(dest) == ("none",):
            given[dest] = ()
    preset = small if quick else full
    suite = replace(preset, **{**given, **obstacle_axis(name, preset, given)})
    _check_names("scenario", suite.scenarios, SCENARIOS)
    _check_names("controller", suite.controllers, registry.CLASSICAL)
    _check_names("airframe", suite.airframes, tuple(AIRFRAMES))
    _check_names("flyer", suite.shielded, tuple(label for label, *_ in flyers_of(replace(suite, shielded=()))))
    for p in suite.policies:
        if not Path(p).exists():
            raise UserError(f"--policies: {p} does not exist; give checkpoints (.msgpack) or run folders")
    if not suite.policies and not suite.controllers:
        raise UserError("nothing to fly: give --policies or --controllers")
    return suite


def obstacle_axis(name: str, preset: DensitySuite, given: dict) -> dict:
    """The fields `given` (DensitySuite fields, `obstacles` and `obstacle_density` among them) implies for suite `name`
    among obstacles (none: {}); a UserError for what does not go with them. Among walls the preset's scenarios
    without a gap are left out; among any obstacles the default policies (which sense none) are."""
    kind, density = given.get("obstacles", "none"), given.get("obstacle_density")
    if density is not None and kind != "forest":
        raise UserError("--obstacle-density sets how much of the area a forest covers: add --obstacles forest, or drop it")
    if kind == "none":
        return {}
    if kind not in SUITE_OBSTACLES:
        raise UserError(f"--obstacles {kind}: the density suite flies among forest or walls (a file's layout: swarm-sim fly)")
    if name != "density":
        raise UserError(f"--obstacles goes with --suite density, not {name}: drop it, or use --suite density")
    out: dict[str, Any] = {"obstacle_density": preset.obstacle_density if density is None else density}
    if kind == "walls":
        gapless = [name for name in given.get("scenarios", ()) if name not in WALL_SCENARIOS]
        if gapless:
            raise UserError(f"walls need a gap between starts and goals, which {', '.join(gapless)} lack: choose from "
                            f"{', '.join(WALL_SCENARIOS)}")  # fmt: skip
        out["scenarios"] = given.get("scenarios") or tuple(n for n in preset.scenarios if n in WALL_SCENARIOS) or WALL_SCENARIOS
    if "policies" not in given:
        out["policies"] = ()
    return out


def _check_names(what: str, names: tuple[str, ...], known: tuple[str, ...]) -> None:
    for name in names:
        if name not in known:
            raise UserError(f"unknown {what} {name!r} for the suite: choose from {', '.join(known)}")


def scenario_of(name: str, robots: int, seed: int, walls: bool = False):
    """The Scenario a flight of the suite flies (seeded NumPy, the same for every flyer); `walls`: a formation's
    goals `walls_distance` away."""
    import numpy as np

    from swarm_sim.task.formations import build_scenario

    if name == "random":
        return build_scenario(robots, "random", seed=seed)
    if name != "swap":
        distance = walls_distance(name, robots, seed) if walls else 10.0
        return build_scenario(robots, name, start="random", seed=seed, distance=distance)
    scn = build_scenario(robots, "swap", seed=seed)
    angle = np.random.default_rng(seed).uniform(0.0, 2 * math.pi)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    return replace(scn, starts=scn.starts @ rot.T, goals=scn.goals @ rot.T)


WALL_SLACK = 1.0
"""m beyond what two walls need between the start and goal regions (the flight's axis is only nearly along x)."""


def walls_distance(name: str, robots: int, seed: int) -> float:
    """m from the starts' centre to the formation's (build_scenario's `distance`, at least its default 10) at which
    the start and goal regions hold two walls (task/obstacle_layouts.walls), WALL_SLACK to spare."""
    from swarm_sim.config import DroneConfig
    from swarm_sim.config.obstacles import ObstacleConfig
    from swarm_sim.task.formations import build_scenario

    cfg, scn = ObstacleConfig(), build_scenario(robots, name, start="random", seed=seed, distance=0.0)
    keep = DroneConfig().collision_radius + cfg.clearance
    overlap = float(scn.starts[:, 0].max() - scn.goals[:, 0].min())
    return max(10.0, overlap + 2 * keep + 2 * cfg.wall_thickness + cfg.wall_gap + WALL_SLACK)


def suite_obstacles(suite: DensitySuite, scns: list) -> list | None:
    """Each scenario's obstacles (sim/obstacles.Obstacles) for the suite's layout, None without: the forest of the
    flight's seed, or the walls between its starts and goals."""
    import dataclasses

    from swarm_sim.config import DroneConfig
    from swarm_sim.config.obstacles import ObstacleConfig
    from swarm_sim.task.obstacle_layouts import layout_obstacles

    if suite.obstacles == "none":
        return None
    cfg = dataclasses.replace(ObstacleConfig(), density=suite.obstacle_density)
    keep = DroneConfig().collision_radius + cfg.clearance
    return [layout_obstacles(suite.obstacles, s.starts, s.goals, s.seed, keep, cfg) for s in scns]


def flyers_of(suite: DensitySuite) -> list[tuple[str, str, str | None, bool]]:
    """(label, controller, policy path or None, shielded) of every flyer: learned policies first, then the classical
    controllers, then the shielded flyers again."""
    learned = [(Path(p).stem if Path(p).suffix else Path(p).name, registry.LEARNED, p, False) for p in suite.policies]
    plain = learned + [(c, c, None, False) for c in suite.controllers]
    return plain + [(label + SHIELD_SUFFIX, c, p, True) for label, c, p, _ in plain if label in suite.shielded]


def check_policies(suite: DensitySuite) -> None:
    """Load every learned policy of the suite (a UserError for one that is no checkpoint) before anything is created
    or flown: a bad one given last would otherwise stop the suite after the flights of the others."""
    from swarm_sim.learn import checkpoint
    from swarm_sim.learn.controllers import policy_file

    for p in suite.policies:
        blob = checkpoint.load(policy_file(p))
        registry.refuse_unsensed(registry.LEARNED, None if suite.obstacles == "none" else suite.obstacles, blob["swarm"])


def run_suite(suite: DensitySuite, progress: bool = True) -> tuple[list[dict[str, Any]], dict[str, float]]:
    """Every flight's row (flyer, airframe, scenario, robots, seed and the flight's numbers) and the wall time per
    flyer."""
    from tqdm import tqdm

    flyers = flyers_of(suite)
    rows, wall, flown = [], {}, {}  # flown: (size, scenario) -> (scenarios, obstacles), the same for every flyer
    total = len(flyers) * len(suite.airframes) * len(suite.robots) * len(suite.scenarios)
    with tqdm(total=total, disable=not progress, desc="flight groups", unit="group", dynamic_ncols=True) as bar:
        for label, controller, policy, shielded in flyers:
            t0 = time.perf_counter()
            for airframe in suite.airframes:
                for n in suite.robots:
                    for name in suite.scenarios:
                        interrupts.check()  # a SIGTERM whose raise was dropped stops the suite here
                        bar.set_postfix_str(f"{label} {airframe} {name} {n}")
                        if (n, name) not in flown:
                            scns = [scenario_of(name, n, s, suite.obstacles == "walls") for s in range(suite.seeds)]
                            flown[n, name] = scns, suite_obstacles(suite, scns)
                        flights = fly_group(*flown[n, name][:1], controller, policy, airframe, shielded, flown[n, name][1])
                        rows += [{"flyer": label, "airframe": airframe, "scenario": name, **f} for f in flights]
                        bar.update(1)
            wall[label] = round(time.perf_counter() - t0, 1)
    return rows, wall


def fly_group(
    scns: list, controller: str, policy: str | None, airframe: str = "nominal", shielded: bool = False, obstacles=None
) -> list[dict[str, Any]]:
    """Flights of one size on one airframe cell through the one flight program, each for its own episode_steps; one
    row per scenario; `obstacles` (one sim.obstacles.Obstacles per scenario) flies each among its own (velocity
    physics: the metrics score every touch)."""
    from swarm_sim.config import AirframeConfig, SwarmConfig
    from swarm_sim.config.scale import ScaleConfig
    from swarm_sim.learn import flights
    from swarm_sim.learn.controllers import flight_shield, load_controller, policy_key
    from swarm_sim.task.env import SwarmEnv
    from swarm_sim.task.formations import episode_steps
    from swarm_sim.task.scenarios import fixed_scenario_fn
    from swarm_sim.task.shield import ShieldConfig

    n = len(scns[0].starts)
    # the dense path and MJX at every size: the suite's largest swarm (1,024) is what the dense path serves exactly and
    # a GPU affords; the sparse path's capacity reruns belong to `fly` (apps/fly.py)
    dense = ScaleConfig(sparse_from=limits.MAX_ROBOTS + 1, linear_from=limits.MAX_ROBOTS + 1)
    dynamics, perturbed = AIRFRAMES[airframe]
    policy_of, params, swarm, _ = load_controller(controller, policy, SwarmConfig(), n, dynamics)
    policy_of = flights.shared(policy_key(controller, policy, SwarmConfig(), n, dynamics), lambda: policy_of)
    fn = fixed_scenario_fn(scns[0].starts, scns[0].goals, swarm.drone.dim, swarm.drone.altitude)
    shield = flight_shield(controller, policy, ShieldConfig() if shielded else None)  # a shield-trained policy: its own
    env = SwarmEnv(n, fn, swarm, scale=dense, airframe=AirframeConfig(**perturbed), shield=shield)
    # a flyer's groups of one size and airframe share one program, traced once: the layouts (and obstacles) are its
    # arguments, not part of it, as in apps/fly.py
    key = ("density", n, swarm, dense, env.airframe, shield, policy_of)
    program = flights.shared(key, lambda: flights.flights_fn(env, policy_of))
    steps = [episode_steps(s, swarm) for s in scns]
    among = None
    if obstacles is not None:
        from swarm_sim.sim.obstacles import stack_arrays
        from swarm_sim.task.obstacle_sensing import grid_config

        among = stack_arrays(obstacles, grid_config(swarm.sensing))  # one shape: the flights share one program
    numbers, _ = flights.fly_batch(
        program, params, [s.starts for s in scns], [s.goals for s in scns], steps,
        [s.seed for s in scns], swarm, obstacles=among,
    )  # fmt: skip
    counts = [{"obstacles": o.count} for o in obstacles] if obstacles is not None else [{}] * len(scns)
    flown = zip(scns, steps, numbers, counts, strict=True)
    dt = swarm.drone.control_dt
    return [flights.flight_summary(x, robots=n, seed=s.seed, steps=k, control_dt=dt, **c) for s, k, x, c in flown]
