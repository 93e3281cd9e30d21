"""Flag groups more than one subcommand shares, or that would crowd main.py: the graph rule, the physics mode and
the domain randomisation of training. Config dataclasses only, so `swarm-sim --help` stays instant."""

from __future__ import annotations

from swarm_sim import argtypes


def add_dynamics_flag(parser, what: str, default: str | None) -> None:
    """--dynamics velocity|quadrotor (config.DYNAMICS)."""
    from swarm_sim.config import DYNAMICS

    tail = f"default {default}" if default else "default: the policy's own, velocity for goto and reactive"
    parser.add_argument(
        "--dynamics",
        choices=DYNAMICS,
        default=default,
        help=f"{what}: velocity (velocity actuators, tau 0.135 s) or quadrotor (rigid body, rotor thrusts, onboard "
        f"controller) ({tail})",
    )


def add_graph_flags(t) -> None:
    from swarm_sim.config import GraphConfig

    gc = GraphConfig()
    t.add_argument("--graph", choices=("knn", "radius"), default=gc.kind, help=f"graph rule (default {gc.kind})")
    positive_int = argtypes.int_at_least(1)
    t.add_argument("--k", type=positive_int, default=gc.k, help=f"neighbours per robot for --graph knn (default {gc.k})")
    t.add_argument(
        "--radius",
        type=argtypes.positive_float,
        default=gc.radius,
        help=f"connection radius in m for --graph radius (default {gc.radius})",
    )
    t.add_argument(
        "--shift",
        choices=("laplacian", "adjacency", "random_walk"),
        default=gc.shift,
        help=f"graph shift operator S (default {gc.shift}: I - D^-1/2 A D^-1/2)",
    )


def add_randomisation_flags(t) -> None:
    """Domain randomisation of the training worlds (config.RandomisationConfig; evaluations never randomise)."""
    below_one = argtypes.float_in(0.0, 1.0, include_high=False)
    g = t.add_argument_group("domain randomisation (training worlds only; default: none)")
    g.add_argument("--randomise-mass", type=below_one, default=0.0, metavar="F", help="true mass x U(1-F, 1+F) per world")
    g.add_argument(
        "--randomise-tau",
        type=below_one,
        default=0.0,
        metavar="F",
        help="actuator time constant (velocity: tau; quadrotor: motor lag) x U(1-F, 1+F) per world",
    )
    g.add_argument(
        "--latency", type=argtypes.int_in(0, 2), default=0, metavar="L", help="command latency of 0..L control steps (L <= 2)"
    )
    g.add_argument(
        "--pos-noise", type=argtypes.fraction, default=0.0, metavar="M", help="observed position noise, std in m (<= 1)"
    )
    g.add_argument(
        "--vel-noise", type=argtypes.fraction, default=0.0, metavar="M", help="observed velocity noise, std in m/s (<= 1)"
    )
