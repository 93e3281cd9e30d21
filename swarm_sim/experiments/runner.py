"""Training the matrix's runs into a results folder: runs/<id>/ per run, every algorithm through the one trainer
(learn/trainer.py: config.json, metrics.jsonl, checkpoint.msgpack, best.msgpack, summary.json; curve.png by
plots.curve_hooks, as for `swarm-sim train`), plus record.json once a run is done, which --resume and --shard reuse
when the settings match.

Runs that differ only in their seed share one compiled update.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import creatable_folder
from swarm_sim.experiments.matrix import Matrix, RunSpec, training_runs
from swarm_sim.experiments.provenance import training_machine

RECORD = "record.json"  # written into a run folder once its training and held-out test are done


def run_settings(m: Matrix) -> dict[str, Any]:
    """The matrix settings a training run depends on (besides its spec): a reused run must match them all."""
    keys = ("updates", "worlds", "horizon", "eval_every", "eval_episodes", "ppo_lr", "ppo_epochs", "ppo_minibatches", "ppo_clip")
    return {k: getattr(m, k) for k in keys} | {"dynamics": m.dynamics}


RECORD_KEYS = ("id", "settings", "rewards", "final_reward", "held_out_success", "held_out_collisions", "wall_s")
"""Keys a record.json must hold to be reused (train_one writes them all)."""


def reusable_records(m: Matrix, runs_dir: Path) -> dict[str, dict[str, Any]]:
    """{run id: record} of the finished runs in runs_dir; a UserError if one was trained with other settings, or its
    record.json is not one train_one wrote (truncated, hand-edited)."""
    found = {}
    for path in sorted(runs_dir.glob(f"*/{RECORD}")):
        rec = read_record(path)
        if {"dynamics": "velocity", **rec.get("settings", {})} != run_settings(m):  # records before --dynamics: velocity
            raise UserError(
                f"run {path.parent.name} in {runs_dir.parent} was trained with other settings ({rec.get('settings')}): "
                "use the same flags as the first run, or a new --out"
            )
        found[rec["id"]] = rec
    return found


def read_record(path: Path) -> dict[str, Any]:
    """One run's record.json, checked to be a map with every key of RECORD_KEYS and the id of its folder."""
    fix = f"remove the folder {path.parent} to train that run again"
    try:
        rec = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path} is unreadable ({type(exc).__name__}): {fix}") from None
    if not isinstance(rec, dict) or any(k not in rec for k in RECORD_KEYS) or rec["id"] != path.parent.name:
        raise UserError(f"{path} is not a run record written by swarm-sim eval: {fix}")
    return rec


def final_reward(rewards: list[float]) -> float:
    """Mean training reward over the last tenth of the updates (at least one): the end of the curve, less noisy."""
    k = max(1, len(rewards) // 10)
    return float(sum(rewards[-k:]) / k)


def prepare_out(out: str, reuse: bool = False, writer: bool = True, runs: bool = True) -> Path:
    """A new or empty results folder (with an empty runs/ for the training runs if `runs`); never writes into one that
    holds results, unless `reuse` (--resume, --shard).

    A folder holding only an empty runs/ (what an eval stopped before its first run leaves) counts as empty.
    Not the `writer` (a process other than 0 of several): the path only, nothing checked or created.
    """
    path = Path(out)
    if not writer:
        return path
    made = check_out(out, reuse, runs)
    try:
        made.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"cannot create results folder {path} ({exc.strerror}): choose a writable --out") from None
    return path


def check_out(out: str, reuse: bool = False, runs: bool = False) -> Path:
    """The folder `prepare_out` would create (out, or out/runs with `runs`), checked as it checks it; nothing is
    created."""
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise UserError(f"--out {path} is a file: give a folder for the results")
    if not reuse and path.is_dir() and not _empty_results(path):
        raise UserError(
            f"results folder {path} is not empty: choose a new --out, remove the old results, or pass --resume to reuse its runs"
        )
    made = path / "runs" if runs else path
    return creatable_folder(made, f"cannot create results folder {path}")


def _empty_results(path: Path) -> bool:
    entries = list(path.iterdir())
    if not entries:
        return True
    runs = entries[0]
    return len(entries) == 1 and runs.name == "runs" and runs.is_dir() and not any(runs.iterdir())


def train_config(spec: RunSpec, m: Matrix):
    """The TrainConfig of one run: the matrix's budget, the run's robots, seed and training graph."""
    from swarm_sim.config import TrainConfig

    return TrainConfig(
        robots=spec.robots,
        worlds=m.worlds,
        updates=m.updates,
        horizon=m.horizon,
        seed=spec.seed,
        eval_every=m.eval_every,
        eval_episodes=m.eval_episodes,
        static_graph=not spec.dynamic,
    )


