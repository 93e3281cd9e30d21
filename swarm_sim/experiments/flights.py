"""The flights of the matrix, through learn/flights.py's flight program: the reference controllers (goto, reactive)
on the held-out training scenarios, and the transfer flights of goto, reactive and the trained GCN policies.

Few programs compile: every flight at one swarm size runs in one program per controller family (goto is the
reactive controller with its avoidance gain at 0; GCNs with fewer taps fly as the widest GCN with the extra
taps zeroed, the same function), and each flight stops at its own length inside that program.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

from swarm_sim.core import registry
from swarm_sim.experiments.matrix import (
    MAIN_DYNAMIC,
    Cell,
    Matrix,
    RunSpec,
    gcn_label,
    transfer_cells,
    transfer_families,
    transfer_policy_seeds,
)

REFERENCES = ("goto", "reactive")  # the classical controllers, flown as the reactive rule with two sets of gains


def held_out_scenarios(scenario_fn, episodes: int) -> tuple[list, list]:
    """The scenarios the trainer's held-out test flies: env.reset(k_reset) with k_reset, _ = split(key) for its keys."""
    import jax
    import numpy as np

    from swarm_sim.learn.trainer import HELD_OUT_SEED

    keys = jax.random.split(jax.random.PRNGKey(HELD_OUT_SEED), episodes)
    starts, goals = jax.jit(jax.vmap(lambda k: scenario_fn(jax.random.split(k)[0])))(keys)
    return list(np.asarray(starts)[..., :2]), list(np.asarray(goals)[..., :2])


def reference_flights(m: Matrix, robots: int, swarm) -> tuple[list[dict], int]:
    """goto's then reactive's flights on the held-out scenarios of `robots`: (flights.fly_batch's numbers of each
    flight, flights each)."""
    from swarm_sim.config import TrainConfig
    from swarm_sim.control.reactive import GOTO_AS_REACTIVE, REACTIVE, reactive_policy_of
    from swarm_sim.learn import flights
    from swarm_sim.learn.agents.common import training_envs
    from swarm_sim.learn.trainer import HELD_OUT_SEED

    # the training envs: their scenario sampler; the test env flies, the training env's delta (+ margin) gives
    # the training reward of the same flights (the reference lines on the training curves)
    train_env, test_env = training_envs(TrainConfig(robots=robots, horizon=m.horizon, eval_episodes=m.eval_episodes), swarm)
    starts, goals = held_out_scenarios(test_env.scenario_fn, m.eval_episodes)
    run = flights.flights_fn(
        test_env, reactive_policy_of(swarm.drone, swarm.task.delta), batched_params=True, training_delta=train_env.cfg.task.delta
    )
    gains = {"goto": GOTO_AS_REACTIVE, "reactive": REACTIVE}
    total = len(starts) * len(REFERENCES)
    numbers, _ = flights.fly_batch(
        run,
        [gains[c] for c in REFERENCES for _ in starts],
        starts * len(REFERENCES),
        goals * len(REFERENCES),
        [m.horizon] * total,
        [HELD_OUT_SEED] * total,
        swarm,
        step_bucket=1,  # every flight lasts the horizon: run exactly that many steps
    )
    return numbers, len(starts)


def reference_rows(m: Matrix, progress: bool) -> list[dict[str, Any]]:
    """goto and reactive on the held-out training scenarios of every trained swarm size (trainer.HELD_OUT_SEED)."""
    import numpy as np
    from tqdm import tqdm

    from swarm_sim.config import SwarmConfig
    from swarm_sim.learn.trainer import HELD_OUT_SEED

    swarm = SwarmConfig(dynamics=m.dynamics)
    sizes = sorted(set(m.robots_train) | {m.graph_robots, m.hops_robots})  # the sizes of the training tables
    rows = []
    for n in tqdm(sizes, desc="reference controllers", unit="size", disable=not progress, dynamic_ncols=True):
        flights, each = reference_flights(m, n, swarm)
        for c_i, name in enumerate(REFERENCES):
            mine = flights[c_i * each : (c_i + 1) * each]
            rows.append(
                {
                    "controller": name,
                    "robots": n,
                    "episodes": len(mine),
                    "mean_reward": float(np.mean([f["mean_reward"] for f in mine])),
                    "mean_training_reward": float(np.mean([f["mean_training_reward"] for f in mine])),
                    "held_out_success": float(np.mean([f["success"] for f in mine])),
                    "held_out_collisions": int(sum(f["collisions"] for f in mine)),
                    "held_out_at_goal": float(np.mean([f["robots_at_goal"] for f in mine])),
                    "seed": HELD_OUT_SEED,
                }
            )
    return rows


def load_gcn(run_dir: Path):
    """(params, PolicyConfig, flying swarm config) of a run folder's best checkpoint, as `swarm-sim fly` loads it."""
    from swarm_sim.learn import checkpoint, controllers

    _, params, swarm, _ = controllers.load_controller(registry.LEARNED, run_dir, None)
    blob = checkpoint.load(controllers.policy_file(run_dir))
    return params, blob["policy"], swarm


