"""Simulation throughput benchmark: robot-steps per second of MJX and MuJoCo C on the same scenes.

robot-steps/s = worlds x physics steps x robots / wall time, after compilation,
best of `repeats` runs. Engines:
  mjx        the `blocks` engine used everywhere in swarm-sim (one-drone blocks vmapped over worlds x robots),
             through the env's dynamics object: in quadrotor mode the onboard controller runs every physics step
  mjx-swarm  the whole N-drone MJCF in MJX, vmapped over worlds (for comparison; O(N^2) actuator moments)
  mujoco-c   the whole N-drone MJCF in MuJoCo C via `mujoco.rollout` on every core
mjx-swarm and mujoco-c hold constant controls (in quadrotor mode: hover thrusts, no onboard controller).
Both modes step the same physics clock, so their robot-steps/s compare per simulated second.
"""

from __future__ import annotations

import os
import platform
import time
from collections.abc import Iterable

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from tqdm import tqdm

from swarm_sim.config import SwarmConfig
from swarm_sim.sim import physics as sim
from swarm_sim.sim._mjx import mjx
from swarm_sim.sim.dynamics import dynamics_for
from swarm_sim.sim.quadrotor import hover_thrust
from swarm_sim.sim.scene import compile_model

ENGINES = ("mjx", "mjx-swarm", "mujoco-c")
DEFAULT_BATCH_ROBOTS = (1024, 16384)  # robots per batch; worlds = batch / N
MJX_SWARM_MAX_ROBOTS = 101  # beyond this the whole-scene MJX model takes minutes to compile


def default_worlds(robots: int) -> list[int]:
    return sorted({max(1, round(b / robots)) for b in DEFAULT_BATCH_ROBOTS})


def device_name(engine: str) -> str:
    if engine == "mujoco-c":
        return f"{platform.processor() or platform.machine()} x{os.cpu_count()} cores"
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', d.platform)}"


def _best_of(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_mjx_blocks(robots: int, worlds: int, steps: int, swarm: SwarmConfig, repeats: int = 3) -> tuple[float, float]:
    drone, dynamics = swarm.drone, dynamics_for(swarm)
    batch = worlds * robots
    key = jax.random.PRNGKey(0)
    pos = jax.random.uniform(key, (batch, drone.dim), minval=-10, maxval=10)
    cmd = jax.random.uniform(jax.random.fold_in(key, 1), (batch, drone.dim), minval=-1, maxval=1)
    data, onboard = dynamics.init(pos, jnp.zeros_like(pos))
    run = jax.jit(lambda d, o, c: dynamics.advance(d, o, c, steps))
    return _time_jitted(run, (data, onboard, cmd), repeats)


def bench_mjx_swarm(robots: int, worlds: int, steps: int, swarm: SwarmConfig, repeats: int = 3) -> tuple[float, float]:
    m = _scene(robots, swarm)
    mx = mjx.put_model(m)
    step = sim.swarm_step_fn(mx, steps)
    data = jax.vmap(lambda _: _hovering(mjx.make_data(mx), swarm))(jnp.arange(worlds))
    return _time_jitted(jax.jit(jax.vmap(step)), (data, jnp.asarray(_controls(m, worlds, swarm)[:, 0])), repeats)


def _scene(robots: int, swarm: SwarmConfig):
    return compile_model(robots, swarm.drone, dynamics=swarm.dynamics, quad=swarm.quadrotor)


def _controls(m, worlds: int, swarm: SwarmConfig) -> np.ndarray:
    """(worlds, 1, nu) constant controls: random velocity commands, or every rotor at hover thrust."""
    if swarm.dynamics == "quadrotor":
        return np.full((worlds, 1, m.nu), hover_thrust(swarm.drone))
    return np.random.default_rng(0).uniform(-1, 1, (worlds, 1, m.nu))


def _hovering(data, swarm: SwarmConfig):
    """Rotors spun up to hover (their lagged thrust is the activation); velocity mode has no activations."""
    return data.replace(act=jnp.full_like(data.act, hover_thrust(swarm.drone))) if swarm.dynamics == "quadrotor" else data


def _time_jitted(run, args: tuple, repeats: int) -> tuple[float, float]:
    """(best wall time after compilation, compile time) of a jitted function."""
    t0 = time.perf_counter()
    jax.block_until_ready(run(*args))
    compile_s = time.perf_counter() - t0
    return _best_of(lambda: jax.block_until_ready(run(*args)), repeats), compile_s


def bench_mujoco_c(robots: int, worlds: int, steps: int, swarm: SwarmConfig, repeats: int = 3) -> tuple[float, float]:
    m = _scene(robots, swarm)
    nthread = os.cpu_count() or 1
    datas = [mujoco.MjData(m) for _ in range(nthread)]
    datas[0].act[:] = hover_thrust(swarm.drone) if swarm.dynamics == "quadrotor" else 0.0
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state0 = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, datas[0], state0, spec)
    initial = np.tile(state0, (worlds, 1))
    control = np.repeat(_controls(m, worlds, swarm), steps, axis=1)
    with mj_rollout.Rollout(nthread=nthread) as r:
        t0 = time.perf_counter()
        r.rollout(m, datas, initial, control, nstep=steps)
        first = time.perf_counter() - t0
        wall = min(first, _best_of(lambda: r.rollout(m, datas, initial, control, nstep=steps), max(1, repeats - 1)))
    return wall, 0.0


