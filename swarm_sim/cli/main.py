"""The `swarm-sim` command line: a thin shell over the pure core.

User mistakes (bad flags, missing files, unwritable paths) print one line,
`swarm-sim: error: ...`, and exit with code 2; nothing is half-written. Heavy
imports (JAX, MuJoCo) happen inside the subcommands so `--help` is instant.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from swarm_sim import interrupts, limits, registry
from swarm_sim.cli import argtypes
from swarm_sim.cli.eval_flags import add_eval, eval_request
from swarm_sim.cli.flags import (
    add_airframe_flags,
    add_dynamics_flag,
    add_obstacle_flags,
    add_physics_rate_flag,
    airframe_of,
    controller_of,
    obstacles_of,
    physics_rate_of,
    refuse_obstacles,
)
from swarm_sim.cli.train import cmd_train
from swarm_sim.cli.train_flags import add_train
from swarm_sim.config import FORMATIONS, STARTS
from swarm_sim.errors import UserError

FORMATION_HELP = f"{', '.join(FORMATIONS)}, or a .csv/.json file of x,y goal points"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        self.exit(2, f"swarm-sim: error: {message} (see '{self.prog} --help')\n")


positive_float = argtypes.positive_float
robots_type = argtypes.int_at_least(1, limits.MAX_ROBOTS, limits.robots_memory)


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


def add_fly(sub) -> None:
    f = sub.add_parser("fly", help="fly a swarm into a formation and print its metrics")
    f.add_argument("--robots", type=robots_type, default=11, help="number of drones (default 11)")
    f.add_argument("--formation", default="arrowhead", help=f"goal formation: {FORMATION_HELP} (default arrowhead)")
    f.add_argument("--start", default="random", help=f"start layout: {', '.join(STARTS)} (default random)")
    f.add_argument(
        "--controller",
        default=registry.LEARNED,
        help="; ".join(f"{k}: {v}" for k, v in registry.CONTROLLERS.items())
        + f" (default {registry.LEARNED}; "
        + ", ".join(f"{old}: another name for {new}" for old, new in registry.CONTROLLER_ALIASES.items())
        + ")",
    )
    f.add_argument(
        "--policy",
        default=None,
        help=f"policy checkpoint or run folder (default policies/{registry.DEFAULT_POLICY_FILE}, for both --dynamics; "
        "the paper's GPG policy is policies/gcn_3robots.msgpack)",
    )
    f.add_argument("--seed", type=argtypes.seed, default=0, help="seed of the start layout (default 0)")
    f.add_argument(
        "--spacing",
        type=argtypes.positive_float_at_most(limits.MAX_COORDINATE_M),
        default=2.0,
        help="formation and start spacing in m (default 2)",
    )
    f.add_argument(
        "--distance",
        type=argtypes.finite_float,
        default=10.0,
        help="formation centre's distance from the start centre in m (default 10)",
    )
    f.add_argument(
        "--assign", default="optimal", help="goal assignment: optimal (shortest total path) or index (default optimal)"
    )
    f.add_argument(
        "--duration", type=positive_float, default=None, help="seconds to fly (default: 1.5 x longest path / v_max + 15 s)"
    )
    add_dynamics_flag(f, "physics to fly on", default=None)
    add_physics_rate_flag(f)
    add_airframe_flags(f)
    add_obstacle_flags(f)
    add_scale_flags(f)
    f.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of the summary")
    f.add_argument(
        "--record",
        nargs="?",
        const="",
        default=None,
        metavar="RRD",
        help="write a Rerun recording (default path: flight-<formation>-<robots>-seed<seed>.rrd)",
    )
    f.add_argument("--video", default=None, metavar="MP4|GIF", help="write a top-down animation of the flight (.mp4 or .gif)")
    f.add_argument(
        "--video-speed",
        type=argtypes.positive_float_at_most(1000.0),
        default=None,
        help="simulated seconds per second of --video (default 2)",
    )
    f.add_argument("--plot", default=None, metavar="PNG", help="write one figure of every path (.png, .svg or .pdf)")


def add_scale_flags(f) -> None:
    """fly's flags for large swarms: where the time goes, and one world over several devices."""
    f.add_argument("--verbose", action="store_true", help="also print where the time went, phase by phase (--json: phases_s)")
    f.add_argument(
        "--shard-robots", type=argtypes.int_at_least(1, 4096), default=None, metavar="DEVICES",
        help="split the world's robots over this many local devices (sparse flights, from 1,024 robots; default one)",
    )  # fmt: skip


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
    from swarm_sim.io_utils import ensure_writable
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


def cmd_fly(args) -> int:
    from swarm_sim.phases import Phases, phase_lines

    phases = Phases(log=verbose_log if args.verbose else None)
    try:
        return fly_command(args, phases)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM, `timeout`: a cut run still says where its time went
        if args.verbose:
            print("\n".join(["swarm-sim: phases until interrupted:", *phase_lines(phases.rounded())]), file=sys.stderr)
        raise


def verbose_log(line: str) -> None:
    """A line of `fly --verbose` on stderr as it happens, above the progress bar if one is drawn."""
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)


