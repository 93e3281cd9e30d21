"""Training throughput: GPG updates per second (after compilation) for given robots and worlds per update."""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jax

from swarm_sim.apps.bench import device_name
from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.learn.agents import gpg


def measure(robots: int, worlds: int, updates: int = 5) -> dict:
    tc = dataclasses.replace(TrainConfig(), robots=robots, worlds=worlds)
    agent = gpg.build(tc, PolicyConfig(), SwarmConfig())
    ts = agent.init(0)
    step = jax.jit(agent.update)
    t0 = time.perf_counter()
    ts, _ = jax.block_until_ready(step(ts))
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    for _ in range(updates):
        ts, _ = step(ts)
    jax.block_until_ready(ts)
    wall = (time.perf_counter() - t0) / updates
    env_steps = worlds * tc.horizon * agent.env.cfg.drone.substeps * robots
    return {
        "device": device_name("mjx"),
        "robots": robots,
        "worlds": worlds,
        "horizon": tc.horizon,
        "updates_per_s": round(1 / wall, 3),
        "robot_steps_per_s": round(env_steps / wall),
        "compile_s": round(compile_s, 1),
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--robots", default="3")
    p.add_argument("--worlds", default="256")
    p.add_argument("--updates", type=int, default=5)
    a = p.parse_args()
    for n in map(int, a.robots.split(",")):
        for w in map(int, a.worlds.split(",")):
            print(json.dumps(measure(n, w, a.updates)), flush=True)


if __name__ == "__main__":
    main()
