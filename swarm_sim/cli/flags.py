"""Flag groups more than one subcommand shares, or that would crowd the parsers: the physics mode and rate, the
airframe perturbations of a flight, obstacles and the multi-process flags. Config dataclasses only, so `swarm-sim
--help` stays instant."""

from __future__ import annotations

import dataclasses

from swarm_sim.cli import argtypes
from swarm_sim.cli.flag_table import Flag, add_flags, given, under
from swarm_sim.config import FORMATIONS, MAX_LATENCY, AirframeConfig
from swarm_sim.core import limits, registry
from swarm_sim.core.errors import UserError

FORMATION_HELP = f"{', '.join(FORMATIONS)}, or a .csv/.json file of x,y goal points"
robots_type = argtypes.int_at_least(1, limits.MAX_ROBOTS, limits.robots_memory)
"""A swarm size: 1 to limits.MAX_ROBOTS; a larger one names the memory it would need."""


def dynamics_help(what: str, tail: str) -> str:
    """The help of --dynamics velocity|quadrotor: `what` it sets, then `tail` (its default) in brackets."""
    return (
        f"{what}: velocity (velocity actuators, tau 0.135 s) or quadrotor (rigid body, rotor thrusts, onboard "
        f"controller) ({tail})"
    )


def add_dynamics_flag(parser, what: str, default: str | None) -> None:
    """--dynamics velocity|quadrotor (config.DYNAMICS) of a flight, scene or benchmark (train's is in its table)."""
    from swarm_sim.config import DYNAMICS

    tail = f"default {default}" if default else "default: the policy's own, velocity for goto and reactive"
    parser.add_argument("--dynamics", choices=DYNAMICS, default=default, help=dynamics_help(what, tail))


def add_physics_rate_flag(parser) -> None:
    """--physics-hz: the physics (and quadrotor onboard loops) rate; DroneConfig.at_rate."""
    from swarm_sim.config import DroneConfig
    from swarm_sim.core import limits

    d = DroneConfig()
    parser.add_argument(
        "--physics-hz",
        type=argtypes.int_in(round(1 / d.control_dt), limits.MAX_PHYSICS_HZ),
        default=None,
        metavar="HZ",
        help=f"physics rate in Hz, a multiple of the {1 / d.control_dt:g} Hz control rate; the quadrotor's onboard "
        f"loops run at it (default {d.physics_hz:g}; a Crazyflie's rate loop runs at 500)",
    )


def physics_rate_of(args):
    """The checked --physics-hz (None when not given): a whole multiple of the control rate."""
    from swarm_sim.config import DroneConfig

    if args.physics_hz is None:
        return None
    try:
        DroneConfig().at_rate(args.physics_hz)
    except ValueError as exc:
        raise UserError(f"--physics-hz: {exc}: use a multiple such as 500") from None
    return args.physics_hz


_AIRFRAME = "airframe (default: the physics mode's nominal response)"

AIRFRAME_FLAGS = (
    Flag(
        "--latency", "airframe.latency", "apply each command K control steps late", argtypes.int_in(0, MAX_LATENCY),
        metavar="K",
    ),
    Flag(
        "--lag", "airframe.lag", "velocity mode: the actuator's first-order time constant in s (default tau, 0.135)",
        argtypes.float_in(0.02, 2.0), metavar="S",
    ),
    Flag(
        "--damping", "airframe.damping",
        "add a second-order stage of this damping ratio to the command path (below 1 it overshoots)",
        argtypes.float_in(0.05, 5.0), metavar="Z",
    ),
    Flag(
        "--natural-frequency", "airframe.natural_frequency",
        "natural frequency of that stage in rad/s (default {default:g}; needs --damping)", argtypes.float_in(1.0, 100.0),
        metavar="W",
    ),
    Flag("--gain", "airframe.gain", "the airframe settles at G x the command", argtypes.float_in(0.1, 2.0), metavar="G"),
    Flag("--pos-noise", "airframe.position_noise", "observed position noise, std in m (<= 1)", argtypes.fraction, metavar="M"),
    Flag("--vel-noise", "airframe.velocity_noise", "observed velocity noise, std in m/s (<= 1)", argtypes.fraction, metavar="M"),
)  # fmt: skip
"""`fly`'s airframe perturbations (config.AirframeConfig, task/airframe.py), each a field of the flight's airframe."""


def add_airframe_flags(f) -> None:
    """A flight's airframe perturbations (AIRFRAME_FLAGS) and the safety layer."""
    groups = add_flags(f, [dataclasses.replace(flag, group=_AIRFRAME) for flag in AIRFRAME_FLAGS], {"airframe": AirframeConfig()})
    groups[_AIRFRAME].add_argument(
        "--shield",
        action="store_true",
        help="filter every command through the safety layer (a control barrier function over the nearest neighbours)",
    )
    groups[_AIRFRAME].add_argument(
        "--no-shield",
        action="store_true",
        help="fly a policy trained with the safety layer (train --shield; the default policy is) without it: the bare policy",
    )