RUNNERS = {"mjx": bench_mjx_blocks, "mjx-swarm": bench_mjx_swarm, "mujoco-c": bench_mujoco_c}


def run_bench(
    robots: Iterable[int],
    worlds: Iterable[int] | None,
    steps: int,
    engines: Iterable[str] = ("mjx", "mujoco-c"),
    swarm: SwarmConfig = SwarmConfig(),
    progress: bool = True,
) -> list[dict]:
    """One row per (engine, robots, worlds)."""
    from swarm_sim.core.errors import UserError

    engines = tuple(engines)
    for e in engines:
        if e not in RUNNERS:
            raise UserError(f"unknown engine {e!r}: choose from {', '.join(ENGINES)}")
    jobs = []
    for n in robots:
        for w in worlds or default_worlds(n):
            for e in engines:
                if e == "mjx-swarm" and n > MJX_SWARM_MAX_ROBOTS:
                    continue
                jobs.append((e, n, w))
    rows = []
    for e, n, w in tqdm(jobs, desc="bench", disable=not progress):
        wall, compile_s = RUNNERS[e](n, w, steps, swarm)
        rows.append(
            {
                "engine": e,
                "dynamics": swarm.dynamics,
                "device": device_name(e),
                "robots": n,
                "worlds": w,
                "steps": steps,
                "physics_hz": round(swarm.drone.physics_hz, 3),
                "robot_steps_per_s": round(w * steps * n / wall),
                "drone_seconds_per_s": round(w * steps * n * swarm.drone.physics_dt / wall, 1),
                "wall_s": round(wall, 4),
                "compile_s": round(compile_s, 2),
                "us_per_robot_step": round(1e6 * wall / (w * steps * n), 4),
            }
        )
    return rows


def format_table(rows: list[dict]) -> str:
    head = (
        f"{'engine':<10} {'dynamics':<9} {'device':<28} {'Hz':>5} {'robots':>6} {'worlds':>7} {'steps':>6} "
        f"{'robot-steps/s':>14} {'drone-s/s':>10} {'us/robot-step':>13} {'compile s':>9}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['engine']:<10} {r['dynamics']:<9} {r['device'][:28]:<28} {r['physics_hz']:>5g} {r['robots']:>6} "
            f"{r['worlds']:>7} {r['steps']:>6} {r['robot_steps_per_s']:>14,} {r['drone_seconds_per_s']:>10,.0f} "
            f"{r['us_per_robot_step']:>13.4f} {r['compile_s']:>9.1f}"
        )
    return "\n".join(lines)
