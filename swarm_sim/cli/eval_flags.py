"""`swarm-sim eval`'s flags and the request they make (experiments/command.py EvalRequest).

MATRIX_FLAGS sets fields of the experiment matrix (experiments/matrix.py Matrix), its help showing the full and quick
presets' values; the training settings among them are train's own table entries (same parsers) pointed at the
matrix. DENSITY_FLAGS sets fields of the density and robustness suites (experiments/density.py DensitySuite).
"""

from __future__ import annotations

import dataclasses

from swarm_sim.cli import argtypes
from swarm_sim.cli.flag_table import Flag, add_flags, by_path, given, shown, under
from swarm_sim.cli.flags import add_obstacle_flags, add_process_flags, process_request
from swarm_sim.cli.train_flags import TRAIN_FLAGS
from swarm_sim.config import DYNAMICS, FORMATIONS, STARTS
from swarm_sim.core import limits
from swarm_sim.core.errors import UserError
from swarm_sim.experiments import density, matrix
from swarm_sim.experiments.command import SUITES, EvalRequest


def _presets(field: str, text: str, note: str = "") -> str:
    """`text` with the presets' value of the Matrix field: (default X), or (full X; quick Y) where they differ."""
    full, quick = shown(matrix.FULL[field]), shown(matrix.QUICK[field])
    values = f"default {full}" if full == quick else f"full {full}; quick {quick}"
    return f"{text} ({note + '; ' if note else ''}{values})"


def _matrix(name: str, text: str, parse=None, note: str = "") -> Flag:
    """A flag of the matrix field its name spells (--robots-train: robots_train)."""
    field = name[2:].replace("-", "_")
    return Flag(name, f"matrix.{field}", _presets(field, text, note), parse)


_TRAIN = {f.name: f for f in TRAIN_FLAGS}


def _trained(name: str, text: str) -> Flag:
    """Train's own flag of that name, setting the matrix field of every training run instead."""
    field = name[2:].replace("-", "_")
    return dataclasses.replace(_TRAIN[name], path=f"matrix.{field}", help=_presets(field, text), on_resume=False)


_robots = argtypes.int_at_least(2, limits.MAX_ROBOTS)
_hops = argtypes.int_at_least(1, limits.MAX_HOPS)
_seed_count = argtypes.int_at_least(1, limits.MAX_SEED + 1)

MATRIX_FLAGS = (
    _matrix("--seeds", "training seeds", argtypes.int_list(0, limits.MAX_SEED)),
    _matrix("--algorithms", "training-curve algorithms", argtypes.name_list(matrix.ALGORITHMS)),
    _matrix("--robots-train", "robots per world for the training curves", argtypes.int_list(2, limits.MAX_ROBOTS)),
    _trained("--updates", "updates per training run"),
    _trained("--worlds", "worlds per update"),
    _trained("--horizon", "control steps per training episode"),
    _trained("--eval-every", "updates between evaluations during training"),
    _trained("--eval-episodes", "episodes per evaluation and held-out test"),
    _matrix("--hops", "K values (graph-filter taps) for the hops study", argtypes.int_list(1, limits.MAX_HOPS)),
    _matrix("--hops-robots", "robots of the hops study's training runs", _robots),
    _matrix("--graph-robots", "robots of the static-vs-dynamic graph study", _robots),
    _matrix("--fig8-robots", "robots of the figure-of-eight policy", _robots),
    _matrix("--fig8-hops", "K of the figure-of-eight policy", _hops),
    _matrix("--transfer-robots", "swarm sizes for transfer", argtypes.int_list(2, limits.MAX_ROBOTS)),
    _matrix("--formations", "transfer formations", argtypes.name_list(FORMATIONS)),
    _matrix("--starts", "transfer start layouts", argtypes.name_list(STARTS)),
    _matrix("--transfer-seeds", "seeds per random start", _seed_count, note="line/circle starts fly once"),
    _matrix("--transfer-policy-seeds", "GCN policies of the first this-many training seeds fly in transfer", _seed_count),
    _matrix(
        "--max-robot-steps",
        "skip (and list) flights longer than this many robots x control steps; 0: no limit",
        argtypes.int_at_least(0),
    ),
    _matrix("--ppo-lr", "PPO's Adam learning rate", argtypes.positive_float),
    _matrix("--ppo-epochs", "PPO epochs per batch", argtypes.int_at_least(1, 10_000)),
    _matrix("--ppo-minibatches", "PPO minibatches per epoch", argtypes.int_at_least(1, limits.MAX_BATCH_ROBOTS)),
    _matrix("--ppo-clip", "PPO's clip range epsilon", argtypes.positive_float),
    _matrix("--dynamics", "physics every run trains on and every flight flies: velocity or quadrotor", argtypes.one_of(DYNAMICS)),
)
"""Every flag that sets a field of the matrix (path 'matrix.<field>')."""

_SUITES = "--suite density and --suite robustness (the constant-density benchmark, on airframes)"


def _suite(name: str, field: str, text: str, parse=argtypes.names) -> Flag:
    return Flag(name, f"density.{field}", text, parse, group=_SUITES)