def load_transfer_policies(m: Matrix, runs: list[dict], out: Path, swarm) -> tuple[Any, list[tuple]]:
    """(the widest GCN model, [(label, seed, run folder, its parameters padded to that model)]) for transfer.

    Every policy shares the widths and physics, so all of them fly in one program per swarm size.
    """
    from swarm_sim.learn.networks import make_policy, pad_taps

    families = transfer_families(m)
    loaded = {}
    for robots, hops in families:
        for seed in transfer_policy_seeds(m):
            rec = next(r for r in runs if r["id"] == RunSpec("gpg", robots, hops, MAIN_DYNAMIC, seed).id)
            loaded[(robots, hops, seed)] = (rec["dir"], *load_gcn(out / rec["dir"]))
    policy_cfgs = {cfg for _, _, cfg, _ in loaded.values()}
    if len({(c.hidden, c.init_log_std, c.odd) for c in policy_cfgs}) != 1 or {s for *_, s in loaded.values()} != {swarm}:
        raise RuntimeError("transfer policies differ in widths, oddness or physics: they cannot share one flight program")
    top = max(hops for _, hops in families)
    model = make_policy(dataclasses.replace(next(iter(policy_cfgs)), hops=top), swarm.drone.dim)
    policies = [
        (gcn_label(robots, hops), seed, run_dir, pad_taps(params, cfg.hops, top))
        for (robots, hops, seed), (run_dir, params, cfg, _) in loaded.items()
    ]
    return model, policies


def plan_flights(m: Matrix, swarm) -> tuple[dict, dict, list[Cell], list[dict]]:
    """(scenario per cell, its steps as `swarm-sim fly` would fly it, cells to fly, skipped cells' records)."""
    from swarm_sim.task.formations import build_scenario, episode_steps

    cells = transfer_cells(m)
    scenarios = {c: build_scenario(c.robots, c.formation, c.start, c.seed) for c in cells}
    steps = {c: episode_steps(scenarios[c], swarm) for c in cells}
    too_long = {c for c in cells if m.max_robot_steps and c.robots * steps[c] > m.max_robot_steps}
    skipped = [{**dataclasses.asdict(c), "steps": steps[c], "robot_steps": c.robots * steps[c]} for c in cells if c in too_long]
    return scenarios, steps, [c for c in cells if c not in too_long], skipped


def controller_families(m: Matrix, runs: list[dict], out: Path, swarm) -> list[tuple[Any, list[tuple]]]:
    """[(params -> policy, [(label, policy seed, run folder, params)])]: each family flies in one program per size."""
    from swarm_sim.control.reactive import GOTO_AS_REACTIVE, REACTIVE, reactive_policy_of
    from swarm_sim.learn.networks import actor_policy_of

    model, policies = load_transfer_policies(m, runs, out, swarm)
    classical = [("goto", None, None, GOTO_AS_REACTIVE), ("reactive", None, None, REACTIVE)]
    return [
        (reactive_policy_of(swarm.drone, swarm.task.delta), classical),
        (actor_policy_of(model, swarm.graph.shift, deterministic=True), policies),
    ]


def fly_size(env, family: tuple, cells: list[Cell], scenarios: dict, steps: dict, swarm, bar) -> list[dict]:
    """Every controller of one family on every cell of one swarm size, in one flight program."""
    from swarm_sim.learn import flights

    policy_of, controllers = family
    jobs = [(ctrl, c) for ctrl in controllers for c in cells]
    numbers, _ = flights.fly_batch(
        flights.flights_fn(env, policy_of, batched_params=True),
        [ctrl[3] for ctrl, _ in jobs],
        [scenarios[c].starts for _, c in jobs],
        [scenarios[c].goals for _, c in jobs],
        [steps[c] for _, c in jobs],
        [c.seed for _, c in jobs],
        swarm,
        bar,
    )
    return [
        flights.flight_summary(
            res, robots=c.robots, seed=c.seed, steps=steps[c], control_dt=swarm.drone.control_dt, formation=c.formation,
            start=c.start, controller=label, policy_seed=seed, policy_run=run_dir,
        )
        for ((label, seed, run_dir, _), c), res in zip(jobs, numbers, strict=True)
    ]  # fmt: skip


def transfer_all(m: Matrix, runs: list[dict], out: Path, progress: bool) -> tuple[list[dict], list[dict]]:
    """Fly every transfer cell with goto, reactive and each GCN policy (every training seed). (flights, skipped)."""
    from tqdm import tqdm

    from swarm_sim.config import SwarmConfig
    from swarm_sim.task.env import SwarmEnv
    from swarm_sim.task.scenarios import fixed_scenario_fn

    swarm = SwarmConfig(dynamics=m.dynamics)
    families = controller_families(m, runs, out, swarm)
    scenarios, steps, flown, skipped = plan_flights(m, swarm)
    per_cell = sum(len(controllers) for _, controllers in families)
    bar = tqdm(total=len(flown) * per_cell, desc="transfer flights", unit="flight", disable=not progress, dynamic_ncols=True)
    flights = []
    for n in m.transfer_robots:
        mine = [c for c in flown if c.robots == n]
        if not mine:
            continue
        env = SwarmEnv(n, fixed_scenario_fn(scenarios[mine[0]].starts, scenarios[mine[0]].goals), swarm)
        bar.set_postfix(robots=n)
        for family in families:
            flights += fly_size(env, family, mine, scenarios, steps, swarm, bar)
    bar.close()
    return flights, skipped
