"""`swarm-sim eval`: its arguments (`add_eval_arguments`) and the whole run (`run_eval`): train the matrix, fly the
reference controllers and the transfer flights, draw the plots, write results.json and report.md.

The CLI imports this module to build its parser: everything heavy is imported by the modules run_eval calls,
inside their functions.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path
from typing import Any

from swarm_sim.argtypes import shard
from swarm_sim.errors import UserError
from swarm_sim.experiments.density import add_density_arguments, density_flags_given
from swarm_sim.experiments.density_report import run_density_eval
from swarm_sim.experiments.matrix import _FLAGS, command_of, matrix_from_args, matrix_size_help
from swarm_sim.experiments.provenance import code_version, enable_compile_cache, machine_info
from swarm_sim.experiments.report import headline, seeds_of, write_results
from swarm_sim.experiments.runner import prepare_out, reusable_records, train_all
from swarm_sim.experiments.tables import build_tables, curves_of
from swarm_sim.learn import distributed


def add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = "Run the experiment matrix and write a results folder. " + matrix_size_help()
    parser.add_argument("--quick", action="store_true", help="a small version that runs in about 10 minutes on the CPU")
    parser.add_argument("--out", default="results", help="results folder, new or empty (default results)")
    for flag, dest, kind, text in _FLAGS:
        parser.add_argument(flag, dest=dest, type=kind, default=None, help=text)
    parser.add_argument(
        "--compile-cache",
        default=str(Path("~/.cache/swarm-sim/jax").expanduser()),
        help="JAX persistent compilation cache folder, or 'none' (default ~/.cache/swarm-sim/jax; used on GPUs only: "
        "XLA:CPU rejects its own cache, openxla/xla#44565); results are unaffected",
    )
    parser.add_argument(
        "--resume",
        action="store_true",
        help="reuse the finished training runs already in --out (same settings), train the rest, then write the report",
    )
    parser.add_argument(
        "--shard",
        type=shard,
        default=None,
        metavar="I/N",
        help="train only every N-th run from the I-th into --out and stop (run N of these at once, then --resume)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bars")
    parser.add_argument(
        "--suite",
        choices=("matrix", "density", "robustness"),
        default="matrix",
        help="matrix: the paper's experiment matrix (default); density: the constant-density benchmark of learned "
        "and classical controllers (docs/learning.md); robustness: the density flights on a grid of perturbed "
        "airframes (docs/robustness.md)",
    )
    add_density_arguments(parser)
    distributed.add_arguments(parser)  # its training runs over several processes; process 0 does the rest


def run_eval(args) -> int:
    """swarm-sim eval: run the matrix (or, with --suite density, the density suite), write the results folder, print
    where it is.

    With several processes (--coordinator) every one trains every run over all their devices; process 0 alone
    writes, and flies the reference controllers and transfer flights (one device each) and writes the report, while
    the others wait for it at a barrier. The density suite runs in one process.
    """
    check_suite_flags(args)
    if args.suite in ("density", "robustness"):
        return run_density_eval(args)
    processes = distributed.start(args)
    reusing = args.resume or args.shard is not None

    def prepare():
        m = matrix_from_args(args)
        # the compile cache before the results folder: a bad cache leaves nothing behind
        cache = enable_compile_cache(args.compile_cache, create=processes.writer)
        out = prepare_out(args.out, reuse=reusing, writer=processes.writer)
        return m, cache, out, reusable_records(m, out / "runs") if reusing else {}

    m, cache, out, reuse = distributed.agreed(processes, prepare, lambda p: {"matrix": dataclasses.asdict(p[0]), "reused": p[3]})
    progress = not args.no_progress and processes.writer
    if args.shard is not None:
        return train_shard(m, out, progress, reuse, args.shard, processes)
    if not processes.writer:
        train_all(m, out, progress, reuse, writer=False)
        distributed.barrier(processes, "swarm-sim eval: report written")
        return 0
    started = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    parts = run_parts(m, out, progress, reuse)
    results = results_of(args, m, cache, started, reuse, **parts)
    results["tables"] = build_tables(m, parts["runs"], parts["refs"], parts["flights"], parts["skipped"], parts["timing"])
    write_results(out, results)
    print(headline(results, out))
    distributed.barrier(processes, "swarm-sim eval: report written")
    return 0


def check_suite_flags(args) -> None:
    """Each suite's own flags only with that suite: a flag the suite ignores is a mistake worth a line."""
    if args.suite in ("density", "robustness"):
        other = [flag for flag, dest, _, _ in _FLAGS if getattr(args, dest) is not None]
        process_flags = [("--coordinator", args.coordinator), ("--num-processes", args.num_processes)]
        process_flags += [("--process-id", args.process_id)]
        other += [f for f, v in (("--resume", args.resume or None), ("--shard", args.shard), *process_flags) if v is not None]
    else:
        other = density_flags_given(args)
    if other:
        raise UserError(f"{', '.join(other)} {'is' if len(other) == 1 else 'are'} not a flag of --suite {args.suite}: drop it")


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


def results_of(args, m, cache, started: str, reuse: dict, runs, refs, flights, skipped, plots, timing) -> dict[str, Any]:
    """results.json without its tables: the command, provenance, seeds, sizes and every raw number."""
    return {
        "format": "swarm-sim-eval",
        "version": 1,
        "command": command_of(m, args.out),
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
