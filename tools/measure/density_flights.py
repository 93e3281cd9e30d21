"""Fly policies and classical controllers zero-shot on the density benchmark's scenarios; one JSON line per flight.

    python tools/measure/density_flights.py --policies runs/a,runs/b --controllers goto,reactive,orca --robots 16,64,256 \
        --seeds 2 --out flights.jsonl

Scenarios: `random` (starts and goals at 4 m^2 per robot, 1 m apart, seeds 0..S-1) and the antipodal `swap`; every
flight lasts what `swarm-sim fly` gives it. Flights of one controller, size and scenario share one program.
"""

from __future__ import annotations

import argparse
import json
import time

from swarm_sim.apps.fly import FlightRequest, fly_many
from swarm_sim.task.formations import build_scenario


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--policies", default="", help="comma-separated run folders or checkpoints (controller learned)")
    p.add_argument("--controllers", default="goto,reactive,orca")
    p.add_argument("--robots", default="16,64,256")
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--out", default="flights.jsonl")
    a = p.parse_args()
    flyers = [("learned", path) for path in a.policies.split(",") if path] + [(c, None) for c in a.controllers.split(",") if c]
    with open(a.out, "a") as out:
        for controller, policy in flyers:
            for n in map(int, a.robots.split(",")):
                for formation, seeds in (("random", range(a.seeds)), ("swap", range(1))):
                    t0 = time.perf_counter()
                    runs, _ = fly_many([build_scenario(n, formation, seed=s) for s in seeds], FlightRequest(controller, policy))
                    for r in runs:
                        row = {
                            "controller": controller,
                            "policy": policy,
                            **r,
                            "group_wall_s": round(time.perf_counter() - t0, 1),
                        }
                        out.write(json.dumps(row) + "\n")
                        out.flush()
                        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
