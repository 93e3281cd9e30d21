"""Flag groups more than one subcommand shares, or that would crowd the parsers: the physics mode, the airframe
perturbations of a flight and the domain randomisation of training. Config dataclasses only, so `swarm-sim --help`
stays instant."""

from __future__ import annotations

from swarm_sim import argtypes


def add_dynamics_flag(parser, what: str, default: str | None, shown_default: str | None = None) -> None:
    """--dynamics velocity|quadrotor (config.DYNAMICS); `shown_default` is the help's text when default is None."""
    from swarm_sim.config import DYNAMICS

    tail = f"default {default}" if default else shown_default or "default: the policy's own, velocity for goto and reactive"
    parser.add_argument(
        "--dynamics",
        choices=DYNAMICS,
        default=default,
        help=f"{what}: velocity (velocity actuators, tau 0.135 s) or quadrotor (rigid body, rotor thrusts, onboard "
        f"controller) ({tail})",
    )


def add_physics_rate_flag(parser) -> None:
    """--physics-hz: the physics (and quadrotor onboard loops) rate; DroneConfig.at_rate."""
    from swarm_sim import limits
    from swarm_sim.config import DroneConfig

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
    from swarm_sim.errors import UserError

    if args.physics_hz is None:
        return None
    try:
        DroneConfig().at_rate(args.physics_hz)
    except ValueError as exc:
        raise UserError(f"--physics-hz: {exc}: use a multiple such as 500") from None
    return args.physics_hz


def add_randomisation_flags(t) -> None:
    """Domain randomisation of the training worlds (config.RandomisationConfig; evaluations never randomise). Each
    defaults to None, so `train --resume` can tell a given flag from a default one."""
    below_one = argtypes.float_in(0.0, 1.0, include_high=False)
    g = t.add_argument_group("domain randomisation (training worlds only; default: none)")
    g.add_argument("--randomise-mass", type=below_one, metavar="F", help="true mass x U(1-F, 1+F) per world")
    g.add_argument(
        "--randomise-tau",
        type=below_one,
        metavar="F",
        help="actuator time constant (velocity: tau; quadrotor: motor lag) x U(1-F, 1+F) per world",
    )
    g.add_argument("--latency", type=argtypes.int_in(0, 2), metavar="L", help="command latency of 0..L control steps (L <= 2)")
    g.add_argument("--pos-noise", type=argtypes.fraction, metavar="M", help="observed position noise, std in m (<= 1)")
    g.add_argument("--vel-noise", type=argtypes.fraction, metavar="M", help="observed velocity noise, std in m/s (<= 1)")
    g.add_argument(
        "--randomise-lag",
        type=argtypes.float_range(0.02, 2.0),
        metavar="LO,HI",
        help="velocity mode: the actuator's time constant in s, uniform per world (instead of --randomise-tau)",
    )
    g.add_argument(
        "--randomise-gain", type=argtypes.float_range(0.1, 2.0), metavar="LO,HI", help="steady-state gain, uniform per world"
    )
    g.add_argument(
        "--second-order-share",
        type=argtypes.fraction,
        metavar="F",
        help="share of the worlds with a second-order stage on the command (damping 0.5-1, 8-20 rad/s)",
    )
    g.add_argument(
        "--quadrotor-share",
        type=argtypes.fraction,
        metavar="F",
        help="share of the worlds flown on the rigid-body quadrotor (gppo, velocity-mode runs)",
    )


AIRFRAME_FLAGS = {  # flag dest -> AirframeConfig field
    "latency": "latency",
    "lag": "lag",
    "damping": "damping",
    "natural_frequency": "natural_frequency",
    "gain": "gain",
    "pos_noise": "position_noise",
    "vel_noise": "velocity_noise",
}


def add_airframe_flags(f) -> None:
    """A flight's airframe perturbations (config.AirframeConfig, task/airframe.py) and the safety layer."""
    from swarm_sim.config import MAX_LATENCY, AirframeConfig

    a = AirframeConfig()
    g = f.add_argument_group("airframe (default: the physics mode's nominal response)")
    g.add_argument("--latency", type=argtypes.int_in(0, MAX_LATENCY), metavar="K", help="apply each command K control steps late")
    g.add_argument(
        "--lag",
        type=argtypes.float_in(0.02, 2.0),
        metavar="S",
        help="velocity mode: the actuator's first-order time constant in s (default tau, 0.135)",
    )
    g.add_argument(
        "--damping",
        type=argtypes.float_in(0.05, 5.0),
        metavar="Z",
        help="add a second-order stage of this damping ratio to the command path (below 1 it overshoots)",
    )
    g.add_argument(
        "--natural-frequency",
        type=argtypes.float_in(1.0, 100.0),
        metavar="W",
        help=f"natural frequency of that stage in rad/s (default {a.natural_frequency:g}; needs --damping)",
    )
    g.add_argument("--gain", type=argtypes.float_in(0.1, 2.0), metavar="G", help="the airframe settles at G x the command")
    g.add_argument("--pos-noise", type=argtypes.fraction, metavar="M", help="observed position noise, std in m (<= 1)")
    g.add_argument("--vel-noise", type=argtypes.fraction, metavar="M", help="observed velocity noise, std in m/s (<= 1)")
    g.add_argument(
        "--shield",
        action="store_true",
        help="filter every command through the safety layer (a control barrier function over the nearest neighbours)",
    )


def airframe_of(args, dynamics: str | None):
    """The AirframeConfig of the flags given; a UserError for flags that do not go together."""
    from swarm_sim.config import AirframeConfig
    from swarm_sim.errors import UserError

    given = {field: getattr(args, dest) for dest, field in AIRFRAME_FLAGS.items() if getattr(args, dest) is not None}
    if "natural_frequency" in given and "damping" not in given:
        raise UserError("--natural-frequency sets the second-order stage of --damping: add --damping Z, or drop it")
    if "lag" in given and dynamics == "quadrotor":
        raise UserError("--lag sets the velocity actuator's time constant; the quadrotor has its own response: drop it")
    return AirframeConfig(**given)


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
    from swarm_sim.errors import UserError

    if args.obstacles != "none" or args.obstacle_density is not None:
        raise UserError(
            f"{command} does not support obstacles yet (swarm-sim fly, train and eval --suite density do): drop "
            "--obstacles and --obstacle-density"
        )


def obstacles_of(args, starts, goals, drone):
    """The obstacles of --obstacles for a flight from `starts` to `goals` (the flight's --seed draws a forest), or
    None; a UserError for flags that do not go together or a layout that does not fit."""
    import dataclasses

    from swarm_sim.config.obstacles import ObstacleConfig
    from swarm_sim.errors import UserError
    from swarm_sim.task.obstacle_layouts import layout_obstacles

    if args.obstacle_density is not None and args.obstacles != "forest":
        raise UserError("--obstacle-density sets how much of the area a forest covers: add --obstacles forest, or drop it")
    cfg = ObstacleConfig()
    if args.obstacle_density is not None:
        cfg = dataclasses.replace(cfg, density=args.obstacle_density)
    return layout_obstacles(args.obstacles, starts, goals, args.seed, drone.collision_radius + cfg.clearance, cfg)
