"""Time `record.write_flight` on synthetic flights: 101 and 1001 robots x 500 steps (targets 5 s and 30 s).

    python tools/measure/bench_record.py [--steps 500] [--robots 101,1001] [--repeats 1]

The trajectories are synthetic but shaped like `fly(..., keep_trajectory=True)`'s: planar random walks,
2k = 8 neighbour slots per drone for a k = 4 graph (4 to 8 valid), drones reaching their goals over time and
a few in collision.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from swarm_sim.apps.record import write_flight
from swarm_sim.task.metrics import STATUS_AT_GOAL, STATUS_COLLISION, STATUS_FLYING

TARGET_S = {101: 5.0, 1001: 30.0}
K = 4


def synthetic_trajectory(robots: int, steps: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    pos0 = rng.uniform(-20.0, 20.0, (robots, 2)).astype(np.float32)  # (N, 2)
    pos = pos0 + np.cumsum(rng.normal(0.0, 0.1, (steps, robots, 2)), axis=0).astype(np.float32)  # (T, N, 2)
    slots = 2 * K
    edges = (np.arange(robots)[None, :, None] + rng.integers(1, 12, (steps, robots, slots))) % robots  # (T, N, 2k)
    edge_valid = np.arange(slots)[None, None, :] < rng.integers(K, slots + 1, (steps, robots, 1))  # (T, N, 2k)
    arrival = rng.integers(steps // 4, steps + steps // 2, robots)  # (N,) step each drone reaches its goal
    status = np.where(np.arange(steps)[:, None] >= arrival[None, :], STATUS_AT_GOAL, STATUS_FLYING)  # (T, N)
    status = np.where(rng.random((steps, robots)) < 0.002, STATUS_COLLISION, status).astype(np.int8)
    at_goal = (status == STATUS_AT_GOAL).sum(axis=1).astype(np.int32)
    dist = rng.uniform(0.0, 10.0, steps).astype(np.float32)
    return {
        "pos": pos,
        "vel": np.zeros_like(pos),
        "reward": -dist * robots,
        "metrics": {
            "collisions": (status == STATUS_COLLISION).sum(axis=1).astype(np.int32),
            "min_separation": rng.uniform(0.2, 1.0, steps).astype(np.float32),
            "mean_dist": dist,
            "max_dist": 2 * dist,
            "at_goal": at_goal,
            "sum_dist": dist * robots,
        },
        "edges": edges.astype(np.int32),
        "edge_valid": edge_valid,
        "status": status,
        "pos0": pos0,
        "goals": rng.uniform(-20.0, 20.0, (robots, 2)).astype(np.float32),
        "control_dt": 0.1,
        "altitude": 1.0,
    }


def time_write(robots: int, steps: int, repeats: int, folder: Path) -> tuple[float, float]:
    """(best seconds, file MB) of write_flight for one synthetic flight."""
    traj = synthetic_trajectory(robots, steps)
    summary = {"robots": robots, "steps": steps, "controller": "synthetic", "formation": "random-walk"}
    out = folder / f"bench-{robots}.rrd"
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        write_flight(out, traj, summary)
        best = min(best, time.perf_counter() - t0)
    return best, out.stat().st_size / 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", default="101,1001", help="comma-separated swarm sizes (default 101,1001)")
    p.add_argument("--steps", type=int, default=500, help="control steps per flight (default 500)")
    p.add_argument("--repeats", type=int, default=1, help="best of this many writes (default 1)")
    args = p.parse_args()
    print(f"{'robots':>7} {'steps':>6} {'write s':>8} {'file MB':>8} {'target s':>9}  ok")
    with tempfile.TemporaryDirectory() as folder:
        for robots in (int(r) for r in args.robots.split(",")):
            seconds, mb = time_write(robots, args.steps, args.repeats, Path(folder))
            target = TARGET_S.get(robots)
            verdict = "-" if target is None else ("yes" if seconds < target else "NO")
            print(f"{robots:>7} {args.steps:>6} {seconds:>8.2f} {mb:>8.1f} {target or float('nan'):>9.1f}  {verdict}", flush=True)


if __name__ == "__main__":
    main()
