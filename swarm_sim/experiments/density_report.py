"""The density and robustness suites' command and results folder: `run_density_eval` flies the suite
(density.run_suite), then the summary per (flyer, airframe, scenario, size), the verdict against the classical
controllers, two figures and report.md."""

from __future__ import annotations

import json
import statistics
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from swarm_sim.core import registry
from swarm_sim.core.io_utils import atomic_write_text
from swarm_sim.experiments import density
from swarm_sim.experiments.density import DensitySuite
from swarm_sim.experiments.plots import savefig
from swarm_sim.experiments.report import markdown_table
from swarm_sim.experiments.tables import table

BASELINES = ("reactive", "orca")  # what a learned policy must match or beat


def _mean(values: list) -> float | None:
    kept = [v for v in values if v is not None]
    return statistics.fmean(kept) if kept else None


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """One group's flights as the suite's numbers (shares of robots, means over flights)."""
    n = rows[0]["robots"]
    return {
        "flights": len(rows),
        "successes": sum(r["success"] for r in rows),
        "success_rate": sum(r["success"] for r in rows) / len(rows),
        "share_at_goal": _mean([r["robots_at_goal"] / n for r in rows]),
        "share_safe": _mean([r["safe_robots"] / n for r in rows]),
        "colliding_pairs": _mean([r["collisions"] for r in rows]),
        "obstacle_collisions": _mean([r.get("obstacle_collisions", 0) for r in rows]),  # robots that touched one
        "min_separation_m": min((r["min_separation_m"] for r in rows if r["min_separation_m"] is not None), default=None),
        "makespan_s": _mean([r["time_to_formation_s"] for r in rows]),  # over the flights that formed
        "path_ratio": _mean([r["path_ratio"] for r in rows]),
        "final_goal_error_m": _mean([r["mean_dist_m"] for r in rows]),  # mean distance to the goal at the end
    }


def groups(rows: list[dict[str, Any]]) -> dict[tuple[str, str, str, int], dict[str, Any]]:
    """{(flyer, airframe, scenario, robots): summary}, in the order the rows came."""
    keyed: dict[tuple[str, str, str, int], list] = {}
    for r in rows:
        keyed.setdefault((r["flyer"], r.get("airframe", "nominal"), r["scenario"], r["robots"]), []).append(r)
    return {k: summarise(v) for k, v in keyed.items()}


MAKESPAN_SLACK = 1.1
"""A learned policy 'keeps pace' with ORCA in a cell when its makespan is at most this times ORCA's."""


def verdict(suite: DensitySuite, learned: list[str], summary: dict) -> list[dict[str, Any]]:
    """Per airframe, scenario and size: the best learned policy's success rate against each baseline's, whether it
    matches or beats all of them (equal success with a shorter makespan counts as beating), and whether it keeps
    ORCA's pace (makespan within MAKESPAN_SLACK of ORCA's, or sooner)."""
    out = []
    for airframe in suite.airframes:
        for name in suite.scenarios:
            for n in suite.robots:
                cell = (airframe, name, n)
                base = {b: summary[(b, *cell)] for b in BASELINES if (b, *cell) in summary}
                cands = [(summary[(p, *cell)], p) for p in learned if (p, *cell) in summary]
                if cands and base:
                    out.append(_cell_verdict(airframe, name, n, cands, base))
    return out


def _cell_verdict(airframe: str, name: str, n: int, cands: list, base: dict) -> dict[str, Any]:
    best, label = max(cands, key=lambda c: (c[0]["success_rate"], c[0]["share_safe"] or 0))
    orca = base.get("orca")
    pace = None
    if orca is not None and orca["makespan_s"] is not None:
        pace = best["makespan_s"] is not None and best["makespan_s"] <= MAKESPAN_SLACK * orca["makespan_s"]
    return {
        "airframe": airframe, "scenario": name, "robots": n, "learned": label, "success": best["success_rate"],
        **{b: s["success_rate"] for b, s in base.items()},
        "matches_all": all(best["success_rate"] >= s["success_rate"] for s in base.values()),
        "beats_all": all(_beats(best, s) for s in base.values()),
        "keeps_orca_pace": pace,
    }  # fmt: skip


