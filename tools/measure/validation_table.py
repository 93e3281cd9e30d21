"""Merge robustness-suite results folders (one `swarm-sim eval --suite robustness` per flyer, as
`tools/gpu/run.sh airframe` flies them in parallel) into one JSON and print the comparison table.

    python tools/measure/validation_table.py --out validation.json RESULTS.json [RESULTS.json ...]
    python tools/measure/validation_table.py validation.json            # the table of an already merged file

Table: one row per (airframe cell, scenario, size), one column per flyer: colliding pairs per flight, the success
rate in brackets and the mean makespan in seconds (over the flights that formed; '-' where none did).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from swarm_sim.experiments.density_report import groups


def merge(paths: list[Path]) -> dict:
    """The flights, per-flyer wall times, machine and commands of every results file (a merged file passes through)."""
    flights, wall, commands, machine = [], {}, [], {}
    for path in paths:
        data = json.loads(path.read_text())
        flights += data["flights"]
        for flyer, seconds in data["wall_s"].items():  # a flyer split over processes: their sum
            wall[flyer] = round(wall.get(flyer, 0.0) + seconds, 1)
        commands += data.get("commands", [data.get("command")])
        machine = machine or data.get("machine", {})
    summary = [{"flyer": f, "airframe": a, "scenario": s, "robots": n, **v} for (f, a, s, n), v in groups(flights).items()]
    return {"commands": commands, "machine": machine, "wall_s": wall, "summary": summary, "flights": flights}


def cell_text(row: dict) -> str:
    makespan = "-" if row["makespan_s"] is None else f"{row['makespan_s']:.1f}"
    return f"{row['colliding_pairs']:.1f} ({row['success_rate']:.2f}) {makespan}"


def table(merged: dict) -> str:
    """Markdown: one row per (cell, scenario, size), one column per flyer, then each flyer's pairs in all."""
    rows, flyers, cells = [], [], {}
    for r in merged["summary"]:
        key = (r["airframe"], r["scenario"], r["robots"])
        rows += [key] if key not in rows else []
        flyers += [r["flyer"]] if r["flyer"] not in flyers else []
        cells[(r["flyer"], key)] = cell_text(r)
    lines = ["| cell | scenario | robots | " + " | ".join(flyers) + " |", "|" + "---|" * (len(flyers) + 3)]
    for a, s, n in rows:
        lines.append(f"| {a} | {s} | {n} | " + " | ".join(cells.get((f, (a, s, n)), "not flown") for f in flyers) + " |")
    totals = [sum(r["colliding_pairs"] * r["flights"] for r in merged["summary"] if r["flyer"] == f) for f in flyers]
    lines.append("| pairs in all | | | " + " | ".join(f"{t:.0f}" for t in totals) + " |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", nargs="+", type=Path, help="results.json files (or one merged file)")
    parser.add_argument("--out", type=Path, help="write the merged JSON here")
    args = parser.parse_args()
    merged = merge([p for p in args.results if p.is_file()])
    if args.out:
        args.out.write_text(json.dumps(merged, indent=1))
    print(table(merged))


if __name__ == "__main__":
    main()
