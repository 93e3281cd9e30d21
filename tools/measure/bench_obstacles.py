"""Time one control step of a large swarm with and without a forest (the cost of the obstacle metric).

    python tools/measure/bench_obstacles.py [--robots 1024] [--density 0.1] [--steps 50]

Random crossings (`fly --formation random`) under go-to-goal, the sparse path from 1,024 robots as `fly` builds it;
`--steps` steps under one jit, best of 3 after a warm-up. Prints one JSON row per case: obstacles, ms per step.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time

import jax

from swarm_sim.config import SwarmConfig
from swarm_sim.config.obstacles import ObstacleConfig
from swarm_sim.config.scale import ScaleConfig
from swarm_sim.control.goto import goto_policy_fn
from swarm_sim.task import neighbour_plan
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.formations import build_scenario
from swarm_sim.task.obstacle_layouts import layout_obstacles
from swarm_sim.task.scenarios import fixed_scenario_fn


def step_ms(env: SwarmEnv, steps: int) -> float:
    policy = goto_policy_fn(env.cfg.drone)
    run = jax.jit(lambda s, keys: jax.lax.scan(lambda s, k: (env.step(s, policy(s, k)), None), s, keys)[0])
    state, keys = env.reset(jax.random.PRNGKey(0)), jax.random.split(jax.random.PRNGKey(1), steps)
    jax.block_until_ready(run(state, keys))
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        jax.block_until_ready(run(state, keys))
        best = min(best, time.perf_counter() - t0)
    return best / steps * 1e3


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=1024)
    p.add_argument("--density", type=float, default=ObstacleConfig().density)
    p.add_argument("--steps", type=int, default=50)
    args = p.parse_args()
    swarm, scn = SwarmConfig(), build_scenario(args.robots, "random", seed=1)
    cfg = dataclasses.replace(ObstacleConfig(), density=args.density)
    forest = layout_obstacles("forest", scn.starts, scn.goals, 1, swarm.drone.collision_radius + cfg.clearance, cfg)
    scale = neighbour_plan.plan(scn.starts, scn.goals, swarm, ScaleConfig())
    for obstacles in (None, forest):
        env = SwarmEnv(args.robots, fixed_scenario_fn(scn.starts, scn.goals), swarm, scale=scale, obstacles=obstacles)
        count = 0 if obstacles is None else obstacles.count
        row = {"robots": args.robots, "sparse": env.sparse, "obstacles": count, "ms_per_step": round(step_ms(env, args.steps), 2)}
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