def controller_of(args) -> str:
    """The registry name of fly's --controller; a UserError for --policy or --no-shield without a learned one."""
    controller = registry.check_controller(args.controller)
    if args.policy is not None and controller != registry.LEARNED:
        raise UserError(
            f"--policy is what --controller {registry.LEARNED} flies; {controller} has none: drop --policy, "
            f"or fly {registry.LEARNED}"
        )
    if args.no_shield and (args.shield or controller != registry.LEARNED):
        other = "--shield" if args.shield else f"--controller {controller}"
        raise UserError(f"--no-shield flies a shield-trained learned policy bare; {other} contradicts it: drop one of them")
    return controller


def airframe_of(args, dynamics: str | None) -> AirframeConfig:
    """The AirframeConfig of the flags given; a UserError for flags that do not go together."""
    chosen = under(given(args, AIRFRAME_FLAGS), "airframe")
    if "natural_frequency" in chosen and "damping" not in chosen:
        raise UserError("--natural-frequency sets the second-order stage of --damping: add --damping Z, or drop it")
    if "lag" in chosen and dynamics == "quadrotor":
        raise UserError("--lag sets the velocity actuator's time constant; the quadrotor has its own response: drop it")
    return AirframeConfig(**chosen)


def add_obstacle_flags(parser, note: str = "") -> None:
    """--obstacles none|forest|walls|FILE and --obstacle-density (config/obstacles.py); `note` ends --obstacles'
    help (where a command takes them only in some modes, `refuse_obstacles` refuses the rest)."""
    from swarm_sim.config.obstacles import MAX_OBSTACLE_DENSITY, ObstacleConfig

    later = f"; {note}" if note else ""
    parser.add_argument(
        "--obstacles",
        default="none",
        metavar="none|forest|walls|FILE",
        help="static obstacles: none, forest (random trees kept clear of starts and goals), walls (walls with doors "
        f"between the start and goal regions) or a .json/.csv file of circles, boxes and polygons (default none{later})",
    )
    parser.add_argument(
        "--obstacle-density",
        type=argtypes.float_in(0.0, MAX_OBSTACLE_DENSITY),
        default=None,
        metavar="F",
        help=f"share of the area a forest covers, 0 to {MAX_OBSTACLE_DENSITY:g} (default {ObstacleConfig().density:g})",
    )


def refuse_obstacles(args, command: str) -> None:
    """A UserError if a command that cannot fly among obstacles yet was given some."""
    if args.obstacles != "none" or args.obstacle_density is not None:
        raise UserError(
            f"{command} does not support obstacles yet (swarm-sim fly, train and eval --suite density do): drop "
            "--obstacles and --obstacle-density"
        )


def obstacles_of(args, starts, goals, drone):
    """The obstacles of --obstacles for a flight from `starts` to `goals` (the flight's --seed draws a forest), or
    None; a UserError for flags that do not go together or a layout that does not fit."""
    from swarm_sim.config.obstacles import ObstacleConfig
    from swarm_sim.task.obstacle_layouts import layout_obstacles

    if args.obstacle_density is not None and args.obstacles != "forest":
        raise UserError("--obstacle-density sets how much of the area a forest covers: add --obstacles forest, or drop it")
    cfg = ObstacleConfig()
    if args.obstacle_density is not None:
        cfg = dataclasses.replace(cfg, density=args.obstacle_density)
    return layout_obstacles(args.obstacles, starts, goals, args.seed, drone.collision_radius + cfg.clearance, cfg)


def add_process_flags(parser) -> None:
    """The multi-process flags of `train` and `eval` (learn/distributed.py)."""
    from swarm_sim.learn.distributed import DEFAULT_TIMEOUT_S

    parser.add_argument(
        "--coordinator",
        type=argtypes.address_or_auto,
        default=None,
        metavar="HOST:PORT",
        help="run as one of several processes (jax.distributed): process 0's address and a free port, the same in "
        "every process; 'auto' takes it and the two below from Slurm's srun or Open MPI's mpirun (docs/distributed.md)",
    )
    parser.add_argument("--num-processes", type=argtypes.int_at_least(1), default=None, help="processes in the run")
    parser.add_argument("--process-id", type=argtypes.int_at_least(0), default=None, help="this process, from 0")
    parser.add_argument(
        "--coordinator-timeout",
        type=argtypes.int_at_least(1),
        default=DEFAULT_TIMEOUT_S,
        metavar="S",
        help=f"seconds to wait for the coordinator and for every process to join (default {DEFAULT_TIMEOUT_S})",
    )


def process_request(args, devices: int | None = None):
    """The multi-process run the flags ask for (learn/distributed.py Request), or None for one process."""
    from swarm_sim.learn import distributed

    return distributed.request_of(
        args.coordinator, args.num_processes, args.process_id, args.coordinator_timeout, devices=devices
    )
