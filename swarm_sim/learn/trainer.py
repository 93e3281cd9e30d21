"""THE host training loop, for every algorithm: an Agent's jitted update, logs, evaluations and checkpoints.

A run folder holds config.json, metrics.jsonl (one row per update: update, time_s, the update's stats and, on
evaluation updates, eval_success/eval_collisions/eval_at_goal/eval_reward), checkpoint.msgpack (latest, for
--resume), best.msgpack (the best evaluation so far: what `fly --policy RUN` flies), curve.png and summary.json
(the held-out evaluation of best.msgpack on fresh scenarios). Ctrl-C saves a checkpoint that matches the log.
What an app adds (recordings) comes in through `Hooks`; this module imports no app.
With several processes every one runs this loop on the same numbers and `RunFolder` lets only the writer write.
"""

from __future__ import annotations

import contextlib
import io
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
from tqdm import tqdm

from swarm_sim.config import to_dict
from swarm_sim.io_utils import atomic_output, atomic_write_text
from swarm_sim.learn import checkpoint, parallel
from swarm_sim.learn.acting import eval_stats
from swarm_sim.learn.agents.common import EVAL_SEED, HELD_OUT_SEED, Agent, TrainState

CHECKPOINT = checkpoint.CHECKPOINT_NAME
BEST = "best.msgpack"
METRICS = "metrics.jsonl"
__all__ = ["train", "read_metrics", "write_curve", "EVAL_SEED", "HELD_OUT_SEED", "CHECKPOINT", "BEST", "METRICS", "Hooks"]


@dataclass(frozen=True)
class Hooks:
    """What an app adds to a run without the trainer importing it."""

    on_evaluation: Callable[[int, Any], None] | None = None
    """(update, params) after every evaluation: e.g. record an evaluation flight."""
    on_finish: Callable[[Path], None] | None = None
    """(run folder) once summary.json is written: e.g. record the training scalars."""


def run_config(agent: Agent) -> dict[str, Any]:
    """config.json: the algorithm and every config it was built from."""
    return {
        "algorithm": agent.algorithm,
        "train": to_dict(agent.train_cfg),
        "policy": to_dict(agent.policy_cfg),
        "swarm": to_dict(agent.swarm),
        "agent": to_dict(agent.agent_cfg) if agent.agent_cfg is not None else None,
    }


class RunFolder:
    """The run folder's files, written by the writer process only: on any other, every method here writes nothing.

    With several processes (learn/distributed.py) each one runs the whole loop on the same numbers; who writes is
    decided here and nowhere else in the trainer.
    """

    def __init__(self, path: Path, agent: Agent, writer: bool):
        self.path, self.agent, self.writer = path, agent, writer

    def create(self) -> None:
        if self.writer:
            self.path.mkdir(parents=True, exist_ok=False)
            atomic_write_text(self.path / "config.json", json.dumps(run_config(self.agent), indent=2))

    def metrics_log(self):
        """The open metrics.jsonl to append rows to (a sink that keeps nothing on other processes)."""
        return open(self.path / METRICS, "a") if self.writer else contextlib.nullcontext(io.StringIO())

    def save(self, name: str, ts: TrainState, meta: dict) -> None:
        if self.writer:
            a = self.agent
            checkpoint.save(
                self.path / name, ts.params, a.policy_cfg, a.swarm, a.train_cfg, ts.opt_state, int(ts.update), ts.key, meta,
                algorithm=a.algorithm, agent=a.agent_cfg,
            )  # fmt: skip

    def write_summary(self, summary: dict) -> None:
        if self.writer:
            atomic_write_text(self.path / "summary.json", json.dumps(summary, indent=2))
            write_curve(self.path, self.agent.algorithm)


def start(folder: RunFolder, agent: Agent, resume: bool) -> tuple[TrainState, dict | None, Any]:
    """(initial or resumed train state, best evaluation so far, its parameters); a new run writes config.json.

    Resuming, every process reads the checkpoint and best.msgpack (if there is one yet).
    """
    ts = agent.init(agent.train_cfg.seed)
    if not resume:
        folder.create()
        return ts, None, None
    blob = checkpoint.load(folder.path / CHECKPOINT)
    checkpoint.check_algorithm(blob, agent.algorithm, folder.path / CHECKPOINT)
    best_params = best_of(folder.path, agent) if (folder.path / BEST).is_file() else None
    ts = TrainState(
        params=checkpoint.restore_params(blob, ts.params),
        opt_state=checkpoint.restore_opt_state(blob, ts.opt_state),
        key=jnp.asarray(blob["key"], jnp.uint32),
        update=jnp.array(blob["update"]),
    )
    return ts, blob["meta"].get("best_eval"), best_params


def best_of(run: Path, agent: Agent):
    """The parameters of the run's best.msgpack."""
    return checkpoint.restore_params(checkpoint.load(run / BEST), agent.init(0).params)


def better(a: dict, b: dict | None) -> bool:
    """Is evaluation `a` at least as good as `b`: higher success, then fewer collisions (ties go to the later one)."""
    return b is None or (a["eval_success"], -a["eval_collisions"]) >= (b["eval_success"], -b["eval_collisions"])