def _beats(a: dict, b: dict) -> bool:
    if a["success_rate"] != b["success_rate"]:
        return a["success_rate"] > b["success_rate"]
    return a["makespan_s"] is not None and (b["makespan_s"] is None or a["makespan_s"] < b["makespan_s"])


def tables_of(suite: DensitySuite, summary: dict, verdicts: list[dict]) -> list[dict]:
    """One table per (airframe, scenario) of every flyer at every size, and the verdict table."""
    cols = [("robots", "int"), ("flyer", "text"), ("success", "f2"), ("at goal", "f3"), ("safe robots", "f3"),
            ("colliding pairs", "f1"), ("min sep m", "f2"), ("makespan s", "f1"), ("path ratio", "f3"),
            ("goal error m", "f3")]  # fmt: skip
    keys = ("success_rate", "share_at_goal", "share_safe", "colliding_pairs", "min_separation_m", "makespan_s")
    keys += ("path_ratio", "final_goal_error_m")
    among = ""
    if suite.obstacles != "none":  # robots that touched an obstacle, mean over flights, after the colliding pairs
        cols.insert(6, ("obstacle hits", "f1"))
        keys = (*keys[:4], "obstacle_collisions", *keys[4:])
        among = f" among {suite.obstacles}" + (f" ({suite.obstacle_density:.0%} cover)" if suite.obstacles == "forest" else "")
    grid = suite.airframes != ("nominal",)
    out = []
    for airframe in suite.airframes:
        for name in suite.scenarios:
            rows = [
                [n, flyer, *(s[k] for k in keys)]
                for (flyer, af, scn, n), s in sorted(summary.items(), key=lambda kv: kv[0][3])
                if scn == name and af == airframe
            ]
            title = f"{airframe}, {name}" if grid else name
            out.append(table(f"density-{airframe}-{name}" if grid else f"density-{name}", f"{title}{among}: "
                             f"{suite.seeds} seeds per size", cols, rows))  # fmt: skip
    out.append(verdict_table(verdicts))
    return out


def verdict_table(verdicts: list[dict]) -> dict:
    def yes(v) -> str:
        return "–" if v is None else "yes" if v else "no"

    vcols = [("airframe", "text"), ("scenario", "text"), ("robots", "int"), ("best learned", "text"), ("its success", "f2")]
    vcols += [(f"{b} success", "f2") for b in BASELINES]
    vcols += [("matches both", "text"), ("beats both", "text"), ("within 10% of ORCA's makespan", "text")]
    vrows = [
        [
            v["airframe"],
            v["scenario"],
            v["robots"],
            v["learned"],
            v["success"],
            *[v.get(b) for b in BASELINES],
            yes(v["matches_all"]),
            yes(v["beats_all"]),
            yes(v["keeps_orca_pace"]),
        ]  # fmt: skip
        for v in verdicts
    ]
    return table("density-verdict", "The best learned policy (no shield) against the reactive rule and ORCA", vcols, vrows)


