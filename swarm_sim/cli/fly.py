"""`swarm-sim fly`: its flags, the flight request they make, and the summary it prints (or its --json object).

Input mistakes are reported before JAX loads; the flight itself is apps/fly.py's.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from swarm_sim.cli import argtypes
from swarm_sim.cli.flags import (
    FORMATION_HELP,
    add_airframe_flags,
    add_dynamics_flag,
    add_obstacle_flags,
    add_physics_rate_flag,
    airframe_of,
    controller_of,
    obstacles_of,
    physics_rate_of,
    robots_type,
)
from swarm_sim.config import STARTS
from swarm_sim.core import limits, registry
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import json_safe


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
        "--duration",
        type=argtypes.positive_float,
        default=None,
        help="seconds to fly (default: 1.5 x longest path / v_max + 15 s)",
    )
    add_dynamics_flag(f, "physics to fly on", default=None)
    add_physics_rate_flag(f)
    add_airframe_flags(f)
    add_obstacle_flags(f)
    add_scale_flags(f)
    add_output_flags(f)


def add_output_flags(f) -> None:
    """What fly writes besides its summary: JSON instead, a Rerun recording, a video, a plot of the paths."""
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


def cmd_fly(args) -> int:
    from swarm_sim.core.phases import Phases, phase_lines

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
    from swarm_sim.core.phases import phase_lines

    with phases("imports"):
        from swarm_sim.core.io_utils import check_distinct, ensure_writable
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
    from swarm_sim.core.io_utils import ensure_writable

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