def train(
    run_dir: str | Path,
    agent: Agent,
    resume: bool = False,
    progress: bool = True,
    hooks: Hooks = Hooks(),
    update_fn: Callable | None = None,
    writer: bool = True,
) -> dict[str, Any]:
    """Train (or resume) `agent` in `run_dir` up to train_cfg.updates; returns the summary (summary.json).

    `update_fn` is jax.jit(agent.update) when the caller already compiled it (eval reuses one per setting).
    `writer` False: one of several processes that is not process 0; it computes the same numbers (and returns the
    same summary) but writes no file, runs no hook (hooks write recordings) and shows no progress bar.
    Ctrl-C saves a checkpoint and re-raises KeyboardInterrupt.
    """
    folder, tc = RunFolder(Path(run_dir), agent, writer), agent.train_cfg
    hooks = hooks if writer else Hooks()
    ts, best, best_params = start(folder, agent, resume)
    update_fn = update_fn or jax.jit(agent.update)
    eval_keys = agent.eval_keys()
    state = {"ts": ts, "best": best, "best_params": best_params, "last_eval": {}}
    t0 = time.perf_counter()
    bar = tqdm(total=tc.updates, initial=int(ts.update), disable=not (progress and writer), unit="upd", dynamic_ncols=True)
    bar.set_description(f"train {agent.algorithm}")

    def checkpoint_now(name: str) -> None:
        folder.save(name, state["ts"], {"last_eval": state["last_eval"], "best_eval": state["best"]})

    try:
        with folder.metrics_log() as log:
            for u in range(int(ts.update), tc.updates):
                row, new_ts = one_update(agent, update_fn, state, eval_keys, u, t0)
                log.write(json.dumps(row) + "\n")
                log.flush()
                state["ts"] = new_ts  # only once its row is logged: Ctrl-C saves a checkpoint that matches the log
                if "eval_success" in row:
                    after_evaluation(state, checkpoint_now, hooks, u + 1)
                bar.update(1)
                last = state["last_eval"]
                bar.set_postfix(
                    reward=f"{row['reward']:.2f}",
                    success=f"{last.get('eval_success', float('nan')):.2f}",
                    collisions=last.get("eval_collisions", "-"),
                )
    except KeyboardInterrupt:
        bar.close()
        checkpoint_now(CHECKPOINT)
        raise
    bar.close()
    checkpoint_now(CHECKPOINT)
    summary = finish(folder, agent, state, time.perf_counter() - t0)
    if hooks.on_finish is not None:
        hooks.on_finish(folder.path)
    return summary


def one_update(agent: Agent, update_fn, state: dict, eval_keys, u: int, t0: float) -> tuple[dict, TrainState]:
    """Update u + 1: (its metrics row, with the evaluation on evaluation updates; the new train state)."""
    tc = agent.train_cfg
    new_ts, stats = update_fn(state["ts"])
    stats = parallel.to_host(stats)
    row = {"update": u + 1, "time_s": round(time.perf_counter() - t0, 2), **{k: float(v) for k, v in stats.items()}}
    if (u + 1) % tc.eval_every == 0 or u + 1 == tc.updates:
        state["last_eval"] = {"update": u + 1, **eval_stats(parallel.to_host(agent.evaluate(new_ts.params, eval_keys)))}
        row.update(state["last_eval"])
    return row, new_ts


def after_evaluation(state: dict, checkpoint_now, hooks: Hooks, update: int) -> None:
    """Once an evaluation's row is in the log: the best and latest checkpoints, then the app's hook.

    The row is written first, so Ctrl-C or a kill anywhere leaves a checkpoint no newer than the log.
    """
    if better(state["last_eval"], state["best"]):
        state["best"], state["best_params"] = state["last_eval"], state["ts"].params
        checkpoint_now(BEST)
    checkpoint_now(CHECKPOINT)  # a crash or kill loses at most eval_every updates
    if hooks.on_evaluation is not None:
        hooks.on_evaluation(update, parallel.to_host(state["ts"].params))


def finish(folder: RunFolder, agent: Agent, state: dict, wall: float) -> dict[str, Any]:
    """Held-out evaluation of the best parameters (those of best.msgpack) on fresh scenarios, summary.json, the curve."""
    tc = agent.train_cfg
    params = state["best_params"] if state["best_params"] is not None else best_of(folder.path, agent)
    held_out = parallel.to_host(agent.evaluate(params, agent.eval_keys(HELD_OUT_SEED)))
    summary = {
        "algorithm": agent.algorithm,
        "updates": tc.updates,
        "wall_s": round(wall, 1),
        "best": state["best"],
        **eval_stats(held_out, prefix="held_out_"),
        "held_out_episodes": tc.eval_episodes,
        "held_out_seed": HELD_OUT_SEED,
    }
    folder.write_summary(summary)
    return summary


def read_metrics(run: Path) -> list[dict]:
    path = run / METRICS
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []


def write_curve(run: Path, algorithm: str = "gpg") -> Path:
    """Training-curve PNG: mean reward per update and evaluation success."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = read_metrics(run)
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ax[0].plot([r["update"] for r in rows], [r["reward"] for r in rows], lw=0.8)
    ax[0].set(xlabel="update", ylabel="mean reward per step", title=f"{algorithm.upper()} training reward")
    ev_rows = [r for r in rows if "eval_success" in r]
    ax[1].plot([r["update"] for r in ev_rows], [r["eval_success"] for r in ev_rows], marker="o")
    ax[1].set(xlabel="update", ylabel="success rate", ylim=(-0.02, 1.02), title="evaluation (mean action)")
    fig.tight_layout()
    out = run / "curve.png"
    with atomic_output(out) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return out
