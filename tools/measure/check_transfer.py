"""Zero-shot transfer check of a policy: arrowhead with 11, 51 and 101 robots and circle with 101, 20 seeds each,
plus the 11-robot antipodal swap, for the GCN and go-to-goal. Prints a Markdown table.

    python tools/measure/check_transfer.py [--policy policies/gcn_3robots.msgpack] [--seeds 20]
"""

from __future__ import annotations

import argparse
import time

from swarm_sim.apps.fly import FlightRequest, fly_many
from swarm_sim.learn.controllers import PAPER_POLICY
from swarm_sim.task.formations import build_scenario

CASES = [(11, "arrowhead", "random"), (51, "arrowhead", "random"), (101, "arrowhead", "random"), (101, "circle", "random")]
CASES += [(11, "swap", "circle")]
COLUMNS = ["controller", "robots", "formation", "start", "seeds", "robots at goal", "full successes", "collisions (pairs)"]
COLUMNS += ["min separation (m)", "worst time to formation (s)", "wall (s)"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", default=str(PAPER_POLICY), help="default: the paper's GPG policy")
    p.add_argument("--seeds", type=int, default=20)
    a = p.parse_args()
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    for ctrl in ("learned", "goto"):
        for n, form, start in CASES:
            t0 = time.perf_counter()
            seeds = range(a.seeds) if form != "swap" else range(1)  # the swap has no random draw: one episode says it all
            runs, _ = fly_many([build_scenario(n, form, start, s) for s in seeds], FlightRequest(ctrl, a.policy))
            at_goal = sum(r["robots_at_goal"] for r in runs) / (len(runs) * n)
            ttf = [r["time_to_formation_s"] for r in runs]
            worst = "never" if None in ttf else f"{max(ttf):.1f}"
            cells = [ctrl, n, form, start, len(runs), f"{100 * at_goal:.1f}%", f"{sum(r['success'] for r in runs)}/{len(runs)}"]
            cells += [sum(r["collisions"] for r in runs), f"{min(r['min_separation_m'] for r in runs):.2f}", worst]
            cells.append(f"{time.perf_counter() - t0:.0f}")
            print("| " + " | ".join(map(str, cells)) + " |", flush=True)


if __name__ == "__main__":
    main()
