"""The experiment matrix as data: the full and quick presets, the flags that override them, and the matrix as
training runs (RunSpec) and transfer flights (Cell).

No JAX, NumPy or SciPy here: the CLI imports this module to build its parser, and `swarm-sim --help` must stay
instant. The flags' value parsers are swarm_sim/argtypes.py's, shared with the CLI.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from swarm_sim import argtypes, limits, registry
from swarm_sim.config import DYNAMICS, TrainConfig  # dataclasses only: keeps `swarm-sim --help` instant
from swarm_sim.errors import UserError

ALGORITHMS = tuple(registry.ALGORITHMS)  # every trainable algorithm, by name (the registry needs no JAX)
PAPER_ALGORITHMS = ("gpg", "vpg", "ppo")  # the matrix's default: the paper's comparison (gppo by --algorithms)
# task.formations.FORMATIONS and STARTS, repeated: that module imports NumPy and SciPy, too slow for --help
FORMATIONS = ("line", "arrowhead", "circle", "figure8", "grid", "swap", "random")
STARTS = ("random", "line", "circle")
MAIN_HOPS = 2  # K of the training-curve GPG runs: PolicyConfig's default
MAIN_DYNAMIC = not TrainConfig.static_graph  # graph during training of every run but the static-vs-dynamic study's

# The two presets. Flags override any field; the report prints the resolved settings and the equivalent command.
FULL = {
    "seeds": (0, 1, 2),
    "algorithms": PAPER_ALGORITHMS,
    "robots_train": (3, 5, 10),
    "updates": 400,
    "worlds": 256,
    "horizon": 100,
    "eval_every": 25,
    "eval_episodes": 100,
    "hops": (1, 2, 3),
    "hops_robots": 3,
    "graph_robots": 10,
    "fig8_robots": 5,
    "fig8_hops": 3,
    "transfer_robots": (11, 51, 101, 1001),
    "formations": ("arrowhead", "circle", "figure8", "grid", "swap"),
    "starts": ("random", "line", "circle"),
    "transfer_seeds": 3,
    "transfer_policy_seeds": 3,
    "max_robot_steps": 0,
    "ppo_lr": 3e-4,
    "ppo_epochs": 4,
    "ppo_minibatches": 4,
    "ppo_clip": 0.2,
    "dynamics": "velocity",
}
QUICK = {
    **FULL,
    "seeds": (0, 1),
    "robots_train": (3, 10),
    "updates": 40,
    "worlds": 32,
    "eval_every": 20,
    "eval_episodes": 32,
    "starts": ("random", "circle"),
    "transfer_seeds": 1,
    "transfer_policy_seeds": 1,
    "max_robot_steps": 500_000,
}


@dataclass(frozen=True)
class Matrix:
    """Every setting of one `swarm-sim eval` run (a preset with flags applied)."""

    mode: str
    seeds: tuple[int, ...]
    algorithms: tuple[str, ...]
    robots_train: tuple[int, ...]
    updates: int
    worlds: int
    horizon: int
    eval_every: int
    eval_episodes: int
    hops: tuple[int, ...]
    hops_robots: int
    graph_robots: int
    fig8_robots: int
    fig8_hops: int
    transfer_robots: tuple[int, ...]
    formations: tuple[str, ...]
    starts: tuple[str, ...]
    transfer_seeds: int
    transfer_policy_seeds: int
    max_robot_steps: int
    ppo_lr: float
    ppo_epochs: int
    ppo_minibatches: int
    ppo_clip: float
    dynamics: str


@dataclass(frozen=True)
class RunSpec:
    """One training run of the matrix."""

    algo: str
    robots: int
    hops: int  # GPG's K; 0 for the MLP baselines
    dynamic: bool  # graph rebuilt every step during training (GPG only)
    seed: int

    @property
    def family(self) -> str:
        """The run without its seed: what a curve or a table row averages over."""
        if self.algo != "gpg":
            return f"{self.algo}-{self.robots}robots"
        return f"gpg-{self.robots}robots-k{self.hops}-{'dynamic' if self.dynamic else 'static'}"

    @property
    def id(self) -> str:
        return f"{self.family}-seed{self.seed}"


@dataclass(frozen=True)
class Cell:
    """One transfer flight's scenario: swarm size, formation, start layout, seed."""

    robots: int
    formation: str
    start: str
    seed: int


# ============================================================================ flag values
def _name_list(choices: tuple[str, ...]):
    def parse(text: str) -> tuple[str, ...]:
        names = tuple(v.strip() for v in text.split(",") if v.strip())
        bad = [n for n in names if n not in choices]
        if not names or bad:
            raise argparse.ArgumentTypeError(f"expected comma-separated names from {', '.join(choices)}, got {text!r}")
        return tuple(dict.fromkeys(names))

    return parse