def write_figures(suite: DensitySuite, summary: dict, out: Path) -> list[str]:
    """success_rate and share_safe against N, one panel per scenario, one line per flyer."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    flyers = list(dict.fromkeys(k[0] for k in summary))
    names = []
    airframe = suite.airframes[0]  # the figures show the first cell (nominal for both presets); the tables hold all
    for key, label in (("success_rate", "success rate"), ("share_safe", "share of robots never in collision")):
        fig, axes = plt.subplots(1, len(suite.scenarios), figsize=(3.2 * len(suite.scenarios), 3.2), squeeze=False)
        for ax, name in zip(axes[0], suite.scenarios, strict=True):
            for flyer in flyers:
                cells = [(flyer, airframe, name, n) for n in suite.robots]
                pts = [(c[3], summary[c][key]) for c in cells if c in summary]
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", lw=1.2, label=flyer)
            ax.set_xscale("log", base=2)
            ax.set_ylim(-0.03, 1.03)
            ax.set_title(name, fontsize=9)
            ax.set_xlabel("robots")
        axes[0][0].set_ylabel(label)
        axes[0][-1].legend(fontsize=7)
        names.append(f"density_{key}.png")
        savefig(fig, out / names[-1])
    return names


def write_report(out: Path, results: dict) -> None:
    """results.json (every flight's row) and report.md (the tables, the figures, how it was made)."""
    atomic_write_text(out / "results.json", json.dumps(results, indent=1))
    title = {
        "swarm-sim-density": "Constant-density benchmark (`swarm-sim eval --suite density`)",
        "swarm-sim-robustness": "Airframe robustness benchmark (`swarm-sim eval --suite robustness`)",
    }[results["format"]]
    lines = [
        f"# {title}",
        "",
        f"Command: `{results['command']}`. Started {results['started']}, finished {results['finished']}.",
        f"Machine: {results['machine'].get('device', '?')} ({results['machine'].get('platform', '?')}).",
        f"Wall time per flyer (s): {results['wall_s']}.",
        "",
        "Success: every robot at its goal at the end and no pair ever closer than delta. Safe robots: never closer",
        "than delta to another. Makespan: time until every robot was at its goal (flights that got there). Path",
        "ratio: metres flown by all robots over their straight-line metres. Goal error: mean distance to the goal",
        "at the end. Every flight is zero-shot; '+shield' rows fly with the safety layer (task/shield.py).",
        "",
    ]
    if results["suite"].get("obstacles", "none") != "none":
        lines += ["Among obstacles (docs/obstacles.md), each flight its own layout: obstacle hits are the robots that",
                  "touched one (mean over flights); success and safe robots count those touches too.", ""]  # fmt: skip
    if results["format"] == "swarm-sim-robustness":
        lines += ["Airframe cells (physics, perturbations):", ""]
        lines += [f"- {name}: {dyn}, {fields or 'nominal'}" for name, (dyn, fields) in density.AIRFRAMES.items()
                  if name in results["suite"]["airframes"]]  # fmt: skip
        lines.append("")
    for t in results["tables"]:
        lines += [markdown_table(t), ""]
    lines += [f"![{f}]({f})" for f in results["figures"]]
    atomic_write_text(out / "report.md", "\n".join(lines) + "\n")


def run_density_eval(name: str, quick: bool, overrides: Mapping[str, Any], out: str, compile_cache: str, progress: bool) -> int:
    """`swarm-sim eval --suite density|robustness` (`name`): fly the suite's preset (`quick` or full) with `overrides`
    (DensitySuite fields), write results.json, report.md and the figures into `out`."""
    from swarm_sim.experiments.provenance import code_version, enable_compile_cache, machine_info
    from swarm_sim.experiments.runner import check_out, prepare_out

    suite = density.suite_of(name, quick, overrides)
    density.check_policies(suite)
    cache = enable_compile_cache(compile_cache)  # before the results folder: a bad cache leaves nothing behind
    check_out(out)  # checked now, created once the flights are done: an interrupted suite leaves no empty folder
    started = time.strftime("%Y-%m-%d %H:%M:%S %Z")
    rows, wall = density.run_suite(suite, progress=progress)
    folder = prepare_out(out, runs=False)  # the suite trains nothing
    summary = groups(rows)
    flyers = density.flyers_of(suite)
    learned = [label for label, controller, _, shielded in flyers if controller == registry.LEARNED and not shielded]
    verdicts = verdict(suite, learned, summary)
    machine = machine_info()
    machine["device"] = ", ".join(machine["jax_devices"])
    results = {
        "format": f"swarm-sim-{name}",
        "version": 1,
        "command": "swarm-sim " + " ".join(sys.argv[1:]),
        "started": started,
        "finished": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
        "suite": {k: list(v) if isinstance(v, tuple) else v for k, v in vars(suite).items()},
        "machine": machine,
        "code": code_version(),
        "compile_cache": cache,
        "wall_s": wall,
        "summary": [{"flyer": f, "airframe": a, "scenario": s, "robots": n, **v} for (f, a, s, n), v in summary.items()],
        "verdict": verdicts,
        "tables": tables_of(suite, summary, verdicts),
        "figures": write_figures(suite, summary, folder),
        "flights": rows,
    }
    write_report(folder, results)
    won = sum(v["matches_all"] for v in verdicts)
    cells = "(airframe, scenario, size)" if name == "robustness" else "(scenario, size)"
    print(f"{name} suite: {len(rows)} flights in {sum(wall.values()):.0f} s; the best learned policy matches or "
          f"beats reactive and ORCA in {won} of {len(verdicts)} {cells} cells; report in {folder / 'report.md'}")  # fmt: skip
    return 0
