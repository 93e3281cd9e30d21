"""THE host training loop, for every algorithm: an Agent's jitted update, logs, evaluations and checkpoints.

A run folder holds config.json, metrics.jsonl (one row per update: update, time_s, the update's stats and, on
evaluation updates, eval_success/eval_collisions/eval_at_goal/eval_reward), checkpoint.msgpack (latest, for
--resume), best.msgpack (the best evaluation so far: what `fly --policy RUN` flies), curve.png and summary.json
(the held-out evaluation of best.msgpack on fresh scenarios). Ctrl-C or SIGTERM saves a checkpoint that matches the
log; NaN or inf in an update stops the run (Diverged, a UserError) before anything of that update is logged or saved.
What an app adds (recordings) comes in through `Hooks`; this module imports no app.
With several processes every one runs this loop on the same numbers and `RunFolder` lets only the writer write.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
from tqdm import tqdm

from swarm_sim import interrupts
from swarm_sim.config import to_dict
from swarm_sim.errors import UserError
from swarm_sim.io_utils import atomic_folder, atomic_output, atomic_write_text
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

    def create(self, ts: TrainState) -> None:
        if self.writer:
            create_run_folder(self.path, self.agent, ts)

    def truncate_metrics(self, update: int) -> None:
        if self.writer:
            truncate_metrics(self.path, update)

    def metrics_log(self):
        """The open metrics.jsonl to append rows to (a sink that keeps nothing on other processes)."""
        return open(self.path / METRICS, "a") if self.writer else contextlib.nullcontext(io.StringIO())

    def save(self, name: str, ts: TrainState, meta: dict) -> None:
        if self.writer:
            save(self.path / name, self.agent, ts, meta)

    def write_summary(self, summary: dict) -> None:
        if self.writer:
            atomic_write_text(self.path / "summary.json", json.dumps(summary, indent=2))
            write_curve(self.path, self.agent.algorithm)


def save(path: Path, agent: Agent, ts: TrainState, meta: dict) -> None:
    checkpoint.save(
        path, ts.params, agent.policy_cfg, agent.swarm, agent.train_cfg, ts.opt_state, int(ts.update), ts.key, meta,
        algorithm=agent.algorithm, agent=agent.agent_cfg,
    )  # fmt: skip


def start(folder: RunFolder, agent: Agent, resume: bool) -> tuple[TrainState, dict | None, Any]:
    """(initial or resumed train state, best evaluation so far, its parameters).

    A new run folder appears whole (io_utils.atomic_folder): config.json and checkpoint.msgpack at update 0 together,
    so an interrupt at any moment leaves either no run folder or one that `--resume` continues. (Only SIGKILL during
    those few milliseconds can leave a hidden `.RUN.*.tmp` folder beside it; delete it.)
    A resumed run's metrics.jsonl is cut back to the checkpoint's update: rows logged after it (by a run killed
    without its Ctrl-C checkpoint) are trained again and must not appear twice.
    Resuming, every process reads the checkpoint and best.msgpack (if there is one yet); only the writer creates
    the folder or cuts the log.
    """
    ts = agent.init(agent.train_cfg.seed)
    if not resume:
        folder.create(ts)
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
    folder.truncate_metrics(blob["update"])
    return ts, blob["meta"].get("best_eval"), best_params


def best_of(run: Path, agent: Agent):
    """The parameters of the run's best.msgpack."""
    return checkpoint.restore_params(checkpoint.load(run / BEST), agent.init(0).params)


def create_run_folder(run: Path, agent: Agent, ts: TrainState) -> None:
    """config.json, the update-0 checkpoint and an empty log, appearing together as `run` (which must not exist)."""
    with atomic_folder(run) as tmp:
        atomic_write_text(tmp / "config.json", json.dumps(run_config(agent), indent=2))
        save(tmp / CHECKPOINT, agent, ts, {"last_eval": {}, "best_eval": None})
        (tmp / METRICS).touch()


