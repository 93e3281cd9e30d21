"""THE host training loop, for every algorithm: an Agent's jitted update, logs, evaluations and checkpoints.

A run folder holds config.json, metrics.jsonl (one row per update: update, time_s, the update's stats and, on
evaluation updates, eval_success/eval_collisions/eval_at_goal/eval_reward), checkpoint.msgpack (latest, for
--resume), best.msgpack (the best evaluation so far: what `fly --policy RUN` flies) and summary.json (the held-out
evaluation of best.msgpack on fresh scenarios). Ctrl-C or SIGTERM saves a checkpoint that matches the log; NaN or inf
in an update stops the run (Diverged, a UserError) before anything of that update is logged or saved.
What a caller adds (the curve.png plot, recordings) comes in through `Hooks`; this module imports no app and plots
nothing.
With several processes every one runs this loop on the same numbers and `RunFolder` lets only the writer write.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
from tqdm import tqdm

from swarm_sim.config import to_dict
from swarm_sim.core import interrupts
from swarm_sim.core.compiling import jit_for
from swarm_sim.core.errors import UserError
from swarm_sim.core.io_utils import atomic_folder, atomic_write_text
from swarm_sim.learn import checkpoint, parallel
from swarm_sim.learn.acting import eval_stats
from swarm_sim.learn.agents.common import EVAL_SEED, HELD_OUT_SEED, Agent, TrainState

CHECKPOINT = checkpoint.CHECKPOINT_NAME
BEST = "best.msgpack"
METRICS = "metrics.jsonl"
__all__ = [
    "train", "read_metrics", "EVAL_SEED", "HELD_OUT_SEED", "CHECKPOINT", "BEST", "METRICS", "Hooks", "combine",
]  # fmt: skip


@dataclass(frozen=True)
class Hooks:
    """What a caller adds to a run without the trainer importing it; run by the writer process only."""

    on_evaluation: Callable[[int, Any], None] | None = None
    """(update, params) after every evaluation: e.g. record an evaluation flight."""
    on_finish: Callable[[Path], None] | None = None
    """(run folder) once summary.json is written: e.g. plot curve.png, record the training scalars."""


def combine(*hooks: Hooks) -> Hooks:
    """One Hooks that runs each of `hooks`' callbacks in the order given."""
    return Hooks(**{f.name: _in_turn(getattr(h, f.name) for h in hooks) for f in fields(Hooks)})


def _in_turn(calls: Iterable[Callable | None]) -> Callable | None:
    calls = [c for c in calls if c is not None]
    if not calls:
        return None

    def run(*args) -> None:
        for call in calls:
            call(*args)

    return run


@dataclass(frozen=True)
class LoopState:
    """What the host loop carries from one update to the next; Ctrl-C checkpoints exactly this."""

    ts: TrainState
    """The train state whose metrics row is logged last (params and opt_state: the agent's pytrees)."""
    best: dict[str, Any] | None = None
    """The best evaluation so far ({update, eval_success, eval_collisions, ...} as logged), None before the first."""
    best_params: Any = None
    """The parameters of `best` (a pytree like ts.params; those of best.msgpack), None until known (before the first
    evaluation, or resumed before best.msgpack exists; `finish` then reads best.msgpack)."""
    last_eval: dict[str, Any] = field(default_factory=dict)
    """The latest logged evaluation (as `best`), {} before the first of this process (also after a resume)."""

    def meta(self) -> dict[str, Any]:
        """The checkpoints' meta: best_eval is what a resumed run starts from; last_eval only informs a reader."""
        return {"last_eval": self.last_eval, "best_eval": self.best}

    def keep_best(self) -> tuple[LoopState, bool]:
        """(this state with its last evaluation as the best if `better`, whether it is)."""
        if not better(self.last_eval, self.best):
            return self, False
        return replace(self, best=self.last_eval, best_params=self.ts.params), True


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

    def create(self, state: LoopState) -> None:
        if self.writer:
            create_run_folder(self.path, self.agent, state)

    def truncate_metrics(self, update: int) -> None:
        if self.writer:
            truncate_metrics(self.path, update)

    def metrics_log(self):
        """The open metrics.jsonl to append rows to (a sink that keeps nothing on other processes)."""
        return open(self.path / METRICS, "a") if self.writer else contextlib.nullcontext(io.StringIO())

    def save(self, name: str, state: LoopState) -> None:
        if self.writer:
            save(self.path / name, self.agent, state.ts, state.meta())

    def write_summary(self, summary: dict) -> None:
        if self.writer:
            atomic_write_text(self.path / "summary.json", json.dumps(summary, indent=2))


def save(path: Path, agent: Agent, ts: TrainState, meta: dict) -> None:
    checkpoint.save(
        path, params=ts.params, policy=agent.policy_cfg, swarm=agent.swarm, train=agent.train_cfg,
        opt_state=ts.opt_state, update=int(ts.update), key=ts.key, meta=meta, algorithm=agent.algorithm,
        agent=agent.agent_cfg,
    )  # fmt: skip


