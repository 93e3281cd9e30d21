"""`swarm-sim eval`: what it is asked for (`EvalRequest`, which the CLI builds from its flags) and the whole run
(`run_eval`): train the matrix, fly the reference controllers and the transfer flights, draw the plots, write
results.json and report.md.

The CLI imports this module to build its parser: everything heavy is imported by the modules run_eval calls,
inside their functions.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swarm_sim.experiments.density_report import run_density_eval
from swarm_sim.experiments.matrix import Matrix, command_of, matrix_of
from swarm_sim.experiments.provenance import code_version, enable_compile_cache, machine_info
from swarm_sim.experiments.report import headline, seeds_of, write_results
from swarm_sim.experiments.runner import prepare_out, reusable_records, train_all
from swarm_sim.experiments.tables import build_tables, curves_of
from swarm_sim.learn import distributed

SUITES = ("matrix", "density", "robustness")
"""What `eval` runs: the paper's experiment matrix, the constant-density benchmark, or its flights on airframes."""


@dataclass(frozen=True)
class EvalRequest:
    """One `swarm-sim eval`: which suite, its preset and overrides, where the results go and how it runs."""

    suite: str = "matrix"
    """SUITES: the matrix, or the density or robustness suite (experiments/density.py)."""
    quick: bool = False
    """The small preset (about 10 minutes on the CPU) instead of the full one."""
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """The settings given on top of the preset: Matrix fields for the matrix, DensitySuite fields for the suites."""
    flags: Mapping[str, str] = field(default_factory=dict)
    """Each Matrix field's flag (results.json's command line that reproduces the matrix names them)."""
    out: str = "results"
    """The results folder, new or empty."""
    compile_cache: str = str(Path("~/.cache/swarm-sim/jax").expanduser())
    """JAX's persistent compilation cache folder, or 'none' (used on GPUs only)."""
    resume: bool = False
    """Reuse the finished training runs already in `out` (same settings)."""
    shard: tuple[int, int] | None = None
    """(I, N): train only every N-th run from the I-th, then stop."""
    progress: bool = True
    """Progress bars."""
    processes: distributed.Request | None = None
    """The multi-process run (learn/distributed.py); None: one process."""

    def matrix(self) -> Matrix:
        """The matrix this request runs (a UserError for a bad combination)."""
        return matrix_of(self.quick, self.overrides)


def run_eval(request: EvalRequest) -> int:
    """swarm-sim eval: run the matrix (or, with --suite density, the density suite), write the results folder, print
    where it is.

    With several processes (--coordinator) every one trains every run over all their devices; process 0 alone
    writes, and flies the reference controllers and transfer flights (one device each) and writes the report, while
    the others wait for it at a barrier. The density suite runs in one process.
    """
    r = request
    if r.suite in ("density", "robustness"):
        return run_density_eval(r.suite, r.quick, r.overrides, r.out, r.compile_cache, r.progress)
    processes = distributed.start(r.processes)
    reusing = r.resume or r.shard is not None

    def prepare():
        m = r.matrix()
        # the compile cache before the results folder: a bad cache leaves nothing behind
        cache = enable_compile_cache(r.compile_cache, create=processes.writer)
        out = prepare_out(r.out, reuse=reusing, writer=processes.writer)
        return m, cache, out, reusable_records(m, out / "runs") if reusing else {}

    m, cache, out, reuse = distributed.agreed(processes, prepare, lambda p: {"matrix": dataclasses.asdict(p[0]), "reused": p[3]})
    progress = r.progress and processes.writer
    if r.shard is not None:
        return train_shard(m, out, progress, reuse, r.shard, processes)
    if not processes.writer:
        train_all(m, out, progress, reuse, writer=False)
        distributed.barrier(processes, "swarm-sim eval: report written")
        return 0
    started = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    parts = run_parts(m, out, progress, reuse)
    results = results_of(r, m, cache, started, reuse, **parts)
    results["tables"] = build_tables(m, parts["runs"], parts["refs"], parts["flights"], parts["skipped"], parts["timing"])
    write_results(out, results)
    print(headline(results, out))
    distributed.barrier(processes, "swarm-sim eval: report written")
    return 0


def train_shard(m, out: Path, progress: bool, reuse: dict, part: tuple[int, int], processes) -> int:
    """--shard I/N: train this shard's runs into out/runs and stop."""
    runs = train_all(m, out, progress, reuse, part, writer=processes.writer)
    if processes.writer:
        trained = [r["id"] for r in runs if r["id"] not in reuse]
        done = f"trained {len(trained)} runs, reused {len(runs) - len(trained)}"
        then = "then the same command without --shard and with --resume"
        print(f"shard {part[0]}/{part[1]}: {done}, in {out / 'runs'}; {then}")
    return 0


def run_parts(m, out: Path, progress: bool, reuse: dict) -> dict[str, Any]:
    """Training, reference controllers, transfer and plots, each timed: their outputs and the wall time per part."""
    from swarm_sim.experiments.flights import reference_rows, transfer_all
    from swarm_sim.experiments.plots import write_plots

    timing: dict[str, float] = {}
    t_all = t0 = time.perf_counter()
    runs = train_all(m, out, progress, reuse)
    timing["training"] = round(time.perf_counter() - t0, 1)
    if reuse:
        # runs trained earlier (by --shard processes, maybe in parallel) report their own wall time
        timing["training, sum of each run's own wall time"] = round(sum(r["wall_s"] for r in runs), 1)
    t0 = time.perf_counter()
    refs = reference_rows(m, progress)
    timing["reference controllers"] = round(time.perf_counter() - t0, 1)
    t0 = time.perf_counter()
    flights, skipped = transfer_all(m, runs, out, progress)
    timing["transfer"] = round(time.perf_counter() - t0, 1)
    t0 = time.perf_counter()
    plots = write_plots(m, out, runs, refs, flights)
    timing["plots"] = round(time.perf_counter() - t0, 1)
    timing["total"] = round(time.perf_counter() - t_all, 1)
    return {"runs": runs, "refs": refs, "flights": flights, "skipped": skipped, "plots": plots, "timing": timing}


def results_of(
    request: EvalRequest, m, cache, started: str, reuse: dict, runs, refs, flights, skipped, plots, timing
) -> dict[str, Any]:
    """results.json without its tables: the command, provenance, seeds, sizes and every raw number."""
    return {
        "format": "swarm-sim-eval",
        "version": 1,
        "command": command_of(m, request.out, request.flags),
        "argv": sys.argv[1:],
        "started": started,
        "finished": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "matrix": dataclasses.asdict(m),
        "machine": machine_info(),
        "code": code_version(),
        "compile_cache": cache,
        "seeds": seeds_of(m),
        "timing_s": timing,
        "size": {
            "training_runs": len(runs),
            "training_runs_reused": len([r for r in runs if r["id"] in reuse]),
            "env_steps": sum(r["env_steps"] for r in runs),
            "flights": len(flights),
            "skipped": len(skipped),
        },
        "runs": runs,
        "curves": curves_of(m, runs),
        "references": refs,
        "flights": flights,
        "skipped_flights": skipped,
        "plots": plots,
    }
