"""The `swarm-sim` command line: a thin shell over the pure core.

User mistakes (bad flags, missing files, unwritable paths) print one line,
`swarm-sim: error: ...`, and exit with code 2; nothing is half-written. Heavy
imports (JAX, MuJoCo) happen inside the subcommands so `--help` is instant.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from swarm_sim import argtypes, registry
from swarm_sim.errors import UserError
from swarm_sim.learn import distributed

FORMATION_HELP = "line, arrowhead, circle, figure8, grid, swap, or a .csv/.json file of x,y goal points"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2, no usage dump
        self.exit(2, f"swarm-sim: error: {message} (see '{self.prog} --help')\n")


positive_int = argtypes.int_at_least(1)
positive_float = argtypes.positive_float
int_list = argtypes.int_list(1)


def build_parser() -> argparse.ArgumentParser:

    p = _Parser(prog="swarm-sim", description="MuJoCo/MJX drone swarms with graph policy gradients.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser, metavar="COMMAND")

    for add in (add_scene, add_fly, add_train, add_bench, add_eval, add_view):
        add(sub)
    return p


def add_scene(sub) -> None:
    s = sub.add_parser("scene", help="write the MJCF scene of an N-drone swarm (mesh beside it)")
    s.add_argument("--robots", type=positive_int, default=11, help="number of drones (default 11)")
    s.add_argument("-o", "--output", default="scene.xml", help="output .xml path (default scene.xml)")
    s.add_argument("--3d", dest="three_d", action="store_true", help="3-D mode: actuate x, y and z (default planar)")


def add_fly(sub) -> None:
    f = sub.add_parser("fly", help="fly a swarm into a formation and print its metrics")
    f.add_argument("--robots", type=positive_int, default=11, help="number of drones (default 11)")
    f.add_argument("--formation", default="arrowhead", help=f"goal formation: {FORMATION_HELP} (default arrowhead)")
    f.add_argument("--start", default="random", help="start layout: random, line or circle (default random)")
    f.add_argument(
        "--controller",
        default="gcn",
        help="; ".join(f"{k}: {v}" for k, v in registry.CONTROLLERS.items()) + " (default gcn)",
    )
    f.add_argument(
        "--policy", default=None, help="policy checkpoint or run folder (default: the shipped policies/gcn_3robots.msgpack)"
    )
    f.add_argument("--seed", type=argtypes.seed, default=0, help="seed of the start layout (default 0)")
    f.add_argument("--spacing", type=positive_float, default=2.0, help="formation and start spacing in m (default 2)")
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
    f.add_argument("--json", action="store_true", help="print one JSON object on stdout instead of the summary")
    f.add_argument(
        "--record",
        nargs="?",
        const="",
        default=None,
        metavar="RRD",
        help="write a Rerun recording (default path: flight-<formation>-<robots>-seed<seed>.rrd)",
    )


def add_train(sub) -> None:
    from swarm_sim.config import PolicyConfig, TrainConfig

    t = sub.add_parser("train", help="train a policy (GPG by default; --algo for the baselines)")
    tc, pc = TrainConfig(), PolicyConfig()
    t.add_argument(
        "--algo",
        default="gpg",
        help="; ".join(f"{a.name}: {a.description}" for a in registry.ALGORITHMS.values()) + " (default gpg)",
    )
    t.add_argument("--robots", type=positive_int, default=tc.robots, help=f"robots per world (default {tc.robots})")
    t.add_argument("--hops", type=positive_int, default=pc.hops, help=f"K, taps per graph filter (default {pc.hops})")
    t.add_argument(
        "--hidden",
        type=int_list,
        default=pc.hidden,
        help=f"hidden layer widths, comma-separated (default {','.join(map(str, pc.hidden))})",
    )
    t.add_argument(
        "--init-log-std",
        type=argtypes.finite_float,
        default=pc.init_log_std,
        help=f"initial log std of the Gaussian head (default {pc.init_log_std}; -1.5 trains 5+ robots)",
    )
    t.add_argument("--worlds", type=positive_int, default=tc.worlds, help=f"MJX worlds per update (default {tc.worlds})")
    t.add_argument("--updates", type=positive_int, default=tc.updates, help=f"total policy updates (default {tc.updates})")
    t.add_argument("--horizon", type=positive_int, default=tc.horizon, help=f"control steps per episode (default {tc.horizon})")
    t.add_argument("--lr", type=positive_float, default=tc.lr, help=f"Adam learning rate (default {tc.lr})")
    t.add_argument("--seed", type=argtypes.seed, default=tc.seed, help=f"training seed (default {tc.seed})")
    t.add_argument(
        "--eval-every", type=positive_int, default=tc.eval_every, help=f"updates between evaluations (default {tc.eval_every})"
    )
    t.add_argument(
        "--eval-episodes",
        type=positive_int,
        default=tc.eval_episodes,
        help=f"episodes per evaluation (default {tc.eval_episodes})",
    )
    t.add_argument(
        "--swap-fraction",
        type=argtypes.fraction,
        default=tc.swap_fraction,
        help=f"share of training worlds that are antipodal swaps (default {tc.swap_fraction})",
    )
    t.add_argument(
        "--static-graph",
        action="store_true",
        help="keep each world's first graph while training (the paper's choice; default: rebuilt every step)",
    )
    add_graph_flags(t)
    t.add_argument("--out", default=None, help="run folder (default runs/gcn-<robots>robots-k<hops>-seed<seed>)")
    t.add_argument("--resume", default=None, metavar="RUN", help="continue the run in this folder up to --updates")
    t.add_argument("--no-record", action="store_true", help="do not write Rerun recordings of evaluation rollouts")
    t.add_argument("--devices", type=positive_int, default=None, help="devices to split the worlds over (default: all visible)")
    distributed.add_arguments(t)


def add_graph_flags(t) -> None:
    from swarm_sim.config import GraphConfig

    gc = GraphConfig()
    t.add_argument("--graph", choices=("knn", "radius"), default=gc.kind, help=f"graph rule (default {gc.kind})")
    t.add_argument("--k", type=positive_int, default=gc.k, help=f"neighbours per robot for --graph knn (default {gc.k})")
    t.add_argument(
        "--radius",
        type=positive_float,
        default=gc.radius,
        help=f"connection radius in m for --graph radius (default {gc.radius})",
    )
    t.add_argument(
        "--shift",
        choices=("laplacian", "adjacency", "random_walk"),
        default=gc.shift,
        help=f"graph shift operator S (default {gc.shift}: I - D^-1/2 A D^-1/2)",
    )


def add_bench(sub) -> None:
    b = sub.add_parser("bench", help="measure simulation throughput (robot-steps/s) of MJX and MuJoCo C")
    b.add_argument("--robots", type=int_list, default=(3, 11, 101, 1001), help="swarm sizes (default 3,11,101,1001)")
    b.add_argument(
        "--worlds", type=int_list, default=None, help="world counts (default: sized so each batch holds about 1K-64K robots)"
    )
    b.add_argument("--steps", type=positive_int, default=100, help="physics steps per measurement (default 100)")
    b.add_argument(
        "--engines", default="mjx,mujoco-c", help="comma-separated: mjx (per-drone blocks), mjx-swarm (whole MJCF), mujoco-c"
    )
    b.add_argument("--json", action="store_true", help="print a JSON list of rows instead of a table")


def add_eval(sub) -> None:
    e = sub.add_parser("eval", help="run the experiment matrix (training curves, transfer, baselines) into a report")
    from swarm_sim.experiments.command import add_eval_arguments

    add_eval_arguments(e)


def add_view(sub) -> None:
    v = sub.add_parser("view", help="open a Rerun recording in the viewer")
    v.add_argument("recording", help="a .rrd file written by fly or train")
    v.add_argument("--web", action="store_true", help="serve the web viewer on 127.0.0.1 and print its URL")
    v.add_argument("--port", type=argtypes.port, default=9090, help="web viewer port (default 9090)")


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args) or 0
    except UserError as exc:
        print(f"swarm-sim: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("swarm-sim: interrupted", file=sys.stderr)
        return 130


def cmd_scene(args) -> int:
    from swarm_sim.config import DroneConfig
    from swarm_sim.io_utils import ensure_writable
    from swarm_sim.sim.scene import write_scene

    out = ensure_writable(args.output)
    if out.suffix.lower() != ".xml":
        raise UserError(f"scene output {out} must end in .xml")
    write_scene(out, args.robots, DroneConfig(planar=not args.three_d))
    print(f"wrote {out} ({args.robots} quadrotors) and {out.parent / 'quadrotor.stl'}")
    return 0


def cmd_fly(args) -> int:
    from swarm_sim.apps.fly import build_scenario, fly
    from swarm_sim.io_utils import ensure_writable

    record = None
    if args.record is not None:
        record = Path(args.record or f"flight-{Path(args.formation).stem}-{args.robots}-seed{args.seed}.rrd")
        ensure_writable(record)
    scn = build_scenario(args.robots, args.formation, args.start, args.seed, args.spacing, args.distance, args.assign)
    summary, traj = fly(scn, args.controller, args.policy, duration=args.duration, keep_trajectory=record is not None)
    if record is not None:
        from swarm_sim.apps.record import write_flight

        write_flight(record, traj, summary)
        summary["recording"] = str(record)
    if args.json:
        print(json.dumps(summary))
    else:
        print(format_summary(summary))
    return 0


def format_summary(s: dict) -> str:
    ttf = "never" if s["time_to_formation_s"] is None else f"{s['time_to_formation_s']:.1f} s"
    sep = "n/a" if s["min_separation_m"] is None else f"{s['min_separation_m']:.2f} m"
    lines = [
        f"{s['robots']} robots, {s['formation']} from {s['start']} start, controller {s['controller']} (seed {s['seed']})",
        f"  success:            {'yes' if s['success'] else 'no'}",
        f"  robots at goal:     {s['robots_at_goal']} / {s['robots']}",
        f"  collisions:         {s['collisions']} pairs",
        f"  min separation:     {sep}",
        f"  time to formation:  {ttf}",
        f"  flew {s['sim_time_s']:.1f} s simulated in {s['wall_s']:.1f} s wall (policy: {s['policy']})",
    ]
    if "recording" in s:
        lines.append(f"  recording:          {s['recording']}  (open with: swarm-sim view {s['recording']})")
    return "\n".join(lines)


def cmd_train(args) -> int:
    from swarm_sim.apps.training import build_agent, run_settings, train_run

    processes = distributed.start(args)  # one process, or join the others: before anything touches a device

    def prepare():
        algo, tc, pc, swarm, agent_cfg, run = train_settings(args, processes.writer)
        return build_agent(algo, tc, pc, swarm, agent_cfg, args.devices), run

    agent, run = distributed.agreed(processes, prepare, lambda built: run_settings(*built, bool(args.resume)))
    algo, tc = agent.algorithm, agent.train_cfg
    try:
        result = train_run(run, agent, resume=bool(args.resume), record=not args.no_record, writer=processes.writer)
    except KeyboardInterrupt:
        if processes.writer:
            print(
                f"swarm-sim: interrupted; checkpoint saved in {run}; continue with: swarm-sim train --resume {run}",
                file=sys.stderr,
            )
        return 130
    if not processes.writer:
        return 0  # process 0 reports
    best = result["best"] or {}
    print(f"trained {result['updates']} updates in {result['wall_s']} s; run folder {run}")
    print(
        f"  best evaluation (update {best.get('update')}): "
        f"success {best.get('eval_success', 0):.2f}, collisions {best.get('eval_collisions')}"
    )
    print(
        f"  held-out evaluation of best.msgpack ({result['held_out_episodes']} new episodes, {tc.robots} robots): "
        f"success {result['held_out_success']:.2f}, collisions {result['held_out_collisions']}"
    )
    fly_robots = tc.robots if algo == "ppo" else 11  # the centralised PPO actor flies only its training size
    print(f"  fly it: swarm-sim fly --robots {fly_robots} --formation arrowhead --policy {run}")
    return 0


def train_settings(args, writer: bool = True):
    """(algorithm, TrainConfig, PolicyConfig, SwarmConfig, agent config, run folder) from the flags, or from the
    checkpoint of the run given to --resume (whose algorithm and architecture the flags may not contradict).
    Only the `writer` process checks and prepares the new run folder (the others write nothing)."""
    from swarm_sim.config import GraphConfig, PolicyConfig, SwarmConfig, TrainConfig

    registry.algorithm(args.algo)  # an unknown name is a one-line error before anything is built
    tc = TrainConfig(
        robots=args.robots,
        worlds=args.worlds,
        updates=args.updates,
        horizon=args.horizon,
        lr=args.lr,
        seed=args.seed,
        swap_fraction=args.swap_fraction,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        static_graph=args.static_graph,
    )
    pc = PolicyConfig(hops=args.hops, hidden=tuple(args.hidden), init_log_std=args.init_log_std)
    swarm = SwarmConfig(graph=GraphConfig(kind=args.graph, k=args.k, radius=args.radius, shift=args.shift))
    agent_cls = registry.ALGORITHMS[args.algo].config
    if args.resume:
        return resumed_settings(args, pc)
    run = Path(args.out or default_run_folder(args))
    if writer and run.exists():
        raise UserError(f"run folder {run} already exists: pass --resume {run} to continue it, or --out NEW_FOLDER")
    if writer and not run.parent.exists():
        run.parent.mkdir(parents=True)
    return args.algo, tc, pc, swarm, agent_cls() if agent_cls else None, run


def default_run_folder(args) -> str:
    if args.algo == "gpg":
        return f"runs/gcn-{args.robots}robots-k{args.hops}-seed{args.seed}"
    return f"runs/{args.algo}-{args.robots}robots-seed{args.seed}"


def resumed_settings(args, pc):
    from swarm_sim.learn import checkpoint, trainer

    run = Path(args.resume)
    if not (run / trainer.CHECKPOINT).is_file():
        raise UserError(f"cannot resume {run}: no {trainer.CHECKPOINT} there; give a run folder written by 'swarm-sim train'")
    blob = checkpoint.load(run / trainer.CHECKPOINT)
    if _flag_given("--algo"):
        checkpoint.check_algorithm(blob, args.algo, run / trainer.CHECKPOINT)
    if blob["policy"] != pc and _arch_flags_given():
        raise UserError(f"checkpoint architecture in {run} does not match the flags: drop --hops/--hidden to resume it")
    tc = dataclasses.replace(blob["train"], updates=args.updates if _flag_given("--updates") else blob["train"].updates)
    return blob["algorithm"], tc, blob["policy"], blob["swarm"], blob["agent"], run


def _flag_given(flag: str) -> bool:
    return any(a == flag or a.startswith(flag + "=") for a in sys.argv[1:])


def _arch_flags_given() -> bool:
    return _flag_given("--hops") or _flag_given("--hidden")


def cmd_bench(args) -> int:
    from swarm_sim.apps.bench import format_table, run_bench

    rows = run_bench(
        args.robots, args.worlds, args.steps, tuple(e.strip() for e in args.engines.split(",")), progress=not args.json
    )
    print(json.dumps(rows) if args.json else format_table(rows))
    return 0


def cmd_view(args) -> int:
    from swarm_sim.apps.record import view

    return view(args.recording, web=args.web, port=args.port)


def cmd_eval(args) -> int:
    from swarm_sim.experiments.command import run_eval

    return run_eval(args)


COMMANDS = {"scene": cmd_scene, "fly": cmd_fly, "train": cmd_train, "bench": cmd_bench, "eval": cmd_eval, "view": cmd_view}


if __name__ == "__main__":
    sys.exit(main())