def start(folder: RunFolder, agent: Agent, resume: bool) -> LoopState:
    """The initial or resumed loop state: train state, best evaluation so far and its parameters.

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
        folder.create(state := LoopState(placed_like(initial_params(agent, ts), ts)))
        return state
    blob = checkpoint.load(folder.path / CHECKPOINT)
    checkpoint.check_algorithm(blob, agent.algorithm, folder.path / CHECKPOINT)
    best_params = best_of(folder.path, agent) if (folder.path / BEST).is_file() else None
    restored = TrainState(
        params=checkpoint.restore_params(blob, ts.params),
        opt_state=checkpoint.restore_opt_state(blob, ts.opt_state),
        key=jnp.asarray(blob["key"], jnp.uint32),
        update=jnp.array(blob["update"]),
    )
    folder.truncate_metrics(blob["update"])
    best = blob["meta"].get("best_eval") if best_params is not None else None  # a best without its file is none
    return LoopState(placed_like(restored, ts), best=best, best_params=best_params)


def placed_like(ts: TrainState, fresh: TrainState) -> TrainState:
    """`ts` (arrays read from a file) placed as agent.init placed `fresh` (whole on every device of a mesh): the
    first update then runs the program every later one runs instead of compiling one of its own."""
    if all(len(leaf.sharding.device_set) == 1 for leaf in jax.tree_util.tree_leaves(fresh)):
        return ts  # one device: as read
    return jax.tree_util.tree_map(lambda x, like: jax.device_put(x, like.sharding), ts, fresh)


def initial_params(agent: Agent, ts: TrainState) -> TrainState:
    """A new run's first state: TrainConfig.init_from's parameters in place of the seed's, everything else as drawn."""
    source = agent.train_cfg.init_from
    if not source:
        return ts
    blob = checkpoint.load(Path(source))
    checkpoint.check_algorithm(blob, agent.algorithm, source)
    try:
        return ts.replace(params=checkpoint.restore_params(blob, ts.params))
    except UserError:
        raise UserError(
            f"--init-from {source}: its network differs from this run's (layers, widths, hops, observation features): "
            "give the flags its own run was trained with"
        ) from None


def best_of(run: Path, agent: Agent):
    """The parameters of the run's best.msgpack."""
    return checkpoint.restore_params(checkpoint.load(run / BEST), agent.init(0).params)


def create_run_folder(run: Path, agent: Agent, state: LoopState) -> None:
    """config.json, the update-0 checkpoint and an empty log, appearing together as `run` (which must not exist)."""
    with atomic_folder(run) as tmp:
        atomic_write_text(tmp / "config.json", json.dumps(run_config(agent), indent=2))
        save(tmp / CHECKPOINT, agent, state.ts, state.meta())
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
    stop_after: int | None = None,
) -> dict[str, Any] | None:
    """Train (or resume) `agent` in `run_dir` up to train_cfg.updates; returns the summary (summary.json).

    `stop_after` U (below train_cfg.updates): stop once update U is done, with a checkpoint `resume` continues on the
    same schedule, and return None (no summary yet): a run of the full length interrupted exactly there.

    `update_fn` is jit_for(agent.update, ...) when the caller already compiled it (eval reuses one per setting).
    `writer` False: one of several processes that is not process 0; it computes the same numbers (and returns the
    same summary) but writes no file, runs no hook (hooks write files: curve.png, recordings) and shows no progress bar.
    Ctrl-C (or SIGTERM) saves a checkpoint and re-raises KeyboardInterrupt.
    """
    folder, tc = RunFolder(Path(run_dir), agent, writer), agent.train_cfg
    hooks = hooks if writer else Hooks()
    state = start(folder, agent, resume)
    update_fn = update_fn or jit_for(agent.update, tc.updates)  # the run's length, resumed or not: one program
    eval_keys = agent.eval_keys()
    t0 = time.perf_counter()
    bar = progress_bar(agent, int(state.ts.update), progress and writer)

    try:
        with folder.metrics_log() as log:
            for u in range(int(state.ts.update), min(tc.updates, stop_after or tc.updates)):
                row, updated = one_update(agent, update_fn, state, eval_keys, u, t0)
                log.write(json.dumps(row) + "\n")
                log.flush()
                state = updated  # only once its row is logged: Ctrl-C saves a checkpoint that matches the log
                if "eval_success" in row:
                    state, improved = state.keep_best()
                    after_evaluation(folder, state, improved, hooks)
                show_progress(bar, row, state.last_eval)
    except BaseException as exc:
        if not stopped_by_signal(exc):
            bar.leave = False  # on a terminal the error's one line replaces the bar
            raise
        bar.close()
        with interrupts.deferred():  # a second signal must not cut this save
            folder.save(CHECKPOINT, state)  # the state whose row is logged last
        if not isinstance(exc, KeyboardInterrupt):
            interrupts.check()  # Terminated, chained to the error it came out as
        raise
    finally:
        bar.close()
    folder.save(CHECKPOINT, state)
    if int(state.ts.update) < tc.updates:
        return None  # stopped by stop_after
    summary = finish(folder, agent, state, time.perf_counter() - t0)
    if hooks.on_finish is not None:
        hooks.on_finish(folder.path)
    return summary


