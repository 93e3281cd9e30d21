"""The experiment matrix as data: the full and quick presets, a preset with overrides (`matrix_of`), and the matrix
as training runs (RunSpec) and transfer flights (Cell).

No JAX, NumPy or SciPy here: the CLI imports this module to build its parser (its flags, cli/eval_flags.py, show the
presets' values), and `swarm-sim --help` must stay instant.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from swarm_sim.config import TrainConfig  # dataclasses only: keeps `swarm-sim --help` instant
from swarm_sim.core import limits, registry
from swarm_sim.core.errors import UserError

ALGORITHMS = tuple(registry.ALGORITHMS)  # every trainable algorithm, by name (the registry needs no JAX)
PAPER_ALGORITHMS = ("gpg", "vpg", "ppo")  # the matrix's default: the paper's comparison (gppo by --algorithms)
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


def matrix_of(quick: bool, overrides: Mapping[str, Any]) -> Matrix:
    """The preset chosen by `quick` with `overrides` (Matrix fields) applied, checked; a UserError names a bad
    combination."""
    preset = QUICK if quick else FULL
    m = Matrix(mode="quick" if quick else "full", **{**preset, **overrides})
    robots = max(m.robots_train + (m.hops_robots, m.graph_robots, m.fig8_robots))
    if problem := limits.training_size_problem(robots, m.worlds, m.horizon, m.eval_episodes):
        raise UserError(f"training runs too large: {problem}; lower --worlds, --horizon, --eval-episodes or the robot counts")
    if m.worlds * m.horizon < m.ppo_minibatches and "ppo" in m.algorithms:
        raise UserError(
            f"--ppo-minibatches {m.ppo_minibatches} exceeds the {m.worlds * m.horizon} samples per batch: "
            "lower it or raise --worlds"
        )
    return m


def command_of(m: Matrix, out: str, flags: Mapping[str, str]) -> str:
    """The `swarm-sim eval` command line that reproduces this matrix, every setting explicit (`flags`: each Matrix
    field's flag, as the CLI's table names it)."""
    parts = ["swarm-sim eval"] + (["--quick"] if m.mode == "quick" else []) + ["--out", out]
    for field, flag in flags.items():
        value = getattr(m, field)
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
