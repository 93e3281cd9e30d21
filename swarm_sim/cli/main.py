"""The `swarm-sim` command line: a thin shell over the pure core.

User mistakes (bad flags, missing files, unwritable paths) print one line,
`swarm-sim: error: ...`, and exit with code 2; nothing is half-written. Heavy
imports (JAX, MuJoCo) happen inside the subcommands so `--help` is instant.
"""

from __future__ import annotations

import argparse
import json
import sys

from swarm_sim.cli import argtypes
from swarm_sim.cli.eval_flags import add_eval, eval_request
from swarm_sim.cli.flags import (
    add_dynamics_flag,
    add_obstacle_flags,
    add_physics_rate_flag,
    obstacles_of,
    physics_rate_of,
    refuse_obstacles,
    robots_type,
)
from swarm_sim.cli.fly import add_fly, cmd_fly
from swarm_sim.cli.train import cmd_train
from swarm_sim.cli.train_flags import add_train
from swarm_sim.core import interrupts, limits
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import json_safe


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        self.exit(2, f"swarm-sim: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:

    p = _Parser(prog="swarm-sim", description="MuJoCo/MJX drone swarms with graph policy gradients.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    for add in (add_scene, add_fly, add_train, add_bench, add_eval, add_view):
        add(sub)
    return p


def add_scene(sub) -> None:
    s = sub.add_parser("scene", help="write the MJCF scene of an N-drone swarm (mesh beside it)")
    s.add_argument("--robots", type=robots_type, default=11, help="number of drones (default 11)")
    s.add_argument("-o", "--output", default="scene.xml", help="output .xml path (default scene.xml)")
    s.add_argument("--3d", dest="three_d", action="store_true", help="3-D mode: actuate x, y and z (default planar)")
    add_dynamics_flag(s, "physics of the scene", default="velocity")
    add_obstacle_flags(s)
    s.add_argument(
        "--seed",
        type=argtypes.seed,
        default=0,
        help="with --obstacles: the seed of `fly`'s default flight the obstacles are laid out for, drones at its starts",
    )


def add_bench(sub) -> None:
    b = sub.add_parser("bench", help="measure simulation throughput (robot-steps/s) of MJX and MuJoCo C")
    robots = argtypes.int_list(1, limits.MAX_ROBOTS)
    b.add_argument("--robots", type=robots, default=(3, 11, 101, 1001), help="swarm sizes (default 3,11,101,1001)")
    worlds = argtypes.int_list(1, limits.MAX_WORLDS)
    b.add_argument(
        "--worlds", type=worlds, default=None, help="world counts (default: sized so each batch holds about 1K-64K robots)"
    )
    steps = argtypes.int_at_least(1, limits.MAX_STEPS)
    b.add_argument("--steps", type=steps, default=100, help="physics steps per measurement (default 100)")
    b.add_argument(
        "--engines", default="mjx,mujoco-c", help="comma-separated: mjx (per-drone blocks), mjx-swarm (whole MJCF), mujoco-c"
    )
    add_dynamics_flag(b, "physics to measure", default="velocity")
    add_physics_rate_flag(b)
    b.add_argument("--json", action="store_true", help="print a JSON list of rows instead of a table")


def add_view(sub) -> None:
    v = sub.add_parser("view", help="open Rerun recordings in the viewer")
    v.add_argument(
        "recording", nargs="+",
        help="one or more .rrd files written by fly or train, opened together (e.g. RUN/training.rrd RUN/recordings/*.rrd)",
    )  # fmt: skip
    v.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 and print its URL (no browser)")
    v.add_argument(
        "--port", type=argtypes.port, default=None, help="web viewer's HTTP port (default 9090, or a free one if taken)"
    )
    v.add_argument(
        "--grpc-port", type=argtypes.port, default=None, help="port the viewer streams the recording from (default: a free one)"
    )
    v.add_argument("--open-browser", action="store_true", help="with --web: also open it in a browser on this machine")


def main(argv: list[str] | None = None) -> int:
    interrupts.install()  # SIGTERM from here on is handled like Ctrl-C
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args) or 0
    except UserError as exc:
        print(f"swarm-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("swarm-sim: interrupted", file=sys.stderr)
        return interrupts.exit_code(exc)
    except Exception as exc:
        if not out_of_memory(exc):
            raise
        print(f"swarm-sim: error: out of memory ({type(exc).__name__}): lower --robots, --worlds or --duration", file=sys.stderr)
        return 2


def out_of_memory(exc: Exception) -> bool:
    """NumPy's MemoryError or XLA's RESOURCE_EXHAUSTED: a size the machine cannot hold (limits.py bounds the absurd ones)."""
    return isinstance(exc, MemoryError) or "RESOURCE_EXHAUSTED" in str(exc)[:2000]


def cmd_scene(args) -> int:
    from swarm_sim.config import DroneConfig
    from swarm_sim.core.io_utils import ensure_writable
    from swarm_sim.sim.scene import write_scene

    out = ensure_writable(args.output)
    if out.suffix.lower() != ".xml":
        raise UserError(f"scene output {out} must end in .xml")
    drone, obstacles, home = DroneConfig(planar=not args.three_d), None, None
    if args.obstacles != "none" or args.obstacle_density is not None:
        from swarm_sim.task.formations import build_scenario

        scn = build_scenario(args.robots, seed=args.seed)  # fly's default flight: its obstacles, drones at its starts
        obstacles, home = obstacles_of(args, scn.starts, scn.goals, drone), scn.starts
    write_scene(out, args.robots, drone, dynamics=args.dynamics, obstacles=obstacles, home=home)
    among = f", {obstacles.count} obstacles ({obstacles.source})" if obstacles is not None else ""
    print(f"wrote {out} ({args.robots} quadrotors, {args.dynamics} dynamics{among}) and {out.parent / 'quadrotor.stl'}")
    return 0


def cmd_bench(args) -> int:
    for robots in args.robots:
        for worlds in args.worlds or ():
            if problem := limits.bench_size_problem(robots, worlds, args.steps):
                raise UserError(f"benchmark too large: {problem}; lower --worlds, --robots or --steps")
    hz = physics_rate_of(args)
    from swarm_sim.apps.bench import format_table, run_bench
    from swarm_sim.config import DroneConfig, SwarmConfig

    engines = tuple(e.strip() for e in args.engines.split(","))
    drone = DroneConfig() if hz is None else DroneConfig().at_rate(hz)
    swarm = SwarmConfig(dynamics=args.dynamics, drone=drone)
    rows = run_bench(args.robots, args.worlds, args.steps, engines, swarm, progress=not args.json)
    print(json.dumps(json_safe(rows), allow_nan=False) if args.json else format_table(rows))
    return 0


def cmd_view(args) -> int:
    from swarm_sim.apps.viewer import view

    if not args.web and (args.port is not None or args.open_browser):
        raise UserError("--port and --open-browser are for the web viewer: add --web (the native viewer needs neither)")
    if args.port is not None and args.port == args.grpc_port:
        raise UserError(
            f"--port and --grpc-port are both {args.port}: the web viewer and the recording's stream need two ports; "
            "give two different ones, or leave one out"
        )

    return view(args.recording, web=args.web, port=args.port, grpc_port=args.grpc_port, open_browser=args.open_browser)


def cmd_eval(args) -> int:
    if args.suite != "density":  # the density suite flies among obstacles (experiments/density.py)
        refuse_obstacles(args, f"eval --suite {args.suite}")
    request = eval_request(args)
    from swarm_sim.experiments.command import run_eval

    return run_eval(request)


COMMANDS = {"scene": cmd_scene, "fly": cmd_fly, "train": cmd_train, "bench": cmd_bench, "eval": cmd_eval, "view": cmd_view}


if __name__ == "__main__":
    sys.exit(main())