def progress_bar(agent: Agent, done: int, shown: bool) -> tqdm:
    """The run's bar over every update of its schedule, starting at the `done` ones."""
    total, desc = agent.train_cfg.updates, f"train {agent.algorithm}"
    return tqdm(total=total, initial=done, disable=not shown, desc=desc, unit="upd", dynamic_ncols=True)


def stopped_by_signal(exc: BaseException) -> bool:
    """Ctrl-C or SIGTERM (interrupts.py), also a SIGTERM that comes out of an update as another error: raised inside a
    host callback (the ORCA teacher's `jax.pure_callback`), Terminated reaches the caller as JAX's own error."""
    return isinstance(exc, KeyboardInterrupt) or interrupts.received()


def show_progress(bar, row: dict, last_eval: dict) -> None:
    bar.update(1)
    success = f"{last_eval.get('eval_success', float('nan')):.2f}"
    bar.set_postfix(reward=f"{row['reward']:.2f}", success=success, collisions=last_eval.get("eval_collisions", "-"))


def one_update(agent: Agent, update_fn, state: LoopState, eval_keys, u: int, t0: float) -> tuple[dict, LoopState]:
    """Update u + 1: (its metrics row, with the evaluation on evaluation updates; the state after it).

    `state` itself is left as it is: the loop takes the new one once the row is logged.
    """
    interrupts.check()  # a SIGTERM whose raise was dropped (interrupts.py) stops the run before this update
    tc = agent.train_cfg
    new_ts, stats = update_fn(state.ts)
    stats = parallel.to_host(stats)
    row = {"update": u + 1, "time_s": round(time.perf_counter() - t0, 2), **{k: float(v) for k, v in stats.items()}}
    if not (all(math.isfinite(row[k]) for k in stats) and bool(parallel.to_host(all_finite(new_ts.params)))):
        raise Diverged(
            f"training diverged at update {u + 1}: the loss or the parameters became NaN or infinite "
            f"(lr {tc.lr:g}, init log std {agent.policy_cfg.init_log_std:g}); nothing of it was saved: train a new run "
            "with a lower --lr or --init-log-std"
        )
    if (u + 1) % tc.eval_every != 0 and u + 1 != tc.updates:
        return row, replace(state, ts=new_ts)
    last_eval = {"update": u + 1, **eval_stats(parallel.to_host(agent.evaluate(new_ts.params, eval_keys)))}
    return {**row, **last_eval}, replace(state, ts=new_ts, last_eval=last_eval)


class Diverged(UserError):
    """Training produced NaN or inf: the run stops before logging or saving anything of that update."""


@jax.jit
def all_finite(tree) -> jax.Array:
    """Is every entry of every array in `tree` finite."""
    return jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree_util.tree_leaves(tree)]))


def after_evaluation(folder: RunFolder, state: LoopState, improved: bool, hooks: Hooks) -> None:
    """Once an evaluation's row is in the log: best.msgpack (if `improved`) and the latest checkpoint, then the hook.

    The row is written first, so Ctrl-C or a kill anywhere leaves a checkpoint no newer than the log.
    """
    if improved:
        folder.save(BEST, state)
    folder.save(CHECKPOINT, state)  # a crash or kill loses at most eval_every updates
    if hooks.on_evaluation is not None:
        hooks.on_evaluation(state.last_eval["update"], parallel.to_host(state.ts.params))


def finish(folder: RunFolder, agent: Agent, state: LoopState, wall: float) -> dict[str, Any]:
    """Held-out evaluation of the best parameters (those of best.msgpack) on fresh scenarios, then summary.json."""
    tc = agent.train_cfg
    params = state.best_params if state.best_params is not None else best_of(folder.path, agent)
    held_out = parallel.to_host(agent.evaluate(params, agent.eval_keys(HELD_OUT_SEED)))
    summary = {
        "algorithm": agent.algorithm,
        "updates": tc.updates,
        "wall_s": round(wall, 1),
        "best": state.best,
        **eval_stats(held_out, prefix="held_out_"),
        "held_out_episodes": tc.eval_episodes,
        "held_out_seed": HELD_OUT_SEED,
    }
    folder.write_summary(summary)
    return summary


def read_metrics(run: Path) -> list[dict]:
    path = run / METRICS
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
