"""Sim-to-sim transfer: every controller flown on both physics modes (the velocity actuators it may have been trained
on, and the rigid-body quadrotor), on formations at several swarm sizes. Prints a Markdown table and writes the rows.

    python tools/measure/sim_to_sim.py [--robots 11,64] [--formations arrowhead,circle] [--seeds 3] [--out FILE.json]

Per cell (controller x dynamics x robots x formation): random starts from seeds 0..S-1, each flown for the `fly`
default duration. Columns: share of robots at their goal at the end, flights with every robot there and no collision,
colliding pairs (summed over the seeds), mean final goal error (m), minimum separation (m).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import jax
import numpy as np

from swarm_sim.apps.fly import FlightRequest, fly_many
from swarm_sim.learn.controllers import PAPER_POLICY
from swarm_sim.task.formations import build_scenario

ROOT = Path(__file__).resolve().parents[2]  # tools/measure/ -> the repository
CONTROLLERS = ("learned", "goto", "reactive", "orca")
DYNAMICS = ("velocity", "quadrotor")
COLUMNS = ["controller", "dynamics", "robots", "formation", "seeds", "at goal", "full successes", "colliding pairs"]
COLUMNS += ["final goal error (m)", "min separation (m)", "wall (s)"]


def cell(controller: str, dynamics: str, robots: int, formation: str, seeds: int, policy: str | None) -> dict:
    scns = [build_scenario(robots, formation, "random", seed) for seed in range(seeds)]
    t0 = time.perf_counter()
    flights, _ = fly_many(scns, FlightRequest(controller, policy, dynamics=dynamics))
    return {
        "controller": controller,
        "policy": _relative(flights[0]["policy"]),
        "dynamics": dynamics,
        "robots": robots,
        "formation": formation,
        "seeds": seeds,
        "at_goal": float(np.mean([f["robots_at_goal"] for f in flights]) / robots),
        "successes": int(sum(f["success"] for f in flights)),
        "collisions": int(sum(f["collisions"] for f in flights)),
        "final_goal_error_m": float(np.mean([f["mean_dist_m"] for f in flights])),
        "min_separation_m": min(f["min_separation_m"] for f in flights),
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def _relative(label: str) -> str:
    """A checkpoint path relative to the repository (so the rows don't name this machine's folders)."""
    path = Path(label)
    return str(path.relative_to(ROOT)) if path.is_absolute() and path.is_relative_to(ROOT) else label


def markdown_row(r: dict) -> str:
    values = [r["controller"], r["dynamics"], r["robots"], r["formation"], r["seeds"], f"{100 * r['at_goal']:.1f}%"]
    values += [f"{r['successes']}/{r['seeds']}", r["collisions"], f"{r['final_goal_error_m']:.4f}"]
    values += [f"{r['min_separation_m']:.2f}", r["wall_s"]]
    return "| " + " | ".join(map(str, values)) + " |"


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robots", default="11,64")
    p.add_argument("--formations", default="arrowhead,circle")
    p.add_argument("--controllers", default=",".join(CONTROLLERS))
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--policy", default=str(PAPER_POLICY), help="checkpoint the learned controller flies (default: the paper's)")
    p.add_argument("--out", default=None, help="also write the rows and the machine to this JSON file")
    a = p.parse_args()
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    rows = []
    for controller in a.controllers.split(","):
        for robots in (int(n) for n in a.robots.split(",")):
            for formation in a.formations.split(","):
                for dynamics in DYNAMICS:
                    rows.append(cell(controller, dynamics, robots, formation, a.seeds, a.policy))
                    print(markdown_row(rows[-1]), flush=True)
    if a.out:
        machine = f"{platform.machine()}, {os.cpu_count()} cores, jax {jax.__version__} on {jax.devices()[0].platform}"
        record = {"machine": machine, "command": " ".join(["python", *sys.argv]), "rows": rows}
        Path(a.out).write_text(json.dumps(record, indent=1) + "\n")


if __name__ == "__main__":
    main()