def fly_command(args, phases) -> int:
    from swarm_sim.phases import phase_lines

    with phases("imports"):
        from swarm_sim.io_utils import check_distinct, ensure_writable
        from swarm_sim.task.formations import build_scenario  # NumPy only: input mistakes are reported before JAX loads

    args.controller = controller_of(args)
    airframe, physics_hz = airframe_of(args, args.dynamics), physics_rate_of(args)
    if not airframe.nominal and (problem := limits.perturbed_flight_problem(args.robots)):
        raise UserError(f"{problem}: lower --robots or drop the airframe flags")
    record = None
    if args.record is not None:
        record = Path(args.record or f"flight-{Path(args.formation).stem}-{args.robots}-seed{args.seed}.rrd")
    check_distinct({"--record": record, "--video": args.video, "--plot": args.plot})
    if record is not None:
        ensure_writable(record)
    with phases("imports"):
        pictures = picture_outputs(args)
    with phases("scenario"):
        scn = build_scenario(
            args.robots, args.formation, args.start, args.seed, args.spacing, args.distance, args.assign, phases=phases
        )
    with phases("imports"):
        from swarm_sim.apps.fly import FlightRequest, fly
        from swarm_sim.config import DroneConfig
        from swarm_sim.task.obstacle_layouts import layout_obstacles  # noqa: F401  (obstacles_of's, timed here)
        from swarm_sim.task.shield import ShieldConfig
    with phases("scenario"):
        obstacles = obstacles_of(args, scn.starts, scn.goals, DroneConfig())

    request = FlightRequest(
        controller=args.controller, policy=args.policy, dynamics=args.dynamics, airframe=airframe,
        shield=ShieldConfig() if args.shield else None, policy_shield=not args.no_shield, physics_hz=physics_hz,
        duration=args.duration,
        keep_trajectory=record is not None or bool(pictures), progress=not args.json, obstacles=obstacles,
        shard_robots=args.shard_robots,
    )  # fmt: skip
    summary, traj = fly(scn, request, phases)
    if record is not None:
        with phases("imports"):
            from swarm_sim.apps.record import write_flight
        with phases("recording"):
            write_flight(record, traj, summary)
        summary["recording"] = str(record)
    for key, write in pictures.items():
        summary[key] = str(phases.call(key, write, traj, summary))
    summary["phases_s"] = phases.rounded()
    if args.json:
        print(json.dumps(json_safe(summary), allow_nan=False))
    else:
        print("\n".join([format_summary(summary), *(["  phases:"] + phase_lines(summary["phases_s"]) if args.verbose else [])]))
    return 0


def picture_outputs(args) -> dict:
    """{"video" | "plot": write(traj, summary) -> path} for the pictures asked for, each path checked (format, and a
    real write beside it) before anything flies."""
    import dataclasses

    from swarm_sim.apps.paths_plot import check_plot_path, write_paths_plot
    from swarm_sim.apps.video import VideoConfig, check_video_path, write_video
    from swarm_sim.io_utils import ensure_writable

    out = {}
    if args.video is not None:
        video = ensure_writable(check_video_path(args.video))
        cfg = VideoConfig() if args.video_speed is None else dataclasses.replace(VideoConfig(), speed=args.video_speed)
        out["video"] = lambda traj, summary: write_video(video, traj, summary, cfg, progress=not args.json)
    elif args.video_speed is not None:
        raise UserError("--video-speed sets the speed of --video: add --video flight.mp4")
    if args.plot is not None:
        plot = ensure_writable(check_plot_path(args.plot))
        out["plot"] = lambda traj, summary: write_paths_plot(plot, traj, summary)
    return out


def json_safe(obj):
    """`obj` with every non-finite float as None: --json output is strict JSON, which has no NaN or Infinity."""
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return None if isinstance(obj, float) and not math.isfinite(obj) else obj


def format_summary(s: dict) -> str:
    ttf = "never" if s["time_to_formation_s"] is None else f"{s['time_to_formation_s']:.1f} s"
    sep = "n/a" if s["min_separation_m"] is None else f"{s['min_separation_m']:.2f} m"
    lines = [
        f"{s['robots']} robots, {s['formation']} from {s['start']} start, controller {s['controller']} on {s['dynamics']} "
        f"dynamics (seed {s['seed']})",
        f"  success:            {'yes' if s['success'] else 'no'}",
        f"  robots at goal:     {s['robots_at_goal']} / {s['robots']}",
        f"  collisions:         {s['collisions']} pairs",
        *(
            [f"  obstacle hits:      {s['obstacle_collisions']} robots touched one of {obstacle_count(s['obstacles'])}"]
            if "obstacles" in s
            else []
        ),
        f"  min separation:     {sep}",
        f"  time to formation:  {ttf}",
        f"  mean goal error:    {s['mean_dist_m']:.3f} m at the end",
        f"  flew {s['sim_time_s']:.1f} s simulated in {s['wall_s']:.1f} s wall (policy: {s['policy']})",
    ]
    if "airframe" in s:
        from swarm_sim.config import AirframeConfig, to_dict

        nominal = to_dict(AirframeConfig())
        changed = {k: v for k, v in s["airframe"].items() if v != nominal[k]}
        lines.insert(1, "  airframe:           " + ", ".join(f"{k.replace('_', ' ')} {v:g}" for k, v in changed.items()))
    if "shield" in s:
        sh = s["shield"]
        lines.insert(1, f"  shield:             on (margin {sh['margin']:g} m over {sh['neighbours']} neighbours)")
    if "recording" in s:
        lines.append(f"  recording:          {s['recording']}  (open with: swarm-sim view {s['recording']})")
    lines += [f"  {key + ':':<20}{s[key]}" for key in ("video", "plot") if key in s]
    return "\n".join(lines)


def obstacle_count(described: dict) -> str:
    """'12 obstacles (forest)' from a flight summary's `obstacles`."""
    count = sum(described[k] for k in ("circles", "boxes", "polygons"))
    return f"{count} obstacles ({described['source']})"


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