def _one_of(choices: tuple[str, ...]):
    def parse(text: str) -> str:
        if text not in choices:
            raise argparse.ArgumentTypeError(f"expected one of {', '.join(choices)}, got {text!r}")
        return text

    return parse


# (flag, field, type, help) for every matrix setting; the default comes from the preset
_FLAGS = (
    ("--seeds", "seeds", argtypes.int_list(0, argtypes.MAX_SEED), "training seeds (full 0,1,2; quick 0,1)"),
    ("--algorithms", "algorithms", _name_list(ALGORITHMS), "training-curve algorithms (default gpg,vpg,ppo)"),
    (
        "--robots-train",
        "robots_train",
        argtypes.int_list(2, limits.MAX_ROBOTS),
        "robots per world for the training curves (full 3,5,10; quick 3,10)",
    ),
    ("--updates", "updates", argtypes.int_at_least(1, limits.MAX_UPDATES), "updates per training run (full 400; quick 40)"),
    ("--worlds", "worlds", argtypes.int_at_least(1, limits.MAX_WORLDS), "worlds per update (full 256; quick 32)"),
    ("--horizon", "horizon", argtypes.int_at_least(1, limits.MAX_STEPS), "control steps per training episode (default 100)"),
    (
        "--eval-every",
        "eval_every",
        argtypes.int_at_least(1, limits.MAX_UPDATES),
        "updates between evaluations during training (full 25; quick 20)",
    ),
    (
        "--eval-episodes",
        "eval_episodes",
        argtypes.int_at_least(1, limits.MAX_WORLDS),
        "episodes per evaluation and held-out test (full 100; quick 32)",
    ),
    ("--hops", "hops", argtypes.int_list(1, limits.MAX_HOPS), "K values (graph-filter taps) for the hops study (default 1,2,3)"),
    (
        "--hops-robots",
        "hops_robots",
        argtypes.int_at_least(2, limits.MAX_ROBOTS),
        "robots of the hops study's training runs (default 3)",
    ),
    (
        "--graph-robots",
        "graph_robots",
        argtypes.int_at_least(2, limits.MAX_ROBOTS),
        "robots of the static-vs-dynamic graph study (default 10)",
    ),
    (
        "--fig8-robots",
        "fig8_robots",
        argtypes.int_at_least(2, limits.MAX_ROBOTS),
        "robots of the figure-of-eight policy (default 5)",
    ),
    ("--fig8-hops", "fig8_hops", argtypes.int_at_least(1, limits.MAX_HOPS), "K of the figure-of-eight policy (default 3)"),
    (
        "--transfer-robots",
        "transfer_robots",
        argtypes.int_list(2, limits.MAX_ROBOTS),
        "swarm sizes for transfer (default 11,51,101,1001)",
    ),
    ("--formations", "formations", _name_list(FORMATIONS), "transfer formations (default arrowhead,circle,figure8,grid,swap)"),
    ("--starts", "starts", _name_list(STARTS), "transfer start layouts (full random,line,circle; quick random,circle)"),
    (
        "--transfer-seeds",
        "transfer_seeds",
        argtypes.int_at_least(1, argtypes.MAX_SEED + 1),
        "seeds per random start (line/circle starts fly once; full 3, quick 1)",
    ),
    (
        "--transfer-policy-seeds",
        "transfer_policy_seeds",
        argtypes.int_at_least(1, argtypes.MAX_SEED + 1),
        "GCN policies of the first this-many training seeds fly in transfer (full 3; quick 1)",
    ),
    (
        "--max-robot-steps",
        "max_robot_steps",
        argtypes.int_at_least(0),
        "skip (and list) flights longer than this many robots x control steps; 0: no limit (full 0; quick 500000)",
    ),
    ("--ppo-lr", "ppo_lr", argtypes.positive_float, "PPO's Adam learning rate (default 3e-4)"),
    ("--ppo-epochs", "ppo_epochs", argtypes.int_at_least(1, 10_000), "PPO epochs per batch (default 4)"),
    (
        "--ppo-minibatches",
        "ppo_minibatches",
        argtypes.int_at_least(1, limits.MAX_BATCH_ROBOTS),
        "PPO minibatches per epoch (default 4)",
    ),
    ("--ppo-clip", "ppo_clip", argtypes.positive_float, "PPO's clip range epsilon (default 0.2)"),
    ("--dynamics", "dynamics", _one_of(DYNAMICS), "physics every run trains on and every flight flies: velocity or quadrotor"),
)


