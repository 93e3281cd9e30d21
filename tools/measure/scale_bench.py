"""Wall time and memory per control step against N: dense vs sparse graph, MJX vs linear physics (docs/scale.md).

    python tools/measure/scale_bench.py --robots 64,256,1024,4096 --modes dense-mjx,sparse-mjx,dense-linear,sparse-linear
    python tools/measure/scale_bench.py --robots 1000,10000,100000 --modes sparse-linear --steps 200   # on a GPU
    python tools/measure/scale_bench.py --robots 10000 --modes sparse-linear --policy default --formation grid

One world of the `random` benchmark scenario (starts and goals at 4 m^2 per robot, paths crossing; or another
`--formation`) flown by the paper's GCN policy (or `--policy`: `default` is `fly`'s, under the shield it was trained
with, as `fly` flies it) for `steps` control steps under one jit (the flight program's own unroll), after
compilation, best of `repeats`. Memory is XLA's own account of the compiled program (arguments + outputs + temporaries, which
is what the device must hold), plus the process's peak RSS. One JSON row per (mode, N) on stdout.
"""

from __future__ import annotations

import argparse
import json
import platform
import resource
import time

import jax
import jax.numpy as jnp

from swarm_sim.config.scale import ScaleConfig
from swarm_sim.core.phases import Phases
from swarm_sim.learn import acting
from swarm_sim.learn.controllers import PAPER_POLICY, flight_shield, load_controller
from swarm_sim.task import neighbour_plan, scenarios
from swarm_sim.task.env import SwarmEnv
from swarm_sim.task.formations import build_scenario
from swarm_sim.task.scenarios import fixed_scenario_fn

MODES = {  # name -> (sparse graph, linear physics)
    "dense-mjx": (False, False),
    "sparse-mjx": (True, False),
    "dense-linear": (False, True),
    "sparse-linear": (True, True),
}


def scale_for(mode: str) -> ScaleConfig:
    sparse, lin = MODES[mode]
    return ScaleConfig(sparse_from=1 if sparse else 10**9, linear_from=1 if lin else 10**9)


def measure(robots: int, mode: str, steps: int, repeats: int, checkpoint: str = PAPER_POLICY, formation: str = "random") -> dict:
    path = None if checkpoint == "default" else checkpoint  # the paper's k = 2 GCN is what docs/scale.md measured first
    policy_of, params, swarm, _ = load_controller("learned", path, None, robots)
    phases = Phases()
    scn = phases.call("scenario", build_scenario, robots, formation, seed=0)
    scale = phases.call("plan", neighbour_plan.plan, scn.starts, scn.goals, swarm, scale_for(mode))
    d, shield = swarm.drone, flight_shield("learned", path, None)
    env = SwarmEnv(robots, fixed_scenario_fn(scn.starts, scn.goals, d.dim, d.altitude), swarm, scale=scale, shield=shield)
    policy = policy_of(params)

    def flight(state, key):
        final, _ = acting.unroll(env, policy, state, key, steps, lambda s, a, n: ())
        return final.pos, final.load

    # the layouts as arguments, not constants of the program (XLA would fold the cell sort of a constant layout)
    layouts = [scenarios.lift(jnp.asarray(p, jnp.float32), d.dim, d.altitude) for p in (scn.starts, scn.goals)]
    state = phases.call("reset", lambda: jax.block_until_ready(jax.jit(env.reset_to)(*layouts)))
    t0 = time.perf_counter()
    compiled = jax.jit(flight).lower(state, jax.random.PRNGKey(1)).compile()
    compile_s = time.perf_counter() - t0
    mem = compiled.memory_analysis()
    best = float("inf")
    for r in range(repeats):
        t0 = time.perf_counter()
        _, load = jax.block_until_ready(compiled(state, jax.random.PRNGKey(1 + r)))
        best = min(best, time.perf_counter() - t0)
    device_bytes = mem.argument_size_in_bytes + mem.output_size_in_bytes + mem.temp_size_in_bytes if mem else None
    stats = jax.devices()[0].memory_stats() or {}  # GPU: the allocator's own peak; None on the CPU
    dt = swarm.drone.control_dt
    return {
        "mode": mode,
        "robots": robots,
        "policy": str(checkpoint),
        "formation": formation,
        "device": f"{jax.devices()[0].platform}:{jax.devices()[0].device_kind}",
        "host": f"{platform.machine()} x{__import__('os').cpu_count()}",
        "steps": steps,
        "ms_per_step": round(1e3 * best / steps, 3),
        "us_per_robot_step": round(1e6 * best / (steps * robots), 4),
        "real_time_factor": round(steps * dt / best, 1),
        "compile_s": round(compile_s, 1),
        "host_s": phases.rounded(),
        "device_mb": None if device_bytes is None else round(device_bytes / 2**20, 2),
        "device_kb_per_robot": None if device_bytes is None else round(device_bytes / robots / 1e3, 2),
        "temp_mb": None if mem is None else round(mem.temp_size_in_bytes / 2**20, 2),
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "device_peak_mb": round(stats["peak_bytes_in_use"] / 2**20, 1) if "peak_bytes_in_use" in stats else None,
        "load": {k: int(v) for k, v in load.items()},
        "cell_m": round(scale.cell, 3) if env.sparse else None,
    }


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", default="64,256,1024,4096")
    p.add_argument("--modes", default="dense-mjx,sparse-mjx,dense-linear,sparse-linear")
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--policy", default=str(PAPER_POLICY), help="a checkpoint, or 'default': fly's, under its shield")
    p.add_argument("--formation", default="random", help="the scenario's formation (fly --formation)")
    args = p.parse_args()
    for n in (int(x) for x in args.robots.split(",")):
        for mode in args.modes.split(","):
            print(json.dumps(measure(n, mode, args.steps, args.repeats, args.policy, args.formation)), flush=True)


if __name__ == "__main__":
    main()
