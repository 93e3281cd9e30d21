"""Sweep GPG training settings: many (seed, initial log-std) variants trained at once, vmapped in one program.

Used to choose the training defaults for 5 and 10 robots (docs/results.md, "Training at larger N"; rows measured on the
2-core CPU). Every variant is a full GPG run (same code as `swarm-sim train`, `train.build`), only batched into
one program. Prints one JSON line per evaluation and writes them all to --out.

    python tools/measure/sweep_train.py --robots 5 --lr 3e-3 --log-stds=-0.7,-1.5 --seeds 0,1 --updates 400 --out sweep.jsonl
"""

from __future__ import annotations

import argparse
import itertools
import json
import time

import jax
import jax.numpy as jnp

from swarm_sim.config import PolicyConfig, SwarmConfig, TrainConfig
from swarm_sim.learn.acting import eval_stats
from swarm_sim.learn.agents import gpg
from swarm_sim.learn.agents.common import HELD_OUT_SEED


def floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=5)
    p.add_argument("--hops", type=int, default=2)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--hidden", type=lambda t: tuple(int(v) for v in t.split(",")), default=PolicyConfig.hidden)
    p.add_argument("--activation", default=PolicyConfig.activation)
    p.add_argument("--log-stds", type=floats, default=[-0.7, -1.2, -1.6, -2.0])
    p.add_argument("--seeds", type=lambda t: [int(v) for v in t.split(",")], default=[0, 1])
    p.add_argument("--updates", type=int, default=400)
    p.add_argument("--worlds", type=int, default=256)
    p.add_argument("--swap-fraction", type=float, default=TrainConfig.swap_fraction)
    p.add_argument("--margin", type=float, default=TrainConfig.collision_margin)
    p.add_argument("--static", action="store_true", help="keep each world's first graph while training")
    p.add_argument("--eval-every", type=int, default=50)
    p.add_argument("--out", default="sweep.jsonl")
    a = p.parse_args()

    tc = TrainConfig(
        robots=a.robots,
        worlds=a.worlds,
        updates=a.updates,
        lr=a.lr,
        swap_fraction=a.swap_fraction,
        collision_margin=a.margin,
        static_graph=a.static,
    )
    variants = list(itertools.product(a.seeds, a.log_stds))
    agent = gpg.build(tc, PolicyConfig(hops=a.hops, hidden=a.hidden, activation=a.activation), SwarmConfig())

    def init(seed: int, log_std: float):
        ts = agent.init(seed)
        params = jax.tree_util.tree_map_with_path(
            lambda path, x: jnp.full_like(x, log_std) if "log_std" in jax.tree_util.keystr(path) else x, ts.params
        )
        return ts.replace(params=params, opt_state=agent.init(seed).opt_state)

    ts = jax.tree.map(lambda *xs: jnp.stack(xs), *[init(s, ls) for s, ls in variants])
    update = jax.jit(jax.vmap(agent.update))
    evaluate = jax.jit(jax.vmap(agent.evaluate, in_axes=(0, None)))
    eval_keys, held_keys = agent.eval_keys(), agent.eval_keys(HELD_OUT_SEED)
    setting = {
        "robots": a.robots,
        "hops": a.hops,
        "hidden": a.hidden,
        "activation": a.activation,
        "lr": a.lr,
        "swap": a.swap_fraction,
        "margin": a.margin,
        "dynamic": not a.static,
        "worlds": a.worlds,
    }
    t0 = time.perf_counter()
    with open(a.out, "a") as log:
        for u in range(a.updates):
            ts, stats = update(ts)
            if (u + 1) % a.eval_every and u + 1 != a.updates:
                continue
            keys = held_keys if u + 1 == a.updates else eval_keys
            summ = evaluate(ts.params, keys)
            for i, (seed, ls) in enumerate(variants):
                row = {
                    **setting,
                    "seed": seed,
                    "init_log_std": ls,
                    "update": u + 1,
                    "held_out": u + 1 == a.updates,
                    "time_s": round(time.perf_counter() - t0, 1),
                    "train_reward": round(float(stats["reward"][i]), 3),
                    "train_collision_rate": round(float(stats["collision_rate"][i]), 4),
                    **eval_stats(jax.tree.map(lambda x, i=i: x[i], summ)),
                }
                print(json.dumps(row), flush=True)
                log.write(json.dumps(row) + "\n")


if __name__ == "__main__":
    main()
