"""Flag groups more than one subcommand shares, or that would crowd the parsers: the physics mode and the domain
randomisation of training. Config dataclasses only, so `swarm-sim --help` stays instant."""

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