def agent_config(algo: str, m: Matrix):
    """The algorithm's own config: PPO's from the matrix, VPG's defaults (64-64 MLP), None for GPG."""
    from swarm_sim.config.agents import PPOConfig, VPGConfig

    if algo == "ppo":
        return PPOConfig(lr=m.ppo_lr, epochs=m.ppo_epochs, minibatches=m.ppo_minibatches, clip=m.ppo_clip)
    return VPGConfig() if algo == "vpg" else None


def agent_and_update(spec: RunSpec, m: Matrix):
    """(the run's Agent, its jitted update); the update and the evaluator are traced once per setting in a process
    (learn/flights.shared) and shared across seeds and across `eval` calls (a --shard and its --resume in one process).

    The Agent is built with the run's own TrainConfig, seed included: the trainer calls agent.init(train_cfg.seed)
    and writes train_cfg into config.json and the checkpoints. The jitted update and evaluator may still come from
    an Agent built for another seed: they close over the TrainConfig, but no algorithm reads train_cfg.seed inside
    them (a seed enters only through init(seed): the parameters and the training key in the TrainState), so the
    programs of every seed of one setting are the same functions, and the key leaves the seed out.
    """
    import jax

    from swarm_sim.config import PolicyConfig, SwarmConfig
    from swarm_sim.core.compiling import jit_for
    from swarm_sim.learn.agents.common import build_agent
    from swarm_sim.learn.flights import shared

    tc, swarm, agent_cfg = train_config(spec, m), SwarmConfig(dynamics=m.dynamics), agent_config(spec.algo, m)
    policy_cfg = PolicyConfig(hops=spec.hops) if spec.algo == "gpg" else PolicyConfig()
    agent = build_agent(spec.algo, tc, policy_cfg, swarm, agent_cfg)
    key = ("training", spec.algo, dataclasses.replace(tc, seed=0), policy_cfg, swarm, agent_cfg, jax.device_count())
    update_fn, evaluate = shared(key, lambda: (jit_for(agent.update, tc.updates), agent.evaluate))
    return dataclasses.replace(agent, evaluate=evaluate), update_fn


def train_one(spec: RunSpec, m: Matrix, runs_dir: Path, progress: bool, writer: bool = True) -> dict | None:
    """Train one run into runs/<id>/ and return its record (summary numbers and the per-update rewards).

    Not the `writer`: the same training, nothing written, no record (None).
    """
    from swarm_sim.experiments.plots import curve_hooks
    from swarm_sim.learn import trainer

    run = runs_dir / spec.id
    t0 = time.perf_counter()
    agent, update_fn = agent_and_update(spec, m)
    hooks = curve_hooks(agent.algorithm)
    summary = trainer.train(run, agent, progress=progress, hooks=hooks, update_fn=update_fn, writer=writer)
    if not writer:
        return None
    wall = time.perf_counter() - t0
    rewards = [r["reward"] for r in trainer.read_metrics(run)]
    return {
        **dataclasses.asdict(spec),
        "id": spec.id,
        "family": spec.family,
        "dir": str(run.relative_to(runs_dir.parent)),
        "updates": m.updates,
        "worlds": m.worlds,
        "horizon": m.horizon,
        "env_steps": m.worlds * m.horizon * m.updates,
        "rewards": rewards,
        "final_reward": final_reward(rewards),
        "held_out_reward": summary.get("held_out_reward"),
        "held_out_success": summary["held_out_success"],
        "held_out_collisions": summary["held_out_collisions"],
        "held_out_at_goal": summary["held_out_at_goal"],
        "held_out_episodes": summary["held_out_episodes"],
        "wall_s": round(wall, 2),
        "machine": training_machine(),
        "settings": run_settings(m),
    }


def train_all(
    m: Matrix,
    out: Path,
    progress: bool,
    reuse: dict[str, dict] | None = None,
    shard: tuple[int, int] = (0, 1),
    writer: bool = True,
) -> list[dict[str, Any]]:
    """Train the matrix's runs (those of `shard` (i, n): every n-th from the i-th), reusing finished ones in `reuse`.

    A run folder without its record.json is what a killed run leaves: it is removed and trained again. Not the
    `writer` (a process other than 0 of several): the same training, nothing removed or written, no records.
    """
    import shutil

    from tqdm import tqdm

    from swarm_sim.core.io_utils import atomic_write_text

    i, n = shard
    specs = training_runs(m)[i::n]
    reuse = reuse or {}
    records = []
    for spec in tqdm(specs, desc="training runs", unit="run", disable=not progress, dynamic_ncols=True):
        if spec.id in reuse:
            records.append(reuse[spec.id])
            continue
        run = out / "runs" / spec.id
        if not writer:
            train_one(spec, m, out / "runs", progress, writer=False)
            continue
        if run.exists():
            shutil.rmtree(run)
        rec = train_one(spec, m, out / "runs", progress)
        atomic_write_text(run / RECORD, json.dumps(rec))
        records.append(rec)
    return records