def truncate_metrics(run: Path, update: int) -> None:
    """Keep the rows of metrics.jsonl up to `update` (and drop a line torn by a kill mid-write)."""
    path = run / METRICS
    if not path.exists():
        return
    lines = path.read_text().splitlines()
    kept = [line for line in lines if _row_update(line) is not None and _row_update(line) <= update]
    if kept != lines:
        atomic_write_text(path, "".join(line + "\n" for line in kept))


def _row_update(line: str) -> int | None:
    try:
        row = json.loads(line)
    except json.JSONDecodeError:
        return None
    return row.get("update") if isinstance(row, dict) and isinstance(row.get("update"), int) else None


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
    Ctrl-C (or SIGTERM) saves a checkpoint and re-raises KeyboardInterrupt.
    """
    folder, tc = RunFolder(Path(run_dir), agent, writer), agent.train_cfg
    hooks = hooks if writer else Hooks()
    ts, best, best_params = start(folder, agent, resume)
    update_fn = update_fn or jax.jit(agent.update)
    eval_keys = agent.eval_keys()
    state = {"ts": ts, "best": best, "best_params": best_params, "last_eval": {}}
    t0 = time.perf_counter()
    bar = tqdm(
        total=tc.updates,
        initial=int(ts.update),
        disable=not (progress and writer),
        desc=f"train {agent.algorithm}",
        unit="upd",
        dynamic_ncols=True,
    )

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
                show_progress(bar, row, state["last_eval"])
    except BaseException as exc:
        if not stopped_by_signal(exc):
            bar.leave = False  # on a terminal the error's one line replaces the bar
            raise
        bar.close()
        with interrupts.deferred():  # a second signal must not cut this save
            checkpoint_now(CHECKPOINT)  # the state whose row is logged last
        if not isinstance(exc, KeyboardInterrupt):
            interrupts.check()  # Terminated, chained to the error it came out as
        raise
    finally:
        bar.close()
    checkpoint_now(CHECKPOINT)
    summary = finish(folder, agent, state, time.perf_counter() - t0)
    if hooks.on_finish is not None:
        hooks.on_finish(folder.path)
    return summary


def stopped_by_signal(exc: BaseException) -> bool:
    """Ctrl-C or SIGTERM (interrupts.py), also a SIGTERM that comes out of an update as another error: raised inside a
    host callback (the ORCA teacher's `jax.pure_callback`), Terminated reaches the caller as JAX's own error."""
    return isinstance(exc, KeyboardInterrupt) or interrupts.received()


def show_progress(bar, row: dict, last_eval: dict) -> None:
    bar.update(1)
    success = f"{last_eval.get('eval_success', float('nan')):.2f}"
    bar.set_postfix(reward=f"{row['reward']:.2f}", success=success, collisions=last_eval.get("eval_collisions", "-"))


def one_update(agent: Agent, update_fn, state: dict, eval_keys, u: int, t0: float) -> tuple[dict, TrainState]:
    """Update u + 1: (its metrics row, with the evaluation on evaluation updates; the new train state)."""
    interrupts.check()  # a SIGTERM whose raise was dropped (interrupts.py) stops the run before this update
    tc = agent.train_cfg
    new_ts, stats = update_fn(state["ts"])
    stats = parallel.to_host(stats)
    row = {"update": u + 1, "time_s": round(time.perf_counter() - t0, 2), **{k: float(v) for k, v in stats.items()}}
    if not (all(math.isfinite(row[k]) for k in stats) and bool(parallel.to_host(all_finite(new_ts.params)))):
        raise Diverged(
            f"training diverged at update {u + 1}: the loss or the parameters became NaN or infinite "
            f"(lr {tc.lr:g}, init log std {agent.policy_cfg.init_log_std:g}); nothing of it was saved: train a new run "
            "with a lower --lr or --init-log-std"
        )
    if (u + 1) % tc.eval_every == 0 or u + 1 == tc.updates:
        state["last_eval"] = {"update": u + 1, **eval_stats(parallel.to_host(agent.evaluate(new_ts.params, eval_keys)))}
        row.update(state["last_eval"])
    return row, new_ts


class Diverged(UserError):
    """Training produced NaN or inf: the run stops before logging or saving anything of that update."""


@jax.jit
def all_finite(tree) -> jax.Array:
    """Is every entry of every array in `tree` finite."""
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)]))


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