def matrix_from_args(args) -> Matrix:
    """The preset chosen by --quick with every given flag applied, checked; a UserError names a bad combination."""
    preset = QUICK if args.quick else FULL
    values = {dest: getattr(args, dest, None) for _, dest, _, _ in _FLAGS}
    values = {k: preset[k] if v is None else v for k, v in values.items()}
    m = Matrix(mode="quick" if args.quick else "full", **values)
    robots = max(m.robots_train + (m.hops_robots, m.graph_robots, m.fig8_robots))
    if problem := limits.training_size_problem(robots, m.worlds, m.horizon, m.eval_episodes):
        raise UserError(f"training runs too large: {problem}; lower --worlds, --horizon, --eval-episodes or the robot counts")
    if m.worlds * m.horizon < m.ppo_minibatches and "ppo" in m.algorithms:
        raise UserError(
            f"--ppo-minibatches {m.ppo_minibatches} exceeds the {m.worlds * m.horizon} samples per batch: "
            "lower it or raise --worlds"
        )
    return m


def command_of(m: Matrix, out: str) -> str:
    """The `swarm-sim eval` command line that reproduces this matrix, every setting explicit."""
    parts = ["swarm-sim eval"] + (["--quick"] if m.mode == "quick" else []) + ["--out", out]
    for flag, dest, _, _ in _FLAGS:
        value = getattr(m, dest)
        parts += [flag, ",".join(map(str, value)) if isinstance(value, tuple) else str(value)]
    return " ".join(parts)


# ============================================================================ the matrix as runs and flights
def training_runs(m: Matrix) -> list[RunSpec]:
    """Every training run, deduplicated (the 3-robot K=2 curve run is also the hops study's K=2 run, ...)."""
    specs: list[RunSpec] = []
    for algo in m.algorithms:
        for n in m.robots_train:
            specs += [RunSpec(algo, n, MAIN_HOPS if algo == "gpg" else 0, MAIN_DYNAMIC, s) for s in m.seeds]
    for dynamic in (False, True):
        specs += [RunSpec("gpg", m.graph_robots, MAIN_HOPS, dynamic, s) for s in m.seeds]
    for k in m.hops:
        specs += [RunSpec("gpg", m.hops_robots, k, MAIN_DYNAMIC, s) for s in m.seeds]
    specs += [RunSpec("gpg", m.fig8_robots, m.fig8_hops, MAIN_DYNAMIC, s) for s in m.seeds]
    return list(dict.fromkeys(specs))


def transfer_families(m: Matrix) -> list[tuple[int, int]]:
    """(training robots, K) of the GCN policies flown in transfer: the hops study's and the figure-of-eight one."""
    return list(dict.fromkeys([(m.hops_robots, k) for k in m.hops] + [(m.fig8_robots, m.fig8_hops)]))


def transfer_policy_seeds(m: Matrix) -> tuple[int, ...]:
    """The training seeds whose GCN policies fly in transfer: the first --transfer-policy-seeds of --seeds."""
    return m.seeds[: m.transfer_policy_seeds]


def gcn_label(robots: int, hops: int) -> str:
    return f"gpg-{robots}r-k{hops}"


def starts_of(formation: str, m: Matrix) -> tuple[str, ...]:
    """The start layouts a formation flies from: 'swap' and 'random' bring their own (circle, random)."""
    return {"swap": ("circle",), "random": ("random",)}.get(formation, m.starts)


def transfer_cells(m: Matrix) -> list[Cell]:
    """Formations x starts x seeds per swarm size; 'swap' and 'random' fix their own starts (circle, random), line
    and circle starts fly one seed."""
    cells = []
    for n in m.transfer_robots:
        for f in m.formations:
            for s in starts_of(f, m):
                seeds = range(m.transfer_seeds) if s == "random" and f != "swap" else range(1)
                cells += [Cell(n, f, s, seed) for seed in seeds]
    return list(dict.fromkeys(cells))


def size_summary(preset: dict) -> str:
    m = Matrix(mode="preset", **preset)
    flights = len(transfer_cells(m)) * (2 + len(transfer_families(m)) * len(transfer_policy_seeds(m)))
    return (
        f"{len(training_runs(m))} training runs of {m.updates} updates x {m.worlds} worlds x {m.horizon} steps, "
        f"{len(m.seeds)} seeds; up to {flights:,} transfer flights on {'/'.join(map(str, m.transfer_robots))} robots"
    )


def matrix_size_help() -> str:
    """How big the two presets are, for --help and the report header (times measured on the 2-core dev CPU)."""
    return (
        f"Full matrix (default): {size_summary(FULL)}; about 4 h of training and 11 h of flights on a 2-core CPU, "
        "most of it GCN flights of 1001 robots lasting up to ~15,000 steps (use a GPU: on one H100, 8 --shard processes "
        "trained the 39 runs in 54 min of summed run time, tools/gpu/run.sh eval). "
        f"--quick: {size_summary(QUICK)}, flights over {QUICK['max_robot_steps']:,} robot-steps skipped; "
        "about 10 minutes on a quiet 2-core CPU."
    )