DENSITY_FLAGS = (
    _suite("--robots", "robots", "swarm sizes (full 16,64,256,1024; quick 8,16)", argtypes.int_list(2, limits.MAX_ROBOTS)),
    _suite("--flight-seeds", "seeds", "seeds per scenario and size (full 20; quick 2)", argtypes.int_at_least(1, 10_000)),
    _suite(
        "--scenarios", "scenarios",
        f"comma-separated from {','.join(density.SCENARIOS)} (full: all; quick swap,random,circle)",
    ),
    _suite(
        "--policies", "policies", f"comma-separated checkpoints or run folders (default {','.join(density.DEFAULT_POLICIES)})"
    ),
    _suite(
        "--controllers", "controllers",
        "comma-separated classical controllers (default goto,reactive,orca; 'none': learned policies only)",
    ),
    _suite(
        "--airframes", "airframes",
        f"robustness: comma-separated airframe cells from {','.join(density.AIRFRAMES)} (default all)",
    ),
    _suite(
        "--shielded", "shielded",
        "robustness: comma-separated flyers that also fly with the safety layer (default: the first policy; 'none' for "
        "no shielded rows)",
    ),
)  # fmt: skip
"""The suites' own flags (only with --suite density or robustness): fields of DensitySuite (path 'density.<field>')."""


def add_eval(sub) -> None:
    e = sub.add_parser("eval", help="run the experiment matrix (training curves, transfer, baselines) into a report")
    e.description = "Run the experiment matrix and write a results folder. " + matrix.matrix_size_help()
    e.add_argument("--quick", action="store_true", help="a small version that runs in about 10 minutes on the CPU")
    e.add_argument("--out", default=EvalRequest.out, help=f"results folder, new or empty (default {EvalRequest.out})")
    add_flags(e, MATRIX_FLAGS)
    e.add_argument(
        "--compile-cache",
        default=EvalRequest.compile_cache,
        help="JAX persistent compilation cache folder, or 'none' (default ~/.cache/swarm-sim/jax; used on GPUs only: "
        "XLA:CPU rejects its own cache, openxla/xla#44565); results are unaffected",
    )
    e.add_argument(
        "--resume",
        action="store_true",
        help="reuse the finished training runs already in --out (same settings), train the rest, then write the report",
    )
    e.add_argument(
        "--shard",
        type=argtypes.shard,
        default=None,
        metavar="I/N",
        help="train only every N-th run from the I-th into --out and stop (run N of these at once, then --resume)",
    )
    e.add_argument("--no-progress", action="store_true", help="no progress bars")
    e.add_argument(
        "--suite",
        choices=SUITES,
        default=EvalRequest.suite,
        help="matrix: the paper's experiment matrix (default); density: the constant-density benchmark of learned "
        "and classical controllers (docs/learning.md); robustness: the density flights on a grid of perturbed "
        "airframes (docs/robustness.md)",
    )
    add_flags(e, DENSITY_FLAGS)
    add_process_flags(e)  # its training runs over several processes; process 0 does the rest
    add_obstacle_flags(e, "--suite density only: forest or walls")


def eval_request(args) -> EvalRequest:
    """The request of `eval`'s flags; a UserError for a flag the chosen suite does not take."""
    check_suite_flags(args)
    suites = args.suite != "matrix"
    return EvalRequest(
        suite=args.suite,
        quick=args.quick,
        overrides={**under(given(args, DENSITY_FLAGS), "density"), **suite_obstacles(args)}
        if suites
        else under(given(args, MATRIX_FLAGS), "matrix"),
        flags={path.split(".", 1)[1]: f.name for path, f in by_path(MATRIX_FLAGS).items()},
        out=args.out,
        compile_cache=args.compile_cache,
        resume=args.resume,
        shard=args.shard,
        progress=not args.no_progress,
        processes=None if suites else process_request(args),
    )


def suite_obstacles(args) -> dict:
    """The density suite's obstacle fields that --obstacles and --obstacle-density give (experiments/density.py
    checks what goes with them)."""
    out = {"obstacles": args.obstacles} if args.obstacles != "none" else {}
    return {**out, "obstacle_density": args.obstacle_density} if args.obstacle_density is not None else out


def check_suite_flags(args) -> None:
    """Each suite's own flags only with that suite: a flag the suite ignores is a mistake worth a line."""
    if args.suite in ("density", "robustness"):
        other = [f.name for f in MATRIX_FLAGS if f.path in given(args, MATRIX_FLAGS)]
        process_flags = [("--coordinator", args.coordinator), ("--num-processes", args.num_processes)]
        process_flags += [("--process-id", args.process_id)]
        other += [f for f, v in (("--resume", args.resume or None), ("--shard", args.shard), *process_flags) if v is not None]
    else:
        other = [f.name for f in DENSITY_FLAGS if f.path in given(args, DENSITY_FLAGS)]
    if other:
        raise UserError(f"{', '.join(other)} {'is' if len(other) == 1 else 'are'} not a flag of --suite {args.suite}: drop it")
