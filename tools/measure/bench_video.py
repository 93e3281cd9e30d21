"""Time `fly --video` rendering of a 1001-robot, 60 s flight (target: under a minute on the 2-core CPU).

    python tools/measure/bench_video.py [--robots 1001] [--duration 60] [--formation random] [--formats .mp4,.gif]

Flies once with the paper's policy (policies/gcn_3robots.msgpack, the default when this was measured; the flight's
time is reported apart: it is not rendering), then renders each format with the default VideoConfig and prints one
JSON row per format: frames, seconds, file size.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

from swarm_sim.apps.fly import FlightRequest, build_scenario, fly
from swarm_sim.apps.video import VideoConfig, for_format, frame_steps, write_video
from swarm_sim.learn.controllers import PAPER_POLICY

TARGET_S = 60.0


def cpu_model() -> str:
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
        return next(line.split(":", 1)[1].strip() for line in lines if line.startswith("model name"))
    except (OSError, StopIteration):
        return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=1001)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--formation", default="random")
    ap.add_argument("--formats", default=".mp4,.gif")
    args = ap.parse_args()

    t0 = time.perf_counter()
    scn = build_scenario(args.robots, args.formation, "random", 0)
    summary, traj = fly(
        scn, FlightRequest(policy=PAPER_POLICY, duration=args.duration, keep_trajectory=True)
    )  # the measured flight
    fly_s = time.perf_counter() - t0
    machine = f"{cpu_model()}, {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} before rendering"
    with tempfile.TemporaryDirectory() as folder:
        for suffix in args.formats.split(","):
            cfg = for_format(VideoConfig(), suffix)
            out = Path(folder) / f"flight{suffix}"
            t0 = time.perf_counter()
            write_video(out, traj, summary, progress=False)
            render_s = time.perf_counter() - t0
            row = {
                "robots": args.robots, "sim_s": args.duration, "format": suffix, "size_px": cfg.size_px, "fps": cfg.fps,
                "frames": len(frame_steps(len(traj["pos"]), traj["control_dt"], cfg)), "render_s": round(render_s, 1),
                "file_mb": round(out.stat().st_size / 1e6, 2), "fly_s": round(fly_s, 1), "machine": machine,
                "under_target": render_s < TARGET_S,
            }  # fmt: skip
            print(json.dumps(row))


if __name__ == "__main__":
    main()
