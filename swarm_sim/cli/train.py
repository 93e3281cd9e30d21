"""`swarm-sim train`: the settings its flags give (or the resumed run's own), the run, and its report.

Every training flag defaults to None in the parser (cli/train_flags.py), so a given flag can be told from a default
one: a new run fills the rest from the config defaults; `--resume RUN` continues with the run's own settings, applies
the flags that may change (--updates, --devices, --no-record) and refuses any other flag whose value differs from the
run's.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from swarm_sim.cli import train_obstacles
from swarm_sim.cli.flag_table import MISSING, by_path, given, under, value_at, with_values
from swarm_sim.cli.flags import process_request
from swarm_sim.cli.train_flags import TRAIN_FLAGS, defaults
from swarm_sim.core import interrupts, limits, registry
from swarm_sim.core.errors import UserError
from swarm_sim.learn import distributed

RUN_OPTIONS_ON_RESUME = ("--devices", "--no-record", "--stop-after")  # run options (not settings) a resumed run may change too

RUN_FILES = {  # what a finished run folder holds, as the end of `train` lists it
    "config.json": "the settings",
    "metrics.jsonl": "one row per update",
    "checkpoint.msgpack": "the latest state (swarm-sim train --resume RUN)",
    "best.msgpack": "the best evaluation: what swarm-sim fly --policy RUN flies",
    "summary.json": "the held-out evaluation of best.msgpack",
    "curve.png": "the training curve",
    "training.rrd": "the training scalars (swarm-sim view RUN/training.rrd)",
}


def cmd_train(args) -> int:
    # one process (JAX not loaded yet), or join the others before any device is used
    processes = distributed.start(process_request(args, args.devices))

    def prepare():
        algo, tc, pc, swarm, agent_cfg, run = train_settings(args, processes.writer)  # mistakes reported before the build
        from swarm_sim.learn.agents.common import build_agent

        return build_agent(algo, tc, pc, swarm, agent_cfg, args.devices), run

    def settings_of(built) -> dict:  # what every process must agree on (several processes only)
        from swarm_sim.apps.training import run_settings

        return run_settings(*built, bool(args.resume))

    agent, run = distributed.agreed(processes, prepare, settings_of)
    from swarm_sim.apps.training import train_run
    from swarm_sim.experiments.plots import curve_hooks

    algo, tc = agent.algorithm, agent.train_cfg
    try:
        result = train_run(
            run, agent, resume=bool(args.resume), record=not args.no_record, writer=processes.writer,
            hooks=curve_hooks(algo), stop_after=args.stop_after,
        )  # fmt: skip
        interrupts.check()  # a SIGTERM dropped during the held-out evaluation still ends in 143
    except KeyboardInterrupt as exc:
        if processes.writer:
            print(f"swarm-sim: {interrupted(run)}", file=sys.stderr)
        return interrupts.exit_code(exc)
    if not processes.writer:
        return 0  # process 0 reports
    if result is None:
        print(f"stopped after update {args.stop_after} of {tc.updates}; checkpoint in {run}; continue with: "
              f"swarm-sim train --resume {run}")  # fmt: skip
        return 0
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
    print(folder_listing(run))
    fly_robots = tc.robots if algo == "ppo" else 11  # the centralised PPO actor flies only its training size
    print(f"  fly it: swarm-sim fly --robots {fly_robots} --formation arrowhead --policy {run}")
    return 0


def interrupted(run: Path) -> str:
    """The one line an interrupted `train` prints: where its checkpoint is, if it has one."""
    from swarm_sim.learn import checkpoint, trainer

    path = run / trainer.CHECKPOINT
    if not path.is_file():
        return "interrupted before the run folder was created; nothing was saved"
    update = checkpoint.load(path)["update"]
    return f"interrupted; checkpoint saved in {run} (update {update}); continue with: swarm-sim train --resume {run}"


def folder_listing(run: Path) -> str:
    """What the run folder holds, one line per file (only those that exist)."""
    lines = [f"  in {run}/:"]
    lines += [f"    {name:<20} {what}" for name, what in RUN_FILES.items() if (run / name).is_file()]
    recordings = sorted((run / "recordings").glob("*.rrd"))
    if recordings:
        span = recordings[0].name if len(recordings) == 1 else f"{recordings[0].name} .. {recordings[-1].name}"
        lines.append(f"    {'recordings/':<20} {len(recordings)} evaluation flights ({span})")
    return "\n".join(lines)


def train_settings(args, writer: bool = True):
    """(algorithm, TrainConfig, PolicyConfig, SwarmConfig, agent config, run folder) from the flags and the config
    defaults, or from the checkpoint of the run given to --resume. Only the `writer` process checks that a new run
    folder can be created (the others write nothing)."""
    from swarm_sim.core.io_utils import creatable_folder

    flags = given(args, TRAIN_FLAGS)
    if args.resume:
        return resumed_settings(args, flags)
    base = defaults()
    algo = flags.get("algorithm", base["algorithm"])
    registry.check_algorithm(algo)  # an unknown name is a one-line error before anything is built
    train_obstacles.check(algo, flags)  # a run among obstacles senses them unless its flags say otherwise
    if "train.randomise.lag" in flags and "train.randomise.time_constant" in flags:
        raise UserError("--randomise-lag and --randomise-tau both draw the actuator's time constant: give one of them")
    if flags.get("train.randomise.min_latency", 0) > flags.get("train.randomise.latency", 0):
        raise UserError("--min-latency L needs --latency L or more: raise --latency, or lower --min-latency")
    tc = with_values(base["train"], under(flags, "train"))
    check_sizes(tc)
    check_stop_after(args.stop_after, tc.updates, 0)
    pc = with_values(base["policy"], under(flags, "policy"))
    swarm = with_values(base["swarm"], under(flags, "swarm"))
    check_no_idle_flags(algo, flags, tc, pc)
    check_graph_ppo_size(algo, tc)
    agent_cls = registry.ALGORITHMS[algo].config
    run = Path(args.out or default_run_folder(algo, tc, pc))
    if writer:  # the other processes neither check nor probe the folder: process 0 creates it
        if run.exists():
            raise UserError(f"run folder {run} already exists: pass --resume {run} to continue it, or --out NEW_FOLDER")
        creatable_folder(run, f"cannot create run folder {run}")
    return algo, tc, pc, swarm, agent_config(agent_cls, flags), run


def agent_config(agent_cls, flags: dict):
    """The algorithm's own config from its flags (None for GPG, which has none). `--lr` sets the learning rate of an
    algorithm whose config has its own (graph PPO, PPO), as it sets TrainConfig.lr for GPG and VPG."""
    if agent_cls is None:
        return None
    agent = under(flags, "agent")
    if "train.lr" in flags and "lr" in {f.name for f in dataclasses.fields(agent_cls)}:
        agent["lr"] = flags["train.lr"]
    return agent_cls(**agent)


def check_no_idle_flags(algo: str, flags: dict, tc, pc) -> None:
    """A UserError for a flag that would have no effect with the others given (a new run's flags, by path)."""
    agent, task = under(flags, "agent"), under(flags, "swarm.task")
    if agent and algo != "gppo":
        raise UserError(f"--teacher*, --barrier* are graph PPO's: use --algo gppo, or drop them for --algo {algo}")
    if agent.get("teacher", "none") == "none" and agent.keys() & {"teacher_share", "teacher_coef"}:
        raise UserError("--teacher-share and --teacher-coef weigh the teacher's regression: add --teacher NAME, or drop them")
    if agent.get("barrier_coef", 0.0) == 0 and agent.keys() & {"barrier_margin", "barrier_lookahead", "barrier_predict"}:
        raise UserError(
            "--barrier-margin, --barrier-lookahead and --barrier-predict shape the barrier loss: add --barrier-coef W, "
            "or drop them"
        )
    if task and tc.reward != "per_robot":
        raise UserError(
            "--collision-penalty, --settle-penalty and --goal-precision weigh the per-robot reward: add --reward per_robot "
            "(gppo), or drop them"
        )
    if pc.odd and not registry.ALGORITHMS[algo].gcn_actor:
        gcn = " and ".join(a.name for a in registry.ALGORITHMS.values() if a.gcn_actor)
        raise UserError(f"--odd shapes the GCN actor of {gcn}: drop it for --algo {algo}")


def check_graph_ppo_size(algo: str, tc) -> None:
    """graph PPO's critic reads the dense N x N graph: it trains below ScaleConfig.sparse_from robots only (the sparse
    path's graph has no such matrix). A policy trained there flies swarms of any size."""
    from swarm_sim.config.scale import ScaleConfig

    limit, largest = ScaleConfig().sparse_from, max(tc.curriculum or (tc.robots,))
    if algo == "gppo" and largest >= limit:
        flag = "--curriculum" if tc.curriculum else "--robots"
        raise UserError(
            f"{flag}: --algo gppo trains below {limit:,} robots per world (its critic needs the dense graph), got "
            f"{largest:,}; train at {limit - 1:,} or fewer (a policy trained at 16 flies {limit:,}+ robots)"
        )


def check_sizes(tc) -> None:
    """A UserError for a run too large for the machine, or with fewer updates than its curriculum has sizes."""
    problem = limits.training_size_problem(tc.robots, tc.worlds, tc.horizon, tc.eval_episodes)
    if problem:
        raise UserError(f"training run too large: {problem}; lower --worlds, --robots, --horizon or --eval-episodes")
    if len(tc.curriculum) > tc.updates:
        raise UserError(
            f"--curriculum has {len(tc.curriculum)} sizes but --updates is {tc.updates}: each size needs an update; "
            f"pass --updates {len(tc.curriculum)} or more, or fewer sizes"
        )


def check_stop_after(stop_after: int | None, updates: int, done: int) -> None:
    """A UserError unless --stop-after (when given) falls after the updates done and before the schedule's end."""
    if stop_after is not None and not done < stop_after < updates:
        raise UserError(
            f"--stop-after {stop_after} must lie after the {done} updates done and before --updates {updates}: pass a "
            f"number in {done + 1}..{updates - 1}, or drop --stop-after to train to the end"
        )


def default_run_folder(algo: str, tc, pc) -> str:
    if algo == "gpg":
        return f"runs/gcn-{tc.robots}robots-k{pc.hops}-seed{tc.seed}"
    return f"runs/{algo}-{tc.robots}robots-seed{tc.seed}"


def resumed_settings(args, flags: dict):
    """The run's own settings from its checkpoint, --updates applied; a UserError lists flags that contradict them."""
    from swarm_sim.learn import checkpoint, trainer

    run = Path(args.resume)
    if not (run / trainer.CHECKPOINT).is_file():
        what = "is not a folder" if not run.is_dir() else f"holds no {trainer.CHECKPOINT}"
        raise UserError(f"cannot resume {run}: it {what}; give a run folder written by 'swarm-sim train'")
    blob = checkpoint.load(run / trainer.CHECKPOINT)
    if blob["train"] is None:
        raise UserError(f"cannot resume {run}: its checkpoint holds no training settings; train a new run")
    check_config_file(run, blob)
    held = {key: blob[key] for key in ("algorithm", "train", "policy", "swarm", "agent")}
    conflicts = resume_conflicts(flags, held)
    if args.out is not None and Path(args.out) != run:
        conflicts.append(f"--out {args.out} is not the run's folder")
    if conflicts:
        changeable = ", ".join([f.name for f in TRAIN_FLAGS if f.on_resume] + list(RUN_OPTIONS_ON_RESUME))
        raise UserError(
            f"--resume continues {run} with its own settings: {'; '.join(conflicts)}; drop those flags, or train "
            f"a new run with --out (on resume only {changeable} may change)"
        )
    table = by_path(TRAIN_FLAGS)
    held = with_values(held, {path: value for path, value in flags.items() if table[path].on_resume})
    tc = held["train"]
    if tc.updates < blob["update"]:
        raise UserError(f"--updates {tc.updates} is below the {blob['update']} updates {run} has done: pass more")
    check_sizes(tc)
    check_stop_after(args.stop_after, tc.updates, blob["update"])
    return held["algorithm"], tc, held["policy"], held["swarm"], held["agent"], run


def resume_conflicts(flags: dict, held: dict) -> list[str]:
    """One line per given flag that contradicts the run's settings `held` (flags --resume may change aside)."""
    table = by_path(TRAIN_FLAGS)
    out = []
    for path, value in flags.items():
        if table[path].on_resume:
            continue
        theirs = value_at(held, path)
        if theirs is MISSING:
            out.append(f"{table[path].name} is not a setting of the run's algorithm {held['algorithm']}")
        elif value != theirs:
            out.append(f"{table[path].name} {_shown(value)} does not match the run's {_shown(theirs)}")
    return out


def check_config_file(run: Path, blob: dict) -> None:
    """A UserError if the run's config.json (when it has one) disagrees with its checkpoint, whose settings --resume
    continues: a hand edit there would otherwise be ignored in silence. Fields only one of them has (files of
    another version) and the updates (--resume may raise them) are not compared."""
    import json

    from swarm_sim.config import to_dict

    path = run / "config.json"
    if not path.is_file():
        return
    try:
        written = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"cannot resume {run}: {path} is unreadable ({exc}); restore it, or delete it") from None
    sections = {k: blob[k] for k in ("train", "policy", "swarm", "agent")}
    held = {"algorithm": blob["algorithm"], **{k: to_dict(v) if v is not None else None for k, v in sections.items()}}
    held = json.loads(json.dumps(held))  # as config.json holds it: tuples are lists
    differ = [f"{k} {_shown(a)} (checkpoint: {_shown(b)})" for k, a, b in _differences(written, held, "") if k != "train.updates"]
    if differ:
        raise UserError(
            f"cannot resume {run}: its config.json disagrees with its checkpoint, whose settings a resumed run keeps: "
            f"{'; '.join(differ[:5])}; restore config.json, or train a new run with --out and those settings"
        )


def _differences(a, b, prefix: str):
    """(dotted key, a's value, b's value) wherever two JSON-like trees hold different values under the same key."""
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(a.keys() & b.keys()):
            yield from _differences(a[key], b[key], f"{prefix}{key}.")
    elif a != b:
        yield prefix.rstrip("."), a, b


def _shown(value) -> str:
    return ",".join(map(str, value)) if isinstance(value, (tuple, list)) else str(value)
